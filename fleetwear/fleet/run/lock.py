"""One writer per run directory: an exclusive ``flock`` on ``DIR/.fleetwear.lock``, which names
its holder (pid, host, command, since when). Used only by :class:`~fleetwear.fleet.run.rundir.RunDir`.

The lock file exists only while a writer holds it (a killed writer leaves it, unlocked, for the
next one). It is deleted while still locked, so a process that opened the old file re-checks
after locking that the file it holds is the one at the path (else it tries again): two writers
never both believe they hold the lock."""
from __future__ import annotations

import datetime
import fcntl
import os
import socket
import sys
from pathlib import Path

from ...errors import UserInputError

LOCK_FILE = ".fleetwear.lock"

_HELD: dict[tuple[int, int], "RunLock"] = {}
"""This process's locks by the run directory's (device, inode): a second lock of the same
directory in this process (the report written at the end of a run) shares the first."""


class RunLock:
    """A held lock on ``directory`` (:func:`acquire`); :meth:`release` gives it back."""

    def __init__(self, directory: Path, fd: int, key):
        self.directory, self.fd, self.key, self.count = Path(directory), fd, key, 1

    def release(self) -> None:
        self.count -= 1
        if self.count > 0 or self.fd < 0:
            return
        _HELD.pop(self.key, None)
        try:
            if _same_file(self.fd, self.directory / LOCK_FILE):
                os.unlink(self.directory / LOCK_FILE)    # while locked (see the module docstring)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = -1

    def moved_to(self, directory) -> None:
        """The locked directory was renamed (``force`` set it aside): its lock file is there now."""
        self.directory = Path(directory)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _key(directory: Path):
    st = os.stat(directory)
    return (st.st_dev, st.st_ino)


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _holder_text(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 4096).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text or "another process"


def acquire(directory, where: str) -> RunLock:
    """Take the lock of the run directory ``directory`` (it must exist), or raise a one-line
    :class:`UserInputError` naming ``where`` and the process that holds it."""
    directory = Path(directory)
    key = _key(directory)
    if key in _HELD:
        _HELD[key].count += 1
        return _HELD[key]
    path = directory / LOCK_FILE
    for _ in range(100):
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder_text(fd)
            os.close(fd)
            raise UserInputError(where, str(directory), f"a run directory that no other process is writing; "
                                 f"{holder} holds its lock (wait for it to end, or stop it)") from None
        if _same_file(fd, path):
            break
        os.close(fd)                 # the holder deleted the file as it let go: lock the new one
    else:
        raise UserInputError(where, str(directory), "a lock file that stays in place (it kept vanishing)")
    since = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    command = " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))[:300]
    os.ftruncate(fd, 0)
    os.write(fd, f"process {os.getpid()} on {socket.gethostname()} ({command}, since {since})\n".encode())
    lock = _HELD[key] = RunLock(directory, fd, key)
    return lock


def holder(directory) -> str | None:
    """Who holds the lock of ``directory`` (its lock file's text), or None when nobody does or
    this process does. Creates nothing."""
    directory = Path(directory)
    try:
        if _key(directory) in _HELD:
            return None
        fd = os.open(directory / LOCK_FILE, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _holder_text(fd)
    finally:
        os.close(fd)                 # closing also lets go of a shared lock just taken
    return None
