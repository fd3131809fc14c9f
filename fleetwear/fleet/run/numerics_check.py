"""Fleet statistics against immaterial numerics: does a dt 1e-4 shorter, a 5,000 km step or a
doubled probe move the summary's statistics by more than their own Monte Carlo 95 % interval?

:func:`check` runs the fleet of a config in memory once with the defaults and once per variant
of :func:`variants` and returns, per statistic, the defaults' value and 95 % interval
(:func:`fleetwear.fleet.run.metrics.summary_intervals`), and per variant its value and whether it
lies inside; per diameter band the modal order and whether it is one of the defaults' modal
orders. ``docs/wear.md`` §5 quotes it (64 wheels, 100,000 km); ``tests/test_slow_studies.py``
runs it on a small fleet. Its command line, one JSON object on stdout, is
``studies/numerics_check.py``.
"""
from __future__ import annotations

import dataclasses
import warnings

import numpy as np

#: the statistics checked (the summary's names of fleetwear.fleet.run.metrics.METRIC_COLUMNS)
CHECKED = ("reprofilings_per_million_km", "mean_life_km", "polygon_level_mean_db", "polygon_level_p95_db",
           "share_self_excited")


def variants() -> dict:
    """name: keyword arguments of :func:`fleet_statistics` (a change that should not matter)."""
    from ...engine.base import DEFAULT_DT_S
    from ...growth.numerics import GrowthNumerics
    base = GrowthNumerics()
    return {
        "dt 1e-4 shorter": {"dt_s": DEFAULT_DT_S * (1.0 - 1e-4)},
        "step 5,000 km": {"step_km": 5_000.0},
        "probe x 2": {"probe": {"probe_m": 2.0 * base.probe_m, "probe_fraction": 2.0 * base.probe_fraction}},
    }


def fleet_statistics(config, dt_s=None, step_km=None, probe=None) -> tuple[dict, dict, dict]:
    """(metric values, modal order per band, intervals) of one in-memory run of ``config``
    (:func:`fleetwear.fleet.run.metrics.fleet_intervals`)."""
    from ...engine.line import DEFAULT_LINE_METHOD
    from ...growth.numerics import GrowthNumerics
    from .metrics import fleet_intervals
    from .shards import run_shard, shard_layout
    if step_km is not None:
        config = dataclasses.replace(config, run=dataclasses.replace(config.run, step_km=float(step_km)))
    numerics = GrowthNumerics(revolutions=float(config.run.window_revolutions), **(probe or {}))
    spec = shard_layout(config.fleet.wheels, config.fleet.wheels)[0]
    tables = run_shard(config, None, spec, line_method=DEFAULT_LINE_METHOD, numerics=numerics, dt_s=dt_s)["tables"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fleet_intervals(tables["lifecycle"].to_pandas(), tables["events"].to_pandas(), config)


def check(config) -> dict:
    """Every variant of :func:`variants` against the defaults' intervals (see the module docstring)."""
    values, modal, ci = fleet_statistics(config)
    out = {"wheels": config.fleet.wheels, "horizon_km": config.run.horizon_km,
           "defaults": {k: values[k] for k in CHECKED}, "interval_95": {k: ci["metrics"][k] for k in CHECKED},
           "modal_order": modal, "modal_orders_95": ci["modal_order_by_diameter_band"], "variants": {}}
    for name, kw in variants().items():
        v, m, _ = fleet_statistics(config, **kw)
        inside = {}
        for k in CHECKED:
            lo, hi = ci["metrics"][k]
            inside[k] = bool(lo is not None and np.isfinite(v[k]) and lo <= v[k] <= hi) or \
                (lo is None and not np.isfinite(v[k]))
        modal_ok = {b: (o is None and not ci["modal_order_by_diameter_band"].get(b)) or
                    o in ci["modal_order_by_diameter_band"].get(b, []) for b, o in m.items()}
        out["variants"][name] = {"values": {k: v[k] for k in CHECKED}, "inside": inside, "modal_order": m,
                                 "modal_inside": modal_ok,
                                 "all_inside": all(inside.values()) and all(modal_ok.values())}
    return out
