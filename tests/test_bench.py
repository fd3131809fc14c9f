"""The benchmark (``make bench``): the Numba twin runs the engines' scheme, and ``--quick``
prints every section the issue asks for (equal-accuracy SciPy, per-core, Numba, the fleet)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from fleetwear.engine.batch import EngineState, WheelBatch
from fleetwear.engine.numpy_reference import NumpyEngine
from fleetwear.errors import UserInputError

DT = 1.25e-5
WINDOW = 0.01  # 800 steps
#: end-state agreement of the Numba twin with NumPy, relative to each variable's largest
#: magnitude: fastmath reorders a few roundings (seen: ~1e-14); a wrong step or scheme is >1e-5
TOL = 1e-9


def _wheels(params):
    # unstable and stable speeds, one wheel with a dynamic load (the kd term), 5 wheels: not a
    # multiple of the blocked layout's lanes (padding)
    batch = WheelBatch.from_values(params, speed_kmh=np.array([60.0, 150.0, 240.0, 300.0, 330.0]),
                                   dynamic_load_coefficient=np.array([0.0, 0.0, 0.0, 0.05, 0.0]))
    return batch, EngineState.steady_sliding(params, batch, perturbation_m=1e-7, t_s=0.003)


def _worst(a, b):
    """Largest difference of the end states, each variable relative to its largest magnitude."""
    return max(float(np.max(np.abs(getattr(a, k) - getattr(b, k))) / np.max(np.abs(getattr(b, k))))
               for k in ("x_m", "v_m_s", "z_m", "force_n"))


@pytest.mark.parametrize("lanes", [1, 4])
def test_numba_twin_matches_the_numpy_scheme(calibrated, lanes):
    pytest.importorskip("numba")
    from fleetwear.engine.numba_peer import NumbaPeer
    batch, state = _wheels(calibrated)
    ref = NumpyEngine(calibrated, dt_s=DT).run(batch, state, WINDOW)
    twin = NumbaPeer(calibrated, dt_s=DT, lanes=lanes)
    out = twin.run(batch, state, WINDOW)
    assert _worst(out.state, ref.state) < TOL
    np.testing.assert_allclose(out.amplitude_m, ref.amplitude_m, rtol=TOL)
    np.testing.assert_allclose(out.previous_amplitude_m, ref.previous_amplitude_m, rtol=TOL)
    # the comparison can fail: the same scheme at another step lands far outside the tolerance
    other = NumbaPeer(calibrated, dt_s=1e-5, lanes=lanes).run(batch, state, WINDOW)
    assert _worst(other.state, ref.state) > 1e3 * TOL


def test_numba_twin_runs_the_plain_window_only(calibrated):
    pytest.importorskip("numba")
    from fleetwear.engine.numba_peer import NumbaPeer
    batch, state = _wheels(calibrated)
    with pytest.raises(UserInputError):
        NumbaPeer(calibrated, dt_s=DT).run(batch, state, WINDOW, record_every=4)
    with pytest.raises(UserInputError):
        NumbaPeer(calibrated, dt_s=DT).run(batch, state, WINDOW, angle_bins=8)


def test_without_numba_the_bench_says_so(calibrated, monkeypatch):
    from fleetwear.bench import peers
    from fleetwear.engine import numba_peer
    monkeypatch.setattr(numba_peer, "numba_available", lambda: False)
    batch, state = _wheels(calibrated)
    assert peers.numba_engines(calibrated, DT, peers.NUMBA_LANES, batch, state) == ({}, {})
    assert peers.numba_info({}, {}) == "not installed"


def test_importing_the_engines_does_not_import_numba():
    code = "import sys, fleetwear.engine, fleetwear.bench; print('numba' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "False"


@pytest.fixture(scope="module")
def quick():
    """One ``fleetwear bench --quick`` (about 35 s here): its JSON object."""
    env = dict(os.environ)
    env.pop("TI_ENABLE_PYBUF", None)
    r = subprocess.run([sys.executable, "-m", "fleetwear", "bench", "--quick", "--no-progress"], capture_output=True,
                       text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("\n") == 1, r.stdout[:500]  # one line: the JSON object
    return json.loads(r.stdout)


def test_quick_bench_compares_scipy_at_equal_accuracy(quick):
    ratios, scipy = quick["ratios"], quick["scipy"]
    assert ratios["taichi_over_scipy"] > ratios["taichi_over_scipy_matched"] > 0
    m, ref = scipy["matched"], scipy["reference"]
    assert 0 < m["max_rel_error"] <= m["taichi_max_rel_error"]
    assert m["rtol"] > ref["rtol"] == 1e-10
    assert ref["max_rel_error"] == 0.0 < m["taichi_max_rel_error"] / 100  # the yardstick itself
    scan = scipy["rtol_scan"]
    assert scan[-1]["rtol"] == m["rtol"]  # the loosest that qualifies: the looser ones did not
    assert all(s["max_rel_error"] >= m["taichi_max_rel_error"] for s in scan[:-1])
    rows = {r["engine"]: r for r in quick["dynamics"] if r["engine"].startswith("scipy")}
    assert rows["scipy_matched"]["max_rel_error"] == m["max_rel_error"]


def test_quick_bench_has_per_core_and_numba_figures(quick):
    ratios = quick["ratios"]
    for key in ("taichi_over_numpy_4096", "taichi_over_numpy_4096_per_core", "taichi_over_scipy_matched_per_core"):
        assert ratios[key] > 0, key
    core = quick["per_core"]
    assert core["threads"] == 1 and core["wheels"] == 4096
    if quick["numba"] == "not installed":
        pytest.skip("numba is not installed")
    assert ratios["taichi_over_numba_4096"] > 0 and ratios["taichi_over_numba_4096_per_core"] > 0
    assert core["numba_threads"] == 1
    nb = quick["numba"]
    assert nb["numba_compile_s"]["numba"] > 0
    # the same scheme and step: Numba's amplitude error is Taichi's and NumPy's
    errors = {r["engine"]: r["max_rel_error"] for r in quick["dynamics"]}
    assert nb["max_rel_error"]["numba"] == pytest.approx(errors["taichi"], rel=1e-6)
    assert errors["numba"] == pytest.approx(errors["numpy"], rel=1e-6)


def test_quick_bench_times_a_fleet_from_a_fresh_process(quick):
    fleet = quick["fleet"]
    assert fleet["growth_model"] == "closed-loop"
    assert fleet["wheel_steps_per_second"] > 0
    assert 0 < fleet["seconds_to_first_step"] < fleet["wall_s"]
    parts = fleet["parts_s"]
    assert parts["first_step"] > 0 and parts["report"] > 0
    assert sum(parts.values()) == pytest.approx(fleet["wall_s"], rel=0.02)
    assert len(fleet["step_done_s"]) == fleet["steps"]


def test_quick_bench_times_a_fleet_life_by_its_tables(quick):
    """The quick bench's fleet life: the docs example's fleet (8 new wheels, 20,000 km), grown by the
    trajectory tables in a fresh process, its parts adding up to its wall time."""
    life = quick["fleet_life"]
    assert life["config"] == "crh3-fleet.toml, new wheels" and (life["wheels"], life["horizon_km"]) == (8, 20000.0)
    warm = life["warm"]
    assert warm["growth_model"] == "trajectory-tables" and warm["rows"] == life["wheel_steps"] == 8 * 2
    assert warm["tables"]["nodes"] >= 1 and warm["parts_s"]["verify"] >= 0
    assert sum(warm["parts_s"].values()) == pytest.approx(warm["wall_s"], rel=0.02)
