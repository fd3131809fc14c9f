"""Shards: the fleet split into blocks of consecutive wheel ids, each run on its own.

A shard runs the whole horizon for its wheels (:func:`run_shard`) and writes its own
Parquet parts, one per interval of ``run.checkpoint_every`` steps, followed by its
checkpoint (:mod:`fleetwear.fleet.run.checkpoint`). Shards share nothing while they run, so
they can run one after the other in one process or as Dask tasks on many
(:mod:`fleetwear.fleet.run.distributed`), with the same rows (``docs/scale-out.md``).
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from ...errors import UserInputError
from . import hooks
from .rundir import RUN_FINGERPRINT_KEY, RunDir

MAX_AUTO_SHARD_WHEELS = 4096
"""Largest shard :func:`shard_size` picks on its own: bounds a task's memory (profiles and
force histories, ~1 MB per wheel) while keeping the engine's batches large."""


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
    """Wheels per shard: ``run.shard_wheels`` (``shard_wheels``) if set, else the fleet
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


def _read_committed(run_dir: RunDir, shard: int, state) -> dict[str, list]:
    """The tables of ``shard`` committed before ``state.next_step`` (a resumed shard's earlier
    rows: they were computed by the interrupted process; :meth:`RunDir.load_checkpoint` has
    checked them against the parts its checkpoint recorded)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = {name: [] for name in RunDir.TABLES}
    for name, files in run_dir.committed_parts(shard, state.next_step).items():
        for p in files:
            try:
                out[name].append(_as_written_now(name, pq.read_table(p)))
            except (OSError, pa.ArrowException) as exc:
                raise UserInputError(str(p), f"a damaged part ({str(exc).splitlines()[0][:80]})",
                                     "a part written by fleetwear: resume cannot rebuild it; run again "
                                     "with `force`") from None
    return out


def _as_written_now(name: str, table):
    """A committed lifecycle part in today's schema: a part of a run interrupted before
    ``frequency_hz`` and ``dominant_order`` became nullable (NaN, and an order where nothing
    vibrated) gets nulls where not self-excited (and where its order is 0, uniform), so a
    resumed shard's rows are one table."""
    if name != "lifecycle" or table.schema.field("frequency_hz").nullable:
        return table
    import pyarrow as pa
    import pyarrow.compute as pc

    from ...io.parquet import to_table
    from ...io.schema import LIFECYCLE_SCHEMA
    cols = {c: table[c] for c in LIFECYCLE_SCHEMA.names if c in table.column_names}
    order = table["dominant_order"].cast(pa.int16())
    cols["dominant_order"] = pc.if_else(pc.and_(table["self_excited"], pc.greater(order, 0)), order,
                                        pa.scalar(None, pa.int16()))
    return to_table(cols, LIFECYCLE_SCHEMA)          # NaN f1 -> null; missing columns defaulted


def run_shard(config, run_dir, spec: ShardSpec, *, line_method: str, check_invariants: bool = False,
              on_step=None, initial=None, numerics=None, dt_s=None) -> dict:
    """Simulate shard ``spec`` over the whole horizon; returns ``{"shard", "threads",
    "profile_wheels", "steps_run", "tables"}``, ``tables`` mapping each of :data:`TABLES`
    to the shard's rows as one :class:`pyarrow.Table` (all steps, in step order).

    With a ``run_dir`` the shard also writes its Parquet parts and checkpoints there and
    continues from its checkpoint if it has one (its earlier rows are then read from the
    committed parts); with ``run_dir=None`` it runs in memory only.

    Taichi is initialised once per process (:func:`fleetwear.taichi_runtime.init`, ``run.threads``)
    when the first shard of the process builds its engine. ``on_step(1)`` is called after
    every step (a progress bar). ``initial``: measured starting profiles by wheel id
    (:class:`fleetwear.io.measured.Measurement`); the shard takes those of its wheels.
    ``numerics`` (:class:`~fleetwear.growth.numerics.GrowthNumerics`) and ``dt_s`` replace the
    march's numerics and the engine's step (studies of the numerics, :mod:`fleetwear.fleet.run.numerics_check`).
    """
    import pyarrow as pa

    from ...io.parquet import TableWriter, to_table
    from ...io.schema import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, profiles_schema
    from ...io.schema import N_PROFILE_BINS
    from .stepper import ShardSimulator, profile_sample_ids
    hooks.maybe_kill(spec.index, "start")
    run_dir = None if run_dir is None else RunDir(run_dir)
    fingerprint = RunDir.fingerprint(config)
    n_steps, every = config.run.n_steps, config.run.checkpoint_every
    state = None if run_dir is None else run_dir.load_checkpoint(spec.index, spec.wheel_id, fingerprint)
    start = 0 if state is None else state.next_step
    kept = {name: [] for name in RunDir.TABLES} if start == 0 else _read_committed(run_dir, spec.index, state)
    schemas = {"lifecycle": LIFECYCLE_SCHEMA, "events": EVENTS_SCHEMA, "profiles": profiles_schema(N_PROFILE_BINS)}

    def result(threads):
        tables = {name: pa.concat_tables([t.replace_schema_metadata(None) for t in kept[name]])
                  if kept[name] else schemas[name].empty_table() for name in RunDir.TABLES}
        n_profiles = int(np.isin(spec.wheel_id, profile_sample_ids(config.fleet.wheels)).sum())
        return {"shard": spec.index, "threads": threads, "profile_wheels": n_profiles,
                "steps_run": n_steps - start, "tables": tables}

    if start >= n_steps:
        return result(0)
    mine = {w: m for w, m in (initial or {}).items() if spec.first_wheel <= w < spec.first_wheel + spec.n_wheels}
    sim = ShardSimulator(config, spec.wheel_id, line_method, initial=mine, numerics=numerics, dt_s=dt_s)
    if state is None:
        state = sim.initial_state()
    if run_dir is not None:
        run_dir.remove_uncommitted(spec.index, start, fingerprint)
    meta = {"fleetwear.shard": str(spec.index), RUN_FINGERPRINT_KEY: fingerprint}
    extra = {"profiles": {"fleetwear.profile_wheels": sim.wheel_id[sim.kept].tolist()}}
    for lo in range(start, n_steps, every):
        with contextlib.ExitStack() as stack:   # each part renamed into place on success ...
            writers = {}
            if run_dir is not None:
                for name in RunDir.TABLES:
                    path = run_dir.part(name, spec.index, lo)
                    path.parent.mkdir(parents=True, exist_ok=True)
                    writers[name] = stack.enter_context(TableWriter(
                        path, schemas[name], config=config, metadata={**meta, **extra.get(name, {})}))
            for step in range(lo, min(lo + every, n_steps)):
                rows = sim.step(state, step, check_invariants=check_invariants)
                for name, cols in rows.by_table().items():
                    table = to_table(cols, schemas[name])
                    kept[name].append(table)
                    if name in writers:
                        writers[name].write(table)
                if on_step is not None:
                    on_step(1)
        if run_dir is not None:
            run_dir.save_checkpoint(spec.index, spec.wheel_id, state, fingerprint)  # ... then committed
            hooks.maybe_kill(spec.index, state.next_step)
    return result(sim.threads)
