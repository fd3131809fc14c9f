"""Distribution specs of the fleet config (``{dist = "normal", mean = ..., sd = ...}``) and
their maths: support, mean of the truncated distribution, truncation bounds, and the check
of a spec against the range its samples must fall in (:func:`parse_distribution`).

Samples are drawn by inverse CDF in :func:`fleetwear.fleet.run.sampling.distribution_ppf`.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass

import numpy as np

from ...errors import UserInputError
from .checks import as_list, check_keys, number, positive, share_fractions

DISTRIBUTIONS = ("fixed", "uniform", "normal", "lognormal", "choice")
"""Kinds of distribution spec (``dist = ...``)."""

_DIST_KEYS = {
    "fixed": (("value",), ()),
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "sd"), ("low", "high")),
    "lognormal": (("median", "sigma"), ("low", "high")),
    "choice": (("values", "shares"), ()),
}
"""Required and optional keys of each distribution kind (besides ``dist``)."""

MIN_TRUNCATED_MASS = 1e-9
"""A truncation window [low, high] must hold more than this probability of the distribution;
also the share of the draws a physical bound may leave out (:meth:`Distribution.reach`)."""

DRAW_EXTREMES = (2.0 ** -54, 1.0 - 2.0 ** -53)
"""The smallest and largest uniforms of the keyed streams (:func:`fleetwear.streams.uniforms`),
so :meth:`Distribution.drawn_range` is the range a draw can take, tails included."""


@dataclass(frozen=True)
class Distribution:
    """A distribution spec; only the fields its kind uses are set (the others are None/()).

    * ``fixed``: ``value``
    * ``uniform``: ``low``, ``high``
    * ``normal``: ``mean``, ``sd``, optional truncation ``low``/``high``
    * ``lognormal``: ``median``, ``sigma`` (of ln x), optional truncation ``low``/``high``
    * ``choice``: ``values``, ``shares`` (normalised to sum to exactly 1)
    """

    dist: str
    value: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sd: float | None = None
    median: float | None = None
    sigma: float | None = None
    values: tuple[float, ...] = ()
    shares: tuple[float, ...] = ()

    @classmethod
    def fixed(cls, value: float) -> "Distribution":
        return cls("fixed", value=float(value))

    def support(self) -> tuple[float, float]:
        """Smallest and largest value a sample can take (may be infinite)."""
        inf = math.inf
        if self.dist == "fixed":
            return self.value, self.value
        if self.dist == "uniform":
            return self.low, self.high
        if self.dist == "normal":
            return (-inf if self.low is None else self.low), (inf if self.high is None else self.high)
        if self.dist == "lognormal":
            return (0.0 if self.low is None else self.low), (inf if self.high is None else self.high)
        return min(self.values), max(self.values)

    def expected_value(self) -> float:
        """Mean of the (truncated) distribution."""
        from scipy.special import ndtr
        if self.dist == "fixed":
            return self.value
        if self.dist == "uniform":
            return 0.5 * (self.low + self.high)
        if self.dist == "choice":
            return float(sum(v * s for v, s in zip(self.values, self.shares)))
        if self.dist == "normal":
            if self.low is None and self.high is None:
                return self.mean
            from scipy.stats import truncnorm
            a, b = self._standard_bounds()
            return float(truncnorm.mean(a, b, loc=self.mean, scale=self.sd))
        mu, s = math.log(self.median), self.sigma
        a, b = self._standard_bounds()
        p = float(ndtr(b) - ndtr(a))
        return math.exp(mu + 0.5 * s * s) * float(ndtr(b - s) - ndtr(a - s)) / p

    def _standard_bounds(self) -> tuple[float, float]:
        """Truncation bounds in standard-normal units (of x for normal, of ln x for lognormal)."""
        if self.dist == "normal":
            loc, scale, tf = self.mean, self.sd, float
        else:
            loc, scale = math.log(self.median), self.sigma
            tf = lambda v: math.log(v) if v > 0 else -math.inf  # noqa: E731
        a = -math.inf if self.low is None else (tf(self.low) - loc) / scale
        b = math.inf if self.high is None else (tf(self.high) - loc) / scale
        return a, b

    def truncated_mass(self) -> float:
        """Probability of the untruncated normal/lognormal that falls in [low, high]."""
        from scipy.special import ndtr
        a, b = self._standard_bounds()
        return float(ndtr(b) - ndtr(a))

    def quantile(self, u) -> np.ndarray:
        """The inverse CDF at ``u`` in (0, 1) (float64, the shape of ``u``): how every draw is made
        (:func:`fleetwear.fleet.run.sampling.distribution_ppf`).

        * ``fixed``: the value; ``uniform``: ``low + (high - low) u``;
        * ``normal``: ``mean + sd ndtri(u)``, or with ``low``/``high`` the truncated normal
          (``scipy.stats.truncnorm.ppf``);
        * ``lognormal``: ``median * exp(sigma * Z)``, Z standard normal from ``u``, truncated to
          the window of ``ln low .. ln high`` when given;
        * ``choice``: the first value whose cumulative share exceeds ``u``.
        """
        u = np.asarray(u, dtype=float)
        if self.dist == "fixed":
            return np.full(u.shape, self.value, dtype=float)
        if self.dist == "uniform":
            return self.low + (self.high - self.low) * u
        if self.dist == "choice":
            cum = np.cumsum(self.shares)
            idx = np.minimum(np.searchsorted(cum, u, side="right"), len(cum) - 1)
            return np.asarray(self.values, dtype=float)[idx]
        truncated = self.low is not None or self.high is not None
        if truncated:
            from scipy.stats import truncnorm
            a, b = self._standard_bounds()
            z = truncnorm.ppf(u, a, b)
        else:
            from scipy.special import ndtri
            z = ndtri(u)
        with np.errstate(over="ignore"):
            x = self.mean + self.sd * z if self.dist == "normal" else self.median * np.exp(self.sigma * z)
        if truncated:  # guard the ends against round-off in the inverse CDF
            x = np.clip(x, -np.inf if self.low is None else self.low, np.inf if self.high is None else self.high)
        return np.asarray(x, dtype=float)

    def reach(self, tail: float = MIN_TRUNCATED_MASS) -> tuple[float, float]:
        """The values that a share ``tail`` of the draws falls below and above (a physical bound
        holds for all draws but these: a normal or lognormal tail is unbounded)."""
        lo, hi = self.quantile([tail, 1.0 - tail])
        return float(lo), float(hi)

    def drawn_range(self) -> tuple[float, float]:
        """The smallest and largest value a keyed draw can take (:data:`DRAW_EXTREMES`)."""
        lo, hi = self.quantile(DRAW_EXTREMES)
        return float(lo), float(hi)

    def scaled(self, factor: float) -> "Distribution":
        """The distribution of ``factor * x`` (factor > 0)."""
        def s(v):
            return None if v is None else v * factor
        return dataclasses.replace(
            self, value=s(self.value), low=s(self.low), high=s(self.high), mean=s(self.mean),
            sd=s(self.sd), median=s(self.median), values=tuple(v * factor for v in self.values))

    def to_dict(self) -> dict:
        """The spec as it would be written in TOML."""
        d = {"dist": self.dist}
        for k in ("value", "mean", "sd", "median", "sigma", "low", "high"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        if self.dist == "choice":
            d["values"], d["shares"] = list(self.values), list(self.shares)
        return d


def parse_distribution(spec, where: str = "distribution", domain=(-math.inf, math.inf),
                       domain_text: str | None = None, open_low: bool = False,
                       open_high: bool = False, also: str = "", normalise: bool = True,
                       at_most: float | None = None, at_most_text: str = "") -> Distribution:
    """Check a distribution spec (a TOML inline table, or a bare number for ``fixed``).

    ``domain`` is the range every sample must fall in (``open_low``/``open_high`` exclude
    its ends); a spec whose support leaves it is rejected, e.g. a normal load without a
    lower truncation ``low`` (it could give negative loads). ``at_most``: a physical bound that
    all draws but a share :data:`MIN_TRUNCATED_MASS` must keep (a tail may pass it, a spec whose
    draws are kilometres may not); ``at_most_text`` says why. ``normalise=False`` takes
    ``choice`` shares as written (they were normalised before; see ``[resolved]``).
    """
    kinds = ", ".join(DISTRIBUTIONS)
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        d = Distribution.fixed(number(where, spec))
    else:
        if not isinstance(spec, dict):
            raise UserInputError(where, spec, "a distribution: a number or a table "
                                 "{dist = \"fixed\" | \"uniform\" | \"normal\" | \"lognormal\" | "
                                 "\"choice\", ...}" + (f" {also}" if also else ""))
        if "dist" not in spec:
            raise UserInputError(f"{where}.dist", None, f"the kind of distribution: one of {kinds}")
        kind = spec["dist"]
        if kind not in DISTRIBUTIONS:
            hint = difflib.get_close_matches(str(kind), DISTRIBUTIONS, n=1)
            raise UserInputError(f"{where}.dist", kind, f"one of {kinds}"
                                 + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        required, optional = _DIST_KEYS[kind]
        check_keys(where, spec, ("dist", *required, *optional), f"a {kind} distribution")
        for k in required:
            if k not in spec:
                raise UserInputError(f"{where}.{k}", None,
                                     f"a value (a {kind} distribution needs {', '.join(required)})")
        d = _build_distribution(kind, spec, where, normalise)
    _check_support(d, spec, where, domain, domain_text, open_low, open_high)
    if at_most is not None:
        _check_reach(d, spec, where, at_most, at_most_text)
    return d


def _check_reach(d: Distribution, spec, where: str, at_most: float, why: str) -> None:
    """Reject ``d`` if more than a share :data:`MIN_TRUNCATED_MASS` of its draws, or its truncation
    ``high``, lie above ``at_most``, naming the key that puts them there."""
    top = d.reach()[1]
    if top <= at_most and (d.high is None or d.high <= at_most):
        return
    if not isinstance(spec, dict):
        raise UserInputError(where, spec, f"at most {at_most:g}: {why}")
    if d.high is not None and d.high > at_most:
        key = "high"
    else:
        key = {"fixed": "value", "choice": "values"}.get(d.dist) or (
            ("mean" if d.mean > at_most else "sd") if d.dist == "normal" else
            ("median" if d.median > at_most else "sigma"))
    tail = (f" (1 draw in {1 / MIN_TRUNCATED_MASS:.0e} reaches {top:.4g}; or truncate with 'high')"
            if d.dist in ("normal", "lognormal") and key != "high" else "")
    raise UserInputError(f"{where}.{key}", spec.get(key), f"draws of at most {at_most:g}: {why}{tail}")


def _check_support(d: Distribution, spec, where: str, domain, domain_text, open_low, open_high) -> None:
    """Reject ``d`` if some of its samples can fall outside ``domain``."""
    lo, hi = d.support()
    dlo, dhi = domain
    text = domain_text or f"values in [{dlo:g}, {dhi:g}]"
    bad_low = lo < dlo or (open_low and lo <= dlo)
    if d.dist == "lognormal" and lo <= 0.0 <= dlo:  # lognormal samples are > 0 whatever low is
        bad_low = lo < dlo
    bad_high = hi > dhi or (open_high and hi >= dhi)
    if bad_low or bad_high:
        key = {"fixed": "value", "uniform": "low" if bad_low else "high",
               "choice": "values"}.get(d.dist, "low" if bad_low else "high")
        raw = spec.get(key) if isinstance(spec, dict) else spec
        if raw is None:  # unbounded normal/lognormal: the truncation is missing
            raise UserInputError(where, spec, f"a distribution whose samples are all {text}: "
                                 f"set a truncation {key!r}")
        raise UserInputError(f"{where}.{key}" if isinstance(spec, dict) else where, raw,
                             f"samples that are all {text}")


def _build_distribution(kind: str, spec: dict, where: str, normalise: bool = True) -> Distribution:
    w = lambda k: f"{where}.{k}"  # noqa: E731
    if kind == "fixed":
        return Distribution.fixed(number(w("value"), spec["value"]))
    if kind == "choice":
        values = as_list(w("values"), spec["values"], nonempty=True)
        values = tuple(number(f"{w('values')}[{i}]", v) for i, v in enumerate(values))
        shares = share_fractions(w("shares"), spec["shares"], len(values), "values", normalise)
        return Distribution("choice", values=values, shares=shares)
    low = number(w("low"), spec["low"]) if "low" in spec else None
    high = number(w("high"), spec["high"]) if "high" in spec else None
    if low is not None and high is not None and not low < high:
        raise UserInputError(w("high"), spec["high"], f"a value > low ({low:g})"
                             + (" (use dist = \"fixed\" for a single value)" if low == high else ""))
    if kind == "uniform":
        return Distribution("uniform", low=low, high=high)
    if kind == "normal":
        d = Distribution("normal", mean=number(w("mean"), spec["mean"]),
                         sd=positive(w("sd"), spec["sd"]), low=low, high=high)
    else:
        if low is not None and low < 0:
            raise UserInputError(w("low"), spec["low"], "a truncation >= 0 (lognormal samples are > 0)")
        if high is not None and high <= 0:
            raise UserInputError(w("high"), spec["high"], "a truncation > 0 (lognormal samples are > 0)")
        d = Distribution("lognormal", median=positive(w("median"), spec["median"]),
                         sigma=positive(w("sigma"), spec["sigma"]), low=low, high=high)
    if (low is not None or high is not None) and not d.truncated_mass() > MIN_TRUNCATED_MASS:
        raise UserInputError(where, spec, "a truncation window [low, high] that holds some of "
                             "the distribution (it lies too far in a tail)")
    return d
