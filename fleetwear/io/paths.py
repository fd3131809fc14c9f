"""Output paths checked before any work: a command that would fail to write its result
says so in one line at once, not after minutes of computing."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import UserInputError


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable(path, option: str, *, directory: bool = False, suffix: str | None = None) -> Path:
    """``path`` as a Path if a file (or, with ``directory``, a directory) can be written there:
    its nearest existing ancestor is a directory in which a file can be created (probed with a
    temporary file, removed at once). ``suffix``: the file name's required extension.

    Raises :class:`UserInputError` (``option``: got PATH, expected ...) otherwise.
    """
    if str(path) == "":
        raise UserInputError(option, "", "a path (not empty)")
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise UserInputError(option, str(path), f"a {suffix} file name")
    if not directory and p.is_dir():
        raise UserInputError(option, str(path), "a file, not a directory")
    if directory and p.exists() and not p.is_dir():
        raise UserInputError(option, str(path), "a directory (this is a file)")
    base = _nearest_existing(p if directory else p.parent)
    if not base.is_dir():
        raise UserInputError(option, str(path), f"a path under a directory ({base} is a file)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".fleetwear-probe-", dir=base)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserInputError(option, str(path), f"a place where files can be written ({base}: "
                             f"{exc.strerror or exc})") from None
    return p
