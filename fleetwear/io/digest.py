"""Files known by their content: the sha256 of a file as written, and HTML pages that carry
the hash of their own text (a *sealed* page), so that fleetwear replaces only what is still
byte for byte what it wrote (``docs/reliability.md``, "Verified by content")."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

PAGE_MARK = "fleetwear-sha256"
"""The name of the ``<meta>`` tag in which a page fleetwear wrote records the sha256 of its text."""

_MARK = re.compile(rb'<meta name="' + PAGE_MARK.encode() + rb'" content="([0-9a-f]*)">')
_EMPTY_MARK = f'<meta name="{PAGE_MARK}" content="">'


def file_record(path) -> dict:
    """``{"bytes": size, "sha256": hex digest}`` of the file at ``path`` (read in blocks)."""
    with open(path, "rb") as fh:
        digest = hashlib.file_digest(fh, "sha256").hexdigest()
        size = fh.tell()
    return {"bytes": size, "sha256": digest}


def matches_record(path, record) -> bool:
    """Whether the file at ``path`` is the one ``record`` (:func:`file_record`) describes: the
    size first (a stat), then the sha256."""
    p = Path(path)
    try:
        if not isinstance(record, dict) or p.is_symlink() or not p.is_file() \
                or p.stat().st_size != record.get("bytes"):
            return False
        return file_record(p)["sha256"] == record.get("sha256")
    except OSError:
        return False


def seal_page(text: str, after: str) -> str:
    """``text`` (an HTML page) with a ``<meta name="fleetwear-sha256">`` tag after the first
    ``after`` (its generator tag), whose content is the sha256 of the page with that content
    empty: the page records its own hash (:func:`page_is_sealed`)."""
    if after not in text:
        raise ValueError("the page has no generator tag to seal after")
    blank = text.replace(after, after + _EMPTY_MARK, 1).encode("utf-8")
    digest = hashlib.sha256(blank).hexdigest()
    return blank.replace(_EMPTY_MARK.encode(), _EMPTY_MARK.replace('""', f'"{digest}"').encode(), 1).decode("utf-8")


def page_is_sealed(path) -> bool:
    """Whether the file at ``path`` is a page :func:`seal_page` wrote and nobody changed since:
    its text, with the seal's content emptied, hashes to that content."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        return False
    m = _MARK.search(data, 0, 65536)
    if m is None:
        return False
    blank = data[:m.start(1)] + data[m.end(1):]
    return hashlib.sha256(blank).hexdigest() == m.group(1).decode()
