"""What it costs a reader to check a run directory's record (docs/reliability.md, "Verified by
content"): a small closed-loop run of the shipped crh3-fleet config is written, its data bytes per
wheel-step counted and its check timed (`RunDir.check_readable`: sizes, then sha256 of every
data file); then parts of the size a 10,000-wheel x 1.5e6 km run's data would have at that rate are
written, recorded and checked the same way.

    .venv/bin/python scripts/verify_cost.py [--wheels 64] [--steps 6]
"""
import argparse
import json
import os
import pathlib
import tempfile
import time

import fleetwear
from fleetwear.fleet.run.rundir import RunDir
from fleetwear.io.digest import file_record

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIFE_WHEEL_STEPS = 10_000 * 150        # 10,000 wheels x 1.5e6 km at 10,000 km a step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wheels", type=int, default=64)
    ap.add_argument("--steps", type=int, default=6)
    a = ap.parse_args()
    import tomllib
    raw = tomllib.loads((ROOT / "configs" / "crh3-fleet.toml").read_text(encoding="utf-8"))
    raw["physics"]["growth_model"] = "closed-loop"      # no trajectory tables to build first
    raw["fleet"].pop("initial_age_km", None)
    cfg = fleetwear.load_config(raw, wheels=a.wheels, horizon_km=a.steps * 10_000.0, audit_wheels=0)
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "run"
        fleetwear.run(cfg, out, progress=False, write_report=False)
        d = RunDir(out)
        files = d.data_files()
        size = sum(p.stat().st_size for p in files.values())
        t0 = time.perf_counter()
        RunDir(out).check_readable()          # a fresh object; the process cache is keyed by path
        check_s = time.perf_counter() - t0
        per_step = size / (cfg.fleet.wheels * cfg.run.n_steps)
        life = int(per_step * LIFE_WHEEL_STEPS)
        # the life's data as the parts it would have (3 tables x 15 intervals x 3 shards of <= 4,096
        # wheels), recorded, then checked as a reader checks them
        life_dir = RunDir(pathlib.Path(tmp) / "life")
        n_parts = 3 * 15 * 3
        block = os.urandom(life // n_parts)
        parts = {}
        for k in range(n_parts):
            p = life_dir.path / f"lifecycle.parquet/shard={k % 3}/part-{k:06d}.parquet"
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(block[:-8] + k.to_bytes(8, "little"))
            parts[p.relative_to(life_dir.path).as_posix()] = file_record(p)
        life_dir.write_info({"format": 2, "complete": True, "config_fingerprint": "-", "files": parts})
        t0 = time.perf_counter()
        life_dir.check_readable()
        hash_s = time.perf_counter() - t0
    print(json.dumps({"wheels": cfg.fleet.wheels, "steps": cfg.run.n_steps, "data_files": len(files),
                      "data_bytes": size, "check_s": round(check_s, 4), "bytes_per_wheel_step": round(per_step, 1),
                      "life_data_mib": round(life / 2**20, 1), "life_check_s": round(hash_s, 3),
                      "check_mib_per_s": round(life / 2**20 / hash_s, 1), "cpus": os.cpu_count()}))


if __name__ == "__main__":
    main()
