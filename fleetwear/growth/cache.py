"""The folder of the table caches (trajectory tables, reduced-model cells): ``$FLEETWEAR_CACHE``,
else ``~/.cache/fleetwear``.

A ``FLEETWEAR_CACHE`` that is a file (or under one) is refused in one line, before any work. A
folder that cannot be written (read-only, a shared pre-built cache) is read; what is built is then
not kept, and one line on stderr says so, once per process. ``docs/reliability.md``, "Bad inputs tried".
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from ..errors import UserInputError

ENV_CACHE = "FLEETWEAR_CACHE"

_noted: set[str] = set()


def cache_root() -> Path:
    """The cache folder (it may not exist yet); a :class:`UserInputError` naming ``FLEETWEAR_CACHE``
    where it is a file or lies under one."""
    env = os.environ.get(ENV_CACHE, "")
    if not env:
        try:
            home = Path.home()
        except (RuntimeError, KeyError):          # no $HOME and no password entry
            home = Path(tempfile.gettempdir())
        return home / ".cache" / "fleetwear"
    root = Path(env)
    p = root.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise UserInputError(ENV_CACHE, env, "a directory for fleetwear's table cache, or unset "
                             f"({p} is a file)")
    return root


def note_unkept(folder: Path, exc: OSError) -> None:
    """Say once per folder and process that tables built now are not kept there."""
    if str(folder) in _noted:
        return
    _noted.add(str(folder))
    sys.stderr.write(f"fleetwear: note: the table cache {folder} cannot be written ({exc.strerror or exc}); "
                     f"tables built now are not kept (set {ENV_CACHE} to a writable directory)\n")
