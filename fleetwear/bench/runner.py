"""The benchmark's driver: :class:`BenchmarkPlan` (what it times) and :func:`run_benchmark`
(every section, in order); its command line is ``fleetwear bench``."""
from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from dataclasses import dataclass

from ..engine.base import DEFAULT_DT_S
from ..presets import DEFAULT_PRESET, load_preset
from .common import ACCURACY_SPEEDS_KMH, SPEED_RANGE_KMH, load_average, rounded
from .dynamics import WEAR_SLOTS, WEAR_WINDOW_S, accuracy_sample, dynamics_rates, sample_errors, wear_cost
from .fleet import FLEET_STEPS, FLEET_WHEELS, LIFE_HORIZON_KM, LIFE_WHEELS, fleet_life_cost, fleet_run_cost
from .growth import GROWTH_WHEELS, fleet_step_cost
from .peers import NUMBA_LANES, matched_rtol, numba_engines, numba_info, radau_rates


@dataclass(frozen=True)
class BenchmarkPlan:
    """What :func:`run_benchmark` times, at which sizes and how often (the layout of its output
    is in :mod:`fleetwear.bench`); :data:`QUICK` gives the smoke test's sizes.

    Attributes
    ----------
    sizes : fleet sizes (wheels) for Taichi, NumPy and Numba
    duration_s : simulated window per timed run [s]
    preset : preset name or path
    dt_s : step of the Taichi, NumPy and Numba engines [s]
    repeats : timed runs per size for Taichi and Numba, alternating between the engines (the best counts)
    numpy_repeats : the same for NumPy
    radau_wheels : wheels of the Radau timing (one wheel per solve)
    radau_duration_s : window of the Radau timing [s]
    radau_repeats : timed solves per wheel and rtol (the rtols alternating)
    accuracy_speeds_kmh : the sample for ``max_rel_error`` (start 1e-7 m off steady sliding, so the unstable wheels are near their limit cycle); it also picks the matched Radau rtol
    accuracy_duration_s : window of the accuracy sample [s]
    threads : Taichi (and Numba) CPU threads (default: ``$FLEETWEAR_THREADS`` or all cores)
    lanes : block shape of the Taichi kernel: wheels per block
    interleave : block shape of the Taichi kernel: copies of the step per iteration
    wear_window_s : window of the ``"wear"`` section [s]
    wear_slots : revolution slots of the ``"wear"`` section (None: the wear model's, 2)
    growth_wheels : wheels of the ``"growth"`` section
    numba_lanes : Numba layouts timed (:data:`~fleetwear.bench.peers.NUMBA_LANES`); () for none
    per_core : also time the per-core figures in a child process at 1 thread
    fleet_wheels : wheels of the ``"fleet"`` section (0: none)
    fleet_steps : steps of the ``"fleet"`` section
    fleet_cold : also a fleet run with an empty Taichi offline cache
    life_wheels, life_horizon_km : the ``"fleet_life"`` section's fleet (0 wheels: none)
    life_config : its config (None: the shipped ``crh3-fleet``)
    life_cold : also its run with an empty table cache
    life_new_wheels : its wheels new (the config's ``fleet.initial_age_km`` dropped): tables
        over the horizon, not over a mixed-age fleet's cycle
    """

    sizes: tuple = (1024, 4096, 16384)
    duration_s: float = 0.02
    preset: str = DEFAULT_PRESET
    dt_s: float = DEFAULT_DT_S
    repeats: int = 5
    numpy_repeats: int = 5
    radau_wheels: int = 2
    radau_duration_s: float = 0.01
    radau_repeats: int = 5
    accuracy_speeds_kmh: tuple = ACCURACY_SPEEDS_KMH
    accuracy_duration_s: float = 0.06
    threads: int | None = None
    lanes: int = 16
    interleave: int = 4
    wear_window_s: float = WEAR_WINDOW_S
    wear_slots: int | None = None
    growth_wheels: int = GROWTH_WHEELS
    numba_lanes: tuple = NUMBA_LANES
    per_core: bool = True
    fleet_wheels: int = FLEET_WHEELS
    fleet_steps: int = FLEET_STEPS
    fleet_cold: bool = True
    life_wheels: int = LIFE_WHEELS
    life_horizon_km: float = LIFE_HORIZON_KM
    life_config: str | None = None
    life_cold: bool = True
    life_new_wheels: bool = False


def run_benchmark(plan: BenchmarkPlan | None = None, log=None, progress=False) -> dict:
    """Time the engines and their peers as ``plan`` says (None: :class:`BenchmarkPlan`'s
    defaults); returns the JSON-ready dict whose layout is in :mod:`fleetwear.bench`.

    ``log``: a callable for progress lines (e.g. ``print`` to stderr), or None; ``progress``: a
    bar of the cases done on stderr when it is a terminal.
    """
    plan = plan or BenchmarkPlan()
    from .. import taichi_runtime
    from ..analysis.paper import progress_bar
    taichi_runtime.init(plan.threads)
    from ..engine.numpy_reference import NumpyEngine
    from ..engine.scipy_reference import RadauReference
    from ..engine.taichi_engine import TaichiEngine

    bar = progress_bar(len(plan.sizes) + 6, "bench", "case", progress)

    def say(*a):
        if log:
            with bar.external_write_mode(file=sys.stderr):  # the line above the bar
                log(*a)
    load_before = load_average()
    p = load_preset(plan.preset)
    n_threads = int(taichi_runtime.active_threads())
    engines = {"taichi": TaichiEngine(p, dt_s=plan.dt_s, lanes=plan.lanes, interleave=plan.interleave),
               "numpy": NumpyEngine(p, dt_s=plan.dt_s)}

    # accuracy sample against Radau (same sample for every fleet size); Numba compiles on it
    acc_batch, acc_state, ref = accuracy_sample(p, plan.dt_s, plan.accuracy_speeds_kmh, plan.accuracy_duration_s, say)
    numba, compile_s = numba_engines(p, plan.dt_s, plan.numba_lanes, acc_batch, acc_state, threads=n_threads)
    engines.update(numba)
    errors, freq_errors = sample_errors(engines, acc_batch, acc_state, plan.accuracy_duration_s, ref)
    # SciPy at equal accuracy: the loosest rtol whose amplitude error is at most Taichi's
    rtol, rtol_error, scan = matched_rtol(p, plan.dt_s, acc_batch, acc_state, plan.accuracy_duration_s, ref, errors["taichi"])
    say(f"Radau of equal accuracy: rtol {rtol:g} (amplitude error {rtol_error:.3g}, Taichi {errors['taichi']:.3g})")
    bar.update()

    reps = {k: (plan.numpy_repeats if k == "numpy" else plan.repeats) for k in engines}
    rates = dynamics_rates(p, engines, plan.sizes, plan.duration_s, reps, say, bar.update)
    rows = [{"wheels": int(n), "engine": k, "wheel_seconds_per_second": rounded(rates[(k, n)]),
             "max_rel_error": rounded(errors[k], 3)} for n in plan.sizes for k in engines]

    reference = RadauReference(p, dt_s=plan.dt_s)
    scipy_rates = radau_rates(p, plan.dt_s, {"scipy": reference.rtol, "scipy_matched": rtol}, plan.radau_wheels,
                              plan.radau_duration_s, plan.radau_repeats)
    for k, err in (("scipy", 0.0), ("scipy_matched", rtol_error)):
        say(f"{k:13s} {plan.radau_wheels} wheels: {scipy_rates[k]:.4g} wheel-s/s")
        rows.append({"wheels": int(plan.radau_wheels), "engine": k, "wheel_seconds_per_second": rounded(scipy_rates[k]),
                     "max_rel_error": rounded(err, 3)})
    bar.update()

    ref_n = 4096 if 4096 in plan.sizes else plan.sizes[min(len(plan.sizes) - 1, 1)]
    taichi_rate = rates[("taichi", ref_n)]
    wear = wear_cost(p, engines["taichi"], ref_n, plan.wear_window_s, WEAR_SLOTS if plan.wear_slots is None else int(plan.wear_slots),
                     plan.repeats, say)
    bar.update()
    ratios = {f"taichi_over_numpy_{ref_n}": rounded(taichi_rate / rates[("numpy", ref_n)])}
    ratios.update({f"taichi_over_{k}_{ref_n}": rounded(taichi_rate / rates[(k, ref_n)]) for k in numba})
    ratios["taichi_over_scipy"] = rounded(taichi_rate / scipy_rates["scipy"])
    ratios["taichi_over_scipy_matched"] = rounded(taichi_rate / scipy_rates["scipy_matched"])
    growth_cost = fleet_step_cost(p, engines["taichi"], plan.growth_wheels, say)
    bar.update()

    core = None
    if plan.per_core:
        say(f"per core: a child process at 1 thread, {ref_n} wheels ...")
        from .percore import run_per_core
        spec = {"preset": plan.preset, "dt_s": plan.dt_s, "wheels": ref_n, "duration_s": plan.duration_s, "repeats": plan.repeats,
                "lanes": plan.lanes, "interleave": plan.interleave, "numba_lanes": list(plan.numba_lanes), "rtol": rtol,
                "radau_wheels": plan.radau_wheels, "radau_window_s": plan.radau_duration_s, "radau_repeats": plan.radau_repeats}
        try:
            core = run_per_core(spec)
            ratios.update(core.pop("ratios"))
        except (RuntimeError, subprocess.TimeoutExpired) as exc:  # keep the rest of the run
            core = {"error": str(exc)[-2000:]}
        say(f"per core: {json.dumps(core.get('wheel_seconds_per_second', core))}")
    bar.update()
    fleet = None
    if plan.fleet_wheels:
        try:
            fleet = fleet_run_cost(n_threads, plan.fleet_wheels, plan.fleet_steps, cold=plan.fleet_cold, say=say)
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            fleet = {"error": str(exc)[-2000:]}
    life = None
    if plan.life_wheels:
        try:
            life = fleet_life_cost(n_threads, plan.life_wheels, plan.life_horizon_km, plan.life_config,
                                   cold=plan.life_cold, new_wheels=plan.life_new_wheels, say=say,
                                   closed_loop_s_per_wheel_step=closed_loop_wall_per_wheel_step(growth_cost))
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            life = {"error": str(exc)[-2000:]}
    bar.update()
    bar.close()
    out = {
        "threads": n_threads,
        "dynamics": rows,
        "ratios": ratios,
        "scipy": {"wheels": int(plan.radau_wheels), "window_s": plan.radau_duration_s, "repeats": int(plan.radau_repeats),
                  "atol": [reference.atol_m, reference.atol_m_s],
                  "reference": {"rtol": reference.rtol, "wheel_seconds_per_second": rounded(scipy_rates["scipy"]),
                                "max_rel_error": 0.0},
                  "matched": {"rtol": rtol, "wheel_seconds_per_second": rounded(scipy_rates["scipy_matched"]),
                              "max_rel_error": rounded(rtol_error, 3),
                              "taichi_max_rel_error": rounded(errors["taichi"], 3)},
                  "rtol_scan": scan},
        "numba": numba_info(compile_s, {k: errors[k] for k in numba}) if plan.numba_lanes else "not timed",
        "per_core": core,
        "wear": wear,
        "growth": growth_cost,
        "fleet": fleet,
        "fleet_life": life,
        "settings": {
            "preset": p.name, "dt_s": plan.dt_s, "window_s": plan.duration_s, "speed_range_kmh": list(SPEED_RANGE_KMH),
            "repeats": plan.repeats, "lanes": plan.lanes, "interleave": plan.interleave,
            "load_average_1min": [load_before, load_average()],
            "radau": {"wheels": int(plan.radau_wheels), "window_s": plan.radau_duration_s, "rtol": reference.rtol,
                      "matched_rtol": rtol},
            "accuracy_sample": {"speeds_kmh": [float(v) for v in plan.accuracy_speeds_kmh],
                                "window_s": plan.accuracy_duration_s,
                                "max_rel_frequency_error": {k: rounded(v, 3) for k, v in freq_errors.items()}},
        },
    }
    return out


def closed_loop_wall_per_wheel_step(growth_cost) -> float | None:
    """The ``"growth"`` section's closed-loop wall time per wheel-step [s], None where it failed."""
    try:
        return float(growth_cost["closed_loop_s_per_wheel_step"])
    except (TypeError, KeyError, ValueError):
        return None


#: The smoke test's sizes (``dataclasses.replace(plan, **QUICK)``): the whole benchmark in well under a minute.
#: Its fleet life is the docs example's fleet (8 new wheels, 20,000 km, ``docs/api.md``): their
#: tables cover the 20,000 km (seconds cold), and in ``make test`` tests/test_api.py built them.
QUICK = dict(sizes=(256, 4096), duration_s=0.005, repeats=2, numpy_repeats=2, radau_duration_s=0.002,
             radau_repeats=2, accuracy_duration_s=0.01, wear_window_s=0.025, growth_wheels=8, numba_lanes=(1,),
             fleet_wheels=8, fleet_steps=2, fleet_cold=False, life_wheels=8, life_horizon_km=20_000.0,
             life_cold=False, life_new_wheels=True)


def run_benchmark_quietly(plan: BenchmarkPlan | None = None, log=None, progress=False) -> dict:
    """:func:`run_benchmark` with Taichi's console output kept off stdout (it goes to stderr),
    so that a caller can print the one JSON object there."""
    from .. import taichi_runtime
    taichi_runtime.console()
    with contextlib.redirect_stdout(sys.stderr):
        return run_benchmark(plan, log=log, progress=progress)
