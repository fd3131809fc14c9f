"""The files of a decision study, written into a new directory: a Parquet table (pyarrow,
explicit schema, the config and the space in its metadata), PNG figures, a self-contained
HTML page and a JSON summary; ``optimise`` also writes the best policy as a ready config."""
from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .._version import __version__
from ..io.atomic import replacing
from ..plots.decide import plot_pareto, plot_sobol
from ..presets import dump_toml
from ..reporting.htmlkit import CSS, figure_html, table_html, esc, fmt
from .optimise import Optimisation, best_config, trials_table
from .sensitivity import Sensitivity


def _metadata(config, space) -> dict:
    return {b"fleetwear.config": config.toml_text.encode(), b"fleetwear.config_name": config.name.encode(),
            b"fleetwear.seed": str(config.run.seed).encode(), b"fleetwear.version": __version__.encode(),
            b"fleetwear.space": Path(space.source).read_bytes() if Path(space.source).is_file() else b""}


def _write_table(path: Path, table: pa.Table, config, space) -> None:
    with replacing(path) as tmp:
        pq.write_table(table.replace_schema_metadata(_metadata(config, space)), tmp, compression="zstd")


def _write_text(path: Path, text: str) -> None:
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _page(title: str, parts: list[str]) -> str:
    return "\n".join([f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>'
                      f"<style>{CSS}</style></head><body><h1>{esc(title)}</h1>", *parts, "</body></html>"])


def optimisation_summary(opt: Optimisation, config) -> dict:
    """The JSON-ready summary of a search (what ``optimise.json`` and the CLI's JSON hold)."""
    t = opt.trials
    best_row = None if opt.best is None else t.loc[t[t["feasible"]]["cost"].idxmin()]
    return {"config": config.name, "space": opt.space.source, "method": opt.method, "trials": len(t),
            "feasible": int(t["feasible"].sum()),
            "best": None if opt.best is None else {k: float(v) for k, v in opt.best.items()},
            "best_cost": opt.best_cost,
            "best_outputs": None if best_row is None else
            {k: (None if v != v or v is None else float(v)) for k, v in best_row.items()
             if k not in ("number", "feasible", *opt.space.names)},
            "pareto": opt.pareto()[["number", "cost", "p95_level_db"]].to_dict(orient="records")}


def sensitivity_summary(sens: Sensitivity, config, space) -> dict:
    """The JSON-ready summary of a sensitivity study (``sensitivity.json``, the CLI's JSON)."""
    return {"config": config.name, "space": space.source, "runs": len(sens.samples),
            "samples": space.samples, "indices": sens.indices.to_dict(orient="records"), "notes": sens.notes}


def write_optimisation(opt: Optimisation, config, out_dir) -> dict:
    """``trials.parquet``, ``pareto.png``, ``best.toml`` (when a trial is feasible),
    ``optimise.html`` and ``optimise.json`` in ``out_dir`` (created); returns the JSON dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _write_table(out / "trials.parquet", trials_table(opt), config, opt.space)
    t = opt.trials
    best_row = None if opt.best is None else t.loc[t[t["feasible"]]["cost"].idxmin()]
    fig = plot_pareto(t, opt.pareto(), best_row)
    fig.savefig(out / "pareto.png", dpi=110)
    best = best_config(config, opt)
    if best is not None:
        _write_text(out / "best.toml", f"# the best policy of `fleetwear optimise` over {opt.space.source}\n"
                    + dump_toml(best.to_toml_dict()))
    summary = optimisation_summary(opt, config)
    summary["best_config"] = str(out / "best.toml") if best is not None else None
    summary["files"] = (["trials.parquet", "pareto.png", "optimise.html", "optimise.json"]
                        + (["best.toml"] if best is not None else []))
    names = opt.space.names
    rows = [[str(int(r["number"]))] + [fmt(r[n]) for n in names]
            + [fmt(r["cost"]), fmt(r["p95_level_db"]), fmt(r["reprofilings_per_million_km"]),
               "yes" if r["feasible"] else "no"] for _, r in t.sort_values("cost").iterrows()]
    parts = [f"<p>{len(t)} trials ({opt.method}), {summary['feasible']} feasible, each a fleet run of "
             f"<code>{esc(config.name)}</code> with seed {config.run.seed} (the same wheels for every "
             f"policy). Cost per wheel position and 10⁶ km: {esc(json.dumps(opt.space.cost))}; "
             f"constraints: {esc(json.dumps(opt.space.constraints))}.</p>",
             "<h2>Best feasible policy</h2>",
             f"<p>{esc(json.dumps(opt.best)) if opt.best else 'none: no trial met the constraints'}"
             + (f", cost {fmt(opt.best_cost)}; written as <code>best.toml</code>" if opt.best else "") + "</p>",
             figure_html(fig, "pareto", "Cost against the 95th-percentile polygon level; the Pareto front and "
                  "the best feasible policy."),
             "<h2>Trials (cheapest first)</h2>",
             table_html(["trial", *names, "cost", "p95 level [dB]", "reprofilings / 10⁶ km", "feasible"], rows,
                    num_cols=range(0, len(names) + 4))]
    _write_text(out / "optimise.html", _page(f"Policy search: {config.name}", parts))
    _write_text(out / "optimise.json", json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def sensitivity_table(sens: Sensitivity) -> pa.Table:
    schema = pa.schema([pa.field("output", pa.string(), nullable=False),
                        pa.field("parameter", pa.string(), nullable=False)]
                       + [pa.field(k, pa.float64(), nullable=False) for k in ("S1", "S1_conf", "ST", "ST_conf")])
    return pa.Table.from_pandas(sens.indices, schema=schema, preserve_index=False)


def write_sensitivity(sens: Sensitivity, config, space, out_dir) -> dict:
    """``sobol.parquet``, ``samples.parquet``, ``sobol.png``, ``sensitivity.html`` and
    ``sensitivity.json`` in ``out_dir`` (created); returns the JSON dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _write_table(out / "sobol.parquet", sensitivity_table(sens), config, space)
    _write_table(out / "samples.parquet", pa.Table.from_pandas(sens.samples, preserve_index=False), config, space)
    fig = plot_sobol(sens.indices)
    fig.savefig(out / "sobol.png", dpi=110)
    idx = sens.indices
    summary = {**sensitivity_summary(sens, config, space),
               "files": ["sobol.parquet", "samples.parquet", "sobol.png", "sensitivity.html", "sensitivity.json"]}
    rows = [[esc(r["output"]), esc(r["parameter"]), f"{fmt(r['S1'])} ± {fmt(r['S1_conf'])}",
             f"{fmt(r['ST'])} ± {fmt(r['ST_conf'])}"] for _, r in idx.iterrows()]
    parts = [f"<p>Sobol indices of the fleet outputs over {len(space.parameters)} inputs, uniform in their "
             f"bounds; {len(sens.samples)} fleet runs of <code>{esc(config.name)}</code> (Saltelli sampling, "
             f"N = {space.samples}), 95 % bootstrap intervals ({space.resamples} resamples), by SALib. "
             "S1: the share of the output's variance an input explains alone; ST: with its interactions.</p>",
             *[f'<p class="muted">{esc(n)}</p>' for n in sens.notes],
             figure_html(fig, "sobol", "First-order and total Sobol indices with their 95 % intervals."),
             table_html(["output", "input", "S1", "ST"], rows)]
    _write_text(out / "sensitivity.html", _page(f"Sensitivity: {config.name}", parts))
    _write_text(out / "sensitivity.json", json.dumps(summary, indent=2, default=float) + "\n")
    return summary
