"""The schema of the fleet config: immutable dataclasses, one per section of the TOML file.

Build a :class:`FleetConfig` with :func:`fleetwear.fleet.load_config` or
:func:`fleetwear.fleet.parse_config` (:mod:`fleetwear.fleet.config.loader`, which checks every key);
see ``docs/config.md`` for the keys. :meth:`FleetConfig.to_toml_dict` writes a resolved config
back as a complete fleet file, which :func:`fleetwear.fleet.config_from_dict` reads again.
"""
from __future__ import annotations

import dataclasses
import datetime
import json
import math
import os
from dataclasses import dataclass, field

from ...errors import UserInputError
from ...presets import WheelRailParameters
from .checks import integer, positive, run_end, run_steps
from ...growth.models import DEFAULT_FLEET_GROWTH_MODEL, growth_model
from ...growth.trajectories import TrajectoryGrid
from .defaults import (DEFAULT_CHECKPOINT_EVERY, MAX_AUDIT_WHEELS, DEFAULT_WATCH_LEVEL_DB, DEFAULT_WATCH_SHARE, MAX_HORIZON_KM,
                       MAX_SEED, MAX_WHEELS)
from .distributions import Distribution


@dataclass(frozen=True)
class FleetSection:
    """``[fleet]``: the wheels and their initial state."""

    wheels: int
    trainsets: int
    cars_per_trainset: int
    wheels_per_car: int
    new_diameter_mm: float
    scrap_diameter_mm: float
    initial_diameter_mm: Distribution
    load_n: Distribution
    damping_ratio: Distribution
    car_load_n: tuple[float, ...] | None = None
    initial_age_km: Distribution | None = None
    """Distance since its last reprofiling at which each wheel starts [km] (None: every wheel
    starts just reprofiled); its profile and diameter are then its trajectory's at that age."""

    @property
    def wheels_per_trainset(self) -> int:
        return self.cars_per_trainset * self.wheels_per_car


@dataclass(frozen=True)
class RouteConfig:
    """``[operation.routes.<name>]``: cruise speeds and the share of distance at each."""

    name: str
    speeds_kmh: tuple[float, ...]
    shares: tuple[float, ...]
    speed_sd_kmh: float

    @property
    def mean_speed_kmh(self) -> float:
        """Distance-weighted mean cruise speed [km/h]."""
        return float(sum(v * s for v, s in zip(self.speeds_kmh, self.shares)))


@dataclass(frozen=True)
class OperationSection:
    """``[operation]``: daily mileage and routes. ``route_shares[i]`` belongs to ``routes[i]``."""

    daily_km: Distribution
    routes: tuple[RouteConfig, ...]
    route_shares: tuple[float, ...]
    speed_hold_km: float = 10_000.0
    """Distance over which a trainset keeps its drawn speed [km] (a step starting in the k-th
    such distance runs at its k-th draw; independent of ``run.step_km``)."""

    @property
    def route_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.routes)

    def route(self, name: str) -> RouteConfig:
        for r in self.routes:
            if r.name == name:
                return r
        raise KeyError(name)


@dataclass(frozen=True)
class MaintenanceSection:
    """``[maintenance]``: when and how wheels are reprofiled or replaced."""

    interval_km: float | None
    threshold_db: float | None
    threshold_orders: tuple[int, int]
    cut_margin_mm: float
    residual_roughness_um: Distribution
    replacement_diameter_mm: float
    watch_level_db: float = DEFAULT_WATCH_LEVEL_DB
    """Polygon level above which a wheel is watched, under any policy [dB re 1 µm]: the
    report's watch list and the policy verdict (:mod:`fleetwear.fleet.run.exposure`)."""
    watch_share: float = DEFAULT_WATCH_SHARE
    """A policy holds when at most this share of the wheel-km runs above ``watch_level_db``."""


@dataclass(frozen=True)
class PhysicsSection:
    """``[physics]``: the wheel-rail model. ``parameters`` is the preset with the overrides applied."""

    preset: str
    overrides: tuple[tuple[str, float | str], ...]
    contact_feedback: bool
    parameters: WheelRailParameters
    growth_model: str = DEFAULT_FLEET_GROWTH_MODEL
    """A name of :data:`fleetwear.growth.models.GROWTH_MODELS`: ``"trajectory-tables"`` (the closed
    loop's own trajectories per lattice node), ``"closed-loop"`` (the profile feeds the load, every
    wheel simulated) or ``"coherent-bound"`` (the upper bound of phase-locked growth)."""
    tables: TrajectoryGrid = TrajectoryGrid()
    """``physics.tables``: the trajectory tables' lattice and length."""


@dataclass(frozen=True)
class RunSection:
    """``[run]``: mileage horizon, step and run settings."""

    horizon_km: float
    horizon_years: float | None
    step_km: float
    window_revolutions: int
    seed: int
    threads: int
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY
    """Steps between checkpoints of a shard (and between its Parquet parts)."""
    shard_wheels: int | None = None
    """Wheels per shard; None: chosen by the run (``fleetwear.fleet.run.shards.shard_size``)."""
    start_date: datetime.date | None = None
    """Calendar date of the run's first km; None: the day the run is started (kept in
    ``run.json`` and the summary's ``start_date``)."""
    audit_wheels: int | None = None
    """Wheels re-run by the closed loop to audit the run's growth model (None: on for large runs,
    :func:`fleetwear.fleet.run.audit.audit_size`)."""

    @property
    def n_steps(self) -> int:
        """Number of mileage steps, ``ceil(horizon_km / step_km)``."""
        return int(math.ceil(self.horizon_km / self.step_km - 1e-9))


@dataclass(frozen=True)
class FleetConfig:
    """A checked fleet file. Build with :func:`~fleetwear.fleet.load_config` or
    :func:`~fleetwear.fleet.parse_config`; write back with :meth:`to_toml_dict`."""

    name: str
    description: str
    fleet: FleetSection
    operation: OperationSection
    maintenance: MaintenanceSection
    physics: PhysicsSection
    run: RunSection
    assumptions: tuple[tuple[str, str], ...] = ()
    """``[assumptions]`` labels of the file, as (label, text) pairs, in file order."""
    toml_text: str = field(default="", repr=False)
    """The file's text as read (for provenance in Parquet metadata)."""
    source: str = ""
    """Where the text came from (a path or ``"<string>"``)."""
    assumed_defaults_used: tuple[str, ...] = ()
    """Keys of :data:`~fleetwear.fleet.config.defaults.ASSUMED_DEFAULTS` that this file left at their
    default (for a file written by :meth:`to_toml_dict`: those of the config it was written from)."""
    overrides: tuple[tuple[str, object], ...] = ()
    """Changes made after loading (:meth:`with_overrides`), as (key path, value)."""

    @property
    def assumption_labels(self) -> dict[str, str]:
        return dict(self.assumptions)

    def with_overrides(self, wheels=None, horizon_km=None, seed=None, threads=None,
                       shard_wheels=None, audit_wheels=None) -> "FleetConfig":
        """A copy with CLI overrides applied (``None`` leaves a value as it is).

        ``wheels`` keeps the train layout (cars per trainset, wheels per car) and gives
        ``ceil(wheels / wheels_per_trainset)`` trainsets, the last one possibly partial.
        ``horizon_km`` replaces ``run.horizon_km`` (and clears ``run.horizon_years``).
        """
        cfg, done = self, list(self.overrides)
        if wheels is not None:
            n = integer("wheels", wheels, minimum=1, maximum=MAX_WHEELS)
            fl = cfg.fleet
            fl = dataclasses.replace(fl, wheels=n, trainsets=-(-n // fl.wheels_per_trainset))
            cfg = dataclasses.replace(cfg, fleet=fl)
            done.append(("fleet.wheels", n))
        run = cfg.run
        if horizon_km is not None:
            h = positive("horizon_km", horizon_km, maximum=MAX_HORIZON_KM)
            if run.step_km > h:
                raise UserInputError("horizon_km", horizon_km,
                                     f"a mileage >= run.step_km ({run.step_km:g} km)")
            run_steps("horizon_km", horizon_km, h, run.step_km)
            run_end("horizon_km", horizon_km, run.start_date, h, cfg.operation.daily_km)
            run = dataclasses.replace(run, horizon_km=h, horizon_years=None)
            done.append(("run.horizon_km", h))
        if seed is not None:
            run = dataclasses.replace(run, seed=integer("seed", seed, minimum=0, maximum=MAX_SEED))
            done.append(("run.seed", run.seed))
        if threads is not None:
            run = dataclasses.replace(run, threads=integer("threads", threads, minimum=1,
                                                           maximum=os.cpu_count() or 1))
            done.append(("run.threads", run.threads))
        if shard_wheels is not None:
            run = dataclasses.replace(run, shard_wheels=integer("shard_wheels", shard_wheels, minimum=1,
                                                                maximum=MAX_WHEELS))
            done.append(("run.shard_wheels", run.shard_wheels))
        if audit_wheels is not None:
            run = dataclasses.replace(run, audit_wheels=integer("audit_wheels", audit_wheels, minimum=0,
                                                                maximum=MAX_AUDIT_WHEELS))
            done.append(("run.audit_wheels", run.audit_wheels))
        return dataclasses.replace(cfg, run=run, overrides=tuple(done))

    def parquet_metadata(self) -> dict[str, str]:
        """File metadata for outputs of this config (see :mod:`fleetwear.io.parquet`)."""
        return {
            "fleetwear.config": self.toml_text,
            "fleetwear.config_resolved": json.dumps(self.to_toml_dict()),
            "fleetwear.config_name": self.name,
            "fleetwear.seed": str(self.run.seed),
            "fleetwear.overrides": json.dumps(dict(self.overrides)),
            "fleetwear.preset": self.physics.parameters.name,
            "fleetwear.growth_model": self.physics.growth_model,
            "fleetwear.growth_model_kind": growth_model(self.physics.growth_model).kind,
        }

    def to_dict(self) -> dict:
        """A JSON-friendly summary of the resolved config (reports, the CLI's JSON)."""
        d = dataclasses.asdict(self)
        d.pop("toml_text")
        d["physics"]["parameters"] = self.physics.parameters.to_dict()
        return d

    def to_toml_dict(self) -> dict:
        """The resolved config as a complete fleet file: a dict of TOML values.

        Every key is written out (no default is left to the reader), the CLI overrides are
        applied (``fleet.wheels``, ``run.*``), distributions are spec tables, and
        ``physics.parameters`` holds the preset's fields with ``physics.overrides`` already
        applied, so the file needs no preset file to be read again. The table
        ``[resolved]`` keeps ``assumed_defaults_used`` and ``overrides`` (as ``[key, value]``
        pairs). ``config_from_dict(cfg.to_toml_dict())`` (or ``parse_config`` of its
        ``dump_toml``) equals ``cfg`` in every field but ``toml_text`` and ``source``.
        """
        fl, op, mt, ph, rn = self.fleet, self.operation, self.maintenance, self.physics, self.run
        fleet = {"wheels": fl.wheels, "cars_per_trainset": fl.cars_per_trainset,
                 "wheels_per_car": fl.wheels_per_car, "new_diameter_mm": fl.new_diameter_mm,
                 "scrap_diameter_mm": fl.scrap_diameter_mm,
                 "initial_diameter_mm": fl.initial_diameter_mm.to_dict(),
                 "load_n": fl.load_n.to_dict(), "damping_ratio": fl.damping_ratio.to_dict()}
        if fl.car_load_n is not None:
            fleet["car_load_n"] = list(fl.car_load_n)
        if fl.initial_age_km is not None:
            fleet["initial_age_km"] = fl.initial_age_km.to_dict()
        operation = {"daily_km": op.daily_km.to_dict(), "speed_hold_km": op.speed_hold_km,
                     "route_shares": dict(zip(op.route_names, op.route_shares)),
                     "routes": {r.name: {"speeds_kmh": list(r.speeds_kmh), "shares": list(r.shares),
                                         "speed_sd_kmh": r.speed_sd_kmh} for r in op.routes}}
        maintenance = {"threshold_orders": list(mt.threshold_orders), "cut_margin_mm": mt.cut_margin_mm,
                       "residual_roughness_um": mt.residual_roughness_um.to_dict(),
                       "replacement_diameter_mm": mt.replacement_diameter_mm,
                       "watch_level_db": mt.watch_level_db, "watch_share": mt.watch_share}
        for k in ("interval_km", "threshold_db"):
            if getattr(mt, k) is not None:
                maintenance[k] = getattr(mt, k)
        physics = {"preset": ph.preset, "contact_feedback": ph.contact_feedback,
                   "growth_model": ph.growth_model, "overrides": dict(ph.overrides),
                   "tables": dataclasses.asdict(ph.tables), "parameters": ph.parameters.to_dict()}
        run = ({"horizon_years": rn.horizon_years} if rn.horizon_years is not None
               else {"horizon_km": rn.horizon_km})
        run.update(step_km=rn.step_km, window_revolutions=rn.window_revolutions, seed=rn.seed,
                   threads=rn.threads, checkpoint_every=rn.checkpoint_every)
        if rn.shard_wheels is not None:
            run["shard_wheels"] = rn.shard_wheels
        if rn.start_date is not None:
            run["start_date"] = rn.start_date.isoformat()
        if rn.audit_wheels is not None:
            run["audit_wheels"] = rn.audit_wheels
        return {"name": self.name, "description": self.description, "fleet": fleet,
                "operation": operation, "maintenance": maintenance, "physics": physics, "run": run,
                "assumptions": dict(self.assumptions),
                "resolved": {"assumed_defaults_used": list(self.assumed_defaults_used),
                             "overrides": [[k, v] for k, v in self.overrides]}}
