"""The two derivations of the growth rate side by side: the closed loop's probe windows and the
linear loop gain from the transfer functions, on a grid of cells.

Usage: ``.venv/bin/python studies/linear_check.py [--grid stable|self-excited|quick] [--csv FILE]``

Prints one JSON object on stdout (Taichi's banner goes to stderr):
:func:`fleetwear.analysis.linear_check.summary` of
:func:`~fleetwear.analysis.linear_check.compare` on ``CHECK_GRID`` (``--grid stable``, the
default: 135 stable cells), ``SELF_EXCITED_GRID`` (90 self-excited cells) or ``QUICK_GRID``
(three stable cells); ``--csv FILE`` also writes the rows. Minutes of CPU (``quick``: tens of
seconds). ``docs/wear.md`` §10 ("The two derivations agree") quotes it.
"""
import argparse
import contextlib
import json
import sys

import numpy as np

from fleetwear import taichi_runtime
from fleetwear.analysis.linear_check import CHECK_GRID, QUICK_GRID, SELF_EXCITED_GRID, compare, summary
from fleetwear.presets import load_preset


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="studies/linear_check.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", choices=["stable", "self-excited", "quick"], default="stable",
                    help="the 135 stable cells (default), 90 self-excited ones, or three stable cells")
    ap.add_argument("--csv", help="also write the rows to this CSV file")
    args = ap.parse_args(argv)
    taichi_runtime.console()
    grid = {"stable": CHECK_GRID, "self-excited": SELF_EXCITED_GRID, "quick": QUICK_GRID}[args.grid]
    with contextlib.redirect_stdout(sys.stderr):     # Taichi's banner must not enter the JSON
        df = compare(load_preset(), **grid)
    if args.csv:
        df.to_csv(args.csv, index=False)
    cells = int(np.prod([len(v) for v in grid.values()]))
    json.dump(summary(df, cells), sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
