"""The run directory of a fleet run: checking ``--out`` / ``--resume`` before any work,
creating it, and removing what a failed run wrote (:func:`fleetwear.fleet.simulate.run_fleet`)."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from ..analysis.single import DEFAULT_LINE_METHOD
from ..errors import UserInputError
from . import checkpoint as ck
from .config import FleetConfig


def _is_replaceable(path: Path) -> bool:
    """Whether ``--force`` may replace ``path``: an empty directory or a run directory."""
    if not path.is_dir() or path.is_symlink():
        return False
    entries = {p.name for p in path.iterdir()}
    return not entries or "lifecycle.parquet" in entries or "run.json" in entries


def check_out_dir(out_dir, force: bool = False) -> Path:
    """Raise :class:`UserInputError` unless ``out_dir`` may be written (see :func:`run_fleet`)."""
    out = Path(out_dir)
    if out.exists() or out.is_symlink():
        if not force:
            raise UserInputError("--out", str(out), "a directory that does not exist yet "
                                 "(pass --force to replace an earlier run)")
        if not _is_replaceable(out):
            raise UserInputError("--out", str(out), "with --force, an earlier run directory "
                                 "(one with lifecycle.parquet or run.json) or an empty directory; refusing "
                                 "to replace anything else")
    if out.name in ("", ".", ".."):
        raise UserInputError("--out", str(out), "a directory name (not '.' or '..')")
    return out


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


def check_resume_dir(out_dir, config: FleetConfig, line_method: str = DEFAULT_LINE_METHOD):
    """Check that ``out_dir`` holds an interrupted run of ``config`` with a checkpoint;
    returns ``(path, run.json contents)`` or raises :class:`UserInputError`."""
    out = Path(out_dir)
    info = ck.read_run_info(out) if out.is_dir() else None
    if info is None:
        raise UserInputError("--resume", str(out), "a run directory started by `fleetwear run` "
                             "(with run.json) to continue")
    if info.get("complete"):
        raise UserInputError("--resume", str(out), "an interrupted run; this one is complete "
                             "(nothing to resume)")
    if info.get("config_fingerprint") != ck.config_fingerprint(config):
        raise UserInputError("--resume", str(out), "a run of the same config and overrides "
                             f"(it was started from a different {info.get('config_name')!r} config; "
                             "run without --resume, with --force, to start again)")
    if info.get("line_method") != line_method:
        raise UserInputError("--resume", str(out), f"line_method {info.get('line_method')!r} "
                             "as the run was started with")
    stored = int(info["shard_wheels"])
    if config.run.shard_wheels is not None and config.run.shard_wheels != stored:
        raise UserInputError("--shard-wheels", config.run.shard_wheels,
                             f"the run's own shard size {stored} on --resume (or leave it out)")
    if not ck.committed_checkpoints(out):
        raise UserInputError("--resume", str(out), "a run with at least one checkpoint; it was "
                             "interrupted before its first one (start again with --force)")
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
