"""The decision subcommands: ``optimise`` (the best maintenance policy) and ``sensitivity``
(Sobol indices), each over a space file (``docs/optimise.md``), thin over :mod:`fleetwear.api`."""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from .. import api
from ..errors import UserInputError
from .command import Command, add_cluster
from .fleet_commands import MAX_ESTIMATE_H, check_estimate
from .output import emit

DEFAULT_DIR = Path("reports")


def _common(p):
    p.add_argument("config", help="fleet config TOML file (docs/config.md)")
    p.add_argument("--space", required=True, help="space TOML file: the parameters and their bounds (docs/optimise.md)")
    p.add_argument("--out", help="directory to create for the study's files (default reports/<config name>-<study>/)")
    p.add_argument("--force", action="store_true", help="write into --out even if it exists")
    p.add_argument("--wheels", type=int, help="number of wheels of every run (overrides fleet.wheels)")
    p.add_argument("--horizon-km", type=float, help="mileage of every run [km] (overrides run.horizon_km)")
    p.add_argument("--threads", type=int, help="CPU threads of the engine (overrides run.threads)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--yes", action="store_true",
                   help=f"run even when the estimated time of all its runs is above {MAX_ESTIMATE_H:g} h")
    add_cluster(p, "trials or samples")


def _out(args, cfg, study) -> Path:
    from ..io.paths import check_writable
    out = Path(args.out) if args.out is not None else DEFAULT_DIR / f"{cfg.name}-{study}"
    if str(args.out) == "":
        raise UserInputError("--out", "", "a directory name (not empty)")
    if out.exists() and not args.force:
        raise UserInputError("--out", str(out), "a directory that does not exist yet (or pass --force)")
    return check_writable(out, "--out", directory=True)


def _args_optimise(p):
    _common(p)
    p.add_argument("--trials", type=int, help="number of trials (overrides search.trials)")


def _args_sensitivity(p):
    _common(p)
    p.add_argument("--samples", type=int, help="Saltelli base samples N, a power of 2 (overrides sobol.samples)")


def _prepare(args, study):
    """The config, the --out folder and the space, checked before any work: the local workers, and
    the estimated time of all the study's fleet runs (``run``'s guard, :func:`check_estimate`)."""
    from ..fleet.run.distributed import check_local_workers
    cfg = api.load_config(args.config, wheels=args.wheels, horizon_km=args.horizon_km, threads=args.threads)
    out = _out(args, cfg, study)
    check_local_workers(args.workers)
    if study == "optimise":
        space = api.study_space(args.space, trials=args.trials)
        runs = space.trials
    else:
        from ..decide.sensitivity import runs_needed
        space = api.study_space(args.space, samples=args.samples)
        runs = runs_needed(space)
    check_estimate(cfg, args, runs, "an optimisation" if study == "optimise" else "a sensitivity study")
    return cfg, out, space


def cmd_optimise(args):
    cfg, out, space = _prepare(args, "optimise")
    with contextlib.redirect_stdout(sys.stderr):
        summary = api.optimise(cfg, space, out=out, workers=args.workers, scheduler=args.scheduler,
                               progress=not args.no_progress)
    best = summary["best"]
    text = (f"wrote {out}/: {summary['trials']} trials ({summary['method']}), {summary['feasible']} feasible; "
            + (f"best {best} at cost {summary['best_cost']:.4g}, written as {summary['best_config']}"
               if best else "no trial met the constraints"))
    emit(summary, args.json, text)


def cmd_sensitivity(args):
    cfg, out, space = _prepare(args, "sensitivity")
    with contextlib.redirect_stdout(sys.stderr):
        summary = api.sensitivity(cfg, space, out=out, workers=args.workers, scheduler=args.scheduler,
                                  progress=not args.no_progress)
    lines = [f"wrote {out}/: {summary['runs']} fleet runs"]
    lines += [f"  {r['output']:28s} {r['parameter']:40s} S1 {r['S1']:+.3f} ± {r['S1_conf']:.3f}   "
              f"ST {r['ST']:+.3f} ± {r['ST_conf']:.3f}" for r in summary["indices"]]
    lines += [f"  note: {n}" for n in summary["notes"]]
    emit(summary, args.json, "\n".join(lines))


COMMANDS = (
    Command("optimise", "search the maintenance policy that minimises a cost (Optuna / SciPy), each trial a fleet run",
            _args_optimise, cmd_optimise),
    Command("sensitivity", "Sobol indices of the fleet outputs over a space of inputs (SALib)",
            _args_sensitivity, cmd_sensitivity),
)
