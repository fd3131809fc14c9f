"""fleetwear: fleet-scale prediction of polygonal wear of high-speed train wheels.

Physics after Dong & Cao (2022), Machines 10(8), 608, doi:10.3390/machines10080608 (departures:
``docs/model.md``). The API (:mod:`fleetwear.api`, ``docs/api.md``), imported on first use::

    import fleetwear
    result = fleetwear.run(fleetwear.load_config("configs/crh3-fleet.toml", wheels=64))
    result.lifecycle, result.events, result.summary.to_dict()
"""
from ._version import CITATION, __version__  # noqa: F401

API_NAMES = ("init", "load_config", "run", "load_run", "report", "report_files", "compare", "unlike_runs",
             "optimise", "sensitivity", "study_space", "measured_start", "validate_growth", "FleetConfig",
             "FleetResult", "FleetSummary", "stability", "hopf", "simulate", "evolve", "validate", "bifurcation",
             "growth_map", "paper", "calibrate", "demo")
"""The public API, defined in :mod:`fleetwear.api`: the one list both ``__all__`` derive from."""

__all__ = ["__version__", "CITATION", *API_NAMES]


def __getattr__(name):
    if name in API_NAMES:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(API_NAMES))
