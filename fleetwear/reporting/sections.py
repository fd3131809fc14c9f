"""Sections of the run report that a maintenance engineer acts on: how much of the wheel
life is observed (:func:`life_headline`), the worklist (:func:`worklist_section`), the
workshop load per month (:func:`workshop_section`) and the dominant order per diameter
band (:func:`band_section`). Each returns HTML; the page is :mod:`fleetwear.reporting.html`.
"""
from __future__ import annotations

import base64
import json

import numpy as np
import pandas as pd

from .htmlkit import figure_html, table_html, esc, fmt
from .rundir import RunData
from .workshop import cut_stats, daily_km_of, monthly_load, simulated_days
from ..fleet.run.rundir import WORKLIST_FILE
from .worklist import next_due, worklist_csv_text
from .planning import end_dates

DAILY_KM_SOURCES = {
    "lifecycle column daily_km": "each wheel's daily km, from the lifecycle table",
    "argument daily_km": "each wheel's daily km, from the sampled fleet (wheels.parquet)",
    "E[operation.daily_km]": "the expected daily km of the config's operation.daily_km "
                             "(the run has no sampled fleet table)",
}
"""The summary's ``life_estimate.daily_km_source`` in words."""

WORKLIST_ROWS = 30
"""Rows of the worklist shown on the page (all of them are in the CSV)."""


def daily_km_words(source) -> str:
    """Where the daily km of the life in years came from, in words."""
    if source is None:
        return "n/a"
    return DAILY_KM_SOURCES.get(str(source), "the daily km of each wheel position")


def overrides_words(text) -> str:
    """CLI overrides stored as JSON (``{"fleet.wheels": 64}``) as ``fleet.wheels = 64, ...``."""
    try:
        ov = json.loads(text or "{}")
    except (TypeError, ValueError):
        return str(text)
    if not isinstance(ov, dict) or not ov:
        return "none"
    return ", ".join(f"{k} = {fmt(v) if isinstance(v, (int, float)) else v}" for k, v in ov.items())


def _day_span(days) -> str:
    """``"24–40"``, or one number where the wheels' days agree."""
    lo, hi = round(days[1]), round(days[2])
    return f"{lo:,}" if lo == hi else f"{lo:,}–{hi:,}"


def _years(y) -> str:
    return f"{y:.1f}" if y is not None and np.isfinite(y) else "n/a"


def run_days(run: RunData):
    """(mean, shortest, longest) days the run covers, or None."""
    per, mean = daily_km_of(run.fleet, run.config)
    return simulated_days(run.summary.get("horizon_km"), per, mean)


def life_sentence(summary: dict, days) -> str:
    """One sentence: how many wheel lives the run observed and how far the mean life is
    extrapolated, e.g. "0 of 64 wheel lives observed; the 11.8-year mean life is
    extrapolated from 30 simulated days." (plain text)."""
    life = summary.get("life_estimate") or {}
    n, k = life.get("wheels"), life.get("fully_observed")
    years = summary.get("mean_wheel_life_years")
    d_txt = f"{days[0]:,.0f} simulated days" if days else f"{fmt(summary.get('horizon_km'))} simulated km"
    if n is None or k is None:
        return f"The run does not say how many wheel lives it observed ({d_txt})."
    # n counts physical wheels: one per position, and one for each fitted at a replacement
    fitted = life.get("fitted_in_run") or 0
    lives = (f"{n:,} wheel lives ({life.get('positions', n - fitted):,} positions and {fitted:,} "
             f"{'wheel fitted at a replacement' if fitted == 1 else 'wheels fitted at replacements'})"
             if fitted else f"{n:,} wheel lives")
    if n and k == n:
        return f"All {lives} observed over {d_txt}; the mean life is {_years(years)} years."
    if k == 0:
        return (f"{k:,} of {lives} observed; the {_years(years)}-year mean life is "
                f"extrapolated from {d_txt}.")
    return (f"{k:,} of {lives} observed; the other {n - k:,} are extrapolated: the "
            f"{_years(years)}-year mean life rests on {d_txt}.")


def life_headline(run: RunData) -> str:
    """The box at the top of the page: :func:`life_sentence` and what it rests on."""
    s = run.summary
    life = s.get("life_estimate") or {}
    days = run_days(run)
    parts = [f'<div class="headline"><p class="big">{esc(life_sentence(s, days))}</p>']
    det = [f"The run covers {fmt(s.get('horizon_km'))} km per wheel position"]
    if days:
        det.append(f" ({_day_span(days)} days at the trainsets' daily km)")
    rate = life.get("fleet_rate_mm_per_100000_km")
    years = s.get("mean_wheel_life_years")
    if life.get("fully_observed", 0) < (life.get("wheels") or 0):
        det.append("; unobserved ends of a wheel's life are extrapolated at its position's mean "
                   "diameter loss rate (wear and reprofiling cuts)")
        if rate is not None:
            det.append(f", {fmt(rate, 3)} mm per 10⁵ km for the whole fleet")
        if days and years is not None and days[0] > 0:
            det.append(f": the mean life is {365.0 * years / days[0]:,.0f} times the simulated span")
    parts.append(f"<p>{esc(''.join(det))}.</p>")
    ev = s.get("events") or {}
    parts.append(f"<p>Over the run: {fmt(ev.get('reprofile', 0))} reprofilings, "
                 f"{fmt(ev.get('replace', 0))} replacements; field check "
                 f"{'passed' if (s.get('field_check') or {}).get('all_ok') else 'not passed'}.</p>")
    parts.append("</div>")
    return "".join(parts)


def _one(x) -> str:
    """A number to one decimal (``n/a`` for NaN)."""
    return f"{x:,.1f}" if x is not None and np.isfinite(x) else "n/a"


def policy_words(cfg, limit) -> str:
    """The run's reprofiling policy in words ("reprofile every 20,000 km; ...")."""
    if cfg is None:
        return "the config does not parse: no policy known"
    m = cfg.maintenance
    out = []
    if m.interval_km is not None:
        out.append(f"reprofile every {fmt(m.interval_km)} km")
    if limit is not None:
        lo, hi = m.threshold_orders
        out.append(f"reprofile when the level of an order {lo}–{hi} exceeds {fmt(limit)} dB re 1 µm")
    return "; ".join(out) if out else "no reprofiling policy"


def worklist_csv_link(rows: pd.DataFrame, href: str | None) -> str:
    """Links to the CSV: ``href`` (a file beside the page) where given, and the same CSV
    embedded in the page as a ``data:`` URI (a download that needs no other file)."""
    text = worklist_csv_text(rows)
    data = base64.b64encode(text.encode("utf-8")).decode("ascii")
    out = []
    if href is not None:
        out.append(f'<a href="{esc(href)}">{esc(href)}</a> (beside this page)')
    out.append(f'<a download="{esc(WORKLIST_FILE)}" href="data:text/csv;base64,{data}">'
               f"download {esc(WORKLIST_FILE)}</a> (kept inside this page)")
    return " or ".join(out)


def worklist_section(run: RunData, rows: pd.DataFrame, due_within_km: float, limit,
                     href: str | None = None) -> str:
    """The worklist: what is due, a table of the first :data:`WORKLIST_ROWS` rows, the CSV."""
    s, cfg = run.summary, run.config
    days = run_days(run)
    steps = s.get("steps") or (int(run.lifecycle["step"].max()) + 1 if len(run.lifecycle) else 0)
    when = f"at the end of the run (after {steps} steps, {fmt(s.get('horizon_km'))} km per wheel position"
    ends = end_dates(run)
    if ends is not None:
        when += f", on {ends[0]}" + ("" if ends[0] == ends[1] else f" to {ends[1]}") + ")"
    else:
        when += f", day {_day_span(days)})" if days else ")"
    parts = [f"<h2>Worklist: wheels to reprofile within {fmt(due_within_km)} km</h2>"]
    n_ts = rows["trainset"].nunique() if len(rows) and rows["trainset"].notna().any() else None
    on = f" on {n_ts} trainset{'s' if n_ts != 1 else ''}" if n_ts else ""
    interval = cfg.maintenance.interval_km if cfg is not None else None
    what = " or ".join(([f"above {fmt(limit)} dB or projected to reach it"] if limit is not None else [])
                       + (["due for interval reprofiling"] if interval is not None else []))
    parts.append(f"<p>{esc(when[0].upper() + when[1:])}: <b>{len(rows):,} wheel"
                 f"{'s' if len(rows) != 1 else ''}{on}</b> {esc(what or 'due')} within "
                 f"{fmt(due_within_km)} km. Policy: {esc(policy_words(cfg, limit))}.</p>")
    if not len(rows):
        nd = next_due(run.final_state, cfg) if run.final_state is not None else None
        if nd is not None:
            left = interval - run.final_state["distance_since_reprofile_km"].to_numpy(dtype=float)
            same = int((left <= nd[0] + 1.0).sum())
            who = f"wheel {nd[1]}" if same == 1 else f"{same:,} wheels (wheel {nd[1]} first)"
            if same == len(left) and same > 1:
                who = f"all {same:,} wheels at once"
            parts.append(f"<p>The next interval reprofiling: {esc(who)}, in {fmt(round(nd[0]))} km.</p>")
    else:
        # ten columns, so that the list reads at 800 px (the CSV has every column)
        dated = rows["due_date"].astype(str).str.len().gt(0).any() if "due_date" in rows else False
        head = ["#", "trainset/car/pos.", "wheel", "due in [km]", "due on" if dated else "due in [days]",
                "why", f"level, orders {'–'.join(map(str, cfg.maintenance.threshold_orders)) if cfg else ''} [dB]",
                "km since reprofiling", "diameter [mm]", "expected action"]
        body = []
        for r in rows.head(WORKLIST_ROWS).itertuples():
            pos = (f"{int(r.trainset)}/{int(r.car)}/{int(r.position)}" if pd.notna(r.trainset) else "")
            body.append([fmt(r.rank), pos, fmt(r.wheel_id), fmt(round(r.due_in_km)),
                         esc(r.due_date) if dated else _one(r.due_in_days), esc(r.reason),
                         _one(r.threshold_level_db), fmt(round(r.distance_since_reprofile_km)),
                         fmt(r.diameter_mm), esc(r.expected_action)])
        parts.append(table_html(head, body, num_cols=(0, 2, 3, 6, 7, 8)))
        if len(rows) > WORKLIST_ROWS:
            parts.append(f'<p class="muted">First {WORKLIST_ROWS} of {len(rows):,} rows, most urgent first.</p>')
    parts.append(f"<p>All rows{' (none: the header only)' if not len(rows) else ''}: "
                 f"{worklist_csv_link(rows, href)}.</p>")
    parts.append('<p class="muted">Levels are the highest order level in the threshold band at '
                 "the wheel's last step, after that step's maintenance; a wheel below the threshold "
                 "is listed when its level, growing as over its last step, would reach the threshold "
                 "within the horizon (an estimate). Dates and days: at the wheel's trainset's daily km "
                 "from the run's start date. "
                 "Expected action: replace where the run's mean reprofiling cut would take the wheel "
                 "to the scrap diameter.</p>")
    return "\n".join(parts)


def workshop_section(run: RunData, figure: str = "") -> str:
    """Reprofilings and replacements per month (a table and ``figure``, its HTML) and the
    material removed per cut."""
    from ..fleet.run.summary import without_nonfinite_wheels
    cfg = run.config
    parts = ["<h2>Workshop load per month</h2>"]
    if cfg is None:
        parts.append('<p class="muted">The config does not parse: no step length, no months.</p>')
        return "\n".join(parts)
    _, ev, _ = without_nonfinite_wheels(run.lifecycle, run.events)
    per, mean = daily_km_of(run.fleet, cfg)
    days = run_days(run)
    start = run.start_date
    load = monthly_load(ev, cfg.run.step_km, per, mean, fleet=run.fleet,
                        last_day=days[2] if days else None, start_date=start)
    tot = load["total"]
    busiest = (f"; the busiest month is {_month_name(load.loc[tot.idxmax()])} with "
               f"{int(tot.max()):,} wheels") if len(load) and tot.max() > 0 else ""
    n_rep, n_rpl = int(load["reprofilings"].sum()), int(load["replacements"].sum())
    span = f"{len(load)} month{'s' if len(load) != 1 else ''} of running"
    parts.append(f"<p>{n_rep:,} reprofilings and {n_rpl:,} replacements in {span}{esc(busiest)}.</p>"
                 if n_rep + n_rpl else f"<p>No reprofilings or replacements in the {span}.</p>")
    if not tot.sum():
        return "\n".join(parts)
    parts.append(figure)
    rows = [[esc(r.calendar_month) if start is not None else fmt(int(r.month)),
             f"{r.first_day:,.0f}–{r.last_day:,.0f}", fmt(int(r.reprofilings)),
             fmt(int(r.replacements)), fmt(int(r.total)),
             "" if pd.isna(r.trainsets) else fmt(int(r.trainsets))] for r in load.itertuples()]
    table = table_html(["month", "days since the start", "reprofilings", "replacements", "total",
                        "trainsets"], rows, num_cols=(0, 2, 3, 4, 5) if start is None else (2, 3, 4, 5))
    if len(rows) > 12:
        table = f"<details><summary>The {len(rows)} months as a table</summary>{table}</details>"
    parts.append(table)
    c = cut_stats(ev)
    parts.append("<p>Material removed per reprofiling cut (diameter before − after):</p>")
    parts.append(table_html(["cuts", "mean [mm]", "95th percentile [mm]", "largest [mm]", "total [mm]"],
                        [[fmt(c["cuts"]), fmt(c["mean_mm"], 3), fmt(c["p95_mm"], 3),
                          fmt(c["max_mm"], 3), fmt(c["total_mm"], 4)]], num_cols=range(5)))
    parts.append('<p class="muted">An event at step s counts after (s + 1) × step_km of its wheel '
                 "position, on the day that distance takes at the trainset's daily km; "
                 + ("calendar months from the run's start date " if start is not None else
                    "months of 30.4 days from the run's start (it records no start date) ")
                 + "(fleetwear.reporting.workshop).</p>")
    return "\n".join(parts)


def _month_name(row) -> str:
    """``2027-03`` for a calendar month, ``month 3`` for a month of 30.4 days."""
    return str(row["calendar_month"]) if pd.notna(row["calendar_month"]) else f"month {int(row['month'])}"


def band_table(by_band: dict) -> str:
    """The dominant-order counts per diameter band as a (wide, scrolling) table."""
    if not by_band:
        return '<p class="muted">none</p>'
    orders = sorted({int(o) for v in by_band.values() for o in v})
    if not orders:
        return '<p class="muted">no self-excited rows</p>'
    rows = []
    for band, counts in by_band.items():
        total = sum(counts.values())
        modal = max(counts.items(), key=lambda kv: (kv[1], -int(kv[0])))[0] if counts else None
        rows.append([esc(band)] + [fmt(counts.get(str(o), 0)) if counts.get(str(o)) else ""
                                   for o in orders] + [fmt(total), fmt(modal)])
    n = len(orders)
    return table_html(["diameter band [mm]"] + [f"N = {o}" for o in orders] + ["total", "modal N"], rows,
                  num_cols=range(1, n + 3))


def band_section(by_band: dict, fig) -> str:
    """The heat map of the dominant order per diameter band, its counts in a ``<details>``."""
    parts = ["<h2>Dominant order by diameter band (self-excited wheel-steps)</h2>"]
    if fig is not None:
        parts.append(figure_html(fig, "order_band_map",
                          "Share of each 20 mm diameter band's self-excited wheel-steps at each "
                          "dominant order; red box: the band's modal order."))
    parts.append(f"<details><summary>Counts per band and order (table)</summary>{band_table(by_band)}"
                 "</details>")
    return "\n".join(parts)
