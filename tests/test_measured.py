"""Measured out-of-roundness as input (docs/measurements.md): the formats, resampling onto the
model's grid, bad files, a fleet run that starts from measured wheels, and growth checked
against repeated measurements."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fleet_cases import SHARD_TOML

import fleetwear
from fleetwear.cli.main import main
from fleetwear.errors import UserInputError
from fleetwear.io.measured import on_model_grid, order_amplitudes_um, read_measurements

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "data" / "field" / "synthetic_measurements.csv"
pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


def angle_rows(wheel=3, angles=None, amp_um=10.0, order=20, date="2026-03-14", diameter_mm=875.0):
    a = np.arange(0.0, 360.0, 1.0) if angles is None else np.asarray(angles)
    return pd.DataFrame({"wheel_id": wheel, "measured_at": date, "distance_km": 120000.0,
                         "diameter_mm": diameter_mm, "angle_deg": a,
                         "radius_deviation_um": amp_um * np.cos(np.radians(order * a) + 0.4)})


@pytest.mark.parametrize("angles", [None, np.sort(np.random.default_rng(4).uniform(0, 360, 200))])
def test_a_pure_order_20_profile_survives_as_order_20_within_1_percent(tmp_path, angles):
    p = tmp_path / "m.csv"
    angle_rows(angles=angles).to_csv(p, index=False)
    (m,) = on_model_grid(read_measurements(p), 512)
    amp = order_amplitudes_um(m.deviation_um, 60)
    assert int(np.argmax(amp)) + 1 == 20
    assert abs(amp[19] / 10.0 - 1) < 0.01
    assert np.delete(amp, 19).max() < 0.01 * amp[19]


def test_the_order_form_gives_the_same_profile(tmp_path):
    a, o = tmp_path / "a.csv", tmp_path / "o.csv"
    angle_rows().to_csv(a, index=False)
    pd.DataFrame({"wheel_id": [3], "measured_at": ["2026-03-14"], "distance_km": [120000.0], "diameter_mm": [875.0],
                  "order": [20], "amplitude_um": [10.0], "phase_deg": [np.degrees(0.4)]}).to_csv(o, index=False)
    (ma,), (mo,) = on_model_grid(read_measurements(a), 512), on_model_grid(read_measurements(o), 512)
    np.testing.assert_allclose(ma.deviation_um, mo.deviation_um, atol=1e-9)


def _bad_files(tmp_path):
    good = angle_rows()
    files = {}

    def put(name, df):
        files[name] = tmp_path / f"{name}.csv"
        df.to_csv(files[name], index=False)
    put("missing-column", good.drop(columns=["diameter_mm"]))
    put("no-revolution", angle_rows(angles=np.arange(0.0, 180.0, 1.0)))
    put("duplicate-wheel", pd.concat([good, angle_rows(date="2026-05-01")]))
    nan = good.copy()
    nan.loc[17, "radius_deviation_um"] = np.nan
    put("non-finite", nan)
    put("metres", angle_rows(diameter_mm=0.875))
    put("nanometres", angle_rows(amp_um=10000.0))
    km = good.copy()
    km["distance_km"] = -10000.0
    put("negative-distance", km)
    put("empty", good.iloc[:0])
    put("another-fleet", angle_rows(diameter_mm=1250.0))
    put("below-scrap", angle_rows(diameter_mm=700.0))
    put("unknown-wheel", angle_rows(wheel=99999))
    put("bad-date", angle_rows(date="2026-13-40"))            # issue 31: dates were never parsed
    put("order-beyond-grid", pd.DataFrame({"wheel_id": [3], "measured_at": ["2026-03-14"], "distance_km": [1e5],
                                           "diameter_mm": [875.0], "order": [300], "amplitude_um": [1.0],
                                           "phase_deg": [0.0]}))   # was aliased onto order 212
    return files


NEEDLES = {"missing-column": ("row 1", "diameter_mm"), "no-revolution": ("row 2", "angle_deg", "cover a revolution"),
           "duplicate-wheel": ("wheel_id", "each wheel once"), "non-finite": ("row 19", "radius_deviation_um"),
           "metres": ("row 2", "diameter_mm", "units off by 1000"), "nanometres": ("row 2", "radius_deviation_um"),
           "negative-distance": ("row 2", "distance_km", "got -10000.0", ">= 0 km"),
           "empty": ("no rows", "at least one measured wheel"),
           "another-fleet": ("wheel 3", "got 1250.0", "830-920 mm"), "below-scrap": ("wheel 3", "got 700.0", "scrap"),
           "unknown-wheel": ("wheel_id 99999", "0..15"),
           "bad-date": ("row 2", "measured_at", "got '2026-13-40'", "YYYY-MM-DD"),
           "order-beyond-grid": ("row 2", "order", "got 300", "1..255", "Nyquist")}


@pytest.mark.parametrize("name", sorted(NEEDLES))
def test_bad_measurement_files_are_one_line_exit_2_and_nothing_written(tmp_path, capsys, name):
    f = _bad_files(tmp_path)[name]
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(SHARD_TOML, encoding="utf-8")
    rc = main(["run", str(cfg), "--initial-profiles", str(f), "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert str(f) in err and all(n in err for n in NEEDLES[name]), err
    assert not (tmp_path / "run").exists()


def test_a_fleet_starts_from_the_measured_wheels_and_samples_the_others(tmp_path):
    from fleetwear.fleet.run.stepper import ShardSimulator
    p = tmp_path / "m.csv"
    pd.concat([angle_rows(wheel=3), angle_rows(wheel=9, order=24, amp_um=4.0)]).to_csv(p, index=False)
    closed = SHARD_TOML.replace("horizon_km = 40000.0", "horizon_km = 10000.0").replace(
        "[run]", '[physics]\ngrowth_model = "closed-loop"\n\n[run]')
    cfg = fleetwear.fleet.parse_config(closed, name="m")
    start = fleetwear.api.measured_start(p)
    state = ShardSimulator(cfg, np.arange(16), initial=start).initial_state()
    assert state.diameter_m[3] == pytest.approx(0.875) and state.diameter_m[9] == pytest.approx(0.875)
    np.testing.assert_allclose(state.deviation_m[3], 1e-6 * start[3].deviation_um)
    measured = fleetwear.run(cfg, progress=False, initial_profiles=p).lifecycle.set_index(["wheel_id", "step"])
    plain = fleetwear.run(cfg, progress=False).lifecycle.set_index(["wheel_id", "step"])
    others = [w for w in range(16) if w not in (3, 9)]
    pd.testing.assert_frame_equal(measured.loc[others], plain.loc[others])      # sampled as today
    assert measured.loc[(3, 0), "diameter_mm"] < 875.0 < plain.loc[(3, 0), "diameter_mm"] + 100
    assert measured.loc[(3, 0), "dominant_order"] == 20 and measured.loc[(9, 0), "dominant_order"] == 24
    fleet = fleetwear.run(cfg, progress=False, initial_profiles=p).fleet.set_index("wheel_id")
    drawn = fleetwear.run(cfg, progress=False).fleet.set_index("wheel_id")
    assert fleet.loc[3, "diameter_mm"] == fleet.loc[9, "diameter_mm"] == pytest.approx(875.0)   # as measured
    assert drawn.loc[[3, 9], "diameter_mm"].tolist() != [875.0, 875.0]      # not what the fleet would draw
    assert fleet.drop(index=[3, 9]).equals(drawn.drop(index=[3, 9]))


def test_the_tables_refuse_measured_starting_profiles(tmp_path):
    p = tmp_path / "m.csv"
    angle_rows(wheel=3).to_csv(p, index=False)
    cfg = fleetwear.fleet.parse_config(SHARD_TOML, name="m")
    assert cfg.physics.growth_model == "trajectory-tables"
    with pytest.raises(UserInputError, match="closed-loop"):
        fleetwear.run(cfg, progress=False, initial_profiles=p)


def test_validate_growth_on_the_shipped_synthetic_campaigns(tmp_path, capsys):
    page = tmp_path / "growth.html"
    assert main(["validate", "--growth", str(EXAMPLE), "--out", str(page), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["pairs"] == 8 and 0.0 <= got["hit_rate"] <= 1.0 and got["level_error_db"] >= 0
    assert got["growth_correlation"] is None or -1.0 <= got["growth_correlation"] <= 1.0
    assert {w["wheel_id"] for w in got["wheels"]} == set(range(0, 16, 2))
    assert "Growth against repeated measurements" in page.read_text(encoding="utf-8")


def test_the_example_file_is_what_its_script_makes(tmp_path):
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'scripts')!r}); "
            f"import make_synthetic_measurements as m; m.main({str(tmp_path / 'm.csv')!r})")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, capture_output=True, timeout=300)
    assert (tmp_path / "m.csv").read_bytes() == EXAMPLE.read_bytes()
