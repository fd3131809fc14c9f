"""Wear-work model of the tread round the wheel (Dong & Cao 2022, eqs. 1-3).

The wheel keeps a circumferential radius profile r(θ) on K equally spaced angles in the
wheel-fixed frame. Each pass of angle θ through the contact removes
``Δr(θ) = Kw |Fτ(θ)| / (ρ b)`` (eq. 2), so ``R(θ) = R(θ − 2π) − Δr(θ)`` (eq. 3).

References
----------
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


def apply_wear(radius_m, depth_m):
    """``R(θ) = R(θ − 2π) − Δr(θ)`` (eq. 3 of [1]_) [m]; a negative depth is clipped to zero,
    so wear never adds material."""
    return np.asarray(radius_m) - np.maximum(depth_m, 0.0)


def contact_load(load_n, contact_stiffness_n_per_m, radius_deviation_m):
    """Vertical load with profile feedback, ``Fz = P0 + k_c δr(θ_contact)`` [N].

    A high spot (δr > 0) presses harder on the rail. ``k_c = 0`` switches the feedback off.
    This term is fleetwear's, not the paper's (``docs/wear.md``); it is added to eq. 15's
    ``P0 kd sin(nd Ω t)``.
    """
    return load_n + contact_stiffness_n_per_m * np.asarray(radius_deviation_m)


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
