"""fleetwear: fleet-scale prediction of polygonal wear of high-speed train wheels.

The physics follows Dong & Cao (2022), "Polygonal Wear Mechanism of High-Speed Train
Wheels Based on Lateral Friction Self-Excited Vibration", Machines 10(8), 608,
doi:10.3390/machines10080608. See ``docs/model.md`` for every departure from the paper.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("fleetwear")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

CITATION = (
    "Dong, Y.; Cao, S. Polygonal Wear Mechanism of High-Speed Train Wheels Based on "
    "Lateral Friction Self-Excited Vibration. Machines 2022, 10, 608. "
    "doi:10.3390/machines10080608"
)
