"""Faults (docs/reliability.md): a run killed with SIGKILL and resumed, a wheel gone NaN,
bad files and bad options for run / report / compare, an incomplete run refused."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from fleet_cases import N_STEPS, N_WHEELS, SHARD_TOML, assert_same_rows, sorted_table

import fleetwear
from fleetwear.cli.main import main
from fleetwear.fleet import parse_config
from fleetwear.fleet.run import simulate as sim
from fleetwear.fleet.run import hooks
from fleetwear.fleet.run.rundir import RunDir
from fleetwear.io.layout import dataset_files

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    d = tmp_path_factory.mktemp("faults")
    (d / "shards.toml").write_text(SHARD_TOML, encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def reference(base):
    """The uninterrupted run (with its report, for report/compare below)."""
    out = base / "reference"
    fleetwear.run(parse_config(SHARD_TOML, name="shards"), out, progress=False)
    return out


def cli(argv, capsys):
    """``fleetwear ARGV`` in this process: (exit code, stderr)."""
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


def one_line_error(rc, err, *needles):
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.startswith("fleetwear ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def run_cli(*args, timeout=300):
    return subprocess.Popen([sys.executable, "-m", "fleetwear", "run", *map(str, args), "--no-progress"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "FLEETWEAR_THREADS": ""})


def kill_after_first_checkpoint(proc, out, timeout_s=120.0):
    """SIGKILL ``proc`` as soon as a checkpoint of ``out`` exists; True if it was still running."""
    ck = out / "checkpoints"
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end and proc.poll() is None:
        if ck.is_dir() and any(p.suffix == ".npz" for p in ck.iterdir()):
            break
        time.sleep(0.005)
    running = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    return running


def test_sigkill_then_resume_gives_the_rows_of_an_uninterrupted_run(base, reference, capsys):
    out = base / "killed"
    proc = run_cli(base / "shards.toml", "--out", out, "--shard-wheels", 8)
    assert kill_after_first_checkpoint(proc, out), "the run finished before it could be killed"
    info = json.loads((out / "run.json").read_text())
    assert info["complete"] is False and not (out / "summary.json").exists()
    # an interrupted run is refused by report and compare, and is not overwritten
    one_line_error(*cli(["report", out], capsys), "incomplete", "--resume")
    one_line_error(*cli(["compare", reference, out, "--out", base / "c.html"], capsys), "incomplete")
    one_line_error(*cli(["run", base / "shards.toml", "--out", out], capsys), "--force")
    # resuming with another config or shard size is refused
    other = base / "other.toml"
    other.write_text(SHARD_TOML.replace("seed = 11", "seed = 12"))
    one_line_error(*cli(["run", other, "--out", out, "--resume"], capsys), "--resume", "same config")
    one_line_error(*cli(["run", base / "shards.toml", "--out", out, "--resume", "--shard-wheels", 4],
                        capsys), "--shard-wheels")
    done = run_cli(base / "shards.toml", "--out", out, "--resume")
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err.decode()
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert_same_rows(reference, out)                 # no gap, no duplicate, the same values
    assert sorted_table(out, "lifecycle").num_rows == N_WHEELS * N_STEPS
    one_line_error(*cli(["run", base / "shards.toml", "--out", out, "--resume"], capsys), "complete")
    assert cli(["report", out], capsys)[0] == 0


def test_a_nonfinite_wheel_is_flagged_and_the_others_go_on(base, reference, monkeypatch):
    def poison(step, wheel_id, profiles):
        if step == 1:
            profiles.deviation_m[wheel_id == 3, 7] = np.nan
    monkeypatch.setattr(hooks, "STEP_HOOK", poison)
    out = base / "nan"
    s = sim.run_fleet(parse_config(SHARD_TOML, name="shards"), out, progress=False).summary
    assert s["nonfinite_wheels"] == 1 and s["wheels"] == N_WHEELS - 1
    lc = sorted_table(out, "lifecycle").to_pandas()
    w3 = lc[lc["wheel_id"] == 3]
    assert w3["status"].astype(str).tolist() == ["ok", "nonfinite", "nonfinite", "nonfinite"]
    assert w3["diameter_mm"].iloc[1:].isna().all() and not w3["self_excited"].iloc[1:].any()
    assert (w3["distance_km"].iloc[1:] == w3["distance_km"].iloc[0]).all()      # frozen
    others = [w for w in range(N_WHEELS) if w != 3]
    assert (lc.loc[lc["wheel_id"] != 3, "status"].astype(str) == "ok").all()
    assert_same_rows(reference, out, wheels=others)
    ev = sorted_table(out, "events").to_pandas()
    assert not ((ev["wheel_id"] == 3) & (ev["step"] >= 1)).any()


@pytest.fixture
def copy_of(reference, tmp_path):
    def make(name):
        d = tmp_path / name
        shutil.copytree(reference, d)
        return d
    return make


def rerecorded(run_dir):
    """``run_dir`` with its damaged files recorded in run.json as the run's own (as if written so):
    the readers' own checks of each file are what is left to catch them."""
    from fleetwear.io.digest import file_record
    d = RunDir(run_dir)
    info = d.info()
    info["files"] = {**{k: v for k, v in d.record(info).items() if (run_dir / k).is_file()},
                     **{rel: file_record(p) for rel, p in d.data_files().items()}}
    d.write_info(info)
    return run_dir


@pytest.mark.parametrize("damage", ["part deleted", "wheels.parquet deleted", "part added", "summary cut",
                                    "part edited, same size", "summary edited, same size", "part of another shard"])
def test_a_damaged_complete_run_is_never_read_as_whole(copy_of, capsys, damage):
    """run.json records every file of a complete run with its size and sha256; load_run, report and
    compare refuse a run whose files are not those, naming the file: an edit that keeps the size,
    and a part of the run put in another's place, are caught by the hash."""
    run = copy_of(damage.replace(" ", "-").replace(",", ""))
    parts = dataset_files(run / "lifecycle.parquet")
    target = {"part deleted": parts[-1], "wheels.parquet deleted": run / "wheels.parquet",
              "part added": parts[0].with_name("part-999999.parquet"), "summary cut": run / "summary.json",
              "part edited, same size": parts[0], "summary edited, same size": run / "summary.json",
              "part of another shard": parts[0]}[damage]
    if damage == "part added":
        shutil.copy(parts[0], target)
    elif damage == "summary cut":
        target.write_text(target.read_text()[:100])
    elif damage == "part edited, same size":
        data = bytearray(target.read_bytes())
        data[len(data) // 2] ^= 0xFF
        target.write_bytes(bytes(data))
    elif damage == "summary edited, same size":
        text = target.read_text()
        i = next(i for i, c in enumerate(text) if c.isdigit())
        target.write_text(text[:i] + str((int(text[i]) + 1) % 10) + text[i + 1:])
    elif damage == "part of another shard":
        other = dataset_files(run / "events.parquet")
        target = other[0]
        shutil.copy(other[-1], target)
    else:
        target.unlink()
    needle = {"part added": "did not record", "summary cut": "bytes the run wrote"}.get(
        damage, "sha256" if "edited" in damage else "the run wrote" if "another" in damage else "missing")
    one_line_error(*cli(["report", run], capsys), str(target), needle, "--force")
    with pytest.raises(fleetwear.errors.UserInputError, match="damaged run directory"):
        fleetwear.load_run(run)


def test_bad_files_give_one_line_and_exit_2(copy_of, reference, tmp_path, capsys):
    html = tmp_path / "cmp.html"
    one_line_error(*cli(["report", tmp_path / "missing"], capsys), "missing", "run directory")
    # a truncated part (the file cut in half)
    cut = copy_of("cut")
    part = dataset_files(cut / "lifecycle.parquet")[0]
    data = part.read_bytes()
    part.write_bytes(data[:len(data) // 2])
    one_line_error(*cli(["report", cut], capsys), str(part), "damaged run directory", "--force")
    one_line_error(*cli(["compare", reference, cut, "--out", html], capsys), str(part))
    # the same with a record that matches the damaged file: the reader finds it
    rerecorded(cut)
    one_line_error(*cli(["report", cut], capsys), str(part), "truncated or corrupt")
    # a foreign Parquet file: valid, but without fleetwear metadata
    foreign = copy_of("foreign")
    part = dataset_files(foreign / "events.parquet")[0]
    pq.write_table(pa.table({"x": [1, 2]}), part)
    rerecorded(foreign)
    one_line_error(*cli(["report", foreign], capsys), str(part), "without fleetwear metadata")
    # fleetwear metadata but not our columns
    wrong = copy_of("wrong")
    part = dataset_files(wrong / "lifecycle.parquet")[0]
    meta = pq.read_metadata(part).metadata
    pq.write_table(pa.table({"wheel_id": [1]}).replace_schema_metadata(meta), part)
    rerecorded(wrong)
    one_line_error(*cli(["compare", reference, wrong, "--out", html], capsys), "without the columns")
    # a dataset directory with no parts at all
    empty = copy_of("empty")
    shutil.rmtree(empty / "lifecycle.parquet")
    (empty / "lifecycle.parquet").mkdir()
    rerecorded(empty)
    one_line_error(*cli(["report", empty], capsys), "shard=*/part-*.parquet")
    assert not html.exists()


def test_bad_run_options_write_nothing(base, tmp_path, capsys):
    out = tmp_path / "x" / "run"
    cfg = base / "shards.toml"
    one_line_error(*cli(["run", cfg, "--out", out, "--workers", 0], capsys), "--workers")
    one_line_error(*cli(["run", cfg, "--out", out, "--shard-wheels", 0], capsys), "--shard-wheels")
    one_line_error(*cli(["run", cfg, "--out", out, "--resume"], capsys), "--resume")
    bad = tmp_path / "bad.toml"
    bad.write_text(SHARD_TOML.replace("checkpoint_every = 1", "checkpoint_every = 0"))
    one_line_error(*cli(["run", bad, "--out", out], capsys), "run.checkpoint_every")
    pytest.importorskip("distributed")
    one_line_error(*cli(["run", cfg, "--out", out, "--scheduler", "tcp://127.0.0.1:9"], capsys),
                   "--scheduler", "could not connect")
    assert not (tmp_path / "x").exists()
    # a run killed before its first checkpoint cannot be resumed, only restarted
    early = tmp_path / "early"
    early.mkdir()
    from fleetwear.fleet import load_config
    from fleetwear.fleet.run.checkpoint import config_fingerprint
    (early / "run.json").write_text(json.dumps({
        "format": 2, "complete": False, "config_fingerprint": config_fingerprint(load_config(cfg)),
        "line_method": sim.DEFAULT_LINE_METHOD, "shard_wheels": N_WHEELS}))
    one_line_error(*cli(["run", cfg, "--out", early, "--resume"], capsys), "first one", "--force")


@pytest.mark.slow
def test_repeated_kill_resume_cycles(base, tmp_path):
    """SIGKILL a 16-wheel, 24-step run at random instants, resume, repeat until it completes;
    count the rows lost and duplicated against an uninterrupted run (docs/reliability.md)."""
    toml = SHARD_TOML.replace("horizon_km = 40000.0", "horizon_km = 240000.0")
    cfg_path = tmp_path / "long.toml"
    cfg_path.write_text(toml)
    ref = tmp_path / "ref"
    sim.run_fleet(parse_config(toml, name="long"), ref, progress=False)
    rng = np.random.default_rng(int(os.environ.get("FLEETWEAR_KILL_SEED", "0")))
    out, kills, starts = tmp_path / "cycled", 0, 0
    cycles = int(os.environ.get("FLEETWEAR_KILL_CYCLES", "10"))
    while True:
        resumable = (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir())
        args = ["--resume"] if resumable else ["--force"]
        proc = run_cli(cfg_path, "--out", out, "--shard-wheels", 5, *args)
        starts += 1
        if kills < cycles:
            try:
                proc.wait(timeout=float(rng.uniform(1.5, 5.0)))
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGKILL)
                kills += 1
        proc.wait(timeout=300)
        if proc.returncode == 0:
            break
    keys = sorted_table(out, "lifecycle").select(["wheel_id", "step"]).to_pandas()
    duplicated = int(keys.duplicated().sum())
    lost = 24 * N_WHEELS - int((~keys.duplicated()).sum())
    print(f"\nkill/resume: {kills} SIGKILLs over {starts} starts; rows lost {lost}, duplicated {duplicated}")
    assert kills > 0 and lost == 0 and duplicated == 0
    assert_same_rows(ref, out)


def test_a_full_disk_keeps_what_was_committed_and_resume_continues(base, reference, monkeypatch, capsys):
    """ENOSPC while writing a part: one line naming the error and the resume command, exit 2;
    the committed parts and checkpoints stay, and --resume gives the uninterrupted rows."""
    from fleetwear.io import parquet
    out = base / "full-disk"
    real = parquet.TableWriter.write
    calls = {"n": 0}

    def write(self, columns):
        if self.path.parent.name == "shard=1" and self.path.name == "part-000002.parquet":
            raise OSError(28, "No space left on device", str(self.path))
        calls["n"] += 1
        return real(self, columns)
    monkeypatch.setattr(parquet.TableWriter, "write", write)
    rc, err = cli(["run", base / "shards.toml", "--out", out, "--shard-wheels", 8, "--no-progress"], capsys)
    assert rc == 2 and err.count("\n") == 1, err
    assert "No space left on device" in err and "--resume" in err and "Traceback" not in err
    assert not list(out.rglob(".*.tmp"))                                 # no half-written part
    assert (out / "checkpoints").is_dir() and json.loads((out / "run.json").read_text())["complete"] is False
    monkeypatch.setattr(parquet.TableWriter, "write", real)               # space again
    rc, err = cli(["run", base / "shards.toml", "--out", out, "--resume", "--no-progress"], capsys)
    assert rc == 0, err
    assert_same_rows(reference, out)


def test_a_worker_that_dies_more_often_than_its_retries(base, reference, monkeypatch, capsys):
    """Every worker that takes shard 1 dies at once: the run stops with one line saying so,
    shard 0's work is kept, and --resume (on a healthy cluster) completes the same rows."""
    pytest.importorskip("distributed")
    from fleetwear.fleet.run import distributed
    monkeypatch.setattr(distributed, "ALLOWED_FAILURES", 1)   # two deaths, not four: each restart costs seconds
    out = base / "doomed"
    monkeypatch.setenv(hooks.KILL_ENV, "1:start")        # the cluster's workers inherit it
    rc, err = cli(["run", base / "shards.toml", "--out", out, "--shard-wheels", 8, "--workers", 2,
                   "--no-progress"], capsys)
    lines = [ln for ln in err.splitlines() if ln.startswith("fleetwear ")]
    assert rc == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert "shard 1" in lines[0] and "died 2 times" in lines[0] and "--resume" in lines[0]
    assert (out / "checkpoints" / "shard-00000.npz").is_file()
    monkeypatch.delenv(hooks.KILL_ENV)
    rc, err = cli(["run", base / "shards.toml", "--out", out, "--resume", "--no-progress"], capsys)
    assert rc == 0, err
    assert_same_rows(reference, out)
