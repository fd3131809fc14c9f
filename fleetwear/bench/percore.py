"""The per-core figures: Taichi at 1 thread against NumPy, the Numba twins at 1 thread and the
Radau of equal accuracy, all in one child process.

Taichi's thread count is fixed once per process (:mod:`fleetwear.taichi_runtime`), so the parent
runs :func:`per_core` in a fresh Python process (:data:`CHILD`) and merges the JSON it prints;
both sides of every ratio are timed in that child, alternating.
"""
from __future__ import annotations

import json

from .. import taichi_runtime
from .common import CHILD_MARK, load_average, rounded, run_child, timed_fleet
from .dynamics import dynamics_rates
from .peers import numba_engines, radau_rates


CHILD = f"""
import contextlib, json, sys
from fleetwear import taichi_runtime
from fleetwear.bench.percore import per_core
taichi_runtime.console()
with contextlib.redirect_stdout(sys.stderr):   # Taichi's banner stays off the marked line
    out = per_core(json.loads(sys.argv[1]))
print({CHILD_MARK!r} + json.dumps(out), flush=True)
"""


def run_per_core(spec: dict, timeout_s=900) -> dict:
    """Run :func:`per_core` in a fresh process at 1 thread and return its dict (adds
    ``"child_wall_s"``, the child's whole wall time with its imports and compiles [s])."""
    out, wall = run_child(["-c", CHILD, json.dumps(spec)], timeout_s, env={taichi_runtime.ENV_THREADS: "1"},
                          what="the per-core child")
    out["child_wall_s"] = rounded(wall, 3)
    return out


def per_core(spec: dict) -> dict:
    """The per-core section, in this process (which must run Taichi at 1 thread).

    ``spec``: ``preset``, ``dt_s``, ``wheels`` (the reference size), ``duration_s``,
    ``repeats``, ``lanes``, ``interleave`` (Taichi's block), ``numba_lanes``, ``rtol`` (the
    matched Radau's), ``radau_wheels``, ``radau_window_s``, ``radau_repeats``.
    """
    from ..presets import load_preset
    taichi_runtime.init(1)
    from ..engine.numpy_reference import NumpyEngine
    from ..engine.taichi_engine import TaichiEngine
    load_before = load_average()
    p = load_preset(spec["preset"])
    dt, n = float(spec["dt_s"]), int(spec["wheels"])
    engines = {"taichi": TaichiEngine(p, dt_s=dt, lanes=spec["lanes"], interleave=spec["interleave"]),
               "numpy": NumpyEngine(p, dt_s=dt)}
    nb, compile_s = numba_engines(p, dt, spec["numba_lanes"], *timed_fleet(p, 16), threads=1)
    engines.update(nb)
    rates = {k: r for (k, _), r in dynamics_rates(p, engines, (n,), spec["duration_s"], spec["repeats"]).items()}
    rates.update(radau_rates(p, dt, {"scipy_matched": spec["rtol"]}, spec["radau_wheels"], spec["radau_window_s"],
                             spec["radau_repeats"]))
    ratios = {f"taichi_over_{k}_{n}_per_core": rounded(rates["taichi"] / rates[k]) for k in engines if k != "taichi"}
    ratios["taichi_over_scipy_matched_per_core"] = rounded(rates["taichi"] / rates["scipy_matched"])
    out = {"threads": int(taichi_runtime.active_threads()), "wheels": n,
           "wheel_seconds_per_second": {k: rounded(v) for k, v in rates.items()}, "ratios": ratios,
           "load_average_1min": [load_before, load_average()]}
    if nb:
        import numba
        out["numba_threads"] = int(numba.get_num_threads())
        out["numba_compile_s"] = {k: rounded(v, 3) for k, v in compile_s.items()}
    return out
