"""Wear model: per-pass wear, conservation, round wheels stay round, the orders the closed
loop grows (Fig. 10, Table 1, Fig. 8c), the phase-aligned revolutions of the coherent bound,
the Table 1 field check and the simulate polygon outputs."""
import json

import numpy as np
import pytest

from fleetwear.growth.march import advance
from fleetwear.growth.models import ClosedLoop
from fleetwear.growth.numerics import GrowthNumerics
from fleetwear.growth.window import WheelDynamics
from fleetwear.analysis.polygon_growth import evolve
from fleetwear.growth.profiles import WheelProfiles, initial_roughness
from fleetwear.cli.main import main
from fleetwear.physics import polygon, wear

FIELD = "data/field/dong_cao_2022_table1.csv"


def test_wear_coefficient_gives_field_mean_wear(calibrated):
    # Kw is set for 0.055 mm per 10,000 km at 300 km/h, 920 mm, 80 kN (docs/wear.md)
    h = evolve(calibrated, np.array([300.0]), diameter_m=0.92, distance_km=10_000, step_km=10_000)
    assert h.extra["mean_wear_m"][0][0] == pytest.approx(0.055e-3, rel=0.05)


def test_wear_never_adds_material_and_diameter_only_shrinks(calibrated):
    from fleetwear.engine.batch import WheelBatch
    from fleetwear.engine.taichi_engine import TaichiEngine
    h = evolve(calibrated, np.array([288.0, 300.0]), diameter_m=np.array([0.92, 0.915]),
               distance_km=20_000, step_km=5_000)
    assert np.all(np.diff(h.diameter_m, axis=0) < 0)
    # r(θ) non-increasing at every θ over a step, for a rough wheel whose polygon grows
    batch = WheelBatch.from_values(calibrated, speed_kmh=np.array([300.0]), diameter_m=0.875)
    prof = WheelProfiles(np.array([0.875]), 5.0 * initial_roughness(0, [0], 1.0))
    before = prof.radius_m.copy()
    advance(TaichiEngine(calibrated), calibrated, batch, prof, np.zeros(1), np.array([10_000.0]), ClosedLoop(),
            GrowthNumerics(), WheelDynamics.cold(1))
    assert np.all(prof.radius_m <= before)
    assert prof.diameter_m[0] < 0.875


def test_round_wheel_stays_round(calibrated, literal):
    # with no roughness nothing is fixed to the wheel: the drifting vibration wears it evenly,
    # self-excited (calibrated, 288 km/h) or not (literal), in either growth model's windows
    for p in (calibrated, literal):
        h = evolve(p, np.array([288.0]), diameter_m=0.92, distance_km=10_000, roughness_um=0.0)
        assert h.order_amplitude_m[-1, 0, 1:].max() < 1e-8          # < −43 dB re 1 µm


def test_fig10_and_table1_orders_after_50000km(calibrated):
    """The closed loop grows the order just below f1/f2 (docs/wear.md): 23 / 19 at 252 / 308
    km/h (the paper: 24 / 20), and Table 1's 20 / 19 / 18; stable 27 km/h stays rough, below 1 µm."""
    speeds = np.array([27.0, 252.0, 308.0, 300.0, 300.0, 300.0])
    diam = np.array([0.92, 0.92, 0.92, 0.915, 0.875, 0.83])
    h = evolve(calibrated, speeds, diameter_m=diam, distance_km=50_000, wheel_ids=[0] * speeds.size)
    order, amp = h.dominant((10, 40))
    assert amp[0] < 1e-6
    assert list(order[1:]) == [23, 19, 20, 19, 18] and np.all(amp[1:] > 1e-6) and np.all(amp[2:] > 3e-6)
    assert np.all(h.locked[-1, 2:])                   # 252 km/h locks later (its polygon is smaller)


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
    assert d["growth_model"] == "closed-loop"
    assert d["polygon_level_db"] == pytest.approx(polygon.order_level_db(d["polygon_amplitude_um"] * 1e-6))


def test_wear_depth_eq2():
    assert wear.wear_depth_per_pass(-100.0, 2e-12, 7800.0, 0.02) == pytest.approx(2e-12 * 100 / 156)
    np.testing.assert_array_equal(wear.apply_wear(np.ones(3), np.array([-1.0, 0.0, 0.5])), [1.0, 1.0, 0.5])


def test_fig8c_low_order_from_dynamic_load_plus_fixed_frequency_order(calibrated):
    # Fig. 8c: kd = 0.25, nd = 3 at β = 1.6: eq. 15's load is fixed to the wheel and wears a
    # 3rd order; the self-excited line still grows the order just below f1/f2 (20 = floor(20.95))
    h = evolve(calibrated, np.array([288.0]), diameter_m=0.92, distance_km=50_000, kd=0.25, nd=3.0)
    amp = h.order_amplitude_m[-1, 0]
    assert np.argmax(amp[1:]) + 1 == 3
    high, high_amp = h.dominant((10, 40))
    assert int(high[0]) == 20 and high_amp[0] > 0.3e-6           # grown from the 0.11 µm residual
    with pytest.raises(Exception, match="nd"):
        evolve(calibrated, np.array([288.0]), diameter_m=0.92, distance_km=10_000, kd=0.25, nd=2.5)
