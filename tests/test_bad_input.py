"""Nonsense is refused before any work: one line on stderr, exit code 2, no traceback,
nothing written (every row of the hostile tester's table, issue 13)."""
import shutil
from pathlib import Path

import pytest
from fleet_cases import SHARD_TOML

import fleetwear
from fleetwear.cli.main import main
from fleetwear.errors import UserInputError

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ROOT / "configs" / "calibration-targets.toml"
CONFIG = ROOT / "configs" / "crh3-fleet.toml"
POLICY_SPACE = ROOT / "configs" / "policy-space.toml"
SENSITIVITY_SPACE = ROOT / "configs" / "sensitivity-space.toml"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two complete run directories (a tiny fleet), and a copy with a corrupt summary.json."""
    d = tmp_path_factory.mktemp("runs")
    cfg = fleetwear.load_config(fleetwear.fleet.parse_config(SHARD_TOML, name="shards"), horizon_km=10000)
    fleetwear.run(cfg, d / "a", progress=False)
    shutil.copytree(d / "a", d / "b")
    shutil.copytree(d / "a", d / "corrupt")
    (d / "corrupt" / "summary.json").write_text("{ not json")
    return d


def rows(runs: Path, work: Path):
    """(argv, the option or key the one line must name)."""
    (work / "afile").write_text("a file, not a directory")
    (work / "outdir").mkdir()
    deep = work / "deep.toml"
    deep.write_text(CONFIG.read_text().replace("window_revolutions = 20", "window_revolutions = 1e8"))
    a, b, bad = str(runs / "a"), str(runs / "b"), str(runs / "corrupt")
    return [
        (["stability", "--speed-kmh", "1e308"], "--speed-kmh"),
        (["stability", "--beta", "1", "--load-kn", "1e308"], "--load-kn"),
        (["stability", "--beta", "1", "--damping-ratio", "1e308"], "--damping-ratio"),
        (["hopf", "--vary", "beta", "--from", "1e300"], "--from"),
        (["simulate", "--speed-kmh", "1e308"], "--speed-kmh"),
        (["simulate", "--speed-kmh", "300", "--revolutions", "1e9"], "--revolutions"),
        (["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1", "--window-s", "1e9",
          "--out", "b.parquet"], "--window-s"),
        (["run", str(deep), "--out", "deep"], "run.window_revolutions"),
        (["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1", "--points", "100000000",
          "--out", "b.parquet"], "--points"),
        (["calibrate", "--targets", str(TARGETS), "--out", "outdir"], "--out"),
        (["calibrate", "--targets", str(TARGETS), "--out", "/proc/fleetwear-test.toml"], "--out"),
        (["calibrate", "--targets", str(TARGETS), "--out", "fit.toml", "--seed", "-1"], "--seed"),
        (["run", str(CONFIG), "--seed", "12345678901234567890123", "--out", "s"], "--seed"),
        (["run", str(CONFIG), "--out", "/proc/fleetwear-test"], "--out"),
        (["run", str(CONFIG), "--out", "afile/run"], "--out"),
        (["paper", "--out", "/proc/fleetwear-test"], "--out"),
        (["paper", "--out", "afile/paper"], "--out"),
        (["compare", a, b, "--out", "/proc/fleetwear-test.html"], "--out"),
        (["compare", a, b, "--out", "afile/cmp.html"], "--out"),
        (["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1", "--out", "/proc/b.parquet"], "--out"),
        (["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1", "--out", "afile/b.parquet"], "--out"),
        (["report", bad], "summary.json"),
        (["compare", a, bad, "--out", "cmp.html"], "summary.json"),
        (["run", str(CONFIG), "--threads", "100000", "--out", "t"], "--threads"),
        (["run", str(CONFIG), "--workers", "1000", "--out", "w"], "--workers"),
        (["run", str(CONFIG), "--wheels", "100000000", "--out", "n"], "--wheels"),
        (["run", str(CONFIG), "--wheels", "5000000", "--out", "n"], "--yes"),
        (["run", str(CONFIG), "--horizon-km", "1e308", "--out", "h"], "--horizon-km"),
        (["run", str(CONFIG), "--out", ""], "--out"),
        # a cluster of 99,999 workers never started and never ended; 12 runs of 10^7 wheels began
        (["optimise", str(CONFIG), "--space", str(POLICY_SPACE), "--out", "o", "--workers", "99999"], "--workers"),
        (["sensitivity", str(CONFIG), "--space", str(SENSITIVITY_SPACE), "--out", "s", "--workers", "1000"],
         "--workers"),
        (["optimise", str(CONFIG), "--space", str(POLICY_SPACE), "--out", "o", "--wheels", "10000000"], "--yes"),
        (["sensitivity", str(CONFIG), "--space", str(SENSITIVITY_SPACE), "--out", "s", "--wheels", "100000"],
         "--yes"),
    ]


N_ROWS = 33


def test_the_table_is_complete(two_runs, tmp_path):
    assert len(rows(two_runs, tmp_path)) == N_ROWS


@pytest.mark.parametrize("row", range(N_ROWS))
def test_refused_in_one_line_with_exit_2_and_nothing_written(two_runs, tmp_path, monkeypatch, capsys, row):
    work = tmp_path / "work"
    work.mkdir()
    argv, needle = rows(two_runs, work)[row]
    monkeypatch.chdir(work)
    before = sorted(p.relative_to(work) for p in work.rglob("*"))
    runs_before = sorted((p.relative_to(two_runs), p.stat().st_mtime_ns) for p in two_runs.rglob("*"))
    try:
        rc = main(argv)
    except SystemExit as exc:           # argparse's own one-line errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, (argv, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0], (needle, lines[0])
    assert sorted(p.relative_to(work) for p in work.rglob("*")) == before      # nothing written
    assert sorted((p.relative_to(two_runs), p.stat().st_mtime_ns) for p in two_runs.rglob("*")) == runs_before


def test_an_environment_error_is_one_line_and_a_bug_says_so(monkeypatch, capsys):
    from fleetwear.cli import main as cli_main

    def disk_full(args):
        raise OSError(28, "No space left on device", "/data/run/part.parquet")
    monkeypatch.setitem(cli_main.COMMANDS, "stability",
                        cli_main.COMMANDS["stability"].__class__("stability", "", lambda p: None, disk_full))
    assert main(["stability"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "part.parquet" in err

    def bug(args):
        raise ZeroDivisionError("oops")
    monkeypatch.setitem(cli_main.COMMANDS, "stability",
                        cli_main.COMMANDS["stability"].__class__("stability", "", lambda p: None, bug))
    assert main(["stability"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" in err and "report" in err


@pytest.mark.parametrize("threads", ["abc", "0", "-2", "1.5", "99999"])
def test_a_bad_thread_count_in_the_environment_is_a_user_error(monkeypatch, capsys, threads):
    monkeypatch.setenv("FLEETWEAR_THREADS", threads)
    assert main(["stability", "--speed-kmh", "300"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "FLEETWEAR_THREADS" in err and repr(threads) in err and "bug" not in err


def test_a_thread_count_is_bounded_and_capped_at_the_cpus():
    """FLEETWEAR_THREADS=99999 once started 32,000 threads (issue 31): above MAX_THREADS it is refused,
    above the CPUs it runs as many threads as there are CPUs."""
    from fleetwear import taichi_runtime as rt
    with pytest.raises(ValueError, match="1..1024"):
        rt._requested_threads(99999)
    assert rt._requested_threads(rt.MAX_THREADS) == rt.available_cpus() == rt._requested_threads(None)
    assert rt._requested_threads(1) == 1 and rt._requested_threads("1") == 1
    with pytest.raises(UserInputError, match="run.threads"):
        fleetwear.fleet.parse_config(SHARD_TOML.replace("threads = 1", "threads = 99999"), name="shards")


def test_messages_show_plain_numbers_and_a_table_by_its_keys(tmp_path, capsys):
    import numpy as np

    assert str(UserInputError("x", np.float64(-874.894), "> 0")) == "x: got -874.894, expected > 0"
    assert "got 3," in str(UserInputError("n", np.int16(3), "more"))
    bad = tmp_path / "typo.toml"
    bad.write_text(CONFIG.read_text().replace("[maintenance]", "[maintenence]"))
    assert main(["run", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean 'maintenance'" in err
    assert "250000" not in err and "a table (interval_km, threshold_orders, cut_margin_mm, residual_roughness_um, ...)" in err


def test_the_core_names_parameters_and_the_cli_shows_flags():
    """The core keys an error by the parameter's name; the CLI's one table, read off its
    parser, turns that and every `name` in the text into the flag."""
    from fleetwear.cli.flags import as_cli, flag_table
    from fleetwear.cli.main import build_parser
    from fleetwear.errors import UserInputError
    table = flag_table(build_parser())
    assert table["speed_kmh"] == "--speed-kmh" and table["lo"] == "--from" and table["hi"] == "--to"
    err = UserInputError("hi", 0.5, "a value above `lo` (1)")
    assert str(err) == "hi: got 0.5, expected a value above `lo` (1)"
    assert as_cli(err, table) == "--to: got 0.5, expected a value above --from (1)"
    assert as_cli(UserInputError("speed_kmh/beta", None, "one of them"), table) == \
        "--speed-kmh/--beta: got None, expected one of them"
    assert as_cli(UserInputError("run.step_km", 3, "`unknown` stays"), table) == \
        "run.step_km: got 3, expected `unknown` stays"          # a config key, a name with no flag
    for dest, flag in table.items():                           # one flag per parameter name
        assert flag.startswith("--") and (flag[2:].replace("-", "_") == dest or dest in ("lo", "hi"))


def test_an_empty_routes_table_is_refused_not_replaced_by_the_default_route():
    """Issue 31: ``operation.routes = {}`` silently became the default route."""
    import tomllib
    data = tomllib.loads(CONFIG.read_text(encoding="utf-8"))
    data["operation"]["routes"] = {}
    data["operation"].pop("route_shares", None)
    with pytest.raises(UserInputError, match="operation.routes"):
        fleetwear.load_config(data)
    del data["operation"]["routes"]                  # no table at all: the default route, as documented
    assert len(fleetwear.load_config(data).operation.routes) == 1


@pytest.mark.parametrize("argv, key", [(["evolve", "--speed-kmh", "300", "--distance-km", "1e12"], "--distance-km"),
                                       (["evolve", "--speed-kmh", "300", "--distance-km", "1e6", "--step-km", "1"], "--step-km")])
def test_a_study_distance_is_bounded_before_any_work(argv, key, capsys):
    """Issue 31: ``evolve --distance-km 1e12`` was accepted and never ended."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err and "bug" not in err


def _edited(tmp_path, change) -> Path:
    """``configs/crh3-fleet.toml`` with ``change(data)`` applied, written to a file."""
    import tomllib

    from fleetwear.presets import dump_toml
    data = tomllib.loads(CONFIG.read_text(encoding="utf-8"))
    change(data)
    path = tmp_path / "edited.toml"
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def _set(*path_value):
    *path, value = path_value

    def change(data):
        d = data
        for k in path[:-1]:
            d = d.setdefault(k, {})
        d[path[-1]] = value
    return change


@pytest.fixture
def no_work(monkeypatch):
    """Accepted input stops where the work would begin (an old bound's absence fails fast, not in hours)."""
    from fleetwear.engine.taichi_engine import TaichiEngine

    def started(*a, **k):
        raise SystemExit("started")
    monkeypatch.setattr(fleetwear.api, "run", started)
    monkeypatch.setattr(TaichiEngine, "__init__", started)


CONFIG_BOUNDS = [     # issue 31, item 5: each was accepted, and failed late or never ended
    (_set("operation", "routes", "main", "speeds_kmh", [700.0]), "operation.routes.main.speeds_kmh[0]", "600"),
    (_set("operation", "routes", "main", "speeds_kmh", [0.5]), "operation.routes.main.speeds_kmh[0]", "[1, 600]"),
    (_set("operation", "routes", "main", "speed_sd_kmh", 1e9), "operation.routes.main.speed_sd_kmh", "+ 3 sd"),
    (_set("maintenance", "residual_roughness_um", {"dist": "lognormal", "median": 1e9, "sigma": 0.5}),
     "maintenance.residual_roughness_um.median", "at most 100"),
    (_set("maintenance", "residual_roughness_um", 5e5), "maintenance.residual_roughness_um", "at most 100"),
    (_set("run", "start_date", "9999-12-31"), "run.start_date", "2999-12-31"),
    (_set("operation", "daily_km", {"dist": "uniform", "low": 1e-6, "high": 2500.0}), "run.horizon_km", "days"),
    (_set("operation", "daily_km", {"dist": "uniform", "low": 1500.0, "high": 1e6}), "operation.daily_km.high",
     "14400"),
    (_set("fleet", "load_n", {"dist": "normal", "mean": 80e3, "sd": 4e3, "low": 68e3, "high": 6e5}),
     "fleet.load_n.high", "500000"),
    (_set("fleet", "load_n", 1e-300), "fleet.load_n", "1000 N"),
    (_set("fleet", "car_load_n", [1e9] * 8), "fleet.car_load_n[0]", "500000"),
    (_set("maintenance", "threshold_db", 1e300), "maintenance.threshold_db", "[-60, 70] dB"),
    (_set("maintenance", "watch_level_db", -1e3), "maintenance.watch_level_db", "[-60, 70] dB"),
    (_set("maintenance", "interval_km", 1e300), "maintenance.interval_km", "1e+08"),
    (_set("fleet", "cars_per_trainset", 10**6), "fleet.cars_per_trainset", "1000"),
    (_set("fleet", "wheels_per_car", 10**4), "fleet.wheels_per_car", "100"),
    (_set("fleet", "trainsets", 10**6), "fleet.trainsets", "10000000 wheels"),
    (_set("run", "checkpoint_every", 10**9), "run.checkpoint_every", "100000"),
    (_set("run", "shard_wheels", 10**12), "run.shard_wheels", "10000000"),
    (_set("run", "step_km", 1.0), "run.step_km", "at most 100000 steps"),
    (_set("run", "step_km", 5e-307), "run.step_km", "is inf"),            # the message overflowed
    (_set("physics", "tables", {"diameter_step_mm": 1e-243}), "physics.tables.diameter_step_mm", "[0.1, 100]"),
    (lambda d: (_set("run", "step_km", 100.0)(d), _set("physics", "tables", {"length_km": 1e8})(d)),
     "physics.tables.length_km", "at most 100000 steps"),                  # tables of 10⁶ steps each
    (_set("operation", "speed_hold_km", 1e-300), "operation.speed_hold_km", "[1, 1e+08] km"),   # overflowed late
    (_set("physics", "overrides", {"modal_mass_kg": 1e300}), "physics.overrides.modal_mass_kg", "2 t"),
    (_set("physics", "overrides", {"mu_sliding": 7.0}), "physics.overrides.mu_sliding", "[0, 2]"),
    (_set("name", 3), "name", "a string"),                                # was shown as calibrate's --name
]


@pytest.mark.parametrize("change, key, needle", CONFIG_BOUNDS, ids=[f"{k}-{i}" for i, (_, k, _) in enumerate(CONFIG_BOUNDS)])
def test_a_config_value_beyond_its_physical_range_is_refused_at_load(tmp_path, capsys, no_work, change, key, needle):
    out = tmp_path / "run"
    rc = main(["run", str(_edited(tmp_path, change)), "--out", str(out), "--no-progress", "--yes"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "bug" not in err, err
    assert f"error: {key}: got " in err and needle in err, err
    assert not out.exists()


CLI_BOUNDS = [       # issue 31, items 5 and 7: accepted (some ran for ever), or an internal error
    (["run", str(CONFIG), "--horizon-km", "1e8", "--out", "h"], "--horizon-km"),          # with a late start
    (["run", str(CONFIG), "--shard-wheels", "1000000000000", "--out", "s"], "--shard-wheels"),
    (["growth-map", "--speeds-kmh", "0:1e15:1", "--out", "g.parquet"], "--speeds-kmh"),    # allocated first
    (["growth-map", "--speeds-kmh", "300,900", "--out", "g.parquet"], "--speeds-kmh"),
    (["growth-map", "--probe-um", "1e9", "--out", "g.parquet"], "--probe-um"),
    (["evolve", "--speed-kmh", "300", "--kick-m", "1"], "--kick-m"),
    (["evolve", "--speed-kmh", "300", "--spinup-s", "1e9"], "--spinup-s"),
    (["evolve", "--speed-kmh", "300", "--theta0-deg", "1e300"], "--theta0-deg"),
    (["evolve", "--speed-kmh", "300", "--roughness-um", "1e6"], "--roughness-um"),
    (["evolve", "--speed-kmh=300", "--distance-km=1e-23"], None),                         # was an IndexError
    (["simulate", "--speed-kmh", "300", "--nd", "1e9"], "--nd"),
    (["simulate", "--speed-kmh", "300", "--step-km", "1e300"], "--step-km"),
    (["stability", "--speed-kmh", "300", "--load-kn", "1e-300"], "--load-kn"),            # overflowed
    (["stability", "--beta", "1e-300"], "--beta"),
    (["hopf", "--vary", "beta", "--from", "0", "--to", "3"], "--from"),                     # NaN Jacobian
    (["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1e300", "--out", "b.parquet"], "--to"),
    (["bifurcation", "--vary", "load", "--from", "50", "--to", "90", "--beta", "1e300", "--out", "b.parquet"], "--beta"),
    (["paper", "--only", "fig10bi", "--distance-km", "1e12", "--out", "p"], "--distance-km"),
    (["paper", "--only", "fig10bi", "--aligned-revolutions", "1000000", "--out", "p"], "--aligned-revolutions"),
    (["bench", "--no-per-core", "--no-fleet", "--window", "1e9"], "--window"),
    (["bench", "--no-per-core", "--no-fleet", "--sizes", "0"], "--sizes"),
    (["optimise", str(CONFIG), "--space", str(ROOT / "configs" / "policy-space.toml"), "--trials=--"], "--trials"),
]


@pytest.mark.parametrize("argv, flag", CLI_BOUNDS, ids=[" ".join(a[:1] + [f or "ok"]) for a, f in CLI_BOUNDS])
def test_a_cli_number_beyond_its_physical_range_is_refused_before_any_work(tmp_path, monkeypatch, capsys, no_work,
                                                                            argv, flag):
    late = _edited(tmp_path, _set("run", "start_date", "2990-01-01"))
    argv = [str(late) if a == str(CONFIG) and "--horizon-km" in argv else a for a in argv]
    monkeypatch.chdir(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    if flag is None:                     # accepted: the work would start, no internal error first
        assert rc == "started" and "bug" not in err, err
        return
    assert rc == 2 and err.count("\n") == 1 and flag in err and "bug" not in err, err
    assert sorted(tmp_path.rglob("*")) == before


def test_an_output_path_that_is_not_utf8_is_refused_before_any_work(tmp_path, capsys, no_work):
    """``--out`` with bytes that are not UTF-8 failed in pyarrow after the run had started."""
    import os
    bad = os.fsdecode(str(tmp_path).encode() + b"/\xff\xfe")
    for argv in (["run", str(CONFIG), "--out", bad], ["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1",
                                                        "--out", bad + ".parquet"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--out" in err and "UTF-8" in err, err
    assert list(tmp_path.iterdir()) == []
    config = os.fsencode(bad) + b".toml"                # a config at such a path is read, and the run starts
    Path(config.decode("utf-8", "surrogateescape")).write_bytes(CONFIG.read_bytes())
    with pytest.raises(SystemExit, match="started"):
        main(["run", os.fsdecode(config), "--out", str(tmp_path / "run")])
    assert "bug" not in capsys.readouterr().err


def test_a_cache_that_is_a_file_is_refused_and_an_unwritable_one_is_noted(tmp_path, monkeypatch, capsys, no_work):
    """``FLEETWEAR_CACHE`` naming a file made every run rebuild its tables without a word; a read-only
    cache lost the reduced model's tables after they were built (mkdir outside the try)."""
    from fleetwear.growth.trajectories import TrajectoryCache
    (tmp_path / "afile").write_text("not a folder")
    for cache in (tmp_path / "afile", tmp_path / "afile" / "sub"):
        monkeypatch.setenv("FLEETWEAR_CACHE", str(cache))
        assert main(["run", str(CONFIG), "--out", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "FLEETWEAR_CACHE" in err and str(cache) in err, err
    monkeypatch.setenv("FLEETWEAR_CACHE", "/proc/fleetwear-cache")          # cannot be written, even by root
    cache = TrajectoryCache(params=None, step_km=1e4, n_steps=1)
    cache.add([], [])
    cache.add([], [])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot be written" in err and "FLEETWEAR_CACHE" in err, err


@pytest.mark.parametrize("home", [None, "afile", "/proc"])
def test_taichi_survives_a_missing_or_unwritable_home(tmp_path, home):
    """Without HOME Taichi aborted in C++ as it was imported (exit 134); with one it cannot write it
    crashed at exit (139)."""
    import os
    import subprocess
    import sys
    (tmp_path / "afile").write_text("not a folder")
    env = {k: v for k, v in os.environ.items() if k not in ("HOME", "XDG_CACHE_HOME")}
    if home is not None:
        env["HOME"] = str(tmp_path / home) if home == "afile" else home
    script = tmp_path / "kernel.py"                       # Taichi reads a kernel's source from its file
    script.write_text("import os\nimport fleetwear.engine\nfrom fleetwear import taichi_runtime as rt\n"
                      "ti = rt.init(threads=1)\n\n\n@ti.kernel\ndef one() -> ti.i32:\n    return 1\n\n\n"
                      "assert one() == 1\nprint(os.environ['XDG_CACHE_HOME'])\n")
    r = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1].startswith(os.path.join(__import__("tempfile").gettempdir(), "fleetwear-"))
