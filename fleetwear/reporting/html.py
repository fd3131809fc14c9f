"""The run report: one self-contained HTML page per run directory.

:func:`build_report` writes ``run_dir/report.html``: the run's provenance (config name,
fleetwear version, seed, overrides), the summary table (``summary.json``), the field check,
the dominant orders per diameter band, five figures (:mod:`fleetwear.plots.fleet`), the
config's ``[assumptions]`` labels and the config's TOML text. Figures are embedded as
base64 PNG ``data:`` URIs and the CSS is inline: the file has no external links, scripts
or fonts, and can be mailed or archived as it is.
"""
from __future__ import annotations

import base64
import html
import io
import json
import warnings
from pathlib import Path

import numpy as np

from .._version import CITATION
from ..plots import fleet as fleet_plots
from ..fleet.result import FleetResult
from .rundir import DEFAULT_FIELD_FILE, RunData, load_run, report_view

REPORT_FILE = "report.html"

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #d0d0d0; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.ok { color: #0a7a2f; font-weight: bold; }
.fail { color: #b00020; font-weight: bold; }
.muted { color: #666; font-size: 0.9em; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #e4e4e4; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
pre { background: #f7f7f7; border: 1px solid #ddd; padding: 0.8em; overflow-x: auto;
      font-size: 0.85em; }
"""


def esc(x) -> str:
    """HTML-escape ``str(x)``."""
    return html.escape(str(x), quote=True)


def fmt(v, digits: int = 4) -> str:
    """A number for a table: ``n/a`` for None/NaN, ints as they are, floats to ``digits``
    significant figures with thousands separators for big values."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return f"{int(v):,}"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not np.isfinite(f):
        return "n/a"
    if abs(f) >= 10 ** digits:
        return f"{f:,.0f}"
    return f"{f:.{digits}g}"


def figure_data_uri(fig, dpi: int = fleet_plots.DPI) -> str:
    """A figure as a ``data:image/png;base64,...`` URI."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _img(fig, alt: str, caption: str) -> str:
    return (f'<figure><img alt="{esc(alt)}" src="{figure_data_uri(fig)}">'
            f"<figcaption>{caption}</figcaption></figure>")


def _table(header, rows, num_cols=()) -> str:
    out = ["<table><thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr></thead><tbody>"]
    for r in rows:
        cells = []
        for j, c in enumerate(r):
            cls = ' class="num"' if j in num_cols else ""
            cells.append(f"<td{cls}>{c}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _ok(flag) -> str:
    if flag is None:
        return '<span class="muted">n/a</span>'
    return '<span class="ok">ok</span>' if flag else '<span class="fail">FAIL</span>'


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
    band = tuple(cfg.maintenance.threshold_orders) if cfg is not None else (10, 30)
    d_range = ((cfg.fleet.scrap_diameter_mm, cfg.fleet.new_diameter_mm) if cfg is not None else None)
    f1_txt = f"f₁ = {f1:.1f} Hz (median frequency_hz of the self-excited rows)" if f1 else "no f₁"
    figs = [
        ("order_diameter_map",
         "(a) Dominant polygon order against wheel diameter, self-excited wheel-steps (colour: "
         f"count). Stars: field cases. Curves: N = f₁πD/V for the fleet's cruise speeds, {esc(f1_txt)} "
         "(Dong &amp; Cao 2022, eqs. 4-5).",
         fleet_plots.plot_order_diameter_map(lc, run.field_cases, speeds, f1, d_range)),
        ("polygon_growth",
         "(b) Polygon level against distance since the last reprofiling: a random sample of "
         "wheels (one line per cycle), and the median and 10-90 % band of all wheel-steps.",
         fleet_plots.plot_polygon_growth(lc)),
        ("events",
         "(c) Reprofilings and replacements against the wheel's distance at the event.",
         fleet_plots.plot_event_histogram(ev)),
        ("speed_order",
         "(d) Dominant order against train speed, self-excited wheel-steps; curves "
         f"N = f₁πD/V at the scrap and new diameters, {esc(f1_txt)}.",
         fleet_plots.plot_speed_order(lc, d_range[::-1] if d_range else (), f1)),
    ]
    if run.profiles is not None and len(run.profiles):
        figs.append(("typical_wheel",
                     "(e) Typical wheel: the sampled wheel whose final polygon level is the "
                     "median, in polar form (first and final sampled profiles, deviation "
                     "magnified) and the order spectrum of its final profile "
                     "(levels dB re 1 µm, L = 10 lg(A²/2)).",
                     fleet_plots.plot_typical_wheel(run.profiles, run.deviation_um, lc, band=band)))
    return figs


def save_report_figures(run, out_dir, field_file=DEFAULT_FIELD_FILE) -> list[Path]:
    """Save the report's figures of ``run`` (a :class:`~fleetwear.fleet.result.FleetResult`
    or a run directory) as ``out_dir/<name>.png``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    view = report_view(_as_result(run), field_file=field_file)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return [fleet_plots.save_png(fig, out_dir / f"{name}.png")
                for name, _, fig in report_figures(view)]


def _as_result(run, allow_incomplete: bool = False) -> FleetResult:
    """A FleetResult as it is, or the one of a run directory."""
    return run if isinstance(run, FleetResult) else load_run(run, allow_incomplete=allow_incomplete)


def _summary_rows(s: dict) -> list:
    lv = s.get("polygon_level_db") or {}
    life = s.get("life_estimate") or {}
    share = s.get("share_self_excited")
    rows = [
        ("config", esc(s.get("config_name", "n/a")), ""),
        ("growth model", esc(f"{s.get('growth_model', 'n/a')}: {s.get('growth_model_kind', '')}"), ""),
        ("wheel positions", fmt(s.get("wheels")), ""),
        ("horizon (mileage per wheel position)", fmt(s.get("horizon_km")), "km"),
        ("reprofilings per wheel per 10⁶ km", fmt(s.get("reprofilings_per_wheel_per_million_km")), "1/10⁶ km"),
        ("replacements per wheel per 10⁶ km", fmt(s.get("replacements_per_wheel_per_million_km")), "1/10⁶ km"),
        ("mean wheel life", fmt(s.get("mean_wheel_life_km")), "km"),
        ("mean wheel life", fmt(s.get("mean_wheel_life_years"), 3), "years"),
        ("share of self-excited wheel-steps", fmt(None if share is None else 100 * share, 3), "%"),
        ("polygon level, mean", fmt(lv.get("mean"), 3), "dB re 1 µm"),
        ("polygon level, median", fmt(lv.get("p50"), 3), "dB re 1 µm"),
        ("polygon level, 95th percentile", fmt(lv.get("p95"), 3), "dB re 1 µm"),
        ("median self-excited frequency f₁", fmt(s.get("median_frequency_hz")), "Hz"),
        ("field check", _ok((s.get("field_check") or {}).get("all_ok")), ""),
        ("wall time of the run", fmt(s.get("wall_time_s"), 3), "s"),
    ]
    if life:
        rows.append(("wheel lives fully observed (installed and replaced in the run)",
                     f"{fmt(life.get('fully_observed'))} of {fmt(life.get('wheels'))}", "wheels"))
        rows.append(("fleet mean diameter loss rate (used to extrapolate lives)",
                     fmt(life.get("fleet_rate_mm_per_100000_km")), "mm / 10⁵ km"))
        rows.append(("daily km for life in years", esc(life.get("daily_km_source")), ""))
    return rows


def _field_rows(fc: dict) -> list:
    rows = []
    for c in fc.get("cases", []):
        exp = c.get("expected_order")
        exp = f"{exp[0]}–{exp[1]}" if isinstance(exp, list) else fmt(exp)
        rows.append((esc(c.get("case", "")), fmt(c.get("diameter_mm")), fmt(c.get("speed_kmh")), exp,
                     fmt(c.get("modal_order")), fmt(c.get("rows")), _ok(c.get("ok"))))
    return rows


def _band_table(by_band: dict) -> str:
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
    return _table(["diameter band [mm]"] + [f"N = {o}" for o in orders] + ["total", "modal N"], rows,
                  num_cols=range(1, n + 3))


def render_report(run: RunData) -> str:
    """The report page of a loaded run as an HTML string."""
    from .._version import __version__
    s, meta, cfg = run.summary, run.metadata, run.config
    name = s.get("config_name") or meta.get("fleetwear.config_name") or run.label
    parts = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<title>fleetwear run report: {esc(name)}</title><style>{CSS}</style></head><body>"]
    parts.append(f"<h1>Run report: {esc(name)}</h1>")
    if cfg is not None and cfg.description:
        parts.append(f"<p>{esc(cfg.description)}</p>")
    prov = [("run directory", esc(run.label)),
            ("fleetwear version of the run", esc(meta.get("fleetwear.version", "n/a"))),
            ("seed", esc(meta.get("fleetwear.seed", "n/a"))),
            ("physics preset", esc(meta.get("fleetwear.preset", "n/a"))),
            ("CLI overrides", esc(meta.get("fleetwear.overrides", "{}"))),
            ("report made with fleetwear", esc(__version__))]
    parts.append(_table(["run", ""], prov))
    for note in run.notes:
        parts.append(f'<p class="muted">Note: {esc(note)}</p>')

    parts.append("<h2>Summary</h2>")
    parts.append(_table(["quantity", "value", "unit"], _summary_rows(s), num_cols=(1,)))
    parts.append('<p class="muted">Wheel life: km between a wheel\'s installation and its '
                 "replacement; an end outside the run is extrapolated at the wheel position's "
                 "mean diameter loss rate (wear and reprofiling cuts) to the new or the scrap "
                 "diameter (see <code>fleetwear.fleet.summary</code>). Years use the daily km "
                 "of the wheel's trainset.</p>")

    fc = s.get("field_check") or {}
    tol = fc.get("tolerance") or {}
    parts.append("<h2>Field check</h2>")
    parts.append(f"<p>Self-excited wheel-steps within ±{fmt(tol.get('speed_kmh', 5))} km/h of each "
                 f"field case's speed and ±{fmt(tol.get('diameter_mm', 10))} mm of its diameter; "
                 "their most frequent dominant order must lie in the observed range. "
                 f"Overall: {_ok(fc.get('all_ok'))}</p>")
    if fc.get("cases"):
        parts.append(_table(["case", "diameter [mm]", "speed [km/h]", "observed order",
                             "modal order of the run", "rows", "check"], _field_rows(fc),
                            num_cols=(1, 2, 3, 4, 5)))
    else:
        parts.append('<p class="muted">no field cases</p>')

    parts.append("<h2>Dominant order by diameter band (self-excited wheel-steps)</h2>")
    parts.append(_band_table(s.get("dominant_order_by_diameter_band") or {}))

    parts.append("<h2>Figures</h2>")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for fname, caption, fig in report_figures(run):
            parts.append(_img(fig, fname, caption))

    if cfg is not None and (cfg.assumptions or cfg.assumed_defaults_used):
        parts.append("<h2>Assumptions</h2>")
        if cfg.assumptions:
            parts.append(_table(["label", "assumption"],
                                [(esc(k), esc(v)) for k, v in cfg.assumptions]))
        if cfg.assumed_defaults_used:
            from ..fleet.config import ASSUMED_DEFAULTS
            why = {a.key: a for a in ASSUMED_DEFAULTS}
            rows = [(esc(k), esc(why[k].default) if k in why else "", esc(why[k].why) if k in why else "")
                    for k in cfg.assumed_defaults_used]
            parts.append("<p>Unsourced defaults this config relies on:</p>")
            parts.append(_table(["key", "default", "why"], rows))

    parts.append("<h2>Config (TOML as run)</h2>")
    if run.config_error:
        parts.append(f'<p class="fail">The config no longer parses: {esc(run.config_error)}</p>')
    parts.append(f"<pre>{esc(meta.get('fleetwear.config', ''))}</pre>")
    parts.append("<h2>Summary (raw JSON)</h2>")
    parts.append(f"<pre>{esc(json.dumps(s, indent=2))}</pre>")
    parts.append(f'<p class="muted">Physics: {esc(CITATION)}</p>')
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(result: FleetResult, path, field_file=DEFAULT_FIELD_FILE) -> Path:
    """Write the self-contained report page of ``result`` to ``path`` (to a temporary name,
    then renamed: a reader never sees half a page); returns the path.

    ``field_file``: field cases drawn in figure (a) (default: Dong & Cao 2022, Table 1); the
    field check table itself is the summary's.
    """
    from ..io.atomic import atomic_replace
    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        text = render_report(report_view(result, field_file=field_file))
    atomic_replace(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return path


def build_report(run_dir, field_file=DEFAULT_FIELD_FILE, out_path=None, *,
                 allow_incomplete: bool = False) -> Path:
    """Write the report of a run directory (default ``run_dir/report.html``); returns its path.

    ``allow_incomplete``: also for a run still marked incomplete; otherwise such a run is
    refused. See :func:`write_report`.
    """
    result = load_run(run_dir, allow_incomplete=allow_incomplete)
    out = Path(out_path) if out_path is not None else Path(run_dir) / REPORT_FILE
    return write_report(result, out, field_file=field_file)
