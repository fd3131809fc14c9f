"""The run report: one self-contained HTML page per run directory.

:func:`build_report` writes ``run_dir/report.html``, :func:`write_report` the same page of a
:class:`~fleetwear.fleet.run.result.FleetResult`, :func:`render_report` the HTML string; figures
are base64 PNG ``data:`` URIs and the CSS inline, so the page has no external links. Its sections,
in order: ``docs/outputs.md``, "The run report".
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from .._version import CITATION
from ..plots.fleet import (plot_event_histogram, plot_order_diameter_map, plot_polygon_growth, plot_speed_order,
                           plot_typical_wheel)
from ..plots.fleet_common import save_png
from ..plots.fleet_workshop import plot_monthly_load, plot_order_band_heatmap
from ..fleet.run.result import FleetResult
from ..fleet.run.summary import without_nonfinite_wheels
from ..errors import UserInputError
from ..fleet.run.rundir import REPORT_FILE, WORKLIST_FILE, RunDir
from ..io.atomic import atomic_replace
from ..io.paths import HTML_GENERATOR, check_replaceable, write_page
from .htmlkit import CSS, esc, figure_html, fmt, ok_html, table_html
from .rundir import DEFAULT_FIELD_FILE, RunData, read_run_dir, report_view
from .planning import plan_section
from .sections import (band_section, daily_km_words, life_headline, overrides_words, policy_words,
                       run_days, workshop_section, worklist_section)
from .workshop import daily_km_of, monthly_load
from .worklist import DEFAULT_DUE_WITHIN_KM, worklist, worklist_csv_text

def main_speeds_kmh(run: RunData) -> list[float]:
    """The fleet's cruise speeds (all routes, fastest first) from the config, else the
    run's speeds rounded to 10 km/h that cover >= 10 % of the rows."""
    if run.config is not None:
        return sorted({float(v) for r in run.config.operation.routes for v in r.speeds_kmh},
                      reverse=True)
    v = np.round(run.lifecycle["speed_kmh"].to_numpy(dtype=float) / 10.0) * 10.0
    if not v.size:
        return []
    vals, counts = np.unique(v, return_counts=True)
    return sorted(vals[counts >= 0.1 * v.size].tolist(), reverse=True)


def median_frequency_hz(run: RunData):
    """Median ``frequency_hz`` of the self-excited rows (the summary's, else recomputed)."""
    f = run.summary.get("median_frequency_hz")
    if f is not None:
        return float(f)
    lc = run.lifecycle
    x = lc["frequency_hz"].to_numpy(dtype=float)[lc["self_excited"].to_numpy(dtype=bool)]
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def report_figures(run: RunData) -> list[tuple[str, str, object]]:
    """The report's figures as ``(name, caption HTML, Figure)``, in report order."""
    lc, ev = run.lifecycle, run.events
    f1 = median_frequency_hz(run)
    speeds = main_speeds_kmh(run)
    cfg = run.config
    m = cfg.maintenance if cfg is not None else None
    band = tuple(cfg.maintenance.threshold_orders) if cfg is not None else (10, 30)
    d_range = ((cfg.fleet.scrap_diameter_mm, cfg.fleet.new_diameter_mm) if cfg is not None else None)
    f1_txt = f"f₁ = {f1:.1f} Hz (median frequency_hz of the self-excited rows)" if f1 else "no f₁"
    figs = [
        ("order_diameter_map",
         "(a) Dominant polygon order against wheel diameter, self-excited wheel-steps (colour: "
         f"count). Stars: field cases. Curves: N = f₁πD/V for the fleet's cruise speeds, {esc(f1_txt)} "
         "(Dong &amp; Cao 2022, eqs. 4-5).",
         plot_order_diameter_map(lc, run.field_cases, speeds, f1, d_range)),
        ("polygon_growth",
         "(b) Polygon level (the dominant order's, orders 10-40) against distance since the "
         "last reprofiling: a random sample of wheels (one line per cycle), and the median and "
         "10-90 % band of all wheel-steps. Dashed: the reprofiling threshold (compared with the "
         "highest level of the threshold orders) or interval, where the config has one in range.",
         plot_polygon_growth(lc, threshold_db=m.threshold_db if m else None,
                                         threshold_orders=band, interval_km=m.interval_km if m else None)),
        ("events",
         "(c) Reprofilings and replacements against the wheel's distance at the event.",
         plot_event_histogram(ev)),
        ("speed_order",
         "(d) Dominant order against train speed, self-excited wheel-steps; curves "
         f"N = f₁πD/V at the scrap and new diameters, {esc(f1_txt)}.",
         plot_speed_order(lc, d_range[::-1] if d_range else (), f1)),
    ]
    if run.profiles is not None and len(run.profiles):
        figs.append(("typical_wheel",
                     "(e) Typical wheel: the sampled wheel whose final polygon level is the "
                     "median, in polar form (first and final sampled profiles, deviation "
                     "magnified) and the order spectrum of its final profile "
                     "(levels dB re 1 µm, L = 10 lg(A²/2)).",
                     plot_typical_wheel(run.profiles, run.deviation_um, lc, band=band)))
    figs.append(("order_band_map", "", plot_order_band_heatmap(
        run.summary.get("dominant_order_by_diameter_band") or {})))
    if cfg is not None:
        per, mean = daily_km_of(run.fleet, cfg)
        days = run_days(run)
        load = monthly_load(without_nonfinite_wheels(lc, ev)[1], cfg.run.step_km, per, mean,
                            fleet=run.fleet, last_day=days[2] if days else None,
                            start_date=run.start_date)
        dated = run.start_date is not None
        figs.append(("workshop_load", "Wheels reprofiled and replaced per month of the run.",
                     plot_monthly_load(load["calendar_month"] if dated else load["month"],
                                                   load["reprofilings"], load["replacements"],
                                                   calendar=dated)))
    return figs


SECTION_FIGURES = ("order_band_map", "workshop_load")
"""Figures of :func:`report_figures` drawn in their own sections, not under "Figures"."""


def save_report_figures(run, out_dir, field_file=DEFAULT_FIELD_FILE) -> list[Path]:
    """Save the report's figures of ``run`` (a :class:`~fleetwear.fleet.run.result.FleetResult`
    or a run directory) as ``out_dir/<name>.png``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    view = report_view(_as_result(run), field_file=field_file)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return [save_png(fig, out_dir / f"{name}.png")
                for name, _, fig in report_figures(view)]


def _as_result(run, allow_incomplete: bool = False) -> FleetResult:
    """A FleetResult as it is, or the one of a run directory."""
    return run if isinstance(run, FleetResult) else read_run_dir(run, allow_incomplete=allow_incomplete)


def _extrapolated(life: dict) -> str:
    """" (extrapolated: k of n lives observed)" where the run did not see every life whole."""
    n, k = life.get("wheels"), life.get("fully_observed")
    if n is None or k is None or k >= n:
        return ""
    return f" (extrapolated: {k:,} of {n:,} lives observed)"


def _summary_rows(s: dict) -> list:
    lv = s.get("polygon_level_db") or {}
    life = s.get("life_estimate") or {}
    share = s.get("share_self_excited")
    ex = s.get("polygon_exposure") or {}
    rows = [
        ("config", esc(s.get("config_name", "n/a")), ""),
        ("growth model", esc(f"{s.get('growth_model', 'n/a')}: {s.get('growth_model_kind', '')}"), ""),
        ("wheel positions", fmt(s.get("wheels")), ""),
        ("horizon (mileage per wheel position)", fmt(s.get("horizon_km")), "km"),
        ("reprofilings per wheel per 10⁶ km", fmt(s.get("reprofilings_per_wheel_per_million_km")), "1/10⁶ km"),
        ("replacements per wheel per 10⁶ km", fmt(s.get("replacements_per_wheel_per_million_km")), "1/10⁶ km"),
        (f"mean wheel life{_extrapolated(life)}", fmt(s.get("mean_wheel_life_km")), "km"),
        (f"mean wheel life{_extrapolated(life)}", fmt(s.get("mean_wheel_life_years"), 3), "years"),
        ("share of self-excited wheel-steps", fmt(None if share is None else 100 * share, 3), "%"),
        ("polygon level, mean", fmt(lv.get("mean"), 3), "dB re 1 µm"),
        ("polygon level, median", fmt(lv.get("p50"), 3), "dB re 1 µm"),
        ("polygon level, 95th percentile", fmt(lv.get("p95"), 3), "dB re 1 µm"),
        ("polygon level 10,000 km after reprofiling, mean", fmt(ex.get("level_at_distance_db"), 3), "dB re 1 µm"),
        (f"share of wheel-km above the watch level ({fmt(ex.get('watch_level_db'))} dB)",
         fmt(None if ex.get("share_km_above_watch") is None else 100 * ex["share_km_above_watch"], 3), "%"),
        ("median self-excited frequency f₁", fmt(s.get("median_frequency_hz")), "Hz"),
        ("field check", ok_html((s.get("field_check") or {}).get("all_ok")), ""),
        ("wall time of the run", fmt(s.get("wall_time_s"), 3), "s"),
    ]
    if life:
        rows.append(("wheel lives fully observed (installed and replaced in the run)",
                     f"{fmt(life.get('fully_observed'))} of {fmt(life.get('wheels'))}", "wheels"))
        rows.append(("fleet mean diameter loss rate (used to extrapolate lives)",
                     fmt(life.get("fleet_rate_mm_per_100000_km")), "mm / 10⁵ km"))
        rows.append(("daily km for life in years", esc(daily_km_words(life.get("daily_km_source"))), ""))
    return rows


def _field_rows(fc: dict) -> list:
    rows = []
    for c in fc.get("cases", []):
        exp = c.get("expected_order")
        exp = f"{exp[0]}–{exp[1]}" if isinstance(exp, list) else fmt(exp)
        rows.append((esc(c.get("case", "")), fmt(c.get("diameter_mm")), fmt(c.get("speed_kmh")), exp,
                     fmt(c.get("modal_order")), fmt(c.get("rows")), ok_html(c.get("ok"))))
    return rows


def report_worklist(run: RunData, due_within_km: float = DEFAULT_DUE_WITHIN_KM,
                    threshold_db: float | None = None):
    """The worklist of a loaded run (:func:`fleetwear.reporting.worklist.worklist`)."""
    _, mean = daily_km_of(run.fleet, run.config)
    return worklist(run.final_state, run.config, fleet=run.fleet, events=run.events,
                    start_date=run.start_date, horizon_km=run.summary.get("horizon_km"),
                    due_within_km=due_within_km, threshold_db=threshold_db, default_daily_km=mean)


def render_report(run: RunData, *, due_within_km: float = DEFAULT_DUE_WITHIN_KM,
                  threshold_db: float | None = None, worklist_href: str | None = None,
                  growth_map=None) -> str:
    """The report page of a loaded run as an HTML string.

    ``due_within_km`` and ``threshold_db`` (default the config's) select the worklist's
    wheels; ``worklist_href``: a relative link to the worklist CSV beside the page (the CSV
    is embedded in the page in any case). ``growth_map``: a growth-map Parquet file
    (``fleetwear growth-map``) drawn in its own section.
    """
    from .._version import __version__
    s, meta, cfg = run.summary, run.metadata, run.config
    name = s.get("config_name") or meta.get("fleetwear.config_name") or run.label
    parts = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">" + HTML_GENERATOR +
             f"<title>fleetwear run report: {esc(name)}</title><style>{CSS}</style></head><body>"]
    parts.append(f"<h1>Run report: {esc(name)}</h1>")
    if cfg is not None and cfg.description:
        parts.append(f"<p>{esc(cfg.description)}</p>")
    limit = threshold_db if threshold_db is not None else (cfg.maintenance.threshold_db if cfg else None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rows = report_worklist(run, due_within_km, threshold_db) if run.final_state is not None else None
        # the first screen: dates, the verdict, the watch list
        parts.append(plan_section(run, rows, policy_words(cfg, limit)))
        parts.append(life_headline(run))
        for note in run.notes:
            parts.append(f'<p class="muted">Note: {esc(note)}</p>')
        figs = {name_: (cap, fig) for name_, cap, fig in report_figures(run)}
        if rows is not None:
            parts.append(worklist_section(run, rows, due_within_km, limit, href=worklist_href))
        load = figs.get("workshop_load")
        parts.append(workshop_section(run, figure_html(load[1], "workshop_load", load[0]) if load else ""))

    parts.append("<h2>Summary</h2>")
    parts.append(table_html(["quantity", "value", "unit"], _summary_rows(s), num_cols=(1,)))
    parts.append('<p class="muted">Wheel life: km between a wheel\'s installation and its '
                 "replacement; an end outside the run is extrapolated at the wheel position's "
                 "mean diameter loss rate (wear and reprofiling cuts) to the new or the scrap "
                 "diameter (see <code>fleetwear.fleet.run.summary</code>). Years use the daily km "
                 "of the wheel's trainset.</p>")

    fc = s.get("field_check") or {}
    tol = fc.get("tolerance") or {}
    parts.append("<h2>Field check</h2>")
    parts.append(f"<p>Self-excited wheel-steps within ±{fmt(tol.get('speed_kmh', 5))} km/h of each "
                 f"field case's speed and ±{fmt(tol.get('diameter_mm', 10))} mm of its diameter; "
                 "their most frequent dominant order must lie in the observed range. "
                 f"Overall: {ok_html(fc.get('all_ok'))}</p>")
    if fc.get("cases"):
        parts.append(table_html(["case", "diameter [mm]", "speed [km/h]", "observed order",
                             "modal order of the run", "rows", "check"], _field_rows(fc),
                            num_cols=(1, 2, 3, 4, 5)))
    else:
        parts.append('<p class="muted">no field cases</p>')

    parts.append(band_section(s.get("dominant_order_by_diameter_band") or {},
                              figs.get("order_band_map", (None, None))[1]))

    parts.append("<h2>Figures</h2>")
    for fname, (caption, fig) in figs.items():
        if fname not in SECTION_FIGURES:
            parts.append(figure_html(fig, fname, caption))
    if growth_map is not None:
        parts.append(_growth_map_section(growth_map))

    if cfg is not None and (cfg.assumptions or cfg.assumed_defaults_used):
        parts.append("<h2>Assumptions</h2>")
        if cfg.assumptions:
            parts.append(table_html(["label", "assumption"],
                                [(esc(k), esc(v)) for k, v in cfg.assumptions]))
        if cfg.assumed_defaults_used:
            from ..fleet.config import ASSUMED_DEFAULTS
            why = {a.key: a for a in ASSUMED_DEFAULTS}
            rows = [(esc(k), esc(why[k].default) if k in why else "", esc(why[k].why) if k in why else "")
                    for k in cfg.assumed_defaults_used]
            parts.append("<p>Unsourced defaults this config relies on:</p>")
            parts.append(table_html(["key", "default", "why"], rows))

    parts.append("<h2>Run</h2>")
    prov = [("run directory", esc(run.label)),
            ("fleetwear version of the run", esc(meta.get("fleetwear.version", "n/a"))),
            ("seed", esc(meta.get("fleetwear.seed", "n/a"))),
            ("physics preset", esc(meta.get("fleetwear.preset", "n/a"))),
            ("CLI overrides", esc(overrides_words(meta.get("fleetwear.overrides", "{}")))),
            ("report made with fleetwear", esc(__version__))]
    parts.append(table_html(["run", ""], prov))
    if run.config_error:
        parts.append(f'<p class="fail">The config no longer parses: {esc(run.config_error)}</p>')
    parts.append("<details><summary>Config (TOML as run)</summary>"
                 f"<pre>{esc(meta.get('fleetwear.config', ''))}</pre></details>")
    parts.append("<details><summary>Summary (raw JSON, as in summary.json)</summary>"
                 f"<pre>{esc(json.dumps(s, indent=2))}</pre></details>")
    parts.append(f'<p class="muted">Physics: {esc(CITATION)}</p>')
    parts.append("</body></html>")
    return "\n".join(parts)


def worklist_path(page: Path) -> Path:
    """Where :func:`write_report` puts the worklist CSV of the page ``page``:
    ``worklist.csv`` beside ``report.html``, ``NAME.worklist.csv`` beside any other
    ``NAME.html`` (two pages in one folder keep their own lists)."""
    page = Path(page)
    name = WORKLIST_FILE if page.name == REPORT_FILE else f"{page.stem}.{WORKLIST_FILE}"
    return page.parent / name


def _in_run_dir(folder: Path) -> bool:
    """Whether ``folder`` is a run directory (its file list is ``fleetwear run``'s)."""
    from ..fleet.run.rundir import is_run_record
    try:
        return is_run_record(RunDir(folder).info())
    except Exception:       # a damaged run.json: not a run directory to write into
        return False


def run_of_page(path, option: str, result_dir=None):
    """The :class:`~fleetwear.fleet.run.rundir.RunDir` whose own file ``path`` is (its ``report.html``
    or ``worklist.csv``), or None for a page anywhere else. A run's own file is written only by a
    report of that run (``result_dir``): anything else is one line naming ``option`` (even with
    ``force``: the run's record would no longer match its files)."""
    path = Path(path)
    if not _in_run_dir(path.parent):
        return None
    run = RunDir(path.parent)
    if not run.owns(path):
        return None
    same = result_dir is not None and Path(result_dir).resolve() == run.path.resolve()
    if not same:
        raise UserInputError(option, str(path), f"a page outside run directories; this is {run.path}'s own "
                             f"{path.name} (write the page under another name or elsewhere)")
    return run


def check_page_target(path, option: str, force: bool = False, result_dir=None) -> Path:
    """Before any work: ``path`` may receive a page (:func:`run_of_page`), and a file there is
    replaced only if it is still byte for byte the page fleetwear wrote (its seal), or with ``force``
    (:func:`fleetwear.io.paths.check_replaceable`)."""
    run_of_page(path, option, result_dir)
    return check_replaceable(path, option, force)


def _growth_map_section(path) -> str:
    from ..analysis.growth_map import GrowthMap
    from ..io.analysis import read_growth_map
    from ..plots.growth import plot_growth_map
    df, probe = read_growth_map(path)
    fig = plot_growth_map(GrowthMap.from_frame(df, probe))
    return ("<h2>Growth-rate map</h2>" + figure_html(fig, "growth_map", f"Growth rate of each order over speed and "
            f"diameter on a round wheel ({esc(Path(path).name)}, <code>fleetwear growth-map</code>; "
            "docs/wear.md): red grows, blue decays; the lines are f1/f2, 2 f1/f2 and f1/(2 f2)."))


def write_report(result: FleetResult, path, field_file=DEFAULT_FIELD_FILE, *,
                 due_within_km: float = DEFAULT_DUE_WITHIN_KM, threshold_db: float | None = None,
                 worklist_csv: bool | None = None, growth_map=None, force: bool = False) -> Path:
    """Write the self-contained report page of ``result`` to ``path`` (to a temporary name,
    then renamed: a reader never sees half a page); returns the path.

    ``field_file``: field cases drawn in figure (a) (default: Dong & Cao 2022, Table 1); the
    field check table itself is the summary's. ``due_within_km``, ``threshold_db``: the
    worklist's horizon and level (default the config's threshold). ``worklist_csv``: also
    write the worklist as ``worklist.csv`` beside the page (:func:`worklist_path`), linked
    from it; None (default): yes, except for another page than ``report.html`` inside a run
    directory (one with ``run.json``: its files are those ``fleetwear run`` writes and
    ``force`` replaces, ``worklist.csv`` among them); the page embeds the CSV in any case.
    A page that fleetwear did not write, or a worklist changed since its page was written (an
    annotated list), is not replaced unless ``force`` (:func:`check_worklist_replaceable`).
    """
    from ..io.digest import seal_page
    path = Path(path)
    run = run_of_page(path, "report", result.run_dir)
    if worklist_csv is None:      # a run directory's own report.html has its worklist.csv beside it
        worklist_csv = not _in_run_dir(path.parent) or path.name == REPORT_FILE
    check_replaceable(path, "report", force)       # the page: before any work
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        view = report_view(result, field_file=field_file)
        href, rows, mark, csv = None, None, "", None
        if worklist_csv and view.final_state is not None:
            csv = worklist_path(path)
            rows = worklist_csv_text(report_worklist(view, due_within_km, threshold_db))
            check_worklist_replaceable(path, csv, rows, force)
            href = csv.name
            mark = f'<meta name="{WORKLIST_MARK}" content="{_sha256(rows.encode())}">'
        text = render_report(view, due_within_km=due_within_km, threshold_db=threshold_db,
                             worklist_href=href, growth_map=growth_map).replace(HTML_GENERATOR, HTML_GENERATOR + mark, 1)
    if run is None:
        if rows is not None:
            atomic_replace(csv, lambda tmp: Path(tmp).write_text(rows, encoding="utf-8"))
        write_page(path, text)
        return path
    run.lock("report")        # a run's own files: recorded in its run.json as they are written
    try:
        if rows is not None:
            run.write_file(csv.name, rows.encode("utf-8"))
        run.write_file(path.name, seal_page(text, HTML_GENERATOR).encode("utf-8"))
    finally:
        run.unlock()
    return path


WORKLIST_MARK = "fleetwear-worklist-sha256"
"""The report page's record of the worklist CSV it wrote beside it (its sha256)."""


def _sha256(data: bytes) -> str:
    import hashlib
    return hashlib.sha256(data).hexdigest()


def check_worklist_replaceable(page: Path, csv: Path, new_text: str, force: bool) -> None:
    """A worklist CSV at ``csv`` is replaced only if it is the one ``page`` recorded (its sha256
    in the page's head), or the same as ``new_text`` (nothing is lost), or with ``force``; else
    (an annotated or a foreign list) a one-line UserInputError."""
    from ..errors import UserInputError
    if force or not csv.is_file():
        return
    data = csv.read_bytes()
    head = page.read_text(encoding="utf-8", errors="replace")[:8192] if page.is_file() else ""
    if data == new_text.encode("utf-8") or f'<meta name="{WORKLIST_MARK}" content="{_sha256(data)}">' in head:
        return
    raise UserInputError("report", str(csv), "a worklist as fleetwear wrote it; this one was changed or written "
                         "by someone else since (keep your notes under another name, or pass `force` to replace it)")


def build_report(run_dir, field_file=DEFAULT_FIELD_FILE, out_path=None, *,
                 allow_incomplete: bool = False, **kwargs) -> Path:
    """Write the report of a run directory (default ``run_dir/report.html``); returns its path.

    ``allow_incomplete``: also for a run still marked incomplete; otherwise such a run is
    refused. ``kwargs``: see :func:`write_report`.
    """
    result = read_run_dir(run_dir, allow_incomplete=allow_incomplete)
    out = Path(out_path) if out_path is not None else Path(run_dir) / REPORT_FILE
    return write_report(result, out, field_file=field_file, **kwargs)
