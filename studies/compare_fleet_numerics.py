"""How far a change of the numerics moves a small closed-loop fleet's rows (docs/performance.md).

Runs ``configs/crh3-fleet.toml`` with WHEELS wheels over STEPS steps of 10,000 km twice in one
process (after a warm-up that compiles both), with the default numerics and with one variant, and prints one JSON object: the wall
times, the windows per wheel-step, the share of rows with the same dominant order and the
quantiles of the amplitude's relative difference (per step, and over rows above 2 µm).

Variants: ``dt=<s>`` (the engine's step), ``revolutions=<R>`` (the shortest window, the longest
kept at 160), ``substep_scale_max=<f>`` (the step control's largest increase), ``kick=<m>``.
A dt 1e-4 shorter (``dt=1.2499e-5``) is a change that should not matter: it measures the loop's
own sensitivity, the floor against which any other change is judged.

Usage: ``.venv/bin/python studies/compare_fleet_numerics.py WHEELS STEPS VARIANT`` (e.g. ``48 6 dt=1.2499e-5``)
"""
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "crh3-fleet.toml"


def run(cfg, wheels, steps, variant=None):
    from fleetwear.fleet.run.stepper import ShardSimulator
    from fleetwear.growth.numerics import GrowthNumerics
    numerics = GrowthNumerics(revolutions=float(cfg.run.window_revolutions))
    dt_s = None
    if variant:
        key, value = variant.split("=")
        value = float(value)
        if key == "dt":
            dt_s = value
        elif key == "revolutions":
            numerics = replace(numerics, revolutions=value, max_revolutions=8 * numerics.revolutions)
        elif key == "kick":
            numerics = replace(numerics, kick_m=value)
        elif key == "substep_scale_max":
            numerics = replace(numerics, substep_scale=(numerics.substep_scale[0], value))
        else:
            raise SystemExit(f"unknown variant {key!r}")
    sim = ShardSimulator(cfg, np.arange(wheels), numerics=numerics, dt_s=dt_s)
    state = sim.initial_state()
    rows, t = [], time.perf_counter()
    for s in range(steps):
        lc = sim.step(state, s).lifecycle
        rows.append((lc["dominant_order"].filled(-1).copy(), lc["polygon_amplitude_um"].copy(),
                     lc["windows"].copy()))
    return time.perf_counter() - t, rows


def main(argv=None) -> int:
    wheels, steps, variant = (sys.argv[1:] if argv is None else argv)[:3]
    wheels, steps = int(wheels), int(steps)
    import fleetwear as fw
    cfg = fw.load_config(CONFIG, wheels=wheels, horizon_km=steps * 10_000.0)
    run(cfg, 2, 1), run(cfg, 2, 1, variant)          # compile both sides' kernels before timing
    t_ref, ref = run(cfg, wheels, steps)
    t_var, var = run(cfg, wheels, steps, variant)
    amp_r = np.concatenate([r[1] for r in ref])
    rel = np.abs(np.concatenate([r[1] for r in var]) / amp_r - 1.0)
    same = np.concatenate([v[0] for v in var]) == np.concatenate([r[0] for r in ref])
    print(json.dumps({
        "variant": variant, "wheels": wheels, "steps": steps,
        "wall_s_default": round(t_ref, 1), "wall_s_variant": round(t_var, 1), "speedup": round(t_ref / t_var, 2),
        "windows_per_wheel_step": [round(float(np.mean([r[2].mean() for r in x])), 2) for x in (ref, var)],
        "dominant_order_same": round(float(same.mean()), 4),
        "amplitude_rel_diff": {"p50": float(np.median(rel)), "p95": float(np.quantile(rel, 0.95)),
                               "max": float(rel.max()),
                               "p95_rows_above_2um": float(np.quantile(rel[amp_r > 2], 0.95))},
        "p95_by_step": [round(float(np.quantile(np.abs(v[1] / r[1] - 1), 0.95)), 4) for v, r in zip(var, ref)],
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
