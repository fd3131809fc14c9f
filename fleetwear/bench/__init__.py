"""Benchmark of the fleet dynamics engines and their peers: ``fleetwear bench`` (``make bench``).

Throughput is reported as *wheel-seconds per second*: simulated seconds × wheels per second of
wall-clock time, compile time excluded (every engine runs a warm-up window first), best of a
few repeats, the engines of a ratio timed in one process and alternating. The wheels span the
unstable window (speeds uniform in 30-340 km/h, calibrated preset), start from steady sliding
+ 1e-8 m, and Taichi, NumPy and the Numba twins (:mod:`fleetwear.engine.numba_peer`) use the
same scheme and step, hence the same accuracy; SciPy is Radau (a few wheels, one per solve,
scaled per wheel) at the reference rtol 1e-10 and at the loosest rtol of 1e-3, 1e-4, ... 1e-8
whose amplitude error is at most Taichi's ("matched"). ``max_rel_error`` is the largest
relative error of the limit-cycle amplitude against the Radau reference (rtol 1e-10, 0 by
construction) on a small sample of wheels (the same for every fleet size). The per-core
figures come from a child process at 1 thread (Taichi's threads are fixed per process), the
``"fleet"`` section from fresh processes. Absolute numbers on a shared machine are noise:
compare ratios from one run, and mind the load average recorded with them.

Prints ONE JSON object (``R`` = the reference size, 4096 when timed)::

    {"threads": T,
     "dynamics": [{"wheels": N, "engine": "taichi"|"numpy"|"numba"|"numba_blocked"|"scipy"|"scipy_matched",
                   "wheel_seconds_per_second": X, "max_rel_error": E}, ...],
     "ratios": {"taichi_over_numpy_R": , "taichi_over_numba_R": , "taichi_over_numba_blocked_R": ,
                "taichi_over_scipy": (rtol 1e-10), "taichi_over_scipy_matched": (equal accuracy),
                "taichi_over_numpy_R_per_core": , "taichi_over_numba_R_per_core": ,
                "taichi_over_numba_blocked_R_per_core": , "taichi_over_scipy_matched_per_core": },
     "scipy": {"wheels", "window_s", "repeats", "atol": [m, m/s],
               "reference": {"rtol": 1e-10, "wheel_seconds_per_second", "max_rel_error": 0.0},
               "matched": {"rtol", "wheel_seconds_per_second", "max_rel_error", "taichi_max_rel_error"},
               "rtol_scan": [{"rtol", "max_rel_error"}, ...]},
     "numba": {"version", "threads", "threading_layer", "svml", "fastmath", "lanes",
               "numba_compile_s": {engine: s}, "max_rel_error": {engine: E}} | "not installed",
     "per_core": {"threads": 1, "wheels": R, "wheel_seconds_per_second": {engine: X}, "numba_threads": 1,
                  "numba_compile_s", "load_average_1min", "child_wall_s"},
     "wear": {"wheels": 4096, "angle_bins": 256, "revolution_slots": 2, "window_s": T,
              "wheel_seconds_per_second": X, "slowdown": S, "slowdown_cpu": C},
     "growth": {"wheels": N, "step_km": 10000, "closed_loop_s_per_wheel_step": A,
                "one_window_s_per_wheel_step": B, "closed_loop_over_one_window": R, ...},
     "fleet": {"config", "wheels", "steps", "step_km", "growth_model", "threads",
               "wheel_steps_per_second": W (the steps after the first), "seconds_to_first_step": S,
               "wall_s", "parts_s": {"python_start", "import", "taichi_init", "config", "first_step",
               "later_steps", "tables_and_summary", "report", "exit"}, "step_done_s": [...],
               "offline_cache", "cold_cache": {the same for an empty Taichi offline cache}},
     "settings": {..., "load_average_1min": [before, after], "radau": {...}, "accuracy_sample": {...}}}
"""
from .growth import fleet_step_cost
from .runner import QUICK, BenchmarkPlan, run_benchmark, run_benchmark_quietly

__all__ = ["QUICK", "BenchmarkPlan", "fleet_step_cost", "run_benchmark", "run_benchmark_quietly"]
