"""Write the rows of a small closed-loop fleet run, as the checkout on ``sys.path`` computes them.

The file is the frozen "previous code path" of ``tests/test_fleet_equivalence.py``: made once
with the code before a performance change (e.g. ``git worktree add /tmp/prev <commit>``, then
``PYTHONPATH=/tmp/prev python scripts/make_previous_path_rows.py tests/data/previous_path_rows.csv``),
it lets later code be compared with that code's results, not with itself.

Usage: ``python scripts/make_previous_path_rows.py OUT.csv [WHEELS] [STEPS]``
"""
import subprocess
import sys
from pathlib import Path

import numpy as np

WHEELS, STEPS = 24, 3
CONFIG = Path(__file__).resolve().parents[1] / "configs" / "crh3-fleet.toml"
COLUMNS = ("wheel_id", "step", "self_excited", "locked", "dominant_order", "polygon_amplitude_um",
           "frequency_hz", "diameter_mm", "windows")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0])
    wheels = int(argv[1]) if len(argv) > 1 else WHEELS
    steps = int(argv[2]) if len(argv) > 2 else STEPS
    import fleetwear as fw
    cfg = fw.load_config(CONFIG, wheels=wheels, horizon_km=steps * 10_000.0)
    lc = fw.run(cfg, progress=False).lifecycle.sort_values(["wheel_id", "step"])
    src = Path(fw.__file__).resolve().parents[1]
    commit = subprocess.run(["git", "-C", str(src), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip() or "unknown"
    lines = [f"# closed-loop rows of {CONFIG.name} --wheels {wheels} --horizon-km {steps * 10_000}, "
             f"computed by fleetwear at commit {commit} ({src}); scripts/make_previous_path_rows.py",
             ",".join(COLUMNS)]
    for row in lc[list(COLUMNS)].itertuples(index=False):
        lines.append(",".join("" if (isinstance(v, float) and np.isnan(v)) or v is None or v is np.nan
                              else (repr(float(v)) if isinstance(v, float) else str(int(v) if not isinstance(v, str) else v))
                              for v in row))
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out} ({len(lines) - 2} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
