"""Fuzzing the inputs (issue 31, item 7): fleet configs built from the shipped ones with a key
mutated around and beyond its range (negative, zero, huge, NaN/inf, wrong type, empty tables,
strings, dates), and CLI numbers around and beyond every option's range. Each case runs the CLI
in-process and must exit 0 or 2, never 1 and never a traceback; a refusal is one stderr line that
names the key or option, and leaves nothing behind.

Work is never started: ``fleetwear.api.run``, ``optimise`` and ``sensitivity``, a Dask
``LocalCluster``, the Taichi engine's constructor and the calibration's fit are replaced by
:class:`Started`, so an accepted input stops where the work would begin (every check has run).
``make test`` runs :data:`FAST` cases of each kind; ``pytest -m slow tests/test_fuzz.py`` runs
:data:`SLOW` (``docs/reliability.md``, "Bad inputs tried").
"""
import json
import math
import os
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

import fleetwear.api
import fleetwear.calibration
from fleetwear.cli.main import main
from fleetwear.engine.taichi_engine import TaichiEngine
from fleetwear.fleet import config_from_dict
from fleetwear.fleet.config import defaults
from fleetwear.fleet.config.checks import quoted_key
from fleetwear.presets import dump_toml

# no .hypothesis/ in the tree: its database is off (``database=None``), its cache of constants goes here
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "fleetwear-hypothesis")

ROOT = Path(__file__).resolve().parents[1]
BASES = {p.name: tomllib.loads(p.read_text(encoding="utf-8")) for p in sorted((ROOT / "configs").glob("crh3-*.toml"))}

FAST, SLOW = 400, 5000
"""Cases per test in ``make test`` and with ``-m slow``."""


class Started(SystemExit):
    """The input was accepted: the work would begin here."""


def _started(*args, **kwargs):
    raise Started("started")


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    monkeypatch.setattr(fleetwear.api, "run", _started)
    monkeypatch.setattr(fleetwear.api, "optimise", _started)        # the CLI checked all before calling them
    monkeypatch.setattr(fleetwear.api, "sensitivity", _started)
    try:
        import distributed
        monkeypatch.setattr(distributed, "LocalCluster", _started)       # --workers: no cluster started
    except ImportError:
        pass
    monkeypatch.setattr(TaichiEngine, "__init__", _started)
    monkeypatch.setattr(fleetwear.calibration, "calibrate", _started)     # its fits start without Taichi
    monkeypatch.chdir(tmp_path)


def _near(x: float) -> list:
    """Values around ``x``: itself, a hair either side, its negative, far above and below."""
    return [x, x * (1 + 1e-12) + 1e-300, x * (1 - 1e-12) - 1e-300, -x, x * 1e3, x / 1e3, x * 1e9, x + 1, x - 1]


BOUNDS = [defaults.MAX_WHEELS, defaults.MAX_HORIZON_KM, defaults.MAX_SPEED_KMH, defaults.MAX_LOAD_KN * 1e3,
          defaults.MAX_DAILY_KM, defaults.MAX_RESIDUAL_ROUGHNESS_UM, defaults.MAX_STEPS, defaults.MAX_SEED,
          defaults.MAX_CARS_PER_TRAINSET, defaults.MAX_WHEELS_PER_CAR, defaults.MAX_AUDIT_WHEELS,
          defaults.MAX_WINDOW_REVOLUTIONS, *defaults.LEVEL_RANGE_DB, 1024, 1.0, 0.0]
"""The ends of the ranges, so that the fuzzer tries both sides of each."""

NUMBERS = [0, -1, -0.0, 1e-300, 0.5, 1, 3, 100, 1e5, 1e9, 1e12, 1e300, 1.7976931348623157e308, -1e300,
           2**53 + 1, 2**63 - 1, 2**63, 2**64, 10**30, math.nan, math.inf, -math.inf,
           *(v for b in BOUNDS for v in (b, b + 1, b * (1 + 1e-12), -b))]
OTHERS = [True, False, "abc", "", "1e3", "nan", [], [1.0], [math.nan], {}, {"dist": "fixed", "value": 1.0},
          {"dist": "normal", "mean": 300.0, "sd": 1e9}, {"dist": "lognormal", "median": 1e9, "sigma": 0.5},
          {"dist": "uniform", "low": 0.0, "high": 1e308}, "2027-01-15", "9999-12-31", "0001-01-01", "2999-06-30"]

EXTRA = {("run", "start_date"): "2027-01-15", ("run", "shard_wheels"): 64, ("run", "audit_wheels"): 8,
         ("run", "horizon_years"): 5.0, ("run", "checkpoint_every"): 10, ("fleet", "wheels"): 2560,
         ("fleet", "car_load_n"): [80e3] * 8, ("maintenance", "threshold_db"): 12.0,
         ("maintenance", "watch_level_db"): 12.0, ("maintenance", "watch_share"): 0.05,
         ("operation", "speed_hold_km"): 10000.0, ("physics", "tables", "diameter_step_mm"): 10.0,
         ("physics", "tables", "realizations"): 1, ("physics", "tables", "length_km"): 300000.0,
         ("physics", "overrides", "modal_mass_kg"): 100.0, ("physics", "overrides", "mu_sliding"): 0.3,
         ("fleet", "unknown_key"): 1.0}
"""Keys the shipped configs leave out, with a typical value to start from."""


def _paths(value, prefix=()):
    """Every key path of a TOML document, tables and list items included."""
    if prefix:
        yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, prefix + (i,))


def _named(path) -> str:
    """A key path as the one-line errors name it: ``operation.routes.main.speeds_kmh[0]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (("." if out else "") + quoted_key(part))
    return out


def _put(doc, path, value):
    for part in path[:-1]:
        doc = doc.setdefault(part, {}) if isinstance(part, str) else doc[part]
    if value is _DELETE:
        del doc[path[-1]]
    else:
        doc[path[-1]] = value


_DELETE = object()


def _value(rnd, old):
    """A value around and beyond ``old``'s range, of its type or another."""
    near = _near(float(old)) if isinstance(old, (int, float)) and not isinstance(old, bool) else []
    kind = rnd.random()
    if kind < 0.5:
        return rnd.choice(near + NUMBERS + OTHERS + [_DELETE])
    if kind < 0.75:                     # log-uniform over the doubles, either sign
        return rnd.choice((-1, 1)) * 10 ** rnd.uniform(-320, 308)
    if kind < 0.9 and near:
        return near[0] * rnd.uniform(-3, 3)
    return rnd.randint(-2**70, 2**70) if rnd.random() < 0.5 else rnd.randint(-100, 5000)


def _mutated(data):
    """A shipped config with one key changed, added or deleted: (document, the key path, the value)."""
    rnd = data.draw(st.randoms(use_true_random=True), label="rnd")
    name = rnd.choice(sorted(BASES))
    doc = json.loads(json.dumps(BASES[name]))
    paths = [p for p in _paths(doc) if p[0] != "assumptions"] + sorted(EXTRA, key=str)
    path = rnd.choice(paths)
    if path in EXTRA and not _has(doc, path):
        _put(doc, path, EXTRA[path])
    old = _get(doc, path)
    value = _value(rnd, old)
    _put(doc, path, value)
    return doc, path, (name, "deleted" if value is _DELETE else value, old)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _must_refuse(path, value, old) -> bool:
    """Values no key takes: at a number, NaN, an infinity, a magnitude of 1e20 or more (above every
    bound, the seed's included) or a value that is no number; a run that would end after 2999."""
    if path == ("run", "start_date") and isinstance(value, str):
        return value[:4].isdigit() and int(value[:4]) >= 3000
    if not _number(old):
        return False
    if not _number(value):
        return True
    return not math.isfinite(value) or abs(value) >= 1e20


def _has(doc, path) -> bool:
    for part in path:
        if not isinstance(doc, dict) or part not in doc:
            return False
        doc = doc[part]
    return True


def _get(doc, path):
    for part in path:
        doc = doc[part]
    return doc


def _run_cli(argv, capsys, case=None):
    """``main(argv)``: (exit code, stderr lines); ``Started`` is exit 0 (the input was accepted)."""
    try:
        rc = main(argv)
    except Started:
        rc = 0
    except SystemExit as exc:          # argparse's own one-line errors
        rc = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, (case, argv, err)
    assert rc in (0, 2), (case, argv, rc, err)
    return rc, err.strip().splitlines()


def _config_case(data, tmp_path, capsys):
    doc, path, case = _mutated(data)
    cfg = tmp_path / "fuzz.toml"
    try:
        text = dump_toml(doc)
    except TypeError:                   # a value TOML cannot hold (a table in a list): not an input
        return
    cfg.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    rc, lines = _run_cli(["run", str(cfg), "--out", str(out), "--no-progress"], capsys, (case, _named(path)))
    assert not out.exists(), case
    if case[1] != "deleted" and _must_refuse(path, case[1], case[2]):
        assert rc == 2, (case, _named(path), "accepted")
    if rc == 2:
        assert len(lines) == 1, (case, lines)
        key = _named(path)
        where = lines[0].split(": error: ", 1)[1].split(": got ", 1)[0]
        assert _names(where, key, lines[0]) and not where.startswith("--"), (case, key, lines[0])   # a key, no flag
    else:                               # accepted: it loads again as the run would write it
        from fleetwear.fleet import load_config
        c = load_config(cfg)
        again = config_from_dict(c.to_toml_dict())
        assert again.to_dict() | {"source": ""} == c.to_dict() | {"source": ""}


def _names(where: str, key: str, line: str) -> bool:
    """Whether the line names the key changed, or a key it is checked against."""
    if key in where or where in key or key in line or "pass --yes" in line:    # --yes: the run's size
        return True
    top = key.split(".")[0].split("[")[0]
    return where.split(".")[0].split("[")[0] in ({top} | RELATED.get(top, set())) or where.startswith("config")


RELATED = {"fleet": {"maintenance", "run"}, "operation": {"run"}, "maintenance": {"run"}, "run": set(),
           "physics": set()}
"""Sections a changed key may be checked against (a step longer than the interval is ``run.step_km``'s fault)."""


# -- CLI numbers ---------------------------------------------------------------------------

CONFIG = str(ROOT / "configs" / "crh3-fleet.toml")
CPUS = os.cpu_count() or 1
BETA_MIN, BETA_MAX = 1.0 / 180.0, 600.0 / 180.0       # 1-600 km/h
RUN = ["run", CONFIG, "--out", "out", "--no-progress", "--yes"]
OPTIMISE = ["optimise", CONFIG, f"--space={ROOT / 'configs' / 'policy-space.toml'}", "--out=o", "--no-progress",
            "--yes"]
SENSITIVITY = ["sensitivity", CONFIG, f"--space={ROOT / 'configs' / 'sensitivity-space.toml'}", "--out=s",
               "--no-progress", "--yes"]
WHEEL = ["--speed-kmh=300"]
OPTIONS = [
    # (argv it is added to, option, type, low, high, low open, high open): the range it must accept
    (RUN, "--wheels", int, 1, 10_000_000, False, False),
    (RUN, "--horizon-km", float, 10000.0, 1e8, False, False),      # >= run.step_km
    (RUN, "--seed", int, 0, 2**63 - 1, False, False),
    (RUN, "--threads", int, 1, CPUS, False, False),
    (RUN, "--workers", int, 1, CPUS, False, False),
    (RUN, "--shard-wheels", int, 1, 10_000_000, False, False),
    (RUN, "--audit-wheels", int, 0, 1000, False, False),
    (["stability"], "--speed-kmh", float, 1.0, 600.0, False, False),
    (["stability"], "--beta", float, BETA_MIN, BETA_MAX, False, False),
    (["stability", *WHEEL], "--load-kn", float, 1.0, 500.0, False, False),
    (["stability", *WHEEL], "--damping-ratio", float, 0.0, 1.0, False, True),
    (["hopf", "--vary=beta", "--to=3"], "--from", float, BETA_MIN, 3.0, False, True),
    (["hopf", "--vary=damping", "--to=0.5"], "--from", float, 0.0, 0.5, False, True),
    (["hopf", "--vary=load", "--to=100"], "--from", float, 1.0, 100.0, False, True),
    (["bifurcation", "--vary=load", "--to=100", "--out=b.parquet"], "--from", float, 1.0, 100.0, False, True),
    (["hopf", "--vary=beta", "--from=0.5"], "--to", float, 0.5, BETA_MAX, True, False),
    (["hopf", "--vary=load"], "--beta", float, BETA_MIN, BETA_MAX, False, False),
    (["bifurcation", "--vary=load", "--from=50", "--to=100", "--out=b.parquet"], "--beta", float, BETA_MIN, BETA_MAX,
     False, False),
    (["bifurcation", "--vary=beta", "--from=0.5", "--out=b.parquet"], "--to", float, 0.5, BETA_MAX, True, False),
    (["simulate", *WHEEL], "--revolutions", float, 4.0, 1000.0, False, False),
    (["simulate", *WHEEL], "--distance-km", float, 0.0, 1e8, True, False),
    (["simulate", *WHEEL], "--step-km", float, 0.1, 1e8, False, False),       # 10,000 km in <= 1e5 steps
    (["simulate", *WHEEL], "--diameter-mm", float, 600.0, 1300.0, False, False),
    (["simulate", *WHEEL], "--kd", float, 0.0, 1.0, False, True),
    (["simulate", *WHEEL], "--nd", float, 0.0, 256.0, False, False),
    (["evolve", *WHEEL], "--spinup-s", float, 0.0, 60.0, True, False),
    (["evolve", *WHEEL], "--kick-m", float, 0.0, 1e-3, True, False),
    (["evolve", *WHEEL], "--theta0-deg", float, -360.0, 360.0, False, False),
    (["evolve", *WHEEL], "--roughness-um", float, 0.0, 100.0, False, False),
    (["evolve", *WHEEL], "--revolutions", float, 0.0, 1000.0, True, False),
    (["evolve", *WHEEL], "--seed", int, 0, 2**63 - 1, False, False),
    (["evolve", *WHEEL], "--distance-km", float, 0.0, 1e8, True, False),
    (["validate"], "--revolutions", float, 0.0, 1000.0, True, False),
    (["validate"], "--distance-km", float, 0.0, 1e8, True, False),
    (["bifurcation", "--vary=beta", "--from=0.5", "--to=1", "--out=b.parquet"], "--points", int, 3, 2001, False, False),
    (["bifurcation", "--vary=beta", "--from=0.5", "--to=1", "--out=b.parquet"], "--window-s", float, 0.0, 60.0,
     True, False),
    (["growth-map", "--speeds-kmh=300", "--diameters-mm=900", "--out=g.parquet", "--plot=g.png"], "--orders", int,
     1, 120, False, False),
    (["growth-map", "--speeds-kmh=300", "--diameters-mm=900", "--out=g.parquet", "--plot=g.png"], "--probe-um",
     float, 0.0, 10.0, True, False),
    (["paper", "--out=p", "--only=fig10bi"], "--distance-km", float, 0.0, 1e8, True, False),
    (["paper", "--out=p", "--only=fig10bi"], "--revolutions", float, 0.0, 1000.0, True, False),
    (["paper", "--out=p", "--only=fig10bi"], "--aligned-revolutions", int, 2, 1000, False, False),
    (["calibrate", f"--targets={ROOT / 'configs' / 'calibration-targets.toml'}", "--out=fit.toml"], "--starts",
     int, 1, 1000, False, False),
    (["calibrate", f"--targets={ROOT / 'configs' / 'calibration-targets.toml'}", "--out=fit.toml"], "--seed",
     int, 0, 2**32 - 1, False, False),
    (["bench", "--no-per-core", "--no-fleet", "--no-progress"], "--window", float, 0.0, 60.0, True, False),
    (["bench", "--no-per-core", "--no-fleet", "--no-progress"], "--repeats", int, 1, 1000, False, False),
    (["bench", "--no-per-core", "--no-fleet", "--no-progress"], "--sizes", int, 1, 2**20, False, False),
    (OPTIMISE, "--trials", int, 1, 1000, False, False),
    (OPTIMISE, "--workers", int, 1, CPUS, False, False),
    (OPTIMISE, "--wheels", int, 1, 10_000_000, False, False),
    (OPTIMISE, "--horizon-km", float, 10000.0, 1e8, False, False),
    (OPTIMISE, "--threads", int, 1, CPUS, False, False),
    (SENSITIVITY, "--workers", int, 1, CPUS, False, False),
    (SENSITIVITY, "--wheels", int, 1, 10_000_000, False, False),
    (["demo", "--out=d", "--no-paper", "--no-progress"], "--wheels", int, 1, 10_000_000, False, False),
    (["demo", "--out=d", "--no-paper", "--no-progress"], "--horizon-km", float, 10000.0, 1e8, False, False),
]
"""Every numeric option fuzzed, with the range it must accept (anything else it must refuse)."""

JUNK = ["", " ", "abc", "nan", "NaN", "inf", "-inf", "+inf", "1e309", "-1e309", "0x10", "1_000", "1,5", "--", "½", "١٢"]


def _accepts(spec, text: str) -> bool:
    _, _, kind, lo, hi, lo_open, hi_open = spec
    try:
        v = kind(text)
    except ValueError:
        return False
    if not math.isfinite(v):
        return False
    return (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)


def _number_text(rnd, spec) -> str:
    """A number around and beyond the option's range, as text."""
    _, _, kind, lo, hi, *_ = spec
    kind_ = rnd.random()
    if kind_ < 0.1:
        return rnd.choice(JUNK)
    if kind_ < 0.55:
        x = rnd.choice(_near(float(lo)) + _near(float(hi)) + [0.5 * (lo + hi)] + NUMBERS[:22])
    elif kind_ < 0.8:
        x = rnd.choice((-1, 1)) * 10 ** rnd.uniform(-320, 308)
    else:
        x = rnd.uniform(lo - (hi - lo), hi + (hi - lo)) if hi - lo < 1e300 else rnd.uniform(-1e300, 1e300)
    if kind is int:
        try:
            return str(int(x)) if rnd.random() < 0.9 else repr(float(x))
        except (OverflowError, ValueError):
            return repr(x)
    return repr(float(x)) if rnd.random() < 0.8 else str(x)


def _option_case(data, tmp_path, capsys):
    rnd = data.draw(st.randoms(use_true_random=True), label="rnd")
    spec = rnd.choice(OPTIONS)
    argv, option = spec[0], spec[1]
    text = _number_text(rnd, spec)
    case = (option, text)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc, lines = _run_cli([*argv, f"{option}={text}"], capsys, case)
    if _accepts(spec, text):
        assert rc == 0, (case, lines)
    else:
        assert rc == 2 and len(lines) == 1 and option in lines[0], (case, lines)
        assert sorted(p.name for p in tmp_path.iterdir()) == before, case       # nothing left behind


# -- the tests ------------------------------------------------------------------------------

KINDS = {"configs": _config_case, "cli-numbers": _option_case}


def _cases(n: int):
    """Hypothesis settings for ``n`` cases: the same cases on every run, no database left in the tree."""
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.mark.parametrize("kind", sorted(KINDS))
@_cases(FAST)
@given(data=st.data())
def test_fuzzed_inputs_exit_0_or_2_in_one_line(kind, data, no_work, tmp_path, capsys):
    KINDS[kind](data, tmp_path, capsys)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(KINDS))
@_cases(SLOW)
@given(data=st.data())
def test_fuzzed_inputs_many(kind, data, no_work, tmp_path, capsys):
    KINDS[kind](data, tmp_path, capsys)
