"""Atomic file replacement: write to a temporary name beside the target, then rename.

A reader sees the old file or the new one, never half of one; on any error the temporary
file is removed and the target is left as it was.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_replace(path, write) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, give it the umask's
    permissions (temporary files are created 0600), then rename it onto ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path, data: bytes) -> Path:
    """:func:`atomic_replace` with ``data``, flushed to disk (fsync) before the rename."""
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return atomic_replace(path, write)
