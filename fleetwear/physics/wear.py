"""Wear-work model of the tread round the wheel (Dong & Cao 2022, eqs. 1-3).

:func:`wear_depth_per_pass` ("force" law, eq. 2 of [1]_), :func:`work_wear_depth_per_pass` ("work",
eq. 1), :func:`apply_wear` (eq. 3); the two laws and Kw: ``docs/wear.md`` §1 and §6.

.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
.. [2] Hou et al., Railway Sciences 2022: mean radial tread wear of about 0.05-0.06 mm per
   10,000 km on Chinese high-speed lines (the target of :func:`calibrate_wear_coefficient`).
"""
import numpy as np


def wear_depth_per_pass(creep_force_n, wear_coefficient_kg_per_n_m, density_kg_per_m3, band_width_m):
    """Radial wear depth of one pass through the contact, ``Δr = Kw |Fτ| / (ρ b)`` (eq. 2 of [1]_) [m].

    Parameters
    ----------
    creep_force_n : numeric
        Creep force Fτ at that angle [N]; its magnitude wears the tread.
    wear_coefficient_kg_per_n_m : numeric
        Kw [kg/(N·m)] (eq. 2 of [1]_ folds the sliding distance per pass into Kw).
    density_kg_per_m3 : numeric
        ρ, wheel steel [kg/m³].
    band_width_m : numeric
        b, mean width of the wear band [m].
    """
    return wear_coefficient_kg_per_n_m * np.abs(creep_force_n) / (density_kg_per_m3 * band_width_m)


def work_wear_depth_per_pass(creep_force_n, creep_speed_m_s, slip_speed_m_s, wear_coefficient_kg_per_n_m,
                             density_kg_per_m3, band_width_m):
    """Radial wear depth of one pass by frictional work, ``Δr = Kw |Fτ| (|Vr|/Vb) / (ρ b)`` [m].

    Eq. 1 of [1]_ (wear mass ∝ wear work, wear power ``Pw = τ s``) integrated over one pass,
    normalised by the steady creep speed so that Kw is that of eq. 2.

    Parameters
    ----------
    creep_force_n : numeric  Fτ [N]
    creep_speed_m_s : numeric  Vr = V sin ψ − ẋ [m/s] (eq. 6 of [1]_)
    slip_speed_m_s : numeric  Vb = V sin ψ, the steady creep speed [m/s]
    wear_coefficient_kg_per_n_m, density_kg_per_m3, band_width_m : numeric  Kw [kg/(N·m)], ρ [kg/m³], b [m]
    """
    return (wear_depth_per_pass(creep_force_n, wear_coefficient_kg_per_n_m, density_kg_per_m3, band_width_m)
            * np.abs(creep_speed_m_s) / slip_speed_m_s)


def apply_wear(radius_m, depth_m):
    """``R(θ) = R(θ − 2π) − Δr(θ)`` (eq. 3 of [1]_) [m]; a negative depth is clipped to zero,
    so wear never adds material."""
    return np.asarray(radius_m) - np.maximum(depth_m, 0.0)


def revolutions_per_km(diameter_m):
    """Wheel revolutions per km of running, ``1000 / (π D)`` [1/km]."""
    return 1000.0 / (np.pi * np.asarray(diameter_m))


def calibrate_wear_coefficient(mean_creep_force_n, diameter_m, density_kg_per_m3, band_width_m,
                               mean_wear_m_per_10000km=0.055e-3):
    """Kw [kg/(N·m)] that gives ``mean_wear_m_per_10000km`` of mean radial wear (ref. [2]_).

    From eq. 2: mean wear per revolution ``Kw <|Fτ|> / (ρ b)`` times revolutions per 10,000 km.
    """
    revs = 1e4 * revolutions_per_km(diameter_m)
    return mean_wear_m_per_10000km / revs * density_kg_per_m3 * band_width_m / mean_creep_force_n
