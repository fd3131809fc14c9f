"""Where the parts of a partitioned fleet table lie: ``<table>.parquet/shard=K/part-SSSSSS.parquet``.

A fleet run writes each table (:mod:`fleetwear.io.parquet`) as a hive-partitioned dataset:
one directory per shard, ``shard=K`` with K **not** zero-padded, one file per interval of
``run.checkpoint_every`` steps, ``part-SSSSSS.parquet`` (S, the part's first step, padded:
it is only a file name). Unpadded, the hive column ``shard`` is an integer for every reader:
duckdb (``read_parquet('DIR/*/*.parquet', hive_partitioning = true)``) reads
``shard=00000`` as VARCHAR but ``shard=0`` as BIGINT; polars reads both as Int64, pyarrow
and pandas both as an int32 dictionary (category). Run directories from before keep their
padded ``shard=00000`` names: :func:`dataset_files` orders parts by the numbers in their
names, whichever the spelling, and :func:`shard_dir` resumes an old run in its own
directories.
"""
from __future__ import annotations

from pathlib import Path


def shard_dir(dataset_dir, shard: int) -> Path:
    """``dataset_dir/shard=K``: the directory of shard ``shard``'s parts (K not zero-padded,
    so that duckdb reads the hive column ``shard`` as an integer, not a string), or the
    zero-padded ``shard=KKKKK`` of a run directory from before, where that one exists and
    the new one does not (a resumed old run goes on writing where its parts are)."""
    d, k = Path(dataset_dir), int(shard)
    new, old = d / f"shard={k}", d / f"shard={k:05d}"
    return old if old != new and old.is_dir() and not new.is_dir() else new


def part_path(dataset_dir, shard: int, first_step: int) -> Path:
    """``dataset_dir/shard=K/part-SSSSSS.parquet``: the part of shard ``shard`` that starts at
    step ``first_step`` (:func:`shard_dir`; the step zero-padded, a file name only)."""
    return shard_dir(dataset_dir, shard) / f"part-{int(first_step):06d}.parquet"


def part_first_step(path) -> int:
    """The first step of a part file named by :func:`part_path`."""
    return int(Path(path).stem.split("-", 1)[1])


def part_shard(path) -> int:
    """The shard of a part file: the number of its ``shard=K`` directory (padded or not)."""
    return int(Path(path).parent.name.split("=", 1)[1])


def dataset_files(path) -> list[Path]:
    """The part files of a dataset directory in shard then step order, by number (``shard=10``
    after ``shard=9``; zero-padded names of older runs too), hidden files and anything not
    named ``shard=<int>/part-<int>.parquet`` left out; ``[path]`` for a single file."""
    path = Path(path)
    if not path.is_dir():
        return [path]
    found = []
    for p in path.glob("shard=*/part-*.parquet"):
        if not p.is_file() or p.name.startswith("."):
            continue
        try:
            found.append(((part_shard(p), part_first_step(p)), p))
        except ValueError:          # not a name part_path writes
            continue
    return [p for _, p in sorted(found)]
