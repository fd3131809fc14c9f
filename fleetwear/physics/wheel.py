"""Lateral dynamics of one wheel on the rail (Dong & Cao 2022, eqs. 4-7, 14, 15).

State vector ``y = (x, ẋ, z)``: lateral displacement x [m], its rate ẋ [m/s] and the
LuGre bristle deflection z [m]. All functions broadcast over wheels.

References
----------
.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
"""
import numpy as np

from . import friction

KMH = 1.0 / 3.6  # [m/s per km/h]

DIAMETER_RANGE_MM = (600.0, 1300.0)
"""Plausible wheel diameters [mm]: every diameter a user gives (fleet config, field file, CLI)
is checked against it, which catches metres or inches."""


def lateral_slip_speed(speed_m_s, slip_ratio):
    """``Vb = V sin ψ`` (Section 3.1 of [1]_) [m/s]; ``slip_ratio`` is sin ψ [-]."""
    return np.asarray(speed_m_s, dtype=float) * slip_ratio


def creep_speed(speed_m_s, slip_ratio, lateral_velocity_m_s):
    """``Vr = V sin ψ − ẋ`` (eq. 6 of [1]_) [m/s]."""
    return lateral_slip_speed(speed_m_s, slip_ratio) - lateral_velocity_m_s


def wheel_angular_speed(speed_m_s, diameter_m):
    """``Ω = 2 V / D`` [rad/s] (rolling without slip)."""
    return 2.0 * np.asarray(speed_m_s, dtype=float) / diameter_m


def rotation_frequency(speed_m_s, diameter_m):
    """``f2 = V / (π D)`` (eq. 4 of [1]_) [Hz]."""
    return np.asarray(speed_m_s, dtype=float) / (np.pi * diameter_m)


def polygon_order(vibration_frequency_hz, speed_m_s, diameter_m):
    """``N = f1 / f2`` (eqs. 4-5 of [1]_), unrounded [-]."""
    return vibration_frequency_hz / rotation_frequency(speed_m_s, diameter_m)


def vertical_load(time_s, load_n, dynamic_load_coefficient, dynamic_load_ratio, angular_speed_rad_s):
    """``Fz = P0 (1 + kd sin(nd Ω t))`` (eq. 15 of [1]_) [N].

    Parameters
    ----------
    time_s : numeric  t [s]
    load_n : numeric  static wheel load P0 [N]
    dynamic_load_coefficient : numeric  kd [-]
    dynamic_load_ratio : numeric  nd, cycles per wheel revolution [-]
    angular_speed_rad_s : numeric  Ω [rad/s]
    """
    return load_n * (1.0 + dynamic_load_coefficient
                     * np.sin(dynamic_load_ratio * angular_speed_rad_s * time_s))


def lateral_dynamics_rhs(time_s, state, params, speed_m_s, load_n, damping_ratio,
                         dynamic_load_coefficient=0.0, dynamic_load_ratio=1.0,
                         diameter_m=None):
    """Right-hand side of the wheel's lateral equations (eq. 14 of [1]_, with eq. 13 in full).

    ``m ẍ + cs ẋ + ks x = Fτ``, ``Fτ = σ0 z + σ1 ż + σ2 Vr``,
    ``ż = Vr − σ |Vr| z / g(Vr)``, ``Vr = V sin ψ − ẋ``, ``Fz`` from eq. 15.

    Parameters
    ----------
    time_s : float  t [s]
    state : array_like (3, ...)  (x [m], ẋ [m/s], z [m])
    params : WheelRailParameters
    speed_m_s : numeric  train speed V [m/s]
    load_n : numeric  P0 [N]
    damping_ratio : numeric  ξ [-]
    dynamic_load_coefficient, dynamic_load_ratio : numeric  kd, nd of eq. 15 [-]
    diameter_m : numeric, optional  D [m] (for Ω in eq. 15); the preset's default if None

    Returns
    -------
    ndarray (3, ...)  (ẋ [m/s], ẍ [m/s²], ż [m/s])
    """
    x, v, z = np.asarray(state, dtype=float)
    p = params
    d = p.diameter_m_default if diameter_m is None else diameter_m
    fz = vertical_load(time_s, load_n, dynamic_load_coefficient, dynamic_load_ratio,
                       wheel_angular_speed(speed_m_s, d))
    fm, fs = friction.friction_limits(fz, p.mu_static, p.mu_sliding, p.friction_load_factor)
    vr = creep_speed(speed_m_s, p.slip_ratio, v)
    g = friction.stribeck_curve(vr, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    zdot = friction.bristle_rate(z, vr, g, p.bristle_stiffness_zdot_n_per_m)
    f = friction.friction_force(z, zdot, vr, p.sigma0_n_per_m, p.sigma1_n_s_per_m, p.sigma2_n_s_per_m)
    ks = p.modal_stiffness_n_per_m
    cs = p.modal_damping_n_s_per_m(damping_ratio)
    a = (f - cs * v - ks * x) / p.modal_mass_kg
    return np.stack(np.broadcast_arrays(v, a, zdot))


def creep_force(state, params, speed_m_s, load_n):
    """Creep force Fτ [N] of a state ``(x, ẋ, z)`` at load Fz = ``load_n`` (eq. 13 of [1]_)."""
    x, v, z = np.asarray(state, dtype=float)
    p = params
    fm, fs = friction.friction_limits(load_n, p.mu_static, p.mu_sliding, p.friction_load_factor)
    vr = creep_speed(speed_m_s, p.slip_ratio, v)
    g = friction.stribeck_curve(vr, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    zdot = friction.bristle_rate(z, vr, g, p.bristle_stiffness_zdot_n_per_m)
    return friction.friction_force(z, zdot, vr, p.sigma0_n_per_m, p.sigma1_n_s_per_m, p.sigma2_n_s_per_m)
