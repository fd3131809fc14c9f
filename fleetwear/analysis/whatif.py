"""The what-if table: growth rate and amplitude against damping, load and speed spread, with mechanisms.

:func:`linear_rows` gives the growth rate of the fastest order in 10–40 by the linear method, with
its parts; :func:`closed_loop_rows` the closed loop's amplitude after 100,000 km and the lateral
vibration against ``Vb/ω``. The set-up, the table and its reading: ``docs/wear.md`` §10, "What-if:
damping, load, speed spread". Command line: ``studies/whatif.py``.
"""
from __future__ import annotations

import numpy as np

from .growth_map import growth_maps

#: the reference wheel: 300 km/h on 875 mm (Table 1), 80 kN, the preset's damping
REFERENCE = dict(speed_kmh=300.0, diameter_mm=875.0, load_n=80e3)
DAMPINGS = (0.05, 0.0765, 0.09, 0.11, 0.13, 0.15)
LOADS_N = (60e3, 70e3, 80e3, 90e3, 100e3)
SPEED_SDS_KMH = (0.0, 5.0, 10.0, 15.0)
ALTERNATING_KMH = (300.0, 250.0)
BAND = (10, 40)
QUADRATURE_POINTS = 15


def _fastest(maps, orders=BAND):
    """(order, rate, vertical, lateral, self_excited) of the fastest-growing order in ``orders`` of
    the first cell of each map, rates averaged over the maps with equal weights."""
    rate = np.mean([m.growth_per_10000km[0, 0] for m in maps], axis=0)
    vert = np.mean([m.vertical_growth_per_10000km[0, 0] for m in maps], axis=0)
    lat = np.mean([m.lateral_growth_per_10000km[0, 0] for m in maps], axis=0)
    lo, hi = orders
    i = lo - 1 + int(np.nanargmax(rate[lo - 1:hi]))
    return i + 1, float(rate[i]), float(vert[i]), float(lat[i]), bool(maps[0].self_excited[0, 0])


def _weighted_fastest(params, speeds_kmh, weights, diameter_mm, load_n, damping_ratio):
    maps = growth_maps(params, speeds_kmh, [diameter_mm], [load_n], [damping_ratio], method="linear",
                       n_orders=BAND[1])[0]
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    rate = np.einsum("v,vm->m", w, maps.growth_per_10000km[:, 0])
    vert = np.einsum("v,vm->m", w, maps.vertical_growth_per_10000km[:, 0])
    lat = np.einsum("v,vm->m", w, maps.lateral_growth_per_10000km[:, 0])
    lo, hi = BAND
    i = lo - 1 + int(np.nanargmax(rate[lo - 1:hi]))
    return i + 1, float(rate[i]), float(vert[i]), float(lat[i]), float(np.average(maps.self_excited[:, 0], weights=w))


def linear_rows(params) -> list[dict]:
    """The linear method's rows of the table (seconds)."""
    ref = REFERENCE
    rows = []

    def add(knob, value, result):
        order, rate, vert, lat, se = result
        rows.append({"knob": knob, "value": value, "fastest_order": order, "growth_per_10000km": rate,
                     "vertical_per_10000km": vert, "lateral_per_10000km": lat, "self_excited": se})

    for xi in DAMPINGS:
        add("damping_ratio", xi, _fastest(growth_maps(params, [ref["speed_kmh"]], [ref["diameter_mm"]],
                                                      [ref["load_n"]], [xi], method="linear", n_orders=BAND[1])))
    for load in LOADS_N:
        add("load_kn", load / 1e3, _fastest(growth_maps(params, [ref["speed_kmh"]], [ref["diameter_mm"]], [load],
                                                        [params.damping_ratio_default], method="linear",
                                                        n_orders=BAND[1])))
    x, w = np.polynomial.hermite_e.hermegauss(QUADRATURE_POINTS)
    for sd in SPEED_SDS_KMH:
        speeds = ref["speed_kmh"] + sd * x if sd > 0 else np.array([ref["speed_kmh"]])
        add("speed_sd_kmh", sd, _weighted_fastest(params, speeds, w if sd > 0 else [1.0], ref["diameter_mm"],
                                                  ref["load_n"], params.damping_ratio_default))
    add("alternating_kmh", "/".join(f"{v:g}" for v in ALTERNATING_KMH),
        _weighted_fastest(params, np.array(ALTERNATING_KMH), [1.0, 1.0], ref["diameter_mm"], ref["load_n"],
                          params.damping_ratio_default))
    return rows


def _speed_sequences(sd_kmh, steps, repeats, seed=0):
    rng = np.random.default_rng(seed)
    return REFERENCE["speed_kmh"] + sd_kmh * np.clip(rng.standard_normal((steps, repeats)), -3, 3)


def closed_loop_rows(params, distance_km=100_000.0, step_km=10_000.0, repeats=3) -> list[dict]:
    """The closed loop's amplitude after ``distance_km``: every wheel from wheel 0's roughness, in
    one batch (minutes)."""
    from ..engine.batch import WheelBatch
    from ..engine.taichi_engine import default_engine
    from ..physics import polygon, wheel
    from ..growth.march import SubstepMemory, advance
    from ..growth.models import ClosedLoop
    from ..growth.numerics import GrowthNumerics
    from ..growth.window import WheelDynamics, growth_window
    from ..io.schema import N_PROFILE_BINS
    from ..growth.profiles import WheelProfiles, initial_roughness
    ref = REFERENCE
    steps = int(round(distance_km / step_km))
    cases = ([("damping_ratio", xi, np.full((steps, 1), ref["speed_kmh"]), ref["load_n"], xi) for xi in DAMPINGS]
             + [("load_kn", ld / 1e3, np.full((steps, 1), ref["speed_kmh"]), ld, params.damping_ratio_default)
                for ld in LOADS_N]
             + [("speed_sd_kmh", sd, _speed_sequences(sd, steps, repeats) if sd > 0 else
                 np.full((steps, 1), ref["speed_kmh"]), ref["load_n"], params.damping_ratio_default)
                for sd in SPEED_SDS_KMH]
             + [("alternating_kmh", "/".join(f"{v:g}" for v in ALTERNATING_KMH),
                 np.array([ALTERNATING_KMH[k % 2] for k in range(steps)])[:, None], ref["load_n"],
                 params.damping_ratio_default)])
    speeds = np.concatenate([c[2] for c in cases], axis=1)            # (steps, wheels)
    owner = np.concatenate([np.full(c[2].shape[1], i) for i, c in enumerate(cases)])
    loads = np.array([cases[i][3] for i in owner])
    xis = np.array([cases[i][4] for i in owner])
    n = owner.size
    engine = default_engine(params)
    numerics = GrowthNumerics()
    d0 = ref["diameter_mm"] / 1e3
    profiles = WheelProfiles(np.full(n, d0), initial_roughness(0, np.zeros(n, dtype=int), 1.0, N_PROFILE_BINS))
    theta = np.zeros(n)
    dynamics = WheelDynamics.cold(n)
    for k in range(steps):
        batch = profiles.batch_at_diameters(WheelBatch.from_values(params, speed_kmh=speeds[k], load_n=loads,
                                                                   damping_ratio=xis))
        advance(engine, params, batch, profiles, theta, np.full(n, step_km), ClosedLoop(), numerics, dynamics,
                memory=SubstepMemory.empty(n))
    order, amp = polygon.dominant_order(profiles.deviation_m, BAND)
    batch = profiles.batch_at_diameters(WheelBatch.from_values(params, speed_kmh=speeds[-1], load_n=loads,
                                                               damping_ratio=xis))
    last = growth_window(engine, params, batch, profiles.deviation_m, theta, ClosedLoop(), numerics, dynamics)
    reversal = (wheel.lateral_slip_speed(batch.speed_m_s, params.slip_ratio)
                / (2 * np.pi * 580.0))                       # Vb/ω at the mode [m]
    rows = []
    for i, (knob, value, *_rest) in enumerate(cases):
        sel = owner == i
        rows.append({"knob": knob, "value": value, "amplitude_um": float(np.mean(amp[sel]) * 1e6),
                     "dominant_orders": sorted({int(o) for o in order[sel]}),
                     "locked": bool(np.all(last.locked[sel])),
                     "lateral_amplitude_um": float(np.mean(last.amplitude_m[sel]) * 1e6),
                     "creep_reversal_um": float(np.mean(reversal[sel]) * 1e6)})
    return rows
