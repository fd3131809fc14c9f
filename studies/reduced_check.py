"""What a reduced-order growth model built from the linear analysis must carry (issue 21): the
closed loop's march of a wheel against two reductions of it (Adler's lock, a describing
function), on the same wheel and roughness.

Usage: ``.venv/bin/python studies/reduced_check.py [--speed-kmh 300] [--diameter-mm 875]
[--preset NAME]``

Prints one JSON object on stdout (Taichi's banner goes to stderr):
:func:`fleetwear.analysis.reduced_check.check` of the wheel, for the closed loop's dominant
order. Tens of seconds. ``docs/wear.md`` §11 quotes it.
"""
import argparse
import contextlib
import json
import sys

from fleetwear import taichi_runtime
from fleetwear.analysis.reduced_check import check
from fleetwear.presets import DEFAULT_PRESET, load_preset


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="studies/reduced_check.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--speed-kmh", type=float, default=300.0)
    ap.add_argument("--diameter-mm", type=float, default=875.0)
    ap.add_argument("--preset", default=DEFAULT_PRESET)
    args = ap.parse_args(argv)
    taichi_runtime.console()          # before stdout points at stderr: no "graphical shell" notice
    p = load_preset(args.preset)
    with contextlib.redirect_stdout(sys.stderr):      # Taichi's banner must not enter the JSON
        res = check(p, args.speed_kmh, args.diameter_mm / 1e3)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
