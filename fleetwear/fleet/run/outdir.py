"""The run directory of a fleet run: checking ``out`` / ``resume`` before any work,
creating it, and removing what a failed run wrote (:func:`fleetwear.fleet.run.simulate.run_fleet`)."""
from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

from ...engine.line import DEFAULT_LINE_METHOD
from ...errors import UserInputError
from ...io.paths import check_writable
from . import checkpoint
from ..config import FleetConfig


RUN_FILES = ("lifecycle.parquet", "events.parquet", "profiles.parquet", "wheels.parquet",
             "summary.json", "report.html", "worklist.csv", "run.json")
"""Entries of a complete run directory, as :func:`fleetwear.run` writes them (the three
step tables are dataset directories, see :mod:`fleetwear.io.parquet`)."""

RUN_ENTRIES = frozenset(RUN_FILES) | {checkpoint.CHECKPOINT_DIR}
"""Everything a run may leave in its directory (besides its hidden ``.*.tmp`` files)."""

SET_ASIDE_INFIX = ".replaced-"
"""``force`` renames the run it replaces to ``.<name>.replaced-<token>`` beside it until
the new run completes (:func:`set_aside`)."""


def is_run_record(info) -> bool:
    """Whether ``info`` (a parsed ``run.json``) is one that ``fleetwear run`` wrote."""
    return isinstance(info, dict) and info.get("format") == checkpoint.RUN_FORMAT and \
        isinstance(info.get("config_fingerprint"), str) and "complete" in info


_TABLE_DIRS = tuple(f"{t}.parquet" for t in checkpoint.TABLES)
_PART = re.compile(r"part-\d+\.parquet|\.part-.*\.tmp")
_SHARD = re.compile(r"shard=\d+")
_CHECKPOINT = re.compile(r"shard-\d+\.npz|\.shard-.*\.tmp")


def foreign_entries(path: Path) -> list[str]:
    """Everything under the run directory ``path`` that a run does not write (relative paths):
    the whole tree is walked, not only its top level, and a hidden ``.tmp`` file counts as the
    run's only when it is the temporary of one of the run's own files."""
    out = []
    for e in sorted(path.iterdir()):
        name = e.name
        if name.startswith(".") and name.endswith(".tmp"):
            if not any(name.startswith(f".{f}.") for f in RUN_FILES + (checkpoint.CHECKPOINT_DIR,)):
                out.append(name)
        elif name not in RUN_ENTRIES or e.is_symlink():
            out.append(name)
        elif name in _TABLE_DIRS and e.is_dir():
            for s in sorted(e.iterdir()):
                if not (_SHARD.fullmatch(s.name) and s.is_dir() and not s.is_symlink()):
                    out.append(f"{name}/{s.name}")
                    continue
                out += [f"{name}/{s.name}/{p.name}" for p in sorted(s.iterdir())
                        if not (_PART.fullmatch(p.name) and p.is_file())]
        elif name == checkpoint.CHECKPOINT_DIR and e.is_dir():
            out += [f"{name}/{p.name}" for p in sorted(e.iterdir()) if not (_CHECKPOINT.fullmatch(p.name) and p.is_file())]
        elif e.is_dir() and name not in _TABLE_DIRS + (checkpoint.CHECKPOINT_DIR,):
            out.append(f"{name}/")            # a run writes this name as a file, not a directory
    return out


def why_not_replaceable(path: Path) -> str | None:
    """None if ``force`` may replace ``path`` (an empty directory, or a run directory
    holding only what a run writes); else why not."""
    if path.is_symlink() or not path.is_dir():
        return "not a directory"
    entries = sorted(path.iterdir())
    if not entries:
        return None
    try:
        info = checkpoint.read_run_info(path)
    except UserInputError:
        info = None
    if not is_run_record(info):
        return "not a run directory (no run.json written by `fleetwear run`)"
    foreign = foreign_entries(path)
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        return f"it also holds files a run does not write ({shown})"
    return None


def check_out_dir(out_dir, force: bool = False) -> Path:
    """Raise :class:`UserInputError` unless ``out_dir`` may be written (see
    :func:`fleetwear.fleet.run.simulate.run_fleet`): a directory that does not exist yet, or with
    ``force`` an empty one or an earlier run directory that holds nothing but a run's files."""
    if str(out_dir) == "":
        raise UserInputError("out", "", "a directory name (not empty)")
    out = Path(out_dir)
    if out.name in ("", ".", ".."):
        raise UserInputError("out", str(out), "a directory name (not '.' or '..')")
    if out.exists() or out.is_symlink():
        if not force:
            raise UserInputError("out", str(out), "a directory that does not exist yet "
                                 "(pass `force` to replace an earlier run)")
        why = why_not_replaceable(out)
        if why is not None:
            raise UserInputError("out", str(out), f"with `force`, an earlier run directory or an "
                                 f"empty directory; refusing to replace this one: {why}")
    check_writable(out, "out", directory=True)
    return out


def set_aside(out: Path) -> Path:
    """Rename the run directory ``out`` that ``force`` replaces to a hidden sibling (the
    same file system, so one atomic rename); returns the new path."""
    import uuid
    backup = out.with_name(f".{out.name}{SET_ASIDE_INFIX}{uuid.uuid4().hex[:8]}")
    os.rename(out, backup)
    return backup


def restore(backup: Path, out: Path) -> None:
    """Put a set-aside run back at ``out`` (the replacement failed before keeping anything)."""
    os.rename(backup, out)


def drop_set_aside(out: Path, info: dict) -> None:
    """Delete the run that ``out``'s run replaced (``run.json``'s ``replaces``), once ``out``
    is complete."""
    import shutil
    name = info.get("replaces")
    if name and SET_ASIDE_INFIX in name and "/" not in name:
        shutil.rmtree(out.parent / name, ignore_errors=True)


def make_parents(path: Path) -> list[Path]:
    """mkdir -p ``path``; returns the directories it created (outermost first)."""
    created = []
    p = path
    while not p.exists():
        created.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    return created[::-1]


def umask_permissions(run_dir: Path) -> None:
    """Give the files the permissions of the umask (temporary files are created 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    for p in run_dir.iterdir():
        if p.is_file():
            p.chmod(0o666 & ~mask)


def with_stored_layout(config: FleetConfig, info: dict) -> FleetConfig:
    """``config`` with the shard size of ``run.json`` (the layout of its parts)."""
    return dataclasses.replace(config, run=dataclasses.replace(
        config.run, shard_wheels=int(info["shard_wheels"])))


def with_stored_overrides(config: FleetConfig, out_dir) -> FleetConfig:
    """``config`` with the overrides the run in ``out_dir`` was started with (``run.json``'s
    ``overrides``) where ``config`` does not set them itself: ``resume`` needs no repeated
    ``wheels`` or ``horizon_km``."""
    out = Path(out_dir)
    try:
        info = checkpoint.read_run_info(out) if out.is_dir() else None
    except UserInputError:
        return config
    stored = (info or {}).get("overrides") or {}
    given = {k for k, _ in config.overrides}
    kwargs = {k.split(".", 1)[1]: v for k, v in stored.items()
              if k not in given and k != "run.threads"}
    return config.with_overrides(**kwargs) if kwargs else config


def check_resume_dir(out_dir, config: FleetConfig, line_method: str = DEFAULT_LINE_METHOD):
    """Check that ``out_dir`` holds an interrupted run of ``config`` (its stored overrides
    applied, :func:`with_stored_overrides`) with a checkpoint; returns ``(path, run.json
    contents)`` or raises :class:`UserInputError`."""
    out = Path(out_dir)
    info = checkpoint.read_run_info(out) if out.is_dir() else None
    if info is None:
        raise UserInputError("resume", str(out), "a run directory started by `fleetwear run` "
                             "(with run.json) to continue")
    if info.get("complete"):
        raise UserInputError("resume", str(out), "an interrupted run; this one is complete "
                             "(nothing to resume)")
    if info.get("config_fingerprint") != checkpoint.config_fingerprint(config):
        raise UserInputError("resume", str(out), "a run of the same config and overrides "
                             f"(it was started from a different {info.get('config_name')!r} config; "
                             "run without `resume`, with `force`, to start again)")
    if info.get("line_method") != line_method:
        raise UserInputError("resume", str(out), f"line_method {info.get('line_method')!r} "
                             "as the run was started with")
    stored = int(info["shard_wheels"])
    if config.run.shard_wheels is not None and config.run.shard_wheels != stored:
        raise UserInputError("shard_wheels", config.run.shard_wheels,
                             f"the run's own shard size {stored} on `resume` (or leave it out)")
    if not checkpoint.committed_checkpoints(out):
        raise UserInputError("resume", str(out), "a run with at least one checkpoint; it was "
                             "interrupted before its first one (start again with `force`)")
    return out, info


def remove_failed(out: Path, created: list[Path]) -> None:
    """Remove a run directory that failed before its first checkpoint (nothing to resume)
    and the parents it created."""
    import shutil
    shutil.rmtree(out, ignore_errors=True)
    for p in reversed(created):
        try:
            p.rmdir()
        except OSError:
            break
