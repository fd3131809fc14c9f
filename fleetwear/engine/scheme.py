"""Coefficients of the time-stepping scheme shared by the Taichi and NumPy engines.

:func:`prepare` gives every wheel's :class:`SchemeCoefficients` for a step ``dt``,
:func:`oscillator_propagator` the exact oscillator step Φ, Γ. The scheme (Dong & Cao 2022,
doi:10.3390/machines10080608, eqs. 13-15): five sub-steps, second order, one log and three exp
per step, stable in the bristle for any a·dt; derived in ``docs/numerics.md`` §2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import require_positive

#: Below this a·dt, φ1 uses its Taylor series (the direct formula loses digits) [-].
PHI1_SERIES_MAX = 1e-2
#: |Vr| is floored here so that log and 1/|Vr| stay finite; at this creep speed the bristle
#: is frozen to round-off (a·dt ~ 1e-150 σ dt/g) [m/s].
CREEP_SPEED_FLOOR_M_S = 1e-150
#: Lower clamp of exp arguments (exp(-700) ~ 1e-304 is zero for every use here) [-].
EXP_ARG_MIN = -700.0

TWO_PI = 2.0 * np.pi

LOAD_FACTOR_FLOOR = 1e-6
"""Fz is floored at this fraction of P0 [-]: contact feedback can unload a wheel completely, and
the model does not cover loss of contact (every engine floors it alike)."""


def phi1_series(y):
    """Taylor series of ``φ1(y) = (1 − e^(−y))/y`` to y⁵ (relative error < y⁶/5040)."""
    return 1.0 - y * 0.5 * (1.0 - y * (1.0 / 3.0) * (1.0 - y * 0.25 * (1.0 - y * 0.2 * (1.0 - y * (1.0 / 6.0)))))


def oscillator_propagator(stiffness_n_per_m, mass_kg, damping_n_s_per_m, step_s):
    """Exact step of ``m ẍ + c ẋ + k x = F`` with F constant over the step (underdamped, c² < 4km).

    Returns ``(Φ00, Φ01, Φ10, Φ11, Γ0, Γ1)`` such that ``x' = Φ00 x + Φ01 v + Γ0 F`` and
    ``v' = Φ10 x + Φ11 v + Γ1 F`` after ``step_s``. Units: Φ00, Φ11 [-], Φ01 [s], Φ10 [1/s],
    Γ0 [m/N], Γ1 [m/(N·s)]. Written without cancellation (``Γ0 = (1 − Φ00)/k`` through expm1).
    """
    k = float(stiffness_n_per_m)
    m = float(mass_kg)
    c = np.asarray(damping_n_s_per_m, dtype=float)
    h = float(step_s)
    alpha = c / (2.0 * m)
    w0sq = k / m
    wdsq = w0sq - alpha ** 2
    if np.any(wdsq <= 0):
        raise ValueError("oscillator_propagator: the mode must be underdamped (damping ratio < 1)")
    wd = np.sqrt(wdsq)
    E = np.exp(-alpha * h)
    C = np.cos(wd * h)
    S = np.sin(wd * h)
    sw = S / wd
    p00 = E * (C + alpha * sw)
    p01 = E * sw
    p10 = -E * w0sq * sw
    p11 = E * (C - alpha * sw)
    one_minus_p00 = -np.expm1(-alpha * h) + E * (2.0 * np.sin(0.5 * wd * h) ** 2) - E * alpha * sw
    g0 = one_minus_p00 / k
    g1 = E * sw / m
    return p00, p01, p10, p11, g0, g1


@dataclass(frozen=True)
class SchemeCoefficients:
    """Everything a backend needs per wheel for steps of ``dt_s`` (float64 arrays of length n).

    ``oscillator`` rows: Φ00, Φ01, Φ10, Φ11, Γ0, Γ1 of a full step, then Φ10, Φ11, Γ1 of a half
    step (the mid-step velocity predictor).
    """

    dt_s: float
    oscillator: np.ndarray  # (9, n)
    slip_speed_m_s: np.ndarray  # V sinψ [m/s]
    sliding_force_n: np.ndarray  # Fs at P0: μs P0 sinψ [N]
    stribeck_drop_n: np.ndarray  # Fm − Fs at P0 [N]
    load_coefficient: np.ndarray  # kd [-]
    load_phase_rate_rad_s: np.ndarray  # nd Ω [rad/s]
    load_rotation_cos: np.ndarray  # cos(nd Ω dt)
    load_rotation_sin: np.ndarray  # sin(nd Ω dt)
    angle_step_rad: np.ndarray  # Ω dt [rad]
    load_n: np.ndarray  # P0 [N]
    # shared scalars
    inv_stribeck_speed_s_per_m: float
    stribeck_exponent: float
    bristle_rate_dt_m_per_n: float  # σ (of ż) · dt [m/N · ...] so that a·dt = this·|Vr|/g
    inv_bristle_stiffness_m_per_n: float  # 1/σ (of ż)
    sigma0_n_per_m: float
    sigma1_over_dt_n_per_m: float
    sigma2_n_s_per_m: float

    @property
    def n_wheels(self) -> int:
        return int(self.slip_speed_m_s.size)

    @property
    def dynamic_load(self) -> bool:
        """Whether any wheel has kd ≠ 0 (the load term is compiled in only then)."""
        return bool(np.any(self.load_coefficient != 0.0))

    def load_phase_mid_step(self, t_s):
        """``(cos, sin)`` of ``nd Ω (t + dt/2)``, the load phase of the first step from t [rad]."""
        ph = self.load_phase_rate_rad_s * (np.asarray(t_s, dtype=float) + 0.5 * self.dt_s)
        return np.cos(ph), np.sin(ph)


def prepare(params, batch, dt_s) -> SchemeCoefficients:
    """Per-wheel coefficients of the scheme for a preset and a :class:`WheelBatch`."""
    dt = require_positive("dt_s", dt_s)
    p = params
    m = p.modal_mass_kg
    ks = p.modal_stiffness_n_per_m
    cs = np.asarray(p.modal_damping_n_s_per_m(batch.damping_ratio), dtype=float)
    # ξ is often shared by many wheels: compute per distinct value
    cu, inv = np.unique(cs, return_inverse=True)
    full = oscillator_propagator(ks, m, cu, dt)
    half = oscillator_propagator(ks, m, cu, 0.5 * dt)
    osc = np.stack([full[0], full[1], full[2], full[3], full[4], full[5], half[2], half[3], half[5]])[:, inv]
    omega = batch.angular_speed_rad_s
    rate = batch.dynamic_load_ratio * omega
    base = batch.load_n * p.friction_load_factor
    sz = p.bristle_stiffness_zdot_n_per_m
    return SchemeCoefficients(
        dt_s=dt,
        oscillator=np.ascontiguousarray(osc),
        slip_speed_m_s=batch.speed_m_s * p.slip_ratio,
        sliding_force_n=p.mu_sliding * base,
        stribeck_drop_n=(p.mu_static - p.mu_sliding) * base,
        load_coefficient=batch.dynamic_load_coefficient.copy(),
        load_phase_rate_rad_s=rate,
        load_rotation_cos=np.cos(rate * dt),
        load_rotation_sin=np.sin(rate * dt),
        angle_step_rad=omega * dt,
        load_n=batch.load_n.copy(),
        inv_stribeck_speed_s_per_m=1.0 / p.stribeck_speed_m_s,
        stribeck_exponent=float(p.stribeck_exponent),
        bristle_rate_dt_m_per_n=sz * dt,
        inv_bristle_stiffness_m_per_n=1.0 / sz,
        sigma0_n_per_m=float(p.sigma0_n_per_m),
        sigma1_over_dt_n_per_m=float(p.sigma1_n_s_per_m) / dt,
        sigma2_n_s_per_m=float(p.sigma2_n_s_per_m),
    )


def taper_weights(n_steps: int) -> np.ndarray:
    """Hann weights ``sin²(π (i + ½)/n) = ½ − ½ cos(2π (i + ½)/n)`` of the steps i of a window [-].

    A line that drifts against the wheel by δ cycles per revolution leaks into a wheel-fixed
    order with the window's spectral sidelobe at δR (R revolutions): ~1/(π δR) for a plain
    mean, ~1/(π (δR)³) with these weights (``docs/wear.md``).
    """
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * (np.arange(n_steps) + 0.5) / n_steps)


def taper_phasor(n_steps: int):
    """``(cos, sin)`` of the Hann phase ``2π (i + ½)/n`` at step 0 and of its increment per step
    (the engines rotate the phasor instead of calling cos every step): four floats."""
    a = 2.0 * np.pi / n_steps
    return float(np.cos(0.5 * a)), float(np.sin(0.5 * a)), float(np.cos(a)), float(np.sin(a))


def window_steps(duration_s, dt_s) -> int:
    """Number of steps in a window; the duration must be a whole number of steps (±1e-9)."""
    d = require_positive("duration_s", duration_s)
    n = int(round(d / dt_s))
    if n < 4 or abs(n * dt_s - d) > 1e-9 * max(d, dt_s):
        raise ValueError(f"duration_s = {d!r} must be a whole number (>= 4) of steps of dt_s = {dt_s!r}")
    return n


def quarter_steps(n_steps):
    """Step indices where the third and the last quarter of a window begin."""
    return n_steps // 2, (3 * n_steps) // 4
