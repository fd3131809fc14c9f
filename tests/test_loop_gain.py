"""The linear growth rate of every order (fleetwear.physics.loop_gain) against a finite-difference
linearisation of the model's own equations, and against the closed loop's probe windows."""
import json

import numpy as np
import pytest

from fleetwear.analysis import linear_check
from fleetwear.analysis.growth_map import growth_map, growth_maps
from fleetwear.cli.main import main
from fleetwear.physics import loop_gain, stability, vertical, wheel

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


def _state_space(p, speed_m_s, load_n, damping_ratio, h_load=1e-7):
    """A, B, C, D of the lateral equations (wheel.lateral_dynamics_rhs, wheel.creep_force) about
    steady sliding by central differences; the input is the relative load ε (Fz = P0 (1 + ε))."""
    y0 = stability.steady_sliding(p, speed_m_s, load_n)
    steps = np.array([1e-13, 1e-9, 1e-7 * abs(y0[2])])       # x [m], ẋ [m/s] (Vb ~ 1 mm/s), z [m]

    def rhs(y, eps):
        return wheel.lateral_dynamics_rhs(0.0, y, p, speed_m_s, load_n * (1 + eps), damping_ratio)

    def force(y, eps):
        return float(wheel.creep_force(y, p, speed_m_s, load_n * (1 + eps)))

    A, C = np.zeros((3, 3)), np.zeros(3)
    for j in range(3):
        dy = np.zeros(3)
        dy[j] = steps[j]
        A[:, j] = (rhs(y0 + dy, 0.0) - rhs(y0 - dy, 0.0)) / (2 * dy[j])
        C[j] = (force(y0 + dy, 0.0) - force(y0 - dy, 0.0)) / (2 * dy[j])
    B = (rhs(y0, h_load) - rhs(y0, -h_load)) / (2 * h_load)
    D = (force(y0, h_load) - force(y0, -h_load)) / (2 * h_load)
    return A, B, C, D


@pytest.mark.parametrize("speed_kmh, damping", [(300.0, 0.12), (340.0, 0.0765), (250.0, 0.15)])
def test_load_response_equals_the_linearised_equations(calibrated, speed_kmh, damping):
    """Eq. 1 of loop_gain against C (sI − A)⁻¹ B + D of the RHS differenced numerically."""
    p = calibrated
    v = speed_kmh / 3.6
    A, B, C, D = _state_space(p, v, 80e3, damping)
    omega = 2 * np.pi * np.array([50.0, 400.0, 560.0, 585.0, 620.0, 900.0])
    resp = loop_gain.load_response(p, omega, v, 80e3, damping)
    for w, f, vel in zip(omega, resp.creep_force_n, resp.lateral_velocity_m_s):
        x = np.linalg.solve(1j * w * np.eye(3) - A, B)
        np.testing.assert_allclose(C @ x + D, f, rtol=2e-5)
        np.testing.assert_allclose(x[1], vel, rtol=2e-5)


def test_quasi_static_limit_and_frozen_path(calibrated):
    """At ω → 0 the creep force follows the friction bound, δFτ = g ε (Fm, Fs ∝ Fz); with the
    lateral motion frozen the amplification is 1 and the lateral part zero."""
    p = calibrated
    lin = loop_gain.linearise_sliding(p, 300 / 3.6, 80e3)
    resp = loop_gain.load_response(p, 1e-3, 300 / 3.6, 80e3, 0.12)
    assert resp.creep_force_n.real == pytest.approx(lin.stribeck_force_n, rel=1e-6)
    assert abs(resp.creep_force_n.imag) < 1e-6 * lin.stribeck_force_n
    g = loop_gain.wear_loop_gain(p, np.arange(1, 41), 300 / 3.6, 0.875, 80e3, 0.12)
    np.testing.assert_allclose(g.gain, g.vertical + g.lateral, rtol=1e-12)
    kappa = p.wear_coefficient_kg_per_n_m / (p.wear_density_kg_per_m3 * p.wear_band_width_m)
    h = vertical.load_transfer(p, np.arange(1, 41), 300 / 3.6, 0.875, 80e3)
    bristle = (p.sigma0_n_per_m + p.sigma1_n_s_per_m * 1j * np.arange(1, 41) * 2 * (300 / 3.6) / 0.875)
    expect = kappa * h / 80e3 * bristle / (1j * np.arange(1, 41) * 2 * (300 / 3.6) / 0.875
                                           + lin.relaxation_rate_per_s) * lin.slip_speed_m_s
    np.testing.assert_allclose(g.vertical, expect, rtol=1e-12)


def test_linear_method_agrees_with_the_closed_loop_on_stable_cells(calibrated):
    """Two derivations of one quantity: within 10 % or 0.2 per 10,000 km and of the same sign,
    on every order of two stable cells (the full grid: the slow test below)."""
    df = linear_check.compare(calibrated, **linear_check.QUICK_GRID, n_orders=40)
    assert df.groupby(["speed_kmh", "diameter_mm"]).ngroups == 3
    assert df["within"].all() and df["same_sign"].all(), df[~(df["within"] & df["same_sign"])]
    assert (df["linear"].abs() > 0.2).sum() >= 20          # the check has growing and decaying orders in it
    assert (df["linear"] > 0.2).any() and (df["linear"] < -0.2).any()


def test_linear_method_agrees_with_the_closed_loop_past_the_hopf_point(calibrated):
    """About the limit cycle (harmonic balance + Floquet) the two agree on every order that is not
    paired (a conjugate coupling), and the balance's f1 is the simulated line."""
    df = linear_check.compare(calibrated, [300.0], [875.0], [80e3], [calibrated.damping_ratio_default], n_orders=40)
    assert df["self_excited"].all()
    assert df["line_hz"].iloc[0] == pytest.approx(df["closed_loop_line_hz"].iloc[0], abs=0.05)
    free = df[~df["paired"]]
    assert len(free) >= 30 and free["within"].all() and free["same_sign"].all(), free[~free["within"]]
    order19 = df[df["order"] == 19].iloc[0]                  # f1/f2 = 19.14: the order below grows fast
    assert order19["linear"] > 2.0 and not order19["paired"]


@pytest.mark.slow
@pytest.mark.parametrize("grid", ["stable", "self-excited"])
def test_linear_method_agrees_with_the_closed_loop_on_the_full_grid(calibrated, grid):
    """5 speeds x 3 diameters x 3 loads x 3 damping ratios, every stable cell (docs/wear.md §10), and
    90 self-excited cells, every order not paired."""
    spec = linear_check.CHECK_GRID if grid == "stable" else linear_check.SELF_EXCITED_GRID
    df = linear_check.compare(calibrated, **spec, n_orders=40)
    s = linear_check.summary(df, int(np.prod([len(v) for v in spec.values()])))
    assert s["cells_compared"] >= (100 if grid == "stable" else 60)
    free = df[~df["paired"]]
    assert free["within"].all() and free["same_sign"].all(), free[~(free["within"] & free["same_sign"])]


def test_more_damping_and_less_load_slow_the_growth_on_the_stable_side(calibrated):
    """The what-if directions of the growth rate (docs/wear.md §10): past the Hopf point every
    order's linear growth rate falls as ξ rises and as P0 falls (Dong & Cao 2024)."""
    p = calibrated
    orders = np.arange(10, 41)
    for v, d in ((330.0, 0.92), (300.0, 0.875), (250.0, 0.90)):
        xi = np.linspace(0.12, 0.2, 9)[:, None]
        rate = loop_gain.growth_per_10000km(loop_gain.wear_loop_gain(p, orders, v / 3.6, d, 80e3, xi).gain, d)
        assert np.all(stability.growth_rate(p, v / 3.6, 80e3, xi[:, 0])[0] < 0)
        assert np.all(np.diff(rate.max(axis=1)) < 0)
        loads = np.linspace(60e3, 80e3, 5)[:, None]
        rate = loop_gain.growth_per_10000km(loop_gain.wear_loop_gain(p, orders, v / 3.6, d, loads, 0.15).gain, d)
        assert np.all(np.diff(rate.max(axis=1)) > 0)


def test_growth_map_linear_method_cli_and_axes(calibrated, tmp_path, capsys):
    """`growth-map --method linear` with load and damping axes writes the closed loop's columns
    (and the parts); past the Hopf point the rates come from the limit cycle, with its line, its
    amplitude and Adler's lock range."""
    out = tmp_path / "lin.parquet"
    rc = main(["growth-map", "--method", "linear", "--speeds-kmh", "250,300,340", "--diameters-mm", "920,830",
               "--loads-kn", "60,80", "--damping-ratios", "0.0765,0.15", "--orders", "40",
               "--out", str(out), "--plot", str(tmp_path / "lin.png"), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["method"] == "linear" and len(d["fastest"]) == 3 * 2 * 2 * 2
    import pandas as pd
    df = pd.read_parquet(out)
    assert len(df) == 3 * 2 * 2 * 2 * 40 and set(df["method"]) == {"linear"}
    assert set(df["load_kn"]) == {60.0, 80.0} and set(df["damping_ratio"]) == {0.0765, 0.15}
    se = df["self_excited"].to_numpy()
    assert se.any() and (~se).any() and df["growth_per_10000km"].notna().all()
    np.testing.assert_allclose(df["vertical_growth_per_10000km"] + df["lateral_growth_per_10000km"],
                               df["growth_per_10000km"], rtol=1e-9, atol=1e-12)
    assert df.loc[se, "line_hz"].between(570, 590).all() and df.loc[~se, "line_hz"].isna().all()
    assert df.loc[se, "limit_cycle_um"].between(0.05, 1.0).all() and (df.loc[~se, "limit_cycle_um"] == 0).all()
    assert (df.loc[se, "lock_hz_per_um"] > 0).all() and df.loc[~se, "lock_hz_per_um"].isna().all()
    for row in d["fastest"]:
        assert row["fastest_order"] is not None
    from fleetwear.analysis.growth_map import GrowthMap
    from fleetwear.io.analysis import read_growth_map
    frame, probe = read_growth_map(out)
    one = GrowthMap.from_frame(frame, probe, load_kn=60.0, damping_ratio=0.15)
    ref = growth_map(calibrated, [250.0, 300.0, 340.0], [830.0, 920.0], n_orders=40, load_n=60e3,   # read back: sorted
                     damping_ratio=0.15, method="linear")
    np.testing.assert_allclose(one.growth_per_10000km, ref.growth_per_10000km, rtol=1e-12)
    assert main(["growth-map", "--method", "linear", "--damping-ratios", "1.5", "--out", str(out)]) == 2
    assert "--damping-ratios" in capsys.readouterr().err


def test_growth_maps_keep_the_axes_in_the_order_given(calibrated):
    maps = growth_maps(calibrated, [340.0, 300.0], [830.0, 920.0], [80e3, 60e3], [0.15, 0.12], method="linear",
                       n_orders=30)
    assert [(m.load_kn, m.damping_ratio) for m in maps] == [(80.0, 0.15), (80.0, 0.12), (60.0, 0.15), (60.0, 0.12)]
    one = growth_map(calibrated, [300.0], [920.0], n_orders=30, load_n=60e3, damping_ratio=0.12, method="linear")
    np.testing.assert_allclose(maps[3].growth_per_10000km[1, 1], one.growth_per_10000km[0, 0], rtol=1e-12)


# -- the limit cycle, its Floquet response and Adler's reduction -------------------------------

def test_harmonic_balance_limit_cycle_converges_and_matches_the_simulated_line(calibrated):
    """f1 and the amplitude settle as harmonics and points double; f1 sits in the paper's band
    (~580 Hz) with an amplitude near the creep-reversal displacement Vb/ω (docs/wear.md §10)."""
    from fleetwear.physics import limit_cycle
    p = calibrated
    v = 300 / 3.6
    a = limit_cycle.limit_cycle(p, v, 80e3, p.damping_ratio_default)
    b = limit_cycle.limit_cycle(p, v, 80e3, p.damping_ratio_default, harmonics=24, points=4096)
    assert a.residual < 1e-8 and b.residual < 1e-8
    assert a.frequency_hz == pytest.approx(b.frequency_hz, abs=0.05) and 575 < a.frequency_hz < 585
    assert a.amplitude_m == pytest.approx(b.amplitude_m, rel=1e-3)
    vb = v * p.slip_ratio
    assert 0.5 < a.amplitude_m / (vb / (2 * np.pi * a.frequency_hz)) < 1.5
    assert limit_cycle.limit_cycle(p, 340 / 3.6, 80e3, 0.15) is None       # steady sliding stable there


def test_floquet_response_of_a_vanishing_cycle_is_the_steady_sliding_transfer(calibrated):
    """Eq. 1 of physics.limit_cycle on a zero-amplitude 'cycle' (steady sliding, any period) is
    the frequency response of physics.loop_gain: the two formulations are one."""
    from fleetwear.physics import limit_cycle
    p = calibrated
    v, xi = 330 / 3.6, 0.12
    y0 = stability.steady_sliding(p, v, 80e3)
    omega = 2 * np.pi * 575.0
    X = np.array([y0[0], 0.0], dtype=complex)
    t, x, vel, z, vr, force, g = limit_cycle._cycle_state(p, X, omega, v, 80e3, 512)
    cycle = limit_cycle.LimitCycle(omega / 2 / np.pi, X, 0.0, t, x, vel, z, vr, force, g, 0.0)
    w = 2 * np.pi * np.array([300.0, 560.0, 590.0])
    resp = limit_cycle.wheel_fixed_response(p, cycle, w, xi, v, 80e3)
    np.testing.assert_allclose(resp, loop_gain.load_response(p, w, v, 80e3, xi).creep_force_n, rtol=1e-6)


def test_adler_lock_threshold_follows_the_closed_loop(calibrated):
    """The lock range from the cycle's phase sensitivity against the order-20 thresholds the
    closed loop measured (docs/wear.md §4 table, 920 mm; on a 25-point geometric grid, so within
    one grid step of 1.33x)."""
    from fleetwear.physics import limit_cycle
    p = calibrated
    measured = {1.0: 0.178, 2.0: 0.316, 4.0: 0.750, 8.0: 1.33}
    for det, th in measured.items():
        v = np.pi * 0.92 * (580.0 - det) / 20
        for _ in range(3):                       # aim the speed: f1 moves with it
            cyc = limit_cycle.limit_cycle(p, v, 80e3, p.damping_ratio_default)
            v = np.pi * 0.92 * (cyc.frequency_hz - det) / 20
        cyc = limit_cycle.limit_cycle(p, v, 80e3, p.damping_ratio_default)
        red = limit_cycle.phase_reduction(p, cyc, p.damping_ratio_default, v, 80e3)
        threshold = det / limit_cycle.lock_range_hz_per_um(p, red, 20, v, 0.92, 80e3)
        assert th / 1.4 < threshold < th * 1.4
        # locked: the wear per revolution is the cycle's own line, ~1e-12 m (docs/wear.md §7's bound)
        locked = limit_cycle.locked_gain(p, red, 20, v, 0.92, 80e3, det, np.array([0.5, 2.0]) * threshold * 1e-6)
        assert np.isnan(locked[0]) and np.isfinite(locked[1])
        assert 0.8e-12 < abs(locked[1]) * 2 * threshold * 1e-6 < 1.3e-12
