"""Value checks of the fleet config: each returns the checked value or raises a one-line
:class:`UserInputError` naming the full key path (``where``), e.g.
``fleet.wheels: got '100', expected an integer``.

Used by the loader (:mod:`fleetwear.fleet.config.loader`), the distribution specs
(:mod:`fleetwear.fleet.config.distributions`) and the CLI overrides (:meth:`FleetConfig.with_overrides`).
"""
from __future__ import annotations

import datetime
import difflib
import json
import math

from ...errors import UserInputError
from ...physics.wheel import DIAMETER_RANGE_MM
from .defaults import LAST_RUN_DAY, MAX_STEPS, SHARE_TOLERANCE


def quoted_key(k: str) -> str:
    """A key as it appears in a path (quoted if it contains a dot or a space)."""
    return json.dumps(k) if any(c in k for c in ". \"") else k


def check_keys(where: str, table: dict, allowed, what: str | None = None) -> None:
    for k in table:
        if k not in allowed:
            hint = difflib.get_close_matches(k, allowed, n=1, cutoff=0.5)
            section = what or (f"[{where}]" if where else "the top level")
            raise UserInputError(f"{where}.{quoted_key(k)}" if where else quoted_key(k), table[k],
                                 f"a key of {section} (one of {', '.join(sorted(allowed))})"
                                 + (f"; did you mean {hint[0]!r}?" if hint else ""))


def as_table(where: str, v) -> dict:
    if not isinstance(v, dict):
        raise UserInputError(where, v, "a table")
    return v


def as_list(where: str, v, nonempty: bool = False) -> list:
    if not isinstance(v, list):
        raise UserInputError(where, v, "a list")
    if nonempty and not v:
        raise UserInputError(where, v, "a non-empty list")
    return v


def as_string(where: str, v, nonempty: bool = False) -> str:
    if not isinstance(v, str):
        raise UserInputError(where, v, "a string")
    if nonempty and not v.strip():
        raise UserInputError(where, v, "a non-empty string")
    return v


def as_bool(where: str, v) -> bool:
    if not isinstance(v, bool):
        raise UserInputError(where, v, "true or false")
    return v


def calendar_date(where: str, v) -> datetime.date:
    """A calendar date: a TOML date (``2027-01-15``) or an ISO string (``"2027-01-15"``)."""
    if isinstance(v, datetime.datetime):
        raise UserInputError(where, v, "a calendar date without a time, e.g. 2027-01-15")
    if isinstance(v, datetime.date):
        return v
    if isinstance(v, str):
        try:
            return datetime.date.fromisoformat(v.strip())
        except ValueError:
            pass
    raise UserInputError(where, v, "a calendar date YYYY-MM-DD, e.g. 2027-01-15")


def number(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserInputError(where, v, "a number")
    if not math.isfinite(v):
        raise UserInputError(where, v, "a finite number")
    return float(v)


def positive(where: str, v, maximum: float | None = None) -> float:
    x = number(where, v)
    if not x > 0:
        raise UserInputError(where, v, "a number > 0")
    if maximum is not None and x > maximum:
        raise UserInputError(where, v, f"a number in (0, {maximum:g}]")
    return x


def nonnegative(where: str, v) -> float:
    x = number(where, v)
    if not x >= 0:
        raise UserInputError(where, v, "a number >= 0")
    return x


def integer(where: str, v, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (an integral float such as ``2e3`` is accepted) in [minimum, maximum]."""
    span = ("an integer" + (f" >= {minimum}" if minimum is not None else "")
            + (f" and <= {maximum}" if maximum is not None else ""))
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (
            isinstance(v, float) and not (math.isfinite(v) and v == int(v))):
        raise UserInputError(where, v, span)
    n = int(v)
    if (minimum is not None and n < minimum) or (maximum is not None and n > maximum):
        raise UserInputError(where, v, span)
    return n


def wheel_diameter(where: str, v) -> float:
    x = number(where, v)
    lo, hi = DIAMETER_RANGE_MM
    if not lo <= x <= hi:
        raise UserInputError(where, v, f"a wheel diameter in {lo:g}-{hi:g} mm")
    return x


def share_fractions(where: str, v, n: int, of: str, normalise: bool = True) -> tuple[float, ...]:
    """``n`` shares >= 0 that sum to 1 within :data:`SHARE_TOLERANCE`, divided by their sum
    (``normalise=False``: as written, for shares normalised before, see ``[resolved]``)."""
    lst = as_list(where, v)
    if len(lst) != n:
        raise UserInputError(where, v, f"{n} shares, one per entry of {of}")
    shares = [nonnegative(f"{where}[{i}]", s) for i, s in enumerate(lst)]
    total = sum(shares)
    if abs(total - 1.0) > SHARE_TOLERANCE:
        raise UserInputError(where, v, f"shares that sum to 1 (they sum to {total:.6g}; "
                                       f"tolerance {SHARE_TOLERANCE:g})")
    return tuple(s / total for s in shares) if normalise else tuple(shares)


def run_end(where: str, value, start: datetime.date | None, horizon_km: float, daily_km) -> None:
    """Refuse a run whose last day, ``start`` (None: today, UTC) + ``horizon_km`` at the lowest
    daily mileage a trainset can draw (``daily_km``, a distribution), comes after
    :data:`LAST_RUN_DAY` (the date arithmetic of its report would overflow late)."""
    first = start or datetime.datetime.now(datetime.timezone.utc).date()
    lowest = daily_km.drawn_range()[0]
    days = horizon_km / lowest if lowest > 0 else math.inf
    if not days <= (LAST_RUN_DAY - first).days:
        raise UserInputError(where, value, f"a run that ends by {LAST_RUN_DAY.isoformat()}: {horizon_km:g} km "
                             f"from {first.isoformat()} at the lowest daily mileage a trainset can draw "
                             f"(operation.daily_km, {lowest:.4g} km) take {days:.4g} days")


def run_steps(where: str, value, horizon_km: float, step_km: float) -> None:
    """Refuse more than :data:`MAX_STEPS` mileage steps over the horizon."""
    steps = horizon_km / step_km
    if steps > MAX_STEPS:
        raise UserInputError(where, value, f"at most {MAX_STEPS} steps: a horizon of {horizon_km:g} km in steps "
                             f"of {step_km:g} km is {steps:.4g}")
