"""The package version and citation, at the bottom of the import graph (every layer may
import this module; none imports :mod:`fleetwear`'s ``__init__``, which imports the API)."""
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
