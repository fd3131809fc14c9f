"""Fleet configuration: a TOML file, checked completely when it is loaded.

:func:`load_config` reads a fleet file (see ``docs/config.md`` for every key) and returns
an immutable :class:`FleetConfig`. Units are in the key and field names (``_mm``, ``_n``,
``_km``, ``_kmh``, ``_db``, ``_um``). Every problem raises :class:`UserInputError` whose
``where`` is the full key path, e.g. ``operation.routes.beijing-shanghai.shares``::

    operation.routes.beijing-shanghai.shares: got [0.8, 0.15], expected shares that sum
    to 1 (they sum to 0.95; tolerance 1e-06)

Defaults that no checked source supports are listed, with the reason, in
:data:`ASSUMED_DEFAULTS`; :attr:`FleetConfig.assumed_defaults_used` says which of them a
given file relies on.

This module gathers the public names of the modules the config is made of:

* :mod:`fleetwear.fleet.schema` - the dataclasses (:class:`FleetConfig` and its sections),
  :meth:`FleetConfig.with_overrides`, :meth:`FleetConfig.to_toml_dict`;
* :mod:`fleetwear.fleet.defaults` - the table of defaults :data:`DEFAULTS` (from which
  :data:`ASSUMED_DEFAULTS` is derived) and the constants;
* :mod:`fleetwear.fleet.loader` - :func:`load_config`, :func:`parse_config`,
  :func:`config_from_dict` and the section parsers;
* :mod:`fleetwear.fleet.distributions` - :class:`Distribution`, :func:`parse_distribution`;
* :mod:`fleetwear.fleet.checks` - the one-line value checks.
"""
from ..physics.wheel import DIAMETER_RANGE_MM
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
