"""The self-excited wheel's limit cycle by harmonic balance, and its linear response to the
profile's load: the loop gain of every order past the Hopf point.

:func:`limit_cycle` balances the cycle, :func:`self_excited_loop_gain` gives ``G_m`` [1/rev]
about it, :func:`locked_gain` the locked line's wear. Eq. 13 of Dong & Cao (2022) [1]_,
doi:10.3390/machines10080608. The method, eq. (1) = (F1) and the references: ``docs/wear.md``
§10, *The two derivations, step by step*.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import friction, loop_gain, vertical, wear, wheel

HARMONICS = 12
"""Harmonics of the limit cycle in the balance [-]."""

POINTS = 2048
"""Time points per period of the balance and of the response's RK4 grid (two per step) [-]."""


@dataclass(frozen=True)
class LimitCycle:
    """A periodic solution of the lateral equations at one operating point.

    Attributes
    ----------
    frequency_hz : f1 [Hz]
    harmonics_m : X_0..X_H, complex [m] (X_1 real and >= 0)
    amplitude_m : half the peak-to-peak of x(t) [m]
    time_s, x_m, v_m_s, z_m, creep_speed_m_s, force_n, stribeck_force_n : (M,) one period [s, m, m/s, m, m/s, N, N]
    residual : the largest balance residual relative to ks |X_1| [-]
    """

    frequency_hz: float
    harmonics_m: np.ndarray
    amplitude_m: float
    time_s: np.ndarray
    x_m: np.ndarray
    v_m_s: np.ndarray
    z_m: np.ndarray
    creep_speed_m_s: np.ndarray
    force_n: np.ndarray
    stribeck_force_n: np.ndarray
    residual: float


def _stribeck(p, vr, load_n):
    fm, fs = friction.friction_limits(load_n, p.mu_static, p.mu_sliding, p.friction_load_factor)
    return (friction.stribeck_curve(vr, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent),
            friction.stribeck_slope(vr, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent))


def periodic_bristle(rate_per_s, steady_m, step_s):
    """The periodic solution of ``ż = b (z_ss − z)`` with b, z_ss constant over each of the M
    steps (exact exponentials): z at the step starts (M,) [m]."""
    b = np.asarray(rate_per_s, dtype=float)
    alpha = np.exp(-b * step_s)
    beta = np.asarray(steady_m) * (1.0 - alpha)

    def sweep(z0):
        z = np.empty(b.size)
        # z_{k+1} = α_k z_k + β_k in chunks whose decay stays below e^40 (cumulative products)
        start = 0
        cum = np.concatenate([[0.0], np.cumsum(b * step_s)])
        while start < b.size:
            stop = int(np.searchsorted(cum, cum[start] + 40.0, side="right")) - 1
            stop = min(max(stop, start + 1), b.size)
            if stop == start + 1:                 # one step that alone decays by more than e^40
                z[start] = z0
                z0 = alpha[start] * z0 + beta[start]
                start = stop
                continue
            c = cum[start:stop + 1] - cum[start]
            acc = np.concatenate([[0.0], np.cumsum(beta[start:stop] * np.exp(c[1:]))])
            seg = np.exp(-c) * (z0 + acc)
            z[start:stop] = seg[:-1]
            z0 = seg[-1]
            start = stop
        return z, z0

    _, end0 = sweep(0.0)
    decay = np.exp(-np.sum(b) * step_s)
    z, _ = sweep(end0 / (1.0 - decay) if decay < 1.0 else 0.0)
    return z


def _cycle_state(p, harmonics, omega, speed_m_s, load_n, points):
    """x, ẋ, z, Vr, Fτ, g on one period of the motion ``harmonics`` at ω (the bristle periodic)."""
    t = np.arange(points) * (2.0 * np.pi / omega / points)
    k = np.arange(harmonics.size)
    ph = np.exp(1j * np.outer(t, k) * omega)
    x = (ph @ harmonics).real
    half = np.exp(0.5j * k * omega * (t[1] - t[0]))
    v_mid = (ph @ (1j * k * omega * harmonics * half)).real
    v = (ph @ (1j * k * omega * harmonics)).real
    vb = wheel.lateral_slip_speed(speed_m_s, p.slip_ratio)
    sz = p.bristle_stiffness_zdot_n_per_m
    vr_mid = vb - v_mid
    g_mid, _ = _stribeck(p, vr_mid, load_n)
    z = periodic_bristle(sz * np.abs(vr_mid) / g_mid, np.sign(vr_mid) * g_mid / sz, t[1] - t[0])
    vr = vb - v
    g, _ = _stribeck(p, vr, load_n)
    zdot = friction.bristle_rate(z, vr, g, sz)
    force = friction.friction_force(z, zdot, vr, p.sigma0_n_per_m, p.sigma1_n_s_per_m, p.sigma2_n_s_per_m)
    return t, x, v, z, vr, force, g


def _balance(p, unknowns, speed_m_s, load_n, damping_ratio, harmonics, points):
    X = np.zeros(harmonics + 1, dtype=complex)
    X[0], X[1] = unknowns[0], unknowns[1]
    X[2:] = unknowns[2:-1:2] + 1j * unknowns[3:-1:2]
    omega = unknowns[-1]
    *_, force, _ = _cycle_state(p, X, omega, speed_m_s, load_n, points)
    spec = np.fft.fft(force)[:harmonics + 1] / points
    spec[1:] *= 2.0
    k = np.arange(harmonics + 1)
    dyn = p.modal_stiffness_n_per_m - p.modal_mass_kg * (k * omega) ** 2 + 1j * k * omega * p.modal_damping_n_s_per_m(damping_ratio)
    res = (dyn * X - spec) / (p.modal_stiffness_n_per_m * max(abs(unknowns[1]), 1e-12))
    return np.concatenate([[res[0].real, res[1].real, res[1].imag], np.ravel(np.column_stack([res[2:].real, res[2:].imag]))]), X


def limit_cycle(params, speed_m_s, load_n, damping_ratio, harmonics: int = HARMONICS,
                points: int = POINTS) -> LimitCycle | None:
    """The limit cycle of the lateral equations at one operating point by harmonic balance
    (module docstring); None where the balance finds none (steady sliding stable and no
    cycle from the start amplitudes tried)."""
    from scipy.optimize import fsolve          # here: scipy.optimize costs 0.3 s to import
    from . import stability
    p = params
    rate, f_lin = stability.growth_rate(p, speed_m_s, load_n, damping_ratio)
    omega0 = 2.0 * np.pi * float(f_lin)
    x0 = float(loop_gain.linearise_sliding(p, speed_m_s, load_n).creep_force_n) / p.modal_stiffness_n_per_m
    vb = float(wheel.lateral_slip_speed(speed_m_s, p.slip_ratio))
    best = None
    for guess in (1.2, 2.0, 0.8, 3.0):
        u0 = np.zeros(2 * harmonics + 1)
        u0[0], u0[1], u0[-1] = x0, guess * vb / omega0, omega0
        fun = (lambda u: _balance(p, u, speed_m_s, load_n, damping_ratio, harmonics, points)[0])
        u, info, ok, _ = fsolve(fun, u0, full_output=True, xtol=1e-11)
        res = float(np.max(np.abs(info["fvec"])))
        if ok == 1 and u[1] > 1e-3 * vb / omega0 and res < 1e-6:
            best = u
            break
    if best is None:
        return None
    res, X = _balance(p, best, speed_m_s, load_n, damping_ratio, harmonics, points)
    omega = float(best[-1])
    t, x, v, z, vr, force, g = _cycle_state(p, X, omega, speed_m_s, load_n, points)
    return LimitCycle(omega / (2.0 * np.pi), X, 0.5 * float(x.max() - x.min()), t, x, v, z, vr, force, g,
                      float(np.max(np.abs(res))))


def _coefficients(p, cycle: LimitCycle, damping_ratio, speed_m_s, load_n, wear_law, frozen: bool = False):
    """A(t), B(t) of (1) and the wear measure's row C(t), D(t) on the cycle's grid; ``frozen``:
    the lateral perturbation held at zero (the vertical path alone, only the bristle responds)."""
    vr, z, g, f = cycle.creep_speed_m_s, cycle.z_m, cycle.stribeck_force_n, cycle.force_n
    _, slope = _stribeck(p, vr, load_n)
    sz, s0, s1, s2 = (p.bristle_stiffness_zdot_n_per_m, p.sigma0_n_per_m, p.sigma1_n_s_per_m, p.sigma2_n_s_per_m)
    m, ks, cs = p.modal_mass_kg, p.modal_stiffness_n_per_m, p.modal_damping_n_s_per_m(damping_ratio)
    sgn = np.sign(vr)
    pr = 1.0 - sz * z * (sgn / g - np.abs(vr) * slope / g ** 2)   # ∂ż/∂Vr
    b = sz * np.abs(vr) / g                                       # −∂ż/∂z
    e = sz * np.abs(vr) * z / g                                   # ∂ż/∂ε
    n = vr.size
    A = np.zeros((n, 3, 3))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -ks / m
    A[:, 1, 1] = -(cs + s1 * pr + s2) / m
    A[:, 1, 2] = (s0 - s1 * b) / m
    A[:, 2, 1] = -pr
    A[:, 2, 2] = -b
    B = np.stack([np.zeros(n), s1 * e / m, e], axis=1)
    if frozen:
        A[:, :2, :] = 0.0
        A[:, 2, 1] = 0.0
        B[:, 1] = 0.0
    C = np.stack([np.zeros(n), -(s1 * pr + s2), s0 - s1 * b], axis=1)   # δFτ = C q + D ε
    D = s1 * e
    sf = np.sign(f)
    if wear_law == "work":           # Fτ |Vr|/Vb: δ = sgn(F) |Vr|/Vb δF − |F| sgn(Vr)/Vb δẋ
        vb = wheel.lateral_slip_speed(speed_m_s, p.slip_ratio)
        w = sf * np.abs(vr) / vb
        C = w[:, None] * C
        C[:, 1] -= np.abs(f) * sgn / vb
        D = w * D
    else:
        C = sf[:, None] * C
        D = sf * D
    return A, B, C, D


def _propagate(A, B, w, h):
    """RK4 over one period (two grid points a step) of ``Y' = (A − iω I) Y`` from I and of the
    particular ``y' = (A − iω I) y + B`` from 0, for each ω of ``w``: (steps, len(w), 3, 4)
    at the step starts, and the end (len(w), 3, 4)."""
    n = A.shape[0]
    eye = np.eye(3)

    def rhs(i, y):
        out = (A[i % n][None] - 1j * w[:, None, None] * eye) @ y
        out[:, :, 3] += B[i % n][None]
        return out

    y = np.zeros((w.size, 3, 4), dtype=complex)
    y[:, :, :3] = eye
    steps = n // 2
    traj = np.empty((steps, w.size, 3, 4), dtype=complex)
    for s in range(steps):
        i = 2 * s
        traj[s] = y
        k1 = rhs(i, y)
        k2 = rhs(i + 1, y + 0.5 * h * k1)
        k3 = rhs(i + 1, y + 0.5 * h * k2)
        k4 = rhs(i + 2, y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return traj, y


def wheel_fixed_response(params, cycle: LimitCycle, frequency_rad_s, damping_ratio, speed_m_s, load_n,
                         wear_law=None, frozen: bool = False) -> np.ndarray:
    """The wheel-fixed part of the wear measure's response [N per unit ε] to a relative load
    ``ε e^(i ω_m t)``, for each ω_m of ``frequency_rad_s`` (eq. 1 of the module docstring);
    ``frozen``: with the lateral perturbation held at zero."""
    p = params
    law = p.wear_law if wear_law is None else wear_law
    A, B, C, D = _coefficients(p, cycle, damping_ratio, speed_m_s, load_n, law, frozen)
    w = np.atleast_1d(np.asarray(frequency_rad_s, dtype=float))
    n = A.shape[0]
    traj, end = _propagate(A, B, w, 2.0 * (cycle.time_s[1] - cycle.time_s[0]))
    q0 = np.linalg.solve(np.eye(3)[None] - end[:, :, :3], end[:, :, 3:])[:, :, 0]     # periodic start
    q = np.einsum("swij,wj->swi", traj[:, :, :, :3], q0) + traj[:, :, :, 3]
    return np.mean(np.einsum("si,swi->sw", C[0:n:2], q) + D[0:n:2, None], axis=0)


@dataclass(frozen=True)
class PhaseReduction:
    """Adler's reduction of the limit cycle forced by the profile's load near its own line.

    With ψ the cycle's phase less the load's, ``dψ/dt = Δ + K |ε| cos(ψ − arg(ε) − γ)`` (Δ = ω1 − ω_m):
    the line locks onto ω_m where ``|Δ| <= K |ε|``.

    Attributes
    ----------
    coupling_rad_s : K [rad/s per unit ε], ``ω1 |⟨Z·B e^(iω1 t)⟩|`` with Z the phase sensitivity
    coupling_phase_rad : γ [rad], the phase of ``⟨Z·B e^(iω1 t)⟩``
    wear_harmonic_n : the cycle's first harmonic of the wear measure (|Fτ| or |Fτ||Vr|/Vb) [N],
        complex at the cycle's phase 0, as the coefficient of ``Re(c e^(iω1 t))``
    """

    coupling_rad_s: float
    coupling_phase_rad: float
    wear_harmonic_n: complex


def phase_reduction(params, cycle: LimitCycle, damping_ratio, speed_m_s, load_n, wear_law=None) -> PhaseReduction:
    """The phase sensitivity Z(t) of the cycle (the left Floquet vector of multiplier 1, normalised
    ``Z·ẏ = 1``), averaged against the load's input B(t) (Adler 1946; Nakao 2016)."""
    p = params
    law = p.wear_law if wear_law is None else wear_law
    A, B, _, _ = _coefficients(p, cycle, damping_ratio, speed_m_s, load_n, law)
    n = A.shape[0]
    traj, end = _propagate(A, B, np.zeros(1), 2.0 * (cycle.time_s[1] - cycle.time_s[0]))
    vals, vecs = np.linalg.eig(end[0, :, :3].T)
    left = vecs[:, np.argmin(np.abs(vals - 1.0))]
    omega = 2.0 * np.pi * cycle.frequency_hz
    accel = (cycle.force_n[0] - p.modal_damping_n_s_per_m(damping_ratio) * cycle.v_m_s[0]
             - p.modal_stiffness_n_per_m * cycle.x_m[0]) / p.modal_mass_kg
    zdot0 = friction.bristle_rate(cycle.z_m[0], cycle.creep_speed_m_s[0], cycle.stribeck_force_n[0],
                                  p.bristle_stiffness_zdot_n_per_m)
    left = left / (left @ np.array([cycle.v_m_s[0], accel, zdot0]))
    y = traj[:, 0, :, :3]                                        # Y(t) at the step starts
    z = np.linalg.solve(np.transpose(y, (0, 2, 1)), np.broadcast_to(left, (y.shape[0], 3))[..., None])[..., 0]   # Y⁻ᵀ Z(0)
    t = cycle.time_s[0:n:2]
    c = np.mean(np.einsum("si,si->s", z, B[0:n:2]) * np.exp(1j * omega * t))
    first = 2.0 * np.mean(wear_measure_n(p, cycle, speed_m_s, law) * np.exp(-1j * omega * cycle.time_s))
    return PhaseReduction(float(omega * np.abs(c)), float(np.angle(c)), complex(first))


def wear_measure_n(params, cycle: LimitCycle, speed_m_s, wear_law=None) -> np.ndarray:
    """The force the tread wears by over one period of ``cycle`` [N] (M,): ``|Fτ|`` (force law,
    eq. 2 of [1]_) or ``|Fτ| |Vr| / Vb`` (work law); times ``κ`` it is the wear per pass [m]."""
    law = params.wear_law if wear_law is None else wear_law
    vb = wheel.lateral_slip_speed(speed_m_s, params.slip_ratio)
    return np.abs(cycle.force_n) * (np.abs(cycle.creep_speed_m_s) / vb if law == "work" else 1.0)


def lock_range_hz_per_um(params, reduction: PhaseReduction, order, speed_m_s, diameter_m, load_n):
    """Half-width of the lock of the line onto ``order · f2`` per µm of that order [Hz/µm]:
    ``K |H(mΩ)| / P0 × 1e-6 / 2π`` (:class:`PhaseReduction`)."""
    h = np.abs(vertical.load_transfer(params, order, speed_m_s, diameter_m, load_n))
    return reduction.coupling_rad_s * h / load_n * 1e-6 / (2.0 * np.pi)


def locked_gain(params, reduction: PhaseReduction, order, speed_m_s, diameter_m, load_n, detuning_hz,
                amplitude_m):
    """The locked line's wear per revolution per unit amplitude of ``order`` [1/rev], complex, at a
    detuning ``f1 − order f2`` [Hz] and amplitude |r| [m]; NaN where it does not lock. The locked
    phase is the stable root of Adler's equation, ``cos(ψ − arg ε − γ) = −Δ/(K|ε|)``; the wear is the
    cycle's own first harmonic at that phase, ``W = κ c1 e^(iψ)`` (grows where Re(W/r) < 0)."""
    p = params
    h = vertical.load_transfer(p, order, speed_m_s, diameter_m, load_n)
    eps = h * amplitude_m / load_n                         # ε per the profile's phase 0
    reach = reduction.coupling_rad_s * np.abs(eps)
    ratio = -2.0 * np.pi * np.asarray(detuning_hz, dtype=float) / np.where(reach > 0, reach, np.nan)
    with np.errstate(invalid="ignore"):
        # dψ̇/dψ = −K|ε| sin(ψ − arg ε − γ) < 0: the stable root has sin > 0
        rel = np.arccos(np.clip(ratio, -1.0, 1.0))
        psi = rel + np.angle(eps) + reduction.coupling_phase_rad
        kappa = wear.wear_depth_per_pass(1.0, p.wear_coefficient_kg_per_n_m, p.wear_density_kg_per_m3,
                                         p.wear_band_width_m)
        gain = kappa * reduction.wear_harmonic_n * np.exp(1j * psi) / amplitude_m
    return np.where(np.abs(ratio) <= 1.0, gain, np.nan + 0j)


def self_excited_loop_gain(params, cycle: LimitCycle, order, speed_m_s, diameter_m, load_n, damping_ratio,
                           wear_law=None) -> loop_gain.LoopGain:
    """``G_m`` [1/rev] of each order m about the limit cycle ``cycle`` (module docstring), for
    orders whose line does not lock, and its parts as :class:`~fleetwear.physics.loop_gain.LoopGain`
    (``vertical``: the lateral perturbation frozen; ``lateral``: what the self-excited wheel's
    response adds; velocity and amplification NaN); complex, grows where the real part is negative."""
    p = params
    m = np.atleast_1d(np.asarray(order, dtype=float))
    omega = m * wheel.wheel_angular_speed(speed_m_s, diameter_m)
    kappa = wear.wear_depth_per_pass(1.0, p.wear_coefficient_kg_per_n_m, p.wear_density_kg_per_m3,
                                     p.wear_band_width_m)
    scale = kappa * vertical.load_transfer(p, m, speed_m_s, diameter_m, load_n) / load_n
    total = scale * wheel_fixed_response(p, cycle, omega, damping_ratio, speed_m_s, load_n, wear_law)
    frozen = scale * wheel_fixed_response(p, cycle, omega, damping_ratio, speed_m_s, load_n, wear_law, frozen=True)
    nan = np.full(m.shape, np.nan)
    return loop_gain.LoopGain(total, frozen, total - frozen, nan, nan)
