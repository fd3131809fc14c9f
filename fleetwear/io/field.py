"""Field cases: observed polygon orders of wheels in service.

:func:`read_field_cases` reads a field CSV with the columns of :data:`FIELD_COLUMNS`;
:data:`DEFAULT_FIELD_FILE` is Table 1 of Dong & Cao (2022), Machines 10, 608, shipped with the
package. The columns, their units and checks: ``docs/measurements.md``, "Field cases".
"""
import csv
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..data import field_table1_path
from ..errors import UserInputError
from ..physics.wheel import DIAMETER_RANGE_MM

FIELD_COLUMNS = ("case", "train", "speed_kmh", "diameter_mm", "order_low", "order_high",
                 "frequency_hz", "source")
"""Required columns of a field file, in their documented order."""

DEFAULT_FIELD_FILE = field_table1_path()
"""Table 1 of Dong & Cao (2022), shipped as package data (:mod:`fleetwear.data`)."""

def _number(where, raw, expected, allow_empty=False):
    """Parse a cell as a finite float; empty gives NaN when ``allow_empty``."""
    if raw == "":
        if allow_empty:
            return math.nan
        raise UserInputError(where, raw, expected)
    try:
        v = float(raw)
    except ValueError:
        raise UserInputError(where, raw, expected) from None
    if allow_empty and math.isnan(v):
        return v
    if not math.isfinite(v):
        raise UserInputError(where, raw, expected)
    return v


def _order(where, raw):
    expected = "a positive integer polygon order"
    v = _number(where, raw, expected)
    if not (v >= 1 and v == int(v)):
        raise UserInputError(where, raw, expected)
    return int(v)


def read_field_cases(path):
    """Read and check a CSV of field cases.

    Parameters
    ----------
    path : str or Path
        CSV file with the columns of :data:`FIELD_COLUMNS` (see the module docstring).

    Returns
    -------
    pandas.DataFrame
        One row per case, in file order, with ``speed_kmh``, ``diameter_mm`` and
        ``frequency_hz`` as float (``frequency_hz`` NaN where empty), ``order_low`` and
        ``order_high`` as int, the text columns stripped, and any extra columns as text.

    Raises
    ------
    UserInputError
        For a missing or unreadable file, missing columns, no data rows, or a bad cell.
        ``where`` names the file, the 1-based data row with its case, and the column,
        e.g. ``"field.csv row 2 (crh3-875), column diameter_mm"``. Data rows are
        numbered from 1 below the header; blank lines are skipped and not counted.
    """
    path = Path(path)
    name = path.name or str(path)
    if not path.is_file():
        raise UserInputError(f"field file {str(path)!r}", str(path), "an existing CSV file")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            table = [row for row in csv.reader(fh) if any(cell.strip() for cell in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UserInputError(name, str(exc).strip().splitlines()[0] if str(exc) else "?",
                             "a readable UTF-8 CSV file") from None
    if not table:
        raise UserInputError(name, "an empty file",
                             "a CSV header: " + ",".join(FIELD_COLUMNS))
    header = [c.strip() for c in table[0]]
    missing = [c for c in FIELD_COLUMNS if c not in header]
    if missing:
        raise UserInputError(f"{name} header", ",".join(header),
                             "the columns " + ",".join(FIELD_COLUMNS)
                             + " (missing: " + ",".join(missing) + ")")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise UserInputError(f"{name} header", ",".join(header),
                             "each column once (repeated: " + ",".join(dup) + ")")
    if len(table) == 1:
        raise UserInputError(name, "no data rows", "at least one case below the header")
    records = []
    for i, row in enumerate(table[1:], start=1):
        if len(row) != len(header):
            case = row[header.index("case")].strip() if len(row) > header.index("case") else ""
            raise UserInputError(f"{name} row {i} ({case or 'no case name'})",
                                 f"{len(row)} fields",
                                 f"{len(header)} fields, one per header column")
        records.append({c: cell.strip() for c, cell in zip(header, row)})

    rows, seen = [], {}
    for i, rec in enumerate(records, start=1):
        case = rec["case"]

        def where(col, i=i, case=case):
            return f"{name} row {i} ({case or 'no case name'}), column {col}"

        if not case:
            raise UserInputError(where("case"), case, "a case name")
        if case in seen:
            raise UserInputError(where("case"), case,
                                 f"a unique case name (already used in row {seen[case]})")
        seen[case] = i
        out = dict(rec)
        speed = _number(where("speed_kmh"), rec["speed_kmh"], "a train speed > 0 [km/h]")
        if not speed > 0:
            raise UserInputError(where("speed_kmh"), rec["speed_kmh"], "a train speed > 0 [km/h]")
        lo_d, hi_d = DIAMETER_RANGE_MM
        exp_d = f"a wheel diameter in {lo_d:g}-{hi_d:g} mm"
        diameter = _number(where("diameter_mm"), rec["diameter_mm"], exp_d)
        if not lo_d <= diameter <= hi_d:
            raise UserInputError(where("diameter_mm"), rec["diameter_mm"], exp_d)
        n_lo = _order(where("order_low"), rec["order_low"])
        n_hi = _order(where("order_high"), rec["order_high"])
        if n_lo > n_hi:
            raise UserInputError(where("order_high"), rec["order_high"],
                                 f"an order >= order_low ({n_lo})")
        exp_f = "a frequency > 0 [Hz] or an empty cell"
        freq = _number(where("frequency_hz"), rec["frequency_hz"], exp_f, allow_empty=True)
        if not (math.isnan(freq) or freq > 0):
            raise UserInputError(where("frequency_hz"), rec["frequency_hz"], exp_f)
        out.update(speed_kmh=speed, diameter_mm=diameter, order_low=n_lo, order_high=n_hi,
                   frequency_hz=freq)
        rows.append(out)

    df = pd.DataFrame(rows, columns=header)
    df = df.astype({"speed_kmh": float, "diameter_mm": float, "order_low": np.int64,
                    "order_high": np.int64, "frequency_hz": float})
    return df
