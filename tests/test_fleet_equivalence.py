"""The fleet rows of today's code against those of a fixed earlier code path:
``tests/data/previous_path_rows.csv`` was written by ``scripts/make_previous_path_rows.py``
(40 wheels of ``configs/crh3-fleet.toml``, 3 steps of 10,000 km, closed loop), first on commit
f5acfcb (before issue 12's performance work), rewritten in December 2026 when the march gained
its second-order correction (a change of the physics' numerics, not a refactor: against the f5acfcb
rows, the dominant order the same in 93 % of rows and the amplitude within 46 % at p95, these
being young wheels growing from their seed). The tolerances: dominant order identical in
>= 99 % of rows, polygon amplitude within 2 % at p95.

The changes since are exact up to rounding (one spin-up call for all wheels of a window, the
measured windows grouped by length only, the kernel's phases in a run-time loop: ~1e-12 here) or
close to it (the Stribeck curve's exp and log of lower degree, g within 3e-10: 5.4e-9 at p95); a
change of the numerics itself moves these rows by far more (a dt 1e-4 shorter: 0.6 % at p95 after
one step, 7 % after six, docs/performance.md), so the 2 % would catch one."""
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
PREVIOUS = ROOT / "tests" / "data" / "previous_path_rows.csv"
sys.path.insert(0, str(ROOT / "scripts"))
import make_previous_path_rows as rows_script  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


def _previous():
    return rows_script.read_rows(PREVIOUS)


compare_rows = rows_script.compare_rows


def test_compare_rows_catches_a_changed_result():
    prev, _, _ = _previous()
    moved = prev.copy()
    moved.loc[moved.index[::10], "polygon_amplitude_um"] *= 1.05     # 10 % of rows off by 5 %
    moved.loc[moved.index[:2], "dominant_order"] += 1
    c = compare_rows(prev, moved)
    assert c["amplitude_p95"] > 0.02 and c["dominant_order_same"] < 0.99
    assert compare_rows(prev, prev)["amplitude_p95"] == 0.0


@pytest.mark.slow
def test_fleet_rows_match_the_previous_code_path(tmp_path):
    """Behind ``slow`` (``make test-slow``; 21 s of ``make test``'s 5.5 min): the promise it keeps,
    that a refactor moves no row, is held in ``make test`` by tests/test_frozen_rows.py, the same
    closed loop on 16 wheels of crh3-threshold-policy to 1e-9 (this one allows 2 %: the record
    of how far the march's second-order correction moved these rows)."""
    prev, wheels, steps = _previous()
    out = tmp_path / "rows.csv"
    assert rows_script.main([str(out), str(wheels), str(steps)]) == 0
    now = pd.read_csv(out, comment="#")
    c = compare_rows(prev, now)
    assert c["rows"] == wheels * steps >= 100
    assert c["dominant_order_same"] >= 0.99, c
    assert c["self_excited_same"] >= 0.99, c
    assert c["amplitude_p95"] <= 0.02, c
    # the rows are not trivially equal: they span growth from the seed to a locked polygon
    assert prev.polygon_amplitude_um.max() > 3 * prev.polygon_amplitude_um.min()
    assert prev.locked.any() and (~prev.locked.astype(bool)).any()
