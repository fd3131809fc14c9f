"""Parquet outputs of the fleet simulator, through pyarrow with explicit schemas.

:class:`TableWriter` (``LifecycleWriter``) writes a table one row group per write and renames
it into place only on success; :func:`read_table` reads a file or a partitioned dataset,
:func:`read_metadata` its key-value metadata, :func:`to_table` turns columns into a checked
table. The columns, nulls, metadata keys and readers: ``docs/outputs.md``; the dataset layout:
``docs/scale-out.md``, *Output layout*.
"""
from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .atomic import replacing
from .layout import dataset_files

from .schema import COLUMNS_KEY, DICTIONARIES, StatusCode, columns_metadata

_DEFAULT_CODES = {"status": int(StatusCode.OK)}   # columns a writer may leave out, with the code they get
_DEFAULT_VALUES = {"locked": False, "windows": np.int16(1)}   # ... and with the value they get

REQUIRED_METADATA = ("fleetwear.config", "fleetwear.seed")


def _column(field: pa.Field, values, n_rows: int | None) -> pa.Array:
    """Convert one column to ``field.type``, strictly (no silent overflow, no nulls in a
    non-nullable column; in a nullable one NaN and masked entries become nulls)."""
    name, t = field.name, field.type
    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        arr = values.combine_chunks() if isinstance(values, pa.ChunkedArray) else values
        if not arr.type.equals(t):
            arr = arr.cast(t)
        if field.nullable and pa.types.is_floating(t):
            import pyarrow.compute as pc
            arr = pc.if_else(pc.is_nan(arr), pa.scalar(None, t), arr)   # NaN -> null, nulls kept
    elif pa.types.is_dictionary(t):
        dictionary = DICTIONARIES[name]
        v = np.asarray(values)
        if v.dtype.kind in "iu":
            codes = v.astype(np.int64)
            bad = (codes < 0) | (codes >= len(dictionary))
        else:
            lookup = {s: i for i, s in enumerate(dictionary)}
            flat = v.astype(str).ravel()
            codes = np.fromiter((lookup.get(s, -1) for s in flat), dtype=np.int64, count=flat.size)
            bad = codes < 0
        if bad.any():
            raise ValueError(f"column {name!r}: {v.ravel()[np.argmax(bad.ravel())]!r} is not one of "
                             f"{dictionary} (or their integer codes)")
        arr = pa.DictionaryArray.from_arrays(pa.array(codes.astype(np.int8), type=pa.int8()),
                                             pa.array(dictionary, type=pa.string()))
    elif pa.types.is_fixed_size_list(t):
        size = t.list_size
        v = np.asarray(values, dtype=np.float32)
        if v.ndim != 2 or v.shape[1] != size:
            raise ValueError(f"column {name!r}: shape {v.shape}, expected (rows, {size})")
        arr = pa.FixedSizeListArray.from_arrays(pa.array(v.ravel(), type=t.value_type), size)
    else:
        mask = np.ma.getmaskarray(values) if np.ma.isMaskedArray(values) else None
        v = np.asarray(np.ma.getdata(values))
        if v.ndim != 1:
            raise ValueError(f"column {name!r}: shape {v.shape}, expected (rows,)")
        if field.nullable and v.dtype.kind == "f":
            mask = np.isnan(v) if mask is None else mask | np.isnan(v)   # NaN is written as null
        if mask is not None:
            if mask.shape != v.shape:
                raise ValueError(f"column {name!r}: mask of shape {mask.shape}, expected {v.shape}")
            if not mask.any():
                mask = None
        if pa.types.is_integer(t) and v.dtype.kind == "f":
            given = v if mask is None else v[~mask]
            if not np.all(np.isfinite(given) & (given == np.round(given))):
                raise ValueError(f"column {name!r}: non-integer values for {t}")
            v = v.astype(np.int64) if mask is None else np.where(mask, 0, v).astype(np.int64)
        try:
            arr = pa.array(v, type=t, mask=mask)  # safe cast: overflow raises
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise ValueError(f"column {name!r}: {exc}") from None
    if arr.null_count and not field.nullable:
        raise ValueError(f"column {name!r}: {arr.null_count} nulls in a non-nullable column")
    if n_rows is not None and len(arr) != n_rows:
        raise ValueError(f"column {name!r}: {len(arr)} rows, expected {n_rows} like the first column")
    return arr


def to_table(columns: dict, schema: pa.Schema) -> pa.Table:
    """A :class:`pyarrow.Table` of ``schema`` from a dict of NumPy arrays (or pyarrow arrays).

    Every schema column must be present and no other. ``event``/``reason`` take strings
    or integer codes into :data:`~fleetwear.io.schema.EVENT_VALUES` /
    :data:`~fleetwear.io.schema.REASON_VALUES`; ``order_levels_db`` takes a (rows, 40) array.
    ``status``, ``locked`` and ``windows`` may be left out: every row is then ``"ok"``, not
    locked, one window. A nullable column (``frequency_hz``, ``dominant_order``) takes nulls
    as NaN (in a float array, even for the int16 ``dominant_order``: what pandas reads back),
    as masked entries of a :class:`numpy.ma.MaskedArray` or as nulls of a pyarrow array; a
    NaN is always written as null there. Nulls in any other column raise :class:`ValueError`.
    """
    columns = dict(columns)
    n_first = len(next(iter(columns.values()))) if columns else 0
    for name, code in _DEFAULT_CODES.items():   # optional columns: all rows "ok"
        if name in schema.names and name not in columns:
            columns[name] = np.full(n_first, code, dtype=np.int8)
    for name, value in _DEFAULT_VALUES.items():
        if name in schema.names and name not in columns:
            columns[name] = np.full(n_first, value)
    missing = [f.name for f in schema if f.name not in columns]
    extra = [k for k in columns if k not in schema.names]
    if missing or extra:
        raise ValueError(f"columns do not match the schema: missing {missing}, unexpected {extra}")
    arrays, n = [], None
    for f in schema:
        a = _column(f, columns[f.name], n)
        n = len(a)
        arrays.append(a)
    return pa.Table.from_arrays(arrays, schema=schema)


def _encode_metadata(metadata: dict) -> dict[bytes, bytes]:
    out = {}
    for k, v in metadata.items():
        if isinstance(v, bytes):
            b = v
        elif isinstance(v, str):
            b = v.encode("utf-8")
        else:
            b = json.dumps(v, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)).encode()
        out[str(k).encode("utf-8")] = b
    return out


class TableWriter:
    """Write a Parquet file of ``schema`` one row group per :meth:`write`, atomically
    (:func:`fleetwear.io.atomic.replacing`: a temporary name, renamed with the umask's
    permissions).

    Parameters
    ----------
    path : str or Path
        Final file. Its directory must exist.
    schema : pyarrow.Schema
        :data:`~fleetwear.io.schema.LIFECYCLE_SCHEMA`,
        :data:`~fleetwear.io.schema.EVENTS_SCHEMA` or another explicit schema.
    metadata : dict, optional
        File metadata; str values are stored as they are, bytes raw, anything else as
        JSON. Merged over ``config.parquet_metadata()``; ``fleetwear.version`` is always
        set. ``fleetwear.config`` and ``fleetwear.seed`` are required (from ``config`` or
        here). ``fleetwear.columns`` (:data:`~fleetwear.io.schema.COLUMNS_KEY`, the column
        descriptions) is added for a fleet table's schema
        (:func:`~fleetwear.io.schema.columns_metadata`) unless given here; pass it here
        (a dict is stored as JSON) to describe the columns of another schema.
    config : FleetConfig, optional
        Supplies ``fleetwear.config`` (the TOML text), ``fleetwear.seed`` and the rest of
        its :meth:`~fleetwear.fleet.FleetConfig.parquet_metadata`.
    compression : str, default "zstd"

    Use as a context manager::

        with TableWriter(out, LIFECYCLE_SCHEMA, config=cfg) as w:
            for step in ...:
                w.write({"wheel_id": ..., ...})

    The file appears at ``path`` only when the block ends normally; on an exception the
    temporary file is removed and the exception propagates.
    """

    def __init__(self, path, schema: pa.Schema, metadata: dict | None = None, *, config=None,
                 compression: str = "zstd"):
        from .._version import __version__
        self.path = Path(path)
        merged = dict(config.parquet_metadata()) if config is not None else {}
        merged.update(metadata or {})
        merged["fleetwear.version"] = __version__
        if COLUMNS_KEY not in merged:
            merged.update(columns_metadata(schema))   # {} for a schema that is not a fleet table's
        missing = [k for k in REQUIRED_METADATA if k not in merged]
        if missing:
            raise ValueError(f"TableWriter needs the metadata {missing} (pass config=... or "
                             "metadata={...})")
        self.schema = schema.with_metadata(_encode_metadata(merged))
        self.compression = compression
        self.row_groups = 0
        self.rows = 0
        self._writer = None
        self._stack = None
        self._closed = False

    def __enter__(self) -> "TableWriter":
        if self._writer is not None or self._closed:
            raise RuntimeError("a TableWriter can be entered only once")
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"directory {str(self.path.parent)!r} does not exist")
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(replacing(self.path))
        try:
            self._writer = pq.ParquetWriter(str(tmp), self.schema, compression=self.compression)
        except BaseException:
            self._stack.__exit__(*sys.exc_info())
            raise
        return self

    def write(self, columns) -> None:
        """Append one row group: a dict of all schema columns of equal lengths (see
        :func:`to_table`) or a :class:`pyarrow.Table` of the schema. A call with zero rows
        writes nothing."""
        if self._writer is None:
            raise RuntimeError("TableWriter.write outside its `with` block")
        table = columns if isinstance(columns, pa.Table) else to_table(columns, self.schema)
        if table.num_rows == 0:
            return
        self._writer.write_table(table, row_group_size=table.num_rows)
        self.row_groups += 1
        self.rows += table.num_rows

    def __exit__(self, exc_type, exc, tb) -> bool:
        writer, self._writer, self._closed = self._writer, None, True
        stack, self._stack = self._stack, None
        try:
            writer.close()
        except BaseException:
            stack.__exit__(*sys.exc_info())     # the temporary file goes, the error propagates
            raise
        stack.__exit__(exc_type, exc, tb)       # renamed into place only without an exception
        return False


LifecycleWriter = TableWriter
"""The former name of :class:`TableWriter` (it writes every table, not only the lifecycle)."""


def read_metadata(path) -> dict:
    """File metadata of a fleetwear Parquet file (of the first part of a dataset
    directory) as ``{str: str}`` (pyarrow's own ``ARROW:schema`` key left out), with
    ``fleetwear.seed`` as an int."""
    path = Path(path)
    if path.is_dir():
        files = dataset_files(path)
        if not files:
            raise FileNotFoundError(f"{path}: a Parquet dataset directory with no part files")
        path = files[0]
    raw = pq.read_metadata(str(path)).metadata or {}
    out = {k.decode("utf-8"): v.decode("utf-8") for k, v in raw.items() if k != b"ARROW:schema"}
    if "fleetwear.seed" in out:
        try:
            out["fleetwear.seed"] = int(out["fleetwear.seed"])
        except ValueError:
            pass
    return out


def _bad_file(path, got: str, what: str):
    from ..errors import UserInputError
    return UserInputError(str(path), got, what if " written by " in what else f"{what} written by `fleetwear run`")


def check_parquet(path, schema: pa.Schema | None = None, what: str = "a fleetwear Parquet table"):
    """Check a Parquet file or dataset directory before reading it; returns its part files.

    Raises :class:`~fleetwear.errors.UserInputError` (one line naming the file) for a
    missing path, an empty dataset, a file that is not Parquet or is truncated, a file
    without fleetwear metadata (someone else's Parquet file), or one that lacks columns of
    ``schema``.
    """
    path = Path(path)
    if not path.exists():
        raise _bad_file(path, "no such file or directory", what)
    files = dataset_files(path)
    if not files:
        raise _bad_file(path, "a directory without shard=*/part-*.parquet files", what)
    for f in files:
        try:
            meta = pq.read_metadata(str(f))
        except (pa.ArrowException, OSError) as exc:
            first = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise _bad_file(f, f"a truncated or corrupt Parquet file ({first})", what) from None
        keys = set(meta.metadata or {})
        missing_meta = [k for k in REQUIRED_METADATA if k.encode() not in keys]
        if missing_meta:
            raise _bad_file(f, f"a Parquet file without fleetwear metadata ({', '.join(missing_meta)})", what)
        if schema is not None:
            names = set(meta.schema.to_arrow_schema().names)
            lacking = [c for c in schema.names if c not in names]
            if lacking:
                raise _bad_file(f, f"a Parquet file without the columns {lacking}", what)
    return files


def read_table(path, columns=None, schema: pa.Schema | None = None,
               what: str = "a fleetwear Parquet table") -> pa.Table:
    """Read a fleetwear Parquet file or dataset directory as one table (parts in shard then
    step order, no ``shard`` column), after :func:`check_parquet`. ``columns`` not in the
    files are left out (an older file without ``status``, say)."""
    files = check_parquet(path, schema, what)
    tables = []
    for f in files:
        try:
            names = pq.read_schema(str(f)).names
            cols = None if columns is None else [c for c in columns if c in names]
            tables.append(pq.read_table(str(f), columns=cols, partitioning=None))
        except (pa.ArrowException, OSError) as exc:
            first = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise _bad_file(f, f"a truncated or corrupt Parquet file ({first})", what) from None
    table = tables[0] if len(tables) == 1 else pa.concat_tables(tables, promote_options="default")
    return full_dictionaries(table)


def full_dictionaries(table: pa.Table) -> pa.Table:
    """``table`` with each of its ``event``/``reason``/``status`` columns encoded against the
    full dictionary of :mod:`fleetwear.io.schema` (a file's dictionary holds only the values it
    met, none in a part without rows), so that tables read from disk equal those of a run
    in memory, and pandas gets the same categories whatever the rows."""
    import pyarrow.compute as pc
    for name, values in DICTIONARIES.items():
        if name not in table.column_names:
            continue
        col = table[name]
        if not pa.types.is_dictionary(col.type) or col.num_chunks == 1 and \
                col.chunk(0).dictionary.to_pylist() == list(values):
            continue
        codes = pc.index_in(col.cast(pa.string()), value_set=pa.array(values, type=pa.string()))
        arr = pa.DictionaryArray.from_arrays(codes.combine_chunks().cast(pa.int8()),
                                             pa.array(values, type=pa.string()))
        table = table.set_column(table.schema.get_field_index(name), table.schema.field(name), arr)
    return table
