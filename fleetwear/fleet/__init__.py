"""The fleet: its config (:mod:`.config`, the TOML file of ``docs/config.md``) and its run
(:mod:`.run`: sampling, shards, steps, maintenance, the run directory, the summary), behind
this one façade; the run's names load on first use (``run_fleet``, ``FleetResult``, ``RunDir``).
"""
from .config import (ASSUMED_DEFAULTS, DISTRIBUTIONS, MAX_ORDER, SHARE_TOLERANCE, AssumedDefault,
                     Distribution, FleetConfig, FleetSection, MaintenanceSection,
                     OperationSection, PhysicsSection, RouteConfig, RunSection, config_from_dict,
                     load_config, parse_config, parse_distribution)
from .run.sampling import (FleetSample, draw_residual_profile, draw_step_speeds, make_rng,
                           sample_distribution, sample_fleet)

__all__ = [
    "ASSUMED_DEFAULTS", "DISTRIBUTIONS", "MAX_ORDER", "SHARE_TOLERANCE", "AssumedDefault",
    "Distribution", "FleetConfig", "FleetSection", "MaintenanceSection", "OperationSection",
    "PhysicsSection", "RouteConfig", "RunSection", "config_from_dict", "load_config", "parse_config",
    "parse_distribution", "FleetSample", "draw_residual_profile", "draw_step_speeds",
    "make_rng", "sample_distribution", "sample_fleet", "run_fleet", "FleetResult", "FleetSummary", "RunDir",
]

_RUN_NAMES = {"run_fleet": "simulate", "FleetResult": "result", "FleetSummary": "result", "RunDir": "rundir"}


def __getattr__(name):
    if name in _RUN_NAMES:
        import importlib
        return getattr(importlib.import_module(f".run.{_RUN_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

