"""Monte Carlo sampling of a fleet from per-wheel and per-trainset random streams.

Every draw is keyed on ``(run.seed, what is drawn, wheel or trainset id, step, ...)``
(:mod:`fleetwear.streams`) and turned into a sample by the inverse CDF (:func:`distribution_ppf`),
so a wheel's draws never depend on its shard. :func:`sample_fleet`, :func:`draw_step_speeds`,
:func:`draw_maintenance_residuals`, :func:`draw_initial_roughness`. What is drawn per trainset and
per wheel: ``docs/config.md``, "Sampling"; why the rows do not depend on the split:
``docs/scale-out.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...growth.profiles import (ROUGHNESS_MAX_ORDER, initial_roughness, roughness_from_phases,
                                       roughness_orders)
from ...errors import UserInputError
from ...streams import uniforms
from ..config import Distribution, FleetConfig, parse_distribution

MIN_SPEED_KMH = 1.0
"""Speeds drawn by :func:`draw_step_speeds` are clipped to at least this [km/h]."""

SPEED_SCATTER_LIMIT_SD = 3.0
"""The normal speed scatter around a cruise speed is truncated at this many ``speed_sd_kmh``
(so that the lowest speed a config can produce is finite, see :func:`speed_range_kmh`)."""


def make_rng(config_or_seed) -> np.random.Generator:
    """``np.random.default_rng(seed)`` from a :class:`FleetConfig` (its ``run.seed``) or a seed.

    Only for :func:`sample_distribution` and :func:`draw_residual_profile` outside a fleet
    run; the fleet itself is drawn from keyed streams (module docstring)."""
    seed = config_or_seed.run.seed if isinstance(config_or_seed, FleetConfig) else config_or_seed
    return np.random.default_rng(int(seed))


def distribution_ppf(spec, u) -> np.ndarray:
    """Samples (float64) of a :class:`Distribution` from uniforms ``u`` in (0, 1), by its
    inverse CDF (:meth:`Distribution.quantile`: one uniform per sample, so the draw count never
    depends on the values)."""
    d = spec if isinstance(spec, Distribution) else parse_distribution(spec)
    return d.quantile(u)


def sample_distribution(spec, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples (float64) of a :class:`Distribution` or a raw spec dict / number,
    :func:`distribution_ppf` of ``n`` uniforms of ``rng`` (``rng.random(n)``)."""
    d = spec if isinstance(spec, Distribution) else parse_distribution(spec)
    n = int(n)
    if n < 0:
        raise UserInputError("n", n, "a number of samples >= 0")
    return distribution_ppf(d, rng.random(n))


@dataclass(frozen=True, eq=False)
class FleetSample:
    """One Monte Carlo fleet, or a shard of it. Per-wheel arrays have length ``n_wheels``
    (the wheels drawn); the ``trainset_*`` arrays cover every trainset of the fleet
    (``n_trainsets``) and ``route``/``daily_km`` repeat them per wheel."""

    wheel_id: np.ndarray          # int32, ids of the wheels drawn (0 .. fleet.wheels-1)
    trainset: np.ndarray          # int32, wheel_id // wheels_per_trainset
    car: np.ndarray               # int32, car position in its trainset, 0 .. cars-1
    position: np.ndarray          # int32, wheel position in its car, 0 .. wheels_per_car-1
    diameter_mm: np.ndarray       # float64, initial diameter
    load_n: np.ndarray            # float64, static wheel load P0
    damping_ratio: np.ndarray     # float64, modal damping ratio ξ
    route: np.ndarray             # int32, index into config.operation.routes
    daily_km: np.ndarray          # float64
    trainset_route: np.ndarray    # int32, per trainset
    trainset_daily_km: np.ndarray  # float64, per trainset

    @property
    def n_wheels(self) -> int:
        return int(self.wheel_id.size)

    @property
    def n_trainsets(self) -> int:
        return int(self.trainset_route.size)


def apportion(shares, n: int) -> np.ndarray:
    """Counts per share summing to ``n`` (largest-remainder rounding of ``n * shares``)."""
    shares = np.asarray(shares, dtype=float)
    raw = shares * n
    counts = np.floor(raw).astype(np.int64)
    left = n - int(counts.sum())
    if left > 0:
        order = np.argsort(-(raw - counts), kind="stable")
        counts[order[:left]] += 1
    return counts


def _trainset_draws(config: FleetConfig) -> tuple[np.ndarray, np.ndarray]:
    """Route index and daily km of every trainset of the fleet (keyed on the trainset id)."""
    op, n_ts, seed = config.operation, config.fleet.trainsets, config.run.seed
    ts = np.arange(n_ts, dtype=np.int64)
    counts = apportion(op.route_shares, n_ts)
    # deal the routes in the order of one keyed uniform per trainset: a random permutation
    # that any shard can rebuild from the fleet definition alone
    order = np.argsort(uniforms(seed, "route", ts), kind="stable")
    ts_route = np.empty(n_ts, dtype=np.int32)
    ts_route[order] = np.repeat(np.arange(len(op.routes), dtype=np.int32), counts)
    ts_daily = distribution_ppf(op.daily_km, uniforms(seed, "daily_km", ts))
    return ts_route, ts_daily


def sample_fleet(config: FleetConfig, wheel_ids=None) -> FleetSample:
    """Draw the fleet of ``config`` (see the module docstring for what is drawn per what).

    Parameters
    ----------
    config : FleetConfig
        Its ``run.seed`` keys every draw.
    wheel_ids : array_like of int, optional
        Only these wheels (a shard); default all ``fleet.wheels``. A wheel gets the same
        values whatever other wheels are drawn with it.
    """
    if isinstance(wheel_ids, np.random.Generator):
        raise TypeError("sample_fleet(config, wheel_ids): the fleet is drawn from keyed streams "
                        "of config.run.seed, not from a Generator (use config.with_overrides(seed=...))")
    fl, seed = config.fleet, config.run.seed
    per_ts = fl.wheels_per_trainset
    wheel_id = (np.arange(fl.wheels, dtype=np.int32) if wheel_ids is None
                else np.asarray(wheel_ids, dtype=np.int32))
    if wheel_id.size and (wheel_id.min() < 0 or wheel_id.max() >= fl.wheels):
        raise UserInputError("wheel_ids", f"{wheel_id.min()}..{wheel_id.max()}",
                             f"wheel ids in 0 .. {fl.wheels - 1}")
    trainset = (wheel_id // per_ts).astype(np.int32)
    car = ((wheel_id % per_ts) // fl.wheels_per_car).astype(np.int32)
    position = (wheel_id % fl.wheels_per_car).astype(np.int32)
    ts_route, ts_daily = _trainset_draws(config)

    diameter = distribution_ppf(fl.initial_diameter_mm, uniforms(seed, "diameter", wheel_id))
    load = distribution_ppf(fl.load_n, uniforms(seed, "load", wheel_id))
    if fl.car_load_n is not None:
        load = load * (np.asarray(fl.car_load_n)[car] / fl.load_n.expected_value())
    damping = distribution_ppf(fl.damping_ratio, uniforms(seed, "damping", wheel_id))
    return FleetSample(wheel_id=wheel_id, trainset=trainset, car=car, position=position,
                       diameter_mm=diameter, load_n=load, damping_ratio=damping,
                       route=ts_route[trainset], daily_km=ts_daily[trainset],
                       trainset_route=ts_route, trainset_daily_km=ts_daily)


def speed_range_kmh(config: FleetConfig) -> tuple[float, float]:
    """Lowest and highest speed [km/h] :func:`draw_step_speeds` can give for ``config``:
    over all routes, the cruise speeds -/+ :data:`SPEED_SCATTER_LIMIT_SD` ``speed_sd_kmh``,
    the low end clipped to :data:`MIN_SPEED_KMH`."""
    k = SPEED_SCATTER_LIMIT_SD
    lo = min(min(r.speeds_kmh) - k * r.speed_sd_kmh for r in config.operation.routes)
    hi = max(max(r.speeds_kmh) + k * r.speed_sd_kmh for r in config.operation.routes)
    return max(lo, MIN_SPEED_KMH), max(hi, MIN_SPEED_KMH)


def draw_step_speeds(config: FleetConfig, fleet_sample: FleetSample, step: int) -> np.ndarray:
    """Speed [km/h] of every wheel of ``fleet_sample`` in mileage step ``step`` (float64).

    Per trainset: a cruise speed of its route, picked with the route's distance ``shares``
    (uniform keyed on (trainset, k), k the ``operation.speed_hold_km`` period the step starts
    in: the step index itself at the default 10,000 km steps), plus normal scatter of ``speed_sd_kmh`` truncated
    at :data:`SPEED_SCATTER_LIMIT_SD` sd (inverse CDF of a second keyed uniform); clipped to
    >= 1 km/h (:data:`MIN_SPEED_KMH`). All wheels of a trainset get the same speed, in
    whatever shard they are.
    """
    from scipy.special import ndtr, ndtri
    if isinstance(step, np.random.Generator):
        raise TypeError("draw_step_speeds(config, fleet_sample, step): speeds are keyed on "
                        "(run.seed, trainset, step), not drawn from a Generator")
    routes, seed = config.operation.routes, config.run.seed
    ts = np.unique(fleet_sample.trainset).astype(np.int64)   # only the trainsets needed
    ts_route = fleet_sample.trainset_route[ts]
    period = int(math.floor(int(step) * float(config.run.step_km) / float(config.operation.speed_hold_km) + 1e-9))
    u = uniforms(seed, "speed_cruise", ts, period)
    cruise = np.empty(ts.size)
    sd = np.empty(ts.size)
    for i, r in enumerate(routes):
        sel = ts_route == i
        cum = np.cumsum(r.shares)
        cum[-1] = 1.0
        idx = np.minimum(np.searchsorted(cum, u[sel], side="right"), len(cum) - 1)
        cruise[sel] = np.asarray(r.speeds_kmh)[idx]
        sd[sel] = r.speed_sd_kmh
    p_lo = float(ndtr(-SPEED_SCATTER_LIMIT_SD))
    z = ndtri(p_lo + (1.0 - 2.0 * p_lo) * uniforms(seed, "speed_scatter", ts, period))
    speed = np.maximum(cruise + sd * z, MIN_SPEED_KMH)
    return speed[np.searchsorted(ts, fleet_sample.trainset)]


def draw_residual_profile(amplitude_um, n_bins: int, rng: np.random.Generator,
                          max_order: int = ROUGHNESS_MAX_ORDER) -> np.ndarray:
    """Random residual out-of-round radius deviation left by reprofiling [m].

    Orders 1 .. ``max_order`` (at most ``(n_bins - 1) // 2``; by default every order the wear
    model marches, :data:`fleetwear.growth.profiles.ROUGHNESS_MAX_ORDER`) with equal amplitudes and
    independent uniform random phases; scaled so that the **rms** of the deviation is
    ``amplitude_um`` µm exactly (its overall level is ``20 lg(amplitude_um)`` dB re 1 µm,
    and each order has the level ``20 lg(amplitude_um) - 10 lg(n_orders)``).

    Parameters
    ----------
    amplitude_um : float or array_like (n,)
        rms of the residual deviation per wheel [µm], >= 0.
    n_bins : int
        Samples per revolution K (>= 3).
    rng : numpy.random.Generator
        Draws ``n_orders`` uniforms per wheel (the phases). A fleet run uses
        :func:`draw_maintenance_residuals` (keyed phases) instead.

    Returns
    -------
    ndarray (n_bins,) for a scalar amplitude, else (n, n_bins)
        Deviation ``r(θ_k) - r̄`` on the grid :data:`fleetwear.io.schema.PROFILE_GRID`
        (the phases are random, so the grid's origin is immaterial), mean 0 [m].
    """
    amp = np.asarray(amplitude_um, dtype=float)
    n_orders = roughness_orders(n_bins, max_order)
    phases = 2.0 * np.pi * rng.random((np.atleast_1d(amp).size, n_orders))
    return roughness_from_phases(amp, phases, n_bins)


def draw_maintenance_residuals(config: FleetConfig, wheel_ids, step: int, n_bins: int) -> np.ndarray:
    """Residual profiles [m], (n, n_bins), of the wheels ``wheel_ids`` maintained in step
    ``step``: rms from ``maintenance.residual_roughness_um`` (uniform keyed on (wheel,
    step)), phases keyed on (wheel, step, order); see :func:`draw_residual_profile`."""
    seed = config.run.seed
    ids = np.asarray(wheel_ids, dtype=np.int64)
    n_orders = roughness_orders(n_bins)
    amp_um = distribution_ppf(config.maintenance.residual_roughness_um,
                              uniforms(seed, "residual_rms", ids, int(step)))
    orders = np.arange(1, n_orders + 1, dtype=np.int64)
    phases = 2.0 * np.pi * uniforms(seed, "residual_phase", ids[:, None], int(step), orders[None, :])
    return roughness_from_phases(amp_um, phases.reshape(ids.size, n_orders), n_bins).reshape(ids.size, -1)


def draw_initial_roughness(config: FleetConfig, wheel_ids, n_bins: int) -> np.ndarray:
    """The roughness [m], (n, n_bins), the wheels ``wheel_ids`` start the run with, as if just
    reprofiled: rms from ``maintenance.residual_roughness_um`` keyed on the wheel, phases by
    :func:`fleetwear.growth.profiles.initial_roughness` (the same wheel in ``fleetwear
    evolve`` with a ``seed`` with that rms starts alike)."""
    ids = np.asarray(wheel_ids, dtype=np.int64)
    rms = distribution_ppf(config.maintenance.residual_roughness_um, uniforms(config.run.seed, "initial_rms", ids))
    return initial_roughness(config.run.seed, ids, rms, n_bins)
