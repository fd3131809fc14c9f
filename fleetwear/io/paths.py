"""Output paths checked before any work: a command that would fail to write its result
says so in one line at once, not after minutes of computing."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import UserInputError


HTML_GENERATOR = '<meta name="generator" content="fleetwear">'
"""The mark in the head of every HTML page fleetwear writes."""

PNG_SOFTWARE = "fleetwear"
"""The ``Software`` text of every PNG file a command writes at a user's path (``plot``)."""


def written_by_fleetwear(path) -> bool:
    """Whether the file at ``path`` carries fleetwear's mark: an HTML page the seal of its own
    text (:func:`fleetwear.io.digest.page_is_sealed`: an edited page is not fleetwear's), a Parquet file ``fleetwear.*`` metadata, a PNG its
    :data:`PNG_SOFTWARE` text. Any other file, or one that cannot be read, is not fleetwear's."""
    p = Path(path)
    suffix = p.suffix.lower()
    try:
        if suffix in (".html", ".htm"):      # byte for byte the page it wrote (its seal)
            from .digest import page_is_sealed
            return page_is_sealed(p)
        if suffix == ".parquet":
            import pyarrow.parquet as pq
            return any(k.startswith(b"fleetwear.") for k in (pq.read_schema(p).metadata or {}))
        if suffix == ".png":
            with open(p, "rb") as fh:
                return b"Software\x00" + PNG_SOFTWARE.encode() in fh.read(65536)
    except Exception:         # unreadable or not what its name says: not ours
        return False
    return False


def check_replaceable(path, option: str, force: bool = False) -> Path:
    """``path`` as a Path unless a file there would be replaced that fleetwear did not write
    (:func:`written_by_fleetwear`) and ``force`` is not given: then a one-line
    :class:`UserInputError`."""
    p = Path(path)
    if p.is_file() and not force and not written_by_fleetwear(p):
        raise UserInputError(option, str(p), "a new file, or one that is still as fleetwear wrote it; this one "
                             "it did not write, or it was changed since (pass `force` to replace it)")
    return p


def write_page(path, text: str) -> Path:
    """Write the HTML page ``text`` (it carries :data:`HTML_GENERATOR`) to ``path``, sealed with
    the hash of its text (:func:`fleetwear.io.digest.seal_page`), to a temporary name and then
    renamed: a reader never sees half a page."""
    from .atomic import atomic_replace
    from .digest import seal_page
    sealed = seal_page(text, HTML_GENERATOR)
    return atomic_replace(path, lambda tmp: Path(tmp).write_text(sealed, encoding="utf-8"))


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
    try:
        os.fsdecode(path).encode("utf-8")
    except UnicodeEncodeError:      # bytes not UTF-8 (os.fsdecode's surrogates): Parquet and JSON cannot name it
        raise UserInputError(option, os.fsdecode(path), "a path in UTF-8 (Parquet files and the JSON "
                             "records cannot hold this one)") from None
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
