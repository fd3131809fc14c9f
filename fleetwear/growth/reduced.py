"""The reduced-order growth model: each wheel's orders marched with tabulated gains, no dynamics
window per wheel-step (experimental, not the fleet's default).

:func:`advance` marches a batch with the per-cell tables of
:class:`~fleetwear.growth.reduced_tables.ReducedTables` (a speed, load and damping lattice),
built on demand and cached; :func:`march_step` is one step. What a cell holds, the march and
what is not carried: ``docs/wear.md`` §12 (the design measured in §11).
"""
from __future__ import annotations


import numpy as np

from ..physics import wear, wheel
from .reduced_tables import ReducedTables, WheelTables, interp_rows
from .window import MAX_MARCHED_ORDER, order_coefficients


def near_orders(f1_hz, f2_hz):
    """The two orders next to f1/f2 per wheel, (n, 2), and their places u = f1/f2 − m (n, 2)."""
    x = f1_hz / f2_hz
    m = np.stack([np.floor(x), np.floor(x) + 1.0], axis=1)
    return m.astype(int), x[:, None] - m


def march_step(tables: WheelTables, r, revolutions, f2_hz, substeps):
    """Orders 1..M of ``r`` (n, M) [m] after ``revolutions`` (n,): linear ``e^(−G n)`` for every
    order, the describing function for the two next to an excited wheel's line (module docstring).
    Returns (r, locked (n,) bool, line_hz (n,))."""
    from .march import closed_loop_update, unit_phasor
    n = np.asarray(revolutions, dtype=float)
    out = closed_loop_update(r, tables.gain, 0.0, n)   # the orders next to the line are replaced below
    with np.errstate(divide="ignore"):
        cap = np.maximum(np.abs(r), 1.0 / tables.reversal_per_m)     # a growing order stops at creep reversal
    amp = np.abs(out)
    out = np.where(amp > cap, out * (cap / np.where(amp > 0, amp, 1.0)), out)
    locked = np.zeros(r.shape[0], dtype=bool)
    line = tables.f1_hz.copy()
    ex = np.flatnonzero(tables.excited)
    if ex.size == 0:
        return out, locked, line
    m, u = near_orders(tables.f1_hz[ex], f2_hz[ex])
    sub = tables.subset(ex)
    dn = n[ex] / substeps
    best = np.zeros(ex.size)
    for j in range(2):
        col = m[:, j] - 1
        ok = (col >= 0) & (col < r.shape[1])
        col = np.clip(col, 0, r.shape[1] - 1)
        curve = sub.along_place(sub.growth_per_rev, u[:, j])
        start = r[ex, col]
        a = np.abs(start)
        for _ in range(substeps):
            half = a * np.exp(0.5 * dn * interp_rows(curve, sub.amplitude_m, a))
            a = a * np.exp(dn * interp_rows(curve, sub.amplitude_m, half))
        out[ex[ok], col[ok]] = (a * unit_phasor(start))[ok]
        # the line locks onto the larger of the two orders where its single-order window locked
        now = ok & (interp_rows(sub.along_place(sub.locked, u[:, j]), sub.amplitude_m, a) >= 0.5) & (a > best)
        best = np.where(now, a, best)
        locked[ex[now]] = True
        line[ex[now]] = m[now, j] * f2_hz[ex[now]]
    return out, locked, line


SUBSTEPS = 20
"""Midpoint substeps per mileage step of the orders next to the line [-]."""


def advance(tables: ReducedTables, batch, profiles, distance_km, engine=None, substeps: int = SUBSTEPS):
    """March every wheel of ``batch`` over ``distance_km`` (n,) [km] by the reduced model
    (``substeps`` for the orders next to the line), ``profiles`` in place; returns
    :class:`~fleetwear.growth.march.StepOutcome` (no windows)."""
    from .march import StepOutcome, wear_profiles
    n = batch.n_wheels
    at = profiles.batch_at_diameters(batch)     # the wear moves them
    wt = tables.at(at, engine)
    coeffs = order_coefficients(profiles.deviation_m)
    top = MAX_MARCHED_ORDER + 1
    revolutions = np.broadcast_to(np.asarray(distance_km, dtype=float), (n,)) * wear.revolutions_per_km(at.diameter_m)
    f2 = wheel.rotation_frequency(at.speed_m_s, at.diameter_m)
    coeffs[:, 1:top], locked, line = march_step(wt, coeffs[:, 1:top], revolutions, f2, substeps)
    mean = wear_profiles(profiles, np.arange(n), coeffs, wt.mean_wear_m_per_rev * revolutions)
    zeros = np.zeros(n, dtype=np.int16)
    return StepOutcome(mean, zeros, zeros.copy(), wt.excited, line, locked)

