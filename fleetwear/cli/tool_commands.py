"""The tool subcommands: ``presets``, ``calibrate``, ``demo`` and ``bench``."""
from __future__ import annotations

import sys
from pathlib import Path

from .. import api
from .command import Command, add_preset
from .output import emit, real_stdout


def _args_presets(p):
    pass


def cmd_presets(args):
    from ..presets import available_presets, load_preset
    rows = []
    for name, path in available_presets().items():
        p = load_preset(name)
        rows.append({"name": name, "source": p.source, "file": str(path),
                     "assumptions": list(p.assumptions)})
    text = "\n".join(f"{r['name']:28s} {r['source']}" for r in rows)
    emit({"presets": rows}, args.json, text)


def _args_calibrate(p):
    add_preset(p, "dong-cao-2022")
    p.add_argument("--targets", required=True, help="targets TOML file (e.g. configs/calibration-targets.toml)")
    p.add_argument("--out", required=True, help="output preset TOML file")
    p.add_argument("--name", help="name of the new preset (default: the --out file's stem)")
    p.add_argument("--starts", type=int, default=16, help="number of least-squares starts")
    p.add_argument("--seed", type=int, default=0, help="seed of the starting points")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (fits done) on stderr")


def cmd_calibrate(args):
    obj = api.calibrate(args.preset, args.targets, args.out, name=args.name, starts=args.starts, seed=args.seed,
                        progress=not args.no_progress)
    lines = [f"wrote {obj['out']} (preset {obj['preset']!r}); fitted parameters:"]
    lines += [f"  {n} = {v:.6g}   bounds {obj['bounds'][n]}" for n, v in obj["fitted"].items()]
    lines.append("targets:")
    for r in obj["targets"]:
        res_s = "n/a" if r["residual"] is None else f"{r['residual']:+.3g}"
        lines.append(f"  [{'ok' if r['met'] else 'MISSED'}] {r['target']}: residual {res_s}; {r['detail']}")
    if not obj["all_met"]:
        lines.append("not every target can be met within the bounds: see MISSED above")
    emit(obj, args.json, "\n".join(lines))
    return 0 if obj["all_met"] else 1


def _args_demo(p):
    p.add_argument("--out", default="reports/demo", help="directory for the figures and the fleet run "
                   "(its own, so that it never replaces a run of `fleetwear run`)")
    add_preset(p)
    p.add_argument("--no-fleet", action="store_true", help="skip the default fleet run")
    p.add_argument("--paper", action="store_true", help="also the paper's figures (minutes; `fleetwear paper` alone)")
    p.add_argument("--no-paper", action="store_true", help="without the paper's figures (the default)")
    p.add_argument("--wheels", type=int, help="fleet run: number of wheels (overrides fleet.wheels)")
    p.add_argument("--horizon-km", type=float, help="fleet run: simulated mileage [km] (overrides run.horizon_km)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (stages, figures, fleet steps) on stderr")


def cmd_demo(args):
    """The default studies: stability figure, the default fleet run (and with ``--paper`` the paper's figures)."""
    obj = api.demo(args.out, args.preset, fleet=not args.no_fleet, paper=args.paper and not args.no_paper,
                   wheels=args.wheels,
                   horizon_km=args.horizon_km, progress=not args.no_progress)
    lines = [f"wrote {obj['figures'][0]}; Hopf points in β: " + ", ".join(f"{b:.4f}" for b in obj["hopf_beta"])]
    if obj["paper"]:
        lines.append(f"wrote the paper's figures into {Path(args.out) / 'paper'}")
    if "fleet" in obj:
        f = obj["fleet"]
        lines.append(f"wrote the fleet run {f['out']} in {f['wall_time_s']:.0f} s "
                     f"(field check {'ok' if f['field_check_ok'] else 'NOT ok'})")
    emit(obj, args.json, "\n".join(lines))


def _args_bench(p):
    from ..presets import DEFAULT_PRESET
    p.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096, 16384], help="fleet sizes [wheels]")
    p.add_argument("--window", type=float, default=0.02, help="simulated window per timed run [s]")
    p.add_argument("--threads", type=int, default=None, help="Taichi CPU threads (default $FLEETWEAR_THREADS or all)")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help=f"parameter preset: a name or a .toml file (default {DEFAULT_PRESET})")
    p.add_argument("--repeats", type=int, default=5, help="timed runs per engine and size (the best counts)")
    p.add_argument("--wear-slots", type=int, default=None,
                   help="revolution slots of the wear section (default: the wear model's, 2; 0: none)")
    p.add_argument("--no-per-core", action="store_true", help="skip the per-core child process (1 thread)")
    p.add_argument("--no-fleet", action="store_true", help="skip the fleet run in a fresh process")
    p.add_argument("--quick", action="store_true", help="small sizes and windows, for a smoke test")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (cases done) or lines on stderr")


MAX_BENCH_WHEELS = 2**20
"""Largest fleet size of ``bench --sizes`` [wheels] (each size is timed on every engine)."""


def _check_bench(args) -> None:
    """The benchmark's numbers, each in its range, before anything is timed."""
    from ..analysis.studies import MAX_REVOLUTIONS
    from ..errors import UserInputError, require_positive
    from ..taichi_runtime import MAX_THREADS
    for n in args.sizes:
        if not 1 <= n <= MAX_BENCH_WHEELS:
            raise UserInputError("--sizes", n, f"fleet sizes in 1..{MAX_BENCH_WHEELS} wheels")
    require_positive("--window", args.window, 60.0)
    for opt, v, lo, hi in (("--threads", args.threads, 1, MAX_THREADS), ("--repeats", args.repeats, 1, 1000),
                           ("--wear-slots", args.wear_slots, 0, int(MAX_REVOLUTIONS))):
        if v is not None and not lo <= v <= hi:
            raise UserInputError(opt, v, f"an integer in {lo}..{hi}")


def cmd_bench(args):
    """Print the benchmark's one JSON object on stdout (progress on stderr)."""
    import json
    from dataclasses import replace

    from .. import bench
    _check_bench(args)
    plan = bench.BenchmarkPlan(sizes=tuple(args.sizes), duration_s=args.window, threads=args.threads,
                               preset=args.preset, repeats=args.repeats, numpy_repeats=args.repeats,
                               wear_slots=args.wear_slots, per_core=not args.no_per_core)
    if args.quick:
        plan = replace(plan, **bench.QUICK)
    if args.no_fleet:
        plan = replace(plan, fleet_wheels=0)
    log = None if args.no_progress else (lambda *a: print(*a, file=sys.stderr, flush=True))
    result = bench.run_benchmark_quietly(plan, log=log, progress=not args.no_progress)
    print(json.dumps(result), file=real_stdout(), flush=True)
    return 0


COMMANDS = (
    Command("presets", "list the parameter presets and their sources", _args_presets, cmd_presets),
    Command("calibrate", "fit free preset parameters to a TOML file of targets", _args_calibrate, cmd_calibrate),
    Command("demo", "the default study: writes figures into --out", _args_demo, cmd_demo),
    Command("bench", "benchmark the engines (prints JSON)", _args_bench, cmd_bench),
)
