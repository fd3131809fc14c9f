"""A read-only record of named results: the base of the API's result objects
(:class:`fleetwear.analysis.studies.StudyResult`, :class:`fleetwear.fleet.run.result.FleetSummary`)."""
from __future__ import annotations

import copy
from collections.abc import Mapping


class Record(Mapping):
    """A read-only mapping whose entries are also attributes; :meth:`to_dict` gives a deep,
    JSON-ready copy (what the CLI prints as JSON)."""

    __slots__ = ("_data",)

    def __init__(self, data: dict):
        object.__setattr__(self, "_data", copy.deepcopy(dict(data)))

    def __getitem__(self, key):
        value = self._data[key]
        return copy.deepcopy(value) if isinstance(value, (dict, list)) else value   # read-only: a copy

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __getattr__(self, name):
        try:
            value = object.__getattribute__(self, "_data")[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no entry {name!r}") from None
        return copy.deepcopy(value) if isinstance(value, (dict, list)) else value

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __repr__(self) -> str:
        shown = {k: v for k, v in self._data.items() if not isinstance(v, (list, dict))}
        return f"{type(self).__name__}({shown})"

    def to_dict(self) -> dict:
        return copy.deepcopy(self._data)
