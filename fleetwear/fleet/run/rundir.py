"""The run directory's one owner: :class:`RunDir`, where each file lives and how it is written,
recorded (sha256), read, checked, locked, replaced and resumed. No other module touches a run's
files. The layout is in ``docs/scale-out.md``, the promises in ``docs/reliability.md``; the file
formats behind the methods are :mod:`.checkpoint` (``run.json``, the shard checkpoints),
:mod:`.lock` (one writer) and :mod:`fleetwear.io.layout` (the part names)."""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
import uuid
import warnings
from pathlib import Path

from ...engine.line import DEFAULT_LINE_METHOD
from ...errors import UserInputError
from ...io import layout
from ...io.atomic import atomic_write_bytes
from ...io.digest import file_record, matches_record
from ...io.paths import check_writable
from . import checkpoint, lock

WHEELS_FILE = "wheels.parquet"
SUMMARY_FILE = "summary.json"
REPORT_FILE = "report.html"
WORKLIST_FILE = "worklist.csv"

RUN_FILES = ("lifecycle.parquet", "events.parquet", "profiles.parquet", WHEELS_FILE,
             SUMMARY_FILE, REPORT_FILE, WORKLIST_FILE, checkpoint.RUN_FILE)
"""Entries of a complete run directory, as :func:`fleetwear.run` writes them (the three
step tables are dataset directories, see :mod:`fleetwear.io.parquet`)."""

DATA_FILES = tuple(f"{t}.parquet" for t in checkpoint.TABLES) + (WHEELS_FILE, SUMMARY_FILE)
"""What a reader reads: verified against ``run.json``'s record (size and sha256) before it is read."""

PAGE_FILES = (REPORT_FILE, WORKLIST_FILE)
"""Recorded too, but rewritten by ``fleetwear report``: checked when they would be replaced."""

SET_ASIDE_INFIX = ".replaced-"
"""``force`` renames the run it replaces to ``.<name>.replaced-<token>`` beside it until the new
run completes (:meth:`RunDir.create`)."""

NEW_INFIX = ".new-"
"""A new run directory is made as ``.<name>.new-<token>``, locked, then renamed to ``<name>``."""

RUN_FINGERPRINT_KEY = "fleetwear.run_fingerprint"
"""The Parquet metadata key of every part a run writes: its config fingerprint (a part written
after the last checkpoint is the run's by this content, not by its name)."""

_TEMP = re.compile(r"\.(?P<target>.+)\.[a-z0-9_]{8}\.tmp")      # io.atomic's temporaries
_PART = re.compile(r"part-\d+\.parquet")
_SHARD = re.compile(r"shard=\d+")
_CHECKPOINT = re.compile(r"shard-\d+\.npz")


def is_run_record(info) -> bool:
    """Whether ``info`` (a parsed ``run.json``) is one that this ``fleetwear run`` wrote."""
    return isinstance(info, dict) and info.get("format") == checkpoint.RUN_FORMAT and \
        isinstance(info.get("config_fingerprint"), str) and "complete" in info


LEGACY_RUN_FORMAT = 1
"""``run.json`` of fleetwear 0.1 before the hashes: ``files`` records sizes only. Never read as a
run; ``force`` may replace a complete one whose files all have their recorded sizes (the check
of that version), so that an older ``reports/demo`` does not block ``make demo``."""


def _legacy_record(info) -> dict | None:
    """A complete format-1 record as {relative path: {"bytes", "sha256": None}}, else None."""
    if not (isinstance(info, dict) and info.get("format") == LEGACY_RUN_FORMAT and info.get("complete") is True
            and isinstance(info.get("config_fingerprint"), str) and isinstance(info.get("files"), dict)):
        return None
    files = info["files"]
    if not all(isinstance(v, int) for v in files.values()):
        return None
    return {k: {"bytes": v, "sha256": None} for k, v in files.items()}


def with_stored_layout(config, info: dict):
    """``config`` with the shard size of ``run.json`` (the layout of its parts)."""
    return dataclasses.replace(config, run=dataclasses.replace(config.run, shard_wheels=int(info["shard_wheels"])))


def _note(text: str) -> None:
    warnings.warn(text, UserWarning, stacklevel=3)


def _part_of_run(path: Path, fingerprint: str) -> bool:
    import pyarrow.parquet as pq
    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception:      # unreadable, or not Parquet: not the run's
        return False
    return meta.get(RUN_FINGERPRINT_KEY.encode()) == fingerprint.encode()


def _verify(root: Path, recorded: dict, present: dict, who: str, kind: str, again: str) -> None:
    """The files ``present`` ({relative path: Path}) against what ``who`` recorded ({relative path:
    {"bytes", "sha256"}}): the first one missing, of another size or content, or not recorded is a
    one-line :class:`UserInputError` naming it."""
    for rel, rec in sorted(recorded.items()):
        path = root / rel
        if rel not in present:
            raise UserInputError(str(path), "missing", f"the {kind} {who} wrote ({rec['bytes']:,} bytes): {again}")
        size = present[rel].stat().st_size
        if size != rec["bytes"]:
            raise UserInputError(str(path), f"{size:,} bytes", f"the {rec['bytes']:,} bytes {who} wrote: {again}")
    from concurrent.futures import ThreadPoolExecutor
    names = sorted(recorded)                              # sizes all right: now the content, in threads
    with ThreadPoolExecutor(max_workers=min(8, os.cpu_count() or 1)) as pool:   # (hashlib lets go of the GIL)
        digests = dict(zip(names, pool.map(lambda rel: file_record(present[rel])["sha256"], names)))
    for rel, rec in sorted(recorded.items()):
        if digests[rel] != rec["sha256"]:
            raise UserInputError(str(root / rel), "other content than was written (its sha256 differs)",
                                 f"the {kind} {who} wrote: {again}")
    extra = sorted(set(present) - set(recorded))
    if extra:
        raise UserInputError(str(root / extra[0]), f"a {kind} {who} did not record", f"only {who}'s own {kind}s: {again}")


class RunDir:
    """A fleet run's directory ``path``.

    Layout: ``run.json``; ``lifecycle.parquet/``, ``events.parquet/``, ``profiles.parquet/``
    (``shard=S/part-F.parquet``); ``wheels.parquet``; ``summary.json``; ``report.html``;
    ``worklist.csv``; ``checkpoints/shard-S.npz`` until the run is complete; ``.fleetwear.lock``
    while a writer holds it. ``run.json`` records the size and sha256 of every file the run wrote.
    """

    TABLES = checkpoint.TABLES
    RUN_FILE = checkpoint.RUN_FILE
    CHECKPOINT_DIR = checkpoint.CHECKPOINT_DIR

    def __init__(self, path):
        self.path = Path(path)
        self._lock = None

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    @staticmethod
    def fingerprint(config) -> str:
        """The config fingerprint of a run of ``config`` (:func:`.checkpoint.config_fingerprint`)."""
        return checkpoint.config_fingerprint(config)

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

    def set_aside_runs(self) -> list[Path]:
        """Runs that ``force`` set aside beside this directory (``.NAME.replaced-*``)."""
        parent, name = self.path.parent, self.path.name
        if not parent.is_dir() or name in ("", ".", ".."):
            return []
        return sorted(p for p in parent.glob(f".{glob_escape(name)}{SET_ASIDE_INFIX}*")
                      if p.is_dir() and not p.is_symlink())

    # -- read -----------------------------------------------------------------------------
    def info(self) -> dict | None:
        """``run.json``, or None when there is none (a one-line error when it is damaged)."""
        return checkpoint.read_run_info(self.path) if self.path.is_dir() else None

    def record(self, info: dict | None = None) -> dict:
        """``run.json``'s record of the files the run wrote: {relative path: {"bytes", "sha256"}}."""
        info = self.info() if info is None else info
        files = (info or {}).get("files")
        if not isinstance(files, dict):
            return {}
        return {k: v for k, v in files.items() if isinstance(v, dict) and {"bytes", "sha256"} <= set(v)}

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

    def _relative(self, paths) -> dict[str, Path]:
        return {p.relative_to(self.path).as_posix(): p for p in paths}

    def data_files(self) -> dict[str, Path]:
        """Every file of :data:`DATA_FILES` here (a table's parts one by one), by relative path."""
        found = []
        for name in DATA_FILES:
            p = self.path / name
            found += sorted(q for q in p.rglob("*.parquet") if not q.name.startswith(".")) if p.is_dir() else [p]
        return self._relative(q for q in found if q.is_file())

    def holder(self) -> str | None:
        """Who is writing this run directory now (None: nobody, or this process)."""
        return lock.holder(self.path) if self.path.is_dir() else None

    # -- lock -----------------------------------------------------------------------------
    def lock(self, where: str = "out") -> "RunDir":
        """Take this directory's lock for this process (one writer: a second one gets one line naming
        the holder); :meth:`unlock` gives it back."""
        if self._lock is None:
            self._lock = lock.acquire(self.path, where)
        return self

    def unlock(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # -- write ----------------------------------------------------------------------------
    def write_info(self, info: dict) -> None:
        """Write ``run.json`` atomically."""
        checkpoint.write_run_info(self.path, info)

    def write_file(self, name: str, data: bytes) -> Path:
        """Write the run's file ``name`` (summary, sampled fleet, report page, worklist), recorded
        in ``run.json`` by its size and sha256 *before* it is written (so no moment leaves a file of
        the run that its record does not name), then atomically."""
        import hashlib
        info = self.info() or {}
        record = self.record(info)
        record[name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        self.write_info({**info, "files": record})
        return atomic_write_bytes(self.path / name, data)

    def create(self, force: bool = False) -> tuple[list[Path], Path | None]:
        """Make and lock the directory of a new run (:meth:`check_new` first): with ``force`` an
        earlier run here is set aside until the new one completes. Returns ``(the parents created,
        the set-aside run or None)`` for :meth:`discard`."""
        self.recover_replaced(force=force)
        out = self.check_new(force, contents=False).path
        created = _make_parents(out.parent)
        backup, old = None, None
        if out.exists() and not (out.is_dir() and not any(out.iterdir())):   # force: a run, checked under its lock
            try:
                info = self.info()
            except UserInputError:
                info = None
            if not is_run_record(info) and _legacy_record(info) is None:  # not a run: no lock file put in it
                why = self.replaceable()
                raise UserInputError("out", str(out), f"with `force`, an earlier run directory or an empty "
                                     f"directory; refusing to replace this one: {why}")
            self.lock("out")
            why = self.replaceable()
            if why is not None:
                self.unlock()
                raise UserInputError("out", str(out), f"with `force`, an earlier run directory or an empty "
                                     f"directory; refusing to replace this one: {why}")
            backup = out.with_name(f".{out.name}{SET_ASIDE_INFIX}{uuid.uuid4().hex[:8]}")
            os.rename(out, backup)       # one atomic rename on the same file system
            old, self._lock = self._lock, None
            old.moved_to(backup)
        # the new directory appears already locked (made under a hidden name, locked, renamed): no
        # other writer ever sees it empty, so none can take it or rename its own onto it
        fresh = out.with_name(f".{out.name}{NEW_INFIX}{uuid.uuid4().hex[:8]}")
        fresh.mkdir()
        new = None
        try:
            new = lock.acquire(fresh, "out")
            os.rename(fresh, out)        # onto nothing, or onto an empty directory: one atomic step
        except (OSError, UserInputError):
            if new is not None:
                new.release()
            shutil.rmtree(fresh, ignore_errors=True)
            if old is not None:
                old.release()
            kept = f"; the run it was to replace is at {backup}" if backup is not None else ""
            raise UserInputError("out", str(out), f"a directory that no other process creates at the same "
                                 f"moment{kept}") from None
        new.moved_to(out)
        self._lock = new
        if old is not None:
            old.release()
        return created, backup

    def begin(self, config, *, resume: bool, force: bool, line_method: str, shard_wheels: int,
              initial_fingerprint: str | None, start_date: str, version: str):
        """Open this directory for a run of ``config``: with ``resume`` check the interrupted run here
        (:meth:`check_resume`, the measured profiles it started from), else create it
        (:meth:`create`) and write its ``run.json``; lock it either way. Returns ``(config with the
        run's shard layout, run.json, the parents created, the set-aside run or None)``."""
        if resume:
            info = self.check_resume(config, line_method)
            if info.get("initial_profiles") != initial_fingerprint:
                raise UserInputError("initial_profiles", "a different set" if initial_fingerprint else None,
                                     "the measured profiles the run was started with (or none, as it was)")
            self.lock("resume")
            return with_stored_layout(config, info), info, [], None
        created, backup = self.create(force)
        info = {"format": checkpoint.RUN_FORMAT, "complete": False, "config_name": config.name,
                "config_fingerprint": checkpoint.config_fingerprint(config), "wheels": config.fleet.wheels,
                "steps": config.run.n_steps, "shard_wheels": int(shard_wheels),
                "checkpoint_every": config.run.checkpoint_every, "line_method": line_method,
                "overrides": dict(config.overrides), "replaces": None if backup is None else backup.name,
                "initial_profiles": initial_fingerprint, "start_date": start_date, "fleetwear_version": version}
        try:
            self.write_info(info)
        except BaseException:
            self.discard(created, backup)
            raise
        return with_stored_layout(config, info), info, created, backup

    def save_checkpoint(self, shard: int, wheel_id, state, fingerprint: str) -> Path:
        """Commit ``shard``'s state, with a record (size, sha256) of the parts it has written: the
        parts of its last checkpoint keep their record, the new ones are hashed."""
        before = state.parts or {}
        now = self._relative(p for files in self.committed_parts(shard, state.next_step).values() for p in files)
        state.parts = {rel: before[rel] if isinstance(before.get(rel), dict) and before[rel].get("bytes") ==
                       p.stat().st_size else file_record(p) for rel, p in now.items()}
        return checkpoint.save_checkpoint(self.path, shard, wheel_id, state, fingerprint)

    def mark_complete(self, info: dict) -> None:
        """Record every file of the run in ``run.json`` (the parts from their checkpoints' records;
        what a checkpoint did not hash is hashed now), mark it complete, drop the checkpoints and the
        run it replaced, and let go of the lock: the run is final."""
        for p in self.path.iterdir():
            if p.is_file() and not p.name.startswith("."):
                p.chmod(0o666 & ~_umask())
        parts = {}
        for path in self.checkpoints():
            parts.update(checkpoint.checkpoint_parts(path, info["config_fingerprint"]) or {})
        record = {k: v for k, v in self.record().items() if (self.path / k).is_file()}
        for rel, p in self.data_files().items():
            if rel not in record:
                rec = parts.get(rel)
                record[rel] = rec if rec is not None and rec["bytes"] == p.stat().st_size else file_record(p)
        self.write_info({**info, "complete": True, "files": dict(sorted(record.items()))})
        shutil.rmtree(self.path / self.CHECKPOINT_DIR, ignore_errors=True)
        name = info.get("replaces")
        if name and SET_ASIDE_INFIX in name and "/" not in name:
            shutil.rmtree(self.path.parent / name, ignore_errors=True)
        self.unlock()

    def discard(self, created: list[Path], backup: Path | None) -> None:
        """After a failure before the first checkpoint (nothing to resume): remove what the run wrote
        in the directory it made (the names it writes; a file someone else put there meanwhile stays,
        and a note says so) and put back the run that ``force`` set aside, as it was."""
        from .lock import LOCK_FILE
        try:
            if self.checkpoints() or not self.path.is_dir():
                return
            own = set(RUN_FILES) | {self.CHECKPOINT_DIR}
            left = []
            for p in self.path.iterdir():
                m = _TEMP.fullmatch(p.name)
                if p.is_dir() and not p.is_symlink() and p.name in own:
                    shutil.rmtree(p, ignore_errors=True)
                elif p.name in own or (m is not None and m["target"] in own):
                    p.unlink(missing_ok=True)
                elif p.name != LOCK_FILE:
                    left.append(p.name)
            self.unlock()
            if left:
                kept = f"; the run it was to replace is at {backup}" if backup is not None else ""
                _note(f"{self.path}: kept, it holds files this run did not write ({', '.join(sorted(left)[:3])}){kept}")
                return
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            self.path.rmdir()
            if backup is not None:
                os.rename(backup, self.path)
            else:
                for p in reversed(created):
                    try:
                        p.rmdir()
                    except OSError:
                        break
        finally:
            self.unlock()

    # -- check ----------------------------------------------------------------------------
    def check_new(self, force: bool = False, *, contents: bool = True) -> "RunDir":
        """May a new run be written here? (One line naming ``out`` and the way on, if not.) Without
        ``force``, a directory that does not exist yet; with it, also an empty one or an earlier run
        directory holding nothing but files the run wrote (:meth:`replaceable`; ``contents=False``:
        that is left to the caller, who checks it under the lock)."""
        out = self.path
        if str(out) == "":
            raise UserInputError("out", "", "a directory name (not empty)")
        if out.name in ("", ".", ".."):
            raise UserInputError("out", str(out), "a directory name (not '.' or '..')")
        busy = self.holder()
        if busy is not None:
            raise UserInputError("out", str(out), f"a run directory that no other process is writing; {busy} "
                                 "holds its lock (wait for it to end, or stop it)")
        if out.exists() or out.is_symlink():
            if not force:
                raise UserInputError("out", str(out), "a directory that does not exist yet "
                                     "(pass `force` to replace an earlier run)")
            why = self.replaceable() if contents else None
            if why is not None:
                raise UserInputError("out", str(out), f"with `force`, an earlier run directory or an "
                                     f"empty directory; refusing to replace this one: {why}")
        check_writable(out, "out", directory=True)
        return self

    def foreign_entries(self, info: dict | None = None) -> list[str]:
        """Everything under this run directory that the run ``info`` (its ``run.json``) did not write,
        by content (relative paths, with why): a complete run's files are those its record names with
        the same size and sha256; an interrupted run's are those, the parts its checkpoints recorded
        (same size and sha256), its checkpoints, and the parts after them that carry its fingerprint.
        Besides: ``run.json``, the lock file, and the atomic writes' temporaries of the run's own names."""
        from .lock import LOCK_FILE
        info = self.info() if info is None else info
        fingerprint = info["config_fingerprint"]
        legacy = _legacy_record(info)
        recorded = legacy or self.record(info)
        if not info.get("complete"):
            for path in self.checkpoints():
                recorded.update(checkpoint.checkpoint_parts(path, fingerprint) or {})
        tables = {f"{t}.parquet" for t in self.TABLES}
        own = set(RUN_FILES) | {self.CHECKPOINT_DIR}
        out = []
        for p in sorted(self.path.rglob("*")):
            rel = p.relative_to(self.path).as_posix()
            parts = rel.split("/")
            parent = "/".join(parts[:-1])
            if p.is_symlink():
                out.append(f"{rel} (a link)")
            elif p.is_dir():
                ok = (len(parts) == 1 and (rel in tables or rel == self.CHECKPOINT_DIR)) or \
                     (len(parts) == 2 and parts[0] in tables and _SHARD.fullmatch(parts[1]))
                if not ok:
                    out.append(f"{rel}/")
            elif rel in (self.RUN_FILE, LOCK_FILE) or (legacy is not None and rel in PAGE_FILES):
                continue                             # format 1 did not record its page and worklist
            elif rel in recorded:
                if not (p.stat().st_size == recorded[rel]["bytes"] if legacy is not None    # format 1: sizes
                        else matches_record(p, recorded[rel])):
                    out.append(f"{rel} (changed since the run wrote it)")
            elif (m := _TEMP.fullmatch(parts[-1])) is not None:
                target = m["target"]
                if not ((len(parts) == 1 and target in own) or
                        (parent == self.CHECKPOINT_DIR and _CHECKPOINT.fullmatch(target)) or
                        (len(parts) == 3 and parts[0] in tables and _PART.fullmatch(target))):
                    out.append(rel)
            elif len(parts) == 2 and parent == self.CHECKPOINT_DIR and _CHECKPOINT.fullmatch(parts[1]):
                if info.get("complete") or checkpoint.checkpoint_parts(p, fingerprint) is None:
                    out.append(f"{rel} (not a checkpoint of this run)")
            elif len(parts) == 3 and parts[0] in tables and _PART.fullmatch(parts[2]) and not info.get("complete"):
                if not _part_of_run(p, fingerprint):
                    out.append(f"{rel} (not a part of this run)")
            else:
                out.append(rel)
        return out

    def replaceable(self) -> str | None:
        """None if ``force`` may replace this directory (an empty one, or a run directory holding only
        files its run wrote, by content: :meth:`foreign_entries`), else why not."""
        path = self.path
        if path.is_symlink() or not path.is_dir():
            return "not a directory"
        if not any(path.iterdir()):
            return None
        try:
            info = self.info()
        except UserInputError:
            info = None
        if not is_run_record(info) and _legacy_record(info) is None:
            return (f"not a run directory (no run.json of format {checkpoint.RUN_FORMAT} written by `fleetwear run`;"
                    " move or delete it yourself)")
        foreign = self.foreign_entries(info)
        if foreign:
            shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            return f"it holds files the run did not write ({shown}): move them away first"
        return None

    def recover_replaced(self, force: bool = False) -> None:
        """Put right what a ``force`` killed half-way left (``.NAME.replaced-*`` beside this
        directory, no process holding it): the set-aside run goes back if this directory is gone, or
        with ``force`` if this one is the interrupted run that replaced it; it is deleted if the run
        that replaced it completed; otherwise it stays, and a note says where it is."""
        from .lock import LOCK_FILE
        parent = self.path.parent
        if self.holder() is not None or self.path.name in ("", ".", ".."):
            return                                   # a writer is at work here: nothing to put right
        for fresh in sorted(parent.glob(f".{glob_escape(self.path.name)}{NEW_INFIX}*")) if parent.is_dir() else []:
            if fresh.is_dir() and not fresh.is_symlink() and lock.holder(fresh) is None and \
                    {p.name for p in fresh.iterdir()} <= {LOCK_FILE}:
                shutil.rmtree(fresh, ignore_errors=True)     # a writer killed as it made its directory
        for backup in self.set_aside_runs():
            if lock.holder(backup) is not None:
                continue                             # a replacement in progress
            if not self.path.exists() and not self.path.is_symlink():
                os.rename(backup, self.path)
                _note(f"{self.path}: restored the run that an interrupted `force` had set aside as {backup.name}")
                continue
            try:
                info = self.info()
            except UserInputError:
                info = None
            ours = is_run_record(info) and info.get("replaces") == backup.name
            if ours and info.get("complete"):
                shutil.rmtree(backup, ignore_errors=True)    # killed just before it dropped the old run
            elif ours and force and self.holder() is None and not self.foreign_entries(info):
                shutil.rmtree(self.path)             # the interrupted replacement, replaced again:
                os.rename(backup, self.path)         # the run it was replacing is the one set aside now
                _note(f"{self.path}: the interrupted run is replaced; the run it was replacing ({backup.name}) "
                      "is set aside again until the new one completes")
            elif not ours:
                _note(f"{backup}: a run that an interrupted `force` of {self.path} set aside; it is kept "
                      f"(move it back to {self.path.name} or delete it)")

    def with_stored_overrides(self, config):
        """``config`` with the overrides the run here was started with (``run.json``'s ``overrides``)
        where ``config`` does not set them itself: ``resume`` needs no repeated ``wheels`` or
        ``horizon_km``."""
        try:
            info = self.info()
        except UserInputError:
            return config
        stored = (info or {}).get("overrides") or {}
        given = {k for k, _ in config.overrides}
        kwargs = {k.split(".", 1)[1]: v for k, v in stored.items() if k not in given and k != "run.threads"}
        return config.with_overrides(**kwargs) if kwargs else config

    def _replaced_note(self, info) -> str:
        name = (info or {}).get("replaces")
        return f"; the run it replaces is kept at {self.path.parent / name} until then" \
            if name and (self.path.parent / name).is_dir() else ""

    def check_resume(self, config, line_method: str = DEFAULT_LINE_METHOD) -> dict:
        """This directory holds an interrupted run of ``config`` (its stored overrides applied,
        :meth:`with_stored_overrides`) with a checkpoint, and no other process is writing it; returns
        its ``run.json`` (one line naming ``resume`` and the way on, if not)."""
        self.recover_replaced()
        out = self.path
        busy = self.holder()
        if busy is not None:
            raise UserInputError("resume", str(out), f"a run that no other process is writing; {busy} holds "
                                 "its lock (wait for it to end, or stop it)")
        info = self.info()
        if info is None:
            raise UserInputError("resume", str(out), "a run directory started by `fleetwear run` "
                                 "(with run.json) to continue")
        if not is_run_record(info):
            raise UserInputError("resume", str(out), f"a run.json of format {checkpoint.RUN_FORMAT} "
                                 "(this run was started by another fleetwear; run it again with `force`)")
        if info.get("complete"):
            raise UserInputError("resume", str(out), "an interrupted run; this one is complete (nothing to resume)")
        if info.get("config_fingerprint") != checkpoint.config_fingerprint(config):
            raise UserInputError("resume", str(out), "a run of the same config and overrides "
                                 f"(it was started from a different {info.get('config_name')!r} config; "
                                 "run without `resume`, with `force`, to start again)")
        if info.get("line_method") != line_method:
            raise UserInputError("resume", str(out), f"line_method {info.get('line_method')!r} as the run was started with")
        stored = int(info["shard_wheels"])
        if config.run.shard_wheels is not None and config.run.shard_wheels != stored:
            raise UserInputError("shard_wheels", config.run.shard_wheels,
                                 f"the run's own shard size {stored} on `resume` (or leave it out)")
        if not self.checkpoints():
            raise UserInputError("resume", str(out), "a run with at least one checkpoint; it was "
                                 "interrupted before its first one (start again with `force`)")
        return info

    def check_readable(self, where: str = "DIR", allow_incomplete: bool = False) -> "RunDir":
        """A complete run directory whose data files are those its ``run.json`` recorded, by size and
        sha256 (an incomplete one with ``allow_incomplete``); else one line naming ``where``."""
        self.recover_replaced()
        d = self.path
        rebuild = "run its config again into a new directory (`fleetwear run CONFIG --out DIR`)"
        if not d.is_dir():
            raise UserInputError(where, str(d), "a run directory written by `fleetwear run`")
        info = self.info()
        if info is None:
            raise UserInputError(where, str(d), f"a run directory: one with the run.json that `fleetwear run` "
                                 f"writes (this one has none, so nothing says its files are a run's); {rebuild}")
        if not is_run_record(info):
            raise UserInputError(where, str(d), f"a run.json of format {checkpoint.RUN_FORMAT}, with the sha256 of "
                                 f"every file (this one is of format {info.get('format')!r}); {rebuild}")
        if not info.get("complete"):
            if not allow_incomplete:
                raise UserInputError(where, str(d), "a complete run; this one is incomplete (interrupted): "
                                     f"finish it with `fleetwear run` and `resume`{self._replaced_note(info)}")
            return self
        record = {k: v for k, v in self.record(info).items() if k.split("/")[0] in DATA_FILES}
        if not record:
            raise UserInputError(where, str(d), f"a complete run.json with its files' record; {rebuild}")
        present = self.data_files()
        seen = _signature(d, present)
        if _VERIFIED.get(str(d.resolve())) != seen:     # hashed once per process while nothing changes
            _verify(d, record, present, "the run", "file", "a damaged run directory; run it again with `force`")
            _VERIFIED[str(d.resolve())] = seen
        return self

    def owns(self, path) -> bool:
        """Whether ``path`` is one of this run's own files (in ``run.json``'s record, or a name a run
        writes), which only this run's commands may write."""
        p = Path(path)
        try:
            rel = p.absolute().relative_to(self.path.absolute()).as_posix()
        except ValueError:
            return False
        return rel in self.record() or rel.split("/")[0] in RUN_FILES

    # -- resume ---------------------------------------------------------------------------
    def remove_uncommitted(self, shard: int, next_step: int, fingerprint: str) -> None:
        """Delete ``shard``'s parts from ``next_step`` on, and the temporaries of its parts: what an
        interrupted interval left (they are written again). Only what the run wrote, by content (a
        part carries the run's fingerprint); anything else there is one line naming it."""
        for name in self.TABLES:
            d = self.shard_dir(name, shard)
            if not d.is_dir():
                continue
            for p in sorted(d.iterdir()):
                m = _TEMP.fullmatch(p.name)
                if m is not None and _PART.fullmatch(m["target"]) and p.is_file():
                    p.unlink(missing_ok=True)
                elif _PART.fullmatch(p.name) and layout.part_first_step(p) >= next_step:
                    if not _part_of_run(p, fingerprint):
                        raise UserInputError(str(p), "a file with a part's name that this run did not write",
                                             "only the run's own parts here (move it away, then resume again)")
                    p.unlink(missing_ok=True)

    def load_checkpoint(self, shard: int, wheel_id, fingerprint: str):
        """``shard``'s committed state (None: none yet), its recorded parts checked on disk (size,
        then sha256)."""
        state = checkpoint.load_checkpoint(self.path, shard, wheel_id, fingerprint)
        if state is not None and state.parts is not None:
            now = self._relative(p for files in self.committed_parts(shard, state.next_step).values() for p in files)
            again = "resume cannot rebuild the rows before it; run again with `force`"
            legacy = {k: {"bytes": v, "sha256": None} for k, v in state.parts.items() if not isinstance(v, dict)}
            if legacy:
                raise UserInputError(str(self.checkpoint(shard)), "a checkpoint of an older fleetwear",
                                     f"a checkpoint with its parts' sha256: {again}")
            _verify(self.path, state.parts, now, f"shard {shard}", "part", again)
        return state


_VERIFIED: dict[str, tuple] = {}
"""Run directories this process has verified, with the stat signature of their files then."""


def _signature(root: Path, present: dict) -> tuple:
    """What a file's stat says of it (size, mtime, inode), for ``run.json`` and every data file: a
    change to any of them (a rewrite, a rename into place) changes the signature."""
    def stat(p):
        st = p.stat()
        return (st.st_size, st.st_mtime_ns, st.st_ino)
    return (stat(root / checkpoint.RUN_FILE),) + tuple((rel, stat(p)) for rel, p in sorted(present.items()))


def glob_escape(name: str) -> str:
    """``name`` with glob's special characters taken literally."""
    import glob
    return glob.escape(name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _make_parents(path: Path) -> list[Path]:
    """mkdir -p ``path``; returns the directories it created (outermost first)."""
    created = []
    p = path
    while not p.exists():
        created.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    return created[::-1]
