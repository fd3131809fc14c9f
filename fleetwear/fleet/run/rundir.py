"""The run directory's one owner: :class:`RunDir`, where each file lives and how it is written,
read, checked and resumed. The layout is in ``docs/scale-out.md``; the file formats behind the
methods are :mod:`.checkpoint` (``run.json``, the shard checkpoints), :mod:`.outdir` (what may be
replaced, set aside or removed) and :mod:`fleetwear.io.layout` (the part names)."""
from __future__ import annotations

import shutil
from pathlib import Path

from ...engine.line import DEFAULT_LINE_METHOD
from ...errors import UserInputError
from ...io import layout
from . import checkpoint, outdir


class RunDir:
    """A fleet run's directory ``path``.

    Layout: ``run.json``; ``lifecycle.parquet/``, ``events.parquet/``, ``profiles.parquet/``
    (``shard=S/part-F.parquet``); ``wheels.parquet``; ``summary.json``; ``report.html``; and
    ``checkpoints/shard-S.npz`` until the run is complete.
    """

    TABLES = checkpoint.TABLES
    RUN_FILE = checkpoint.RUN_FILE
    CHECKPOINT_DIR = checkpoint.CHECKPOINT_DIR

    def __init__(self, path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    # -- paths ----------------------------------------------------------------------------
    def table_dir(self, table: str) -> Path:
        """The dataset directory of ``table`` (one of :attr:`TABLES`)."""
        return self.path / f"{table}.parquet"

    def shard_dir(self, table: str, shard: int) -> Path:
        return layout.shard_dir(self.table_dir(table), shard)

    def part(self, table: str, shard: int, first_step: int) -> Path:
        """The part of ``table`` that ``shard`` writes from step ``first_step`` on."""
        return layout.part_path(self.table_dir(table), shard, first_step)

    def checkpoint(self, shard: int) -> Path:
        return checkpoint.checkpoint_path(self.path, shard)

    # -- read -----------------------------------------------------------------------------
    def info(self) -> dict | None:
        """``run.json``, or None when there is none (a one-line error when it is damaged)."""
        return checkpoint.read_run_info(self.path) if self.path.is_dir() else None

    def checkpoints(self) -> list[Path]:
        """The shard checkpoints (none: nothing to resume)."""
        return checkpoint.committed_checkpoints(self.path)

    def committed_steps(self, n_shards: int | None = None) -> int:
        """Steps every shard has committed (0 when fewer than ``n_shards`` have a checkpoint)."""
        return checkpoint.committed_steps(self.path, n_shards)

    def committed_parts(self, shard: int, before_step: int) -> dict[str, list[Path]]:
        """Per table, the parts ``shard`` wrote for the steps before ``before_step``."""
        out = {}
        for name in self.TABLES:
            d = self.shard_dir(name, shard)
            out[name] = [p for p in layout.dataset_files(d.parent)
                         if p.parent == d and layout.part_first_step(p) < before_step] if d.is_dir() else []
        return out

    def part_sizes(self, parts: dict[str, list[Path]]) -> dict[str, int]:
        """{path relative to the run directory: size [bytes]} of ``parts``."""
        return {str(p.relative_to(self.path)): p.stat().st_size for files in parts.values() for p in files}

    # -- write ----------------------------------------------------------------------------
    def write_info(self, info: dict) -> None:
        """Write ``run.json`` atomically."""
        checkpoint.write_run_info(self.path, info)

    def create(self, force: bool = False) -> tuple[list[Path], Path | None]:
        """Make the directory of a new run (:meth:`check_new` first): with ``force`` an earlier
        run here is set aside until the new one completes. Returns ``(the parents created, the
        set-aside run or None)`` for :meth:`discard`."""
        out = outdir.check_out_dir(self.path, force)
        created = outdir.make_parents(out.parent)
        backup = None
        if out.exists():    # force: checked above to be a run directory or an empty one
            if any(out.iterdir()):
                backup = outdir.set_aside(out)
            else:
                out.rmdir()
        out.mkdir()
        return created, backup

    def mark_complete(self, info: dict) -> None:
        """Record the run's files in ``run.json``, mark it complete, drop the checkpoints and
        the run it replaced (the run is final now: a later check reads exactly these files)."""
        outdir.umask_permissions(self.path)
        self.write_info({**info, "complete": True, "files": checkpoint.committed_files(self.path)})
        shutil.rmtree(self.path / self.CHECKPOINT_DIR, ignore_errors=True)
        outdir.drop_set_aside(self.path, info)

    def discard(self, created: list[Path], backup: Path | None) -> None:
        """After a failure before the first checkpoint (nothing to resume): leave nothing, and
        put back the run that ``force`` set aside, as it was."""
        if self.checkpoints():
            return
        outdir.remove_failed(self.path, [] if backup is not None else created)
        if backup is not None:
            outdir.restore(backup, self.path)

    def save_checkpoint(self, shard: int, wheel_id, state, fingerprint: str) -> Path:
        """Commit ``shard``'s state, with a record of the parts it has written."""
        state.parts = self.part_sizes(self.committed_parts(shard, state.next_step))
        return checkpoint.save_checkpoint(self.path, shard, wheel_id, state, fingerprint)

    # -- check ----------------------------------------------------------------------------
    def check_new(self, force: bool = False) -> "RunDir":
        """May a new run be written here? (One line naming ``out`` and the way on, if not.)"""
        return RunDir(outdir.check_out_dir(self.path, force))

    def replaceable(self) -> str | None:
        """None if ``force`` may replace this directory, else why not."""
        return outdir.why_not_replaceable(self.path)

    def with_stored_overrides(self, config):
        """``config`` with the overrides this run was started with, where it sets none itself."""
        return outdir.with_stored_overrides(config, self.path)

    def check_resume(self, config, line_method: str = DEFAULT_LINE_METHOD) -> dict:
        """This directory holds an interrupted run of ``config`` with a checkpoint; returns
        its ``run.json`` (one line naming ``resume`` and the way on, if not)."""
        return outdir.check_resume_dir(self.path, config, line_method)[1]

    def check_readable(self, where: str = "DIR", allow_incomplete: bool = False) -> "RunDir":
        """A complete run directory whose files are those its ``run.json`` recorded (an
        incomplete one with ``allow_incomplete``); else one line naming ``where``."""
        d = self.path
        if not d.is_dir() or not self.table_dir("lifecycle").exists():
            raise UserInputError(where, str(d), "a run directory written by `fleetwear run` "
                                                "(a directory with lifecycle.parquet)")
        info = self.info()
        if info is not None and not info.get("complete") and not allow_incomplete:
            raise UserInputError(where, str(d), "a complete run; this one is incomplete (interrupted): "
                                 "finish it with `fleetwear run` and `resume`")
        if info is not None and info.get("complete"):
            checkpoint.check_committed_files(d, info)  # a deleted, cut or added part: never read as whole
        return self

    # -- resume ---------------------------------------------------------------------------
    def remove_uncommitted(self, shard: int, next_step: int) -> None:
        """Delete ``shard``'s parts from ``next_step`` on (and hidden temporaries): what an
        interrupted interval may have left; they are written again."""
        for name in self.TABLES:
            d = self.shard_dir(name, shard)
            if not d.is_dir():
                continue
            for p in d.iterdir():
                if p.name.startswith("."):
                    p.unlink(missing_ok=True)
                elif p.name.startswith("part-") and p.suffix == ".parquet":
                    try:
                        first = layout.part_first_step(p)
                    except ValueError:          # not a name the run writes: not ours to delete
                        continue
                    if first >= next_step:
                        p.unlink(missing_ok=True)

    def load_checkpoint(self, shard: int, wheel_id, fingerprint: str):
        """``shard``'s committed state (None: none yet), its recorded parts checked on disk."""
        state = checkpoint.load_checkpoint(self.path, shard, wheel_id, fingerprint)
        if state is not None:
            now = self.part_sizes(self.committed_parts(shard, state.next_step))
            checkpoint.check_committed_parts(self.path, shard, state, now)
        return state
