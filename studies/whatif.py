"""The what-if table of docs/wear.md §10: growth rate and amplitude against damping, load and
speed spread, each with its mechanism, from both derivations.

Usage: ``.venv/bin/python studies/whatif.py [--closed-loop]``

Prints one JSON object on stdout (Taichi's banner goes to stderr): the reference wheel
(``REFERENCE``), the linear method's rows (:func:`fleetwear.analysis.whatif.linear_rows`,
about a minute) and, with ``--closed-loop``, the closed loop's amplitude after 100,000 km
(:func:`~fleetwear.analysis.whatif.closed_loop_rows`, minutes). ``docs/wear.md`` §10
("What-if: damping, load, speed spread") quotes it.
"""
import argparse
import contextlib
import json
import sys

from fleetwear import taichi_runtime
from fleetwear.analysis.whatif import REFERENCE, closed_loop_rows, linear_rows
from fleetwear.presets import load_preset


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="studies/whatif.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--closed-loop", action="store_true", help="also the closed loop's amplitudes (minutes)")
    args = ap.parse_args(argv)
    taichi_runtime.console()
    params = load_preset()
    with contextlib.redirect_stdout(sys.stderr):     # Taichi's banner must not enter the JSON
        out = {"reference": REFERENCE, "linear": linear_rows(params)}
        if args.closed_loop:
            out["closed_loop"] = closed_loop_rows(params)
    json.dump(out, sys.stdout, indent=1, default=str)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
