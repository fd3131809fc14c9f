"""The maintenance worklist of a run: the wheels to reprofile soon, at the end of the run.

:func:`final_state` gives each wheel's last row, :func:`worklist` the wheels due (by level,
threshold or interval within ``due_within_km``, sorted by urgency), :func:`worklist_csv_text`
``worklist.csv``. Who is on the list and why: ``docs/outputs.md``, "The worklist".
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..io.schema import list_column
from .workshop import day_iso

"""File name of the worklist written beside a report."""

DEFAULT_DUE_WITHIN_KM = 20000.0
"""Default horizon of the worklist: wheels due within this many km [km]."""

DEFAULT_THRESHOLD_ORDERS = (10, 30)
"""Orders of the level when a run has no parsable config (the config default)."""

FINAL_COLUMNS = ("wheel_id", "step", "distance_km", "distance_since_reprofile_km", "diameter_mm",
                 "polygon_level_db", "dominant_order", "status")

WORKLIST_COLUMNS = ("rank", "trainset", "car", "position", "wheel_id", "due_in_km", "due_in_days",
                    "due_date", "reason", "threshold_level_db", "threshold_db", "distance_since_reprofile_km",
                    "km_to_interval", "diameter_mm", "expected_action", "daily_km")
"""Columns of :func:`worklist` (and of ``worklist.csv``), in order."""


def final_state(result, threshold_orders=DEFAULT_THRESHOLD_ORDERS) -> pd.DataFrame:
    """One row per wheel at its last step: the columns :data:`FINAL_COLUMNS`, plus
    ``threshold_level_db`` (the highest level over ``threshold_orders``) and
    ``threshold_growth_db_per_km`` (its change over the wheel's last step, NaN where that
    step began a new reprofiling cycle or the wheel has one step), from
    ``result.tables["lifecycle"]`` (only the last two steps are converted)."""
    import pyarrow.compute as pc
    t = result.tables["lifecycle"]
    cols = [c for c in FINAL_COLUMNS if c in t.column_names] + ["order_levels_db"]
    if not t.num_rows:
        return pd.DataFrame(columns=list(FINAL_COLUMNS) + ["threshold_level_db",
                                                          "threshold_growth_db_per_km"])
    last = int(pc.max(t["step"]).as_py())
    t = t.filter(pc.greater_equal(t["step"], last - 1)).select(cols)
    lo, hi = (int(threshold_orders[0]), int(threshold_orders[1]))
    levels = list_column(t, "order_levels_db", float)
    df = t.drop_columns(["order_levels_db"]).to_pandas()
    df["threshold_level_db"] = levels[:, lo - 1:hi].max(axis=1) if len(df) else np.zeros(0)
    df = df.sort_values(["wheel_id", "step"], kind="stable")
    g = df.groupby("wheel_id", sort=True)
    prev, fin = g.nth(-2).set_index("wheel_id"), g.nth(-1).set_index("wheel_id")
    prev = prev.reindex(fin.index)
    d_km = fin["distance_since_reprofile_km"] - prev["distance_since_reprofile_km"]
    growth = (fin["threshold_level_db"] - prev["threshold_level_db"]) / d_km.where(d_km > 0)
    fin["threshold_growth_db_per_km"] = growth
    return fin.reset_index()


def _mean_cut_mm(events: pd.DataFrame | None, config) -> float:
    if events is not None and len(events):
        rep = events[events["event"].astype(str) == "reprofile"]
        if len(rep):
            return float((rep["diameter_before_mm"] - rep["diameter_after_mm"]).mean())
    return 2.0 * float(config.maintenance.cut_margin_mm) if config is not None else 0.0


def worklist(final: pd.DataFrame, config, fleet: pd.DataFrame | None = None,
             events: pd.DataFrame | None = None, due_within_km: float = DEFAULT_DUE_WITHIN_KM,
             threshold_db: float | None = None, default_daily_km: float | None = None,
             start_date=None, horizon_km: float | None = None) -> pd.DataFrame:
    """The worklist (see the module docstring) from :func:`final_state` rows.

    ``fleet`` (the sampled fleet, :attr:`FleetResult.fleet`) gives ``trainset``, ``car``,
    ``position`` and the ``daily_km`` for ``due_in_days`` (else ``default_daily_km``);
    ``due_date`` (ISO) is ``start_date`` + (``horizon_km`` + ``due_in_km``) / ``daily_km``
    days: the run's last step is ``horizon_km`` from its start ("" without them);
    ``threshold_db`` replaces the config's ``maintenance.threshold_db`` (a level to check an
    interval-policy fleet against). Returns the rows with :data:`WORKLIST_COLUMNS`.
    """
    df = final.copy()
    if "status" in df.columns:
        df = df[df["status"].astype(str) != "nonfinite"]
    m = config.maintenance if config is not None else None
    limit = threshold_db if threshold_db is not None else (m.threshold_db if m is not None else None)
    interval = m.interval_km if m is not None else None
    n = len(df)
    level = df["threshold_level_db"].to_numpy(dtype=float)
    dsr = df["distance_since_reprofile_km"].to_numpy(dtype=float)
    due = np.full(n, np.inf)
    reasons = [[] for _ in range(n)]
    if limit is not None:
        growth = df["threshold_growth_db_per_km"].to_numpy(dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            to_limit = np.where(level > limit, 0.0,
                                np.where(growth > 0, (limit - level) / growth, np.inf))
        for i in np.flatnonzero(to_limit <= due_within_km):
            reasons[i].append(f"above {limit:g} dB" if level[i] > limit else
                              f"projected to reach {limit:g} dB")
        due = np.minimum(due, to_limit)
    km_to_interval = np.full(n, np.nan)
    if interval is not None:
        km_to_interval = interval - dsr
        for i in np.flatnonzero(km_to_interval <= due_within_km):
            reasons[i].append("interval due")
        due = np.minimum(due, np.maximum(km_to_interval, 0.0))
    df["due_in_km"] = due
    df["km_to_interval"] = km_to_interval
    df["threshold_db"] = np.nan if limit is None else float(limit)
    df["reason"] = ["; ".join(r) for r in reasons]
    df = df[np.isfinite(due) & (due <= due_within_km)]
    if fleet is not None and len(fleet):
        info = fleet.set_index("wheel_id")[["trainset", "car", "position", "daily_km"]]
        df = df.join(info, on="wheel_id")
    else:
        for c in ("trainset", "car", "position"):
            df[c] = pd.NA
        df["daily_km"] = np.nan if default_daily_km is None else float(default_daily_km)
    df["due_in_days"] = df["due_in_km"] / df["daily_km"]
    if start_date is not None and horizon_km is not None:
        at = (float(horizon_km) + df["due_in_km"]) / df["daily_km"]
        df["due_date"] = [day_iso(start_date, d) for d in at]
    else:
        df["due_date"] = ""
    cut = _mean_cut_mm(events, config)
    scrap = config.fleet.scrap_diameter_mm if config is not None else -np.inf
    df["expected_action"] = np.where(df["diameter_mm"] - cut <= scrap, "replace", "reprofile")
    df = df.assign(_neg=-df["threshold_level_db"]).sort_values(["due_in_km", "_neg", "wheel_id"],
                                                               kind="stable")
    df["rank"] = np.arange(1, len(df) + 1)
    return df[list(WORKLIST_COLUMNS)].reset_index(drop=True)


def next_due(final: pd.DataFrame, config) -> tuple[float, int] | None:
    """The km to the next interval reprofiling of any wheel and that wheel's id (None
    without an interval or rows): what an empty worklist says instead."""
    if config is None or config.maintenance.interval_km is None or not len(final):
        return None
    left = config.maintenance.interval_km - final["distance_since_reprofile_km"].to_numpy(dtype=float)
    i = int(np.nanargmin(left))
    return float(left[i]), int(final["wheel_id"].iloc[i])


CSV_DECIMALS = {"due_in_km": 1, "km_to_interval": 1, "distance_since_reprofile_km": 1,
                "due_in_days": 2, "threshold_level_db": 2, "threshold_db": 2, "diameter_mm": 2,
                "daily_km": 1}
"""Decimals of the CSV's float columns (km to 0.1 km, days to 0.01 day, dB and mm to 0.01)."""


def worklist_csv_text(rows: pd.DataFrame) -> str:
    """The worklist as CSV text (UTF-8, a header line, ``.`` decimals, :data:`CSV_DECIMALS`)."""
    return rows.round(CSV_DECIMALS).to_csv(index=False, lineterminator="\n")
