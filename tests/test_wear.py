"""Wear model (issue 4): per-pass wear, conservation, bin-visit averaging, phase-aligned
revolutions, convergence in the window and the mileage step, the Table 1 field check and the
simulate polygon outputs."""
import json

import numpy as np
import pytest

from fleetwear.analysis.polygon_growth import WheelProfiles, apply_window_wear, evolve
from fleetwear.cli.main import main
from fleetwear.physics import polygon, wear

FIELD = "data/field/dong_cao_2022_table1.csv"


def test_wear_coefficient_gives_field_mean_wear(calibrated):
    # Kw is set for 0.055 mm per 10,000 km at 300 km/h, 920 mm, 80 kN (docs/wear.md)
    h = evolve(calibrated, np.array([300.0]), diameter_m=0.92, distance_km=10_000, step_km=10_000,
               revolutions=10)
    assert h.extra["mean_wear_m"][0][0] == pytest.approx(0.055e-3, rel=0.05)


def test_wear_never_adds_material_and_diameter_only_shrinks(calibrated):
    h = evolve(calibrated, np.array([288.0, 300.0]), diameter_m=np.array([0.92, 0.915]),
               distance_km=20_000, step_km=5_000, revolutions=10, contact_stiffness_n_per_m=1.2e9)
    assert np.all(np.diff(h.diameter_m, axis=0) < 0)
    # r(θ) non-increasing at every θ in one more step
    prof = WheelProfiles.round(np.array([0.92]))
    before = prof.radius_m.copy()
    apply_window_wear(calibrated, prof, _window(calibrated), 5_000)
    assert np.all(prof.radius_m <= before)
    assert prof.diameter_m[0] < 0.92


def _window(params):
    from fleetwear.analysis.polygon_growth import wear_window
    from fleetwear.engine.batch import WheelBatch
    from fleetwear.engine.taichi_engine import TaichiEngine
    batch = WheelBatch.from_values(params, speed_kmh=np.array([288.0]))
    return wear_window(TaichiEngine(params), params, batch, WheelProfiles.round(batch.diameter_m), 6)


def test_uniform_force_gives_round_wheel(literal):
    # The literal preset is stable: constant creep force, so the wear must be uniform to
    # round-off whatever the speed (the bin-visit averaging removes the sampling pattern).
    h = evolve(literal, np.array([36.0, 250.0, 300.0]), diameter_m=0.92, distance_km=10_000,
               step_km=10_000, revolutions=6)
    assert np.all(h.order_amplitude_m[-1, :, 1:].max(axis=1) < 1e-12)


NOISE_FLOOR_M = 0.1e-6  # -23 dB re 1 µm after 50,000 km, >= 40 dB below the polygons (docs/wear.md)


def test_outside_window_no_polygon_inside_dominant_orders(calibrated):
    # Fig. 10: uniform wear at 27 and 342 km/h (no order in 10-40 above the noise floor);
    # 24, 21, 20 at 252, 288, 308 km/h, at least 40 dB above it
    h = evolve(calibrated, np.array([27.0, 342.0, 252.0, 288.0, 308.0]), diameter_m=0.92,
               distance_km=50_000, step_km=50_000, revolutions=20)
    order, amp = h.dominant((10, 40))
    assert amp[0] < NOISE_FLOOR_M and amp[1] < NOISE_FLOOR_M
    assert list(order[2:]) == [24, 21, 20] and np.all(amp[2:] > 100 * NOISE_FLOOR_M)


def _dominant_after_50000km(params, step_km, aligned=None, revolutions=8):
    h = evolve(params, np.array([288.0, 300.0, 300.0]), diameter_m=np.array([0.92, 0.915, 0.83]),
               distance_km=50_000, step_km=step_km, revolutions=revolutions, aligned_revolutions=aligned)
    return h.dominant((10, 40))


def test_polygon_converges_in_window_and_step(calibrated):
    # issue 4: doubling the window R, or the revolutions aligned, or halving the mileage step
    # changes the dominant amplitude after 50,000 km by at most 5 % (the phase-aligned
    # revolutions remove the window's sinc factor)
    order, amp = _dominant_after_50000km(calibrated, 10_000)
    runs = [_dominant_after_50000km(calibrated, 10_000, revolutions=16),
            _dominant_after_50000km(calibrated, 10_000, aligned=4),
            _dominant_after_50000km(calibrated, 5_000)]
    assert list(order) == [21, 20, 18]
    for order_x, amp_x in runs:
        assert list(order_x) == list(order)
        np.testing.assert_allclose(amp_x, amp, rtol=0.05)


def test_phase_aligned_force_recovers_a_drifting_line():
    # a synthetic line at f1 = 20.3 f2: every revolution's order-20 coefficient has the same
    # magnitude; the plain mean over R revolutions keeps |sin(πδR)/(R sin πδ)| of it, the
    # aligned estimate all of it, for any R
    from fleetwear.engine.revolutions import phase_aligned_mean
    kb, steps_per_rev = 64, 640
    weight = kb / steps_per_rev
    for revs in (4, 10):
        theta = (np.arange(revs * steps_per_rev) + 0.5) * 2 * np.pi / steps_per_rev
        force = 1000.0 + 50.0 * np.cos(20.3 * theta)
        slot = np.minimum((theta // (2 * np.pi)).astype(int), revs)
        k = (np.mod(theta, 2 * np.pi) * kb / (2 * np.pi)).astype(int)
        sums = np.zeros((1, revs + 1, kb))
        counts = np.zeros((1, revs + 1, kb))
        np.add.at(sums[0], (slot, k), force * weight)
        np.add.at(counts[0], (slot, k), 1)
        plain = sums.sum(1) / (counts.sum(1) * weight)
        aligned = phase_aligned_mean(sums, counts, np.array([float(revs)]), theta.size, plain)
        order20 = [np.abs(np.fft.rfft(x))[20] for x in (aligned[0], plain[0], sums[0, 0] / (counts[0, 0] * weight))]
        # (within 2 %: the line's negative-frequency half leaks into order 20 with the opposite drift)
        assert order20[0] == pytest.approx(order20[2], rel=0.02)
        dirichlet = abs(np.sin(np.pi * 0.3 * revs) / (revs * np.sin(np.pi * 0.3)))
        assert order20[1] == pytest.approx(order20[2] * dirichlet, rel=0.05, abs=1e-6 * order20[2])
        assert np.mean(aligned) == pytest.approx(np.mean(plain), rel=1e-12)


def test_kernel_revolution_slots_match_numpy(calibrated):
    # the Taichi kernel's per-revolution bins (through their aligned mean) equal the NumPy twin's
    from fleetwear.engine.batch import EngineState, WheelBatch
    from fleetwear.engine.numpy_reference import NumpyEngine
    from fleetwear.engine.taichi_engine import TaichiEngine
    batch = WheelBatch.from_values(calibrated, speed_kmh=np.array([288.0, 300.0, 250.0]),
                                   diameter_m=np.array([0.92, 0.915, 0.83]))
    state = EngineState.steady_sliding(calibrated, batch, perturbation_m=1e-7)
    kw = dict(angle_bins=64, revolution_slots=2)
    rt = TaichiEngine(calibrated).run(batch, state, 0.12, **kw)
    rn = NumpyEngine(calibrated).run(batch, state, 0.12, **kw)
    np.testing.assert_array_equal(rt.angle_bin_steps, rn.angle_bin_steps)
    np.testing.assert_allclose(rt.force_angle_aligned_n, rn.force_angle_aligned_n, rtol=1e-11)
    assert not np.allclose(rt.force_angle_aligned_n, rt.mean_force_by_angle_n(), rtol=1e-3)


def test_validate_table1(capsys):
    rc = main(["validate", "--field", FIELD, "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["all_ok"]
    assert [c["predicted_order"] for c in d["cases"]] == [20, 19, 18]
    for c in d["cases"]:
        assert abs(c["predicted_frequency_hz"] / c["measured_frequency_hz"] - 1) <= 0.01


def test_validate_fails_on_wrong_orders(tmp_path, capsys):
    bad = tmp_path / "f.csv"
    text = open(FIELD).read().replace("20,20,580.1", "22,23,580.1")
    bad.write_text(text)
    rc = main(["validate", "--field", str(bad), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 1 and not d["all_ok"] and d["cases"][0]["ok"] is False


def test_validate_bad_csv_exit_2(tmp_path, capsys):
    bad = tmp_path / "f.csv"
    bad.write_text(open(FIELD).read().replace(",915,", ",1500,"))
    rc = main(["validate", "--field", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and "diameter_mm" in err and "row 1" in err and err.count("\n") == 1


def test_simulate_json_polygon(capsys):
    rc = main(["simulate", "--speed-kmh", "300", "--diameter-mm", "915", "--revolutions", "20", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["polygon_order"] == 20 and d["distance_km"] == 10000.0
    assert d["polygon_level_db"] == pytest.approx(polygon.order_level_db(d["polygon_amplitude_um"] * 1e-6))


def test_wear_depth_eq2():
    assert wear.wear_depth_per_pass(-100.0, 2e-12, 7800.0, 0.02) == pytest.approx(2e-12 * 100 / 156)
    np.testing.assert_array_equal(wear.apply_wear(np.ones(3), np.array([-1.0, 0.0, 0.5])), [1.0, 1.0, 0.5])


def test_fig8c_low_order_from_dynamic_load_plus_fixed_frequency_order(calibrated):
    # Fig. 8c: kd = 0.25, nd = 3 at β = 1.6: a 3rd-order polygon (locked to the wheel by
    # eq. 15) plus the high fixed-frequency order, within ±1 of round(f1/f2)
    h = evolve(calibrated, np.array([288.0]), diameter_m=0.92, distance_km=50_000, step_km=50_000,
               revolutions=20, kd=0.25, nd=3.0)
    amp = h.order_amplitude_m[-1, 0]
    assert np.argmax(amp[1:]) + 1 == 3
    high, high_amp = h.dominant((10, 40))
    ratio = h.frequency_hz[-1, 0] / (80.0 / (np.pi * 0.92))
    assert abs(int(high[0]) - round(ratio)) <= 1 and high_amp[0] > 1e-7
