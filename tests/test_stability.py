"""Linear stability (eqs. 22-31, corrected linearisation) and the paper's Hopf targets."""
import numpy as np
import pytest

from fleetwear.physics import stability, wheel
from fleetwear.physics.wheel import KMH


@pytest.mark.parametrize("speed_kmh", [36.0, 180.0, 288.0, 330.0])
@pytest.mark.parametrize("preset", ["literal", "calibrated"])
def test_jacobian_matches_finite_differences(request, preset, speed_kmh):
    p = request.getfixturevalue(preset)
    v = speed_kmh * KMH
    y0 = stability.steady_sliding(p, v, 80e3)
    J = stability.jacobian(p, v, 80e3, 0.05)
    scales = np.array([abs(y0[0]), v * p.slip_ratio, abs(y0[2])])
    fd = np.zeros((3, 3))
    for j in range(3):
        h = np.zeros(3)
        h[j] = 1e-5 * scales[j]
        fp = wheel.lateral_dynamics_rhs(0.0, y0 + h, p, v, 80e3, 0.05)
        fm = wheel.lateral_dynamics_rhs(0.0, y0 - h, p, v, 80e3, 0.05)
        fd[:, j] = (fp - fm) / (2 * h[j])
    # compare each column scaled by the state scale (units differ by row and column)
    for i in range(3):
        row_scale = np.max(np.abs(J[i] * scales))
        np.testing.assert_allclose(J[i] * scales, fd[i] * scales, rtol=1e-6, atol=1e-6 * row_scale)


def test_routh_hurwitz_consistent_with_eigenvalues(calibrated):
    betas = np.linspace(0.05, 2.5, 60)
    v = calibrated.speed_kmh_from_beta(betas) * KMH
    J = stability.jacobian(calibrated, v, 80e3, calibrated.damping_ratio_default)
    a1, a2, a3 = stability.characteristic_coefficients(J)
    ev = np.linalg.eigvals(J)
    for k in range(len(betas)):
        np.testing.assert_allclose(np.poly(ev[k])[1:], [a1[k], a2[k], a3[k]], rtol=1e-8)
    stable = np.all(ev.real < 0, axis=1)
    hurwitz = (a1 > 0) & (a3 > 0) & (a1 * a2 - a3 > 0)
    assert np.array_equal(stable, hurwitz)
    assert stable.any() and (~stable).any()
    D = stability.hurwitz_determinant(a1, a2, a3)
    np.testing.assert_allclose(D, a3 * (a1 * a2 - a3))


def test_calibrated_hopf_points_match_paper(calibrated):
    beta = [p["value"] for p in stability.hopf_points(calibrated, "beta", load_n=80e3)]
    assert len(beta) == 2
    assert beta[0] == pytest.approx(0.20, abs=0.02)  # Fig. 5
    assert beta[1] == pytest.approx(1.80, abs=0.03)  # Fig. 5
    load = stability.hopf_points(calibrated, "load", beta=1.6)
    assert len(load) == 1 and load[0]["value"] / 1e3 == pytest.approx(67.0, abs=1.0)  # Fig. 7
    assert load[0]["direction"] == "destabilising"  # instability grows with P0
    xi = stability.hopf_points(calibrated, "damping", beta=1.6, load_n=80e3)
    assert len(xi) == 1 and xi[0]["value"] == pytest.approx(0.090, abs=0.005)  # Fig. 9
    assert xi[0]["direction"] == "stabilising"


def test_calibrated_critical_frequency_band(calibrated):
    v = np.linspace(250, 310, 13) * KMH
    _, f = stability.growth_rate(calibrated, v, 80e3, calibrated.damping_ratio_default)
    assert np.all((f >= 578.0) & (f <= 591.0))


def test_literal_preset_has_no_hopf_window(literal):
    # docs/model.md: with the printed numbers the equilibrium is stable for every β in 0.1-2.0
    v = literal.speed_kmh_from_beta(np.linspace(0.1, 2.0, 200)) * KMH
    for xi in (0.005, 0.02, 0.05):
        rate, _ = stability.growth_rate(literal, v, 80e3, xi)
        assert np.all(rate < 0)
    assert stability.hopf_points(literal, "beta", value_range=(0.1, 2.0)) == []


def _window_width(p, load_n, xi):
    pts = [q["value"] for q in stability.hopf_points(p, "beta", load_n=load_n, damping_ratio=xi)]
    assert len(pts) == 2
    return pts[1] - pts[0]


def test_instability_zone_widens_with_load_and_shrinks_with_damping(calibrated):
    # Fig. 4a,b
    widths_p = [_window_width(calibrated, p0, calibrated.damping_ratio_default) for p0 in (70e3, 80e3, 90e3, 110e3)]
    assert np.all(np.diff(widths_p) > 0)
    widths_xi = [_window_width(calibrated, 80e3, xi) for xi in (0.03, 0.05, 0.0765, 0.085)]
    assert np.all(np.diff(widths_xi) < 0)


def test_critical_curves_fig4(calibrated):
    betas = np.array([0.5, 1.0, 1.6])
    p0c = stability.critical_curve(calibrated, "load", betas, value_range=(1e3, 300e3))
    assert p0c[2] / 1e3 == pytest.approx(67.0, abs=1.0)
    xic = stability.critical_curve(calibrated, "damping", betas, load_n=80e3, value_range=(0.0, 0.5))
    assert xic[2] == pytest.approx(0.09, abs=0.005)
    assert np.all(np.isfinite(p0c)) and np.all(np.isfinite(xic))


def test_steady_sliding_eq23(calibrated):
    v = 80.0
    x0, v0, z0 = stability.steady_sliding(calibrated, v, 80e3)
    from fleetwear.physics import friction
    fm, fs = friction.friction_limits(80e3, calibrated.mu_static, calibrated.mu_sliding, calibrated.friction_load_factor)
    g = friction.stribeck_curve(v * calibrated.slip_ratio, fm, fs, calibrated.stribeck_speed_m_s, calibrated.stribeck_exponent)
    assert z0 == pytest.approx(g / calibrated.sigma0_n_per_m)
    assert x0 == pytest.approx(g / calibrated.modal_stiffness_n_per_m)
    assert v0 == 0.0
