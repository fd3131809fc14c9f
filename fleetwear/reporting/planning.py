"""What a workshop plans with: the run's calendar dates, the watch list and the verdict on the policy.

:func:`plan_section` is the run report's first screen, from :func:`end_dates`, :func:`watch_list`
(:data:`WATCH_COLUMNS`) and :func:`policy_verdict`. The dates, who is on the watch list, and the
verdict against ``maintenance.watch_share``: ``docs/outputs.md``, "Dates, watch list and verdict".
"""
from __future__ import annotations

import base64

import numpy as np
import pandas as pd

from .htmlkit import table_html, esc, fmt
from .rundir import RunData
from .workshop import daily_km_of, day_iso
from .worklist import worklist

WATCH_COLUMNS = ("trainset", "car", "position", "wheel_id", "polygon_level_db", "dominant_order",
                 "due_in_km", "due_date", "reason")
"""Columns of :func:`watch_list`, in order."""

WATCH_ROWS = 10
"""Rows of the watch list shown on the page's first screen."""


def _days_to(run: RunData, wheel_ids, km_after_end) -> np.ndarray:
    """Days from the start until each wheel has run the horizon plus ``km_after_end`` [days]."""
    per, mean = daily_km_of(run.fleet, run.config)
    ids = np.asarray(wheel_ids)
    daily = (per.reindex(ids).to_numpy(dtype=float) if per is not None else np.full(ids.size, np.nan))
    if mean is not None:
        daily = np.where(np.isfinite(daily), daily, mean)
    horizon = float(run.summary.get("horizon_km") or 0.0)
    return (horizon + np.asarray(km_after_end, dtype=float)) / daily


def end_dates(run: RunData) -> tuple[str, str] | None:
    """The first and the last date on which a wheel position reaches the run's end."""
    start = run.start_date
    if start is None or run.final_state is None or not len(run.final_state):
        return None
    days = _days_to(run, run.final_state["wheel_id"], np.zeros(len(run.final_state)))
    d = sorted(day_iso(start, x) for x in days if np.isfinite(x))
    return (d[0], d[-1]) if d else None


def watch_list(run: RunData) -> pd.DataFrame:
    """Wheels above the watch level at their last step, highest level first (columns
    :data:`WATCH_COLUMNS`; see the module docstring)."""
    fin, cfg = run.final_state, run.config
    if fin is None or cfg is None or not len(fin):
        return pd.DataFrame(columns=list(WATCH_COLUMNS))
    level = cfg.maintenance.watch_level_db
    df = fin[fin["polygon_level_db"] > level]
    if "status" in df.columns:
        df = df[df["status"].astype(str) != "nonfinite"]
    _, mean = daily_km_of(run.fleet, cfg)
    due = worklist(fin, cfg, fleet=run.fleet, events=run.events, due_within_km=np.inf,
                   default_daily_km=mean, start_date=run.start_date,
                   horizon_km=run.summary.get("horizon_km"))
    df = df.join(due.set_index("wheel_id")[["due_in_km", "due_date", "reason"]], on="wheel_id")
    df["due_in_km"] = df["due_in_km"].astype(float)
    df["due_date"] = df["due_date"].fillna("")
    df["reason"] = df["reason"].fillna("no reprofiling projected by the policy")
    if run.fleet is not None and len(run.fleet):
        df = df.join(run.fleet.set_index("wheel_id")[["trainset", "car", "position"]], on="wheel_id")
    else:
        for c in ("trainset", "car", "position"):
            df[c] = pd.NA
    df = df.sort_values(["polygon_level_db", "wheel_id"], ascending=[False, True], kind="stable")
    return df[list(WATCH_COLUMNS)].reset_index(drop=True)


def policy_verdict(run: RunData) -> dict | None:
    """The share of the wheel-km run above the watch level and whether the policy holds it
    at most ``maintenance.watch_share``: ``watch_level_db``, ``wheel_km``, ``km_above``,
    ``share_above``, ``watch_share``, ``holds`` (None without a config or rows). The share is
    the summary's measure (:func:`fleetwear.fleet.run.exposure.polygon_exposure`), taken from the
    tables so that a run made before the summary had it gets one too."""
    from ..fleet.run.exposure import polygon_exposure
    from ..fleet.run.summary import without_nonfinite_wheels
    cfg = run.config
    if cfg is None or not len(run.lifecycle):
        return None
    lc, ev, _ = without_nonfinite_wheels(run.lifecycle, run.events)
    share = polygon_exposure(lc, ev, cfg)["share_km_above_watch"]
    share = float("nan") if share is None else share
    m, total = cfg.maintenance, float(len(lc)) * float(cfg.run.step_km)
    return {"watch_level_db": m.watch_level_db, "wheel_km": total, "km_above": share * total,
            "share_above": share, "watch_share": m.watch_share, "holds": policy_holds(share, m.watch_share)}


def policy_holds(share_above: float, watch_share: float) -> bool | None:
    """The verdict's rule: the policy holds when at most ``watch_share`` of the wheel-km run
    above the watch level (None where the share is unknown); the report's and compare's."""
    return bool(share_above <= watch_share) if np.isfinite(share_above) else None


def verdict_sentence(verdict: dict, policy: str) -> str:
    """The verdict as one plain-text sentence."""
    v = verdict
    pct = 100.0 * v["share_above"]
    word = ("holds them below it" if v["holds"] else "does not hold them below it") \
        if v["holds"] is not None else "cannot be judged"
    return (f"Under {policy}, wheels ran {pct:.1f} % of their {v['wheel_km']:,.0f} wheel-km above "
            f"the watch level of {fmt(v['watch_level_db'])} dB re 1 µm; against a stated share of "
            f"{100.0 * v['watch_share']:g} % the policy {word}.")


def audit_sentence(audit: dict) -> str:
    """The audit (``summary.json``'s ``audit``) as one plain-text sentence: how the run's growth model
    agreed with the closed loop re-run on the same wheels and inputs, against the criteria."""
    every, rep = audit.get("every_step", {}), audit.get("reprofiling", {})
    crit = audit.get("criteria", {})
    n, km = len(audit.get("wheel_ids", [])), audit.get("horizon_km", 0.0)
    if not every.get("rows_above_1um"):
        core = "no row of theirs grew above 1 µm, so there was nothing to compare"
    else:
        core = (f"the dominant order agreed in {100 * every['same_order_share']:.0f} % of the "
                f"{every['rows_above_1um']:,} rows above 1 µm (criterion ≥ {100 * crit.get('same_order_share', 0.95):.0f} %), "
                f"the amplitude error's median was {100 * every['median_error']:.0f} % and its p95 "
                f"{100 * every['p95_error']:.0f} % (criteria ≤ {100 * crit.get('median_error', 0.1):.0f} % and "
                f"≤ {100 * crit.get('p95_error', 0.25):.0f} %)")
    if rep.get("closed_loop_events"):
        core += (f"; {100 * rep['within_one_step']:.0f} % of the closed loop's {rep['closed_loop_events']} "
                 f"reprofilings fell within one step of the model's (criterion ≥ "
                 f"{100 * crit.get('reprofile_within_one_step', 0.9):.0f} %)")
    return (f"{n} wheels re-run by the closed loop on the same inputs over the first {km:,.0f} km: {core}. "
            + ("The run's wheels agree with the closed loop's." if audit.get("passes") else
               "The run's wheel-by-wheel rows are not the closed loop's: read its fleet statistics, "
               "not a single wheel's history (docs/wear.md §13)."))


def _when(run: RunData) -> str:
    start, ends = run.start_date, end_dates(run)
    if start is None:
        return ("The run records no start date (it was made before run.start_date): its days "
                "count from its start.")
    tail = ""
    if ends is not None:
        tail = f" and reaches its end on {ends[0]}" + ("" if ends[0] == ends[1] else f" to {ends[1]}")
        tail += " (each trainset at its daily km)"
    return f"The run starts on {start.isoformat()}{tail}."


def plan_section(run: RunData, worklist_rows: pd.DataFrame | None, policy: str) -> str:
    """The first screen of the report: dates, the verdict and the watch list (HTML)."""
    cfg = run.config
    parts = ['<div class="plan" id="plan">', f'<p id="dates">{esc(_when(run))}']
    if worklist_rows is not None and len(worklist_rows) and "due_date" in worklist_rows:
        due = sorted(d for d in worklist_rows["due_date"] if d)
        if due:
            parts.append(f" Worklist: {len(worklist_rows):,} wheel{'s' if len(worklist_rows) != 1 else ''} "
                         f"due from {due[0]} to {due[-1]} (below).")
    parts.append("</p>")
    v = policy_verdict(run)
    if v is not None:
        cls = "ok" if v["holds"] else "fail"
        parts.append(f'<p id="verdict"><b>Verdict:</b> <span class="{cls}">'
                     f'{"holds" if v["holds"] else "does not hold"}</span>. '
                     f"{esc(verdict_sentence(v, policy))}</p>")
    audit = (run.summary or {}).get("audit")
    if audit:
        cls = "ok" if audit.get("passes") else "fail"
        parts.append(f'<p id="audit"><b>Audit:</b> <span class="{cls}">'
                     f'{"passed" if audit.get("passes") else "failed"}</span>. {esc(audit_sentence(audit))}</p>')
    if cfg is not None:
        rows = watch_list(run)
        lvl = fmt(cfg.maintenance.watch_level_db)
        parts.append(f'<div id="watch-list"><p><b>Watch list: {len(rows):,} wheel'
                     f"{'s' if len(rows) != 1 else ''} above {lvl} dB</b> at the run's end"
                     + (", highest first" if len(rows) else "") + ".</p>")
        if len(rows):
            body = [[_position(r), fmt(r.wheel_id), f"{r.polygon_level_db:.1f}",
                     fmt(r.dominant_order) if pd.notna(r.dominant_order) else "",
                     fmt(round(r.due_in_km)) if np.isfinite(r.due_in_km) else "none",
                     esc(r.due_date or "–"), esc(r.reason)]
                    for r in rows.head(WATCH_ROWS).itertuples()]
            parts.append(table_html(["trainset/car/pos.", "wheel", "level [dB]", "order",
                                 "reprofiled in [km]", "on", "why"], body, num_cols=(1, 2, 3, 4)))
            if len(rows) > WATCH_ROWS:
                parts.append(f'<p class="muted">The first {WATCH_ROWS} of {len(rows):,}; '
                             f'<a download="watch-list.csv" href="{_csv_uri(rows)}">all of them as '
                             "CSV</a>.</p>")
        parts.append("</div>")
    parts.append('<p class="muted">Watch level and stated share: maintenance.watch_level_db and '
                 "maintenance.watch_share (assumptions unless the config sets them: no checked "
                 "source gives a polygon limit). The level is the largest order of 10–40; the "
                 "wheel-km above it are taken linear in dB over each step "
                 "(fleetwear.fleet.run.exposure). Dates: at each trainset's daily km.</p>")
    parts.append("</div>")
    return "".join(parts)


def _csv_uri(rows: pd.DataFrame) -> str:
    """The watch list as a CSV data URI, so the page stays one self-contained file."""
    return "data:text/csv;base64," + base64.b64encode(rows.to_csv(index=False).encode()).decode()


def _position(r) -> str:
    if pd.isna(r.trainset):
        return ""
    return f"{int(r.trainset)}/{int(r.car)}/{int(r.position)}"
