"""Fleet configuration: a TOML file, checked completely when it is loaded.

:func:`load_config` reads a fleet file and returns an immutable :class:`FleetConfig`; every
problem raises :class:`~fleetwear.errors.UserInputError` naming the full key path, and
:data:`ASSUMED_DEFAULTS` lists the unsourced defaults. This module gathers the public names of
``schema``, ``defaults``, ``loader``, ``distributions`` and ``checks``. Every key, the
errors and those modules: ``docs/config.md``.
"""
from ...physics.wheel import DIAMETER_RANGE_MM
from .defaults import (ASSUMED_DEFAULTS, DEFAULT_CARS_PER_TRAINSET, DEFAULT_CHECKPOINT_EVERY,
                       DEFAULT_ROUTE_NAME, DEFAULT_SPEED_KMH, DEFAULT_WHEELS_PER_CAR, DEFAULTS,
                       MAX_ORDER, OVERRIDE_KEYS, SHARE_TOLERANCE, AssumedDefault,
                       Default)
from .distributions import DISTRIBUTIONS, Distribution, parse_distribution
from .loader import config_from_dict, load_config, parse_config
from .schema import (FleetConfig, FleetSection, MaintenanceSection, OperationSection, PhysicsSection,
                     RouteConfig, RunSection)

__all__ = [
    "ASSUMED_DEFAULTS", "DEFAULTS", "DEFAULT_CARS_PER_TRAINSET", "DEFAULT_CHECKPOINT_EVERY",
    "DEFAULT_ROUTE_NAME", "DEFAULT_SPEED_KMH", "DEFAULT_WHEELS_PER_CAR", "DIAMETER_RANGE_MM",
    "DISTRIBUTIONS", "MAX_ORDER", "OVERRIDE_KEYS", "SHARE_TOLERANCE",
    "AssumedDefault", "Default", "Distribution", "FleetConfig", "FleetSection",
    "MaintenanceSection", "OperationSection", "PhysicsSection", "RouteConfig", "RunSection",
    "config_from_dict", "load_config", "parse_config", "parse_distribution",
]
