"""Read a run directory (written by ``fleetwear run CONFIG --out DIR``).

Files: ``lifecycle.parquet`` (required), ``events.parquet``, ``profiles.parquet`` and
``summary.json`` (each optional here: a missing events file means no events, a missing
summary is recomputed with :func:`fleetwear.fleet.summary.summarise`). The tables are
partitioned datasets (``lifecycle.parquet/shard=K/part-S.parquet``) as ``fleetwear run``
writes them, or single Parquet files; both read the same
(:func:`fleetwear.io.parquet.read_table`). ``run.json`` says whether the run is complete;
an incomplete (interrupted) run is refused (:func:`check_run_dir`). Missing, truncated or
foreign Parquet files are a one-line :class:`~fleetwear.errors.UserInputError`.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import UserInputError
from ..io.parquet import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, read_metadata, read_table
from ..io.profiles import read_profiles

LIFECYCLE_FILE = "lifecycle.parquet"
EVENTS_FILE = "events.parquet"
PROFILES_FILE = "profiles.parquet"
SUMMARY_FILE = "summary.json"

DEFAULT_FIELD_FILE = Path(__file__).resolve().parents[2] / "data" / "field" / "dong_cao_2022_table1.csv"
"""Table 1 of Dong & Cao (2022) in a source checkout (may not exist in an installed package)."""

REPORT_LIFECYCLE_COLUMNS = ("wheel_id", "step", "distance_km", "distance_since_reprofile_km",
                            "diameter_mm", "speed_kmh", "self_excited", "frequency_hz",
                            "dominant_order", "polygon_level_db", "event", "status")
"""Lifecycle columns a report reads (``order_levels_db`` is left on disk)."""


@dataclass
class RunData:
    """What a report needs from one run directory."""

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

    @property
    def label(self) -> str:
        return self.path.name or str(self.path)


def config_from_metadata(metadata: dict):
    """The run's :class:`~fleetwear.fleet.FleetConfig`: the stored TOML text with the stored
    CLI overrides (``fleetwear.overrides``) applied."""
    from ..fleet.config import parse_config
    text = metadata.get("fleetwear.config", "")
    cfg = parse_config(text, name=metadata.get("fleetwear.config_name", "fleet"),
                       source="fleetwear.config metadata")
    ov = json.loads(metadata.get("fleetwear.overrides") or "{}")
    keys = {"fleet.wheels": "wheels", "run.horizon_km": "horizon_km", "run.seed": "seed",
            "run.threads": "threads", "run.shard_wheels": "shard_wheels"}
    kwargs = {keys[k]: v for k, v in ov.items() if k in keys}
    return cfg.with_overrides(**kwargs) if kwargs else cfg


_REQUIRED = {"lifecycle": ("a fleetwear lifecycle table",
                           LIFECYCLE_SCHEMA.remove(LIFECYCLE_SCHEMA.get_field_index("status"))),
             "events": ("a fleetwear events table", EVENTS_SCHEMA)}
"""What each table must hold (``status`` is optional: runs before it have none)."""


def _read_parquet(path, columns=None, kind="lifecycle"):
    what, schema = _REQUIRED[kind]
    return read_table(path, columns=columns, schema=schema, what=what).to_pandas()


def check_run_dir(path, where: str = "DIR", allow_incomplete: bool = False) -> Path:
    """``path`` as a Path if it is a complete run directory; else a one-line
    :class:`UserInputError`: no such directory, no ``lifecycle.parquet``, or an
    interrupted run (``run.json`` with ``"complete": false``)."""
    from ..fleet.checkpoint import read_run_info
    d = Path(path)
    if not d.is_dir() or not (d / LIFECYCLE_FILE).exists():
        raise UserInputError(where, str(d), "a run directory written by `fleetwear run` "
                                            "(a directory with lifecycle.parquet)")
    info = read_run_info(d)
    if info is not None and not info.get("complete") and not allow_incomplete:
        raise UserInputError(where, str(d), "a complete run; this one is incomplete (interrupted): "
                             "finish it with `fleetwear run CONFIG --out DIR --resume`")
    return d


def load_run(run_dir, field_file=DEFAULT_FIELD_FILE, *, allow_incomplete: bool = False) -> RunData:
    """Read a run directory (see the module docstring).

    ``field_file`` is the CSV of field cases for the report's field check and figure
    (:func:`fleetwear.io.field.read_field_cases`); None or a missing file: no field cases.
    """
    from ..fleet.summary import read_summary, summarise
    from ..io.field import read_field_cases
    run_dir = check_run_dir(run_dir, "run directory", allow_incomplete=allow_incomplete)
    lc_path = run_dir / LIFECYCLE_FILE
    notes = []
    lifecycle = _read_parquet(lc_path, REPORT_LIFECYCLE_COLUMNS)   # checks every part first
    meta = read_metadata(lc_path)
    try:
        cfg, cfg_err = config_from_metadata(meta), None
    except Exception as exc:  # a report must still show the text of a config it cannot parse
        cfg, cfg_err = None, str(exc)
        notes.append(f"the stored config does not parse any more: {exc}")
    ev_path = run_dir / EVENTS_FILE
    events = (_read_parquet(ev_path, kind="events") if ev_path.exists()
              else pd.DataFrame({"wheel_id": [], "step": [], "distance_km": [], "event": []}))
    if not ev_path.exists():
        notes.append(f"no {EVENTS_FILE}: no events shown")
    pr_path = run_dir / PROFILES_FILE
    profiles, dev = read_profiles(pr_path) if pr_path.exists() else (None, None)
    if profiles is None:
        notes.append(f"no {PROFILES_FILE}: no typical-wheel figure")
    field_cases = None
    if field_file is not None and Path(field_file).is_file():
        field_cases = read_field_cases(field_file)
    sm_path = run_dir / SUMMARY_FILE
    if sm_path.is_file():
        summary = read_summary(sm_path)
    elif cfg is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            summary = summarise(lifecycle, events, cfg, field_cases)
        notes.append(f"no {SUMMARY_FILE}: summary recomputed from the Parquet files")
    else:
        summary = {}
        notes.append(f"no {SUMMARY_FILE} and no parsable config: no summary")
    return RunData(path=run_dir, metadata=meta, config=cfg, config_error=cfg_err,
                   lifecycle=lifecycle, events=events, profiles=profiles, deviation_um=dev,
                   summary=summary, field_cases=field_cases, notes=notes)
