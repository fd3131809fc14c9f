"""python -m fleetwear: the fleetwear command line."""
import sys

from fleetwear.cli.main import main

sys.exit(main())
