"""Run state on disk: ``run.json`` (the run's own metadata) and per-shard checkpoints.

:data:`RUN_FILE` (:func:`write_run_info`, :func:`read_run_info`); :func:`save_checkpoint` and
:func:`load_checkpoint` of a :class:`ShardState`, the commit point of its parts, so a killed run
resumes to exactly the rows of an uninterrupted one. The layout: ``docs/scale-out.md``, "Output
layout"; the commit, what a checkpoint holds and the checks: ``docs/reliability.md``, "How a run
commits its work".
"""
from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import UserInputError
from ...io.atomic import atomic_write_bytes

RUN_FILE = "run.json"
"""The run's metadata: ``complete`` (false until the summary and report are written),
the config fingerprint, the shard layout, the checkpoint interval, and ``files``: the size and
sha256 of every file the run wrote (:class:`~fleetwear.fleet.run.rundir.RunDir`)."""

CHECKPOINT_DIR = "checkpoints"
RUN_FORMAT = 2
"""2: ``files`` records each file's size and sha256 (1: sizes only)."""
_CHECKPOINT_FORMAT = 4


def config_fingerprint(config) -> str:
    """sha256 of what decides a run's rows: the TOML text and the overrides, except
    ``run.threads`` and ``run.shard_wheels`` (results do not depend on them)."""
    ov = sorted((k, v) for k, v in config.overrides if k not in ("run.threads", "run.shard_wheels"))
    blob = json.dumps({"toml": config.toml_text, "overrides": ov}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def write_run_info(run_dir, info: dict) -> None:
    """Write ``run.json`` atomically."""
    atomic_write_bytes(Path(run_dir) / RUN_FILE, (json.dumps(info, indent=2) + "\n").encode())


def read_run_info(run_dir) -> dict | None:
    """``run.json`` of ``run_dir``, or None when there is none (a run from before 0.2, or
    a directory written by hand). A file that is not valid JSON is a UserInputError."""
    p = Path(run_dir) / RUN_FILE
    if not p.is_file():
        return None
    try:
        info = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserInputError(str(p), str(exc).splitlines()[0], "the run's metadata (JSON)") from None
    if not isinstance(info, dict) or "complete" not in info:
        raise UserInputError(str(p), "no 'complete' key", "the run's metadata written by `fleetwear run`")
    return info


@dataclass
class ShardState:
    """The state of one shard between steps (arrays over its wheels)."""

    next_step: int
    diameter_m: np.ndarray
    deviation_m: np.ndarray
    distance_km: np.ndarray
    since_reprofile_km: np.ndarray
    nonfinite: np.ndarray         # bool: the wheel's state went NaN/inf and is frozen
    theta_rad: np.ndarray         # contact angle in the wheel-fixed frame
    dynamics: object              # fleetwear.growth.window.WheelDynamics
    memory: object                # fleetwear.growth.march.SubstepMemory (valid while the speed stays)
    speed_kmh: np.ndarray         # the last step's speed (NaN before the first)
    cycle_diameter_m: np.ndarray  # the diameter right after the last reprofiling (or at the run's start)
    cycle_step: np.ndarray        # int64: the step at whose end that cycle began (-1: the run's start)
    parts: dict | None = None     # the committed parts, {path relative to the run: {"bytes", "sha256"}}

    ARRAYS = ("diameter_m", "deviation_m", "distance_km", "since_reprofile_km", "nonfinite", "theta_rad",
              "speed_kmh", "cycle_diameter_m", "cycle_step")


TABLES = ("lifecycle", "events", "profiles")
"""The datasets a shard writes parts of: ``<name>.parquet/shard=K/part-S.parquet``."""

def checkpoint_path(run_dir, shard: int) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / f"shard-{int(shard):05d}.npz"


def save_checkpoint(run_dir, shard: int, wheel_id, state: ShardState, fingerprint: str) -> Path:
    """Write the checkpoint of ``shard`` atomically (see the module docstring)."""
    import io
    path = checkpoint_path(run_dir, shard)
    path.parent.mkdir(exist_ok=True)
    buf = io.BytesIO()
    dyn = {f"dynamics.{f}": getattr(state.dynamics, f) for f in state.dynamics.FIELDS}
    dyn.update({f"memory.{f}": getattr(state.memory, f) for f in state.memory.FIELDS})
    parts = np.array(json.dumps(state.parts if state.parts is not None else {}, sort_keys=True))
    np.savez(buf, format=np.int64(_CHECKPOINT_FORMAT), fingerprint=np.array(fingerprint), parts=parts,
             wheel_id=np.asarray(wheel_id, dtype=np.int32), next_step=np.int64(state.next_step),
             **{k: getattr(state, k) for k in ShardState.ARRAYS}, **dyn)
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_checkpoint(run_dir, shard: int, wheel_id, fingerprint: str) -> ShardState | None:
    """The checkpoint of ``shard``, or None if it has none yet. One of another config or
    other wheels is a UserInputError (the run directory belongs to another run)."""
    path = checkpoint_path(run_dir, shard)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        # one checkpoint per shard is kept: there is no earlier one to fall back on
        raise UserInputError(str(path), f"a damaged checkpoint ({str(exc).splitlines()[0]})",
                             "a checkpoint written by fleetwear: start the run again with `force`") from None
    if int(d.get("format", -1)) != _CHECKPOINT_FORMAT or str(d["fingerprint"]) != fingerprint:
        raise UserInputError(str(path), "a checkpoint of another config",
                             "a checkpoint of this run's config (start again with `force`)")
    if not np.array_equal(d["wheel_id"], np.asarray(wheel_id, dtype=np.int32)):
        raise UserInputError(str(path), "a checkpoint of other wheels", "this shard's wheels")
    from ...growth.march import SubstepMemory
    from ...growth.window import WheelDynamics
    dyn = WheelDynamics(*(d[f"dynamics.{f}"] for f in WheelDynamics.FIELDS))
    mem = SubstepMemory(*(d[f"memory.{f}"] for f in SubstepMemory.FIELDS))
    parts = json.loads(str(d["parts"])) if "parts" in d else None     # before the record: None
    return ShardState(next_step=int(d["next_step"]), dynamics=dyn, memory=mem, parts=parts,
                      **{k: d[k] for k in ShardState.ARRAYS})


def checkpoint_parts(path, fingerprint: str) -> dict | None:
    """The record of parts ({relative path: {"bytes", "sha256"}}) in the checkpoint at ``path``,
    or None unless it is a readable checkpoint of this format and of the run ``fingerprint``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if int(z["format"]) != _CHECKPOINT_FORMAT or str(z["fingerprint"]) != fingerprint:
                return None
            parts = json.loads(str(z["parts"]))
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, json.JSONDecodeError):
        return None
    return {k: v for k, v in parts.items() if isinstance(v, dict)} if isinstance(parts, dict) else None


def committed_checkpoints(run_dir) -> list[Path]:
    """The checkpoint files of ``run_dir`` (none: nothing to resume)."""
    d = Path(run_dir) / CHECKPOINT_DIR
    return sorted(d.glob("shard-*.npz")) if d.is_dir() else []


def committed_steps(run_dir, n_shards: int | None = None) -> int:
    """Steps committed by every shard of ``run_dir``: the smallest ``next_step`` of its
    checkpoints, 0 when fewer than ``n_shards`` shards have one."""
    steps = []
    for path in committed_checkpoints(run_dir):
        try:
            with np.load(path, allow_pickle=False) as z:
                steps.append(int(z["next_step"]))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return 0
    if not steps or (n_shards is not None and len(steps) < n_shards):
        return 0
    return min(steps)
