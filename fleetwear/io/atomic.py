"""Atomic file replacement: write to a temporary name beside the target, then rename.

A reader sees the old file or the new one, never half of one; on any error the temporary
file is removed and the target is left as it was.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def replacing(path):
    """A temporary file beside ``path`` (yielded as a Path): when the block ends normally it
    gets the umask's permissions (temporary files are created 0600) and is renamed onto
    ``path``; on an exception it is removed and ``path`` is left as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_replace(path, write) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it onto
    ``path`` (:func:`replacing`)."""
    with replacing(path) as tmp:
        write(str(tmp))
    return Path(path)


def atomic_write_bytes(path, data: bytes) -> Path:
    """:func:`atomic_replace` with ``data``, flushed to disk (fsync) before the rename."""
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return atomic_replace(path, write)
