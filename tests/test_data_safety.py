"""No data is lost (docs/reliability.md): --force replaces only a run, a failed replacement
keeps the old run, the demo writes its own directory, a config name stays one path part,
and the files get the umask's permissions."""
import hashlib
import json
import os
import stat

import pytest
from fleet_cases import SHARD_TOML

import fleetwear
from fleetwear.cli.main import build_parser, main
from fleetwear.errors import UserInputError
from fleetwear.fleet.run import checkpoint as ck
from fleetwear.fleet import parse_config
from fleetwear.fleet.run import simulate as sim
from fleetwear.fleet.run import hooks

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


def digest(run_dir) -> dict:
    """sha256 of every file under ``run_dir``, by relative path."""
    return {str(p.relative_to(run_dir)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(run_dir.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def cfg():
    return parse_config(SHARD_TOML.replace("horizon_km = 40000.0", "horizon_km = 20000.0"), name="safety")


@pytest.fixture(scope="module")
def good_run(tmp_path_factory, cfg):
    out = tmp_path_factory.mktemp("safety") / "good"
    fleetwear.run(cfg, out, progress=False)
    return out


def test_force_refuses_a_directory_with_files_a_run_does_not_write(tmp_path, cfg, good_run, capsys):
    """A directory with a user's files next to a run.json, even a genuine one, is refused."""
    d = tmp_path / "thesis"
    d.mkdir()
    (d / "thesis.tex").write_text("months of work")
    (d / "run.json").write_text('{"complete": true}')      # not a fleetwear run record
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    rc = main(["run", str(toml), "--out", str(d), "--force", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "refusing" in err and "Traceback" not in err
    assert sorted(p.name for p in d.iterdir()) == ["run.json", "thesis.tex"]
    assert (d / "thesis.tex").read_text() == "months of work"
    # a real run record does not make the user's file fair game either
    copy = tmp_path / "run-plus-notes"
    import shutil
    shutil.copytree(good_run, copy)
    (copy / "notes.md").write_text("mine")
    rc = main(["run", str(toml), "--out", str(copy), "--force", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "notes.md" in err
    assert digest(copy) == {**digest(good_run), "notes.md": hashlib.sha256(b"mine").hexdigest()}


@pytest.mark.parametrize("where", ["lifecycle.parquet/shard=0/my-notes.txt", "lifecycle.parquet/analysis.csv",
                                   "checkpoints/plot.png", ".thesis.tmp", "events.parquet/shard=0/part-000000.csv"])
def test_force_walks_the_whole_tree_it_would_remove(tmp_path, cfg, good_run, capsys, where):
    """A user's file anywhere under a run directory, or a hidden .tmp that is not the run's own,
    keeps --force from replacing it; the run's own files alone do not."""
    import shutil
    from fleetwear.fleet.run.outdir import foreign_entries
    copy = tmp_path / "run"
    shutil.copytree(good_run, copy)
    assert foreign_entries(copy) == []
    target = copy / where
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("mine")
    assert foreign_entries(copy) == [where]
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    rc = main(["run", str(toml), "--out", str(copy), "--force", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and where in err and err.count("\n") == 1, err
    assert target.read_text() == "mine"


@pytest.mark.parametrize("failure", [MemoryError, KeyboardInterrupt])
def test_a_failed_replacement_keeps_the_old_run(tmp_path, cfg, good_run, monkeypatch, failure):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(good_run, out)
    before = digest(out)

    def boom(step, wheel_id, profiles):
        raise failure()
    monkeypatch.setattr(hooks, "STEP_HOOK", boom)    # fails in the first step: no checkpoint yet
    with pytest.raises(failure):
        fleetwear.run(cfg.with_overrides(seed=99), out, progress=False, force=True)
    assert digest(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]        # nothing set aside left


def test_an_interrupted_replacement_after_a_checkpoint_resumes_and_then_drops_the_old_run(
        tmp_path, cfg, good_run, monkeypatch, capsys):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(good_run, out)
    before = digest(out)

    def stop(step, wheel_id, profiles):
        if step == 1:                                   # checkpoint_every = 1: step 0 is kept
            raise KeyboardInterrupt()
    monkeypatch.setattr(hooks, "STEP_HOOK", stop)
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    rc = main(["run", str(toml), "--out", str(out), "--force", "--no-progress", "--wheels", "12"])
    err = capsys.readouterr().err
    assert rc == 130 and "--resume" in err and "1 of 2 steps" in err, err
    aside = [p for p in tmp_path.iterdir() if p.name.startswith(".run.replaced-")]
    assert len(aside) == 1 and digest(aside[0]) == before            # the old run, intact
    assert ck.read_run_info(out)["overrides"] == {"fleet.wheels": 12}
    monkeypatch.setattr(hooks, "STEP_HOOK", None)
    # --resume needs no repeated --wheels: the overrides are in run.json
    rc = main(["run", str(toml), "--out", str(out), "--resume", "--no-progress", "--json"])
    assert rc == 0, capsys.readouterr().err
    assert json.loads(capsys.readouterr().out)["wheels"] == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "safety.toml"]   # set-aside dropped


def test_interrupt_before_the_first_checkpoint_says_nothing_was_kept(tmp_path, cfg, monkeypatch, capsys):
    def stop(step, wheel_id, profiles):
        raise KeyboardInterrupt()
    monkeypatch.setattr(hooks, "STEP_HOOK", stop)
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    rc = main(["run", str(toml), "--out", str(tmp_path / "new"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 130 and "nothing could be kept" in err
    assert not (tmp_path / "new").exists()


def test_demo_writes_its_own_directory():
    demo = build_parser().parse_args(["demo"])
    assert os.path.normpath(demo.out) == os.path.join("reports", "demo")
    # the fleet part goes to <out>/<config name>, never reports/<config name> of `fleetwear run`
    from fleetwear.cli.fleet_commands import DEFAULT_REPORTS_DIR
    assert os.path.normpath(os.path.join(demo.out, "crh3-fleet")) != str(DEFAULT_REPORTS_DIR / "crh3-fleet")


def test_demo_checks_its_fleet_folder_before_any_work(tmp_path, capsys, monkeypatch):
    from fleetwear.analysis import paper
    calls = []
    monkeypatch.setattr(paper, "reproduce", lambda *a, **k: calls.append(a) or {})
    (tmp_path / "crh3-fleet").mkdir()
    (tmp_path / "crh3-fleet" / "notes.md").write_text("mine")
    rc = main(["demo", "--out", str(tmp_path), "--no-progress", "--wheels", "8", "--horizon-km", "10000"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "not a run directory" in err and "--force" not in err, err
    assert calls == [] and not (tmp_path / "stability").exists()       # nothing done, nothing written
    assert (tmp_path / "crh3-fleet" / "notes.md").read_text() == "mine"


@pytest.mark.parametrize("name", ["../../../tmp/x", "a/b", "..", ".hidden", "x\\y"])
def test_a_config_name_is_one_path_part(name):
    with pytest.raises(UserInputError, match="^name: .*one path part"):
        parse_config(f"name = {json.dumps(name)}\n" + SHARD_TOML.split("\n", 1)[1])


def test_outputs_honour_the_umask(tmp_path, cfg):
    old = os.umask(0o022)
    try:
        out = tmp_path / "run"
        fleetwear.run(cfg, out, progress=False)
    finally:
        os.umask(old)
    files = [p for p in out.rglob("*") if p.is_file()]
    assert any(p.suffix == ".parquet" and "shard=" in str(p) for p in files)
    modes = {str(p.relative_to(out)): stat.S_IMODE(p.stat().st_mode) for p in files}
    assert set(modes.values()) == {0o644}, modes


def test_out_must_be_a_directory_name(tmp_path, cfg, capsys):
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    (tmp_path / "afile").write_text("x")
    for out in ("", str(tmp_path / "afile" / "run")):
        rc = main(["run", str(toml), "--out", out, "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "--out" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "safety.toml"]


def test_sigterm_says_what_was_kept_as_an_interrupt_does(tmp_path, cfg, monkeypatch, capsys):
    import signal

    def terminate(step, wheel_id, profiles):
        if step == 1:
            os.kill(os.getpid(), signal.SIGTERM)
    monkeypatch.setattr(hooks, "STEP_HOOK", terminate)
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    out = tmp_path / "run"
    rc = main(["run", str(toml), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 143 and "terminated (SIGTERM)" in err, err
    assert "--resume" in err and str(out) in err
    assert signal.getsignal(signal.SIGTERM) is not None      # the handler before main() is back
    monkeypatch.setattr(hooks, "STEP_HOOK", None)
    assert main(["run", str(toml), "--out", str(out), "--resume", "--no-progress"]) == 0


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory, cfg):
    """A run stopped after its first step (checkpoint_every = 1: one part per table kept)."""
    import pytest as _pytest
    d = tmp_path_factory.mktemp("interrupted")
    toml = d / "safety.toml"
    toml.write_text(cfg.toml_text)

    def stop(step, wheel_id, profiles):
        if step == 1:
            raise KeyboardInterrupt()
    with _pytest.MonkeyPatch.context() as mp:
        mp.setattr(hooks, "STEP_HOOK", stop)
        assert main(["run", str(toml), "--out", str(d / "run"), "--no-progress"]) == 130
    return d


@pytest.mark.parametrize("damage", ["part deleted", "part cut", "part grown", "part added", "checkpoint cut"])
def test_resume_checks_the_committed_parts_against_the_checkpoint(interrupted, tmp_path, capsys, damage):
    """--resume reads the parts committed before its checkpoint; one missing, cut, of another
    size or not committed, or a damaged checkpoint, is one line naming the file, exit 2, and
    the way on (--force): never a traceback, never a resumed run with rows missing."""
    import shutil
    from fleetwear.io.layout import dataset_files
    out = tmp_path / "run"
    shutil.copytree(interrupted / "run", out)
    part = dataset_files(out / "events.parquet")[0]
    target = {"part added": part.with_name("part-0.parquet"),       # step 0 again, unpadded
              "checkpoint cut": ck.committed_checkpoints(out)[0]}.get(damage, part)
    data = target.read_bytes() if target.exists() else b""
    if damage == "part deleted":
        target.unlink()
    elif damage in ("part cut", "checkpoint cut"):
        target.write_bytes(data[:len(data) // 2])
    elif damage == "part grown":
        target.write_bytes(data + b"\0" * 16)
    else:                                   # a second committed part of step 0
        shutil.copy(part, target)
    capsys.readouterr()
    rc = main(["run", str(interrupted / "safety.toml"), "--out", str(out), "--resume", "--no-progress"])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert str(target) in lines[0] and "--force" in lines[0], lines[0]
    assert not ck.read_run_info(out)["complete"]


def test_resume_of_an_undamaged_run_completes(interrupted, tmp_path, good_run):
    import shutil
    from fleet_cases import assert_same_rows
    out = tmp_path / "run"
    shutil.copytree(interrupted / "run", out)
    assert main(["run", str(interrupted / "safety.toml"), "--out", str(out), "--resume", "--no-progress"]) == 0
    assert_same_rows(good_run, out)
