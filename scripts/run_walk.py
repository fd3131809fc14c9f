"""The walk of one small fleet run through the run-directory modules (docs/architecture.md, "The
run's path"): every function call whose code lives in fleetwear/fleet/run/{simulate, shards, rundir}
(checkpoint.py and lock.py count as rundir, whose file formats they are), consecutive calls into one
module collapsed, and how often the walk comes back to a module it had left.

    .venv/bin/python scripts/run_walk.py
"""
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from fleet_cases import SHARD_TOML  # noqa: E402

import fleetwear  # noqa: E402
from fleetwear.fleet import parse_config  # noqa: E402

AS = {"simulate": "simulate", "shards": "shards", "rundir": "rundir", "checkpoint": "rundir", "lock": "rundir"}
SKIP = ("<module>", "<dictcomp>", "<listcomp>", "<genexpr>", "<lambda>")


def main() -> None:
    walk = []

    def profile(frame, event, arg):
        code = frame.f_code
        if event != "call" or "/fleetwear/fleet/run/" not in code.co_filename or code.co_name in SKIP:
            return
        module = AS.get(pathlib.Path(code.co_filename).stem)
        if module and (not walk or walk[-1] != module):
            walk.append(module)

    cfg = parse_config(SHARD_TOML.replace("horizon_km = 40000.0", "horizon_km = 20000.0"), name="walk")
    out = pathlib.Path(tempfile.mkdtemp()) / "run"
    fleetwear.init(1)
    fleetwear.run(cfg, out, progress=False, write_report=False)      # imports and kernels compiled first
    out2 = out.with_name("run2")
    sys.setprofile(profile)
    fleetwear.run(cfg, out2, progress=False, write_report=False)
    sys.setprofile(None)
    returns = sum(b in walk[:i + 1] for i, b in enumerate(walk[1:]))
    print(f"{cfg.fleet.wheels} wheels, {cfg.run.n_steps} steps, shards of {cfg.run.shard_wheels}: "
          f"{len(walk)} module visits, {returns} returns to a module left before")
    print(" > ".join(walk))


if __name__ == "__main__":
    main()
