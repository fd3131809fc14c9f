"""The numerical choices of the growth march (:class:`GrowthNumerics`): window, spin-up, kick,
probe, step control. None may change a result beyond its tolerance (``docs/wear.md`` §5)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UserInputError


@dataclass(frozen=True)
class GrowthNumerics:
    """The numerical choices of the march; none may change a result beyond its tolerance
    (``tests/test_growth.py``: invariance and convergence; ``docs/wear.md``).

    Attributes
    ----------
    revolutions : shortest measured window, in turns of the wheel [-]
    max_revolutions : longest measured window [-] (a wheel whose line drifts slowly, or one
        starting cold, whose line is not known yet); None: 8 × ``revolutions``
    beat_leakage : the window is lengthened on a geometric grid of durations (ratio
        ``duration_ratio``) until the Hann leakage of the wheel's drifting line (its beat with
        the nearest order, measured in the last window) is at most this fraction [-]
    spinup_s : simulated before the measured window from steady sliding + ``kick_m`` (a cold
        start: a wheel's first window, or one whose vibration had died out) [s]
    warm_spinup_s : simulated before the measured window from the state the wheel's last
        window ended in (a warm start) [s]
    kick_m : lateral displacement that starts a cold spin-up [m]
    probe_m, probe_fraction : the probe window adds ``max(probe_m, probe_fraction |r_m|)`` [m]
        to every marched order at a fixed phase; its response gives each order's own gain
    max_growth_factor : in the first substep at an operating point an order may grow at most
        this much ...
    relevance_m : ... unless it stays below this amplitude [m] (a small order's growth is
        linear in its amplitude until it becomes relevant)
    rtol, atol_m, largest_tol : the local error of a substep, estimated from how far the next
        window's wear departs from the gain and rest of the last (:func:`substep_error`), is
        kept at ``atol_m + rtol |r_m| + largest_tol max_k |r_k|`` per order [-, m, -] (a small
        order is resolved relative to the polygon that dominates); the next substep is scaled
        accordingly
    corrected : the next window's departure d is also taken back into the substep just made as a
        rate that changed linearly over it (:func:`~fleetwear.growth.march.ramp_response`: n d / 2
        for a slow order, the trapezoidal rule; d / G for a stiff one): second order in the substep
    conjugate_pairs : a wheel locked in its last window is probed by groups at δ and iδ and its
        pairs (a, N − a) are marched R-linearly (:mod:`fleetwear.growth.conjugate`); off: one
        probe, one complex gain per order
    max_windows : windows per wheel and mileage step after which the error control stops
        refining (the substeps then only keep every order's growth within
        ``max_substep_growth``)
    max_substep_growth : no order grows by more than this factor in any substep, whatever the
        error control proposes [-]
    substep_scale : the next substep after an error estimate is ``h (0.9 / √err)`` within
        these factors [-]
    aligned_revolutions : revolutions binned apart for the coherent bound
    record_every : steps between the force samples of the line estimate
    """

    revolutions: float = 20.0
    max_revolutions: float | None = None
    beat_leakage: float = 0.01
    duration_ratio: float = 1.25
    spinup_s: float = 0.2
    warm_spinup_s: float = 0.05
    kick_m: float = 1e-7
    probe_m: float = 0.02e-6
    probe_fraction: float = 0.1
    max_growth_factor: float = 1.25
    relevance_m: float = 0.12e-6
    rtol: float = 0.05
    atol_m: float = 0.02e-6
    largest_tol: float = 0.01
    corrected: bool = True
    conjugate_pairs: bool = True
    max_windows: int = 32
    max_substep_growth: float = 4.0
    substep_scale: tuple = (0.3, 2.0)
    aligned_revolutions: int = 2
    record_every: int = 16

    def __post_init__(self):
        if self.max_revolutions is None:
            object.__setattr__(self, "max_revolutions", 8.0 * self.revolutions)
        if not (self.max_revolutions >= self.revolutions and self.duration_ratio > 1):
            raise UserInputError("max_revolutions / duration_ratio", (self.max_revolutions, self.duration_ratio),
                                 "max_revolutions >= revolutions and a duration ratio > 1")
        for name in ("revolutions", "beat_leakage", "spinup_s", "warm_spinup_s", "kick_m", "probe_m", "probe_fraction",
                     "relevance_m", "rtol", "atol_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise UserInputError(name, v, "a finite number > 0")
        for name in ("max_growth_factor", "max_substep_growth"):
            if not getattr(self, name) > 1:
                raise UserInputError(name, getattr(self, name), "a number > 1")
        lo, hi = self.substep_scale
        if not 0 < lo < 1 < hi:
            raise UserInputError("substep_scale", self.substep_scale, "(low, high) with 0 < low < 1 < high")
        if int(self.max_windows) < 1 or int(self.aligned_revolutions) < 2 or int(self.record_every) < 1:
            raise UserInputError("max_windows / aligned_revolutions / record_every",
                                 (self.max_windows, self.aligned_revolutions, self.record_every),
                                 "integers >= 1, >= 2, >= 1")
