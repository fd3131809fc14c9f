"""The search space of ``fleetwear optimise`` and ``fleetwear sensitivity`` (a TOML file),
checked at load time, and the config a point of it gives.

:func:`load_space` reads and checks a space file; a parameter's key path names a value of the
resolved config (:meth:`~fleetwear.fleet.FleetConfig.to_toml_dict`). The file's sections and
an example: ``docs/optimise.md``, *The space file*.
"""
from __future__ import annotations

import copy
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserInputError

COST_KEYS = ("per_reprofiling", "per_replacement", "per_mm_diameter")
CONSTRAINT_KEYS = ("p95_level_db_max", "min_diameter_mm", "reprofilings_per_million_km_max")
SEARCH_KEYS = ("trials", "seed", "method")
SOBOL_KEYS = ("samples", "seed", "resamples", "outputs")
METHODS = ("auto", "tpe", "scipy")
"""``search.method``: ``tpe`` (Optuna, seeded), ``scipy`` (``minimize_scalar``, bounded, for one
parameter), ``auto``: scipy for one parameter, TPE otherwise."""

MAX_TRIALS = 1000
MAX_SAMPLES = 4096


@dataclass(frozen=True)
class Parameter:
    """One searched config value: ``key`` (a key path of the resolved config), its bounds,
    whether it is an integer, and whether it is searched on a log scale."""

    key: str
    low: float
    high: float
    integer: bool = False
    log: bool = False


@dataclass(frozen=True)
class Space:
    """A checked space file."""

    parameters: tuple[Parameter, ...]
    cost: dict = field(default_factory=dict)
    constraints: dict = field(default_factory=dict)
    trials: int = 30
    seed: int = 0
    method: str = "auto"
    samples: int = 16
    resamples: int = 200
    outputs: tuple[str, ...] = ()
    source: str = ""

    @property
    def names(self) -> list[str]:
        return [p.key for p in self.parameters]


def _number(where, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UserInputError(where, v, "a finite number")
    return float(v)


def _count(where, v, lo, hi) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise UserInputError(where, v, f"an integer in {lo}..{hi}")
    return v


def power_of_two(where, v) -> int:
    n = _count(where, v, 2, MAX_SAMPLES)
    if n & (n - 1):
        raise UserInputError(where, v, "a power of 2 (Saltelli's sequence keeps its balance then)")
    return n


def _check_keys(where, table, allowed):
    for k in table:
        if k not in allowed:
            near = difflib.get_close_matches(k, allowed, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise UserInputError(f"{where}.{k}" if where else k, table[k],
                                 f"one of the keys {', '.join(allowed)}{hint}")


def parse_space(text: str, source: str = "<string>", outputs_allowed=()) -> Space:
    """Check a space file's text (see the module docstring)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"space {source}", str(exc), "valid TOML") from None
    _check_keys("", data, ("parameters", "cost", "constraints", "search", "sobol"))
    params = []
    for key, spec in (data.get("parameters") or {}).items():
        where = f"parameters.{key}"
        if not isinstance(spec, dict):
            raise UserInputError(where, spec, "a table {low = ..., high = ...}")
        _check_keys(where, spec, ("low", "high", "integer", "log"))
        if "low" not in spec or "high" not in spec:
            raise UserInputError(where, spec, "both low and high")
        lo, hi = _number(f"{where}.low", spec["low"]), _number(f"{where}.high", spec["high"])
        if not hi > lo:
            raise UserInputError(f"{where}.high", hi, f"a bound above low ({lo:g})")
        log = bool(spec.get("log", False))
        if log and lo <= 0:
            raise UserInputError(f"{where}.low", lo, "a bound > 0 for a log-scale parameter")
        params.append(Parameter(key, lo, hi, bool(spec.get("integer", False)), log))
    if not params:
        raise UserInputError("parameters", None, "at least one parameter to vary, e.g. "
                             '"maintenance.interval_km" = {low = 100000.0, high = 400000.0}')
    cost = data.get("cost") or {}
    _check_keys("cost", cost, COST_KEYS)
    cost = {k: _number(f"cost.{k}", v) for k, v in cost.items()}
    if any(v < 0 for v in cost.values()):
        raise UserInputError("cost", cost, "costs >= 0")
    constraints = data.get("constraints") or {}
    _check_keys("constraints", constraints, CONSTRAINT_KEYS)
    constraints = {k: _number(f"constraints.{k}", v) for k, v in constraints.items()}
    search = data.get("search") or {}
    _check_keys("search", search, SEARCH_KEYS)
    method = search.get("method", "auto")
    if method not in METHODS:
        raise UserInputError("search.method", method, f"one of {', '.join(METHODS)}")
    if method == "scipy" and len(params) != 1:
        raise UserInputError("search.method", method, "tpe or auto for more than one parameter "
                             "(scipy here is a bounded one-parameter search)")
    sobol = data.get("sobol") or {}
    _check_keys("sobol", sobol, SOBOL_KEYS)
    outputs = tuple(sobol.get("outputs", ()))
    bad = [o for o in outputs if o not in outputs_allowed]
    if bad:
        raise UserInputError("sobol.outputs", bad[0], f"one of {', '.join(outputs_allowed)}")
    return Space(parameters=tuple(params), cost=cost, constraints=constraints,
                 trials=_count("search.trials", search.get("trials", 30), 1, MAX_TRIALS),
                 seed=_count("search.seed", search.get("seed", sobol.get("seed", 0)), 0, 2**32 - 1),
                 method=method, samples=power_of_two("sobol.samples", sobol.get("samples", 16)),
                 resamples=_count("sobol.resamples", sobol.get("resamples", 200), 10, 10000),
                 outputs=outputs, source=source)


def load_space(path, outputs_allowed=()) -> Space:
    """Read and check a space file."""
    p = Path(path)
    if not p.is_file():
        raise UserInputError("space", str(p), "an existing space TOML file (docs/optimise.md)")
    return parse_space(p.read_text(encoding="utf-8"), source=str(p), outputs_allowed=outputs_allowed)


def with_values(config, values: dict):
    """``config`` with the key paths of ``values`` set (through its resolved dict, so any value
    of a section, a distribution spec or the preset's parameters can be set); the result is
    checked like a config file, so an impossible point is a one-line error naming the key."""
    from ..fleet import config_from_dict
    data = copy.deepcopy(config.to_toml_dict())
    for key, value in values.items():
        node, parts = data, key.split(".")
        for i, part in enumerate(parts[:-1]):
            if not isinstance(node, dict) or part not in node:
                raise UserInputError(f"parameters.{key}", value, "a key path of the config "
                                     f"(no {'.'.join(parts[:i + 1])!r} in it)")
            node = node[part]
        if not isinstance(node, dict) or (parts[-1] not in node and len(parts) < 2):
            raise UserInputError(f"parameters.{key}", value, "a key path of the config")
        old = node.get(parts[-1])
        if isinstance(old, (dict, list)):
            raise UserInputError(f"parameters.{key}", value, "a key path to a number (this is a "
                                 "table; name a key inside it, e.g. .value or .mean)")
        node[parts[-1]] = int(round(value)) if isinstance(old, int) and not isinstance(old, bool) else float(value)
    return config_from_dict(data, name=config.name, source=f"{config.source} with {sorted(values)}")


def check_space_on(config, space: Space) -> None:
    """Raise a one-line error unless every parameter's bounds give a valid config."""
    for p in space.parameters:
        for v in (p.low, p.high):
            with_values(config, {p.key: v})
