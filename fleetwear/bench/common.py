"""What every section of the benchmark shares: the timed fleets, the timers, the child processes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

#: speeds of the timed fleets: the unstable window of the calibrated preset and both sides of it [km/h]
SPEED_RANGE_KMH = (30.0, 340.0)
#: the accuracy sample: wheels whose amplitude is checked against Radau [km/h]
ACCURACY_SPEEDS_KMH = (60.0, 150.0, 240.0, 330.0)
#: marks the line of a child process's stdout that holds its JSON (Taichi prints banners there)
CHILD_MARK = "FLEETWEAR_BENCH_JSON "


def rounded(x, digits=4):
    """``x`` to ``digits`` significant digits (the JSON shows what the machine can resolve)."""
    return float(f"{x:.{digits}g}")


def timed_fleet(params, n):
    """``n`` wheels, speeds uniform in :data:`SPEED_RANGE_KMH`, at steady sliding + 1e-8 m:
    ``(batch, state)``."""
    from ..engine.batch import EngineState, WheelBatch
    batch = WheelBatch.from_values(params, speed_kmh=np.linspace(*SPEED_RANGE_KMH, n))
    return batch, EngineState.steady_sliding(params, batch, perturbation_m=1e-8)


def best_wall(fn, repeats):
    """Best wall time of ``repeats`` calls of ``fn`` [s]."""
    best = np.inf
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def best_wall_and_cpu(fn, repeats):
    """(best wall time, best CPU time of this process, all threads) over ``repeats`` calls [s]."""
    wall = cpu = np.inf
    for _ in range(max(1, repeats)):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return wall, cpu


def alternate(fns: dict, repeats) -> dict:
    """Best wall time of each callable of ``fns`` (name → fn) [s], the callables run in turn,
    one call each per round, so that all sample the same spells of a shared machine.

    ``repeats`` : int, or name → int (a name with fewer repeats sits out the later rounds).
    """
    reps = {k: int(repeats[k] if isinstance(repeats, dict) else repeats) for k in fns}
    best = {k: np.inf for k in fns}
    for r in range(max(reps.values(), default=0)):
        for k, fn in fns.items():
            if r < reps[k]:
                best[k] = min(best[k], best_wall(fn, 1))
    return best


def load_average() -> float:
    """The 1-minute load average of the machine [-]."""
    return rounded(os.getloadavg()[0], 3)


def run_child(argv, timeout_s, env=None, what="child process") -> tuple[dict, float]:
    """Run ``python argv...`` in a fresh process; returns ``(the JSON object of its marked
    stdout line, wall time [s])``. Raises ``RuntimeError`` with its stderr's tail on failure."""
    full_env = dict(os.environ, **(env or {}))
    t = time.perf_counter()
    r = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=timeout_s, env=full_env)
    wall = time.perf_counter() - t
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(CHILD_MARK)]
    if r.returncode != 0 or not lines:
        raise RuntimeError(f"{what} failed (exit {r.returncode}): {r.stderr[-2000:]}")
    return json.loads(lines[-1][len(CHILD_MARK):]), wall
