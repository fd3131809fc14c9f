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
    from fleetwear.fleet.run.rundir import RunDir
    copy = tmp_path / "run"
    shutil.copytree(good_run, copy)
    foreign_entries = lambda d: RunDir(d).foreign_entries()  # noqa: E731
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


# -- trust by content (issue 31): records, replacement, pages, one writer, JSON errors -------------

def _copy(src, dst):
    import shutil
    shutil.copytree(src, dst)
    return dst


def _one_line(rc, err, *needles, code=2):
    lines = [ln for ln in err.splitlines() if ln.startswith("fleetwear ")]
    assert rc == code and len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def test_a_directory_without_a_complete_run_json_is_not_a_run(tmp_path, good_run, capsys):
    """No run.json, or one of the format before hashes: refused by report and load_run, with the
    way on; nothing is written."""
    bare = _copy(good_run, tmp_path / "bare")
    (bare / "run.json").unlink()
    before = digest(bare)
    _one_line(main(["report", str(bare)]), capsys.readouterr().err, "run.json", "fleetwear run")
    with pytest.raises(UserInputError, match="run.json"):
        fleetwear.load_run(bare)
    old = _copy(good_run, tmp_path / "old")
    info = json.loads((old / "run.json").read_text())
    info.update(format=1, files={k: v["bytes"] for k, v in info["files"].items()})
    (old / "run.json").write_text(json.dumps(info))
    _one_line(main(["report", str(old)]), capsys.readouterr().err, "format 2", "sha256")
    assert digest(bare) == before


def test_force_replaces_a_run_of_the_format_before_hashes(tmp_path, cfg, good_run, capsys):
    """A complete run.json of format 1 (sizes only) is never read, but --force may replace it when
    every file has its recorded size (that version's own check): an older reports/demo does not
    block make demo. A user's file in it still does."""
    old = _copy(good_run, tmp_path / "old")
    info = json.loads((old / "run.json").read_text())
    info.update(format=1, files={k: v["bytes"] for k, v in info["files"].items()
                                 if k not in ("report.html", "worklist.csv")})
    (old / "run.json").write_text(json.dumps(info))
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    (old / "notes.md").write_text("mine")
    _one_line(main(["run", str(toml), "--out", str(old), "--force", "--no-progress"]), capsys.readouterr().err,
              "notes.md")
    (old / "notes.md").unlink()
    assert main(["run", str(toml), "--out", str(old), "--force", "--no-progress"]) == 0
    assert json.loads((old / "run.json").read_text())["format"] == 2


def test_force_replaces_only_files_the_run_wrote_by_content(tmp_path, cfg, good_run, capsys):
    """A user's file that carries a part's name, or an edited report, is not the run's: --force
    refuses, names it, and removes nothing."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from fleetwear.io.layout import dataset_files
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    mine = _copy(good_run, tmp_path / "mine")
    part = dataset_files(mine / "lifecycle.parquet")[0]
    pq.write_table(pa.table({"my_measurements": [1.0, 2.0]}), part)
    before = digest(mine)
    rc = main(["run", str(toml), "--out", str(mine), "--force", "--no-progress"])
    _one_line(rc, capsys.readouterr().err, "part-000000.parquet", "changed since")
    assert digest(mine) == before
    edited = _copy(good_run, tmp_path / "edited")
    page = edited / "report.html"
    page.write_text(page.read_text().replace("</body>", "<p>my notes</p></body>"))
    rc = main(["run", str(toml), "--out", str(edited), "--force", "--no-progress"])
    _one_line(rc, capsys.readouterr().err, "report.html")
    assert "my notes" in page.read_text()
    assert [p.name for p in tmp_path.iterdir() if ".replaced-" in p.name] == []


def test_resume_removes_only_the_runs_own_leftovers(interrupted, tmp_path, good_run, capsys):
    """--resume deletes the parts after the checkpoint and their temporaries, by content; a user's
    dotfile in a shard folder stays, and a user's file with a later part's name stops it."""
    from fleet_cases import assert_same_rows
    out = _copy(interrupted / "run", tmp_path / "run")
    shard = out / "lifecycle.parquet" / "shard=0"
    note = shard / ".my-notes"
    note.write_text("mine")
    fake = shard / "part-000005.parquet"
    fake.write_bytes(b"not a part")
    rc = main(["run", str(interrupted / "safety.toml"), "--out", str(out), "--resume", "--no-progress"])
    _one_line(rc, capsys.readouterr().err, str(fake), "did not write")
    assert fake.read_bytes() == b"not a part" and note.read_text() == "mine"
    fake.unlink()
    assert main(["run", str(interrupted / "safety.toml"), "--out", str(out), "--resume", "--no-progress"]) == 0
    assert note.read_text() == "mine"
    note.unlink()
    assert_same_rows(good_run, out)


def test_an_interrupted_replacement_is_restored_or_said(tmp_path, cfg, good_run, monkeypatch, capsys):
    """A --force killed after it set the old run aside: the next command puts it back when --out is
    gone; while the new run is incomplete, its messages say where the old one is, and --force again
    replaces it with the old run set aside (not a second copy)."""
    out = tmp_path / "run"
    aside = _copy(good_run, tmp_path / ".run.replaced-0badc0de")
    before = digest(aside)
    with pytest.warns(UserWarning, match="restored"):
        fleetwear.load_run(out)
    assert digest(out) == before and not aside.exists()
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)

    def stop(step, wheel_id, profiles):
        if step == 1:
            raise KeyboardInterrupt()
    monkeypatch.setattr(hooks, "STEP_HOOK", stop)
    assert main(["run", str(toml), "--out", str(out), "--force", "--no-progress"]) == 130
    monkeypatch.setattr(hooks, "STEP_HOOK", None)
    capsys.readouterr()
    _one_line(main(["report", str(out)]), capsys.readouterr().err, "incomplete", ".run.replaced-")
    assert main(["run", str(toml), "--out", str(out), "--force", "--no-progress"]) == 0
    assert "set aside again" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "safety.toml"]


def test_an_edited_page_is_kept(tmp_path, good_run, capsys):
    """report replaces report.html only while it is byte for byte what fleetwear wrote; compare
    never writes over a run's own report, even with --force."""
    run = _copy(good_run, tmp_path / "run")
    page = run / "report.html"
    assert main(["report", str(run)]) == 0                     # as written: replaced
    page.write_text(page.read_text().replace("</body>", "<p>my notes</p></body>"))
    capsys.readouterr()
    _one_line(main(["report", str(run)]), capsys.readouterr().err, "report.html", "--force")
    assert "my notes" in page.read_text()
    for extra in ([], ["--force"]):
        rc = main(["compare", str(good_run), str(run), "--out", str(good_run / "report.html"), *extra])
        _one_line(rc, capsys.readouterr().err, "own report.html")
    assert main(["report", str(run), "--force"]) == 0
    assert "my notes" not in page.read_text()
    fleetwear.load_run(run)                                    # its record follows the new page


def test_one_writer_per_run_directory(tmp_path, cfg, good_run, interrupted, capsys):
    """While a process holds a run directory's lock, run --force, --resume and report into it are
    refused (exit 2) with the holder's process id; once it is gone (killed), they go on."""
    import subprocess
    import sys
    run = _copy(good_run, tmp_path / "run")
    half = _copy(interrupted / "run", tmp_path / "half")
    code = ("import sys, time\nfrom fleetwear.fleet.run.rundir import RunDir\n"
            "for d in sys.argv[1:]:\n    RunDir(d).lock()\nprint('locked', flush=True)\ntime.sleep(120)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(run), str(half)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        toml = tmp_path / "safety.toml"
        toml.write_text(cfg.toml_text)
        needle = f"process {holder.pid}"
        _one_line(main(["run", str(toml), "--out", str(run), "--force", "--no-progress"]),
                  capsys.readouterr().err, needle)
        _one_line(main(["report", str(run)]), capsys.readouterr().err, needle)
        _one_line(main(["run", str(interrupted / "safety.toml"), "--out", str(half), "--resume", "--no-progress"]),
                  capsys.readouterr().err, needle)
    finally:
        holder.kill()
        holder.wait()
    assert main(["report", str(run)]) == 0                     # a dead holder's lock file is no lock
    assert not (run / ".fleetwear.lock").exists()


def test_json_errors_are_one_json_object(tmp_path, capsys):
    """With --json a failure prints one object on stdout (error, parameter, got, expected), exit 2:
    a bad value, an argument error, a missing file."""
    cases = [(["evolve", "--json", "--speed-kmh", "300", "--distance-km", "1e12"], "--distance-km", 1e12),
             (["run", "--json", str(tmp_path / "c.toml"), "--wheels", "many"], "--wheels", "many"),
             (["run", str(tmp_path / "missing.toml"), "--json"], "config file", str(tmp_path / "missing.toml"))]
    for argv, parameter, got in cases:
        try:
            rc = main(argv)
        except SystemExit as exc:          # argparse's errors exit from inside the parser
            rc = exc.code
        out, err = capsys.readouterr()
        obj = json.loads(out)
        assert rc == 2 and set(obj) == {"error", "parameter", "got", "expected"}, (out, err)
        assert obj["parameter"] == parameter and obj["got"] == got and obj["expected"], obj
        assert obj["error"] in err


def test_two_force_runs_into_one_directory_do_not_race(tmp_path, cfg, good_run):
    """Two `run --force` started together into one run directory: one writes it, the other stops
    with one line on the lock (or on the directory the first just made), exit 2; what is left is
    one complete run that reads."""
    import subprocess
    import sys
    out = _copy(good_run, tmp_path / "run")
    toml = tmp_path / "safety.toml"
    toml.write_text(cfg.toml_text)
    argv = [sys.executable, "-m", "fleetwear", "run", str(toml), "--out", str(out), "--force", "--no-progress"]
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    done = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in done)
    assert codes in ([0, 2], [0, 0]), done          # [0, 0]: the second began after the first had ended
    for rc, err in done:
        if rc == 2:
            line = _one_line(rc, err)
            assert "holds its lock" in line or "at the same moment" in line, line
    fleetwear.load_run(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "safety.toml"]
