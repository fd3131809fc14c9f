"""Shards: the fleet split into blocks of consecutive wheel ids, each run on its own.

A shard runs the whole horizon for its wheels (:func:`run_shard`) and writes its own
Parquet parts, one per interval of ``run.checkpoint_every`` steps, followed by its
checkpoint (:mod:`fleetwear.fleet.checkpoint`). Shards share nothing while they run, so
they can run one after the other in one process or as Dask tasks on many
(:mod:`fleetwear.fleet.distributed`), with the same rows (``docs/scale-out.md``).
"""
from __future__ import annotations

import contextlib
import math
import os
import signal
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserInputError

MAX_AUTO_SHARD_WHEELS = 4096
"""Largest shard :func:`shard_size` picks on its own: bounds a task's memory (profiles and
force histories, ~1 MB per wheel) while keeping the engine's batches large."""

TABLES = ("lifecycle", "events", "profiles")
"""The datasets a shard writes parts of: ``<name>.parquet/shard=K/part-S.parquet``."""

KILL_ENV = "FLEETWEAR_TEST_KILL_AFTER"
"""Fault injection for the tests: ``"SHARD:STEP"`` makes the process that runs shard SHARD
SIGKILL itself right after committing the checkpoint whose ``next_step`` is STEP (a worker
lost mid-run). Unset in real runs."""


@dataclass(frozen=True)
class ShardSpec:
    """Shard ``index``: the wheels ``first_wheel .. first_wheel + n_wheels - 1``."""

    index: int
    first_wheel: int
    n_wheels: int

    @property
    def wheel_id(self) -> np.ndarray:
        return np.arange(self.first_wheel, self.first_wheel + self.n_wheels, dtype=np.int32)


def shard_size(config, client=None) -> int:
    """Wheels per shard: ``run.shard_wheels`` (``--shard-wheels``) if set, else the fleet
    spread evenly over the cluster's workers (one shard per worker; all wheels in one shard
    without a cluster), at most :data:`MAX_AUTO_SHARD_WHEELS`."""
    if config.run.shard_wheels is not None:
        return int(config.run.shard_wheels)
    workers = 1
    if client is not None:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
    return max(1, min(MAX_AUTO_SHARD_WHEELS, math.ceil(config.fleet.wheels / workers)))


def shard_layout(n_wheels: int, shard_wheels: int) -> list[ShardSpec]:
    """Consecutive blocks of ``shard_wheels`` wheel ids (the last one possibly smaller)."""
    n, size = int(n_wheels), int(shard_wheels)
    if size < 1:
        raise UserInputError("run.shard_wheels", shard_wheels, "an integer >= 1")
    return [ShardSpec(k, lo, min(size, n - lo)) for k, lo in enumerate(range(0, n, size))]


def _remove_uncommitted(run_dir: Path, shard: int, next_step: int) -> None:
    """Delete the parts of ``shard`` from ``next_step`` on (and hidden temporaries): what an
    interrupted interval may have left; they are written again."""
    from ..io.parquet import part_first_step
    for name in TABLES:
        d = run_dir / f"{name}.parquet" / f"shard={shard:05d}"
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if p.name.startswith("."):
                p.unlink(missing_ok=True)
            elif p.name.startswith("part-") and part_first_step(p) >= next_step:
                p.unlink(missing_ok=True)


def _maybe_kill(shard: int, next_step: int) -> None:
    if os.environ.get(KILL_ENV) == f"{shard}:{next_step}":
        os.kill(os.getpid(), signal.SIGKILL)


def run_shard(config, run_dir, spec: ShardSpec, *, line_method: str, check_invariants: bool = False,
              on_step=None) -> dict:
    """Simulate shard ``spec`` over the whole horizon into ``run_dir``, continuing from its
    checkpoint if it has one; returns ``{"shard", "threads", "profile_wheels", "steps_run"}``.

    Taichi is initialised once per process (:func:`fleetwear._taichi.init`, ``run.threads``)
    when the first shard of the process builds its engine. ``on_step(1)`` is called after
    every step (a progress bar).
    """
    from ..io.parquet import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, LifecycleWriter, part_path
    from ..io.profiles import profiles_schema
    from .checkpoint import config_fingerprint, load_checkpoint, save_checkpoint
    from .simulate import ShardSimulator
    run_dir = Path(run_dir)
    fingerprint = config_fingerprint(config)
    n_steps, every = config.run.n_steps, config.run.checkpoint_every
    state = load_checkpoint(run_dir, spec.index, spec.wheel_id, fingerprint)
    start = 0 if state is None else state.next_step
    if start >= n_steps:
        return {"shard": spec.index, "threads": 0, "profile_wheels": 0, "steps_run": 0}
    sim = ShardSimulator(config, spec.wheel_id, line_method)
    if state is None:
        state = sim.initial_state()
    _remove_uncommitted(run_dir, spec.index, start)
    meta = {"fleetwear.shard": str(spec.index)}
    schemas = {"lifecycle": LIFECYCLE_SCHEMA, "events": EVENTS_SCHEMA,
               "profiles": profiles_schema(sim.n_bins)}
    extra = {"profiles": {"fleetwear.profile_wheels": sim.wheel_id[sim.kept].tolist()}}
    for lo in range(start, n_steps, every):
        paths = {name: part_path(run_dir / f"{name}.parquet", spec.index, lo) for name in TABLES}
        for p in paths.values():
            p.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.ExitStack() as stack:   # each part renamed into place on success ...
            writers = {name: stack.enter_context(LifecycleWriter(
                paths[name], schemas[name], config=config, metadata={**meta, **extra.get(name, {})}))
                for name in TABLES}
            for step in range(lo, min(lo + every, n_steps)):
                rows = sim.step(state, step, check_invariants=check_invariants)
                for name, cols in zip(TABLES, rows):
                    writers[name].write(cols)
                if on_step is not None:
                    on_step(1)
        save_checkpoint(run_dir, spec.index, spec.wheel_id, state, fingerprint)  # ... then committed
        _maybe_kill(spec.index, state.next_step)
    return {"shard": spec.index, "threads": sim.threads, "profile_wheels": int(sim.kept.size),
            "steps_run": n_steps - start}
