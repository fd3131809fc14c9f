"""Linear growth rate of every polygon order, from the model's own transfer functions.

The closed wear–dynamics loop (``docs/wear.md`` §1) linearised about steady sliding and
composed in the frequency domain, with no time stepping. An order-m radius deviation
``δr(θ) = Re r_m e^(i m θ)`` rolls through the contact at ``ω = m Ω`` (``Ω = 2V/D``) and:

1. loads the contact, ``ΔFz = H(ω) r_m`` (:func:`fleetwear.physics.vertical.load_transfer`:
   receptances, Hertz, contact filter), i.e. a relative load ``ε = ΔFz / P0``;
2. scales the friction bound ``Fm, Fs ∝ Fz`` of eq. 13 of Dong & Cao (2022): ``g → g (1 + ε)``.
   Linearised about ``Vr = Vb`` (``docs/model.md`` §4; ``d = Vb g′/g``, ``a = σ Vb/g``), the
   bristle obeys ``δż = −d δẋ − a δz + Vb ε`` and the force ``δFτ = σ0 δz + σ1 δż − σ2 δẋ``;
3. drives the wheel's lateral mode ``m ẍ + cs ẋ + ks x = Fτ`` (eq. 7). With ``s = iω``,
   ``T(s) = (σ0 + σ1 s)/(s + a)`` and ``Z(s) = m s² + cs s + ks``:

       X = T Vb ε / D(s),   D(s) = Z(s) + (T d + σ2) s
       δFτ = T Vb ε · Z(s)/D(s)                                                  (1)

   ``Z/D`` is the lateral amplification: 1 with the lateral motion frozen (X = 0), and
   ``cs/(cs + c_f)`` at resonance, c_f the friction's (negative) damping; it diverges at the
   Hopf point;
4. wears the tread, per revolution at that angle (eq. 2): ``δw = κ δFτ`` with ``κ = Kw/(ρ b)``
   (force law), or ``κ (δFτ − Fτ0 δẋ/Vb)`` (work law, ``Fτ |Vr|/Vb``).

Marched as ``dr_m/dn = −W_m`` (n revolutions), the order's loop gain is ``G_m = δw_m / r_m``
[1/rev]: it grows where ``Re G_m < 0`` (the wear lands in antiphase with the profile).
This is the quantity the closed loop measures with its probe windows (``G = (W′ − W)/δ``,
``fleetwear.growth.march.loop_gain``); the two agree on the stable side
(``tests/test_loop_gain.py``). Where steady sliding is unstable (past the Hopf point) the wheel
sits on a limit cycle and this linearisation does not describe it.

References
----------
.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
.. [2] Hempelmann, K.; Knothe, K. An extended linear model for the prediction of short pitch
   corrugation. Wear 191, 161-169, 1996 (the loop gain per wavelength).
.. [3] Canudas de Wit, C. et al. IEEE Trans. Autom. Control 40(3), 419-425, 1995 (LuGre).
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
