"""What the CLI prints: one JSON object (``--json``) or text for people, on the real stdout.

While a command runs, :func:`fleetwear.cli.main.main` points ``sys.stdout`` at stderr, so
that library chatter (Taichi's start-up banner) cannot corrupt the one JSON object of
``--json``; :func:`emit` writes to the stdout saved in :data:`STDOUT`.
"""
from __future__ import annotations

import json
import sys

STDOUT = [None]
"""The real stdout while a command runs (a one-element list, set by ``main``)."""


def _json_default(o):
    import numpy as np
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def real_stdout():
    return STDOUT[0] or sys.stdout


def emit(obj, as_json: bool, text: str | None = None) -> None:
    """Print ``obj`` (a dict, or a result with ``to_dict()``) as one JSON line, or ``text``
    for people, on the real stdout."""
    if hasattr(obj, "to_dict"):
        obj = obj.to_dict()
    out = json.dumps(obj, default=_json_default, allow_nan=True) if as_json else (
        text if text is not None else json.dumps(obj, indent=2, default=_json_default))
    print(out, file=real_stdout(), flush=True)
