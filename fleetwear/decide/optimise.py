"""Search the maintenance policy (``fleetwear optimise``), each trial a fleet run.

:func:`optimise_policy` / :func:`search` minimise a space file's ``[cost]`` subject to its
``[constraints]``, with common random numbers (every trial keeps the seed), by Optuna's TPE or
``scipy.optimize.minimize_scalar``; :func:`best_config` and :func:`trials_table` give the result.
The methods and the files: ``docs/optimise.md``, "Policy search".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .evaluate import OUTPUTS, FleetPoint, constraint_violations, policy_cost
from .space import Space, check_space_on, with_values

PENALTY = 1e6
"""Cost added per unit of constraint violation in the ``scipy`` search."""


@dataclass
class Optimisation:
    """The trials of a search and its best feasible point."""

    trials: pd.DataFrame      # one row per trial: number, the parameters, OUTPUTS, cost, feasible
    best: dict | None         # the best feasible trial's parameter values (None: none feasible)
    method: str
    space: Space

    @property
    def best_cost(self) -> float | None:
        ok = self.trials[self.trials["feasible"]]
        return None if ok.empty else float(ok["cost"].min())

    def pareto(self) -> pd.DataFrame:
        """The trials no other trial beats in both cost and p95 level (lower is better)."""
        t = self.trials.dropna(subset=["cost", "p95_level_db"]).sort_values(["cost", "p95_level_db"])
        best, keep = math.inf, []
        for i, r in t.iterrows():
            if r["p95_level_db"] < best:
                keep.append(i)
                best = r["p95_level_db"]
        return t.loc[keep]


def search(space: Space, evaluate_values, client=None, on_trial=None) -> Optimisation:
    """Minimise the cost over ``space``; ``evaluate_values(values) -> outputs`` evaluates one
    point (a dict of parameter values; :func:`optimise` makes it a fleet run). ``on_trial()``
    is called after each trial (a progress bar)."""
    method = space.method if space.method != "auto" else ("scipy" if len(space.parameters) == 1 else "tpe")
    rows = []

    def record(values, outputs):
        v = constraint_violations(outputs, space.constraints)
        cost = policy_cost(outputs, space.cost)
        rows.append({"number": len(rows), **values, **{k: outputs.get(k) for k in OUTPUTS},
                     "cost": cost, "feasible": all(x <= 0 for x in v), "violation": float(sum(max(x, 0.0) for x in v))})
        if on_trial is not None:
            on_trial()
        return cost, v

    if method == "scipy":
        _scipy_search(space, evaluate_values, record)
    else:
        _tpe_search(space, evaluate_values, record, client)
    trials = pd.DataFrame(rows)
    ok = trials[trials["feasible"]]
    best = None if ok.empty else {p.key: ok.loc[ok["cost"].idxmin(), p.key] for p in space.parameters}
    return Optimisation(trials=trials, best=best, method=method, space=space)


def _value(p, x):
    return int(round(x)) if p.integer else float(x)


def _scipy_search(space, evaluate_values, record):
    from scipy.optimize import minimize_scalar
    p = space.parameters[0]
    lo, hi = (math.log(p.low), math.log(p.high)) if p.log else (p.low, p.high)

    def f(x):
        values = {p.key: _value(p, math.exp(x) if p.log else x)}
        cost, v = record(values, evaluate_values(values))
        return cost + PENALTY * sum(max(x, 0.0) for x in v)
    minimize_scalar(f, bounds=(lo, hi), method="bounded",
                    options={"maxiter": space.trials, "xatol": 1e-4 * (hi - lo)})


def _tpe_search(space, evaluate_values, record, client):
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=space.seed)     # constraints: Trial.set_constraint below
    study = optuna.create_study(direction="minimize", sampler=sampler)
    batch = 1 if client is None else max(1, len(client.scheduler_info().get("workers", {})))
    done = 0
    while done < space.trials:
        asked = [study.ask() for _ in range(min(batch, space.trials - done))]
        points = [{p.key: (t.suggest_int(p.key, int(p.low), int(p.high), log=p.log) if p.integer
                           else t.suggest_float(p.key, p.low, p.high, log=p.log)) for p in space.parameters}
                  for t in asked]
        if client is None:
            outputs = [evaluate_values(v) for v in points]
        else:
            outputs = client.gather([client.submit(evaluate_values, v, pure=False) for v in points])
        for t, values, out in zip(asked, points, outputs):
            cost, v = record(values, out)
            for key, value in zip(space.constraints, v):
                t.set_constraint(key, value)           # > 0: broken (TPE prefers feasible trials)
            study.tell(t, cost)
        done += len(asked)


def optimise_policy(config, space: Space, client=None, on_trial=None) -> Optimisation:
    """:func:`search` over fleet runs of ``config`` (checked first: every bound must give a valid
    config)."""
    check_space_on(config, space)
    return search(space, FleetPoint(config), client=client, on_trial=on_trial)


def best_config(config, opt: Optimisation):
    """``config`` with the best feasible policy; None if no trial was feasible."""
    return None if opt.best is None else with_values(config, opt.best)


def trials_table(opt: Optimisation):
    """The trials as a pyarrow Table of an explicit schema (``trials.parquet``)."""
    import pyarrow as pa
    fields = [pa.field("number", pa.int32(), nullable=False)]
    fields += [pa.field(p.key, pa.float64(), nullable=False) for p in opt.space.parameters]
    fields += [pa.field(k, pa.float64()) for k in OUTPUTS]
    fields += [pa.field("cost", pa.float64(), nullable=False), pa.field("feasible", pa.bool_(), nullable=False),
               pa.field("violation", pa.float64(), nullable=False)]
    schema = pa.schema(fields)
    t = opt.trials
    arrays = [pa.array(np.asarray(t[f.name], dtype=object if f.nullable else None).tolist()
                       if f.nullable else t[f.name].to_numpy(), type=f.type) for f in schema]
    return pa.Table.from_arrays(arrays, schema=schema)
