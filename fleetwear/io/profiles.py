"""``profiles.parquet``: radius deviation profiles of a sample of wheels.

The full shape r(θ) of a few wheels of a run (the lifecycle table keeps only per-order
levels), written with :class:`~fleetwear.io.parquet.TableWriter` and
:data:`~fleetwear.io.schema.PROFILES_SCHEMA`, read back with :func:`read_profiles`. Its
columns, grid and an example: ``docs/outputs.md``, ``profiles.parquet``.
"""
from __future__ import annotations

import numpy as np
import pyarrow as pa

from .schema import list_column

PROFILE_SCALAR_COLUMNS = ("wheel_id", "step", "distance_km", "diameter_mm")
"""Columns of a profiles table other than ``deviation_um``, in schema order."""


def read_profiles(path, wheel_ids=None):
    """Read a profiles Parquet file.

    Parameters
    ----------
    path : str or Path
        A file or dataset directory of :func:`profiles_schema` (any K).
    wheel_ids : sequence of int, optional
        Keep only these wheels.

    Returns
    -------
    table : pandas.DataFrame
        The scalar columns (:data:`PROFILE_SCALAR_COLUMNS`), one row per profile, in file
        order (index 0 .. rows-1).
    deviation_um : ndarray (rows, K), float32
        ``deviation_um`` of each row [µm].
    """
    from .parquet import read_table
    table = read_table(path, what="a fleetwear profiles table")
    if "deviation_um" not in table.column_names:
        from ..errors import UserInputError
        raise UserInputError(str(path), "no deviation_um column", "a fleetwear profiles table")
    if wheel_ids is not None:
        import pyarrow.compute as pc
        table = table.filter(pc.is_in(table["wheel_id"],
                                      value_set=pa.array(np.asarray(wheel_ids, dtype=np.int32))))
    dev = list_column(table, "deviation_um", np.float32)
    df = table.select(list(PROFILE_SCALAR_COLUMNS)).to_pandas()
    return df, dev
