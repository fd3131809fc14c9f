"""The length of each wheel's measured window (:func:`window_durations_s`), for
:func:`fleetwear.growth.window.growth_window`.

All wheels choose from one geometric grid of durations, so that wheels of similar needs share
an engine call whatever their speed and diameter. A wheel's window is lengthened on that grid
until the Hann leakage (:func:`hann_leakage`) of its drifting creep-force line, against the
wheel-fixed order nearest it, is small enough; a locked line does not drift. See ``docs/wear.md``.
"""
from __future__ import annotations


import numpy as np

from ..physics import wheel
from .numerics import GrowthNumerics


#: a creep-force line within this of a multiple of f2 is locked to the wheel [Hz]
LOCK_TOLERANCE_HZ = 0.25


def hann_leakage(x):
    """|Ŵ(x)|/Ŵ(0) of the Hann taper: the part of a line that drifts x cycles over the window
    (against a wheel-fixed order) that stays in that order's tapered mean [-]."""
    x = np.abs(np.asarray(x, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.abs(np.sin(np.pi * x) / (np.pi * x * (1.0 - x * x)))
    return np.where(x < 1e-9, 1.0, np.where(np.abs(x - 1.0) < 1e-9, 0.5, w))


#: weights of the limit cycle's harmonics 1, 2 in the window-length rule: the wear measure's
#: second harmonic is a fraction of its fundamental (~0.3 for |Fτ| of the limit cycle)
HARMONIC_WEIGHTS = (1.0, 0.3)


#: the window lengths all wheels choose from [s]: a geometric grid (``duration_ratio``) from
#: this, so that wheels of similar needs share an engine call whatever their speed and diameter
DURATION_GRID_BASE_S = 0.05


def window_durations_s(speed_m_s, diameter_m, line_hz, locked, unstable, numerics: GrowthNumerics) -> np.ndarray:
    """Measured-window length of each wheel [s], from one grid ``T_0 ratio^j`` for all wheels.

    The shortest allowed is ``T_min``, ``revolutions`` turns of the wheel. A wheel whose last
    line f1 was not locked drifts ``δ_k = k f1/f2 − round(k f1/f2)`` cycles per revolution
    against the order nearest its k-th harmonic; its window is the first grid length from
    ``T_min`` on with ``max_k a_k hann_leakage(δ_k R) <= beat_leakage`` (R turns; the harmonics'
    weights a_k of :data:`HARMONIC_WEIGHTS`: at f1/f2 = N + ½ the second harmonic sits on order
    2N + 1; a harmonic within ``LOCK_TOLERANCE_HZ`` of a multiple of f2 is locked and does not
    drift), at most the first at or above ``max_revolutions`` turns. A locked wheel has no
    drift; one without a known line gets the longest window where steady sliding is
    ``unstable`` (a limit cycle will drift), the shortest where it is stable (nothing drifts).
    """
    f2 = wheel.rotation_frequency(speed_m_s, diameter_m)
    t_min = numerics.revolutions / f2
    t_max = numerics.max_revolutions / f2
    ratio_t = numerics.duration_ratio
    n_grid = int(np.ceil(np.log(t_max.max() / DURATION_GRID_BASE_S) / np.log(ratio_t))) + 2
    grid = DURATION_GRID_BASE_S * ratio_t ** np.arange(n_grid)          # [s], shared
    lo = np.searchsorted(grid, t_min * (1 - 1e-12))                     # first at or above T_min
    hi = np.searchsorted(grid, t_max * (1 - 1e-12))                     # first at or above T_max
    line = np.asarray(line_hz, dtype=float)
    ratio = line / f2
    leak = np.zeros((ratio.size, n_grid))
    for k, a in enumerate(HARMONIC_WEIGHTS, start=1):
        delta = np.abs(k * ratio - np.rint(k * ratio))
        # a harmonic on a multiple of f2 (k:1 locked, e.g. f1 = (N + ½) f2 for k = 2) does not drift
        delta = np.where(delta * f2 < LOCK_TOLERANCE_HZ, 0.0, delta)
        leak = np.maximum(leak, np.where(delta[:, None] > 0, a * hann_leakage(delta[:, None] * f2[:, None]
                                                                                * grid[None, :]), 0.0))
    j = np.arange(n_grid)[None, :]
    ok = (leak <= numerics.beat_leakage) & (j >= lo[:, None]) & (j <= hi[:, None])
    pick = np.where(ok.any(axis=1), np.argmax(ok, axis=1), hi)
    pick = np.where(np.asarray(locked, dtype=bool), lo, pick)
    unknown = np.where(np.asarray(unstable, dtype=bool), hi, lo)
    pick = np.where(np.isfinite(line) | np.asarray(locked, dtype=bool), pick, unknown)
    return grid[pick]
