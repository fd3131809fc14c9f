"""What a fleet run gives back: :class:`FleetResult` and its :class:`FleetSummary`.

:func:`fleetwear.run` returns one and :func:`fleetwear.load_run` reads the same object back from a
run directory: the tables as :class:`pyarrow.Table` (:attr:`FleetResult.tables`), their pandas
views (``lifecycle``, ``events``, ``profiles``, ``fleet``), the sampled fleet, the summary and the
config. Its use: ``docs/api.md``, "A fleet run in a notebook"; the columns: ``docs/outputs.md``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from ..._record import Record
from ...io.schema import daily_km_by_wheel, list_column
from ..config import FleetConfig
from .sampling import FleetSample


class FleetSummary(Record):
    """The fleet-level summary of a run (:func:`fleetwear.fleet.run.summary.summarise`).

    Every entry of the summary (:data:`fleetwear.fleet.run.summary.SUMMARY_KEYS` and the rest, each
    described in :mod:`fleetwear.fleet.run.summary`) is an attribute (``summary.wheels``,
    ``summary.polygon_level_db["p95"]``) and an item (``summary["field_check"]``), read-only;
    :meth:`to_dict` gives a deep copy, what ``summary.json`` and ``fleetwear run``'s JSON hold.
    ``field_check_ok`` is the one derived attribute.
    """

    __slots__ = ()

    def __repr__(self) -> str:
        keys = ("config_name", "wheels", "horizon_km", "reprofilings_per_wheel_per_million_km",
                "mean_wheel_life_years", "share_self_excited")
        return "FleetSummary(" + ", ".join(f"{k}={self._data.get(k)!r}" for k in keys) + ")"

    @property
    def field_check_ok(self) -> bool:
        """Whether every field case passed (``field_check.all_ok``; False without cases)."""
        return bool((self._data.get("field_check") or {}).get("all_ok"))

    @property
    def reprofilings_per_million_km(self) -> float | None:
        """Deprecated second name of ``reprofilings_per_wheel_per_million_km``."""
        return self._renamed("reprofilings_per_million_km", "reprofilings_per_wheel_per_million_km")

    @property
    def replacements_per_million_km(self) -> float | None:
        """Deprecated second name of ``replacements_per_wheel_per_million_km``."""
        return self._renamed("replacements_per_million_km", "replacements_per_wheel_per_million_km")

    def _renamed(self, old: str, new: str):
        warnings.warn(f"FleetSummary.{old} is deprecated: use FleetSummary.{new}", DeprecationWarning,
                      stacklevel=3)
        return self._data.get(new)


def fleet_table(config: FleetConfig, sample: FleetSample) -> pa.Table:
    """The sampled fleet as a table of :data:`fleetwear.io.schema.WHEELS_SCHEMA`."""
    from ...io.schema import WHEELS_SCHEMA
    names = np.array([r.name for r in config.operation.routes], dtype=object)
    cols = {"wheel_id": sample.wheel_id, "trainset": sample.trainset, "car": sample.car,
            "position": sample.position, "route": names[sample.route], "daily_km": sample.daily_km,
            "diameter_mm": sample.diameter_mm, "load_kn": sample.load_n / 1e3,
            "damping_ratio": sample.damping_ratio}
    return pa.Table.from_arrays([pa.array(cols[f.name], type=f.type) for f in WHEELS_SCHEMA],
                                schema=WHEELS_SCHEMA)


def _pandas(table: pa.Table | None) -> pd.DataFrame | None:
    """``table`` as pandas, its nullable integer columns (``dominant_order``: null where uniform or
    not self-excited) as pandas' nullable integers of the same width (``Int16``), not floats."""
    if table is None:
        return None
    df = table.to_pandas()
    for f in table.schema:
        if f.nullable and pa.types.is_integer(f.type):
            df[f.name] = df[f.name].astype(f"{'UInt' if pa.types.is_unsigned_integer(f.type) else 'Int'}{f.type.bit_width}")
    return df


@dataclass
class FleetResult:
    """A fleet run: its tables, sampled fleet, summary and config.

    Attributes
    ----------
    config : FleetConfig or None
        The config the run was made with, CLI overrides applied (None only for a run
        directory whose stored config no longer parses: see ``config_error``).
    tables : dict of pyarrow.Table
        ``lifecycle``, ``events``, ``profiles`` (:mod:`fleetwear.io.schema`) and ``wheels``
        (the sampled fleet; absent in run directories from before ``wheels.parquet``).
    summary : FleetSummary
    run_dir : Path or None
        Where the run was written (None: an in-memory run).
    metadata : dict
        Provenance, as in the Parquet file metadata (``fleetwear.config``, ...).
    info : dict
        How it ran: ``threads``, ``steps``, ``shards``, ``shard_wheels``, ``shard_steps_run``.
    notes : list of str
        What a reader should know (a table missing from an old run directory, ...).
    config_error : str or None
        Why the stored config could not be parsed, if it could not.
    """

    config: FleetConfig | None
    tables: dict
    summary: FleetSummary
    run_dir: Path | None = None
    metadata: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    config_error: str | None = None

    @property
    def label(self) -> str:
        """A short name: the run directory's name, else the config's."""
        if self.run_dir is not None:
            return Path(self.run_dir).name or str(self.run_dir)
        return self.summary.get("config_name") or (self.config.name if self.config else "run")

    @cached_property
    def lifecycle(self) -> pd.DataFrame:
        """One row per wheel and step (``order_levels_db``: arrays of orders 1-40)."""
        return _pandas(self.tables["lifecycle"])

    @cached_property
    def events(self) -> pd.DataFrame:
        """One row per reprofiling or replacement."""
        return _pandas(self.tables["events"])

    @cached_property
    def profiles(self) -> pd.DataFrame | None:
        """The sampled wheels' scalar profile columns, one row per wheel and step (the
        deviations are :attr:`deviation_um`); None when the run kept none."""
        t = self.tables.get("profiles")
        return None if t is None else _pandas(t.drop_columns(["deviation_um"]))

    @cached_property
    def deviation_um(self) -> np.ndarray | None:
        """(rows of :attr:`profiles`, K) radius deviation r(θ_k) − r̄ [µm] on the grid
        :data:`fleetwear.io.schema.PROFILE_GRID`."""
        t = self.tables.get("profiles")
        if t is None:
            return None
        return list_column(t, "deviation_um", np.float32)

    @cached_property
    def fleet(self) -> pd.DataFrame | None:
        """The sampled wheels (``wheels.parquet``): one row per wheel position."""
        return _pandas(self.tables.get("wheels"))

    def daily_km(self) -> pd.Series | None:
        """Daily km of each wheel position, indexed by ``wheel_id`` [km/day]."""
        t = self.tables.get("wheels")
        return None if t is None else daily_km_by_wheel(t)

    def to_dict(self) -> dict:
        """The summary with where and how the run was made (what ``fleetwear run`` prints as JSON)."""
        d = self.summary.to_dict()
        if self.run_dir is not None:
            d["run_dir"] = str(self.run_dir)
        return d
