"""What a policy decision weighs: the fleet outputs of one run (:func:`fleet_outputs`), its
cost (:func:`policy_cost`) and its constraints (:func:`constraint_violations`)."""
from __future__ import annotations

import numpy as np

OUTPUTS = ("p95_level_db", "reprofilings_per_million_km", "replacements_per_million_km",
           "mean_life_years", "diameter_lost_mm_per_million_km", "min_diameter_mm")
"""The fleet outputs of a run, per wheel position where a rate:

* ``p95_level_db`` – 95th percentile of the dominant order's level over all wheel-steps
  [dB re 1 µm];
* ``reprofilings_per_million_km``, ``replacements_per_million_km`` – events per wheel
  position and 10⁶ km [1/10⁶ km];
* ``mean_life_years`` – the summary's mean wheel life [years] (extrapolated where not
  observed, see :mod:`fleetwear.fleet.run.summary`);
* ``diameter_lost_mm_per_million_km`` – diameter lost to wear and cuts per wheel position
  and 10⁶ km [mm/10⁶ km];
* ``min_diameter_mm`` – the smallest diameter any wheel reached [mm].
"""


def fleet_outputs(result) -> dict:
    """:data:`OUTPUTS` of a :class:`~fleetwear.fleet.run.result.FleetResult`."""
    s = result.summary
    lc = result.tables["lifecycle"].select(["wheel_id", "step", "diameter_mm", "event"]).to_pandas()
    lc = lc.sort_values(["wheel_id", "step"])
    d = lc["diameter_mm"].to_numpy(dtype=float)
    start = result.fleet.set_index("wheel_id")["diameter_mm"].reindex(lc["wheel_id"]).to_numpy(dtype=float)
    first = np.r_[True, lc["wheel_id"].to_numpy()[1:] != lc["wheel_id"].to_numpy()[:-1]]
    before = np.where(first, start, np.r_[np.nan, d[:-1]])
    replaced = (lc["event"].astype(str) == "replace").to_numpy()
    drop = np.where(replaced, 0.0, before - d)          # a new wheel's jump up is not a loss
    fleet_mkm = s.wheels * s.horizon_km / 1e6 if s.wheels and s.horizon_km else np.nan
    return {
        "p95_level_db": s.polygon_level_db.get("p95"),
        "reprofilings_per_million_km": s.reprofilings_per_wheel_per_million_km,
        "replacements_per_million_km": s.replacements_per_wheel_per_million_km,
        "mean_life_years": s.mean_wheel_life_years,
        "diameter_lost_mm_per_million_km": float(np.nansum(np.clip(drop, 0.0, None)) / fleet_mkm),
        "min_diameter_mm": float(np.nanmin(d)) if d.size else None,
    }


def policy_cost(outputs: dict, cost: dict) -> float:
    """Cost per wheel position and 10⁶ km: ``per_reprofiling`` × reprofilings +
    ``per_replacement`` × replacements + ``per_mm_diameter`` × mm of diameter lost (each a
    rate per 10⁶ km; an unset price counts 0)."""
    return float(cost.get("per_reprofiling", 0.0) * (outputs["reprofilings_per_million_km"] or 0.0)
                 + cost.get("per_replacement", 0.0) * (outputs["replacements_per_million_km"] or 0.0)
                 + cost.get("per_mm_diameter", 0.0) * (outputs["diameter_lost_mm_per_million_km"] or 0.0))


def constraint_violations(outputs: dict, constraints: dict) -> list[float]:
    """One value per constraint, > 0 by how much it is broken, <= 0 when it holds (Optuna's
    convention); a missing output counts as broken."""
    out = []
    for key, limit in constraints.items():
        if key == "p95_level_db_max":
            v = outputs.get("p95_level_db")
            out.append(np.inf if v is None else v - limit)
        elif key == "min_diameter_mm":
            v = outputs.get("min_diameter_mm")
            out.append(np.inf if v is None else limit - v)
        elif key == "reprofilings_per_million_km_max":
            v = outputs.get("reprofilings_per_million_km")
            out.append(np.inf if v is None else v - limit)
    return [float(v) for v in out]


def run_outputs(config) -> dict:
    """The outputs of an in-memory fleet run of ``config`` (what a trial or a sample costs)."""
    import warnings

    from ..fleet.run.simulate import run_fleet
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Taichi already runs")
        return fleet_outputs(run_fleet(config, None, progress=False))


class FleetPoint:
    """``evaluate_values`` of a fleet: the outputs of a run of ``config`` at a point of a
    space (a class, not a closure, so that Dask can send it to the workers)."""

    def __init__(self, config):
        self.config = config

    def __call__(self, values: dict) -> dict:
        from .space import with_values
        return run_outputs(with_values(self.config, values))
