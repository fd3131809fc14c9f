"""The ``"growth"`` section: the cost of one closed-loop fleet step against one cold window."""
from __future__ import annotations

import time

import numpy as np

from .common import rounded

#: wheels of the fleet-step cost (``"growth"``): speeds 240-320 km/h, diameters 830-920 mm
GROWTH_WHEELS = 256


def fleet_step_cost(params, engine, n_wheels, say=None, step_km=10_000.0, warm_steps=2) -> dict:
    """Cost of one 10,000 km fleet step of the closed loop (its windows, probes and substeps)
    against one window per step with a cold 0.2 s spin-up and 20 revolutions of 2 slots, the
    scheme of the earlier phase-locked estimator (the coherent bound's window run cold) [s of
    wall and CPU time per wheel-step], on ``n_wheels`` rough wheels already ``warm_steps``
    steps into their life (the first step of a wheel starts cold and costs more)."""
    from ..growth.march import advance
    from ..growth.models import ClosedLoop, CoherentBound
    from ..growth.numerics import GrowthNumerics
    from ..growth.window import WheelDynamics, growth_window
    from ..growth.profiles import WheelProfiles, initial_roughness
    from ..engine.batch import WheelBatch
    rng = np.random.default_rng(0)
    speed = rng.uniform(240.0, 320.0, n_wheels)
    diam = rng.uniform(0.83, 0.92, n_wheels)
    batch = WheelBatch.from_values(params, speed_kmh=speed, diameter_m=diam)
    prof = WheelProfiles(diam.copy(), initial_roughness(0, np.arange(n_wheels), 1.0))
    theta, dyn, numerics = np.zeros(n_wheels), WheelDynamics.cold(n_wheels), GrowthNumerics()
    km = np.full(n_wheels, step_km)
    for _ in range(warm_steps):
        advance(engine, params, batch, prof, theta, km, ClosedLoop(), numerics, dyn)
    growth_window(engine, params, batch, prof.deviation_m, theta, CoherentBound(), numerics)  # compile
    t, c = time.perf_counter(), time.process_time()
    out = advance(engine, params, batch, prof, theta, km, ClosedLoop(), numerics, dyn)
    loop = (time.perf_counter() - t, time.process_time() - c)
    t, c = time.perf_counter(), time.process_time()
    growth_window(engine, params, batch, prof.deviation_m, theta, CoherentBound(), numerics)
    one = (time.perf_counter() - t, time.process_time() - c)
    res = {"wheels": int(n_wheels), "step_km": step_km, "warm_steps": warm_steps,
           "closed_loop_s_per_wheel_step": rounded(loop[0] / n_wheels),
           "one_window_s_per_wheel_step": rounded(one[0] / n_wheels),
           "closed_loop_over_one_window": rounded(loop[0] / one[0], 3),
           "closed_loop_over_one_window_cpu": rounded(loop[1] / one[1], 3),
           "windows_per_wheel_step": rounded(float(out.windows.mean()), 3),
           "probed_windows_per_wheel_step": rounded(float(out.probes.mean()), 3),
           "windows_per_wheel_step_max": int(out.windows.max())}
    if say:
        say(f"fleet step: closed loop {res['closed_loop_over_one_window']:.2f}x one cold window per wheel-step "
            f"({res['windows_per_wheel_step']:.2f} windows, {res['probed_windows_per_wheel_step']:.2f} of them probed)")
    return res
