"""Field-case reader: the shipped Table 1 of Dong & Cao (2022) and every bad input."""
from pathlib import Path

import numpy as np
import pytest

from fleetwear.errors import UserInputError
from fleetwear.io import FIELD_COLUMNS, read_field_cases
from fleetwear.physics.wheel import KMH, polygon_order

TABLE1 = Path(__file__).resolve().parents[1] / "data" / "field" / "dong_cao_2022_table1.csv"
HEADER = ",".join(FIELD_COLUMNS)
GOOD_ROWS = [
    "crh3-915,CRH3,300,915,20,20,580.1,src",
    "crh3-875,CRH3,300,875,19,19,576.3,src",
    "crh3-830,CRH3,300,830,18,18,575.6,src",
]


def write(tmp_path, rows, header=HEADER, name="field.csv"):
    p = tmp_path / name
    p.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return p


def bad_row(tmp_path, row_index, column, value):
    """GOOD_ROWS with one cell replaced; returns the file path."""
    rows = [r.split(",") for r in GOOD_ROWS]
    rows[row_index][FIELD_COLUMNS.index(column)] = value
    return write(tmp_path, [",".join(r) for r in rows])


def test_table1_file():
    df = read_field_cases(TABLE1)
    assert list(df.columns) == list(FIELD_COLUMNS)
    assert df["case"].tolist() == ["crh3-915", "crh3-875", "crh3-830"]
    assert (df["train"] == "CRH3").all()
    np.testing.assert_array_equal(df["speed_kmh"], [300.0] * 3)
    np.testing.assert_array_equal(df["diameter_mm"], [915.0, 875.0, 830.0])
    np.testing.assert_array_equal(df["order_low"], [20, 19, 18])
    np.testing.assert_array_equal(df["order_low"], df["order_high"])
    np.testing.assert_array_equal(df["frequency_hz"], [580.1, 576.3, 575.6])
    assert df["order_low"].dtype == np.int64 and df["frequency_hz"].dtype == float
    assert (df["source"] == "Dong & Cao 2022 Machines 10 608, Table 1").all()
    # Table 1 is consistent with N = f1 / f2, f2 = V / (π D) (eqs. 4-5 of the paper)
    n = polygon_order(df["frequency_hz"].to_numpy(), 300 * KMH, df["diameter_mm"].to_numpy() / 1e3)
    np.testing.assert_allclose(n, df["order_low"], atol=0.02)


def test_good_file_with_empty_frequency_spaces_and_extra_column(tmp_path):
    p = write(tmp_path, ["a, CRH3 , 250 ,920,22,26,,wayside,note one",
                         "b,CRH380A,350,860.5,18,18,NaN,laser,"],
              header=HEADER + ",remark")
    df = read_field_cases(str(p))  # a str path works too
    assert df["train"].tolist() == ["CRH3", "CRH380A"]
    assert df["speed_kmh"].tolist() == [250.0, 350.0]
    assert df["order_high"].tolist() == [26, 18]
    assert df["frequency_hz"].isna().all()
    assert df["remark"].tolist() == ["note one", ""]


def test_columns_in_any_order(tmp_path):
    cols = list(FIELD_COLUMNS)[::-1]
    vals = dict(zip(FIELD_COLUMNS, GOOD_ROWS[0].split(",")))
    p = write(tmp_path, [",".join(vals[c] for c in cols)], header=",".join(cols))
    df = read_field_cases(p)
    assert df.loc[0, "diameter_mm"] == 915.0 and df.loc[0, "order_low"] == 20


def expect(path, where, match=None):
    with pytest.raises(UserInputError) as ei:
        read_field_cases(path)
    assert ei.value.where == where, str(ei.value)
    if match:
        assert match in str(ei.value)
    return ei.value


def test_missing_file(tmp_path):
    err = expect(tmp_path / "nope.csv", f"field file {str(tmp_path / 'nope.csv')!r}")
    assert "existing CSV file" in err.expected
    expect(tmp_path, f"field file {str(tmp_path)!r}")  # a directory is not a file


def test_empty_file_and_header_only(tmp_path):
    p = tmp_path / "field.csv"
    p.write_text("")
    expect(p, "field.csv", "CSV header")
    expect(write(tmp_path, []), "field.csv", "at least one case")


def test_missing_and_repeated_columns(tmp_path):
    header = HEADER.replace(",frequency_hz", "")
    rows = [r.rsplit(",", 2)[0] + ",src" for r in GOOD_ROWS]
    err = expect(write(tmp_path, rows, header=header), "field.csv header")
    assert "missing: frequency_hz" in err.expected
    err = expect(write(tmp_path, [r + ",1" for r in GOOD_ROWS], header=HEADER + ",case"),
                 "field.csv header")
    assert "repeated" in err.expected


def test_row_with_too_many_or_too_few_fields(tmp_path):
    # too many fields must not shift the columns (pandas would take them as an index)
    err = expect(write(tmp_path, [GOOD_ROWS[0], GOOD_ROWS[1] + ",1,2"]),
                 "field.csv row 2 (crh3-875)", "8 fields")
    assert err.value == "10 fields"
    expect(write(tmp_path, [GOOD_ROWS[0], "crh3-875,CRH3,300"]),
           "field.csv row 2 (crh3-875)", "8 fields")


def test_blank_lines_and_bom_are_ignored(tmp_path):
    p = tmp_path / "field.csv"
    p.write_text("\ufeff" + HEADER + "\n\n" + GOOD_ROWS[0] + "\n\n", encoding="utf-8")
    assert read_field_cases(p)["case"].tolist() == ["crh3-915"]


def test_not_utf8(tmp_path):
    p = tmp_path / "field.csv"
    p.write_bytes((HEADER + "\n" + GOOD_ROWS[0].replace("src", "Düsseldorf") + "\n")
                  .encode("utf-16"))
    expect(p, "field.csv", "UTF-8")


@pytest.mark.parametrize("column,value,expected", [
    ("speed_kmh", "fast", "speed > 0"),
    ("speed_kmh", "", "speed > 0"),
    ("speed_kmh", "0", "speed > 0"),
    ("speed_kmh", "-300", "speed > 0"),
    ("speed_kmh", "inf", "speed > 0"),
    ("diameter_mm", "0.915", "600-1300 mm"),  # metres instead of millimetres
    ("diameter_mm", "1400", "600-1300 mm"),
    ("diameter_mm", "nan", "600-1300 mm"),
    ("diameter_mm", "915mm", "600-1300 mm"),
    ("order_low", "19.5", "positive integer"),
    ("order_low", "0", "positive integer"),
    ("order_low", "-3", "positive integer"),
    ("order_low", "", "positive integer"),
    ("order_high", "twenty", "positive integer"),
    ("frequency_hz", "abc", "frequency > 0"),
    ("frequency_hz", "-5", "frequency > 0"),
])
def test_bad_cell_names_row_case_and_column(tmp_path, column, value, expected):
    err = expect(bad_row(tmp_path, 1, column, value),
                 f"field.csv row 2 (crh3-875), column {column}", expected)
    assert err.value == value
    assert str(err).startswith(f"field.csv row 2 (crh3-875), column {column}: got {value!r}")


def test_order_low_above_order_high(tmp_path):
    err = expect(bad_row(tmp_path, 2, "order_low", "25"),
                 "field.csv row 3 (crh3-830), column order_high", "order_low (25)")
    assert err.value == "18"


def test_integral_float_orders_accepted(tmp_path):
    df = read_field_cases(bad_row(tmp_path, 0, "order_low", "20.0"))
    assert df.loc[0, "order_low"] == 20


def test_case_name_missing_or_repeated(tmp_path):
    expect(bad_row(tmp_path, 0, "case", ""), "field.csv row 1 (no case name), column case")
    err = expect(bad_row(tmp_path, 2, "case", "crh3-915"),
                 "field.csv row 3 (crh3-915), column case", "row 1")
    assert "unique" in err.expected


def test_error_is_a_value_error(tmp_path):
    with pytest.raises(ValueError):
        read_field_cases(bad_row(tmp_path, 0, "speed_kmh", "x"))
