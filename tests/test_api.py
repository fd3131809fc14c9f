"""The public API (docs/api.md): its example run end to end, and the API, the run directory
and the CLI giving the same rows and the same dicts."""
import contextlib
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import fleetwear

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "api.md"


def doc_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)


@pytest.fixture(scope="module")
def doc_run(tmp_path_factory):
    """docs/api.md's Python blocks, executed in order in one namespace, from a directory that
    holds the repository's configs/ (as a user would run them from a clone)."""
    d = tmp_path_factory.mktemp("api")
    (d / "configs").symlink_to(ROOT / "configs")
    ns = {}
    cwd = os.getcwd()
    os.chdir(d)
    try:
        for block in doc_blocks():
            exec(compile(block, str(DOC), "exec"), ns)
    finally:
        os.chdir(cwd)
    return d, ns


def test_docs_example_runs_and_reads_back(doc_run):
    d, ns = doc_run
    assert len(doc_blocks()) >= 6
    result, again = ns["result"], ns["again"]
    assert isinstance(result, fleetwear.FleetResult) and isinstance(again, fleetwear.FleetResult)
    assert result.run_dir == (d / "runs" / "base").absolute() and again.run_dir == result.run_dir
    assert len(result.lifecycle) == 8 * 2 and result.summary.wheels == 8
    # every summary entry is an attribute, read-only: a nested entry comes back as a copy
    s = result.summary
    s.polygon_level_db["p95"] = -1.0
    assert s.polygon_level_db["p95"] == s.to_dict()["polygon_level_db"]["p95"] != -1.0
    with pytest.warns(DeprecationWarning, match="reprofilings_per_wheel_per_million_km"):
        assert s.reprofilings_per_million_km == s.reprofilings_per_wheel_per_million_km
    with pytest.warns(DeprecationWarning, match="replacements_per_wheel_per_million_km"):
        assert s.replacements_per_million_km == s.replacements_per_wheel_per_million_km
    # the orders are pandas' nullable Int16, as in Parquet (null: uniform or not self-excited)
    for r in (result, again):
        assert str(r.lifecycle["dominant_order"].dtype) == "Int16"
        assert str(r.lifecycle["wheel_id"].dtype) == "int32"
    assert sorted(p.name for p in (d / "runs" / "base").iterdir()) == sorted(
        ["lifecycle.parquet", "events.parquet", "profiles.parquet", "wheels.parquet", "summary.json",
         "report.html", "worklist.csv", "run.json"])
    assert (d / "runs" / "compare.html").read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert (d / "runs" / "base-report.html").is_file()
    assert list(ns["table"]["run"]) == ["base", "threshold-0db"]
    assert ns["what_if"].run_dir is None                     # an in-memory run
    # a 0 dB threshold on the same wheels reprofiles at least as often
    assert ns["what_if"].summary.reprofilings_per_wheel_per_million_km >= result.summary.reprofilings_per_wheel_per_million_km
    assert ns["v"].all_ok and [c["predicted_order"] for c in ns["v"].cases] == [20, 19, 18]


def test_cli_run_gives_the_api_rows(doc_run, tmp_path):
    """`fleetwear run` of the same config and overrides writes the rows fleetwear.run returned
    (and load_run read), and prints the summary the API holds."""
    d, ns = doc_run
    out = tmp_path / "cli"
    # the example's config: the shipped one less its wheels' ages (new wheels)
    shipped = (ROOT / "configs" / "crh3-fleet.toml").read_text(encoding="utf-8")
    config = tmp_path / "crh3-fleet.toml"
    config.write_text(re.sub(r"(?m)^initial_age_km = .*\n", "", shipped, count=1), encoding="utf-8")
    assert "initial_age_km" not in config.read_text(encoding="utf-8").split("[operation]")[0]
    proc = subprocess.run([sys.executable, "-m", "fleetwear", "run", str(config),
                           "--wheels", "8", "--horizon-km", "20000", "--threads", "2", "--out", str(out),
                           "--json", "--no-progress"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    printed = json.loads(proc.stdout)
    cli = fleetwear.load_run(out)
    pd.testing.assert_frame_equal(cli.lifecycle, ns["result"].lifecycle)
    pd.testing.assert_frame_equal(cli.events, ns["result"].events)
    pd.testing.assert_frame_equal(cli.fleet, ns["result"].fleet)
    api_summary = ns["result"].summary.to_dict()
    for k in ("reprofilings_per_wheel_per_million_km", "mean_wheel_life_years", "field_check",
              "polygon_level_db", "dominant_order_by_diameter_band"):
        assert printed[k] == api_summary[k], k
    assert printed["run_dir"] == str(out.absolute())
    pd.testing.assert_frame_equal(fleetwear.load_run(d / "runs" / "base").events, ns["result"].events)


def test_study_dicts_are_what_the_cli_prints(capsys):
    from fleetwear.cli.main import main
    r = fleetwear.stability("dong-cao-2022-calibrated", 300.0, load_kn=75.0)
    assert main(["stability", "--speed-kmh", "300", "--load-kn", "75", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == r.to_dict()
    h = fleetwear.hopf(vary="beta")
    assert main(["hopf", "--vary", "beta", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == h.to_dict()
    assert r.frequency_hz == r["frequency_hz"] and not r.stable
    with pytest.raises(fleetwear.errors.UserInputError, match="^load_kn: got -1"):
        fleetwear.stability(speed_kmh=300, load_kn=-1)
    # the CLI says the same with the flag
    assert main(["stability", "--speed-kmh", "300", "--load-kn", "-1"]) == 2
    assert capsys.readouterr().err.startswith("fleetwear stability: error: --load-kn: got -1")


def test_load_config_takes_a_dict_a_path_and_a_config():
    import tomllib
    path = ROOT / "configs" / "crh3-fleet.toml"
    a = fleetwear.load_config(path, wheels=8)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    b = fleetwear.load_config(data, wheels=8)
    assert a.fleet == b.fleet and a.run == b.run and a.maintenance == b.maintenance
    assert fleetwear.load_config(a) is a and fleetwear.load_config(a, seed=5).run.seed == 5
    with pytest.raises(fleetwear.errors.UserInputError, match="fleet.wheelz"):
        fleetwear.load_config({**data, "fleet": {**data["fleet"], "wheelz": 3}})


def test_import_is_cheap_and_leaves_matplotlib_alone():
    code = ("import sys, fleetwear; import fleetwear.reporting, fleetwear.fleet; "
            "print(sorted(m for m in ('taichi', 'matplotlib.pyplot') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]"


def test_the_api_names_are_one_list():
    import inspect

    from fleetwear import api
    defined = {n for n, v in vars(api).items()
               if not n.startswith("_") and inspect.isfunction(v) and v.__module__ == "fleetwear.api"}
    assert defined <= set(api.__all__)               # no public function left out (validate_growth was)
    assert list(api.__all__) == list(fleetwear.API_NAMES)
    assert all(getattr(fleetwear, n) is getattr(api, n) for n in api.__all__)


def test_the_report_function_is_not_shadowed_by_a_subpackage():
    import fleetwear.reporting  # noqa: F401  (importing it must not replace fleetwear.report)
    assert callable(fleetwear.report) and fleetwear.report is fleetwear.api.report
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert set(fleetwear.__all__) >= {"run", "load_run", "report", "compare", "init", "load_config"}
