"""Linear stability of steady sliding and its Hopf points (Dong & Cao 2022, eqs. 22-31).

:func:`steady_sliding` (eq. 23 of [1]_), :func:`jacobian` (the paper's eqs. 25-26 are not
dimensionally consistent), :func:`characteristic_coefficients` and :func:`hurwitz_determinant`
(eqs. 27-30), :func:`analyse`, :func:`hopf_points`. The linearisation, checked against finite
differences: ``docs/model.md`` §2-3.

.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
"""
from dataclasses import dataclass

import numpy as np

from . import friction
from .wheel import KMH, lateral_slip_speed


def _friction_at_steady_sliding(params, speed_m_s, load_n):
    p = params
    vb = lateral_slip_speed(speed_m_s, p.slip_ratio)
    fm, fs = friction.friction_limits(load_n, p.mu_static, p.mu_sliding, p.friction_load_factor)
    g = friction.stribeck_curve(vb, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    dg = friction.stribeck_slope(vb, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    return vb, g, dg


def steady_sliding(params, speed_m_s, load_n):
    """Equilibrium of eq. 22 (eq. 23 of [1]_, consistent form).

    ``z0 = g(Vb)/σ``, ``ẋ0 = 0``, ``x0 = Fτ0/ks`` with ``Fτ0 = σ0 z0 + σ2 Vb``.

    Parameters
    ----------
    params : WheelRailParameters
    speed_m_s : numeric  V [m/s]
    load_n : numeric  P0 [N]

    Returns
    -------
    ndarray (3, ...)  (x0 [m], 0 [m/s], z0 [m])
    """
    p = params
    vb, g, _ = _friction_at_steady_sliding(p, speed_m_s, load_n)
    z0 = g / p.bristle_stiffness_zdot_n_per_m
    f0 = p.sigma0_n_per_m * z0 + p.sigma2_n_s_per_m * vb
    x0 = f0 / p.modal_stiffness_n_per_m
    return np.stack(np.broadcast_arrays(x0, np.zeros_like(x0), z0))


def jacobian(params, speed_m_s, load_n, damping_ratio):
    """Jacobian of eq. 22 at steady sliding, in (x, ẋ, z) (replaces eqs. 24-26 of [1]_).

    Returns
    -------
    ndarray (..., 3, 3)
        Entries in SI units: row 1 [1/s, -, m⁻¹...] as derived in ``docs/model.md``.
    """
    p = params
    vb, g, dg = _friction_at_steady_sliding(p, speed_m_s, load_n)
    d = vb * dg / g
    a = p.bristle_stiffness_zdot_n_per_m * vb / g
    m = p.modal_mass_kg
    cs = p.modal_damping_n_s_per_m(damping_ratio)
    d, a, cs = np.broadcast_arrays(d, a, cs)
    J = np.zeros(d.shape + (3, 3))
    J[..., 0, 1] = 1.0
    J[..., 1, 0] = -p.modal_stiffness_n_per_m / m
    J[..., 1, 1] = -(cs + p.sigma1_n_s_per_m * d + p.sigma2_n_s_per_m) / m
    J[..., 1, 2] = (p.sigma0_n_per_m - p.sigma1_n_s_per_m * a) / m
    J[..., 2, 1] = -d
    J[..., 2, 2] = -a
    return J


def characteristic_coefficients(J):
    """Coefficients of ``λ³ + a1 λ² + a2 λ + a3 = 0`` (eqs. 27-28 of [1]_, from the correct J).

    ``a1 = −tr J``, ``a2`` = sum of principal 2×2 minors, ``a3 = −det J``.
    Units: a1 [1/s], a2 [1/s²], a3 [1/s³].
    """
    J = np.asarray(J)
    a1 = -np.trace(J, axis1=-2, axis2=-1)
    a2 = (J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
          + J[..., 0, 0] * J[..., 2, 2] - J[..., 0, 2] * J[..., 2, 0]
          + J[..., 1, 1] * J[..., 2, 2] - J[..., 1, 2] * J[..., 2, 1])
    a3 = -np.linalg.det(J)
    return a1, a2, a3


def hurwitz_determinant(a1, a2, a3):
    """Routh-Hurwitz determinant (eq. 29-30 of [1]_): ``D = det[[a1,1,0],[a3,a2,a1],[0,0,a3]]``.

    ``D = a3 (a1 a2 − a3)`` [1/s⁶]. All roots have negative real parts iff a1 > 0, a3 > 0 and
    a1 a2 − a3 > 0; a Hopf bifurcation crosses ``a1 a2 − a3 = 0`` (eq. 30).
    """
    return a3 * (a1 * a2 - a3)


@dataclass(frozen=True)
class StabilityResult:
    """Linear stability of steady sliding at one operating point.

    Attributes
    ----------
    eigenvalues : ndarray (3,) complex [1/s]
    growth_rate_per_s : float  real part of the oscillatory (critical) pair [1/s]
    frequency_hz : float  its imaginary part / 2π [Hz]
    stable : bool  all real parts < 0
    coefficients : tuple  (a1, a2, a3) of eq. 28
    hurwitz : float  a1 a2 − a3 [1/s³]
    """

    eigenvalues: np.ndarray
    growth_rate_per_s: float
    frequency_hz: float
    stable: bool
    coefficients: tuple
    hurwitz: float


def critical_pair(eigenvalues):
    """The oscillatory eigenvalue with the largest imaginary part, per row of (..., 3)."""
    ev = np.asarray(eigenvalues)
    idx = np.argmax(ev.imag, axis=-1)
    return np.take_along_axis(ev, idx[..., None], axis=-1)[..., 0]


def growth_rate(params, speed_m_s, load_n, damping_ratio):
    """Real part [1/s] and frequency [Hz] of the critical pair; vectorised."""
    lam = critical_pair(np.linalg.eigvals(jacobian(params, speed_m_s, load_n, damping_ratio)))
    return lam.real, lam.imag / (2 * np.pi)


def analyse(params, speed_m_s, load_n=None, damping_ratio=None) -> StabilityResult:
    """Eigenvalues, Routh-Hurwitz coefficients and verdict at one operating point."""
    p = params
    load_n = p.wheel_load_n_default if load_n is None else load_n
    damping_ratio = p.damping_ratio_default if damping_ratio is None else damping_ratio
    J = jacobian(p, speed_m_s, load_n, damping_ratio)
    ev = np.linalg.eigvals(J)
    ev = ev[np.argsort(-ev.imag)]
    lam = critical_pair(ev)
    a1, a2, a3 = characteristic_coefficients(J)
    return StabilityResult(ev, float(lam.real), float(lam.imag / (2 * np.pi)),
                           bool(np.all(ev.real < 0)), (float(a1), float(a2), float(a3)),
                           float(a1 * a2 - a3))


VARIABLES = ("beta", "load", "damping")
#: display unit of each variable and its SI scale (value in SI = value in the unit × scale)
UNITS = {"beta": ("β", 1.0), "load": ("kN", 1e3), "damping": ("ξ", 1.0)}
_DEFAULT_RANGES = {"beta": (0.02, 3.0), "load": (1e3, 300e3), "damping": (0.0, 0.5)}


def _growth_along(params, vary, values, beta, load_n, damping_ratio):
    v = np.asarray(values, dtype=float)
    speed = params.speed_kmh_from_beta(beta) * KMH
    if vary == "beta":
        return growth_rate(params, params.speed_kmh_from_beta(v) * KMH, load_n, damping_ratio)[0]
    if vary == "load":
        return growth_rate(params, speed, v, damping_ratio)[0]
    if vary == "damping":
        return growth_rate(params, speed, load_n, v)[0]
    raise ValueError(f"vary must be one of {VARIABLES}")


def hopf_points(params, vary, beta=1.6, load_n=None, damping_ratio=None,
                value_range=None, samples=600):
    """Hopf points: roots of the critical pair's real part along one parameter.

    The parameter is sampled on ``samples`` points over ``value_range``; each sign change is
    refined by Brent's method to machine precision.

    Parameters
    ----------
    params : WheelRailParameters
    vary : {"beta", "load", "damping"}
    beta : float  fixed speed ratio when not varied [-]
    load_n : float  fixed P0 when not varied [N] (preset default if None)
    damping_ratio : float  fixed ξ when not varied [-] (preset default if None)
    value_range : (lo, hi)  in β [-], P0 [N] or ξ [-]

    Returns
    -------
    list of dict  ``{"value": float, "direction": "destabilising"|"stabilising"}``
        ``destabilising`` if the growth rate turns positive as the value increases.
    """
    load_n = params.wheel_load_n_default if load_n is None else load_n
    damping_ratio = params.damping_ratio_default if damping_ratio is None else damping_ratio
    lo, hi = value_range or _DEFAULT_RANGES[vary]
    grid = np.linspace(lo, hi, samples)
    rate = _growth_along(params, vary, grid, beta, load_n, damping_ratio)
    from scipy.optimize import brentq      # here: scipy.optimize costs 0.3 s to import
    out = []
    for i in np.nonzero(np.sign(rate[:-1]) * np.sign(rate[1:]) < 0)[0]:
        fun = lambda s: float(_growth_along(params, vary, np.array([s]), beta, load_n, damping_ratio)[0])
        root = brentq(fun, grid[i], grid[i + 1], xtol=1e-12, rtol=1e-12)
        out.append({"value": float(root),
                    "direction": "destabilising" if rate[i + 1] > rate[i] else "stabilising"})
    return out


def critical_curve(params, vary, betas, load_n=None, damping_ratio=None, value_range=None):
    """Critical curve of Fig. 4 of [1]_: the P0 (or ξ) at Hopf for each β.

    Returns an array of shape (len(betas),) with the first Hopf point along ``vary``
    ("load" [N] or "damping" [-]) for each β, NaN where none lies in ``value_range``.
    """
    out = np.full(len(betas), np.nan)
    for i, b in enumerate(betas):
        pts = hopf_points(params, vary, beta=b, load_n=load_n, damping_ratio=damping_ratio,
                          value_range=value_range, samples=200)
        if pts:
            out[i] = pts[0]["value"]
    return out
