"""What-if comparison of several runs (e.g. the shipped ``configs/crh3-*.toml``).

:func:`compare_runs` takes :class:`~fleetwear.fleet.result.FleetResult` objects (or reads run
directories with :func:`~fleetwear.reporting.rundir.load_run`) and returns one table row per run, plus a self-contained HTML page with
the table and one bar chart per metric (base64 PNG, inline CSS, no external links).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import pandas as pd

from ..plots.fleet import plot_metric_bars
from .html import CSS, _img, _ok, _table, esc, fmt
from ..fleet.result import FleetResult
from .rundir import DEFAULT_FIELD_FILE, load_run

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
)
"""Numeric columns of the comparison table: (column, label, unit, key path in summary.json)."""

COLUMNS = (("run", "config_name", "growth_model", "wheels", "horizon_km") + tuple(m[0] for m in METRICS)
           + ("field_check_ok",))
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


def _table_and_runs(runs, field_file):
    runs = [r if isinstance(r, FleetResult) else load_run(r, field_file=field_file) for r in runs]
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
    return pd.DataFrame(rows, columns=list(COLUMNS)), runs


def compare_runs(runs, field_file=DEFAULT_FIELD_FILE) -> tuple[pd.DataFrame, str]:
    """Compare runs: :class:`~fleetwear.fleet.result.FleetResult` objects or run directories.

    Returns
    -------
    table : pandas.DataFrame
        One row per run, columns :data:`COLUMNS`: ``run`` (directory name), ``config_name``,
        ``wheels``, ``horizon_km``, ``reprofilings_per_million_km`` and
        ``replacements_per_million_km`` (per wheel), ``mean_life_km``, ``mean_life_years``,
        ``polygon_level_mean_db``, ``polygon_level_p95_db``, ``share_self_excited`` (NaN
        where a run has no value) and ``field_check_ok`` (bool, None if unknown).
    html_text : str
        A self-contained HTML page: the table and one bar chart per metric.
    """
    table, runs = _table_and_runs(runs, field_file)
    head = ["run", "config", "wheels", "horizon [km]"] + [f"{lab} [{u}]" for _, lab, u, _ in METRICS] + ["field check"]
    rows = []
    for _, r in table.iterrows():
        rows.append([esc(r["run"]), esc(r["config_name"]), fmt(r["wheels"]), fmt(r["horizon_km"])]
                    + [fmt(r[m[0]]) for m in METRICS] + [_ok(r["field_check_ok"])])
    parts = ["<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<title>fleetwear what-if comparison</title><style>{CSS}</style></head><body>",
             f"<h1>What-if comparison of {len(runs)} runs</h1>",
             _table(head, rows, num_cols=range(2, 4 + len(METRICS))),
             '<p class="muted">Rates are per wheel position and 10⁶ km of running; wheel '
             "lives are extrapolated where not observed in the run (see "
             "<code>fleetwear.fleet.summary</code>); polygon levels are over all wheel-steps. "
             "Orange bars: runs whose field check fails.</p>"]
    desc = [(esc(r.label), esc(getattr(r.config, "description", "") or "")) for r in runs]
    if any(d for _, d in desc):
        parts.append(_table(["run", "description"], desc))
    parts.append("<h2>Metrics</h2>")
    fail = [r is False for r in table["field_check_ok"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for col, lab, unit, _ in METRICS:
            fig = plot_metric_bars(table["run"], table[col], lab, unit, highlight=fail)
            parts.append(_img(fig, col, esc(f"{lab} [{unit}]")))
    parts.append("</body></html>")
    return table, "\n".join(parts)


def write_comparison(runs, out_path, field_file=DEFAULT_FIELD_FILE) -> Path:
    """Write :func:`compare_runs`' HTML page to ``out_path`` (to a temporary name, then
    renamed); returns the path."""
    from ..io.atomic import atomic_replace
    out = Path(out_path)
    _, text = compare_runs(runs, field_file=field_file)
    atomic_replace(out, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return out
