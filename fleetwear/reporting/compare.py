"""What-if comparison of several runs (e.g. the shipped ``configs/crh3-*.toml``).

:func:`compare_runs` takes :class:`~fleetwear.fleet.run.result.FleetResult` objects (or reads run
directories with :func:`~fleetwear.reporting.rundir.read_run_dir`) and returns one table row per
run, with each metric's difference to the **first** run (the baseline) and its 95 % Monte
Carlo confidence interval (a bootstrap over wheels, :mod:`fleetwear.fleet.run.metrics`),
plus a self-contained HTML page: one sentence per difference, a table of the differences,
the table of values and one bar chart per metric (base64 PNG, inline CSS, no external links).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..fleet.run.result import FleetResult
from ..plots.fleet_compare import plot_metric_bars
from ..io.paths import HTML_GENERATOR
from .htmlkit import CSS, figure_html, ok_html, table_html, esc, fmt
from ..fleet.run.metrics import (N_RESAMPLES, SEED, bootstrap, interval, metric_values, resample_weights,
                             result_stats, same_fleet)
from .planning import policy_holds
from .rundir import DEFAULT_FIELD_FILE, read_run_dir

METRICS = (
    # column, label, unit, summary path
    ("reprofilings_per_million_km", "reprofilings per wheel per 10⁶ km", "1/10⁶ km",
     ("reprofilings_per_wheel_per_million_km",)),
    ("replacements_per_million_km", "replacements per wheel per 10⁶ km", "1/10⁶ km",
     ("replacements_per_wheel_per_million_km",)),
    ("mean_life_km", "mean wheel life", "km", ("mean_wheel_life_km",)),
    ("mean_life_years", "mean wheel life", "years", ("mean_wheel_life_years",)),
    ("polygon_level_mean_db", "polygon level, mean", "dB re 1 µm", ("polygon_level_db", "mean")),
    ("polygon_level_p95_db", "polygon level, 95th percentile", "dB re 1 µm", ("polygon_level_db", "p95")),
    ("share_self_excited", "share of self-excited wheel-steps", "-", ("share_self_excited",)),
    ("share_km_above_watch", "share of wheel-km above the watch level", "-",
     ("polygon_exposure", "share_km_above_watch")),
    ("level_at_distance_db", "polygon level 10,000 km after reprofiling", "dB re 1 µm",
     ("polygon_exposure", "level_at_distance_db")),
)
"""Numeric columns of the comparison table: (column, label, unit, key path in summary.json)."""

POLYGON_LEVEL_NOTE = (
    "How to read the polygon levels: in the model a polygon grows at 0.3-7 e-foldings per 10,000 km "
    "(3-30 times the field's) until the lateral vibration it drives reaches creep reversal, and then "
    "saturates, within 20,000-100,000 km. Levels of wheels that ran longer since their reprofiling "
    "compare saturated amplitudes: these are larger with more damping and with less load, although "
    "more damping past the Hopf point, less load and a speed spread all slow the growth, as published "
    "(Dong & Cao 2024). `fleetwear growth-map` with the linear method gives the rates; docs/wear.md section 10 "
    "has both, measured, with their mechanisms.")
"""The what-if text the compare page gives beside the polygon levels (``docs/wear.md`` §10)."""

SHOWN = {"share_self_excited": (100.0, "%"), "share_km_above_watch": (100.0, "%")}
"""Metrics the page shows scaled (factor, unit): shares in %."""

DB_METRICS = ("polygon_level_mean_db", "polygon_level_p95_db", "level_at_distance_db")
"""Metrics in dB: their charts do not start at 0 (0 dB is only the 1 µm reference)."""

DELTA_SUFFIXES = ("_delta", "_delta_ci_low", "_delta_ci_high")
"""Per metric, the table has ``<metric>_delta`` (the value minus the first run's) and its
95 % bootstrap interval ``<metric>_delta_ci_low`` / ``_delta_ci_high`` (0 for the first run)."""

COLUMNS = (("run", "config_name", "growth_model", "wheels", "horizon_km") + tuple(m[0] for m in METRICS)
           + ("field_check_ok",) + tuple(m[0] + s for m in METRICS for s in DELTA_SUFFIXES)
           + ("paired_with_first",))
"""Columns of :func:`compare_runs`' table, in order."""


def _get(d, path):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _labels(runs) -> list[str]:
    """Run labels: the directory names, made unique with the config name or an index."""
    names = [r.label for r in runs]
    if len(set(names)) == len(names):
        return names
    alt = [f"{r.label} ({r.summary.get('config_name', '?')})" for r in runs]
    if len(set(alt)) == len(alt):
        return alt
    return [f"{i + 1}: {n}" for i, n in enumerate(names)]


def _bootstraps(runs, n_resamples, seed, paired):
    """Per run: the bootstrap samples of the metrics (None without a config), whether they
    are paired with the first run's (the same draws of the same wheels), and the metrics'
    values (:func:`metric_values`; None without a config)."""
    stats = [result_stats(r) for r in runs]
    out, base = [], stats[0]
    w0 = resample_weights(base.wheel_ids.size, n_resamples, seed) if base is not None else None
    for i, (r, st) in enumerate(zip(runs, stats)):
        if st is None:
            out.append((None, False, None))
            continue
        pair = i == 0 or (base is not None and np.array_equal(st.wheel_ids, base.wheel_ids)
                          and (paired if paired is not None else (r is runs[0] or same_fleet(runs[0], r))))
        w = w0 if pair else resample_weights(st.wheel_ids.size, n_resamples, seed + i)
        out.append((bootstrap(st, w), bool(pair), metric_values(st)))
    return out


def _table_and_runs(runs, field_file, n_resamples=N_RESAMPLES, seed=SEED, paired=None):
    runs = [r if isinstance(r, FleetResult) else read_run_dir(r, field_file=field_file) for r in runs]
    if not runs:
        raise ValueError("compare_runs: no runs given")
    rows = []
    for label, r in zip(_labels(runs), runs):
        s = r.summary.to_dict()
        row = {"run": label, "config_name": s.get("config_name"), "growth_model": s.get("growth_model"),
               "wheels": s.get("wheels"), "horizon_km": s.get("horizon_km")}
        for col, _, _, path in METRICS:
            v = _get(s, path)
            row[col] = float("nan") if v is None else float(v)
        ok = _get(s, ("field_check", "all_ok"))
        row["field_check_ok"] = None if ok is None else bool(ok)
        rows.append(row)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        boots = _bootstraps(runs, n_resamples, seed, paired)
    for row, (_, _, values) in zip(rows, boots):
        for col, *_ in METRICS:                 # a run made before a metric was in its summary
            if not np.isfinite(row[col]) and values is not None:
                row[col] = values[col]
    value_ci = []
    for i, (row, (boot, pair, _)) in enumerate(zip(rows, boots)):
        base_boot = boots[0][0]
        row["paired_with_first"] = pair
        cis = {}
        for col, *_ in METRICS:
            row[col + "_delta"] = row[col] - rows[0][col]
            lo = hi = float("nan")
            if boot is not None and base_boot is not None:
                lo, hi = (0.0, 0.0) if i == 0 else interval(boot[col] - base_boot[col])
            row[col + "_delta_ci_low"], row[col + "_delta_ci_high"] = lo, hi
            cis[col] = interval(boot[col]) if boot is not None else (float("nan"), float("nan"))
        value_ci.append(cis)
    return pd.DataFrame(rows, columns=list(COLUMNS)), runs, value_ci


SENTENCE_UNITS = {"1/10⁶ km": "per wheel per 10⁶ km"}
"""Units as a sentence says them."""


def _num3(x) -> str:
    """A number to 3 significant figures, thousands separated (``2,380,000``, ``8.07``)."""
    if x is None or not np.isfinite(x):
        return "n/a"
    r = float(f"{x:.3g}")
    return f"{r:,.0f}" if abs(r) >= 1000 else f"{r:g}"


def _signed(x) -> str:
    """``+8.07``, ``−3.59`` (3 significant figures), ``0``."""
    if x is None or not np.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    return ("+" if x > 0 else "−") + _num3(abs(x))


def _ci_words(lo, hi, scale=1.0) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no confidence interval"
    return f"95 % CI {_signed(lo * scale)} to {_signed(hi * scale)}"


def reading(col: str, name: str, base: str, v, v0, d, lo, hi, lives=None, horizons=None) -> str:
    """One sentence on the difference of metric ``col`` between run ``name`` (value ``v``)
    and the baseline ``base`` (``v0``): difference ``d``, its 95 % interval ``lo``-``hi``
    (plain text). ``lives``: ``(observed, wheels)`` of both runs, for the life metrics;
    ``horizons``: both runs' simulated km, for how far a life is extrapolated."""
    lab = {m[0]: (m[1], m[2]) for m in METRICS}[col]
    if not (np.isfinite(v) and np.isfinite(v0)):
        return f"{name}: {lab[0]} cannot be compared with {base} (no value)."
    scale, unit = SHOWN.get(col, (1.0, lab[1]))
    unit = SENTENCE_UNITS.get(unit, unit)
    vs = f"{_num3(v * scale)} vs {_num3(v0 * scale)} {unit}"
    ci = _ci_words(lo, hi, scale)
    noise = ("; within the Monte Carlo noise, the interval contains 0"
             if np.isfinite(lo) and np.isfinite(hi) and lo <= 0 <= hi and d != 0 else "")
    if col in ("reprofilings_per_million_km", "replacements_per_million_km"):
        reprof = col.startswith("reprof")
        noun, verb = ("reprofilings", "reprofiles") if reprof else ("replacements", "replaces wheels")
        if v == 0 and v0 == 0:
            return f"Neither {name} nor {base} has any {noun} in the run (0 vs 0 {unit})."
        if v0 == 0:
            head = f"{name} has {_num3(v)} {noun} per wheel per 10⁶ km, {base} none"
        elif v == 0:
            head = f"{name} has no {noun}, {base} {_num3(v0)} per wheel per 10⁶ km"
        else:
            head = f"{name} {verb} {float(f'{v / v0:.2g}'):g} times as often as {base}"
        return f"{head} ({vs}; difference {_signed(d)}, {ci}{noise})."
    if col in ("mean_life_km", "mean_life_years"):
        u = "years" if col.endswith("years") else "km"
        word = "longer" if d > 0 else "shorter"
        head = (f"Mean wheel life with {name} is the same as with {base}" if d == 0 else
                f"Mean wheel life with {name} is {_num3(abs(d))} {u} {word} than with {base}")
        tail = ""
        if lives is not None:
            (k1, n1), (k0, n0) = lives
            tail = (f"; wheel lives observed: {fmt(k1)} of {fmt(n1)} with {name}, {fmt(k0)} of "
                    f"{fmt(n0)} with {base}, the rest extrapolated")
        if horizons is not None and col == "mean_life_km" and all(h and np.isfinite(h) for h in horizons):
            far = [f"{_num3(x / h)} ×" for x, h in zip((v, v0), horizons)]
            if max(v / horizons[0], v0 / horizons[1]) > 1.0:
                tail += (f"; the lives are {far[0]} and {far[1]} the simulated mileage, so the interval "
                         "covers the fleet's sampling, not the extrapolation")
        return f"{head} ({vs}; {ci}{noise}{tail})."
    if col in DB_METRICS:
        what = {"polygon_level_mean_db": "mean polygon level",
                "polygon_level_p95_db": "95th percentile of the polygon level",
                "level_at_distance_db": "mean polygon level 10,000 km after reprofiling (a "
                                        "horizon-free measure of growth)"}[col]
        word = "higher" if d > 0 else "lower"
        head = (f"The {what} of {name} equals {base}'s" if d == 0 else
                f"The {what} of {name} is {_num3(abs(d))} dB {word} than {base}'s")
        return f"{head} ({vs}; {ci}{noise})."
    word = "higher" if d > 0 else "lower"
    what = ("share of self-excited wheel-steps" if col == "share_self_excited" else
            "share of the wheel-km run above the watch level")
    head = (f"The {what} of {name} equals {base}'s" if d == 0 else
            f"The {what} of {name} is {_num3(abs(d) * 100)} percentage "
            f"points {word} than {base}'s")
    return f"{head} ({vs}; {ci}{noise})."


def _extrapolated(lives) -> list[str]:
    """Per run, the mark of a mean life that is extrapolated (not every life observed)."""
    return [" (extrapolated)" if k is not None and n is not None and k < n else "" for k, n in lives]


def _delta_table(table, lives) -> str:
    base = table.iloc[0]
    head = ["metric", f"{base['run']} (baseline)"]
    for _, r in table.iloc[1:].iterrows():
        head += [r["run"], "difference [95 % CI]"]
    rows, marks = [], _extrapolated(lives)
    for col, lab, unit, _ in METRICS:
        scale, u = SHOWN.get(col, (1.0, unit))
        life = col.startswith("mean_life")
        cells = [esc(f"{lab} [{u}]"), fmt(base[col] * scale) + (marks[0] if life else "")]
        for i, r in table.iloc[1:].iterrows():
            ci = (f"[{_signed(r[col + '_delta_ci_low'] * scale)}, {_signed(r[col + '_delta_ci_high'] * scale)}]"
                  if np.isfinite(r[col + "_delta_ci_low"]) else "")
            cells += [fmt(r[col] * scale) + (marks[i] if life else ""),
                      f"{_signed(r[col + '_delta'] * scale)} {ci}"]
        rows.append(cells)
    return table_html(head, rows, num_cols=range(1, len(head)))


def verdicts(table: pd.DataFrame, runs) -> list[str]:
    """One sentence per run: whether its policy holds the polygons below its watch level,
    the share of the wheel-km run above ``maintenance.watch_level_db`` against
    ``maintenance.watch_share`` (the report's verdict, :mod:`fleetwear.reporting.planning`)."""
    out = []
    for (_, row), r in zip(table.iterrows(), runs):
        m = getattr(r.config, "maintenance", None)
        share = row["share_km_above_watch"]
        holds = None if m is None else policy_holds(share, m.watch_share)
        if holds is None:
            out.append(f"{row['run']}: no verdict (no config or no rows).")
            continue
        out.append(f"{row['run']}: the policy {'holds' if holds else 'does not hold'} the polygons below "
                   f"{fmt(m.watch_level_db)} dB re 1 µm: {_num3(100.0 * share)} % of the wheel-km ran "
                   f"above it, against a stated share of {100.0 * m.watch_share:g} %.")
    return out


def unlike(runs) -> list[str]:
    """One sentence per run that is not like the baseline (the first run) in what its numbers
    are taken over: the horizon, the mileage step, the growth model or the watch level."""
    def facts(r):
        s = r.summary.to_dict()
        step = getattr(getattr(r.config, "run", None), "step_km", None)
        watch = getattr(getattr(r.config, "maintenance", None), "watch_level_db", None)
        return {"horizon": s.get("horizon_km"), "step": step, "model": s.get("growth_model"),
                "watch": watch}
    base, out = facts(runs[0]), []
    for label, r in list(zip(_labels(runs), runs))[1:]:
        f, parts = facts(r), []
        if f["horizon"] != base["horizon"]:
            parts.append(f"a horizon of {fmt(f['horizon'])} km against {fmt(base['horizon'])} km (polygon "
                         "levels and observed lives are taken over different spans; the level "
                         "10,000 km after reprofiling is not)")
        if f["step"] != base["step"]:
            parts.append(f"a mileage step of {fmt(f['step'])} km against {fmt(base['step'])} km")
        if f["model"] != base["model"]:
            parts.append(f"the growth model {f['model']!s} against {base['model']!s}")
        if f["watch"] != base["watch"]:
            parts.append(f"a watch level of {fmt(f['watch'])} dB against {fmt(base['watch'])} dB (the "
                         "shares of wheel-km above it count against different levels)")
        if parts:
            out.append(f"{label} is not like the baseline: {'; '.join(parts)}. Its differences below mix "
                       "the what-if with that.")
    return out


def compare_runs(runs, field_file=DEFAULT_FIELD_FILE, *, n_resamples: int = N_RESAMPLES,
                 seed: int = SEED, paired: bool | None = None) -> tuple[pd.DataFrame, str]:
    """Compare runs: :class:`~fleetwear.fleet.run.result.FleetResult` objects or run directories.

    Returns
    -------
    table : pandas.DataFrame
        One row per run, columns :data:`COLUMNS`: ``run`` (directory name), ``config_name``,
        ``wheels``, ``horizon_km``, ``reprofilings_per_million_km`` and
        ``replacements_per_million_km`` (per wheel), ``mean_life_km``, ``mean_life_years``,
        ``polygon_level_mean_db``, ``polygon_level_p95_db``, ``share_self_excited`` (NaN
        where a run has no value) and ``field_check_ok`` (bool, None if unknown); then per
        metric the difference to the first run and its 95 % interval
        (:data:`DELTA_SUFFIXES`; NaN where a run's config does not parse) and
        ``paired_with_first`` (whether the bootstrap drew the same wheels for both).
    html_text : str
        A self-contained HTML page: one sentence per difference, the differences, the
        table and one bar chart per metric.

    ``n_resamples`` bootstrap resamples with ``seed``; ``paired``: resample the runs with
    the first run's draws (default: where they ran the same sampled fleet).
    """
    table, runs, value_ci = _table_and_runs(runs, field_file, n_resamples, seed, paired)
    base = table.iloc[0]
    head = ["run", "config", "wheels", "horizon [km]"] + [
        f"{lab} [{SHOWN.get(c, (1, u))[1]}]" for c, lab, u, _ in METRICS] + ["field check"]
    lives = [((r.summary.get("life_estimate") or {}).get("fully_observed"),
              (r.summary.get("life_estimate") or {}).get("wheels")) for r in runs]
    rows = []
    for (_, r), mark in zip(table.iterrows(), _extrapolated(lives)):
        rows.append([esc(r["run"]), esc(r["config_name"]), fmt(r["wheels"]), fmt(r["horizon_km"])]
                    + [fmt(r[m[0]] * SHOWN.get(m[0], (1.0,))[0]) + (mark if m[0].startswith("mean_life") else "")
                       for m in METRICS] + [ok_html(r["field_check_ok"])])
    parts = ["<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">" + HTML_GENERATOR +
             f"<title>fleetwear what-if comparison</title><style>{CSS}</style></head><body>",
             f"<h1>What-if comparison of {len(runs)} runs</h1>",
             f"<p>Baseline: <b>{esc(base['run'])}</b> (the first run); every difference is a run's "
             "value minus the baseline's.</p>"]
    parts += [f'<p class="warning"><b>Not like with like.</b> {esc(w)}</p>' for w in unlike(runs)]
    desc = [(esc(r.label), esc(getattr(r.config, "description", "") or "")) for r in runs]
    if any(d for _, d in desc):
        parts.append(table_html(["run", "description"], desc))
    parts.append("<h2>Verdict per run</h2>")
    parts += [f'<p class="reading">{esc(v)}</p>' for v in verdicts(table, runs)]
    parts.append("<h2>What differs</h2>")
    for i, r in table.iloc[1:].iterrows():
        for col, *_ in METRICS:
            parts.append('<p class="reading">' + esc(reading(
                col, r["run"], base["run"], r[col], base[col], r[col + "_delta"],
                r[col + "_delta_ci_low"], r[col + "_delta_ci_high"], (lives[i], lives[0]),
                (r["horizon_km"], base["horizon_km"]))) + "</p>")
    pairs = ", ".join(f"{r['run']}: {'paired' if r['paired_with_first'] else 'independent'}"
                      for _, r in table.iloc[1:].iterrows())
    parts.append(f'<p class="muted">95 % confidence intervals: {n_resamples} bootstrap resamples '
                 "over wheels (wheel positions drawn with replacement, seed "
                 f"{seed}; the metric recomputed on their lifecycle and events; "
                 "fleetwear.fleet.run.metrics). Runs of the same sampled fleet are resampled with "
                 f"the same draws (paired), others independently ({esc(pairs)}). The intervals "
                 "cover the sampling of the fleet, not the model or the extrapolation of wheel lives.</p>")
    parts.append(f'<p class="muted">{esc(POLYGON_LEVEL_NOTE)}</p>')
    parts.append("<h2>Differences to the baseline</h2>")
    parts.append(_delta_table(table, lives))
    parts.append("<h2>Values</h2>")
    parts.append(table_html(head, rows, num_cols=range(2, 4 + len(METRICS))))
    parts.append('<p class="muted">Rates are per wheel position and 10⁶ km of running; wheel '
                 "lives are extrapolated where not observed in the run (see "
                 "<code>fleetwear.fleet.run.summary</code>); polygon levels are over all wheel-steps; "
                 "shares in %. Orange bars: runs whose field check fails.</p>")
    parts.append("<h2>Metrics</h2>")
    fail = [r is False for r in table["field_check_ok"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for col, lab, unit, _ in METRICS:
            scale, u = SHOWN.get(col, (1.0, unit))
            ci = ([c[col][0] * scale for c in value_ci], [c[col][1] * scale for c in value_ci])
            fig = plot_metric_bars(table["run"], table[col] * scale, lab, u, highlight=fail, ci=ci,
                                   zero_based=col not in DB_METRICS)
            parts.append(figure_html(fig, col, esc(f"{lab} [{u}]; whiskers: 95 % bootstrap interval "
                                            "of the run's value")))
    parts.append("</body></html>")
    return table, "\n".join(parts)


def write_comparison(runs, out_path, field_file=DEFAULT_FIELD_FILE, **kwargs) -> Path:
    """Write :func:`compare_runs`' HTML page to ``out_path`` (to a temporary name, then
    renamed); returns the path. ``kwargs``: see :func:`compare_runs`."""
    from ..io.paths import write_page
    from .html import run_of_page
    out = Path(out_path)
    run_of_page(out, "out")       # never a run's own report
    _, text = compare_runs(runs, field_file=field_file, **kwargs)
    write_page(out, text)
    return out
