"""The command line: a thin skin over :mod:`fleetwear.api` (``fleetwear --help``)."""
