"""Vertical wheel-rail dynamics: how an out-of-round wheel modulates its own contact load.

:func:`load_transfer` gives ``ΔFz / r`` per order, eq. (1) = docs/model.md's (V1),
:func:`dynamic_load_profile` the load round the wheel. The load scales the friction bound of
eq. 13 of Dong & Cao (2022) [1]_, doi:10.3390/machines10080608; this path is fleetwear's, not
the paper's. Model, parameters and references [1]-[6]: ``docs/model.md`` §7.
"""
from __future__ import annotations

import numpy as np
from scipy.special import j1


def effective_modulus(youngs_modulus_pa, poisson_ratio):
    """Contact modulus of two equal elastic bodies, ``E* = E / (2 (1 − ν²))`` [Pa] ([2]_, eq. 4.22)."""
    return np.asarray(youngs_modulus_pa, dtype=float) / (2.0 * (1.0 - np.asarray(poisson_ratio) ** 2))


def equivalent_radius(wheel_radius_m, rail_head_radius_m):
    """Equivalent radius of a wheel (rolling radius R_w, flat across) on a rail head of crown
    radius R_r: ``R_e = sqrt(R_w R_r)`` [m] ([2]_, §4.3: the geometric mean of the principal
    relative radii, with the elliptic-integral correction of less than 1 % for R_w/R_r < 2)."""
    return np.sqrt(np.asarray(wheel_radius_m, dtype=float) * rail_head_radius_m)


def hertz_stiffness(load_n, wheel_radius_m, rail_head_radius_m, youngs_modulus_pa, poisson_ratio):
    """Linearised Hertz contact stiffness at the static load, ``k_H = dP/dδ`` [N/m].

    Hertz: ``δ = (9 P² / (16 R_e E*²))^(1/3)`` ([2]_, eq. 4.23), so ``P = (4/3) E* R_e^(1/2) δ^(3/2)``
    and ``k_H = (3/2) P^(1/3) ((4/3) E* R_e^(1/2))^(2/3)``.

    Parameters
    ----------
    load_n : numeric  static wheel load P0 [N]
    wheel_radius_m : numeric  rolling radius D/2 [m]
    rail_head_radius_m : numeric  crown radius of the rail head [m]
    youngs_modulus_pa, poisson_ratio : numeric  E [Pa] and ν [-] of wheel and rail steel
    """
    es = effective_modulus(youngs_modulus_pa, poisson_ratio)
    ch = 4.0 / 3.0 * es * np.sqrt(equivalent_radius(wheel_radius_m, rail_head_radius_m))
    return 1.5 * np.cbrt(np.asarray(load_n, dtype=float)) * ch ** (2.0 / 3.0)


def contact_half_length(load_n, wheel_radius_m, rail_head_radius_m, youngs_modulus_pa, poisson_ratio):
    """Semi-axis of the contact patch in the rolling direction [m].

    The radius of the equivalent circle ``c = (3 P R_e / (4 E*))^(1/3)`` ([2]_, eq. 4.22),
    stretched along the wheel's larger radius by the ellipticity ``a/b ≈ (R_w/R_r)^(2/3)``
    ([2]_, §4.3), so ``a = c (R_w/R_r)^(1/3)``.
    """
    es = effective_modulus(youngs_modulus_pa, poisson_ratio)
    re = equivalent_radius(wheel_radius_m, rail_head_radius_m)
    c = np.cbrt(3.0 * np.asarray(load_n, dtype=float) * re / (4.0 * es))
    return c * np.cbrt(np.asarray(wheel_radius_m, dtype=float) / rail_head_radius_m)


def contact_filter(order, diameter_m, half_length_m):
    """Contact filter of an order-m deviation, ``H_c = 2 J1(k a) / (k a)`` [-] ([3]_; [5]_ §5.4).

    The roughness averaged over the patch length under the semi-elliptic Hertz pressure
    ``√(1 − x²/a²)``; the wavenumber of order m is ``k = 2 m / D`` [1/m] (wavelength π D / m).
    """
    ka = 2.0 * np.asarray(order, dtype=float) / np.asarray(diameter_m, dtype=float) * half_length_m
    safe = np.where(ka > 1e-8, ka, 1.0)
    return np.where(ka > 1e-8, 2.0 * j1(safe) / safe, 1.0 - ka ** 2 / 8.0)


def wheel_receptance(frequency_rad_s, unsprung_mass_kg):
    """Vertical receptance of the wheel as its share of the unsprung mass, ``α_W = −1/(M ω²)``
    [m/N] ([5]_, §5.2; the primary suspension, a few Hz, is left out above ~20 Hz)."""
    w = np.asarray(frequency_rad_s, dtype=float)
    return -1.0 / (unsprung_mass_kg * w * w)


def rail_receptance(frequency_rad_s, bending_stiffness_n_m2, mass_kg_per_m, pad_stiffness_n_per_m,
                    pad_damping_n_s_per_m, support_spacing_m):
    """Point receptance of the rail, an infinite Euler beam on a damped continuous foundation
    (the pads, smeared over the support spacing, on a rigid slab) [m/N], complex.

    ``EI w'''' − m ω² w + s w = F δ(x)`` with ``s = (k_p + i ω c_p)/d`` gives
    ``α_R = 1 / (8 EI β³)``, ``β⁴ = (s − m ω²)/(4 EI)`` ([4]_, [6]_: ``w(0) = F β/(2 s)`` at ω = 0),
    β the fourth root with ``Re β > |Im β|`` (the wave decays away from the load). Above the
    pad resonance the rail is mass-like and radiates bending waves (``−135°`` for a free beam).

    Parameters
    ----------
    frequency_rad_s : numeric  ω [rad/s]
    bending_stiffness_n_m2 : float  EI of the rail [N·m²]
    mass_kg_per_m : float  rail mass per length [kg/m]
    pad_stiffness_n_per_m, pad_damping_n_s_per_m : float  one pad (fastener) k_p [N/m], c_p [N·s/m]
    support_spacing_m : float  support (fastener) spacing d [m]
    """
    w = np.asarray(frequency_rad_s, dtype=float)
    s = (pad_stiffness_n_per_m + 1j * w * pad_damping_n_s_per_m) / support_spacing_m
    beta = ((s - mass_kg_per_m * w * w) / (4.0 * bending_stiffness_n_m2)) ** 0.25  # principal root
    return 1.0 / (8.0 * bending_stiffness_n_m2 * beta ** 3)


def interaction_force(roughness_m, wheel_receptance_m_per_n, rail_receptance_m_per_n, contact_receptance_m_per_n):
    """Dynamic wheel-rail force of a roughness (or radius deviation) r rolled through the contact,
    ``P = r / (α_W + α_R + α_C)`` [N] (eq. 1 above; [3]_, [5]_ §5.2). Complex amplitudes at one
    frequency; r > 0 a high spot, P > 0 compression; receptances [m/N]."""
    return np.asarray(roughness_m) / (np.asarray(wheel_receptance_m_per_n) + rail_receptance_m_per_n
                                      + contact_receptance_m_per_n)


def load_transfer(params, order, speed_m_s, diameter_m, load_n):
    """Dynamic load per unit radius deviation of order m, ``ΔFz / r`` (eq. 1 above) [N/m], complex.

    Parameters
    ----------
    params : WheelRailParameters  (the vertical fields: unsprung mass, rail, pads, Hertz contact;
        ``params.contact_stiffness`` gives k_H)
    order : array_like  orders m >= 1 [-] (broadcast against the per-wheel arrays)
    speed_m_s, diameter_m, load_n : numeric  V [m/s], D [m], P0 [N] of each wheel
    """
    p = params
    m = np.asarray(order, dtype=float)
    d = np.asarray(diameter_m, dtype=float)
    omega = m * 2.0 * np.asarray(speed_m_s, dtype=float) / d   # m Ω
    kh = p.contact_stiffness(load_n, d)
    a = contact_half_length(load_n, 0.5 * d, p.rail_head_radius_m, p.youngs_modulus_pa, p.poisson_ratio)
    rail = rail_receptance(omega, p.rail_bending_stiffness_n_m2, p.rail_mass_kg_per_m,
                           p.pad_stiffness_n_per_m, p.pad_damping_n_s_per_m, p.support_spacing_m)
    return interaction_force(contact_filter(m, d, a), wheel_receptance(omega, p.unsprung_mass_kg), rail, 1.0 / kh)


def dynamic_load_profile(params, deviation_m, speed_m_s, diameter_m, load_n):
    """Dynamic normal load ΔFz(θ) [N] of each wheel, on the grid of its radius deviation.

    The steady response of eq. 1 to the periodic deviation at constant speed is periodic in
    the wheel angle too: every order m of ``deviation_m`` (n, K) [m] is multiplied by
    :func:`load_transfer` at ``m Ω``. The mean (order 0) carries no dynamic load.
    """
    dev = np.atleast_2d(np.asarray(deviation_m, dtype=float))
    spec = np.fft.rfft(dev, axis=-1)
    m = np.arange(1, spec.shape[-1])[None, :]
    col = (lambda v: np.broadcast_to(np.asarray(v, dtype=float), (dev.shape[0],))[:, None])
    spec[:, 0] = 0.0
    spec[:, 1:] *= load_transfer(params, m, col(speed_m_s), col(diameter_m), col(load_n))
    return np.fft.irfft(spec, n=dev.shape[-1], axis=-1)
