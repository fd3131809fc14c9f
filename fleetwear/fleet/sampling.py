"""Monte Carlo sampling of a fleet, all from ONE seeded ``numpy.random.Generator``.

Make the generator with :func:`make_rng` (``np.random.default_rng(config.run.seed)``) and
pass it to every function here, in the same order, to get the same fleet and the same
speeds: the sequence of draws is part of the reproducibility contract (changing the order
of the draws below changes every result of a seed).

Levels of the draws:

* **per trainset**: the route (trainsets are apportioned to routes by
  ``operation.route_shares``, largest remainder, in random order), the daily mileage and,
  each step, the speed (a whole train runs at one speed);
* **per wheel**: the initial diameter, the static load (scaled to the car's mean when
  ``fleet.car_load_n`` is given) and the damping ratio.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UserInputError
from .config import MAX_ORDER, Distribution, FleetConfig, parse_distribution

MIN_SPEED_KMH = 1.0
"""Speeds drawn by :func:`draw_step_speeds` are clipped to at least this [km/h]."""


def make_rng(config_or_seed) -> np.random.Generator:
    """``np.random.default_rng(seed)`` from a :class:`FleetConfig` (its ``run.seed``) or a seed."""
    seed = config_or_seed.run.seed if isinstance(config_or_seed, FleetConfig) else config_or_seed
    return np.random.default_rng(int(seed))


def sample_distribution(spec, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples (float64) of a :class:`Distribution` or a raw spec dict / number.

    * ``fixed``: the value; ``uniform``: ``rng.uniform(low, high)``;
    * ``normal``: ``rng.normal``, or with ``low``/``high`` the truncated normal by inverse
      CDF (``scipy.stats.truncnorm.ppf`` of one uniform per sample, exact and draw-count
      deterministic);
    * ``lognormal``: ``median * exp(sigma * Z)``, Z standard normal truncated to the
      window of ``ln low .. ln high`` when given;
    * ``choice``: ``rng.choice(values, p=shares)``.
    """
    d = spec if isinstance(spec, Distribution) else parse_distribution(spec)
    n = int(n)
    if n < 0:
        raise UserInputError("n", n, "a number of samples >= 0")
    if d.dist == "fixed":
        return np.full(n, d.value, dtype=float)
    if d.dist == "uniform":
        return rng.uniform(d.low, d.high, n)
    if d.dist == "choice":
        return np.asarray(d.values, dtype=float)[rng.choice(len(d.values), size=n, p=d.shares)]
    truncated = d.low is not None or d.high is not None
    if truncated:
        from scipy.stats import truncnorm
        a, b = d._standard_bounds()
        z = truncnorm.ppf(rng.random(n), a, b)
    else:
        z = rng.standard_normal(n)
    if d.dist == "normal":
        x = d.mean + d.sd * z
    else:
        x = d.median * np.exp(d.sigma * z)
    if truncated:  # guard the ends against round-off in the inverse CDF
        x = np.clip(x, -np.inf if d.low is None else d.low, np.inf if d.high is None else d.high)
    return np.asarray(x, dtype=float)


@dataclass(frozen=True, eq=False)
class FleetSample:
    """One Monte Carlo fleet. Per-wheel arrays have length ``n_wheels``; the ``trainset_*``
    arrays have length ``n_trainsets`` and ``route``/``daily_km`` repeat them per wheel."""

    wheel_id: np.ndarray          # int32, 0 .. n-1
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


def sample_fleet(config: FleetConfig, rng: np.random.Generator) -> FleetSample:
    """Draw the fleet of ``config`` (see the module docstring for what is drawn per what).

    Draw order: trainset routes (one permutation), trainset daily km, wheel diameters,
    wheel loads, wheel damping ratios.
    """
    fl, op = config.fleet, config.operation
    n, n_ts, per_ts = fl.wheels, fl.trainsets, fl.wheels_per_trainset
    wheel_id = np.arange(n, dtype=np.int32)
    trainset = (wheel_id // per_ts).astype(np.int32)
    car = ((wheel_id % per_ts) // fl.wheels_per_car).astype(np.int32)
    position = (wheel_id % fl.wheels_per_car).astype(np.int32)

    counts = apportion(op.route_shares, n_ts)
    ts_route = rng.permutation(np.repeat(np.arange(len(op.routes), dtype=np.int32), counts))
    ts_daily = sample_distribution(op.daily_km, n_ts, rng)

    diameter = sample_distribution(fl.initial_diameter_mm, n, rng)
    load = sample_distribution(fl.load_n, n, rng)
    if fl.car_load_n is not None:
        load = load * (np.asarray(fl.car_load_n)[car] / fl.load_n.expected_value())
    damping = sample_distribution(fl.damping_ratio, n, rng)
    return FleetSample(wheel_id=wheel_id, trainset=trainset, car=car, position=position,
                       diameter_mm=diameter, load_n=load, damping_ratio=damping,
                       route=ts_route[trainset], daily_km=ts_daily[trainset],
                       trainset_route=ts_route.astype(np.int32), trainset_daily_km=ts_daily)


def draw_step_speeds(config: FleetConfig, fleet_sample: FleetSample,
                     rng: np.random.Generator) -> np.ndarray:
    """Speed [km/h] of every wheel for one mileage step (float64, length n_wheels).

    Per trainset: a cruise speed of its route, picked with the route's distance
    ``shares``, plus normal scatter of ``speed_sd_kmh``; clipped to >= 1 km/h
    (:data:`MIN_SPEED_KMH`). All wheels of a trainset get the same speed.
    Draw order: one uniform per trainset (the cruise speed), then one normal per trainset.
    """
    routes = config.operation.routes
    ts_route = fleet_sample.trainset_route
    u = rng.random(ts_route.size)
    cruise = np.empty(ts_route.size)
    sd = np.empty(ts_route.size)
    for i, r in enumerate(routes):
        sel = ts_route == i
        cum = np.cumsum(r.shares)
        cum[-1] = 1.0
        idx = np.minimum(np.searchsorted(cum, u[sel], side="right"), len(cum) - 1)
        cruise[sel] = np.asarray(r.speeds_kmh)[idx]
        sd[sel] = r.speed_sd_kmh
    speed = np.maximum(cruise + sd * rng.standard_normal(ts_route.size), MIN_SPEED_KMH)
    return speed[fleet_sample.trainset]


def draw_residual_profile(amplitude_um, n_bins: int, rng: np.random.Generator,
                          max_order: int = MAX_ORDER) -> np.ndarray:
    """Random residual out-of-round radius deviation left by reprofiling [m].

    Orders 1 .. ``max_order`` (at most ``(n_bins - 1) // 2``) with equal amplitudes and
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
        Draws ``n_orders`` uniforms per wheel (the phases).

    Returns
    -------
    ndarray (n_bins,) for a scalar amplitude, else (n, n_bins)
        Deviation ``r(θ_k) - r̄`` at ``θ_k = 2π k / K``, mean 0 [m].
    """
    amp = np.asarray(amplitude_um, dtype=float)
    if amp.ndim > 1 or not np.all(np.isfinite(amp)) or np.any(amp < 0):
        raise UserInputError("residual amplitude_um", amplitude_um, "finite amplitudes >= 0 [µm]")
    k = int(n_bins)
    if k < 3:
        raise UserInputError("n_bins", n_bins, "at least 3 samples per revolution")
    n_orders = min(int(max_order), (k - 1) // 2)
    if n_orders < 1:
        raise UserInputError("max_order", max_order, "an order >= 1")
    a = np.atleast_1d(amp)
    phases = 2.0 * np.pi * rng.random((a.size, n_orders))
    per_order = a[:, None] * 1e-6 * np.sqrt(2.0 / n_orders)  # Σ A²/2 = rms²
    spec = np.zeros((a.size, k // 2 + 1), dtype=complex)
    spec[:, 1:n_orders + 1] = 0.5 * k * per_order * np.exp(1j * phases)
    r = np.fft.irfft(spec, n=k, axis=-1)
    return r[0] if amp.ndim == 0 else r
