"""Fleet-level summary of a run (``summary.json``): pure pandas / NumPy post-processing.

:func:`summarise` turns a run's lifecycle and events tables into a JSON-ready dict;
:func:`field_check` and :func:`wheel_lives` compute two of its entries, :func:`write_summary`
and :func:`read_summary` store it. What every entry means, and the *Field check* and *Wheel
life* rules: ``docs/outputs.md``, ``summary.json``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import exposure

FIELD_SPEED_TOLERANCE_KMH = 5.0
"""Half-width of the speed window of the field check [km/h]."""

FIELD_DIAMETER_TOLERANCE_MM = 10.0
"""Half-width of the diameter window of the field check [mm]."""

DIAMETER_BAND_MM = 20.0  # width of the diameter bands of ``dominant_order_by_diameter_band`` [mm]

SUMMARY_KEYS = ("config_name", "growth_model", "growth_model_kind", "wheels", "horizon_km",
                "reprofilings_per_wheel_per_million_km", "replacements_per_wheel_per_million_km", "mean_wheel_life_km",
                "mean_wheel_life_years", "share_self_excited", "dominant_order_by_diameter_band", "field_check",
                "polygon_level_db", "wall_time_s", "nonfinite_wheels")
"""Keys every summary has (more may follow)."""

LIFECYCLE_COLUMNS = ("wheel_id", "step", "distance_since_reprofile_km", "diameter_mm",
                     "speed_kmh", "self_excited", "frequency_hz", "dominant_order",
                     "polygon_level_db", "event")
"""Lifecycle columns :func:`summarise` reads (read only these from a big file)."""


def _num(x):
    """A JSON-safe number: Python float/int, NaN/inf -> None."""
    if x is None or isinstance(x, (bool, np.bool_)):
        return None if x is None else bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    return float(x) if math.isfinite(float(x)) else None


def _is(col, value: str) -> np.ndarray:
    return np.array(pd.Series(col).astype(str) == value, dtype=bool)   # a str / categorical column


def diameter_bands(scrap_mm: float, new_mm: float, width_mm: float = DIAMETER_BAND_MM):
    """Edges and labels of the diameter bands, from ``scrap_mm`` to ``new_mm`` [mm]."""
    edges = list(np.arange(scrap_mm, new_mm, width_mm))
    if not edges or edges[-1] < new_mm:
        edges.append(new_mm)
    if len(edges) >= 3 and edges[-1] - edges[-2] < 1e-9:
        edges.pop(-2)
    edges = np.asarray(edges, dtype=float)
    labels = [f"{lo:g}-{hi:g}" for lo, hi in zip(edges[:-1], edges[1:])]
    return edges, labels


def modal_order(orders) -> int | None:
    """Most frequent value of an integer array (ties to the lowest); None if empty."""
    o = np.asarray(orders, dtype=np.int64)
    if o.size == 0:
        return None
    lo = int(o.min())
    return int(np.argmax(np.bincount(o - lo)) + lo)


def field_check(lifecycle_df: pd.DataFrame, field_cases_df: pd.DataFrame | None,
                speed_tol_kmh: float = FIELD_SPEED_TOLERANCE_KMH,
                diameter_tol_mm: float = FIELD_DIAMETER_TOLERANCE_MM) -> dict:
    """Compare the modal dominant order of matching self-excited rows with each field case.

    See the module docstring. Returns ``{"cases": [...], "all_ok": bool, "tolerance": ...}``;
    each case has ``case``, ``diameter_mm``, ``speed_kmh``, ``expected_order`` (an int, or
    ``[low, high]`` for a range), ``order_low``, ``order_high``, ``modal_order``, ``rows``, ``ok``.
    """
    out = {"cases": [], "all_ok": False,
           "tolerance": {"speed_kmh": speed_tol_kmh, "diameter_mm": diameter_tol_mm}}
    if field_cases_df is None or len(field_cases_df) == 0:
        return out
    se = lifecycle_df["self_excited"].to_numpy(dtype=bool)
    speed = lifecycle_df["speed_kmh"].to_numpy(dtype=float)[se]
    diam = lifecycle_df["diameter_mm"].to_numpy(dtype=float)[se]
    # nullable column (null where not self-excited): float with NaN in pandas, whatever the backend
    order = lifecycle_df["dominant_order"].to_numpy(dtype=float, na_value=np.nan)[se]
    for i, case in field_cases_df.reset_index(drop=True).iterrows():
        v, d = float(case["speed_kmh"]), float(case["diameter_mm"])
        lo, hi = int(case["order_low"]), int(case["order_high"])
        sel = (np.abs(speed - v) <= speed_tol_kmh) & (np.abs(diam - d) <= diameter_tol_mm) & (order >= 1)
        m = modal_order(order[sel])
        out["cases"].append({
            "case": str(case["case"]) if "case" in case else f"case {i + 1}",
            "diameter_mm": d, "speed_kmh": v,
            "expected_order": lo if lo == hi else [lo, hi], "order_low": lo, "order_high": hi,
            "modal_order": m, "rows": int(sel.sum()),
            "ok": bool(m is not None and lo <= m <= hi),
        })
    out["all_ok"] = all(c["ok"] for c in out["cases"])
    return out


def _daily_km_per_wheel(lifecycle_df, config, wheel_ids, daily_km):
    """Daily km of each wheel id in ``wheel_ids`` (see the module docstring) and its source."""
    if "daily_km" in lifecycle_df.columns:
        per = lifecycle_df.groupby("wheel_id")["daily_km"].mean()
        return per.reindex(wheel_ids).to_numpy(dtype=float), "lifecycle column daily_km"
    if daily_km is not None:
        if isinstance(daily_km, (dict, pd.Series)):
            s = pd.Series(daily_km)
            return s.reindex(wheel_ids).to_numpy(dtype=float), "argument daily_km"
        arr = np.asarray(daily_km, dtype=float)
        if arr.ndim == 0:
            return np.full(len(wheel_ids), float(arr)), "argument daily_km"
        return arr[np.asarray(wheel_ids, dtype=np.int64)], "argument daily_km"
    return (np.full(len(wheel_ids), config.operation.daily_km.expected_value()),
            "E[operation.daily_km]")


def wheel_lives(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None, config,
                daily_km=None) -> tuple[pd.DataFrame, dict]:
    """Life of every physical wheel seen in the run (see *Wheel life* in the module docstring).

    Returns
    -------
    lives : pandas.DataFrame
        One row per wheel: ``wheel_id``, ``segment`` (0 = present at the start, k = installed
        at the k-th replacement), ``install_km``, ``end_km`` (positions along the run, may be
        extrapolated, the start one negative), ``life_km``, ``life_years``, ``daily_km``,
        ``observed_install``, ``observed_replacement`` (bool), ``rate_mm_per_km``.
    basis : dict
        ``wheels`` (= ``positions`` + ``fitted_in_run``, the wheels fitted at replacements),
        ``fully_observed``, ``fleet_rate_mm_per_100000_km``, ``daily_km_source``.
    """
    step_km = float(config.run.step_km)
    new_mm, scrap_mm = float(config.fleet.new_diameter_mm), float(config.fleet.scrap_diameter_mm)
    df = lifecycle_df[["wheel_id", "step", "diameter_mm", "event"]].copy()
    df["wheel_id"] = df["wheel_id"].astype(np.int64)
    df["step"] = df["step"].astype(np.int64)
    df = df.sort_values(["wheel_id", "step"], kind="stable").reset_index(drop=True)
    repl = _is(df["event"], "replace")
    if events_df is not None and len(events_df):
        ev = events_df[_is(events_df["event"], "replace")]
        if len(ev):
            span = int(max(df["step"].max(), ev["step"].max())) + 1
            key = df["wheel_id"].to_numpy() * span + df["step"].to_numpy()
            ev_key = ev["wheel_id"].to_numpy(dtype=np.int64) * span + ev["step"].to_numpy(dtype=np.int64)
            repl |= np.isin(key, ev_key)
    df["repl"] = repl
    wid = df["wheel_id"].to_numpy()
    d = df["diameter_mm"].to_numpy(dtype=float)
    st = df["step"].to_numpy()
    x = (st + 1) * step_km
    same = np.r_[False, wid[1:] == wid[:-1]]            # row has a predecessor of its wheel
    valid = same & ~repl                               # a step the same physical wheel ran
    loss = np.where(valid, np.r_[0.0, d[:-1] - d[1:]], 0.0)
    km = np.where(valid, np.r_[0.0, (st[1:] - st[:-1]) * step_km], 0.0)
    per_loss = pd.Series(loss).groupby(wid).sum()
    per_km = pd.Series(km).groupby(wid).sum()
    fleet_rate = float(per_loss.sum() / per_km.sum()) if per_km.sum() > 0 else math.nan
    rate_w = (per_loss / per_km.where(per_km > 0)).where(lambda r: r > 0)
    if math.isfinite(fleet_rate) and fleet_rate > 0:
        rate_w = rate_w.fillna(fleet_rate)
    df["segment"] = pd.Series(repl.astype(np.int64)).groupby(wid).cumsum().to_numpy()
    df["x"] = x
    g = df.groupby(["wheel_id", "segment"], sort=True)
    seg = g.agg(first_x=("x", "first"), last_x=("x", "last"), first_d=("diameter_mm", "first"),
                last_d=("diameter_mm", "last"), starts_with_repl=("repl", "first")).reset_index()
    seg["is_last"] = seg["wheel_id"].ne(seg["wheel_id"].shift(-1))
    nxt_x = seg["first_x"].shift(-1)
    r = rate_w.reindex(seg["wheel_id"]).to_numpy(dtype=float)
    obs_install = seg["starts_with_repl"].to_numpy(dtype=bool)
    obs_repl = ~seg["is_last"].to_numpy(dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        install = np.where(obs_install, seg["first_x"],
                           seg["first_x"] - np.maximum(new_mm - seg["first_d"], 0.0) / r)
        end = np.where(obs_repl, nxt_x, seg["last_x"] + np.maximum(seg["last_d"] - scrap_mm, 0.0) / r)
    wheel_ids = seg["wheel_id"].to_numpy()
    daily, source = _daily_km_per_wheel(lifecycle_df, config, np.unique(wheel_ids), daily_km)
    daily_s = pd.Series(daily, index=np.unique(wheel_ids))
    lives = pd.DataFrame({
        "wheel_id": wheel_ids, "segment": seg["segment"].to_numpy(),
        "install_km": install, "end_km": end, "life_km": end - install,
        "daily_km": daily_s.reindex(wheel_ids).to_numpy(dtype=float),
        "observed_install": obs_install, "observed_replacement": obs_repl,
        "rate_mm_per_km": r,
    })
    lives["life_years"] = lives["life_km"] / (365.0 * lives["daily_km"])
    basis = {"wheels": int(len(lives)), "positions": int(np.unique(wheel_ids).size),
             "fitted_in_run": int(len(lives) - np.unique(wheel_ids).size),
             "fully_observed": int((lives["observed_install"] & lives["observed_replacement"]).sum()),
             "fleet_rate_mm_per_100000_km": _num(fleet_rate * 1e5),
             "daily_km_source": source}
    return lives, basis


def _top_decile_orders(lc) -> dict:
    """``top_decile_orders`` of the module docstring."""
    level = lc["polygon_level_db"].to_numpy(dtype=float) if len(lc) else np.zeros(0)
    ok = np.isfinite(level)
    if not ok.any():
        return {"threshold_db": None, "rows": 0, "share_by_order": {}}
    threshold = float(np.percentile(level[ok], 90))
    sel = ok & (level >= threshold)
    order, se = lc["dominant_order"].to_numpy(dtype=float, na_value=np.nan)[sel], lc["self_excited"].to_numpy(bool)[sel]
    keys = np.where(np.isfinite(order), np.nan_to_num(order).astype(np.int64).astype(str),
                    np.where(se, "uniform", "not self-excited"))
    share = pd.Series(keys).value_counts(normalize=True)         # largest share first
    return {"threshold_db": _num(threshold), "rows": int(sel.sum()), "share_by_order": share.to_dict()}


def summarise(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None, config,
              field_cases_df: pd.DataFrame | None = None, *, wall_time_s: float | None = None,
              daily_km=None) -> dict:
    """Summary of a run as a JSON-ready dict (keys :data:`SUMMARY_KEYS` and a few more).

    Parameters
    ----------
    lifecycle_df : pandas.DataFrame
        Lifecycle table (at least :data:`LIFECYCLE_COLUMNS`; ``event`` as strings or
        categorical).
    events_df : pandas.DataFrame or None
        Events table (``wheel_id``, ``step``, ``event``); None means no events.
    config : FleetConfig
        The config of the run (with its CLI overrides).
    field_cases_df : pandas.DataFrame, optional
        Field cases (:func:`fleetwear.io.field.read_field_cases`); None: no cases, and
        ``field_check.all_ok`` is False.
    wall_time_s : float, optional
        Wall time of the run, stored as it is [s].
    daily_km : float, array (indexed by wheel_id) or mapping, optional
        Daily km per wheel position for the life in years; see the module docstring.

    Missing values (no self-excited row, no wheel life) are None, never NaN, so the dict
    goes through :func:`json.dumps` as strict JSON. See the module docstring for every entry.
    """
    lc, ev, n_nonfinite = without_nonfinite_wheels(lifecycle_df, events_df)
    events_df = ev
    ev = ev if ev is not None else pd.DataFrame({"event": pd.Series([], dtype=str)})
    n_wheels = int(lc["wheel_id"].nunique()) if len(lc) else int(config.fleet.wheels)
    n_steps = int(lc["step"].max()) + 1 if len(lc) else 0
    horizon = min(float(config.run.horizon_km), n_steps * float(config.run.step_km))
    fleet_mkm = n_wheels * horizon / 1e6
    n_reprofile = int(_is(ev["event"], "reprofile").sum()) if len(ev) else 0
    n_replace = int(_is(ev["event"], "replace").sum()) if len(ev) else 0

    se = lc["self_excited"].to_numpy(dtype=bool) if len(lc) else np.zeros(0, bool)
    edges, labels = diameter_bands(config.fleet.scrap_diameter_mm, config.fleet.new_diameter_mm)
    by_band = {lab: {} for lab in labels}
    if se.any():
        diam = lc["diameter_mm"].to_numpy(dtype=float)[se]
        order = lc["dominant_order"].to_numpy(dtype=float, na_value=np.nan)[se]   # null: not self-excited, uniform
        given = np.isfinite(order) & (order >= 1)                # 0: uniform in an older file
        diam, order = diam[given], order[given].astype(np.int64)
        band = np.clip(np.searchsorted(edges, diam, side="right") - 1, 0, len(labels) - 1)
        counts = pd.Series(1, index=pd.MultiIndex.from_arrays([band, order])).groupby(level=[0, 1]).sum()
        for (b, o), c in counts.items():
            by_band[labels[b]][str(int(o))] = int(c)
        by_band = {k: dict(sorted(v.items(), key=lambda kv: int(kv[0]))) for k, v in by_band.items()}

    level = lc["polygon_level_db"].to_numpy(dtype=float) if len(lc) else np.zeros(0)
    level = level[np.isfinite(level)]
    levels = ({"mean": _num(level.mean()), "p50": _num(np.percentile(level, 50)),
               "p95": _num(np.percentile(level, 95))} if level.size
              else {"mean": None, "p50": None, "p95": None})
    freq = lc["frequency_hz"].to_numpy(dtype=float, na_value=np.nan)[se] if len(lc) else np.zeros(0)
    freq = freq[np.isfinite(freq)]

    if len(lc):
        lives, basis = wheel_lives(lc, events_df, config, daily_km=daily_km)
        life_km = lives["life_km"].to_numpy(dtype=float)
        life_y = lives["life_years"].to_numpy(dtype=float)
        mean_km = _num(np.nanmean(life_km)) if np.isfinite(life_km).any() else None
        mean_y = _num(np.nanmean(life_y)) if np.isfinite(life_y).any() else None
    else:
        mean_km = mean_y = None
        basis = {"wheels": 0, "positions": 0, "fitted_in_run": 0, "fully_observed": 0,
                 "fleet_rate_mm_per_100000_km": None, "daily_km_source": None}

    from ...growth.models import growth_model
    return {
        "config_name": config.name,
        "growth_model": config.physics.growth_model,
        "growth_model_kind": growth_model(config.physics.growth_model).kind,
        "wheels": n_wheels,
        "horizon_km": _num(horizon),
        "reprofilings_per_wheel_per_million_km": _num(n_reprofile / fleet_mkm) if fleet_mkm else None,
        "replacements_per_wheel_per_million_km": _num(n_replace / fleet_mkm) if fleet_mkm else None,
        "mean_wheel_life_km": mean_km,
        "mean_wheel_life_years": mean_y,
        "share_self_excited": _num(se.mean()) if se.size else None,
        "dominant_order_by_diameter_band": by_band,
        "field_check": field_check(lc, field_cases_df),
        "polygon_level_db": levels,
        "polygon_exposure": exposure.polygon_exposure(lc, events_df, config),
        "top_decile_orders": _top_decile_orders(lc),
        "wall_time_s": _num(wall_time_s),
        "median_frequency_hz": _num(np.median(freq)) if freq.size else None,
        "events": {"reprofile": n_reprofile, "replace": n_replace},
        "life_estimate": basis,
        "nonfinite_wheels": n_nonfinite,
    }


def without_nonfinite_wheels(lifecycle_df: pd.DataFrame, events_df: pd.DataFrame | None):
    """The tables less the wheels :func:`summarise` leaves out (flagged ``nonfinite`` in some
    row), and their count."""
    has = "status" in lifecycle_df.columns and len(lifecycle_df)
    bad = _is(lifecycle_df["status"], "nonfinite") if has else np.zeros(0, dtype=bool)
    if not bad.any():
        return lifecycle_df, events_df, 0
    ids = np.unique(lifecycle_df["wheel_id"].to_numpy()[bad])
    lc = lifecycle_df[~lifecycle_df["wheel_id"].isin(ids)]
    ev = events_df[~events_df["wheel_id"].isin(ids)] if events_df is not None and len(events_df) else events_df
    return lc, ev, int(ids.size)


def summary_bytes(summary: dict) -> bytes:
    """A summary as strict, indented JSON (NaN/inf become null), as ``summary.json`` holds it."""
    return (json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n").encode("utf-8")


def write_summary(summary: dict, path) -> Path:
    """Write :func:`summary_bytes` to a temporary name renamed onto ``path`` (a reader never sees
    half a file)."""
    from ...io.atomic import atomic_write_bytes
    return atomic_write_bytes(Path(path), summary_bytes(summary))


def read_summary(path) -> dict:
    """Read ``summary.json``; a file that is not a JSON object is a one-line UserInputError."""
    from ...errors import UserInputError
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserInputError(str(path), str(exc).splitlines()[0], "a summary written by `fleetwear run` "
                             "(JSON); rebuild it by removing the file") from None
    if not isinstance(data, dict):
        raise UserInputError(str(path), type(data).__name__, "a summary written by `fleetwear run` (a JSON object)")
    return data


def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (float, int, np.number, np.bool_)) and not isinstance(obj, bool):
        return _num(obj)
    return obj
