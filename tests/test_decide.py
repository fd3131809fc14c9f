"""Policy search and global sensitivity (docs/optimise.md): the space file, the optimisers on a
case whose optimum is known in closed form, the Sobol indices of the Ishigami function through
the same code path, and both commands end to end on a tiny fleet."""
import json
import math

import numpy as np
import pytest
from fleet_cases import SHARD_TOML

import fleetwear
from fleetwear.cli.main import main
from fleetwear.decide.evaluate import OUTPUTS
from fleetwear.decide.optimise import search
from fleetwear.decide.sensitivity import sobol_indices
from fleetwear.decide.space import parse_space, with_values
from fleetwear.errors import UserInputError

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")

PI = math.pi
ISHIGAMI = f"""
[parameters]
x1 = {{low = {-PI!r}, high = {PI!r}}}
x2 = {{low = {-PI!r}, high = {PI!r}}}
x3 = {{low = {-PI!r}, high = {PI!r}}}
[sobol]
samples = 1024
seed = 3
resamples = 100
"""
# the Ishigami function with a = 7, b = 0.1 (Saltelli et al. 2008, Global Sensitivity Analysis)
ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


def ishigami(v):
    x1, x2, x3 = v["x1"], v["x2"], v["x3"]
    return {"y": np.sin(x1) + 7.0 * np.sin(x2) ** 2 + 0.1 * x3 ** 4 * np.sin(x1)}


def test_ishigami_indices_within_0_05():
    s = sobol_indices(parse_space(ISHIGAMI), ishigami, ["y"])
    got = s.indices.set_index("parameter")
    for i, name in enumerate(("x1", "x2", "x3")):
        assert abs(got.loc[name, "S1"] - ISHIGAMI_S1[i]) < 0.05, name
        assert abs(got.loc[name, "ST"] - ISHIGAMI_ST[i]) < 0.05, name
        assert 0 < got.loc[name, "ST_conf"] < 0.2                     # a bootstrap interval


# a cost whose optimum is known: reprofilings per 10^6 km = 10^6 / I, diameter lost = 0.01 I
# per 10^6 km, so cost(I) = 1500e6 / I + 0.01 I is least at I* = sqrt(1500e6 / 0.01) km
I_STAR = math.sqrt(1500e6 / 0.01)


def synthetic(values):
    interval = values["maintenance.interval_km"]
    out = {k: 0.0 for k in OUTPUTS}
    out.update(reprofilings_per_million_km=1e6 / interval, diameter_lost_mm_per_million_km=0.01 * interval,
               p95_level_db=interval / 1e5, min_diameter_mm=900.0)
    return out


def space_text(method, trials, constraint=""):
    return f"""
[parameters]
"maintenance.interval_km" = {{low = 100000.0, high = 800000.0}}
[cost]
per_reprofiling = 1500.0
per_mm_diameter = 1.0
[constraints]
{constraint}
[search]
trials = {trials}
method = "{method}"
seed = 7
"""


@pytest.mark.parametrize("method,trials", [("auto", 25), ("tpe", 40)])
def test_the_optimiser_finds_a_closed_form_optimum_within_5_percent(method, trials):
    opt = search(parse_space(space_text(method, trials)), synthetic)
    assert opt.method == ("scipy" if method == "auto" else "tpe")
    assert abs(opt.best["maintenance.interval_km"] / I_STAR - 1) < 0.05
    assert len(opt.trials) <= trials


def test_a_constraint_moves_the_optimum_to_its_edge_and_a_seed_repeats_the_search():
    # p95 level = I / 1e5 dB <= 3 dB: the feasible intervals end at 300,000 km, below I*
    text = space_text("tpe", 40, "p95_level_db_max = 3.0")
    a, b = search(parse_space(text), synthetic), search(parse_space(text), synthetic)
    assert a.best == b.best                                           # the same seed, the same policy
    assert a.best["maintenance.interval_km"] <= 300000.0
    assert abs(a.best["maintenance.interval_km"] / 300000.0 - 1) < 0.05
    assert (a.trials["feasible"] == (a.trials["p95_level_db"] <= 3.0)).all()


@pytest.mark.parametrize("text,needle", [
    ('[parameters]\n"a.b" = {low = 1.0, high = 1.0}', "parameters.a.b.high"),
    ('[parameters]\n"a.b" = {low = 1.0, hi = 2.0}', "did you mean 'high'"),
    ('[parameters]\n"a.b" = {low = 1.0, high = 2.0}\n[cost]\nper_reprofilling = 3.0', "per_reprofiling"),
    ('[parameters]\n"a.b" = {low = 1.0, high = 2.0}\n[sobol]\nsamples = 12', "power of 2"),
    ('[parameters]\n"a" = {low = 1.0, high = 2.0}\n"b" = {low = 1.0, high = 2.0}\n[search]\nmethod = "scipy"',
     "search.method"),
    ("[parameters]", "at least one parameter"),
])
def test_bad_space_files_are_one_line_errors(text, needle):
    with pytest.raises(UserInputError) as e:
        parse_space(text)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_a_space_point_sets_section_distribution_and_preset_values():
    cfg = fleetwear.load_config(fleetwear.fleet.parse_config(SHARD_TOML, name="shards"))
    c = with_values(cfg, {"maintenance.interval_km": 30000.0, "fleet.damping_ratio.mean": 0.09,
                          "physics.parameters.modal_mass_kg": 400.0})
    assert c.maintenance.interval_km == 30000.0 and c.physics.parameters.modal_mass_kg == 400.0
    assert c.fleet.damping_ratio.to_dict()["mean"] == 0.09             # a truncated normal: its mean parameter
    assert c.run.seed == cfg.run.seed and c.fleet == with_values(cfg, {"fleet.damping_ratio.mean": 0.09}).fleet
    with pytest.raises(UserInputError, match="parameters.maintenance.interval"):
        with_values(cfg, {"maintenance.interval.km": 1.0})
    with pytest.raises(UserInputError, match="maintenance.interval_km"):
        with_values(cfg, {"maintenance.interval_km": 1.0})               # below run.step_km


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("decide")
    (d / "tiny.toml").write_text(SHARD_TOML, encoding="utf-8")
    (d / "space.toml").write_text("""
[parameters]
"maintenance.interval_km" = {low = 10000.0, high = 40000.0}
[cost]
per_reprofiling = 1500.0
per_mm_diameter = 300.0
[constraints]
min_diameter_mm = 830.0
[search]
trials = 3
[sobol]
samples = 2
outputs = ["reprofilings_per_million_km", "diameter_lost_mm_per_million_km"]
""", encoding="utf-8")
    return d


def test_optimise_end_to_end_writes_trials_front_page_and_a_ready_config(tiny, capsys):
    out = tiny / "opt"
    rc = main(["optimise", str(tiny / "tiny.toml"), "--space", str(tiny / "space.toml"), "--out", str(out),
               "--json", "--no-progress"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    got = json.loads(captured.out)
    assert got["method"] == "scipy" and got["trials"] == 3
    assert sorted(p.name for p in out.iterdir()) == sorted(got["files"])
    import pyarrow.parquet as pq
    t = pq.read_table(out / "trials.parquet")
    assert t.num_rows == 3 and t.schema.metadata[b"fleetwear.config"].decode() == SHARD_TOML
    best = fleetwear.load_config(out / "best.toml")
    assert best.maintenance.interval_km == pytest.approx(got["best"]["maintenance.interval_km"])
    assert best.run.seed == 11 and best.fleet.wheels == 16                  # the same wheels
    # common random numbers: the best trial's outputs are those of a fresh run of best.toml
    from fleetwear.decide.evaluate import run_outputs
    again = run_outputs(best)
    assert again["reprofilings_per_million_km"] == pytest.approx(got["best_outputs"]["reprofilings_per_million_km"])
    assert (out / "optimise.html").read_text(encoding="utf-8").count('src="data:image/png;base64,') == 1


def test_sensitivity_end_to_end(tiny, capsys):
    out = tiny / "sens"
    rc = main(["sensitivity", str(tiny / "tiny.toml"), "--space", str(tiny / "space.toml"), "--out", str(out),
               "--json", "--no-progress"])
    got = json.loads(capsys.readouterr().out)
    assert rc == 0 and got["runs"] == 2 * (1 + 2)
    assert {r["output"] for r in got["indices"]} | {n.split(":")[0] for n in got["notes"]} == {
        "reprofilings_per_million_km", "diameter_lost_mm_per_million_km"}
    assert sorted(p.name for p in out.iterdir()) == sorted(got["files"])


def test_bad_decision_input_writes_nothing(tiny, capsys):
    for argv in (["optimise", str(tiny / "tiny.toml"), "--space", str(tiny / "missing.toml"), "--out", str(tiny / "x")],
                 ["sensitivity", str(tiny / "tiny.toml"), "--space", str(tiny / "space.toml"), "--samples", "3",
                  "--out", str(tiny / "y")],
                 ["optimise", str(tiny / "tiny.toml"), "--space", str(tiny / "space.toml"), "--trials", "0",
                  "--out", str(tiny / "z")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
    assert not any((tiny / n).exists() for n in ("x", "y", "z"))


@pytest.mark.slow   # 20 s; the Dask path itself is in tests/test_scale_out.py
def test_trials_run_in_parallel_on_dask_workers(tiny):
    """With workers, TPE asks a batch of trials and the workers run them; each trial's outputs
    are those of the same point run here (the same seed: the same wheels)."""
    pytest.importorskip("distributed")
    import dataclasses

    from fleetwear.decide.evaluate import FleetPoint
    from fleetwear.decide.space import load_space
    space = dataclasses.replace(load_space(tiny / "space.toml", OUTPUTS), trials=2, method="tpe")
    cfg = fleetwear.load_config(tiny / "tiny.toml", horizon_km=20000)
    got = fleetwear.optimise(cfg, space, workers=2, progress=False)
    assert got["trials"] == 2 and got["method"] == "tpe"
    best = got["best"]
    here = FleetPoint(cfg)(best)
    assert here["reprofilings_per_million_km"] == pytest.approx(got["best_outputs"]["reprofilings_per_million_km"])
    assert here["p95_level_db"] == pytest.approx(got["best_outputs"]["p95_level_db"])
