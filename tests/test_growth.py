"""The closed wear-dynamics loop (issue 10): the march, its invariance to every numerical
choice that must not matter, its convergence, the lock and the growth-rate map."""
import json

import numpy as np
import pytest

from fleetwear.analysis import growth_study
from fleetwear.growth.models import growth_model
from fleetwear.growth.march import closed_loop_update, probe_coefficients
from fleetwear.growth.numerics import GrowthNumerics
from fleetwear.growth.simulation import WheelSimulation
from fleetwear.growth.window import from_coefficients, order_coefficients, rotate
from fleetwear.growth.window_length import DURATION_GRID_BASE_S, hann_leakage, window_durations_s
from fleetwear.analysis.polygon_growth import evolve
from fleetwear.cli.main import main
from fleetwear.physics import wheel

# -- the march's pieces --------------------------------------------------------------------


def test_order_coefficients_round_trip_and_exact_rotation():
    rng = np.random.default_rng(3)
    k = 512
    th = 2 * np.pi * (np.arange(k) + 0.5) / k
    c = np.zeros((2, k // 2 + 1), dtype=complex)
    c[:, 1:100] = rng.normal(size=(2, 99)) + 1j * rng.normal(size=(2, 99))
    v = from_coefficients(c, k)
    np.testing.assert_allclose(order_coefficients(v), c, atol=1e-12)
    # order 7 at amplitude |c7|, phase arg c7: v(θ) ∋ |c7| cos(7θ + arg c7)
    one = np.zeros_like(c[:1])
    one[0, 7] = 2.0 * np.exp(0.4j)
    np.testing.assert_allclose(from_coefficients(one, k)[0], 2.0 * np.cos(7 * th + 0.4), atol=1e-12)
    # rotate gives the coefficients of v(θ + a)
    a = 1.0
    shifted = from_coefficients(rotate(c, a), k)
    m = np.arange(c.shape[-1])
    direct = (c[0, None, :] * np.exp(1j * m[None, :] * (th[:, None] + a))).real.sum(axis=1) - 0.0
    direct += c[0, 0].real - (c[0, 0] * 1).real     # order 0 enters once (it is C_0, not Re C_0 e^0 twice)
    np.testing.assert_allclose(shifted[0], direct, atol=1e-12)


def test_closed_loop_update_is_exact_for_a_linear_loop():
    # dr/dn = −G r − S has r(n) = (r0 + S/G) e^(−G n) − S/G, for growth, decay and G → 0
    g = np.array([[-2e-6 + 5e-7j, 3e-5 - 1e-6j, 1e-16 + 0j]])
    s = np.array([[1e-13 + 2e-13j, -3e-13 + 0j, 5e-14 - 1e-14j]])
    r0 = np.array([[1e-7 + 0j, 2e-7 - 1e-7j, 1e-8 + 3e-8j]])
    n = np.array([4e5])
    exact = (r0 + s / g) * np.exp(-g * n[:, None]) - s / g
    exact[0, 2] = r0[0, 2] - s[0, 2] * n[0]               # G = 0: the rest just adds up
    np.testing.assert_allclose(closed_loop_update(r0, g, s, n), exact, rtol=1e-9)
    # and it is stable where the loop decays, for any step
    with np.errstate(all="ignore"):                       # (the growing orders overflow: not used)
        big = closed_loop_update(r0, g, s, np.array([1e9]))
    assert np.abs(big[0, 1]) == pytest.approx(abs(s[0, 1] / g[0, 1]), rel=1e-9)


def test_probe_turns_with_the_profile():
    numerics = GrowthNumerics()
    r = np.array([[1e-7 * np.exp(0.3j), 5e-6 * np.exp(-1.1j)]])
    a = 1.0
    turned = r * np.exp(1j * np.arange(1, 3) * a)
    np.testing.assert_allclose(probe_coefficients(turned, numerics),
                               probe_coefficients(r, numerics) * np.exp(1j * np.arange(1, 3) * a), rtol=1e-12)
    assert abs(probe_coefficients(r, numerics)[0, 1]) == pytest.approx(0.1 * 5e-6)   # probe_fraction of |r|
    assert abs(probe_coefficients(r, numerics)[0, 0]) == pytest.approx(0.02e-6)      # probe_m


def test_hann_leakage_is_the_tapered_mean_of_a_drifting_line():
    u = (np.arange(20000) + 0.5) / 20000
    w = np.sin(np.pi * u) ** 2
    for x in (0.0, 0.5, 1.0, 1.8, 2.0, 3.3, 7.25):
        direct = abs(np.sum(w * np.exp(2j * np.pi * x * u)) / w.sum())
        assert hann_leakage(x) == pytest.approx(direct, abs=1e-6)
    assert hann_leakage(2.0) < 1e-12 and hann_leakage(1.8) > 0.04


def test_window_lengths_follow_the_drift():
    n = GrowthNumerics(revolutions=20)
    v, d = 288 / 3.6, 0.92
    f2 = wheel.rotation_frequency(v, d)
    lines = np.array([20.7 * f2, 20.954 * f2, 21.0 * f2, np.nan, np.nan])
    locked = np.array([False, False, True, False, False])
    unstable = np.array([True, True, True, True, False])
    t = window_durations_s(np.full(5, v), np.full(5, d), lines, locked, unstable, n) * f2   # in revolutions
    step = n.duration_ratio                  # the grid's ratio
    for i in (0, 2, 4):                      # the first length of the shared grid from 20 turns on
        assert 20 <= t[i] < 20 * step
    assert 40 < t[1] <= 160 * step and hann_leakage(0.046 * t[1]) <= n.beat_leakage   # δ = −0.046: ≈ 2 beats
    assert 160 <= t[3] < 160 * step                                                    # cold: the longest window
    # the grid is shared: another speed and diameter choose from the same lengths
    t2 = window_durations_s(np.array([250 / 3.6]), np.array([0.83]), np.array([np.nan]), np.array([True]),
                            np.array([True]), n)
    grid = DURATION_GRID_BASE_S * n.duration_ratio ** np.arange(60)
    assert np.min(np.abs(grid - t2[0])) < 1e-12 and np.min(np.abs(grid - t[0] / f2)) < 1e-12


# -- invariance and convergence (issue 10: after 100,000 km at 288/920 and 300/875) ---------

CASES = dict(speed_kmh=np.array([288.0, 300.0]), diameter_m=np.array([0.92, 0.875]),
             distance_km=100_000, wheel_ids=[0, 0])


def _wheels(h, sel):
    """The wheels ``sel`` of a GrowthHistory."""
    import dataclasses

    from fleetwear.growth.profiles import WheelProfiles
    per_step = ("order_amplitude_m", "diameter_m", "self_excited", "frequency_hz", "locked", "windows")
    return dataclasses.replace(h, **{k: getattr(h, k)[:, sel] for k in per_step}, extra={},
                               profiles=WheelProfiles(h.profiles.diameter_m[sel], h.profiles.deviation_m[sel]))


@pytest.fixture(scope="module")
def both_origins(calibrated):
    """CASES from the angle origin (wheels 0 and 1: the defaults) and from growth_study's
    "angle origin + 1 rad" (wheels 2 and 3), in one batch: 4 wheels take the time of 2 (the
    kernel's lanes), and a wheel's run depends on its batch only by round-off (4e-10 of the
    polygon here, far inside every tolerance below)."""
    numerics, extra = growth_study.VARIANTS["angle origin + 1 rad"]
    assert numerics == {} and set(extra) == {"origin_rad"}
    twice = dict(CASES, speed_kmh=np.tile(CASES["speed_kmh"], 2), diameter_m=np.tile(CASES["diameter_m"], 2),
                 wheel_ids=CASES["wheel_ids"] * 2)
    return evolve(calibrated, **twice, origin_rad=np.repeat([0.0, extra["origin_rad"]], 2))


@pytest.fixture(scope="module")
def base_run(both_origins):
    return _wheels(both_origins, slice(0, 2))


def _dominant(h):
    order, amp = h.dominant((10, 40))
    return order, amp


def _variant(calibrated, name):
    """The simulation and the keywords of one of growth_study's variants."""
    numerics, extra = growth_study.VARIANTS[name]
    return WheelSimulation(calibrated, numerics=GrowthNumerics(**numerics)), extra


@pytest.mark.parametrize("name", ["spin-up 0.2 s + half a 580 Hz period", "spin-up 0.3 s", "kick 1e-8 m"])
def test_growth_does_not_depend_on_the_start_of_a_window(calibrated, base_run, name):
    order, amp = _dominant(base_run)
    simulation, extra = _variant(calibrated, name)
    o2, a2 = _dominant(evolve(simulation, **CASES, **extra))
    assert list(o2) == list(order) == [20, 19]
    np.testing.assert_allclose(a2, amp, rtol=0.05)
    assert np.all(amp > 3e-6)                       # a polygon, not noise


def test_angle_origin_turns_the_profile_exactly(both_origins, base_run):
    shifted = _wheels(both_origins, slice(2, 4))       # "angle origin + 1 rad"
    back = from_coefficients(rotate(order_coefficients(shifted.profiles.deviation_m), 1.0), 512)
    ref = base_run.profiles.deviation_m
    # exact up to round-off, which the march's discrete choices (window lengths, probes) carry
    # on to 2e-9 and 4e-7 of the polygon here (docs/wear.md §5)
    assert np.abs(back - ref).max() < 1e-5 * np.abs(ref).max()


@pytest.mark.parametrize("name", ["step 5,000 km", "shortest window 40 revolutions",
                                  "tolerances halved, probe doubled"])
def test_growth_converges_in_step_window_and_tolerances(calibrated, base_run, name):
    order, amp = _dominant(base_run)
    simulation, extra = _variant(calibrated, name)
    o2, a2 = _dominant(evolve(simulation, **CASES, **extra))
    assert list(o2) == list(order)
    for i in range(order.size):           # both rows still grow at 100,000 km: within 5 %
        by_step = base_run.order_amplitude_m[:, i, order[i]]
        verdict = growth_study.converged(by_step, a2[i])
        assert verdict["kind"] == "growing" and verdict["converged"], verdict


def test_the_convergence_criterion_is_per_row_kind():
    """Decision (c) of issue 30: a growing row within 5 %, a decaying one within 1 dB or 5 % of its
    peak. 198/920 (docs/wear.md §5) peaks near 1.9 µm at 50,000 km and decays to 1.66 µm; its
    variants at 1.75-1.86 µm are 5-12 % off, but within 1 dB."""
    decaying = [1.01, 1.45, 1.70, 1.86, 1.91, 1.88, 1.82, 1.76, 1.70, 1.66]
    assert growth_study.row_kind(decaying) == "decaying"
    assert all(growth_study.converged(decaying, v)["converged"] for v in (1.80, 1.86, 1.76, 1.78, 1.75, 1.69))
    assert not growth_study.converged(decaying, 1.40)["converged"]          # 1.5 dB and 14 % of the peak
    growing = [1.0, 2.0, 3.0, 4.0, 4.9, 5.2]
    assert growth_study.row_kind(growing) == "growing"
    assert growth_study.converged(growing, 5.4)["converged"] and not growth_study.converged(growing, 5.6)["converged"]


def test_half_way_between_orders_no_polygon_grows(calibrated):
    """310 km/h on 920 mm: f1/f2 = 19.49, the worst case for both neighbours. The old window
    estimator grew order 39 (2N + 1) there at the rate of a locked line. In the closed loop no
    order grows beyond 2 µm in 50,000 km (5-8 µm near whole ratios, test_wear.py); the largest
    in 10-40 is N, N + 1, or 2N + 1, on which the limit cycle's second harmonic nearly sits
    (docs/wear.md: the issue's "N or N + 1" holds for 19 and 20 but not against 39)."""
    h = evolve(calibrated, 310.0, diameter_m=0.92, distance_km=50_000)
    order, amp = _dominant(h)
    assert order[0] in (19, 20, 39) and amp[0] < 2e-6
    assert h.order_amplitude_m[-1, 0, 1:].max() < 2e-6


def test_wear_law_is_a_preset_choice(calibrated):
    work = calibrated.replace(wear_law="work")
    h_f = evolve(calibrated, 300.0, diameter_m=0.875, distance_km=10_000)
    h_w = evolve(work, 300.0, diameter_m=0.875, distance_km=10_000)
    # the same Kw: the mean wear differs by the correlation of |Fτ| and |Vr| in the limit cycle
    # (6 % less here, docs/wear.md), the pattern by more
    assert h_w.extra["mean_wear_m"][0, 0] == pytest.approx(h_f.extra["mean_wear_m"][0, 0], rel=0.1)
    assert not np.allclose(h_w.order_amplitude_m[-1], h_f.order_amplitude_m[-1], rtol=0.05)


# -- the lock --------------------------------------------------------------------------------

def test_lock_threshold_follows_adler(calibrated):
    """Order 20 on 920 mm, detuned by Δf = f1 − 20 f2: the smallest amplitude that locks the
    line onto 20 f2 against Adler's estimate F/(2 m ω A) (docs/wear.md)."""
    from fleetwear.analysis.growth_map import lock_threshold_um
    thresholds, adler, detuning = lock_threshold_um(calibrated, order=20, detuning_hz=np.array([1.0, 2.5, 6.0]),
                                          amplitudes_um=np.geomspace(0.02, 5.0, 13))
    np.testing.assert_allclose(detuning, [1.0, 2.5, 6.0], atol=0.5)           # aimed at
    assert np.all(np.isfinite(thresholds)) and np.all(np.diff(thresholds) > 0)   # more detuning, more amplitude
    np.testing.assert_array_less(adler / 3, thresholds)
    np.testing.assert_array_less(thresholds, adler * 3)


# -- the growth-rate map -------------------------------------------------------------------

def test_growth_map_grows_the_order_below_the_line(calibrated, tmp_path, capsys):
    out, png = tmp_path / "gm.parquet", tmp_path / "gm.png"
    rc = main(["growth-map", "--speeds-kmh", "260,300", "--diameters-mm", "920", "--orders", "30",
               "--out", str(out), "--plot", str(png), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and out.is_file() and png.stat().st_size > 10_000
    import pandas as pd
    df = pd.read_parquet(out)
    assert len(df) == 2 * 30 and set(df.columns) >= {"growth_per_10000km", "locked", "line_over_f2"}
    for row in d["fastest"]:
        ratio = row["line_hz"] / wheel.rotation_frequency(row["speed_kmh"] / 3.6, row["diameter_mm"] / 1e3)
        assert row["fastest_order"] == int(np.floor(ratio)) and row["growth_per_10000km"] > 0.3


def test_work_law_grows_the_order_above_the_line(tmp_path, capsys):
    """--wear-law swaps the preset's law; the work law's loop gain has the other sign near f1
    (docs/wear.md §6: floor(f1/f2) + 1 grows fastest)."""
    out = tmp_path / "gm.parquet"
    rc = main(["growth-map", "--speeds-kmh", "300", "--diameters-mm", "920", "--orders", "30",
               "--wear-law", "work", "--out", str(out), "--plot", str(tmp_path / "gm.png"), "--json"])
    row = json.loads(capsys.readouterr().out)["fastest"][0]
    ratio = row["line_hz"] / wheel.rotation_frequency(300 / 3.6, 0.92)
    assert rc == 0 and row["fastest_order"] == int(np.floor(ratio)) + 1
    import pyarrow.parquet as pq
    assert b'wear_law = "work"' in pq.read_schema(out).metadata[b"fleetwear.config"]


# -- the commands that report a polygon agree ------------------------------------------------

def test_evolve_cli_json_and_simulate_agree(capsys):
    rc = main(["evolve", "--speed-kmh", "300", "--diameter-mm", "875", "--distance-km", "20000", "--json"])
    e = json.loads(capsys.readouterr().out)
    assert rc == 0 and e["growth_model"] == "closed-loop"
    assert {"growth_model", "dominant_order", "polygon_amplitude_um", "polygon_level_db", "history"} <= set(e)
    assert [h["distance_km"] for h in e["history"]] == [10000.0, 20000.0]
    assert set(e["history"][0]) >= {"distance_km", "dominant_order", "polygon_amplitude_um", "polygon_level_db", "locked"}
    assert e["dominant_order"] == 19 and e["history"][-1]["locked"]
    assert not e["uniform"] and "next to the line" in e["reason"]
    rc = main(["simulate", "--speed-kmh", "300", "--diameter-mm", "875", "--distance-km", "20000", "--json"])
    s = json.loads(capsys.readouterr().out)
    assert s["polygon_order"] == e["dominant_order"] and s["reason"] == e["reason"]
    assert s["polygon_amplitude_um"] == pytest.approx(e["polygon_amplitude_um"], rel=1e-12)


def test_coherent_bound_is_labelled_and_does_not_depend_on_the_origin(calibrated):
    a = evolve(WheelSimulation(calibrated, "coherent-bound"), 300.0, diameter_m=0.875, distance_km=20_000)
    b = evolve(WheelSimulation(calibrated, "coherent-bound", GrowthNumerics(spinup_s=0.2 + 0.5 / 580.0)), 300.0,
               diameter_m=0.875, distance_km=20_000, origin_rad=1.0)
    assert a.growth_model == "coherent-bound"
    np.testing.assert_allclose(a.dominant()[1], b.dominant()[1], rtol=0.01)
    # it bounds the closed loop from above
    c = evolve(calibrated, 300.0, diameter_m=0.875, distance_km=20_000)
    assert a.dominant()[1][0] > c.dominant()[1][0]


def test_unknown_growth_model_is_refused():
    from fleetwear.errors import UserInputError
    with pytest.raises(UserInputError, match="closed-loop, coherent-bound"):
        growth_model("phase-lock")


def test_a_growth_model_is_resolved_once_into_one_object_per_name():
    from fleetwear.cli.main import build_parser
    from fleetwear.growth.models import (DEFAULT_FLEET_GROWTH_MODEL, DEFAULT_GROWTH_MODEL, GROWTH_MODELS, ClosedLoop,
                                         CoherentBound, Reduced)
    assert list(GROWTH_MODELS) == ["closed-loop", "coherent-bound", "reduced", "trajectory-tables"]
    assert DEFAULT_GROWTH_MODEL == "closed-loop"                 # single wheels; a fleet's: the tables
    assert DEFAULT_FLEET_GROWTH_MODEL == "trajectory-tables"
    for name, model in GROWTH_MODELS.items():
        assert growth_model(name) is model and growth_model(model) is model and model.name == name
    assert ClosedLoop.closed_loop and not CoherentBound.closed_loop and not Reduced.closed_loop
    assert "prediction" in ClosedLoop.kind and "upper bound" in CoherentBound.kind
    # the CLI offers exactly the registered names
    evolve_cmd = build_parser()._subparsers._group_actions[0].choices["evolve"]
    choices = next(a.choices for a in evolve_cmd._actions if a.dest == "growth_model")
    assert list(choices) == list(GROWTH_MODELS)
