"""The Taichi kernel against an earlier commit's, in one process: bitwise equality and time.

Usage: ``.venv/bin/python studies/kernel_ab.py [COMMIT]`` (default 3d34eaa, the 34-argument
kernel before issue 23). The earlier ``taichi_kernels.py`` and ``taichi_engine.py`` are read
with ``git show`` into a scratch directory and loaded beside today's as two modules of
``fleetwear.engine`` (nothing is written into the package). Prints one JSON object: the switch combinations whose results are bitwise
equal (all of them, or the first that is not), and the time ratio today/earlier (best of 5,
alternating, 2 threads) at 64, 1024 and 4096 wheels for the plain window, 256 angle bins, and
the load profile with 256 bins and Hann weights. ``docs/performance.md`` quotes it.
"""
import itertools
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PREVIOUS = {"_previous_kernels": "taichi_kernels.py", "_previous_engine": "taichi_engine.py"}


def load_previous(commit: str, where: Path):
    """The earlier engine class: ``commit``'s two files, written into the scratch directory
    ``where`` (never into the package) and loaded as modules of ``fleetwear.engine``, so that
    their relative imports reach today's scheme and math."""
    import importlib.util
    for name, theirs in PREVIOUS.items():
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:fleetwear/engine/{theirs}"],
                              capture_output=True, text=True, check=True).stdout
        text = (text.replace("from .taichi_kernels import", "from ._previous_kernels import")
                .replace("from .. import _taichi", "from .. import taichi_runtime as _taichi"))
        path = where / f"{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"fleetwear.engine.{name}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module          # before it runs: the engine imports the kernels
        spec.loader.exec_module(module)
    return sys.modules["fleetwear.engine._previous_engine"].TaichiEngine


def cases(n, rng):
    """The switch combinations: dynamic load, angle bins, load profile, taper, wear law, records, slots."""
    for kd, bins, prof, taper, law, rec, slots in itertools.product(
            [0.0, 0.1], [0, 64], [False, True], [False, True], ["force", "work"], [0, 3], [0, 2]):
        if not bins and (taper or law == "work" or slots):
            continue
        kw = dict(record_every=rec, angle_bins=bins, revolution_slots=slots, taper=taper, wear_law=law,
                  record=("x", "force") if rec else ("x", "v", "z", "force"))
        if prof:
            kw["load_profile_n"] = rng.normal(0, 500, (n, 32))
        yield kd, kw


def same(a, b) -> bool:
    for k, v in vars(a).items():
        w = getattr(b, k)
        if isinstance(v, np.ndarray) and not np.array_equal(v, w, equal_nan=True):
            return False
        if isinstance(v, dict) and any(not np.array_equal(v[j], w[j]) for j in v):
            return False
        if hasattr(v, "__dict__") and not isinstance(v, np.ndarray) and not same(v, w):
            return False
    return True


def main(commit="3d34eaa") -> dict:
    import fleetwear
    from fleetwear.bench.common import timed_fleet
    from fleetwear.engine.batch import EngineState, WheelBatch
    from fleetwear.engine.taichi_engine import TaichiEngine
    from fleetwear.presets import load_preset
    fleetwear.init(threads=2)
    import tempfile
    with tempfile.TemporaryDirectory() as scratch:   # kept until the kernels have compiled and run
        Previous = load_previous(commit, Path(scratch))
        p = load_preset("dong-cao-2022-calibrated")
        new, old = TaichiEngine(p), Previous(p)
        rng = np.random.default_rng(1)
        n, checked, first_unequal = 53, 0, None
        for kd, kw in cases(n, rng):
            b = WheelBatch.from_values(p, speed_kmh=rng.uniform(200, 350, n), load_n=rng.uniform(60e3, 80e3, n),
                                       damping_ratio=rng.uniform(0.001, 0.01, n), dynamic_load_coefficient=kd,
                                       dynamic_load_ratio=rng.uniform(0, 3, n))
            s = EngineState.steady_sliding(p, b, perturbation_m=1e-7)
            if not same(new.run(b, s, 0.02, **kw), old.run(b, s, 0.02, **kw)) and first_unequal is None:
                first_unequal = {"kd": kd, **{k: v for k, v in kw.items() if k != "load_profile_n"},
                                 "profile": "load_profile_n" in kw}
            checked += 1
        ratios = {}
        for wheels in (64, 1024, 4096):
            b, s = timed_fleet(p, wheels)
            timed = {"plain": {}, "angle_bins": dict(angle_bins=256, revolution_slots=2),
                     "profile_bins_taper": dict(angle_bins=256, taper=True,
                                                load_profile_n=rng.normal(0, 300, (wheels, 512)))}
            window = 0.4 if wheels == 64 else 0.1
            for e in (new, old):
                for kw in timed.values():
                    e.run(b, s, 10 * e.dt_s, **kw)
            for name, kw in timed.items():
                best = {"new": np.inf, "old": np.inf}
                for _ in range(5):
                    for key, e in (("new", new), ("old", old)):
                        t = time.perf_counter()
                        e.run(b, s, window, **kw)
                        best[key] = min(best[key], time.perf_counter() - t)
                ratios[f"{name}_{wheels}"] = round(best["new"] / best["old"], 3)
        return {"commit": commit, "combinations": checked, "bitwise_equal": first_unequal is None,
                "first_unequal": first_unequal, "time_ratio_today_over_commit": ratios}


if __name__ == "__main__":
    import contextlib

    from fleetwear import taichi_runtime
    taichi_runtime.console()                      # before stdout points at stderr
    with contextlib.redirect_stdout(sys.stderr):
        out = main(*sys.argv[1:2])
    print(json.dumps(out))
