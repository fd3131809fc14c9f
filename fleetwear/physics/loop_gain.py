"""Linear growth rate of every polygon order, from the model's own transfer functions.

:func:`wear_loop_gain` gives the loop gain ``G_m`` [1/rev] about steady sliding;
:func:`creep_reversal_amplitude_m` where the loop saturates. Eqs. 2, 7, 13 of Dong & Cao (2022)
[1]_, doi:10.3390/machines10080608. The derivation (steps 1-4, eq. (1) = (L1)) and the
references: ``docs/wear.md`` §10, *The two derivations, step by step*.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import friction, vertical, wear, wheel


@dataclass(frozen=True)
class SlidingLinearisation:
    """Steady sliding at one operating point and its linearisation (``docs/model.md`` §4).

    Attributes (numeric, broadcast over the operating points)
    ----------
    slip_speed_m_s : Vb = V sin ψ [m/s]
    stribeck_force_n : g(Vb) [N]
    creep_force_n : Fτ0 = σ0 g/σ + σ2 Vb [N]
    slope : d = Vb g′(Vb)/g(Vb) [-] (negative on the Stribeck slope)
    relaxation_rate_per_s : a = σ Vb / g(Vb) [1/s]
    """

    slip_speed_m_s: np.ndarray
    stribeck_force_n: np.ndarray
    creep_force_n: np.ndarray
    slope: np.ndarray
    relaxation_rate_per_s: np.ndarray


def linearise_sliding(params, speed_m_s, load_n) -> SlidingLinearisation:
    """Steady sliding ``Vr = Vb``, ``z0 = g/σ`` and its slope and rate (``docs/model.md`` §4)."""
    p = params
    vb = wheel.lateral_slip_speed(speed_m_s, p.slip_ratio)
    fm, fs = friction.friction_limits(load_n, p.mu_static, p.mu_sliding, p.friction_load_factor)
    g = friction.stribeck_curve(vb, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    dg = friction.stribeck_slope(vb, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    sz = p.bristle_stiffness_zdot_n_per_m
    f0 = p.sigma0_n_per_m * g / sz + p.sigma2_n_s_per_m * vb
    return SlidingLinearisation(vb, g, f0, vb * dg / g, sz * vb / g)


@dataclass(frozen=True)
class LoadResponse:
    """The lateral response to a relative load modulation ε at one frequency (eq. 1 above),
    complex amplitudes per unit ε (convention ``e^(+iωt)``).

    Attributes
    ----------
    creep_force_n : δFτ/ε [N], the lateral mode free
    frozen_force_n : δFτ/ε with the lateral motion frozen (X = 0) [N]
    lateral_velocity_m_s : δẋ/ε [m/s]
    amplification : Z/D [-], the lateral mode's amplification of the creep-force modulation
    """

    creep_force_n: np.ndarray
    frozen_force_n: np.ndarray
    lateral_velocity_m_s: np.ndarray
    amplification: np.ndarray


def load_response(params, frequency_rad_s, speed_m_s, load_n, damping_ratio) -> LoadResponse:
    """Creep force and lateral velocity per unit relative load ``ε = ΔFz/P0`` at ω (eq. 1 above).

    Parameters
    ----------
    params : WheelRailParameters
    frequency_rad_s : numeric  ω [rad/s]
    speed_m_s, load_n, damping_ratio : numeric  V [m/s], P0 [N], ξ [-]
    """
    p = params
    lin = linearise_sliding(p, speed_m_s, load_n)
    s = 1j * np.asarray(frequency_rad_s, dtype=float)
    bristle = (p.sigma0_n_per_m + p.sigma1_n_s_per_m * s) / (s + lin.relaxation_rate_per_s)   # T(s) [N/m]
    mech = p.modal_mass_kg * s * s + p.modal_damping_n_s_per_m(damping_ratio) * s + p.modal_stiffness_n_per_m
    full = mech + (bristle * lin.slope + p.sigma2_n_s_per_m) * s
    frozen = bristle * lin.slip_speed_m_s
    return LoadResponse(frozen * mech / full, frozen * np.ones_like(mech), s * frozen / full, mech / full)


@dataclass(frozen=True)
class LoopGain:
    """Per order, the wear per revolution per unit radius deviation, ``G_m = δw_m/r_m`` [1/rev],
    and its parts (complex; grows where the real part is negative).

    Attributes
    ----------
    gain : G_m, the whole loop
    vertical : the vertical path alone, the lateral dynamics frozen (X = 0)
    lateral : ``gain − vertical``: what the lateral mode's forced response adds
    lateral_velocity_m_s : δẋ per metre of r_m [1/s]: the forced lateral vibration
    amplification : Z/D of :class:`LoadResponse` [-]
    """

    gain: np.ndarray
    vertical: np.ndarray
    lateral: np.ndarray
    lateral_velocity_m_s: np.ndarray
    amplification: np.ndarray


def wear_loop_gain(params, order, speed_m_s, diameter_m, load_n, damping_ratio, wear_law=None) -> LoopGain:
    """The loop gain ``G_m`` of order m about steady sliding (steps 1-4 above) [1/rev].

    Parameters
    ----------
    params : WheelRailParameters
    order : array_like  m >= 1 [-]
    speed_m_s, diameter_m, load_n, damping_ratio : numeric  V [m/s], D [m], P0 [N], ξ [-]
        (broadcast against ``order``)
    wear_law : {"force", "work"}, optional  the preset's if None
    """
    p = params
    law = p.wear_law if wear_law is None else wear_law
    m = np.asarray(order, dtype=float)
    omega = m * wheel.wheel_angular_speed(speed_m_s, diameter_m)
    rel_load = vertical.load_transfer(p, m, speed_m_s, diameter_m, load_n) / np.asarray(load_n, dtype=float)
    resp = load_response(p, omega, speed_m_s, load_n, damping_ratio)
    kappa = wear.wear_depth_per_pass(1.0, p.wear_coefficient_kg_per_n_m, p.wear_density_kg_per_m3,
                                     p.wear_band_width_m)
    force = resp.creep_force_n
    if law == "work":                       # Fτ |Vr|/Vb: δ = δFτ + Fτ0 δVr/Vb, δVr = −δẋ
        lin = linearise_sliding(p, speed_m_s, load_n)
        force = force - lin.creep_force_n * resp.lateral_velocity_m_s / lin.slip_speed_m_s
    total = kappa * force * rel_load
    frozen = kappa * resp.frozen_force_n * rel_load
    return LoopGain(total, frozen, total - frozen, resp.lateral_velocity_m_s * rel_load, resp.amplification)


def growth_per_10000km(gain, diameter_m):
    """``−Re G`` in e-foldings per 10,000 km [-] of a loop gain G [1/rev] (> 0: the order grows)."""
    return -np.real(gain) * 1e4 * wear.revolutions_per_km(diameter_m)


def creep_reversal_amplitude_m(params, order, speed_m_s, diameter_m, load_n, damping_ratio):
    """The order-m amplitude whose forced lateral vibration reaches the steady creep speed,
    ``|δẋ| = Vb`` [m]: past it the creep speed reverses within each cycle and the
    linearisation no longer holds (the loop saturates; ``docs/wear.md`` §10)."""
    g = wear_loop_gain(params, order, speed_m_s, diameter_m, load_n, damping_ratio)
    vb = wheel.lateral_slip_speed(speed_m_s, params.slip_ratio)
    return vb / np.abs(g.lateral_velocity_m_s)
