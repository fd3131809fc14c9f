"""Benchmark of the fleet dynamics engines: ``python -m fleetwear.bench`` (``make bench``).

Throughput is reported as *wheel-seconds per second*: simulated seconds × wheels per second of
wall-clock time, compile time excluded (every engine runs a warm-up window first), best of a
few repeats. The wheels span the unstable window (speeds uniform in 30-340 km/h, calibrated
preset), start from steady sliding + 1e-8 m, and all engines use the same scheme and step
(Taichi, NumPy) or the Radau reference (SciPy, a few wheels, one at a time, scaled per
wheel). ``max_rel_error`` is the largest relative error of the limit-cycle amplitude against
Radau on a small sample of those wheels (the same for every fleet size: the scheme and the
step are the same). Absolute numbers on a shared machine are noise; compare ratios from one run.

Prints ONE JSON object::

    {"threads": T,
     "dynamics": [{"wheels": N, "engine": "taichi"|"numpy"|"scipy",
                   "wheel_seconds_per_second": X, "max_rel_error": E}, ...],
     "ratios": {"taichi_over_numpy_4096": R1, "taichi_over_scipy": R2},
     "wear": {"wheels": 4096, "angle_bins": 256, "revolution_slots": 2, "window_s": T,
              "wheel_seconds_per_second": X, "slowdown": S, "slowdown_cpu": C},
     "growth": {"wheels": N, "step_km": 10000, "closed_loop_s_per_wheel_step": A,
                "one_window_s_per_wheel_step": B, "closed_loop_over_one_window": R, ...},
     "settings": {...}}
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time

import numpy as np

from .engine.base import DEFAULT_DT_S
from .presets import DEFAULT_PRESET, load_preset

SPEED_RANGE_KMH = (30.0, 340.0)
ACCURACY_SPEEDS_KMH = (60.0, 150.0, 240.0, 330.0)


#: angle bins of the wear benchmark: the wear-measure bins the growth model uses
#: (``analysis.growth.FORCE_BINS``; the profile itself has 512 points), each of the first 2
#: revolutions apart, as the coherent bound runs them
WEAR_BINS = 256
WEAR_SLOTS = 2
#: window of the wear benchmark [s]: a fleet window is R = 20 revolutions of the slowest wheel
#: (0.69 s at 300 km/h, 920 mm); the per-window costs (the bins' buffer, the phase-aligned mean)
#: are weighed against a window of that order, not against the 0.02 s dynamics window
WEAR_WINDOW_S = 0.5


#: wheels of the fleet-step cost (``"growth"``): speeds 240-320 km/h, diameters 830-920 mm
GROWTH_WHEELS = 256


def fleet_step_cost(params, engine, n_wheels, say=None, step_km=10_000.0, warm_steps=2) -> dict:
    """Cost of one 10,000 km fleet step of the closed loop (its windows, probes and substeps)
    against one window per step with a cold 0.2 s spin-up and 20 revolutions of 2 slots, the
    scheme of the earlier phase-locked estimator (the coherent bound's window run cold) [s of
    wall and CPU time per wheel-step], on ``n_wheels`` rough wheels already ``warm_steps``
    steps into their life (the first step of a wheel starts cold and costs more)."""
    from .analysis.growth import GrowthNumerics, WheelDynamics, advance, growth_window
    from .analysis.polygon_growth import WheelProfiles, initial_roughness
    from .engine.batch import WheelBatch
    rng = np.random.default_rng(0)
    speed = rng.uniform(240.0, 320.0, n_wheels)
    diam = rng.uniform(0.83, 0.92, n_wheels)
    batch = WheelBatch.from_values(params, speed_kmh=speed, diameter_m=diam)
    prof = WheelProfiles(diam.copy(), initial_roughness(0, np.arange(n_wheels), 1.0))
    theta, dyn, numerics = np.zeros(n_wheels), WheelDynamics.cold(n_wheels), GrowthNumerics()
    km = np.full(n_wheels, step_km)
    for _ in range(warm_steps):
        advance(engine, params, batch, prof, theta, km, "closed-loop", numerics, dyn)
    growth_window(engine, params, batch, prof.deviation_m, theta, "coherent-bound", numerics)  # compile
    t, c = time.perf_counter(), time.process_time()
    out = advance(engine, params, batch, prof, theta, km, "closed-loop", numerics, dyn)
    loop = (time.perf_counter() - t, time.process_time() - c)
    t, c = time.perf_counter(), time.process_time()
    growth_window(engine, params, batch, prof.deviation_m, theta, "coherent-bound", numerics)
    one = (time.perf_counter() - t, time.process_time() - c)
    res = {"wheels": int(n_wheels), "step_km": step_km, "warm_steps": warm_steps,
           "closed_loop_s_per_wheel_step": _rounded(loop[0] / n_wheels),
           "one_window_s_per_wheel_step": _rounded(one[0] / n_wheels),
           "closed_loop_over_one_window": _rounded(loop[0] / one[0], 3),
           "closed_loop_over_one_window_cpu": _rounded(loop[1] / one[1], 3),
           "windows_per_wheel_step": _rounded(float(out.windows.mean()), 3),
           "probed_windows_per_wheel_step": _rounded(float(out.probes.mean()), 3),
           "windows_per_wheel_step_max": int(out.windows.max())}
    if say:
        say(f"fleet step: closed loop {res['closed_loop_over_one_window']:.2f}x one cold window per wheel-step "
            f"({res['windows_per_wheel_step']:.2f} windows, {res['probed_windows_per_wheel_step']:.2f} of them probed)")
    return res


def _fleet(params, n):
    from .engine.batch import EngineState, WheelBatch
    batch = WheelBatch.from_values(params, speed_kmh=np.linspace(*SPEED_RANGE_KMH, n))
    return batch, EngineState.steady_sliding(params, batch, perturbation_m=1e-8)


def _best_wall(fn, repeats):
    best = np.inf
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _best_wall_and_cpu(fn, repeats):
    """(best wall time, best CPU time of this process, all threads) over ``repeats`` calls [s]."""
    wall = cpu = np.inf
    for _ in range(max(1, repeats)):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return wall, cpu


def _rounded(x, digits=4):
    return float(f"{x:.{digits}g}")


def run_benchmark(sizes=(1024, 4096, 16384), duration_s=0.02, preset=DEFAULT_PRESET, dt_s=DEFAULT_DT_S,
                  repeats=5, numpy_repeats=5, radau_wheels=2, radau_duration_s=0.01,
                  accuracy_speeds_kmh=ACCURACY_SPEEDS_KMH, accuracy_duration_s=0.06, threads=None,
                  lanes=16, interleave=4, log=None, wear_window_s=WEAR_WINDOW_S, wear_slots=None,
                  growth_wheels=GROWTH_WHEELS, progress=False) -> dict:
    """Time the Taichi, NumPy and SciPy-Radau engines; returns the dict that :func:`main` prints.

    Parameters
    ----------
    sizes : fleet sizes (wheels) for Taichi and NumPy
    duration_s : simulated window per timed run [s]
    preset : preset name or path
    dt_s : step of the Taichi and NumPy engines [s]
    repeats, numpy_repeats : timed runs per size, alternating between the engines (the best counts)
    radau_wheels, radau_duration_s : wheels and window [s] of the Radau timing (one wheel per solve)
    accuracy_speeds_kmh, accuracy_duration_s : the sample for ``max_rel_error`` (start 1e-7 m off
        steady sliding, so the unstable wheels are near their limit cycle), window [s]
    threads : Taichi CPU threads (default: ``$FLEETWEAR_THREADS`` or all cores)
    lanes, interleave : block shape of the Taichi kernel
    log : callable for progress lines (e.g. ``print`` to stderr), or None
    progress : a bar of the cases done (the accuracy sample, each size, Radau, wear, growth)
        on stderr when it is a terminal
    """
    from . import _taichi
    from .analysis.paper import progress_bar
    _taichi.init(threads)
    from .engine.batch import EngineState, WheelBatch
    from .engine.numpy_reference import NumpyEngine
    from .engine.scipy_reference import RadauReference
    from .engine.taichi_engine import TaichiEngine

    bar = progress_bar(len(sizes) + 4, "bench", "case", progress)

    def say(*a):
        if log:
            with bar.external_write_mode(file=sys.stderr):  # the line above the bar
                log(*a)
    load_before = os.getloadavg()[0]
    p = load_preset(preset)
    tengine = TaichiEngine(p, dt_s=dt_s, lanes=lanes, interleave=interleave)
    nengine = NumpyEngine(p, dt_s=dt_s)

    # accuracy sample against Radau (same sample for every fleet size)
    acc_batch = WheelBatch.from_values(p, speed_kmh=np.asarray(accuracy_speeds_kmh, dtype=float))
    acc_state = EngineState.steady_sliding(p, acc_batch, perturbation_m=1e-7)
    say(f"Radau reference on {acc_batch.n_wheels} wheels, {accuracy_duration_s} s ...")
    ref = RadauReference(p, dt_s=dt_s).run(acc_batch, acc_state, accuracy_duration_s, record_every=2, record=("x",))
    errors, freq_errors = {}, {}
    for name, eng in (("taichi", tengine), ("numpy", nengine)):
        r = eng.run(acc_batch, acc_state, accuracy_duration_s, record_every=2, record=("x",))
        errors[name] = float(np.max(np.abs(r.amplitude_m / ref.amplitude_m - 1.0)))
        freq_errors[name] = float(np.max(np.abs(r.frequency_hz() / ref.frequency_hz() - 1.0)))
    bar.update()

    rows = []
    rates = {}
    for n in sizes:
        batch, state = _fleet(p, n)
        tengine.run(batch, state, 10 * dt_s)  # warm-up: compile / load from the offline cache
        nengine.run(batch, state, 10 * dt_s)
        # alternate the engines so that both sample the same spells of a shared machine
        best = {"taichi": np.inf, "numpy": np.inf}
        for rep in range(max(repeats, numpy_repeats)):
            if rep < repeats:
                best["taichi"] = min(best["taichi"], _best_wall(lambda: tengine.run(batch, state, duration_s), 1))
            if rep < numpy_repeats:
                best["numpy"] = min(best["numpy"], _best_wall(lambda: nengine.run(batch, state, duration_s), 1))
        for eng in ("taichi", "numpy"):
            rates[(eng, n)] = n * duration_s / best[eng]
            say(f"{eng:6s} {n:6d} wheels: {rates[(eng, n)]:.4g} wheel-s/s")
        for eng in ("taichi", "numpy"):
            rows.append({"wheels": int(n), "engine": eng,
                         "wheel_seconds_per_second": _rounded(rates[(eng, n)]),
                         "max_rel_error": _rounded(errors[eng], 3)})
        bar.update()

    # Radau: one wheel per solve, as it would be used on its own
    batch, state = _fleet(p, max(radau_wheels, 1) * 8)
    pick = np.linspace(1, batch.n_wheels - 2, max(radau_wheels, 1)).astype(int)
    radau = RadauReference(p, dt_s=dt_s)
    wall = 0.0
    for i in pick:
        t = time.perf_counter()
        radau.run(batch.subset([i]), state.subset([i]), radau_duration_s)
        wall += time.perf_counter() - t
    rates["scipy"] = len(pick) * radau_duration_s / wall
    say(f"scipy  {len(pick)} wheels: {rates['scipy']:.4g} wheel-s/s")
    rows.append({"wheels": int(len(pick)), "engine": "scipy",
                 "wheel_seconds_per_second": _rounded(rates["scipy"]), "max_rel_error": 0.0})
    bar.update()

    ref_n = 4096 if 4096 in sizes else sizes[min(len(sizes) - 1, 1)]
    # wear accumulation: a fleet-like window with and without the creep force binned by wheel angle
    slots = WEAR_SLOTS if wear_slots is None else int(wear_slots)
    batch, state = _fleet(p, ref_n)
    tengine.run(batch, state, 10 * dt_s, angle_bins=WEAR_BINS, revolution_slots=slots)
    wear_s = float(wear_window_s)
    plain = binned = (np.inf, np.inf)
    for _ in range(max(2, repeats // 2)):  # windows 25x the dynamics one: fewer repeats
        plain = np.minimum(plain, _best_wall_and_cpu(lambda: tengine.run(batch, state, wear_s), 1))
        binned = np.minimum(binned, _best_wall_and_cpu(lambda: tengine.run(
            batch, state, wear_s, angle_bins=WEAR_BINS, revolution_slots=slots), 1))
    wear = {"wheels": int(ref_n), "angle_bins": WEAR_BINS, "revolution_slots": slots, "window_s": _rounded(wear_s),
            "wheel_seconds_per_second": _rounded(ref_n * wear_s / binned[0]),
            "slowdown": _rounded(binned[0] / plain[0] - 1.0, 3),
            "slowdown_cpu": _rounded(binned[1] / plain[1] - 1.0, 3)}
    say(f"taichi {ref_n:6d} wheels with {WEAR_BINS} angle bins, {slots} revolution slots: slowdown "
        f"{wear['slowdown']:.1%} wall, {wear['slowdown_cpu']:.1%} CPU")
    bar.update()
    ratios = {
        f"taichi_over_numpy_{ref_n}": _rounded(rates[("taichi", ref_n)] / rates[("numpy", ref_n)]),
        "taichi_over_scipy": _rounded(rates[("taichi", ref_n)] / rates["scipy"]),
    }
    growth_cost = fleet_step_cost(p, tengine, growth_wheels, say)
    bar.update()
    bar.close()
    return {
        "threads": int(_taichi.active_threads()),
        "dynamics": rows,
        "ratios": ratios,
        "wear": wear,
        "growth": growth_cost,
        "settings": {
            "preset": p.name, "dt_s": dt_s, "window_s": duration_s, "speed_range_kmh": list(SPEED_RANGE_KMH),
            "repeats": repeats, "lanes": lanes, "interleave": interleave,
            "load_average_1min": [_rounded(load_before, 3), _rounded(os.getloadavg()[0], 3)],
            "radau": {"wheels": int(len(pick)), "window_s": radau_duration_s, "rtol": radau.rtol},
            "accuracy_sample": {"speeds_kmh": [float(v) for v in accuracy_speeds_kmh],
                                "window_s": accuracy_duration_s,
                                "max_rel_frequency_error": {k: _rounded(v, 3) for k, v in freq_errors.items()}},
        },
    }


#: ``--quick``: a smoke test of the whole benchmark in well under a minute.
QUICK = dict(sizes=(256, 4096), duration_s=0.005, repeats=2, numpy_repeats=2, radau_duration_s=0.002,
             accuracy_duration_s=0.02, wear_window_s=0.025, growth_wheels=16)


def main(argv=None, quick=False, stdout=None) -> int:
    """Command line: print the JSON object of :func:`run_benchmark` on stdout (progress on stderr)."""
    ap = argparse.ArgumentParser(prog="python -m fleetwear.bench",
                                 description="Benchmark of the fleet dynamics engines (make bench): "
                                             "prints one JSON object on stdout, progress on stderr.")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096, 16384], help="fleet sizes [wheels]")
    ap.add_argument("--window", type=float, default=0.02, help="simulated window per timed run [s]")
    ap.add_argument("--threads", type=int, default=None, help="Taichi CPU threads (default $FLEETWEAR_THREADS or all)")
    ap.add_argument("--preset", default=DEFAULT_PRESET,
                    help=f"parameter preset: a name or a .toml file (default {DEFAULT_PRESET})")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per engine and size (best counts)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines or bar on stderr")
    ap.add_argument("--quick", action="store_true", help="small sizes and windows (a smoke test)")
    ap.add_argument("--wear-slots", type=int, default=None,
                    help="revolution slots of the wear section (default: the wear model's, 2; 0: none)")
    args = ap.parse_args([] if argv is None and quick else argv)
    log = None if args.quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    kwargs = dict(sizes=tuple(args.sizes), duration_s=args.window, repeats=args.repeats,
                  numpy_repeats=args.repeats, wear_slots=args.wear_slots)
    if quick or args.quick:
        kwargs.update(QUICK)
    # Taichi prints banners on stdout: keep stdout for the one JSON object
    from . import _taichi
    _taichi.console()
    with contextlib.redirect_stdout(sys.stderr):
        result = run_benchmark(preset=args.preset, threads=args.threads, log=log,
                               progress=not args.quiet, **kwargs)
    print(json.dumps(result), file=stdout or sys.stdout, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
