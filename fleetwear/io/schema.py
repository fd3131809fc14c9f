"""The table schemas of a fleet run and the integer codes of their dictionary columns.

:data:`LIFECYCLE_SCHEMA`, :data:`EVENTS_SCHEMA`, :func:`profiles_schema` /
:data:`PROFILES_SCHEMA` and :data:`WHEELS_SCHEMA`; the codes :class:`EventCode`,
:class:`ReasonCode`, :class:`StatusCode`; :func:`column_descriptions` for the file metadata.
Columns, *Nulls* (which columns may be null, and why) and units: ``docs/outputs.md``.
"""
from __future__ import annotations

import json
from enum import IntEnum

import numpy as np
import pyarrow as pa

N_ORDER_LEVELS = 40
"""Length of ``order_levels_db``: orders 1 .. 40 (``order_levels_db[i]`` is order i + 1)."""

N_PROFILE_BINS = 512
"""Samples per revolution K of a profile, the model's and :data:`PROFILES_SCHEMA`'s, at
:func:`profile_angles_rad`: 5.6 mm apart on a 920 mm wheel (docs/wear.md)."""

PROFILE_GRID = "θ_k = 2π (k + ½)/K, k = 0 .. K − 1 (bin centres, wheel-fixed frame)"
"""The profile grid, in words: the one definition the docs and the metadata quote."""


def profile_angles_rad(n_bins: int = N_PROFILE_BINS) -> np.ndarray:
    """The angles of a profile's samples, :data:`PROFILE_GRID` [rad] (n_bins,)."""
    return 2.0 * np.pi * (np.arange(n_bins) + 0.5) / n_bins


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


def required_field(name, type_):
    """A non-nullable field (a column that never holds a null)."""
    return pa.field(name, type_, nullable=False)


def _null(name, type_):
    """A nullable field (see *Nulls* in the module docstring)."""
    return pa.field(name, type_, nullable=True)


LIFECYCLE_SCHEMA = pa.schema([
    required_field("wheel_id", pa.int32()),
    required_field("step", pa.int32()),
    required_field("distance_km", pa.float64()),
    required_field("distance_since_reprofile_km", pa.float64()),
    required_field("diameter_mm", pa.float64()),
    required_field("speed_kmh", pa.float64()),
    required_field("load_kn", pa.float64()),
    required_field("damping_ratio", pa.float64()),
    required_field("self_excited", pa.bool_()),
    _null("frequency_hz", pa.float64()),       # null: not self-excited
    _null("dominant_order", pa.int16()),       # null: not self-excited, or uniform
    required_field("polygon_amplitude_um", pa.float64()),
    required_field("polygon_level_db", pa.float64()),
    required_field("mean_wear_mm", pa.float64()),
    required_field("event", _DICT_TYPE),
    required_field("order_levels_db", pa.list_(pa.float32(), N_ORDER_LEVELS)),
    required_field("status", _DICT_TYPE),
    required_field("locked", pa.bool_()),
    required_field("windows", pa.int16()),
])
"""One row per wheel and step (``frequency_hz`` and ``dominant_order`` null where not
self-excited)."""

EVENTS_SCHEMA = pa.schema([
    required_field("wheel_id", pa.int32()),
    required_field("step", pa.int32()),
    required_field("distance_km", pa.float64()),
    required_field("event", _DICT_TYPE),
    required_field("diameter_before_mm", pa.float64()),
    required_field("diameter_after_mm", pa.float64()),
    required_field("polygon_level_db", pa.float64()),
    required_field("reason", _DICT_TYPE),
])
"""One row per reprofiling or replacement."""

WHEELS_SCHEMA = pa.schema([
    required_field("wheel_id", pa.int32()),
    required_field("trainset", pa.int32()),
    required_field("car", pa.int32()),
    required_field("position", pa.int32()),
    required_field("route", pa.string()),
    required_field("daily_km", pa.float64()),
    required_field("diameter_mm", pa.float64()),
    required_field("load_kn", pa.float64()),
    required_field("damping_ratio", pa.float64()),
])
"""The sampled fleet (``wheels.parquet``): one row per wheel position, as drawn at the start
of the run (``diameter_mm`` is the initial diameter, ``route`` the trainset's route name,
``load_kn`` the wheel load in kN like the lifecycle table's: ``fleet.load_n`` [N] / 1000)."""


def list_column(table: pa.Table, name: str, dtype=None):
    """A fixed-size list column (``order_levels_db``, ``deviation_um``) as a (rows, size) array."""
    import numpy as np
    col = table[name].combine_chunks()
    k = col.type.list_size
    flat = col.flatten().to_numpy(zero_copy_only=False)
    flat = flat.astype(dtype, copy=False) if dtype is not None else flat
    return flat.reshape(len(table), k) if len(table) else np.zeros((0, k), dtype=flat.dtype)


def daily_km_by_wheel(wheels: pa.Table):
    """``daily_km`` of a wheels table (:data:`WHEELS_SCHEMA`) as a pandas Series by ``wheel_id``."""
    return wheels.select(["wheel_id", "daily_km"]).to_pandas().set_index("wheel_id")["daily_km"]


def profiles_schema(n_bins: int = N_PROFILE_BINS) -> pa.Schema:
    """Schema of a profiles table with ``n_bins`` samples per revolution (K >= 3)."""
    k = int(n_bins)
    if k < 3:
        raise ValueError(f"profiles_schema: n_bins = {n_bins!r}, expected >= 3 samples per revolution")
    return pa.schema([
        required_field("wheel_id", pa.int32()),
        required_field("step", pa.int32()),
        required_field("distance_km", pa.float64()),
        required_field("diameter_mm", pa.float64()),
        required_field("deviation_um", pa.list_(pa.float32(), k)),
    ])


PROFILES_SCHEMA = profiles_schema(N_PROFILE_BINS)
"""One row per sampled wheel and step; ``deviation_um`` has K = 512 samples."""


# -- column descriptions (file metadata) ---------------------------------------------------

COLUMNS_KEY = "fleetwear.columns"
"""File metadata key of :func:`columns_metadata`: JSON ``{column: {"unit", "description"
[, "null"]}}`` (``unit`` "-" for a dimensionless column, "" for ids, flags and labels)."""

_LEVEL = "dB re 1 µm"
_SHARED = {
    "wheel_id": ("", "wheel position, 0 .. fleet.wheels - 1 (the key of wheels.parquet)"),
    "step": ("", "0-based mileage step of run.step_km; the row is the state at the end of the step"),
    "distance_km": ("km", "distance run by the wheel since the start of the run or its "
                          "installation in the run"),
}
_LIFECYCLE = {
    **_SHARED,
    "distance_since_reprofile_km": ("km", "distance since the last reprofiling or replacement"),
    "diameter_mm": ("mm", "mean diameter 2 r̄ at the end of the step, after maintenance; NaN for a "
                          "nonfinite wheel"),
    "speed_kmh": ("km/h", "train speed of the step"),
    "load_kn": ("kN", "static wheel load P0 (the config's fleet.load_n, drawn in N, / 1000)"),
    "damping_ratio": ("-", "modal damping ratio ξ of the wheel"),
    "self_excited": ("", "the step's last dynamics window vibrated (a sustained self-excited line)"),
    "frequency_hz": ("Hz", "creep-force line f1 of the step's last window"),
    "dominant_order": ("-", "largest order of the profile in 10..40 (the order the vibration wears in)"),
    "polygon_amplitude_um": ("µm", "amplitude of the profile's largest order in 10..40 (given whether "
                                   "or not self-excited); NaN for a nonfinite wheel"),
    "polygon_level_db": (_LEVEL, "level 20 lg(A/√2 / 1 µm) of polygon_amplitude_um (EN 15610); NaN for a "
                                 "nonfinite wheel"),
    "mean_wear_mm": ("mm", "mean radial wear in the step; NaN for a nonfinite wheel"),
    "event": ("", "maintenance at the end of the step: " + ", ".join(EVENT_VALUES)),
    "order_levels_db": (_LEVEL, f"{N_ORDER_LEVELS} levels of the profile's orders: element i (0-based) "
                                f"is the level of order i+1 [{_LEVEL}], i = 0..{N_ORDER_LEVELS - 1}; "
                                "-100 for an order of zero amplitude; NaN for a nonfinite wheel"),
    "status": ("", "ok, or nonfinite: the wheel's state went NaN/inf; frozen from that step on"),
    "locked": ("", "the self-excited line sat on a multiple of the rotation frequency (last window)"),
    "windows": ("-", "dynamics windows the step took"),
}
_NULL_NOT_SE = "null where self_excited is false (every row of a nonfinite wheel included)"
_NULLS = {"frequency_hz": _NULL_NOT_SE,
          "dominant_order": _NULL_NOT_SE + ", and where the wheel is uniform (no order of 10..40 stands "
                            "6 dB above the band's median level)"}
_EVENTS = {
    **_SHARED,
    "step": ("", "0-based mileage step at whose end the wheel was maintained"),
    "event": ("", "reprofile or replace"),
    "diameter_before_mm": ("mm", "mean diameter before the cut or replacement"),
    "diameter_after_mm": ("mm", "mean diameter after it"),
    "distance_km": ("km", "distance run by the wheel at the event (before a replacement resets it)"),
    "polygon_level_db": (_LEVEL, "level of the profile's largest order in 10..40 before the cut"),
    "reason": ("", "why: " + ", ".join(REASON_VALUES)),
}
_WHEELS = {
    "wheel_id": _SHARED["wheel_id"],
    "trainset": ("", "trainset id, wheel_id // wheels per trainset"),
    "car": ("", "car of the trainset, 0-based"),
    "position": ("", "wheel position within the car, 0-based"),
    "route": ("", "the trainset's route (a key of operation.routes)"),
    "daily_km": ("km/day", "distance the trainset runs per day (drawn from operation.daily_km)"),
    "diameter_mm": ("mm", "initial diameter: as drawn from fleet.initial_diameter_mm, or as measured "
                          "(a run from measured profiles)"),
    "load_kn": ("kN", "static wheel load P0 as drawn from fleet.load_n (and fleet.car_load_n) [N], "
                      "/ 1000; equal to the lifecycle table's load_kn"),
    "damping_ratio": ("-", "modal damping ratio ξ, as drawn from fleet.damping_ratio"),
}


def _profiles(k: int) -> dict:
    return {
        **_SHARED,
        "diameter_mm": ("mm", "mean diameter 2 r̄ at the end of the step"),
        "deviation_um": ("µm", f"{k} samples of r(θ) − r̄ [µm] at {PROFILE_GRID.replace('K', str(k))}, "
                               "mean removed; NaN for a nonfinite wheel"),
    }


def column_descriptions(schema: pa.Schema) -> dict[str, dict] | None:
    """``{column: {"unit", "description"[, "null"]}}`` for a fleet table's schema
    (:data:`LIFECYCLE_SCHEMA`, :data:`EVENTS_SCHEMA`, :data:`WHEELS_SCHEMA` or a
    :func:`profiles_schema`, compared without metadata); None for any other schema."""
    table = None
    for known, described in ((LIFECYCLE_SCHEMA, _LIFECYCLE), (EVENTS_SCHEMA, _EVENTS),
                             (WHEELS_SCHEMA, _WHEELS)):
        if schema.equals(known, check_metadata=False):
            table = described
    if table is None and schema.names == PROFILES_SCHEMA.names:
        k = schema.field("deviation_um").type
        if pa.types.is_fixed_size_list(k) and schema.equals(profiles_schema(k.list_size), check_metadata=False):
            table = _profiles(k.list_size)
    if table is None:
        return None
    out = {}
    for f in schema:
        unit, text = table[f.name]
        out[f.name] = {"unit": unit, "description": text}
        if f.nullable:
            out[f.name]["null"] = _NULLS[f.name]
    return out


def columns_metadata(schema: pa.Schema) -> dict[str, str]:
    """``{COLUMNS_KEY: JSON of column_descriptions(schema)}`` (UTF-8, not ASCII-escaped), or
    ``{}`` for a schema that is not a fleet table's."""
    desc = column_descriptions(schema)
    return {} if desc is None else {COLUMNS_KEY: json.dumps(desc, ensure_ascii=False)}
