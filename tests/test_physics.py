"""NumPy reference physics: LuGre (eq. 13), eq. 14, eq. 15, modal parameters (eqs. 16-21)."""
import numpy as np
import pytest

from fleetwear.physics import friction, modal, wheel


def test_modal_stiffness_from_paper_mode():
    # Section 4.1: fn = 580.56 Hz, m = 383 kg; the paper prints 5.07e9, the formula gives 5.096e9.
    ks = modal.modal_stiffness(383.0, 580.56)
    assert ks == pytest.approx(5.096e9, rel=2e-4)
    assert abs(ks - 5.07e9) / 5.07e9 > 4e-3  # the printed value is not eq. 20's


def test_decouple_modes_two_mass_chain():
    # Two masses m joined to ground and each other by springs k: ω² = k/m and 3k/m,
    # modes (1, 1) and (1, −1); proportional damping C = αM + βK.
    m, k, alpha, beta = 2.0, 8.0e6, 3.0, 1e-5
    M = np.diag([m, m])
    K = np.array([[2 * k, -k], [-k, 2 * k]])
    C = alpha * M + beta * K
    res = modal.decouple_modes(M, C, K)
    np.testing.assert_allclose(res.natural_frequency_hz * 2 * np.pi, np.sqrt([k / m, 3 * k / m]), rtol=1e-12)
    np.testing.assert_allclose(res.modal_mass_kg, [2 * m, 2 * m], rtol=1e-12)
    np.testing.assert_allclose(res.modal_stiffness_n_per_m, [2 * k, 6 * k], rtol=1e-12)
    np.testing.assert_allclose(res.modal_damping_n_s_per_m,
                               [alpha * 2 * m + beta * 2 * k, alpha * 2 * m + beta * 6 * k], rtol=1e-12)
    # eq. 20: K/M = ω², C/M = 2ζω
    w = res.natural_frequency_hz * 2 * np.pi
    np.testing.assert_allclose(res.modal_damping_n_s_per_m / res.modal_mass_kg, 2 * res.damping_ratio * w)
    np.testing.assert_allclose(res.participation_factor, [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.abs(res.mode_shapes), 1.0, rtol=1e-12)


def test_modal_damping_matches_definition():
    ks = modal.modal_stiffness(383.0, 580.56)
    assert modal.modal_damping(383.0, 580.56, 0.05) == pytest.approx(2 * 0.05 * np.sqrt(ks * 383.0), rel=1e-12)


def test_stribeck_curve_limits_and_slope():
    fm, fs = friction.friction_limits(80e3, 0.9, 0.7, 0.3)
    assert (fm, fs) == pytest.approx((0.9 * 24e3, 0.7 * 24e3))
    assert friction.stribeck_curve(0.0, fm, fs, 0.2, 0.9) == pytest.approx(fm)
    assert friction.stribeck_curve(1e3, fm, fs, 0.2, 0.9) == pytest.approx(fs)
    v = np.linspace(0.01, 1.0, 50)
    h = 1e-7
    fd = (friction.stribeck_curve(v + h, fm, fs, 0.2, 0.9) - friction.stribeck_curve(v - h, fm, fs, 0.2, 0.9)) / (2 * h)
    np.testing.assert_allclose(friction.stribeck_slope(v, fm, fs, 0.2, 0.9), fd, rtol=1e-6)
    assert np.all(friction.stribeck_slope(v, fm, fs, 0.2, 0.9) < 0)  # the Stribeck "negative slope"


def test_lugre_steady_state_force_is_g():
    # At ż = 0 the LuGre force is g(Vr) + σ2 Vr: the consistency that needs σ0 in ż.
    fm, fs = friction.friction_limits(80e3, 0.9, 0.7, 0.05)
    vr = np.array([1e-4, 1e-3, 0.5])
    g = friction.stribeck_curve(vr, fm, fs, 1e-3, 0.9)
    sigma0 = 3e10
    z = g / sigma0
    zdot = friction.bristle_rate(z, vr, g, sigma0)
    np.testing.assert_allclose(zdot, 0.0, atol=1e-18)
    np.testing.assert_allclose(friction.friction_force(z, zdot, vr, sigma0, 1e6, 10.0), g + 10.0 * vr, rtol=1e-12)


def test_vertical_load_eq15():
    omega = wheel.wheel_angular_speed(80.0, 0.92)
    assert omega == pytest.approx(2 * 80 / 0.92)
    t = np.linspace(0, 2 * np.pi / omega, 9)
    fz = wheel.vertical_load(t, 80e3, 0.25, 3, omega)
    assert fz.max() == pytest.approx(100e3, rel=1e-3) and fz.min() == pytest.approx(60e3, rel=1e-3)
    assert np.mean(wheel.vertical_load(np.linspace(0, 1, 100001), 80e3, 0.25, 3, omega)) == pytest.approx(80e3, rel=1e-3)


def test_rhs_equilibrium_and_shape(calibrated):
    from fleetwear.physics.stability import steady_sliding
    v = np.array([50.0, 80.0, 90.0])
    y0 = steady_sliding(calibrated, v, 80e3)
    f = wheel.lateral_dynamics_rhs(0.0, y0, calibrated, v, 80e3, 0.05)
    assert f.shape == (3, 3)
    np.testing.assert_allclose(f, 0.0, atol=1e-9)


def test_polygon_order_table1():
    # Table 1: 300 km/h, 580 Hz: 915 -> 20, 875 -> 19, 830 -> 18
    n = wheel.polygon_order(580.0, 300 / 3.6, np.array([0.915, 0.875, 0.830]))
    np.testing.assert_array_equal(np.round(n), [20, 19, 18])
