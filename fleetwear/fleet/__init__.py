"""The fleet simulator's inputs: the fleet config (TOML) and Monte Carlo sampling.

See ``docs/config.md`` for the file format. The dynamics live in :mod:`fleetwear.engine`;
outputs are written with :mod:`fleetwear.io.parquet`.
"""
from .config import (ASSUMED_DEFAULTS, DISTRIBUTIONS, MAX_ORDER, SHARE_TOLERANCE, AssumedDefault,
                     Distribution, FleetConfig, FleetSection, MaintenanceSection,
                     OperationSection, PhysicsSection, RouteConfig, RunSection, config_from_dict,
                     load_config, parse_config, parse_distribution)
from .sampling import (FleetSample, draw_residual_profile, draw_step_speeds, make_rng,
                       sample_distribution, sample_fleet)

__all__ = [
    "ASSUMED_DEFAULTS", "DISTRIBUTIONS", "MAX_ORDER", "SHARE_TOLERANCE", "AssumedDefault",
    "Distribution", "FleetConfig", "FleetSection", "MaintenanceSection", "OperationSection",
    "PhysicsSection", "RouteConfig", "RunSection", "config_from_dict", "load_config", "parse_config",
    "parse_distribution", "FleetSample", "draw_residual_profile", "draw_step_speeds",
    "make_rng", "sample_distribution", "sample_fleet",
]
