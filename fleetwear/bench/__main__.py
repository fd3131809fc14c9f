"""``python -m fleetwear.bench``: see :mod:`fleetwear.bench`."""
import sys

from .runner import main

sys.exit(main())
