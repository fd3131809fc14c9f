"""Accuracy studies of the engine's scheme: convergence order against a fine solution, and the
limit cycle against Radau.

Usage: ``.venv/bin/python studies/accuracy.py [--radau] [--backend taichi|numpy]``

Prints one JSON object on stdout (Taichi's banners go to stderr):
:func:`fleetwear.engine.accuracy.study`, i.e. :func:`~fleetwear.engine.accuracy.convergence_study`
on both presets (about 10 s) and, with ``--radau``, also
:func:`~fleetwear.engine.accuracy.radau_agreement` (about 40 s more). ``docs/numerics.md`` §3
(convergence order) and §5 (agreement with Radau) quote it.
"""
import argparse
import contextlib
import json
import sys

from fleetwear import taichi_runtime
from fleetwear.engine.accuracy import study


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="studies/accuracy.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--radau", action="store_true", help="also compare with Radau (about a minute)")
    ap.add_argument("--backend", choices=("taichi", "numpy"), default="taichi")
    args = ap.parse_args(argv)
    taichi_runtime.console()          # before stdout points at stderr: no "graphical shell" notice
    with contextlib.redirect_stdout(sys.stderr):  # Taichi's banners
        out = study(radau=args.radau, backend=args.backend)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
