"""The table schemas of a fleet run and the integer codes of their dictionary columns.

One place for what a run writes (:mod:`fleetwear.io.parquet` writes and reads it):

* :data:`LIFECYCLE_SCHEMA` – one row per wheel and mileage step;
* :data:`EVENTS_SCHEMA` – one row per maintenance event;
* :func:`profiles_schema` / :data:`PROFILES_SCHEMA` – the radius deviation of a sample of
  wheels, every step (:mod:`fleetwear.io.profiles`);
* :data:`WHEELS_SCHEMA` – the sampled fleet, one row per wheel position
  (``wheels.parquet``: what the Monte Carlo drew, so that nothing draws it again).

The codes of the ``event``, ``reason`` and ``status`` columns are :class:`EventCode`,
:class:`ReasonCode` and :class:`StatusCode`; their names, lower-cased, are the strings
stored in the Parquet dictionaries (``EVENT_VALUES`` etc. are derived from them, so the
two cannot drift apart).
"""
from __future__ import annotations

from enum import IntEnum

import pyarrow as pa

N_ORDER_LEVELS = 40
"""Length of ``order_levels_db``: orders 1 .. 40 (``order_levels_db[i]`` is order i + 1)."""

N_PROFILE_BINS = 512
"""Samples per revolution K of :data:`PROFILES_SCHEMA` (angles 2π k / K, k = 0 .. K-1)."""


class EventCode(IntEnum):
    """``event`` column: what maintenance did to a wheel at the end of a step."""

    NONE = 0
    REPROFILE = 1
    REPLACE = 2


class ReasonCode(IntEnum):
    """``reason`` column of the events table: why a wheel was maintained."""

    INTERVAL = 0
    THRESHOLD = 1
    SCRAP = 2


class StatusCode(IntEnum):
    """``status`` column: ``NONFINITE`` marks a wheel whose state went NaN or infinite; it is
    frozen from that step on and left out of the summary's statistics."""

    OK = 0
    NONFINITE = 1


def _values(codes) -> tuple[str, ...]:
    return tuple(c.name.lower() for c in sorted(codes))


EVENT_VALUES = _values(EventCode)
"""Dictionary of the ``event`` column; integer codes (:class:`EventCode`) index this tuple."""

REASON_VALUES = _values(ReasonCode)
"""Dictionary of the ``reason`` column (:class:`ReasonCode`)."""

STATUS_VALUES = _values(StatusCode)
"""Dictionary of the ``status`` column (:class:`StatusCode`)."""

DICTIONARIES = {"event": EVENT_VALUES, "reason": REASON_VALUES, "status": STATUS_VALUES}
"""The dictionary of each dictionary-encoded column."""

_DICT_TYPE = pa.dictionary(pa.int8(), pa.string())


def _f(name, type_):
    return pa.field(name, type_, nullable=False)


LIFECYCLE_SCHEMA = pa.schema([
    _f("wheel_id", pa.int32()),
    _f("step", pa.int32()),
    _f("distance_km", pa.float64()),
    _f("distance_since_reprofile_km", pa.float64()),
    _f("diameter_mm", pa.float64()),
    _f("speed_kmh", pa.float64()),
    _f("load_kn", pa.float64()),
    _f("damping_ratio", pa.float64()),
    _f("self_excited", pa.bool_()),
    _f("frequency_hz", pa.float64()),
    _f("dominant_order", pa.int16()),
    _f("polygon_amplitude_um", pa.float64()),
    _f("polygon_level_db", pa.float64()),
    _f("mean_wear_mm", pa.float64()),
    _f("event", _DICT_TYPE),
    _f("order_levels_db", pa.list_(pa.float32(), N_ORDER_LEVELS)),
    _f("status", _DICT_TYPE),
    _f("locked", pa.bool_()),
    _f("windows", pa.int16()),
])
"""One row per wheel and step."""

EVENTS_SCHEMA = pa.schema([
    _f("wheel_id", pa.int32()),
    _f("step", pa.int32()),
    _f("distance_km", pa.float64()),
    _f("event", _DICT_TYPE),
    _f("diameter_before_mm", pa.float64()),
    _f("diameter_after_mm", pa.float64()),
    _f("polygon_level_db", pa.float64()),
    _f("reason", _DICT_TYPE),
])
"""One row per reprofiling or replacement."""

WHEELS_SCHEMA = pa.schema([
    _f("wheel_id", pa.int32()),
    _f("trainset", pa.int32()),
    _f("car", pa.int32()),
    _f("position", pa.int32()),
    _f("route", pa.string()),
    _f("daily_km", pa.float64()),
    _f("diameter_mm", pa.float64()),
    _f("load_kn", pa.float64()),
    _f("damping_ratio", pa.float64()),
])
"""The sampled fleet (``wheels.parquet``): one row per wheel position, as drawn at the start
of the run (``diameter_mm`` is the initial diameter, ``route`` the trainset's route name)."""


def profiles_schema(n_bins: int = N_PROFILE_BINS) -> pa.Schema:
    """Schema of a profiles table with ``n_bins`` samples per revolution (K >= 3)."""
    k = int(n_bins)
    if k < 3:
        raise ValueError(f"profiles_schema: n_bins = {n_bins!r}, expected >= 3 samples per revolution")
    return pa.schema([
        _f("wheel_id", pa.int32()),
        _f("step", pa.int32()),
        _f("distance_km", pa.float64()),
        _f("diameter_mm", pa.float64()),
        _f("deviation_um", pa.list_(pa.float32(), k)),
    ])


PROFILES_SCHEMA = profiles_schema(N_PROFILE_BINS)
"""One row per sampled wheel and step; ``deviation_um`` has K = 512 samples."""
