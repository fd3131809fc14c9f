"""Fleet statistics against immaterial numerics: does a dt 1e-4 shorter, a 5,000 km step or a
doubled probe move the summary's statistics by more than their own Monte Carlo 95 % interval?

Usage: ``.venv/bin/python studies/numerics_check.py [CONFIG] [--wheels 64] [--horizon-km 100000]``

Runs the fleet of CONFIG (default: the shipped demo config) in memory once with the defaults and
once per variant and prints one JSON object on stdout (Taichi's banner goes to stderr):
:func:`fleetwear.fleet.run.numerics_check.check` of the config with ``wheels`` and ``horizon_km``
overridden. Minutes. ``docs/wear.md`` §5 ("Fleet statistics against immaterial numerics")
quotes it.
"""
import argparse
import contextlib
import json
import sys

from fleetwear import taichi_runtime
from fleetwear.data import demo_config_path
from fleetwear.fleet import load_config
from fleetwear.fleet.run.numerics_check import check


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="studies/numerics_check.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("config", nargs="?", default=str(demo_config_path()))
    ap.add_argument("--wheels", type=int, default=64)
    ap.add_argument("--horizon-km", type=float, default=100_000.0)
    args = ap.parse_args(argv)
    taichi_runtime.console()          # before stdout points at stderr: no "graphical shell" notice
    cfg = load_config(args.config).with_overrides(wheels=args.wheels, horizon_km=args.horizon_km)
    with contextlib.redirect_stdout(sys.stderr):     # Taichi's banner must not enter the JSON
        res = check(cfg)
    print(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
