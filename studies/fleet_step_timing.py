"""Wall time per wheel-step of each step of a small closed-loop fleet (docs/performance.md).

Runs ``configs/crh3-fleet.toml`` with WHEELS wheels over STEPS steps of 10,000 km through
``ShardSimulator`` (one shard, after a 2-wheel step that compiles the kernels) and prints one
JSON object: the package it ran (so that two code paths can be compared by alternating
processes with ``PYTHONPATH=<worktree>``), the ms per wheel-step and the mean windows per wheel of every step, and the sum of the
last step's amplitudes (to see that both sides computed the same fleet).

Usage: ``.venv/bin/python studies/fleet_step_timing.py WHEELS STEPS`` (e.g. ``2048 2``)
"""
import json
import sys
import time
from pathlib import Path

import numpy as np

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "crh3-fleet.toml"


def main(argv=None) -> int:
    wheels, steps = (int(a) for a in (sys.argv[1:] if argv is None else argv)[:2])
    import fleetwear as fw
    from fleetwear.fleet.run.stepper import ShardSimulator
    cfg = fw.load_config(CONFIG, wheels=wheels, horizon_km=steps * 10_000.0)
    warm = ShardSimulator(cfg, np.arange(2))
    warm.step(warm.initial_state(), 0)
    sim = ShardSimulator(cfg, np.arange(wheels))
    state = sim.initial_state()
    ms, windows = [], []
    for s in range(steps):
        t = time.perf_counter()
        lc = sim.step(state, s).lifecycle
        ms.append(round(1e3 * (time.perf_counter() - t) / wheels, 2))
        windows.append(round(float(lc["windows"].mean()), 2))
    print(json.dumps({"package": fw.__file__, "ms_per_wheel_step": ms, "windows_per_wheel_step": windows,
                      "amplitude_sum_um": float(np.sum(lc["polygon_amplitude_um"]))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
