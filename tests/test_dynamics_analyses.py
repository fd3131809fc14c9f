"""Issue 3 analyses on the Taichi engine: bifurcation sweeps against the linear Hopf points,
the fixed frequency of the creep-force line, the vertical dynamic force (Fig. 8a,b), CLI."""
import json

import numpy as np
import pytest

from fleetwear.analysis.bifurcation import sweep
from fleetwear.analysis.single import force_spectrum, simulate
from fleetwear.cli.main import main


@pytest.fixture(scope="module")
def beta_sweep(calibrated):
    return sweep(calibrated, "beta", np.linspace(0.1, 2.0, 39), load_n=80e3)


def _near(hopf, target, tol):
    return [h for h in hopf if abs(h["value"] - target) <= tol]


def test_beta_sweep_hopf_points_match_linear(beta_sweep):
    # Fig. 5: the sweep places its Hopf points within ±0.02 of `fleetwear hopf` (0.200, 1.800)
    assert len(beta_sweep.linear_hopf) == 2
    for lin in beta_sweep.linear_hopf:
        assert _near(beta_sweep.hopf, lin, 0.02), (lin, beta_sweep.hopf)
    low = _near(beta_sweep.hopf, 0.2, 0.02)[0]
    assert low["kind"] == "supercritical"  # amplitude grows like √(β − β1)
    # inside the window a limit cycle of a fraction of a µm, outside rest
    inside = (beta_sweep.values > 0.3) & (beta_sweep.values < 1.7)
    assert np.all(beta_sweep.amplitude_m["up"][inside] > 2e-8)
    outside = (beta_sweep.values < 0.18) | (beta_sweep.values > 1.9)
    assert np.all(beta_sweep.amplitude_m["up"][outside] < 1e-9)


def test_load_sweep_hopf_point(calibrated):
    # Fig. 7: P0 from 65 to 80 kN at β = 1.6; Hopf at 67 ± 1 kN
    res = sweep(calibrated, "load", np.linspace(65, 80, 16), beta=1.6)
    assert res.linear_hopf and res.linear_hopf[0] == pytest.approx(67.0, abs=1.0)
    assert _near(res.hopf, res.linear_hopf[0], 1.0), res.hopf
    assert res.amplitude_m["up"][-1] > res.amplitude_m["up"][0]


def test_damping_sweep_subcritical_hopf(calibrated):
    # Fig. 9: ξ from 0 to 0.15; Hopf at 0.09 ± 0.005, which the paper calls subcritical
    res = sweep(calibrated, "damping", np.linspace(0.0, 0.15, 31), beta=1.6, load_n=80e3)
    near = _near(res.hopf, res.linear_hopf[0], 0.005)
    assert near, res.hopf
    assert near[0]["kind"] == "subcritical" and near[0]["hysteresis"]


@pytest.fixture(scope="module")
def speed_runs(calibrated):
    speeds = np.array([200, 215, 230, 250, 265, 280, 295, 310])
    return speeds, simulate(calibrated, speeds, revolutions=30)


def test_fixed_frequency_of_creep_force_line(speed_runs):
    # §5.1: the line is "fixed": within ±2 % of its mean over 200-310 km/h,
    # and within 578-591 Hz over 250-310 km/h (Fig. 10 and Table 1 orders need it)
    speeds, run = speed_runs
    assert np.all(run.self_excited)
    f = run.frequency_hz
    assert np.all(np.abs(f / f.mean() - 1) <= 0.02)
    band = speeds >= 250
    assert np.all((f[band] >= 578.0) & (f[band] <= 591.0)), f


def test_stable_outside_window(calibrated):
    # 27 and 342 km/h (β = 0.15, 1.9) are clearly stable; 180 km/h self-excited (Fig. 6)
    run = simulate(calibrated, np.array([27.0, 180.0, 342.0]), revolutions=12)
    assert list(run.self_excited) == [False, True, False]
    assert run.amplitude_m[0] < 1e-10 and run.amplitude_m[2] < 1e-10


def _line(freq, amp, f0, halfwidth=3.0):
    sel = np.abs(freq - f0) <= halfwidth
    return amp[..., sel].max(axis=-1)


def test_vertical_dynamic_force_fig8(calibrated):
    # Fig. 8a,b: at β = 1.6, P0 = 80 kN, the line at nd·f2 grows with kd; the self-excited
    # line moves by < 1 %
    kd = np.array([0.0025, 0.025, 0.25, 0.0025, 0.025, 0.25])
    nd = np.array([1, 1, 1, 3, 3, 3], dtype=float)
    run = simulate(calibrated, 288.0 * np.ones(6), kd=kd, nd=nd, revolutions=40)
    ref = simulate(calibrated, np.array([288.0]), revolutions=40)
    freq, amp = force_spectrum(run)
    f2 = run.rotation_hz[0]
    for block in (slice(0, 3), slice(3, 6)):
        n = nd[block][0]
        low = _line(freq, amp[block], n * f2, halfwidth=2.0)
        assert np.all(np.diff(low) > 0), low
        assert low[-1] / low[0] > 30  # ~100× in kd
    assert np.all(np.abs(run.frequency_hz / ref.frequency_hz[0] - 1) < 0.01)


def test_simulate_cli_json(capsys):
    rc = main(["simulate", "--speed-kmh", "288", "--revolutions", "20", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["self_excited"] is True
    assert 575 < d["frequency_hz"] < 591 and 1e-8 < d["amplitude_m"] < 1e-5
    assert d["rotation_hz"] == pytest.approx(80 / (np.pi * 0.92), rel=1e-9)


def test_bifurcation_cli_writes_parquet_and_png(tmp_path, capsys):
    import pyarrow.parquet as pq
    out, png = tmp_path / "b.parquet", tmp_path / "b.png"
    rc = main(["bifurcation", "--vary", "beta", "--from", "1.6", "--to", "2.0", "--points", "9",
               "--out", str(out), "--plot", str(png), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and png.stat().st_size > 10_000
    t = pq.read_table(out)
    assert t.num_rows == 18 and set(t.column("sweep").to_pylist()) == {"up", "down"}
    meta = t.schema.metadata
    assert b"fleetwear.config" in meta and b"fleetwear.version" in meta
    assert any(abs(h["value"] - 1.8) < 0.02 for h in d["hopf_points"])


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--speed-kmh", "0"], "--speed-kmh"),
    (["simulate", "--speed-kmh", "300", "--diameter-mm", "100"], "--diameter-mm"),
    (["simulate", "--speed-kmh", "300", "--kd", "-1"], "--kd"),
    (["simulate", "--speed-kmh", "300", "--revolutions", "1"], "--revolutions"),
    (["simulate", "--speed-kmh", "nan"], "--speed-kmh"),
    (["bifurcation", "--vary", "beta", "--from", "2", "--to", "1", "--out", "x.parquet"], "--to"),
    (["bifurcation", "--vary", "beta", "--from", "0.1", "--to", "1", "--out", "x.csv"], "--out"),
    (["bifurcation", "--vary", "beta", "--from", "0.1", "--to", "1", "--points", "2", "--out", "x.parquet"], "--points"),
])
def test_bad_arguments(capsys, argv, needle):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1


def test_simulate_plot_prefix_writes_png_and_parquet(tmp_path, capsys):
    import pyarrow.parquet as pq
    prefix = tmp_path / "w180"
    rc = main(["simulate", "--speed-kmh", "180", "--revolutions", "6", "--plot-prefix", str(prefix), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and all((tmp_path / f"w180_{s}.png").stat().st_size > 10_000 for s in ("time", "spectrum"))
    hist = pq.read_table(d["data"][0])
    assert set(hist.schema.names) >= {"time_s", "x_m", "v_m_s", "z_m", "force_n"}
    assert b"fleetwear.config" in hist.schema.metadata
    spec = pq.read_table(d["data"][1]).to_pandas()
    assert abs(spec.loc[spec.amplitude_n.idxmax(), "frequency_hz"] - d["frequency_hz"]) < 5.0
