"""The defaults of the fleet config file, in one table, and the fleet constants.

:data:`DEFAULTS` maps every key path that has a default to a :class:`Default`: its value, as
it would be written in TOML (or a function of the values it depends on), and, for a default
that no checked source supports, why it was chosen. The loader takes every default from it
(:mod:`fleetwear.fleet.config.loader`), and :data:`ASSUMED_DEFAULTS` is derived from it.

This module imports nothing from :mod:`fleetwear.fleet`, so every fleet module may use it.
"""
from __future__ import annotations

import copy
import datetime
from dataclasses import dataclass
from typing import Any

from ...analysis.studies import (MAX_LOAD_KN, MAX_ROUGHNESS_UM, MAX_SPEED_KMH, MAX_STUDY_STEPS, MIN_LOAD_KN,
                                MIN_SPEED_KMH)
from ...io.schema import N_ORDER_LEVELS
from ...presets import DEFAULT_PRESET


SHARE_TOLERANCE = 1e-6
"""Shares (route speed shares, route assignment shares, choice shares) must sum to 1 within this."""

MAX_ORDER = N_ORDER_LEVELS
"""Highest polygon order the fleet simulator tracks (orders 1..40): the length of the
``order_levels_db`` column (:data:`fleetwear.io.schema.N_ORDER_LEVELS`), by definition."""

# CRH3-like train layout, used when only ``fleet.wheels`` is given.
DEFAULT_CARS_PER_TRAINSET = 8
DEFAULT_WHEELS_PER_CAR = 8
DEFAULT_SPEED_KMH = 300.0
DEFAULT_ROUTE_NAME = "main"
DEFAULT_WATCH_LEVEL_DB = 12.0
"""``maintenance.watch_level_db`` without a threshold policy [dB re 1 µm] (an assumption)."""
DEFAULT_WATCH_SHARE = 0.05
"""``maintenance.watch_share``: a policy holds when at most 5 % of the wheel-km run above the
watch level (an assumption)."""
DEFAULT_CHECKPOINT_EVERY = 10
"""``run.checkpoint_every`` when not given: a checkpoint every 10 mileage steps."""

MAX_SEED = 2**63 - 1
"""Largest ``run.seed`` / ``seed`` (the streams key on 64-bit integers)."""

MAX_WHEELS = 10_000_000
"""Largest fleet (``fleet.wheels``, ``wheels``): beyond any operator's fleet."""

MAX_HORIZON_KM = 1e8
"""Largest ``run.horizon_km`` / ``horizon_km`` [km]: 100 million km, 20 wheel lives and more."""

MAX_AUDIT_WHEELS = 1000
"""Largest ``run.audit_wheels``: every audited wheel is re-run by the closed loop."""

MAX_WINDOW_REVOLUTIONS = 1000
"""Largest ``run.window_revolutions``: a window's force history grows with it."""

MAX_STEPS = MAX_STUDY_STEPS
"""Most mileage steps of a run (``horizon_km / step_km``), and the largest ``run.checkpoint_every``:
each step writes rows and a shard's parts, as a single-wheel study's steps are bounded too."""

MAX_CARS_PER_TRAINSET = 1000
"""Largest ``fleet.cars_per_trainset`` (the longest trains run have had some 700 cars)."""

MAX_WHEELS_PER_CAR = 100
"""Largest ``fleet.wheels_per_car`` (the largest heavy-load cars run on 36 axles, 72 wheels)."""

MAX_DAILY_KM = 24 * MAX_SPEED_KMH
"""Largest daily mileage a trainset can draw (``operation.daily_km``) [km]: a day at the highest speed."""

MAX_RESIDUAL_ROUGHNESS_UM = MAX_ROUGHNESS_UM
"""Largest residual roughness rms a reprofiling can leave (``maintenance.residual_roughness_um``) [µm]:
100 µm rms is 40 dB re 1 µm, far above the levels at which wheels are reprofiled (10-20 dB)."""

LEVEL_RANGE_DB = (-60.0, 70.0)
"""Polygon levels a threshold can be set at (``maintenance.threshold_db``, ``watch_level_db``)
[dB re 1 µm]: 1 nm to 3 mm, the largest deviation a measurement is read as (``io.measured``)."""

LAST_RUN_DAY = datetime.date(2999, 12, 31)
"""A run's last day (``run.start_date`` + the horizon at the lowest daily mileage) must come by this
date: the report dates events and due dates after it, and Python's calendar ends in 9999."""

OVERRIDE_KEYS = ("fleet.wheels", "run.horizon_km", "run.seed", "run.threads", "run.shard_wheels", "run.audit_wheels")
"""Key paths that :meth:`FleetConfig.with_overrides` (the CLI) can change."""


@dataclass(frozen=True)
class Default:
    """The default of one key of the fleet file."""

    key: str
    """Full key path, ``<route>`` standing for any route name."""
    value: Any
    """The value as it would be written in TOML (a distribution as its spec table), or a
    function of the values it depends on, called with them as keyword arguments."""
    why: str | None = None
    """Why the value was chosen, for a default no checked source supports; None if sourced."""
    text: str | None = None
    """How the value is shown (:data:`ASSUMED_DEFAULTS`, ``docs/config.md``) if not ``str(value)``."""

    @property
    def assumed(self) -> bool:
        """Whether no checked source supports this default (it is in :data:`ASSUMED_DEFAULTS`)."""
        return self.why is not None

    def resolve(self, **context):
        """The default value (a fresh copy), computed from ``context`` when it depends on it."""
        return self.value(**context) if callable(self.value) else copy.deepcopy(self.value)

    def render(self) -> str:
        return self.text if self.text is not None else str(self.value)


def _normal_around(mean: float) -> dict:
    """normal(mean, 5 % of it), truncated at +-3 sd."""
    return {"dist": "normal", "mean": mean, "sd": 0.05 * mean, "low": 0.85 * mean, "high": 1.15 * mean}


def _default_growth_model() -> str:
    from ...growth.models import DEFAULT_FLEET_GROWTH_MODEL
    return DEFAULT_FLEET_GROWTH_MODEL


DEFAULTS: dict[str, Default] = {d.key: d for d in (
    Default("name", lambda name: name, text="the file name without .toml"),
    Default("description", ""),
    Default("fleet.cars_per_trainset", DEFAULT_CARS_PER_TRAINSET,
            "CRH3C layout (8 cars); general knowledge, not in the checked sources"),
    Default("fleet.wheels_per_car", DEFAULT_WHEELS_PER_CAR,
            "4 axles x 2 wheels per car; general knowledge, not in the checked sources"),
    Default("fleet.new_diameter_mm", 920.0),  # the paper, Table 1
    Default("fleet.scrap_diameter_mm", 830.0,
            "the smallest life stage in the paper's Table 1 (830 mm) taken as the scrap "
            "limit; the paper does not call it one"),
    Default("fleet.initial_diameter_mm", lambda scrap, new: {"dist": "uniform", "low": scrap, "high": new},
            "a fleet of mixed-age wheels spread evenly over the usable diameter range; "
            "no source gives the age distribution",
            text="uniform(scrap_diameter_mm, new_diameter_mm)"),
    Default("fleet.load_n", lambda params: _normal_around(params.wheel_load_n_default),
            "the mean P0 = 80 kN is the paper's; the 5 % scatter is assumed",
            text="normal(mean = preset wheel_load_n_default, sd = 5 % of it, truncated at +-3 sd)"),
    Default("fleet.damping_ratio", lambda params: _normal_around(params.damping_ratio_default),
            "the mean is the calibrated 0.0765; the wheel-to-wheel scatter is assumed",
            text="normal(mean = preset damping_ratio_default, sd = 5 % of it, truncated at +-3 sd)"),
    Default("operation.daily_km", {"dist": "uniform", "low": 1500.0, "high": 2500.0},
            "typical daily mileage of a high-speed EMU; not in the checked sources",
            text="uniform(1500, 2500)"),
    Default("operation.routes", {DEFAULT_ROUTE_NAME: {"speeds_kmh": [DEFAULT_SPEED_KMH]}},
            "300 km/h is the paper's Table 1 speed; a single speed is a simplification",
            text=f"one route {DEFAULT_ROUTE_NAME!r} at 300 km/h"),
    Default("operation.speed_hold_km", 10000.0,
            "distance over which a train keeps one drawn speed; not measured"),
    Default("operation.routes.<route>.speed_sd_kmh", 3.0,
            "scatter of the operating speed around the cruise speed; not measured"),
    Default("maintenance.threshold_orders", [10, 30]),  # dominant orders of the 30,500-wheel survey
    Default("maintenance.cut_margin_mm", 0.5,
            "extra radial cut beyond the polygon depth; workshop practice, not sourced"),
    Default("maintenance.residual_roughness_um", {"dist": "lognormal", "median": 1.0, "sigma": 0.5},
            "Tao et al. (2020/21) show residual polygons seed regrowth but give no "
            "amplitude distribution",
            text="lognormal(median = 1.0, sigma = 0.5)"),
    Default("maintenance.replacement_diameter_mm", lambda new: new, text="fleet.new_diameter_mm"),
    Default("maintenance.watch_level_db",
            lambda threshold: DEFAULT_WATCH_LEVEL_DB if threshold is None else threshold,
            "no checked source gives a dB limit for high-order polygons: the threshold "
            f"policy's level where one is set, else {DEFAULT_WATCH_LEVEL_DB:g} dB re 1 um, the "
            "placeholder of configs/crh3-threshold-policy.toml (within the 11-15 dB at which "
            "the closed loop's polygons level off, docs/wear.md)",
            text=f"maintenance.threshold_db, else {DEFAULT_WATCH_LEVEL_DB:g}"),
    Default("maintenance.watch_share", DEFAULT_WATCH_SHARE,
            "the share of the wheel-km run above the watch level that a policy is to stay "
            "below; a planning choice, not sourced"),
    Default("physics.preset", DEFAULT_PRESET),
    Default("physics.overrides", {}),
    Default("physics.contact_feedback", True),
    Default("physics.growth_model", _default_growth_model, text="growth.models.DEFAULT_FLEET_GROWTH_MODEL"),
    Default("run.horizon_km", 600000.0,
            "simulated mileage: a run-length choice (a few minutes for 1000 wheels)"),
    Default("run.step_km", 10000.0,
            "mileage step between dynamics windows: a numerical choice"),
    Default("run.window_revolutions", 20,
            "the shortest measured dynamics window, in wheel revolutions: a numerical "
            "choice (lengthened per wheel where its line drifts slowly; docs/wear.md)"),
    Default("run.seed", 1),
    Default("run.threads", 1),
    Default("run.checkpoint_every", DEFAULT_CHECKPOINT_EVERY),
)}
"""Every default of the fleet file, by key path (keys without a default are not listed:
``fleet.wheels``/``fleet.trainsets``, ``fleet.car_load_n``, ``maintenance.interval_km``,
``maintenance.threshold_db``, ``run.horizon_years``, ``run.shard_wheels``, the route tables'
``speeds_kmh`` and ``shares``)."""


@dataclass(frozen=True)
class AssumedDefault:
    """A default value that no checked source gives (see /work/shared/notes/field.md)."""

    key: str
    default: str
    why: str


ASSUMED_DEFAULTS: tuple[AssumedDefault, ...] = tuple(
    AssumedDefault(d.key, d.render(), d.why) for d in DEFAULTS.values() if d.assumed)
"""Every default that no checked source supports, with why it was chosen (the entries of
:data:`DEFAULTS` that have a ``why``, in its order; ``default`` is the value as text).

Not listed because they are sourced: ``fleet.new_diameter_mm = 920`` (paper, Table 1),
``maintenance.threshold_orders = [10, 30]`` (dominant orders 10-30 of the 30,500-wheel
survey, doi:10.3969/j.issn.0258-2724.20210777), ``physics.preset`` (calibrated to the
paper), the mean load 80 kN and mean damping ratio (from the preset).
``maintenance.interval_km`` and ``maintenance.threshold_db`` have **no** default: no checked
source gives a reprofiling interval or a polygon limit, so a file must set one of them and
should label its value in ``[assumptions]``.
"""
