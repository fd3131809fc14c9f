"""Read a run directory (written by ``fleetwear run``).

:func:`read_run_dir` returns the :class:`~fleetwear.fleet.run.result.FleetResult` of the run, the
object :func:`fleetwear.run` returned; :func:`report_view` gives the report's :class:`RunData` of
one. Which files are required, what is recomputed and what is refused: ``docs/outputs.md``,
"Reading a run directory back".
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..fleet.run.metrics import summary_intervals
from ..fleet.run.result import FleetResult, FleetSummary
from ..fleet.run.rundir import SUMMARY_FILE, WHEELS_FILE, RunDir
from ..io.field import DEFAULT_FIELD_FILE  # Table 1 (package data), also importable from here
from ..io.parquet import full_dictionaries, read_metadata, read_table
from ..io.schema import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, daily_km_by_wheel

LIFECYCLE_FILE = "lifecycle.parquet"
EVENTS_FILE = "events.parquet"
PROFILES_FILE = "profiles.parquet"

REPORT_LIFECYCLE_COLUMNS = ("wheel_id", "step", "distance_km", "distance_since_reprofile_km",
                            "diameter_mm", "speed_kmh", "self_excited", "frequency_hz",
                            "dominant_order", "polygon_level_db", "event", "status")
"""Lifecycle columns a report reads (``order_levels_db`` is left on disk)."""


@dataclass
class RunData:
    """What a report draws from one run (:func:`report_view` of a
    :class:`~fleetwear.fleet.run.result.FleetResult`)."""

    path: Path
    metadata: dict
    config: object | None                 # FleetConfig, or None if the TOML no longer parses
    config_error: str | None
    lifecycle: pd.DataFrame
    events: pd.DataFrame
    profiles: pd.DataFrame | None
    deviation_um: np.ndarray | None
    summary: dict
    field_cases: pd.DataFrame | None
    notes: list = field(default_factory=list)
    fleet: pd.DataFrame | None = None     # the sampled fleet (wheels.parquet), None for old runs
    final_state: pd.DataFrame | None = None  # each wheel's last step (worklist.final_state)

    @property
    def label(self) -> str:
        return self.path.name or str(self.path)

    @property
    def start_date(self):
        """The run's start date, a :class:`datetime.date` (``run.start_date``, else the
        summary's ``start_date``: the day the run was started); None for a run made before
        ``start_date`` existed."""
        import datetime
        if self.config is not None and self.config.run.start_date is not None:
            return self.config.run.start_date
        text = self.summary.get("start_date")
        try:
            return datetime.date.fromisoformat(str(text)) if text else None
        except ValueError:
            return None


def config_from_metadata(metadata: dict):
    """The run's :class:`~fleetwear.fleet.FleetConfig`, overrides applied.

    From ``fleetwear.config_resolved`` (:meth:`FleetConfig.to_toml_dict`: every key and the
    preset's parameters written out, so no preset file is needed) where the run has it, with
    the stored TOML text kept as the config's text; for older runs, the stored TOML text with
    the stored CLI overrides (``fleetwear.overrides``) applied."""
    import dataclasses

    from ..fleet import config_from_dict, parse_config
    from ..fleet.config.defaults import OVERRIDE_KEYS
    text = metadata.get("fleetwear.config", "")
    name = metadata.get("fleetwear.config_name", "fleet")
    if metadata.get("fleetwear.config_resolved"):
        cfg = config_from_dict(json.loads(metadata["fleetwear.config_resolved"]), name=name,
                               source="fleetwear.config_resolved metadata")
        return dataclasses.replace(cfg, toml_text=text)
    cfg = parse_config(text, name=name, source="fleetwear.config metadata")
    ov = json.loads(metadata.get("fleetwear.overrides") or "{}")
    kwargs = {k.split(".", 1)[1]: v for k, v in ov.items() if k in OVERRIDE_KEYS}
    return cfg.with_overrides(**kwargs) if kwargs else cfg


_REQUIRED = {"lifecycle": ("a fleetwear lifecycle table",
                           LIFECYCLE_SCHEMA.remove(LIFECYCLE_SCHEMA.get_field_index("status"))),
             "events": ("a fleetwear events table", EVENTS_SCHEMA)}
"""What each table must hold (``status`` is optional: runs before it have none)."""


def _read_table(path, columns=None, kind="lifecycle"):
    what, schema = _REQUIRED[kind]
    return read_table(path, columns=columns, schema=schema, what=what).replace_schema_metadata(None)


def _read_wheels(run_dir: Path, notes: list):
    import pyarrow.parquet as pq
    path = run_dir / WHEELS_FILE
    if not path.is_file():
        notes.append(f"no {WHEELS_FILE} (a run from before it): life in years from E[operation.daily_km]")
        return None
    try:
        return pq.read_table(path).replace_schema_metadata(None)
    except Exception as exc:  # a damaged side table must not hide the run
        notes.append(f"{WHEELS_FILE} unreadable ({exc}): no sampled fleet")
        return None


def read_run_dir(run_dir, field_file=DEFAULT_FIELD_FILE, *, allow_incomplete: bool = False) -> FleetResult:
    """Read a run directory into the :class:`~fleetwear.fleet.run.result.FleetResult` that
    :func:`fleetwear.run` returned for it (see the module docstring).

    ``field_file`` is the CSV of field cases for recomputing a missing ``summary.json``
    (:func:`fleetwear.io.field.read_field_cases`); None or a missing file: no field cases.
    """
    from ..fleet.run.summary import read_summary, summarise
    from ..io.field import read_field_cases
    from ..io.schema import PROFILES_SCHEMA
    run_dir = RunDir(run_dir).check_readable("run directory", allow_incomplete=allow_incomplete).path
    lc_path = run_dir / LIFECYCLE_FILE
    notes = []
    tables = {"lifecycle": _read_table(lc_path)}        # checks every part first
    meta = read_metadata(lc_path)
    try:
        cfg, cfg_err = config_from_metadata(meta), None
    except Exception as exc:  # a report must still show the text of a config it cannot parse
        cfg, cfg_err = None, str(exc)
        notes.append(f"the stored config does not parse any more: {exc}")
    ev_path = run_dir / EVENTS_FILE
    if ev_path.exists():
        tables["events"] = _read_table(ev_path, kind="events")
    else:
        tables["events"] = full_dictionaries(EVENTS_SCHEMA.empty_table())
        notes.append(f"no {EVENTS_FILE}: no events shown")
    pr_path = run_dir / PROFILES_FILE
    if pr_path.exists():
        tables["profiles"] = read_table(pr_path, schema=PROFILES_SCHEMA.remove(
            PROFILES_SCHEMA.get_field_index("deviation_um")), what="a fleetwear profiles table"
        ).replace_schema_metadata(None)
    else:
        notes.append(f"no {PROFILES_FILE}: no typical-wheel figure")
    wheels = _read_wheels(run_dir, notes)
    if wheels is not None:
        tables["wheels"] = wheels
    sm_path = run_dir / SUMMARY_FILE
    if sm_path.is_file():
        summary = read_summary(sm_path)
    elif cfg is not None:
        field_cases = None
        if field_file is not None and Path(field_file).is_file():
            field_cases = read_field_cases(field_file)
        daily = None if wheels is None else daily_km_by_wheel(wheels)
        lc = tables["lifecycle"].drop_columns(["order_levels_db"]).to_pandas()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ev = tables["events"].to_pandas()
            summary = summarise(lc, ev, cfg, field_cases, daily_km=daily)
            summary["confidence_95"] = summary_intervals(lc, ev, cfg, daily_km=daily)
        notes.append(f"no {SUMMARY_FILE}: summary recomputed from the Parquet files")
    else:
        summary = {}
        notes.append(f"no {SUMMARY_FILE} and no parsable config: no summary")
    info = {k: summary[k] for k in ("threads", "steps", "shards", "shard_wheels", "shard_steps_run")
            if k in summary}
    return FleetResult(config=cfg, tables=tables, summary=FleetSummary(summary), run_dir=run_dir.absolute(),
                       metadata=meta, info=info, notes=notes, config_error=cfg_err)


def report_view(result: FleetResult, field_file=DEFAULT_FIELD_FILE) -> RunData:
    """What a report draws from ``result``: the report's columns of the tables as pandas,
    and the field cases of ``field_file`` (figure (a); None or a missing file: none)."""
    from ..io.field import read_field_cases
    field_cases = None
    if field_file is not None and Path(field_file).is_file():
        field_cases = read_field_cases(field_file)
    lc = result.tables["lifecycle"]
    cols = [c for c in REPORT_LIFECYCLE_COLUMNS if c in lc.column_names]
    from .worklist import DEFAULT_THRESHOLD_ORDERS, final_state
    path = Path(result.run_dir) if result.run_dir is not None else Path(result.label)
    orders = (tuple(result.config.maintenance.threshold_orders) if result.config is not None
              else DEFAULT_THRESHOLD_ORDERS)
    return RunData(path=path, metadata=result.metadata, config=result.config,
                   config_error=result.config_error, lifecycle=lc.select(cols).to_pandas(),
                   events=result.events, profiles=result.profiles, deviation_um=result.deviation_um,
                   summary=result.summary.to_dict(), field_cases=field_cases, notes=list(result.notes),
                   fleet=result.fleet, final_state=final_state(result, orders))
