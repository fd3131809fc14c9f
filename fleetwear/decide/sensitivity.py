"""Global sensitivity of the fleet outputs (``fleetwear sensitivity``): Sobol first-order and
total indices with bootstrap confidence intervals, by SALib (Saltelli's sampling,
``SALib.sample.sobol.sample``; ``SALib.analyze.sobol.analyze``).

The space file's ``[parameters]`` are the inputs, each uniform between its bounds; every
sample point is a fleet run of the config with those values (the same seed for all, so the
indices measure the inputs, not the Monte Carlo noise of a new fleet). ``N`` base samples
(``sobol.samples``, a power of 2) give ``N (D + 2)`` runs for D inputs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .evaluate import OUTPUTS, FleetPoint
from .space import Space, check_space_on

SENSITIVITY_OUTPUTS = ("p95_level_db", "reprofilings_per_million_km", "mean_life_years")
"""Outputs analysed by default (any of :data:`fleetwear.decide.evaluate.OUTPUTS` can be named
in ``sobol.outputs``)."""

CONF_LEVEL = 0.95
"""Level of the bootstrap confidence intervals."""


@dataclass
class Sensitivity:
    """The indices (one row per output and input) and the evaluated sample points."""

    indices: pd.DataFrame     # output, parameter, S1, S1_conf, ST, ST_conf
    samples: pd.DataFrame     # one row per run: the inputs and the outputs
    notes: list


def problem_of(space: Space) -> dict:
    """The SALib problem of ``space``'s parameters."""
    return {"num_vars": len(space.parameters), "names": space.names,
            "bounds": [[p.low, p.high] for p in space.parameters]}


def sobol_indices(space: Space, evaluate_values, outputs, client=None, on_sample=None) -> Sensitivity:
    """Sample ``space`` (Saltelli), evaluate each point with ``evaluate_values(values) ->
    {output: value}`` (in parallel on a Dask ``client`` when given) and analyse every output."""
    from SALib.analyze import sobol as analyze
    from SALib.sample import sobol as sample
    problem = problem_of(space)
    X = sample.sample(problem, space.samples, calc_second_order=False, seed=space.seed)
    points = [dict(zip(space.names, map(float, x))) for x in X]
    if client is None:
        results = []
        for v in points:
            results.append(evaluate_values(v))
            if on_sample is not None:
                on_sample()
    else:
        results = client.gather([client.submit(evaluate_values, v, pure=False) for v in points])
    samples = pd.DataFrame([{**v, **r} for v, r in zip(points, results)])
    rows, notes = [], []
    for out in outputs:
        y = samples[out].to_numpy(dtype=float)
        if not np.isfinite(y).all():
            notes.append(f"{out}: {int((~np.isfinite(y)).sum())} of {y.size} runs have no value; not analysed")
            continue
        if np.ptp(y) == 0:
            notes.append(f"{out}: the same in every run ({y[0]:g}); its indices are 0")
            rows += [{"output": out, "parameter": n, "S1": 0.0, "S1_conf": 0.0, "ST": 0.0, "ST_conf": 0.0}
                     for n in space.names]
            continue
        s = analyze.analyze(problem, y, calc_second_order=False, num_resamples=space.resamples,
                            conf_level=CONF_LEVEL, seed=space.seed)
        rows += [{"output": out, "parameter": n, "S1": float(s["S1"][i]), "S1_conf": float(s["S1_conf"][i]),
                  "ST": float(s["ST"][i]), "ST_conf": float(s["ST_conf"][i])} for i, n in enumerate(space.names)]
    return Sensitivity(indices=pd.DataFrame(rows, columns=["output", "parameter", "S1", "S1_conf", "ST",
                                                           "ST_conf"]), samples=samples, notes=notes)


def fleet_sensitivity(config, space: Space, client=None, on_sample=None) -> Sensitivity:
    """:func:`sobol_indices` over fleet runs of ``config`` for ``space.outputs`` (default
    :data:`SENSITIVITY_OUTPUTS`)."""
    check_space_on(config, space)
    outputs = space.outputs or SENSITIVITY_OUTPUTS
    return sobol_indices(space, FleetPoint(config), outputs, client=client, on_sample=on_sample)


def runs_needed(space: Space) -> int:
    """Fleet runs a sensitivity study of ``space`` takes: N (D + 2)."""
    return space.samples * (len(space.parameters) + 2)


__all__ = ["OUTPUTS", "SENSITIVITY_OUTPUTS", "Sensitivity", "sobol_indices", "fleet_sensitivity", "runs_needed"]
