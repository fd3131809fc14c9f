"""The fleet subcommands: ``run``, ``report`` and ``compare``, thin over :mod:`fleetwear.api`
(:data:`COMMANDS`, listed by :mod:`fleetwear.cli.main`).

Every user mistake (missing or bad config, an existing ``--out`` without ``--force``, a
directory that is not a run directory) raises :class:`~fleetwear.errors.UserInputError`
before anything is written.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
from pathlib import Path

from .. import api
from ..errors import UserInputError
from .command import Command, add_cluster
from .output import emit

DEFAULT_REPORTS_DIR = Path("reports")
"""``run`` writes into ``reports/<config name>/`` unless ``--out`` is given."""

DEFAULT_COMPARE_FILE = DEFAULT_REPORTS_DIR / "compare.html"
"""``compare`` writes its page here unless ``--out`` is given."""

CPU_S_PER_WHEEL_STEP = 0.04
"""CPU time of one wheel and mileage step with the closed loop: 0.031 measured with
configs/crh3-fleet.toml, 10,000 wheels x 2 steps (612 CPU-s, docs/performance.md, issue 12),
rounded up for the later steps of a life, which take more windows (7-9 against 5.4); the basis
of ``run``'s estimate [s]."""

TABLE_S_PER_WHEEL_STEP = 1e-4
"""CPU time of one wheel and mileage step read from the trajectory tables, with its rows, their
Parquet and the summary: about 40 µs measured (``make bench``, fleet section), rounded up [s]."""

MAX_ESTIMATE_H = 12.0
"""``run``, ``optimise`` and ``sensitivity`` refuse work estimated above this many hours, unless
``--yes`` [h]."""


def estimated_hours(cfg, workers=None) -> float:
    """Wall time a run of ``cfg`` takes here, roughly: its closed-loop wheel-steps (every wheel-step
    of a closed-loop run; a table run's nodes not yet built and its audit,
    :func:`fleetwear.fleet.run.tables.closed_loop_wheel_steps`) x CPU time per wheel-step, plus a
    table run's wheel-steps at :data:`TABLE_S_PER_WHEEL_STEP`, over the threads (or the local
    workers) [h]."""
    from ..fleet.run.audit import audit_wheel_steps
    from ..fleet.run.tables import closed_loop_wheel_steps
    parallel = workers if workers else max(1, min(cfg.run.threads, os.cpu_count() or 1))
    closed = closed_loop_wheel_steps(cfg) + audit_wheel_steps(cfg)
    tabled = cfg.fleet.wheels * cfg.run.n_steps if cfg.physics.growth_model != "closed-loop" else 0
    return (closed * CPU_S_PER_WHEEL_STEP + tabled * TABLE_S_PER_WHEEL_STEP) / parallel / 3600.0


def check_estimate(cfg, args, runs: int = 1, what: str = "a run") -> None:
    """Refuse, before any work and unless ``args.yes``, ``runs`` fleet runs of ``cfg`` estimated
    above :data:`MAX_ESTIMATE_H` here (:func:`estimated_hours`), naming the size's options when
    they set it, else its config keys."""
    hours = runs * estimated_hours(cfg, args.workers)
    if hours > MAX_ESTIMATE_H and not args.yes:
        given = args.wheels is not None or args.horizon_km is not None     # else the config set the size
        many = f"{runs:,} runs of " if runs > 1 else ""
        raise UserInputError("--wheels/--horizon-km" if given else "fleet.wheels/run.horizon_km",
                             f"{many}{cfg.fleet.wheels} wheels x {cfg.run.n_steps} steps",
                             f"{what} of at most {MAX_ESTIMATE_H:g} h here (estimated {hours:,.0f} h at "
                             f"{CPU_S_PER_WHEEL_STEP:g} CPU-s per wheel-step); pass --yes to run it anyway")


def _args_run(p):
    p.add_argument("config", help="fleet config TOML file (docs/config.md)")
    p.add_argument("--out", help="run directory to create (default reports/<config name>/)")
    p.add_argument("--force", action="store_true", help="replace an earlier run directory at --out")
    p.add_argument("--wheels", type=int, help="number of wheels (overrides fleet.wheels)")
    p.add_argument("--horizon-km", type=float, help="simulated mileage [km] (overrides run.horizon_km)")
    p.add_argument("--seed", type=int, help="random seed (overrides run.seed)")
    p.add_argument("--threads", type=int, help="CPU threads of the engine (overrides run.threads)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster(p, "shards")
    p.add_argument("--shard-wheels", type=int, metavar="N",
                   help="wheels per shard (overrides run.shard_wheels; default: the fleet "
                        "spread over the workers, at most 4096)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run in --out from its last checkpoint")
    p.add_argument("--initial-profiles", metavar="FILE",
                   help="measured wheels (CSV, docs/measurements.md): each listed wheel starts from its "
                        "measured diameter and profile")
    p.add_argument("--yes", action="store_true",
                   help=f"run even when the estimated time is above {MAX_ESTIMATE_H:g} h")
    p.add_argument("--audit-wheels", type=int, metavar="N",
                   help="re-run N sampled wheels with the closed loop on the same inputs and report the "
                        "agreement (overrides run.audit_wheels; default: 8 for runs of 1,000 wheels and more)")
    p.add_argument("--no-report", action="store_true",
                   help="write no report.html and worklist.csv (2 s of a small run; `fleetwear report DIR` "
                        "writes them later)")


def _args_report(p):
    p.add_argument("dir", help="run directory (written by `fleetwear run`)")
    p.add_argument("--growth-map", metavar="FILE",
                   help="also draw this growth-rate map (a .parquet of `fleetwear growth-map`)")
    p.add_argument("--force", action="store_true",
                   help="replace a report.html or worklist.csv that fleetwear did not write or that was edited")


def _args_compare(p):
    p.add_argument("dirs", nargs="+", metavar="DIR", help="two or more run directories")
    p.add_argument("--out", help=f"HTML file to write (default {DEFAULT_COMPARE_FILE})")
    p.add_argument("--force", action="store_true",
                   help="replace a file at --out that fleetwear did not write or that was edited (never a run's own report)")


def _run_dir(path, where: str) -> Path:
    """A complete run directory, else a one-line UserInputError
    (:meth:`fleetwear.fleet.run.rundir.RunDir.check_readable`)."""
    from ..fleet.run.rundir import RunDir
    return RunDir(path).check_readable(where).path


def _field_lines(fc: dict) -> list[str]:
    lines = []
    for c in fc.get("cases", []):
        exp = c["expected_order"]
        exp = f"{exp[0]}-{exp[1]}" if isinstance(exp, list) else str(exp)
        got = "none" if c["modal_order"] is None else str(c["modal_order"])
        lines.append(f"field check {c['case']}: D = {c['diameter_mm']:g} mm, V = {c['speed_kmh']:g} km/h, "
                     f"observed order {exp}, modal order {got} over {c['rows']} self-excited "
                     f"wheel-steps: {'ok' if c['ok'] else 'FAIL'}")
    if not lines:
        lines.append("field check: no field cases")
    return lines


def cmd_run(args):
    from ..fleet.run.distributed import check_local_workers
    from ..fleet.run.rundir import RunDir
    cfg = api.load_config(args.config, wheels=args.wheels, horizon_km=args.horizon_km, seed=args.seed,
                          threads=args.threads, shard_wheels=args.shard_wheels, audit_wheels=args.audit_wheels)
    if args.out == "":
        raise UserInputError("--out", "", "a directory name (not empty)")
    out = Path(args.out) if args.out is not None else DEFAULT_REPORTS_DIR / cfg.name
    if args.resume and args.force:
        raise UserInputError("--resume", True, "either --resume or --force, not both")
    check_local_workers(args.workers)
    check_estimate(cfg, args)
    # before any work (run_fleet checks again)
    if args.resume:
        cfg = RunDir(out).with_stored_overrides(cfg)
        RunDir(out).check_resume(cfg)
    else:
        RunDir(out).check_new(args.force)
    # the run initialises Taichi with cfg.run.threads (= --threads when given). Taichi
    # prints its banner to stdout (on import and on ti.init): keep stdout for the result.
    try:
        with contextlib.redirect_stdout(sys.stderr):
            result = api.run(cfg, out, workers=args.workers, scheduler=args.scheduler,
                             progress=not args.no_progress, force=args.force, resume=args.resume,
                             initial_profiles=args.initial_profiles, write_report=not args.no_report)
    except KeyboardInterrupt:
        sys.stderr.write(_interrupted(args, out) + "\n")
        raise
    except OSError as exc:      # disk full, permissions: say what was kept
        if RunDir(out).checkpoints():
            exc.fleetwear_hint = (f"the run in {out} keeps what it committed; continue it with "
                                  f"`fleetwear run {args.config} --out {out} --resume`")
        raise
    summary = result.to_dict()
    if args.json:
        emit(summary, True, None)
        return 0
    fc = summary.get("field_check") or {}
    n_ev = summary.get("events") or {}
    head = (f"wrote {out}/: {summary['wheels']} wheels x {summary['steps']} steps "
            f"({summary['horizon_km']:g} km), {n_ev.get('reprofile', 0)} reprofilings, "
            f"{n_ev.get('replace', 0)} replacements, {summary['wall_time_s']:.1f} s "
            f"on {summary['threads']} thread(s), {summary['shards']} shard(s)"
            + (f", {summary['nonfinite_wheels']} non-finite wheel(s)" if summary.get("nonfinite_wheels") else ""))
    tail = f"field check: {'all ok' if fc.get('all_ok') else 'NOT all ok'}"
    emit(summary, False, "\n".join([head, *_field_lines(fc), tail]))
    return 0


def cmd_report(args):
    run_dir = _run_dir(args.dir, "DIR")
    out = api.report(api.load_run(run_dir), run_dir / "report.html", growth_map=args.growth_map, force=args.force)
    files = api.report_files(out)
    emit({"report": str(out), "files": [str(f) for f in files]}, args.json,
         "\n".join(f"wrote {f}" for f in files))
    return 0


def _interrupted(args, out: Path) -> str:
    """What an interrupted ``run`` kept, and the command that continues it."""
    from ..fleet.run.rundir import RunDir
    run_dir = RunDir(out)
    kept = run_dir.checkpoints()
    if not kept:
        again = "the run it was to replace is unchanged; " if args.force and out.is_dir() else ""
        return (f"fleetwear run: interrupted before the first checkpoint: nothing could be kept; "
                f"{again}start again with the same command")
    info = run_dir.info() or {}
    n_shards = -(-int(info.get("wheels", 1)) // int(info.get("shard_wheels", 1) or 1))
    steps = run_dir.committed_steps(n_shards)
    total = info.get("steps", "?")
    return (f"fleetwear run: interrupted; {len(kept)} of {n_shards} shard(s) have a checkpoint, "
            f"all shards have {steps} of {total} steps committed, in {out}; continue with:\n"
            f"  fleetwear run {args.config} --out {out} --resume")


def _compare_out(path, force: bool = False) -> Path:
    from ..io.paths import check_writable
    from ..reporting.html import check_page_target
    out = Path(path) if path else DEFAULT_COMPARE_FILE
    if out.suffix.lower() not in (".html", ".htm"):
        raise UserInputError("--out", str(out), "an .html file")
    return check_page_target(check_writable(out, "--out"), "--out", force)


def _nan_to_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return _nan_to_none(v.item())
    return v


def cmd_compare(args):
    import warnings

    import pandas as pd

    from ..reporting.compare import METRICS
    if len(args.dirs) < 2:
        raise UserInputError("DIR", args.dirs, "at least two run directories to compare")
    dirs = [_run_dir(d, f"DIR {i + 1}") for i, d in enumerate(args.dirs)]
    out = _compare_out(args.out, args.force)
    resolved = [Path(d).resolve() for d in dirs]
    for i, d in enumerate(resolved):      # `compare A A`: allowed, but said
        if d in resolved[:i]:
            sys.stderr.write(f"fleetwear compare: note: DIR {i + 1} is DIR {resolved.index(d) + 1} "
                             f"({args.dirs[i]}): a run compared with itself, every difference is 0\n")
    out.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", message="compare: .* given twice")     # the note above said it
        runs = [api.load_run(d) for d in dirs]
        table = api.compare(runs, out, force=args.force)
    rows = [{k: _nan_to_none(v) for k, v in r.items()} for r in table.to_dict(orient="records")]
    unlike = api.unlike_runs(runs)
    if args.json:
        emit({"runs": rows, "html": str(out), "not_like_with_like": unlike}, True, None)
        return 0
    units = {m[0]: m[2] for m in METRICS}
    shown = table.copy()
    shown.columns = [f"{c} [{units[c]}]" if c in units else c for c in shown.columns]
    with pd.option_context("display.width", 200, "display.max_columns", None,
                           "display.float_format", "{:.4g}".format):
        text = shown.to_string(index=False)
    notes = "".join(f"\nwarning: {w}" for w in unlike)
    emit({"runs": rows, "html": str(out), "not_like_with_like": unlike}, False, f"{text}{notes}\nwrote {out}")
    return 0


COMMANDS = (
    Command("run", "simulate a fleet's wheel lifecycle: Parquet tables, summary.json, report.html",
            _args_run, cmd_run),
    Command("report", "rebuild report.html of a run directory from its data", _args_report, cmd_report),
    Command("compare", "compare run directories: a table and an HTML page of bar charts",
            _args_compare, cmd_compare),
)
