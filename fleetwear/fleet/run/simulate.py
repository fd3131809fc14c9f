"""The fleet lifecycle simulation: every wheel of a fleet, mileage step by mileage step.

:func:`run_fleet` draws the fleet, marches its shards step by step (:func:`simulate_tables`)
and returns a :class:`~fleetwear.fleet.run.result.FleetResult`; with an ``out_dir`` it writes a
resumable run directory. What a step does and a lifecycle row holds: ``docs/outputs.md``;
the maintenance rules: ``docs/config.md`` ``[maintenance]``; keyed draws and shards:
``docs/scale-out.md``; commit, resume and non-finite wheels: ``docs/reliability.md``.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..._version import __version__
from ...engine.line import DEFAULT_LINE_METHOD, check_line_method
from ...errors import UserInputError
from ...io.field import read_field_cases
from ...io.parquet import full_dictionaries
from ...io.schema import daily_km_by_wheel
from . import audit
from . import shards
from ..config import FleetConfig
from .rundir import SUMMARY_FILE, WHEELS_FILE, RunDir, with_stored_layout
from .result import FleetResult, FleetSummary, fleet_table
from .sampling import sample_fleet
from .tables import build_tables
from .metrics import summary_intervals
from .summary import summarise, summary_bytes

#: force history sampling of the fleet windows, in steps (dt 1.25e-5 s → 5 kHz, 8.6 samples per
#: period of the ~580 Hz line, Nyquist 2.5 kHz; a quarter of the memory and FFT work of every 4 steps)
LINE_RECORD_EVERY = 16


def simulate_tables(config: FleetConfig, run_dir=None, progress: bool = True,
                    check_invariants: bool = False, line_method: str = DEFAULT_LINE_METHOD,
                    client=None, initial=None, after_tables=None) -> tuple[dict, dict]:
    """Simulate ``config``; returns ``(tables, info)``. ``after_tables()`` is called once the
    trajectory tables are built, before the shards.

    ``tables`` maps ``lifecycle``, ``events`` and ``profiles`` to :class:`pyarrow.Table`
    (rows in shard then step order). The fleet is split into shards
    (:func:`fleetwear.fleet.run.shards.shard_layout`, ``run.shard_wheels`` wheels each); every
    shard runs the whole horizon on its own. With a ``run_dir`` (an existing directory) the
    shards also write their Parquet parts and checkpoints there, continuing from a
    checkpoint where it has one (``resume``). With a Dask ``client`` the shards run as
    tasks on its workers (:func:`fleetwear.fleet.run.distributed.run_shards`), else one after the
    other here. ``info``: ``{"threads", "steps", "profile_wheels", "shards", "shard_wheels",
    "shard_steps_run"}`` (the last: the steps each shard ran in this process or task, fewer
    after a resume or a retry).
    """
    check_line_method(line_method)
    layout = shards.shard_layout(config.fleet.wheels, shards.shard_size(config))
    built = build_tables(config, client, progress)      # once, before any shard reads them
    if after_tables is not None:
        after_tables()
    if client is not None:
        from .distributed import run_shards
        results = run_shards(client, config, run_dir, layout, line_method=line_method,
                             check_invariants=check_invariants, progress=progress, initial=initial)
    else:
        results = []
        bar = _progress(config, progress, total=config.run.n_steps * len(layout))
        for spec in layout:
            results.append(shards.run_shard(config, run_dir, spec, line_method=line_method,
                                        check_invariants=check_invariants, on_step=bar.update,
                                        initial=initial))
        bar.close()
    out = {name: full_dictionaries(pa.concat_tables([r["tables"][name] for r in results]))
           for name in RunDir.TABLES}
    info = {"threads": max(r["threads"] for r in results), "steps": config.run.n_steps,
            "profile_wheels": int(sum(r["profile_wheels"] for r in results)),
            "shards": len(layout), "shard_wheels": layout[0].n_wheels,
            "shard_steps_run": [int(r["steps_run"]) for r in results], "tables": built}
    return out, info


def simulate_into(config: FleetConfig, run_dir, progress: bool = True,
                  check_invariants: bool = False, line_method: str = DEFAULT_LINE_METHOD,
                  client=None) -> dict:
    """:func:`simulate_tables` into the existing ``run_dir``; returns its ``info``."""
    return simulate_tables(config, Path(run_dir), progress, check_invariants, line_method, client)[1]


def _progress(config, progress: bool, total: int):
    from tqdm import tqdm
    disable = not progress or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    return tqdm(total=total, unit="step", disable=disable, dynamic_ncols=True,
                desc=f"{config.name}: {config.fleet.wheels} wheels")


def default_field_cases(field_file=None):
    """The field cases of ``field_file`` (default: Dong & Cao 2022, Table 1, shipped with
    the package); None when the file does not exist."""
    from ...io.field import DEFAULT_FIELD_FILE
    path = Path(DEFAULT_FIELD_FILE if field_file is None else field_file)
    return read_field_cases(path) if path.is_file() else None


def summarise_tables(config: FleetConfig, tables: dict, daily_km=None, field_cases=None,
                     wall_time_s=None) -> dict:
    """:func:`~fleetwear.fleet.run.summary.summarise` of a run's tables (pyarrow)."""
    from .summary import LIFECYCLE_COLUMNS
    lc = tables["lifecycle"].select([*LIFECYCLE_COLUMNS, "status"]).to_pandas()
    ev = tables["events"].to_pandas()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        summary = summarise(lc, ev, config, field_cases, wall_time_s=wall_time_s, daily_km=daily_km)
        summary["confidence_95"] = summary_intervals(lc, ev, config, daily_km=daily_km)
    return summary


def summarise_run(config: FleetConfig, run_dir, wall_time_s=None, field_file=None) -> dict:
    """The summary of the run directory ``run_dir`` (its tables read; no writing)."""
    from ...io.parquet import read_table
    run_dir = Path(run_dir)
    tables = {name: read_table(run_dir / f"{name}.parquet") for name in ("lifecycle", "events")}
    daily = None
    if (run_dir / WHEELS_FILE).is_file():
        import pyarrow.parquet as pq
        daily = daily_km_by_wheel(pq.read_table(run_dir / WHEELS_FILE))
    return summarise_tables(config, tables, daily, default_field_cases(field_file), wall_time_s)


MEASURED_DIAMETER_TOLERANCE_MM = 2.0
"""How far a measured diameter may lie outside the fleet's scrap-new range [mm]: a wheel
gauge's reading and a fresh reprofiling's few tenths of a mm, not a wheel of another fleet."""


def start_date(config: FleetConfig) -> str:
    """ISO date of the run's first km: ``run.start_date``, else today (UTC)."""
    import datetime
    d = config.run.start_date or datetime.datetime.now(datetime.timezone.utc).date()
    return d.isoformat()


def _checked_initial(config: FleetConfig, initial) -> dict:
    """Measured starting profiles by wheel id, checked by :func:`check_measured`; the trajectory
    tables cannot start from them (a wheel follows its node's own trajectory, not its profile)."""
    initial = dict(initial or {})
    if initial and config.physics.growth_model == "trajectory-tables":
        raise UserInputError("initial_profiles", f"{len(initial)} measured wheels",
                             "a config whose physics.growth_model is \"closed-loop\": the trajectory tables "
                             "follow their nodes' own trajectories, not a measured profile")
    check_measured(config, list(initial), [initial[w].diameter_mm for w in initial], "initial_profiles")
    return initial


def check_measured(config: FleetConfig, wheel_ids, diameters_mm, where: str) -> None:
    """Measured wheels fit the fleet: every id a wheel of it (0 .. wheels − 1), every diameter
    within its scrap-new range (± :data:`MEASURED_DIAMETER_TOLERANCE_MM`). Cheap: run before
    any profile is fitted."""
    bad = [w for w in wheel_ids if not 0 <= int(w) < config.fleet.wheels]
    if bad:
        raise UserInputError(where, f"wheel_id {int(bad[0])}", f"wheel ids of the fleet, 0..{config.fleet.wheels - 1}")
    scrap, new = config.fleet.scrap_diameter_mm, config.fleet.new_diameter_mm
    for w, d in zip(wheel_ids, diameters_mm):
        if not scrap - MEASURED_DIAMETER_TOLERANCE_MM <= float(d) <= new + MEASURED_DIAMETER_TOLERANCE_MM:
            raise UserInputError(f"{where}, wheel {int(w)}, diameter_mm", float(d),
                                 f"a diameter of this fleet, {scrap:g}-{new:g} mm (scrap-new, ± "
                                 f"{MEASURED_DIAMETER_TOLERANCE_MM:g} mm)")


def _with_measured_diameters(wheels: pa.Table, initial: dict) -> pa.Table:
    """The fleet table with each measured wheel's diameter the measured one (the others as drawn)."""
    if not initial:
        return wheels
    d = wheels.column("diameter_mm").to_numpy().copy()
    ids = wheels.column("wheel_id").to_numpy()
    for w, m in initial.items():
        d[ids == int(w)] = float(m.diameter_mm)
    i = wheels.schema.get_field_index("diameter_mm")
    return wheels.set_column(i, wheels.schema.field(i), pa.array(d, type=wheels.schema.field(i).type))


def _fingerprint(initial: dict) -> str | None:
    """sha256 of measured starting profiles (None without)."""
    if not initial:
        return None
    import hashlib
    h = hashlib.sha256()
    for w in sorted(initial):
        m = initial[w]
        h.update(f"{w}:{m.diameter_mm!r}:".encode())
        h.update(np.asarray(m.deviation_um, dtype=float).tobytes())
    return h.hexdigest()


def _wheels_bytes(table: pa.Table, config: FleetConfig) -> bytes:
    """The sampled fleet as the Parquet file ``wheels.parquet`` (:data:`WHEELS_FILE`)."""
    import pyarrow.parquet as pq

    from ...io.schema import columns_metadata
    meta = {**config.parquet_metadata(), "fleetwear.version": __version__, **columns_metadata(table.schema)}
    t = table.replace_schema_metadata({k.encode(): str(v).encode() for k, v in meta.items()})
    sink = pa.BufferOutputStream()
    pq.write_table(t, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def run_fleet(config: FleetConfig, out_dir=None, progress: bool = True, *, force: bool = False,
              resume: bool = False, client=None, field_file=None,
              check_invariants: bool = False, line_method: str = DEFAULT_LINE_METHOD,
              before_complete=None, initial_profiles=None, audit_wheels: int | None = None) -> FleetResult:
    """Simulate a fleet's wheel lifecycle; returns a :class:`FleetResult`.

    Parameters
    ----------
    config : FleetConfig
        The checked config, CLI overrides applied (:meth:`FleetConfig.with_overrides`).
    out_dir : str or Path, optional
        A run directory to write (its parents are created): the Parquet parts and
        checkpoints as the run goes, then ``wheels.parquet`` and ``summary.json``. It must
        not exist, unless ``force`` (an earlier run directory, complete or not, or an empty
        directory there is replaced; it is set aside until the new run completes, and put
        back if the new run fails before its first checkpoint) or ``resume``. None: the run
        stays in memory.
    progress : bool
        A tqdm bar on stderr (only when stderr is a terminal).
    resume : bool
        Continue the interrupted run in ``out_dir`` from its checkpoints
        (:mod:`fleetwear.fleet.run.checkpoint`); the config must be the one it was started
        with (``run.threads`` may differ) and the shard layout stays the stored one.
    client : dask.distributed.Client, optional
        Run the shards as tasks on this cluster (:mod:`fleetwear.fleet.run.distributed`).
    field_file : path, optional
        Field cases for the field check (default: Dong & Cao 2022, Table 1).
    check_invariants : bool
        Assert every step that the diameter and r(θ) did not grow (costs two copies of the
        profiles per step).
    line_method : {"refined", "spectral"}
        How f1 (``frequency_hz``) is measured, see :data:`fleetwear.engine.line.LINE_METHODS`.
    initial_profiles : dict, optional
        Measured starting profiles by wheel id (:class:`fleetwear.io.measured.Measurement`,
        ``initial_profiles``): those wheels start from their measured diameter and profile
        instead of a drawn one. ``run.json`` keeps their fingerprint; ``resume`` needs the same.
    before_complete : callable, optional
        ``before_complete(result)`` runs after the summary is written and before the run
        directory is marked complete (:func:`fleetwear.run` writes ``report.html`` there).
    audit_wheels : int, optional
        Re-run this many sampled wheels with the closed loop on the same inputs and put their
        agreement in the summary (``audit``; :func:`fleetwear.fleet.run.audit.audit`); None:
        ``run.audit_wheels``, else on for large runs (:func:`~fleetwear.fleet.run.audit.audit_size`).

    The directory is marked incomplete (``run.json``: ``"complete": false``) until the
    end; ``fleetwear report`` refuses it until then. A run that fails before its first
    checkpoint removes what it wrote; after it, the directory stays, resumable with
    ``resume``.

    Raises
    ------
    UserInputError
        ``out_dir`` exists (without ``force``), ``force`` would replace something that
        is not a run directory, or ``resume`` finds no resumable run of this config.
        Nothing is written then.
    """
    t0 = time.perf_counter()
    check_line_method(line_method)
    initial = _checked_initial(config, initial_profiles)
    field_cases = default_field_cases(field_file)
    if out_dir is None:
        if resume or force:
            raise UserInputError("resume/force", True, "an out_dir to resume or replace")
        out, info, created, backup, run_dir = None, None, [], None, None
        if client is not None:
            config = with_stored_layout(config, {"shard_wheels": shards.shard_size(config, client)})
    else:                       # the run directory, once: created or checked, locked, run.json written
        run_dir = RunDir(out_dir)
        if resume:
            config = run_dir.with_stored_overrides(config)
            initial = _checked_initial(config, initial_profiles)
        opening = dict(resume=resume, force=force, line_method=line_method, shard_wheels=shards.shard_size(config, client),
                       initial_fingerprint=_fingerprint(initial), start_date=start_date(config), version=__version__)
        config, info, created, backup = run_dir.begin(config, **opening)
        out = run_dir.path
    pending = []
    n_audit = audit.audit_size(config, audit_wheels)

    def start_audit():                  # its closed loop runs beside the march (another process or task),
        if n_audit:                     # once the tables its wheels start from are built
            pending.append(audit.start(config, n_audit, client))
    try:
        wheels = _with_measured_diameters(fleet_table(config, sample_fleet(config)), initial)
        tables, sim_info = simulate_tables(config, out, progress=progress, client=client,
                                           check_invariants=check_invariants, line_method=line_method,
                                           initial=initial, after_tables=start_audit)
        tables["wheels"] = wheels
        daily = daily_km_by_wheel(wheels)
        summary = summarise_tables(config, tables, daily, field_cases, time.perf_counter() - t0)
        if pending:
            summary["audit"] = audit.audit_tables(config, tables, n_audit, pending[0].result())
            summary["audit"]["computed"] = pending[0].where
        summary.update(start_date=(info or {}).get("start_date") or start_date(config),
                       threads=sim_info["threads"], steps=sim_info["steps"], line_method=line_method,
                       shards=sim_info["shards"], shard_wheels=sim_info["shard_wheels"],
                       shard_steps_run=sim_info["shard_steps_run"])
        result = FleetResult(config=config, tables=tables, summary=FleetSummary(summary),
                             run_dir=None if out is None else out.absolute(),
                             metadata={**config.parquet_metadata(), "fleetwear.version": __version__},
                             info=sim_info)
        if out is not None:
            run_dir.write_file(WHEELS_FILE, _wheels_bytes(wheels, config))
            run_dir.write_file(SUMMARY_FILE, summary_bytes(summary))
            if before_complete is not None:
                before_complete(result)
            run_dir.mark_complete(info)
    except BaseException:
        for p in pending:
            p.close()
        if out is not None and not resume:
            run_dir.discard(created, backup)
        raise
    finally:
        if run_dir is not None:
            run_dir.unlock()
    return result
