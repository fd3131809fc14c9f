"""The fleet lifecycle simulation (fleetwear.fleet.run.simulate) and the run / report / compare
commands, on a tiny fleet: 24 wheels, 4 steps of 10,000 km, 5 revolutions per window."""
import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import fleetwear
from fleetwear.errors import UserInputError
from fleetwear.fleet import load_config, parse_config
from fleetwear.fleet.run import simulate as sim
from fleetwear.fleet.run.maintenance import plan_maintenance
from fleetwear.fleet.run.rundir import RUN_FILES
from fleetwear.fleet.run.stepper import profile_sample_ids
from fleetwear.fleet.run.summary import SUMMARY_KEYS
from fleetwear.io.layout import dataset_files
from fleetwear.io.parquet import read_metadata, read_table
from fleetwear.io.schema import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, profiles_schema

ROOT = Path(__file__).resolve().parents[1]

TINY_TOML = textwrap.dedent("""\
    name = "tiny"
    description = "test fleet"

    [fleet]
    wheels = 24
    cars_per_trainset = 3
    wheels_per_car = 4
    scrap_diameter_mm = 830.0
    initial_diameter_mm = {dist = "choice", values = [834.0, 875.0, 915.0], shares = [0.25, 0.5, 0.25]}

    [operation.routes.main]
    speeds_kmh = [300.0]

    [maintenance]
    interval_km = 20000.0
    cut_margin_mm = 2.5

    [run]
    horizon_km = 40000.0
    step_km = 10000.0
    window_revolutions = 5
    seed = 7
    threads = 1

    [assumptions]
    "maintenance.interval_km" = "test value"
    """)
N_WHEELS, N_STEPS = 24, 4


def call(argv):
    """Run a fleet command's handler from the CLI's table (a user error raises, as the
    handler does; ``main`` turns it into exit code 2); returns (rc, stdout)."""
    from fleetwear.cli.main import COMMANDS, build_parser
    args = build_parser().parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Taichi already runs")
        rc = COMMANDS[args.command].run(args)
    return rc or 0, buf.getvalue()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet")
    (d / "tiny.toml").write_text(TINY_TOML, encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def run_a(base):
    """One run through the CLI function (with the invariant checks of the loop on)."""
    out = base / "runs" / "a"
    orig = sim.run_fleet

    def checked(*a, **k):
        return orig(*a, **{**k, "check_invariants": True})
    sim.run_fleet = checked
    try:
        rc, stdout = call(["run", str(base / "tiny.toml"), "--out", str(out), "--json", "--no-progress"])
    finally:
        sim.run_fleet = orig
    assert rc == 0
    return out, json.loads(stdout)


@pytest.fixture(scope="module")
def run_b(base, run_a):
    """The same config in a fresh process with a different thread count, replacing
    (--force) an earlier run directory."""
    out = base / "runs" / "b"
    shutil.copytree(run_a[0], out)                 # an earlier run there, replaced
    threads = 2 if run_a[1]["threads"] == 1 else 1
    code = textwrap.dedent(f"""
        import fleetwear
        cfg = fleetwear.load_config({str(base / 'tiny.toml')!r}, threads={threads})
        s = fleetwear.run(cfg, {str(out)!r}, progress=False, force=True).summary
        assert s["threads"] == {threads}, s["threads"]
        """)
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=300,
                   env={**os.environ, "FLEETWEAR_THREADS": ""})
    assert sorted(p.name for p in out.parent.iterdir()) == ["a", "b"]     # nothing set aside is left
    return out


def assert_identical(ta, tb, name):
    """Tables equal value for value (NaN equal to NaN, unlike ``Table.equals``)."""
    assert ta.schema.equals(tb.schema, check_metadata=False), name
    assert ta.num_rows == tb.num_rows, name
    for col in ta.column_names:
        x, y = ta[col].combine_chunks(), tb[col].combine_chunks()
        if hasattr(x, "indices"):                               # dictionary
            x, y = x.dictionary.take(x.indices), y.dictionary.take(y.indices)
        if hasattr(x, "flatten"):                               # fixed-size list
            x, y = x.flatten(), y.flatten()
        x, y = x.to_numpy(zero_copy_only=False), y.to_numpy(zero_copy_only=False)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{name}.{col}"


def lifecycle(run_dir):
    return read_table(run_dir / "lifecycle.parquet").to_pandas()


def test_outputs_schemas_and_metadata(base, run_a):
    out, summary = run_a
    assert sorted(p.name for p in out.iterdir()) == sorted(RUN_FILES)
    assert sorted(p.name for p in out.parent.iterdir()) == ["a"]          # no temporary left
    cfg = load_config(base / "tiny.toml")
    # the tables are partitioned datasets: shard=K/part-S.parquet, one row group per step
    assert [str(p.relative_to(out)) for p in dataset_files(out / "lifecycle.parquet")] == \
        ["lifecycle.parquet/shard=0/part-000000.parquet"]
    lc = read_table(out / "lifecycle.parquet")
    assert lc.schema.equals(LIFECYCLE_SCHEMA, check_metadata=False)
    assert lc.num_rows == N_WHEELS * N_STEPS
    assert pq.ParquetFile(dataset_files(out / "lifecycle.parquet")[0]).num_row_groups == N_STEPS
    # pyarrow and pandas read the directory with the call they use for a file (plus `shard`)
    assert pq.read_table(out / "lifecycle.parquet").num_rows == N_WHEELS * N_STEPS
    assert pd.read_parquet(out / "lifecycle.parquet")["shard"].astype(int).eq(0).all()
    assert read_table(out / "events.parquet").schema.equals(EVENTS_SCHEMA, check_metadata=False)
    pr = read_table(out / "profiles.parquet")
    assert pr.schema.equals(profiles_schema(512), check_metadata=False)
    assert pr.num_rows == 16 * N_STEPS
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert not (out / "checkpoints").exists()                          # dropped once complete
    for name in ("lifecycle", "events", "profiles"):
        meta = read_metadata(out / f"{name}.parquet")
        assert meta["fleetwear.config"] == cfg.toml_text
        assert meta["fleetwear.seed"] == 7
        assert meta["fleetwear.config_name"] == "tiny"
        assert "fleetwear.version" in meta
        assert meta["fleetwear.growth_model"] == "trajectory-tables"          # a fleet config's default
        assert "tabulated closed loop" in meta["fleetwear.growth_model_kind"]
    df = lc.to_pandas()
    assert set(df["step"]) == set(range(N_STEPS))
    # null (NaN in pandas) exactly where not self-excited (tests/test_other_readers.py: duckdb, polars)
    assert df["frequency_hz"].isna().eq(~df["self_excited"]).all()
    lv = np.stack(df["order_levels_db"].to_numpy())[:, 9:40]            # orders 10..40
    stands = lv.max(axis=1) - np.median(lv, axis=1)                    # the grown-order rule: >= 6 dB
    clear = np.abs(stands - 6.0) > 0.01                                # float32 levels: not on the edge
    assert df["dominant_order"].isna()[clear].eq((~df["self_excited"] | (stands < 6.0))[clear]).all()
    assert df["dominant_order"].dropna().between(10, 40).all() and df["dominant_order"].notna().any()
    assert (df["mean_wear_mm"] > 0).all()
    assert len(df["order_levels_db"].iloc[0]) == 40
    assert (df["status"].astype(str) == "ok").all()
    assert (df["windows"] == 0).all()                  # no dynamics window: the node's table
    assert not (df["locked"] & ~df["self_excited"]).any()
    assert summary["growth_model"] == "trajectory-tables"
    on_disk = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(on_disk)
    assert on_disk["wheels"] == N_WHEELS and on_disk["horizon_km"] == 40000.0
    assert {k: v for k, v in summary.items() if k != "run_dir"} == on_disk
    assert [c["case"] for c in summary["field_check"]["cases"]] == ["crh3-915", "crh3-875", "crh3-830"]
    # the worst decile of rows, by what they are: their share per order adds to 1
    top = summary["top_decile_orders"]
    worst = df["polygon_level_db"] >= top["threshold_db"]
    assert top["rows"] == worst.sum() and abs(sum(top["share_by_order"].values()) - 1.0) < 1e-9
    stable = (worst & ~df["self_excited"]).mean() / worst.mean()
    assert top["share_by_order"].get("not self-excited", 0.0) == pytest.approx(stable)
    ci = summary["confidence_95"]["metrics"]
    lo, hi = ci["polygon_level_p95_db"]
    assert lo <= summary["polygon_level_db"]["p95"] <= hi
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Run report: tiny" in html and ".tmp" not in html


def test_same_config_and_seed_give_identical_tables(run_a, run_b):
    a, b = run_a[0], run_b
    assert sorted(p.name for p in b.iterdir()) == sorted(RUN_FILES)    # old run replaced
    for name in ("lifecycle", "events", "profiles"):
        ta, tb = read_table(a / f"{name}.parquet"), read_table(b / f"{name}.parquet")
        assert ta.num_rows > 0
        assert_identical(ta, tb, name)


def test_diameter_only_shrinks_between_events_and_maintenance_happens(run_a):
    out, summary = run_a
    df = lifecycle(out).sort_values(["wheel_id", "step"])
    ev = read_table(out / "events.parquet").to_pandas()
    initial = load_config(out.parent.parent / "tiny.toml")
    for _, w in df.groupby("wheel_id"):
        d = w["diameter_mm"].to_numpy()
        replaced = (w["event"].astype(str) == "replace").to_numpy()
        assert np.all(np.diff(d)[~replaced[1:]] < 0)                       # wear and cuts only
    # the interval (20,000 km = 2 steps) is reached at steps 1 and 3 by every wheel
    for step in (1, 3):
        rows = df[df["step"] == step]
        assert (rows["event"].astype(str) != "none").all()
        assert (rows["distance_since_reprofile_km"] == 0.0).all()
        assert len(ev[ev["step"] == step]) == N_WHEELS
    assert (df[df["step"].isin([0, 2])]["event"].astype(str) == "none").all()
    assert len(ev) == int((df["event"].astype(str) != "none").sum())
    rep = ev[ev["event"].astype(str) == "reprofile"]
    assert (rep["reason"].astype(str) == "interval").all()
    cut = rep["diameter_before_mm"] - rep["diameter_after_mm"]
    assert (cut > 2 * initial.maintenance.cut_margin_mm).all() and (cut < 2 * (2.5 + 0.2)).all()  # depth: µm
    # the 834 mm wheels go below 830 mm at the first cut and are replaced by new wheels
    repl = ev[ev["event"].astype(str) == "replace"]
    assert len(repl) > 0 and (repl["reason"].astype(str) == "scrap").all()
    assert (repl["diameter_before_mm"] < 834.0).all() and (repl["diameter_after_mm"] == 920.0).all()
    first = df[df["step"] == 0].set_index("wheel_id")["diameter_mm"]
    assert (first[repl["wheel_id"]] < 835.0).all()
    new = df.merge(repl[["wheel_id", "step"]], on=["wheel_id", "step"])
    assert (new["diameter_mm"] == 920.0).all() and (new["distance_km"] == 0.0).all()
    assert summary["events"] == {"reprofile": len(rep), "replace": len(repl)}


def test_plan_maintenance_rules():
    cfg = load_config(ROOT / "configs" / "crh3-threshold-policy.toml")       # threshold 12 dB, orders 10-30
    assert cfg.maintenance.interval_km is None and cfg.maintenance.threshold_db == 12.0
    n, k = 4, 512
    dev = np.zeros((n, k))
    dev[:, 0], dev[:, 1] = 10e-6, -10e-6                                  # depth 20 µm
    levels = np.full((n, 40), 0.0)
    levels[1, 14] = 12.0                                                  # order 15 at the limit
    levels[2, 29] = 12.5                                                  # order 30 above it
    levels[3, 30] = 40.0                                                  # order 31: not watched
    d = np.full(n, 0.900)
    plan = plan_maintenance(cfg, d, dev, levels, np.full(n, 1e6))
    assert plan.event.tolist() == [0, 0, 1, 0]                            # "exceeds": strictly
    assert plan.reason[2] == 1                                            # threshold
    assert plan.diameter_after_m[2] == pytest.approx(0.900 - 2 * (20e-6 + 0.5e-3))
    assert plan.diameter_after_m[[0, 1, 3]].tolist() == [0.9, 0.9, 0.9]
    # interval: reached (>=), wins the reason when both are due; scrap when at or below
    iv = load_config(ROOT / "configs" / "crh3-fleet.toml")                 # 250,000 km
    plan = plan_maintenance(iv, np.array([0.9, 0.9, 0.9, 0.8310]), dev, levels,
                            np.array([249_999.0, 250_000.0, 10.0, 250_000.0]))
    assert plan.event.tolist() == [0, 1, 0, 2] and plan.reason.tolist() == [0, 0, 0, 2]
    assert plan.diameter_after_m[3] == pytest.approx(0.920)
    # a wheel worn to the scrap diameter is replaced without a reprofile being due
    plan = plan_maintenance(iv, np.array([0.830, 0.8301]), dev[:2], levels[:2], np.zeros(2))
    assert plan.event.tolist() == [2, 0]


def test_profile_sample_ids():
    assert profile_sample_ids(5).tolist() == [0, 1, 2, 3, 4]
    ids = profile_sample_ids(1000)
    assert ids.size == 16 and ids[0] == 0 and ids[-1] == 999


def test_bad_config_or_existing_out_write_nothing(base, run_a, tmp_path):
    out = tmp_path / "x" / "run"
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY_TOML.replace("wheels_per_car = 4", "wheels_per_carr = 4"))
    with pytest.raises(UserInputError, match="fleet.wheels_per_carr"):
        call(["run", str(bad), "--out", str(out)])
    with pytest.raises(UserInputError, match="config file"):
        call(["run", str(tmp_path / "missing.toml"), "--out", str(out)])
    with pytest.raises(UserInputError, match="^wheels: got 0"):       # main shows it as --wheels
        call(["run", str(base / "tiny.toml"), "--out", str(out), "--wheels", "0"])
    assert not (tmp_path / "x").exists()
    # an existing run directory without --force; something else even with --force
    before = {p.name: p.stat().st_mtime_ns for p in run_a[0].iterdir()}
    with pytest.raises(UserInputError, match="pass `force` to replace"):     # --force in the CLI's line
        call(["run", str(base / "tiny.toml"), "--out", str(run_a[0])])
    assert {p.name: p.stat().st_mtime_ns for p in run_a[0].iterdir()} == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(UserInputError, match="refusing"):
        call(["run", str(base / "tiny.toml"), "--out", str(other), "--force"])
    assert [p.name for p in other.iterdir()] == ["notes.txt"]


def test_failed_run_leaves_nothing(base, tmp_path, monkeypatch):
    def boom(config, run_dir=None, **kw):
        (Path(run_dir) / "lifecycle.parquet").write_text("half")
        raise RuntimeError("engine failed")
    monkeypatch.setattr(sim, "simulate_tables", boom)
    out = tmp_path / "new" / "deeper" / "run"
    with pytest.raises(RuntimeError, match="engine failed"):
        sim.run_fleet(load_config(base / "tiny.toml"), out, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_report_rebuild(run_a, tmp_path):
    out = run_a[0]
    (out / "report.html").unlink()
    rc, stdout = call(["report", str(out), "--json"])
    assert rc == 0 and json.loads(stdout) == {"report": str(out / "report.html"),
                                              "files": [str(out / "report.html"), str(out / "worklist.csv")]}
    assert "Run report: tiny" in (out / "report.html").read_text(encoding="utf-8")
    assert sorted(p.name for p in out.iterdir()) == sorted(RUN_FILES)
    with pytest.raises(UserInputError, match="run directory"):
        call(["report", str(tmp_path / "nope")])


def test_run_without_report_then_report(base, run_a, tmp_path):
    out = tmp_path / "quiet"
    rc, stdout = call(["run", str(base / "tiny.toml"), "--out", str(out), "--json", "--no-progress", "--no-report"])
    assert rc == 0 and json.loads(stdout)["wheels"] == run_a[1]["wheels"]
    # the report's products are left out: the page and the workshop's worklist
    assert sorted(p.name for p in out.iterdir()) == sorted(set(RUN_FILES) - {"report.html", "worklist.csv"})
    rc, _ = call(["report", str(out)])
    assert rc == 0 and "Run report: tiny" in (out / "report.html").read_text(encoding="utf-8")
    assert sorted(p.name for p in out.iterdir()) == sorted(RUN_FILES)


def test_compare_two_runs(run_a, run_b, tmp_path, capsys):
    html = tmp_path / "cmp" / "what-if.html"
    rc, stdout = call(["compare", str(run_a[0]), str(run_b), "--out", str(html), "--json"])
    got = json.loads(stdout)
    assert rc == 0 and got["html"] == str(html) and html.is_file()
    assert [r["run"] for r in got["runs"]] == ["a", "b"]
    assert got["runs"][0]["reprofilings_per_million_km"] == got["runs"][1]["reprofilings_per_million_km"]
    assert "<h1>What-if comparison of 2 runs</h1>" in html.read_text(encoding="utf-8")
    rc, text = call(["compare", str(run_a[0]), str(run_b), "--out", str(html)])
    assert "reprofilings_per_million_km" in text and text.strip().endswith(f"wrote {html}")
    bad = tmp_path / "bad.html"
    with pytest.raises(UserInputError, match="DIR 2"):
        call(["compare", str(run_a[0]), str(tmp_path / "missing"), "--out", str(bad)])
    with pytest.raises(UserInputError, match="at least two"):
        call(["compare", str(run_a[0]), "--out", str(bad)])
    # `compare A A` (issue 31), also through another spelling of the same path: allowed, and said
    from fleetwear.cli.main import main
    same = tmp_path / "same.html"
    assert main(["compare", str(run_a[0]), str(run_a[0]) + "/.", "--out", str(same)]) == 0 and same.is_file()
    assert "note: DIR 2 is DIR 1" in capsys.readouterr().err
    with pytest.warns(UserWarning, match="given twice"):
        fleetwear.compare([run_a[0], run_a[0]])
    with pytest.raises(UserInputError, match="html"):
        call(["compare", str(run_a[0]), str(run_b), "--out", str(tmp_path / "t.parquet")])
    assert not bad.exists()


def test_text_output_lists_the_field_cases(run_a):
    from fleetwear.cli.fleet_commands import _field_lines
    lines = _field_lines(run_a[1]["field_check"])
    assert len(lines) == 3 and lines[0].startswith("field check crh3-915: D = 915 mm, V = 300 km/h")


def test_summary_matches_recomputation(run_a):
    """summary.json agrees with what a report recomputes from the Parquet files alone."""
    out, summary = run_a
    cfg = load_config(out.parent.parent / "tiny.toml")
    again = sim.summarise_run(cfg, out)
    for k in ("reprofilings_per_wheel_per_million_km", "replacements_per_wheel_per_million_km",
              "mean_wheel_life_km", "share_self_excited", "field_check", "polygon_level_db"):
        assert again[k] == summary[k], k
    assert isinstance(pd.read_parquet(out / "events.parquet"), pd.DataFrame)


@pytest.mark.filterwarnings("ignore:Taichi already runs")
def test_coherent_bound_and_no_feedback_runs(tmp_path):
    """The bound is labelled as one in the metadata and the summary, and lies above the closed
    loop without the profile's feedback (nothing then locks: only drift the windows cannot
    resolve is left, docs/wear.md)."""
    short = TINY_TOML.replace("horizon_km = 40000.0", "horizon_km = 20000.0")
    bound = parse_config(short.replace("[run]", '[physics]\ngrowth_model = "coherent-bound"\n\n[run]'), name="bound")
    assert bound.physics.growth_model == "coherent-bound"
    s = sim.run_fleet(bound, tmp_path / "bound", progress=False).summary
    assert s["growth_model"] == "coherent-bound" and "upper bound" in s["growth_model_kind"]
    assert "upper bound" in read_metadata(tmp_path / "bound" / "lifecycle.parquet")["fleetwear.growth_model_kind"]
    off = parse_config(short.replace("[run]", "[physics]\ncontact_feedback = false\n\n[run]"), name="off")
    sim.simulate_into(off, tmp_path / "off", progress=False, check_invariants=True)
    a = lifecycle(tmp_path / "off")
    b = lifecycle(tmp_path / "bound")
    assert (a["mean_wear_mm"] > 0).all()
    assert b["polygon_amplitude_um"].quantile(0.9) > a["polygon_amplitude_um"].quantile(0.9)
    with pytest.raises(UserInputError, match="physics.growth_model"):
        parse_config(short.replace("[run]", '[physics]\ngrowth_model = "phase-lock"\n\n[run]'), name="x")


@pytest.mark.filterwarnings("ignore:Taichi already runs")
def test_one_wheel_fleet_run_agrees_with_evolve(tmp_path, calibrated):
    """A fleet of one wheel at a fixed operating point and `fleetwear evolve` report the same
    polygon: they march the same wheel (its keyed roughness) through the same windows."""
    from fleetwear.analysis.polygon_growth import evolve
    text = textwrap.dedent("""\
        name = "one"
        [fleet]
        wheels = 1
        cars_per_trainset = 1
        wheels_per_car = 1
        initial_diameter_mm = {dist = "fixed", value = 875.0}
        load_n = {dist = "fixed", value = 80000.0}
        damping_ratio = {dist = "fixed", value = 0.07649018068899303}
        [operation.routes.main]
        speeds_kmh = [300.0]
        speed_sd_kmh = 0.0
        [maintenance]
        interval_km = 1e8
        residual_roughness_um = {dist = "fixed", value = 1.0}
        [physics]
        growth_model = "closed-loop"
        [run]
        horizon_km = 20000.0
        step_km = 10000.0
        window_revolutions = 20
        seed = 5
        threads = 1
        """)
    cfg = parse_config(text, name="one")
    sim.simulate_into(cfg, tmp_path, progress=False)
    df = lifecycle(tmp_path).sort_values("step")
    h = evolve(calibrated, 300.0, diameter_m=0.875, distance_km=20_000, load_n=80e3, seed=5, wheel_ids=[0])
    hist = h.history(0)
    np.testing.assert_allclose(df["polygon_amplitude_um"], [x["polygon_amplitude_um"] for x in hist], rtol=1e-9)
    assert df["dominant_order"].tolist() == [x["dominant_order"] for x in hist]
    assert df["locked"].tolist() == [x["locked"] for x in hist]


def test_spectral_line_matches_the_refined_fit(calibrated):
    # the fleet's cheap line estimate (padded FFT of Fτ at 5 kHz) against the damped-sine
    # fit on the 20 kHz history of the same wheels (docs/performance.md: within 0.01 Hz)
    from fleetwear.engine.batch import EngineState, WheelBatch
    from fleetwear.engine.taichi_engine import TaichiEngine
    from fleetwear.engine.line import creep_force_line_hz
    from fleetwear.fleet.run.simulate import LINE_RECORD_EVERY
    batch = WheelBatch.from_values(calibrated, speed_kmh=np.linspace(200, 320, 8))
    engine = TaichiEngine(calibrated)
    spun = engine.run(batch, EngineState.steady_sliding(calibrated, batch, perturbation_m=1e-7), 0.2).state
    window = 20 / (batch.speed_m_s.min() / (np.pi * 0.92))
    window = np.ceil(window / engine.dt_s) * engine.dt_s
    fine = engine.run(batch, spun, window, record_every=4, record=("force",))
    coarse = engine.run(batch, spun, window, record_every=LINE_RECORD_EVERY, record=("force",))
    ex = fine.self_excited()
    assert ex.sum() >= 6
    ref = creep_force_line_hz(calibrated, fine, ex, "refined")
    cheap = creep_force_line_hz(calibrated, coarse, ex, "spectral")
    assert np.nanmax(np.abs(cheap - ref)) < 0.01
