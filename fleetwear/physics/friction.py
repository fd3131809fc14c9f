"""LuGre friction at the wheel-rail contact (Dong & Cao 2022, eq. 13).

Standard LuGre form after Canudas de Wit et al. (1995), as restated in
``docs/model.md``. All functions are vectorised over NumPy broadcasting.

References
----------
.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
.. [2] Canudas de Wit, C. et al. A new model for control of systems with friction.
   IEEE Trans. Autom. Control 40(3), 419-425, 1995.
"""
import numpy as np


def friction_limits(load_n, mu_static, mu_sliding, load_factor):
    """Maximum static and sliding friction forces, ``Fm = μm Fz sinψ``, ``Fs = μs Fz sinψ``.

    Definitions under eq. 13 of [1]_.

    Parameters
    ----------
    load_n : numeric
        Vertical wheel load Fz [N].
    mu_static, mu_sliding : numeric
        Maximum static μm and sliding μs friction coefficients [-].
    load_factor : numeric
        The factor sinψ that scales Fz into the lateral friction limits [-].

    Returns
    -------
    (static_force_n, sliding_force_n) : tuple of numeric
        Fm and Fs [N].
    """
    base = np.asarray(load_n, dtype=float) * load_factor
    return mu_static * base, mu_sliding * base


def stribeck_curve(creep_speed_m_s, static_force_n, sliding_force_n,
                   stribeck_speed_m_s, exponent):
    """Steady-state friction ``g(Vr) = Fs + (Fm − Fs) exp(−|Vr/Vs|^φ)`` (eq. 13 of [1]_).

    Parameters
    ----------
    creep_speed_m_s : numeric
        Creep (slip) speed Vr [m/s].
    static_force_n, sliding_force_n : numeric
        Fm and Fs [N].
    stribeck_speed_m_s : numeric
        Stribeck speed Vs [m/s].
    exponent : numeric
        Stribeck exponent φ [-].

    Returns
    -------
    numeric
        g(Vr) [N].
    """
    u = np.abs(np.asarray(creep_speed_m_s, dtype=float) / stribeck_speed_m_s)
    return sliding_force_n + (static_force_n - sliding_force_n) * np.exp(-u ** exponent)


def stribeck_slope(creep_speed_m_s, static_force_n, sliding_force_n,
                   stribeck_speed_m_s, exponent):
    """Derivative ``g′(Vr)`` of :func:`stribeck_curve` for Vr > 0 [N·s/m].

    ``g′ = −(Fm − Fs) φ u^(φ−1) exp(−u^φ) / Vs`` with ``u = Vr/Vs`` (from eq. 13 of [1]_).
    """
    v = np.asarray(creep_speed_m_s, dtype=float)
    u = np.abs(v / stribeck_speed_m_s)
    return (-(static_force_n - sliding_force_n) * exponent * u ** (exponent - 1.0)
            * np.exp(-u ** exponent) / stribeck_speed_m_s * np.sign(v))


def bristle_rate(bristle_m, creep_speed_m_s, stribeck_force_n, bristle_stiffness_n_per_m):
    """LuGre bristle dynamics ``ż = Vr − σ |Vr| z / g(Vr)`` (eq. 13 of [1]_) [m/s].

    Parameters
    ----------
    bristle_m : numeric
        Bristle deflection z [m].
    creep_speed_m_s : numeric
        Creep speed Vr [m/s].
    stribeck_force_n : numeric
        g(Vr) [N].
    bristle_stiffness_n_per_m : numeric
        The stiffness σ in ż: σ0 (consistent LuGre, eq. 14 of [1]_) or σ3 (eq. 13 as printed).
    """
    v = np.asarray(creep_speed_m_s, dtype=float)
    return v - bristle_stiffness_n_per_m * np.abs(v) * bristle_m / stribeck_force_n


def friction_force(bristle_m, bristle_rate_m_s, creep_speed_m_s,
                   sigma0_n_per_m, sigma1_n_s_per_m, sigma2_n_s_per_m):
    """Creep force ``Fτ = σ0 z + σ1 ż + σ2 Vr`` (eq. 13 of [1]_) [N].

    Parameters
    ----------
    bristle_m : numeric
        z [m].
    bristle_rate_m_s : numeric
        ż [m/s].
    creep_speed_m_s : numeric
        Vr [m/s].
    sigma0_n_per_m, sigma1_n_s_per_m, sigma2_n_s_per_m : numeric
        Bristle stiffness σ0 [N/m], bristle damping σ1 [N·s/m], viscous damping σ2 [N·s/m].
    """
    return (sigma0_n_per_m * bristle_m + sigma1_n_s_per_m * bristle_rate_m_s
            + sigma2_n_s_per_m * np.asarray(creep_speed_m_s, dtype=float))
