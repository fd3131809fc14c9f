"""A non-editable install: build a wheel, install it into a directory, run the CLI from elsewhere.

Checks that the package data (presets, Table 1 of Dong & Cao 2022, the demo config) lies
inside the installed package, so that ``fleetwear validate`` (no ``--field``) and
``fleetwear demo`` work without a source checkout. The wheel is built from a copy of the
sources in a temporary directory (setuptools writes ``build/`` and ``*.egg-info`` beside
``pyproject.toml``; the checkout is left alone).
"""
import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
DATA_FILES = ("fleetwear/data/dong_cao_2022_table1.csv", "fleetwear/data/crh3-fleet.toml",
              "fleetwear/presets/dong-cao-2022-calibrated.toml", "fleetwear/presets/dong-cao-2022.toml")


def _setuptools_is_new_enough() -> bool:
    """Whether this interpreter's setuptools can build the project without build isolation
    (``build-system.requires`` asks for setuptools >= 77: PEP 639 ``license`` strings)."""
    try:
        major = int(version("setuptools").split(".")[0])
    except (PackageNotFoundError, ValueError):
        return False
    return major >= 77


def _build_wheel(src: Path, dist: Path) -> Path:
    """``pip wheel`` of ``src`` into ``dist``: without build isolation where the installed
    setuptools is new enough, else isolated (pip fetches setuptools from its configured index)."""
    base = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(src)]
    tries = ([base[:4] + ["--no-build-isolation"] + base[4:]] if _setuptools_is_new_enough() else []) + [base]
    errors = []
    for cmd in tries:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        wheels = sorted(dist.glob("fleetwear-*.whl"))
        if r.returncode == 0 and wheels:
            return wheels[-1]
        errors.append(f"$ {' '.join(cmd)}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    pytest.fail("could not build a wheel:\n" + "\n".join(errors))


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site directory, working directory, environment) of a wheel installed with --target."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "fleetwear", src / "fleetwear",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    wheel = _build_wheel(src, tmp / "dist")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    assert set(DATA_FILES) <= names, sorted(set(DATA_FILES) - names)

    site = tmp / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                        "--target", str(site), str(wheel)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    work = tmp / "work"                      # not the checkout: nothing of it on sys.path
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), MPLBACKEND="Agg")
    return site, work, env


def _run(installed, *args, timeout=300):
    site, work, env = installed
    return subprocess.run([sys.executable, *args], cwd=work, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_imports_from_the_installed_package(installed):
    site = installed[0]
    code = (
        "import json, fleetwear, importlib.metadata as md\n"
        "from fleetwear.data import demo_config_path, field_table1_path\n"
        "from fleetwear.io.field import DEFAULT_FIELD_FILE as io_field\n"
        "from fleetwear.presets import PRESET_DIR\n"
        "from fleetwear.reporting.rundir import DEFAULT_FIELD_FILE as report_field\n"
        "paths = [fleetwear.__file__, field_table1_path(), demo_config_path(), io_field,\n"
        "         report_field, PRESET_DIR, md.distribution('fleetwear').locate_file('')]\n"
        "print(json.dumps({'version': fleetwear.__version__, 'paths': [str(p) for p in paths],\n"
        "                  'files': [p.is_file() for p in (field_table1_path(), demo_config_path())]}))\n"
    )
    r = _run(installed, "-c", code, timeout=120)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["version"] == PROJECT["version"]
    for p in got["paths"]:
        assert Path(p).resolve().is_relative_to(site.resolve()), p
    assert got["files"] == [True, True]


def test_validate_uses_the_shipped_table1(installed):
    site = installed[0]
    r = _run(installed, "-m", "fleetwear", "validate", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    obj = json.loads(r.stdout)
    assert obj["all_ok"] is True
    assert [c["case"] for c in obj["cases"]] == ["crh3-915", "crh3-875", "crh3-830"]
    assert all(c["ok"] for c in obj["cases"])
    assert Path(obj["field"]).resolve().is_relative_to(site.resolve())


def test_demo_runs_the_shipped_fleet_config(installed, tmp_path):
    # --no-paper: the paper's figures need only the presets (checked above) and take ~1 min;
    # 2 wheels of the shipped mixed-age fleet: their tables cover 300,000 km (~10 s to build)
    out = tmp_path / "demo"
    r = _run(installed, "-m", "fleetwear", "demo", "--out", str(out), "--wheels", "2",
             "--horizon-km", "20000", "--no-paper", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    obj = json.loads(r.stdout)
    assert obj["paper"] == []
    assert all(Path(f).is_file() for f in obj["figures"])
    run_dir = Path(obj["fleet"]["out"])
    assert run_dir == out / "crh3-fleet"
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    assert (summary["wheels"], summary["horizon_km"]) == (2, 20000.0)   # --wheels, --horizon-km
    assert [c["case"] for c in summary["field_check"]["cases"]] == ["crh3-915", "crh3-875", "crh3-830"]
