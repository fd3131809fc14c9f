"""Does the diameter drop out of a closed-loop window? (issue 12, docs/performance.md)

For the round wheel it does: the creep force history does not depend on D, only the map from
time to wheel angle. With the profile's feedback the wheel-fixed load ΔFz(θ) acts at the
frequencies m f2 = m V/(π D), so the force history, and the wear per order, change with D.
Prints, for D = 920 mm against 919 / 910 / 875 mm at 300 km/h, the largest relative difference of
the kernel's force history (the same seed roughness on every wheel) with and without feedback.

Usage: ``.venv/bin/python studies/diameter_reuse_check.py``
"""
import json

import numpy as np


def main() -> int:
    import fleetwear as fw
    fw.init()
    from fleetwear.growth.profiles import initial_roughness
    from fleetwear.growth.window import kernel_load_profile, load_profile_coefficients
    from fleetwear.engine.batch import EngineState, WheelBatch
    from fleetwear.engine.taichi_engine import TaichiEngine
    from fleetwear.presets import DEFAULT_PRESET, load_preset
    p = load_preset(DEFAULT_PRESET)
    engine = TaichiEngine(p)
    diam = np.array([0.920, 0.919, 0.910, 0.875])
    batch = WheelBatch.from_values(p, speed_kmh=np.full(diam.size, 300.0), diameter_m=diam)
    dev = np.repeat(initial_roughness(0, np.arange(1), 1.0), diam.size, axis=0) * 5.0   # ~5 µm rms
    start = EngineState.steady_sliding(p, batch, perturbation_m=1e-7)
    out = {}
    for feedback in (False, True):
        load = kernel_load_profile(load_profile_coefficients(p, batch, dev, feedback=feedback), np.zeros(diam.size)) \
            if feedback else None
        res = engine.run(batch, start, 0.4, record_every=16, record=("force",), load_profile_n=load)
        f = res.force_n
        scale = np.abs(f[0]).max()
        out["feedback" if feedback else "round wheel"] = {
            f"{1e3 * d:.0f} mm": float(np.abs(f[i] - f[0]).max() / scale) for i, d in enumerate(diam) if i}
    print(json.dumps({"max_rel_force_difference_vs_920_mm": out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
