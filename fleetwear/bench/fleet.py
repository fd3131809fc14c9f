"""The ``"fleet"`` sections: a small closed-loop fleet run in a fresh process, as a user starts one
(:func:`fleet_run_cost`), and a fleet life by the trajectory tables, cold and with its tables built
(:func:`fleet_life_cost`).

The child is ``python -c`` with :data:`CHILD` (a user's script: ``import fleetwear``,
:func:`fleetwear.init`, :func:`fleetwear.load_config`, :func:`fleetwear.run` into a run
directory, :func:`fleetwear.report`); it stamps the wall clock after each part and after each
mileage step's dynamics (``fleet.run.hooks.STEP_HOOK``, called once a step's wheels are marched
through it, before its maintenance and table rows, which take milliseconds). The seconds to
the first step run from the launch of the process (interpreter start, imports, Taichi init,
kernel compile or offline-cache load, step 0). With ``cold``, a first child runs the same
fleet with an empty Taichi offline cache (``TI_OFFLINE_CACHE_FILE_PATH``: every kernel
compiled, as on a fresh machine) and the timed child then uses that cache (every kernel
loaded from it).
"""
from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from .common import CHILD_MARK, rounded, run_child

#: wheels and mileage steps of the fleet section (about 20 s per child on this 2-core machine)
FLEET_WHEELS = 64
FLEET_STEPS = 4

CHILD = f"""
import json, sys, time
t = {{"start": time.time()}}
a = json.loads(sys.argv[1])
import fleetwear
from fleetwear.fleet.run import hooks
t["import"] = time.time()
steps = []   # (step, wheels, time) of every shard's steps, in the order they ran
hooks.STEP_HOOK = lambda step, wheel_id, profiles: steps.append((int(step), len(wheel_id), time.time()))
fleetwear.init(a["threads"])
t["taichi_init"] = time.time()
import tomllib
raw = tomllib.loads(open(a["config"], encoding="utf-8").read())
raw.setdefault("name", "crh3-fleet")
if a.get("growth_model"):
    raw["physics"]["growth_model"] = a["growth_model"]
if a.get("fresh_wheels"):
    raw["fleet"].pop("initial_age_km", None)
cfg = fleetwear.load_config(raw, wheels=a["wheels"], horizon_km=a["horizon_km"], threads=a["threads"],
                            audit_wheels=a.get("audit_wheels"))
t["config"] = time.time()
result = fleetwear.run(cfg, out=a["out"], progress=False, write_report=False)
t["run"] = time.time()
from fleetwear.fleet.run.rundir import RunDir   # what load_run, report and compare check first
checked = RunDir(a["out"]).check_readable()
t["verify"] = time.time()
if a["report"]:
    fleetwear.report(result, a["out"] + "/report.html")
t["report"] = time.time()
import resource
info = {{"growth_model": cfg.physics.growth_model, "shards": result.info.get("shards"),
        "threads": result.info.get("threads"), "tables": result.info.get("tables"),
        "audit_wall_s": (result.summary.get("audit") or {{}}).get("wall_s"),
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "rows": result.tables["lifecycle"].num_rows,
        "run_dir_mib": sum(p.stat().st_size for p in checked.data_files().values()) / 2**20}}
print({CHILD_MARK!r} + json.dumps({{"t": t, "steps": steps, "info": info}}), flush=True)
"""


def _child(args: dict, env=None, timeout_s=600) -> dict:
    """One fresh fleet process: its stamps relative to the launch [s]."""
    launch = time.time()
    out, _ = run_child(["-c", CHILD, json.dumps(args)], timeout_s, env=env, what="the fleet child")
    exit_s = time.time() - launch
    t = {k: v - launch for k, v in out["t"].items()}
    # every shard's steps (shards run one after another): the first is the first shard's step 0
    done = [(int(w), float(v) - launch) for _, w, v in out["steps"]]
    marks = [s for _, s in done]
    first = marks[0]
    later = marks[-1] - first
    parts = {"python_start": t["start"], "import": t["import"] - t["start"],
             "taichi_init": t["taichi_init"] - t["import"], "config": t["config"] - t["taichi_init"],
             "first_step": first - t["config"], "later_steps": later, "tables_and_summary": t["run"] - marks[-1],
             "verify": t["verify"] - t["run"], "report": t["report"] - t["verify"], "exit": exit_s - t["report"]}
    if not args["report"]:
        parts["exit"] += parts.pop("report")
    res = {"seconds_to_first_step": rounded(first, 3), "wall_s": rounded(exit_s, 3),
           "parts_s": {k: rounded(v, 3) for k, v in parts.items()},
           "step_done_s": [rounded(s, 3) for s in marks], "info": out["info"]}
    if len(marks) > 1 and later > 0:
        res["wheel_steps_per_second"] = rounded(sum(w for w, _ in done[1:]) / later)
    return res


def fleet_run_cost(threads, wheels=FLEET_WHEELS, steps=FLEET_STEPS, cold=True, say=None, timeout_s=600) -> dict:
    """The ``"fleet"`` section: the shipped ``crh3-fleet`` config cut to ``wheels`` wheels and
    ``steps`` mileage steps, run by the closed loop from wheels just reprofiled (every wheel-step
    simulated: the reference a table run is set against), on ``threads`` Taichi threads in a
    fresh process (see the module docstring).

    Returns ``wheel_steps_per_second`` (the steps after the first, which includes the
    compile) [wheel-steps/s], ``seconds_to_first_step`` [s], the whole wall time and its parts
    [s] of that process, and with ``cold`` the same for a first run whose kernels all compile.
    """
    from ..api import load_config
    from ..data import demo_config_path
    with tempfile.TemporaryDirectory(prefix="fleetwear-bench-") as tmp:
        config = demo_config_path()
        step_km = float(load_config(config).run.step_km)
        base = {"config": str(config), "wheels": int(wheels), "threads": int(threads), "horizon_km": steps * step_km,
                "growth_model": "closed-loop", "fresh_wheels": True, "audit_wheels": 0}
        env = {"TI_OFFLINE_CACHE_FILE_PATH": str(Path(tmp) / "ticache")} if cold else None
        cold_res = None
        if cold:
            if say:
                say(f"fleet: {wheels} wheels x {steps} steps, fresh process, empty Taichi cache ...")
            cold_res = _child({**base, "out": str(Path(tmp) / "cold"), "report": False}, env, timeout_s)
        if say:
            say(f"fleet: {wheels} wheels x {steps} steps, fresh process" + (", cache warm ..." if cold else " ..."))
        warm = _child({**base, "out": str(Path(tmp) / "warm"), "report": True}, env, timeout_s)
    info = warm.pop("info")
    res = {"config": "crh3-fleet (shipped), closed loop, every wheel just reprofiled", "wheels": int(wheels),
           "steps": int(steps), "step_km": step_km,
           "growth_model": info["growth_model"], "threads": info["threads"], "shards": info["shards"],
           "wheel_steps_per_second": warm.pop("wheel_steps_per_second", None),
           "seconds_to_first_step": warm.pop("seconds_to_first_step"),
           "offline_cache": "warm (filled by the cold run)" if cold else "the user's (as found)", **warm}
    if cold_res is not None:
        cold_res.pop("info")
        res["cold_cache"] = cold_res
    if say:
        say(f"fleet: {res['wheel_steps_per_second']} wheel-steps/s after the first step, first step done "
            f"{res['seconds_to_first_step']:.1f} s after launch"
            + (f" ({cold_res['seconds_to_first_step']:.1f} s with an empty cache)" if cold_res else ""))
    return res


#: the fleet life of the ``"fleet_life"`` section: 10,000 wheels over 1.5 million km (issue 30)
LIFE_WHEELS = 10_000
LIFE_HORIZON_KM = 1.5e6


def fleet_life_cost(threads, wheels=LIFE_WHEELS, horizon_km=LIFE_HORIZON_KM, config=None, cold=True, say=None,
                    closed_loop_s_per_wheel_step=None, timeout_s=1800, new_wheels=False) -> dict:
    """The ``"fleet_life"`` section: the shipped ``crh3-fleet`` config (or ``config``, a TOML path)
    at ``wheels`` wheels over ``horizon_km``, by its growth model (the trajectory tables), with its
    audit, into a run directory, in a fresh process: with ``cold`` first with an empty table cache
    (every node's table built by the closed loop), then with the tables built. Each gives its wall
    time and parts, the tables' build, the audit's wall time and the process's peak memory
    [MiB]; ``closed_loop_s_per_wheel_step`` (the ``"growth"`` section's wall time per wheel-step)
    gives the closed loop's wall time for the same life, estimated, and the ratio. ``new_wheels``:
    the config's wheel ages dropped (every wheel starts its cycle)."""
    from ..data import demo_config_path
    with tempfile.TemporaryDirectory(prefix="fleetwear-bench-life-") as tmp:
        path = Path(config) if config is not None else demo_config_path()
        base = {"config": str(path), "wheels": int(wheels), "threads": int(threads), "horizon_km": float(horizon_km),
                "report": False, "fresh_wheels": bool(new_wheels)}
        env = {"FLEETWEAR_CACHE": str(Path(tmp) / "cache")} if cold else None
        out = {}
        for name in (("cold", "warm") if cold else ("warm",)):
            if say:
                say(f"fleet life: {wheels:,} wheels x {horizon_km:,.0f} km, fresh process, tables {name} ...")
            res = _child({**base, "out": str(Path(tmp) / name)}, env, timeout_s)
            info = res.pop("info")
            res.pop("step_done_s")
            res.update(tables=info["tables"], audit_wall_s=info["audit_wall_s"], rows=info["rows"],
                       peak_rss_mib=rounded(info["peak_rss_mib"], 1), growth_model=info["growth_model"])
            out[name] = res
    warm = out["warm"]
    wheel_steps = int(wheels) * int(round(horizon_km / 1e4))
    res = {"config": path.name + (", new wheels" if new_wheels else ""), "wheels": int(wheels),
           "horizon_km": float(horizon_km), "threads": int(threads),
           "wheel_steps": wheel_steps, **out,
           "tables_built_wheel_steps_per_second": warm.get("wheel_steps_per_second")}
    if closed_loop_s_per_wheel_step:
        est = wheel_steps * float(closed_loop_s_per_wheel_step)
        res["closed_loop_estimate_s"] = rounded(est)
        res["closed_loop_over_tables_built"] = rounded(est / warm["wall_s"])
        if "cold" in out:
            res["closed_loop_over_tables_cold"] = rounded(est / out["cold"]["wall_s"])
    if say:
        say(f"fleet life: {res.get('cold', warm)['wall_s']:.0f} s cold, {warm['wall_s']:.0f} s with the tables built, "
            f"peak {max(r['peak_rss_mib'] for r in out.values()):.0f} MiB")
    return res
