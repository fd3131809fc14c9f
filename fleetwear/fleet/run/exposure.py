"""How long wheels run with a polygon above a level, and the level at a distance since reprofiling.

:func:`polygon_exposure` gives the summary's two measures that do not grow with the horizon, from
:func:`step_levels` (a step's level, linear in dB from its start to its end before maintenance),
:func:`row_km_above` and :func:`at_distance`. How a step's level is read from the tables:
``docs/outputs.md``, "Polygon exposure".
"""
from __future__ import annotations

import numpy as np
import pandas as pd

LEVEL_DISTANCE_KM = 10_000.0
"""Distance since reprofiling at which :func:`level_at_distance` reads the level [km]: one
default step after a reprofiling, reached under every shipped policy."""


def step_levels(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None):
    """Per lifecycle row (in the frame's order): the level at the start of its step and at
    its end before maintenance [dB re 1 µm] (see the module docstring)."""
    lc = lifecycle_df
    wid = lc["wheel_id"].to_numpy(dtype=np.int64)
    step = lc["step"].to_numpy(dtype=np.int64)
    level = lc["polygon_level_db"].to_numpy(dtype=float)
    end = level.copy()
    if events_df is not None and len(events_df):
        # the level before the cut; a wheel has at most one event per step
        before = events_df.groupby(["wheel_id", "step"], sort=False)["polygon_level_db"].first()
        key = pd.MultiIndex.from_arrays([wid, step])
        pre = before.reindex(key).to_numpy(dtype=float)
        end = np.where(np.isfinite(pre), pre, end)
    order = np.lexsort((step, wid))
    start = np.empty_like(end)
    w, lv, en = wid[order], level[order], end[order]
    first = np.r_[True, w[1:] != w[:-1]]
    prev = np.r_[np.nan, lv[:-1]]
    start[order] = np.where(first, en, prev)
    return start, end


def km_above(start_db, end_db, level_db: float, step_km: float) -> np.ndarray:
    """km of a step of ``step_km`` [km] run above ``level_db`` [dB], the level linear in dB
    from ``start_db`` to ``end_db`` over the step (NaN levels: 0 km)."""
    a, b = np.asarray(start_db, dtype=float), np.asarray(end_db, dtype=float)
    hi, lo = np.fmax(a, b), np.fmin(a, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        part = np.where(hi - lo > 0, (hi - level_db) / (hi - lo), 0.0)
    frac = np.where(lo >= level_db, 1.0, np.where(hi > level_db, np.clip(part, 0.0, 1.0), 0.0))
    return np.where(np.isfinite(a) & np.isfinite(b), frac, 0.0) * float(step_km)


def row_km_above(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None, level_db: float,
                 step_km: float) -> np.ndarray:
    """Per lifecycle row: the km its wheel ran above ``level_db`` during the row's step."""
    start, end = step_levels(lifecycle_df, events_df)
    return km_above(start, end, level_db, step_km)


def at_distance(lifecycle_df: pd.DataFrame, step_km: float,
                distance_km: float = LEVEL_DISTANCE_KM) -> np.ndarray:
    """Per lifecycle row: whether its distance since reprofiling is ``distance_km`` to within
    half a step, ``[distance_km − step_km/2, distance_km + step_km/2)``."""
    d = lifecycle_df["distance_since_reprofile_km"].to_numpy(dtype=float)
    return (d >= distance_km - 0.5 * step_km) & (d < distance_km + 0.5 * step_km)


def polygon_exposure(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None, config) -> dict:
    """The summary's ``polygon_exposure``: ``share_km_above_watch``, the share of the wheel-km
    run above ``watch_level_db`` (``maintenance.watch_level_db``; :func:`row_km_above`), and
    ``level_at_distance_db``, the mean ``polygon_level_db`` of the rows ``distance_km``
    (:data:`LEVEL_DISTANCE_KM`, within half a step; :func:`at_distance`) since their
    reprofiling. None where the run has no such rows."""
    lc = lifecycle_df
    level_db, step = float(config.maintenance.watch_level_db), float(config.run.step_km)
    out = {"watch_level_db": level_db, "share_km_above_watch": None,
           "distance_km": LEVEL_DISTANCE_KM, "level_at_distance_db": None}
    if not len(lc):
        return out
    share = float(row_km_above(lc, events_df, level_db, step).sum() / (len(lc) * step))
    out["share_km_above_watch"] = share if np.isfinite(share) else None
    level = lc["polygon_level_db"].to_numpy(dtype=float)
    sel = at_distance(lc, step) & np.isfinite(level)
    out["level_at_distance_db"] = float(level[sel].mean()) if sel.any() else None
    return out
