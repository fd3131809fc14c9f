"""What a reduced growth model must carry (issue 21): the closed loop against two reductions of it.

:func:`check` sets the ``adler`` reduction (:func:`adler_march`: linear gains and Adler's lock) and
the ``describing`` one (:func:`describing_growth`: the closed loop's window on a single order at a
grid of amplitudes) beside the closed loop, on one wheel and roughness. The reductions and what
they show: ``docs/wear.md`` §11. Command line: ``studies/reduced_check.py``.
"""
from __future__ import annotations

import numpy as np

from ..growth.models import ClosedLoop
from ..growth.numerics import GrowthNumerics
from ..growth.window import WheelDynamics, from_coefficients, growth_window, order_coefficients
from ..physics import limit_cycle, loop_gain, stability, wear, wheel
from ..io.schema import N_PROFILE_BINS
from ..growth.profiles import initial_roughness
from .polygon_growth import evolve

#: orders marched by the reduction [-]
ORDERS = 60
#: substeps of the reduction per 10,000 km (the locked order's wear is not linear in it) [-]
SUBSTEPS = 50
DESCRIBING_AMPLITUDES_UM = (0.05, 0.2, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def adler_march(params, speed_kmh, diameter_m, distance_km=100_000.0, step_km=10_000.0, seed=0):
    """Amplitude [m] of every order 1..ORDERS after each step, (steps, ORDERS), and the locked
    order of each step (0: none), by the ``adler`` reduction (module docstring); wheel 0's roughness
    of ``seed``, the preset's load and damping, the diameter held (the wear over 100,000 km moves
    f2 by 0.01 %)."""
    p = params
    v, load, xi = speed_kmh / 3.6, p.wheel_load_n_default, p.damping_ratio_default
    orders = np.arange(1, ORDERS + 1)
    r = order_coefficients(initial_roughness(seed, [0], 1.0, N_PROFILE_BINS))[0, 1:ORDERS + 1].copy()
    n_step = step_km * wear.revolutions_per_km(diameter_m)
    f2 = wheel.rotation_frequency(v, diameter_m)
    excited = stability.growth_rate(p, v, load, xi)[0] > 0
    if excited:
        cycle = limit_cycle.limit_cycle(p, v, load, xi)
        reduction = limit_cycle.phase_reduction(p, cycle, xi, v, load)
        gain = limit_cycle.self_excited_loop_gain(p, cycle, orders, v, diameter_m, load, xi).gain
        near = [int(np.floor(cycle.frequency_hz / f2)), int(np.ceil(cycle.frequency_hz / f2))]
    else:
        gain = loop_gain.wear_loop_gain(p, orders, v, diameter_m, load, xi).gain
    amps, locks = [], []
    for _ in range(int(round(distance_km / step_km))):
        lock = 0
        for _ in range(SUBSTEPS):
            dn = n_step / SUBSTEPS
            start = r.copy()
            r = start * np.exp(-gain * dn)
            if not excited:
                continue
            lock = 0
            for n in near:
                reach = limit_cycle.lock_range_hz_per_um(p, reduction, n, v, diameter_m, load) * abs(start[n - 1]) * 1e6
                if abs(cycle.frequency_hz - n * f2) <= reach:
                    lock = n
            if lock:
                g = limit_cycle.locked_gain(p, reduction, lock, v, diameter_m, load, cycle.frequency_hz - lock * f2,
                                            abs(start[lock - 1]))
                r[lock - 1] = start[lock - 1] * (1.0 - g * dn)
        amps.append(np.abs(r))
        locks.append(lock)
    return np.array(amps), np.array(locks)


def describing_growth(params, speed_kmh, diameter_m, order, amplitudes_um=DESCRIBING_AMPLITUDES_UM, windows=3,
                      engine=None):
    """Growth of ``order`` alone [µm per 10,000 km] at each amplitude, from the closed loop's window
    on the profile ``a cos(order θ)`` (warm after ``windows − 1`` windows), and whether the line
    locked: ``(growth (k,), locked (k,), line_hz (k,))``."""
    from ..engine.batch import WheelBatch
    from ..engine.taichi_engine import default_engine
    engine = engine or default_engine(params)
    a = np.asarray(amplitudes_um, dtype=float) * 1e-6
    c = np.zeros((a.size, N_PROFILE_BINS // 2 + 1), dtype=complex)
    c[:, order] = a
    dev = from_coefficients(c, N_PROFILE_BINS)
    batch = WheelBatch.from_values(params, speed_kmh=np.full(a.size, speed_kmh), diameter_m=np.full(a.size, diameter_m))
    numerics, dyn = GrowthNumerics(), WheelDynamics.cold(a.size)
    for _ in range(windows):
        win = growth_window(engine, params, batch, dev, np.zeros(a.size), ClosedLoop(), numerics, dyn)
        dyn.take(np.arange(a.size), win, numerics.kick_m)
    per = 1e4 * wear.revolutions_per_km(diameter_m)
    growth = -np.real(win.wear_m[:, order]) * per * 1e6     # the profile's phase is 0: Re W is the radial part
    return growth, win.locked.copy(), win.line_hz.copy()


def check(params, speed_kmh, diameter_m, distance_km=100_000.0) -> dict:
    """The three derivations side by side (module docstring), for the closed loop's dominant order."""
    hist = evolve(params, speed_kmh, diameter_m=diameter_m, distance_km=distance_km, wheel_ids=[0])
    order, _ = hist.dominant((10, 40))
    n = int(order[0])
    amps, locks = adler_march(params, speed_kmh, diameter_m, distance_km)
    growth, locked, line = describing_growth(params, speed_kmh, diameter_m, n)
    spectrum = hist.order_amplitude_m[-1, 0]
    return {
        "speed_kmh": speed_kmh, "diameter_mm": 1e3 * diameter_m, "order": n,
        "distance_km": hist.distance_km.tolist(),
        "closed_loop_um": np.round(hist.order_amplitude_m[:, 0, n] * 1e6, 3).tolist(),
        "closed_loop_orders_above_1um": {int(m): round(float(spectrum[m] * 1e6), 2)
                                         for m in np.flatnonzero(spectrum[:ORDERS + 1] > 1e-6)},
        "adler_um": np.round(amps[:, n - 1] * 1e6, 3).tolist(), "adler_locked_order": locks.tolist(),
        "describing": {"amplitude_um": list(DESCRIBING_AMPLITUDES_UM),
                       "growth_um_per_10000km": np.round(growth, 3).tolist(), "locked": locked.tolist(),
                       "line_hz": np.round(line, 3).tolist()},
    }
