"""The workshop's load of a run: reprofilings and replacements per month, and the material
a reprofiling cut removes.

An event at step ``s`` happens at the end of the step, after ``(s + 1) × run.step_km`` of
running of its wheel position (the same positions as the summary's wheel lives). Its day
is that distance over the daily km of the position's trainset (``daily_km`` of the sampled
fleet, :attr:`fleetwear.fleet.FleetResult.fleet`; without it ``E[operation.daily_km]``),
its month the calendar month of ``run.start_date`` + that day (the summary's ``start_date``);
a run that records no start date counts months of 365.25 / 12 days from its start,
``ceil(day / 30.4375)``. Events of wheels whose state went non-finite are left out, as in
the summary.
"""
from __future__ import annotations

import datetime

import numpy as np
import pandas as pd

MONTH_DAYS = 365.25 / 12
"""Length of a month of the workshop load [days]."""

LOAD_COLUMNS = ("month", "calendar_month", "first_day", "last_day", "reprofilings", "replacements",
                "total", "trainsets")
"""Columns of :func:`monthly_load`."""


def daily_km_of(fleet: pd.DataFrame | None, config) -> tuple[pd.Series | None, float | None]:
    """The daily km per wheel position (from the sampled fleet) and the config's expected
    daily km (the fallback), either None where unknown."""
    per = None if fleet is None or not len(fleet) else fleet.set_index("wheel_id")["daily_km"]
    mean = None
    if config is not None:
        mean = float(config.operation.daily_km.expected_value())
    return per, mean


def event_days(events: pd.DataFrame, step_km: float, daily_km: pd.Series | None,
               default_daily_km: float | None) -> np.ndarray:
    """Day of each event since the start of the run (see the module docstring) [days]."""
    if not len(events):
        return np.zeros(0)
    km = (events["step"].to_numpy(dtype=float) + 1.0) * float(step_km)
    if daily_km is not None:
        per = daily_km.reindex(events["wheel_id"].to_numpy()).to_numpy(dtype=float)
    else:
        per = np.full(len(events), np.nan)
    if default_daily_km is not None:
        per = np.where(np.isfinite(per), per, default_daily_km)
    return km / per


def simulated_days(horizon_km: float, daily_km: pd.Series | None,
                   default_daily_km: float | None) -> tuple[float, float, float] | None:
    """Days of running the run covers: (mean, shortest, longest) over the wheel positions'
    daily km (None where no daily km is known)."""
    if horizon_km is None:
        return None
    if daily_km is not None and len(daily_km):
        d = float(horizon_km) / daily_km.to_numpy(dtype=float)
        return float(d.mean()), float(d.min()), float(d.max())
    if default_daily_km:
        d = float(horizon_km) / default_daily_km
        return d, d, d
    return None


def on_day(start: datetime.date, days) -> datetime.date:
    """The calendar date ``days`` [days] (a float: the day it falls in) after ``start``."""
    return start + datetime.timedelta(days=int(np.floor(float(days))))


CALENDAR_END = "after 9999-12-31"
"""What a projected date past the calendar's last day reads (a level that creeps up at 1e-12 dB/km)."""


def day_iso(start: datetime.date, days) -> str:
    """ISO date of :func:`on_day`; "" for a non-finite ``days``, :data:`CALENDAR_END` past 9999-12-31."""
    if not np.isfinite(days):
        return ""
    if float(days) >= (datetime.date.max - start).days + 1:
        return CALENDAR_END
    return on_day(start, days).isoformat()


def _month_start(start: datetime.date, k: int) -> datetime.date:
    """First day of the k-th calendar month of a run that starts on ``start`` (k = 1: its own)."""
    m = start.month - 1 + (k - 1)
    return datetime.date(start.year + m // 12, m % 12 + 1, 1)


def _calendar_months(start: datetime.date, days: np.ndarray) -> np.ndarray:
    """The calendar month (1: the start's) of each day since ``start``."""
    out = np.zeros(days.size, dtype=np.int64)
    for i, d in enumerate(days):
        date = on_day(start, max(float(d) - 1e-9, 0.0))
        out[i] = (date.year - start.year) * 12 + date.month - start.month + 1
    return out


def monthly_load(events: pd.DataFrame, step_km: float, daily_km: pd.Series | None,
                 default_daily_km: float | None, fleet: pd.DataFrame | None = None,
                 last_day: float | None = None, start_date: datetime.date | None = None) -> pd.DataFrame:
    """Reprofilings and replacements per month of the run (columns :data:`LOAD_COLUMNS`):
    one row per month from month 1 to the month of ``last_day`` (the run's end, e.g. the
    longest :func:`simulated_days`; the last month's ``last_day`` is cut there) or of the
    last event, months without events included. With ``start_date`` the months are calendar
    months (``calendar_month`` ``"2027-01"``; ``first_day``/``last_day`` in days since the
    start, the first month from day 0); without, months of :data:`MONTH_DAYS` days.
    ``trainsets``: how many trainsets have at least one event that month (needs ``fleet``)."""
    ev = events if events is not None else pd.DataFrame({"wheel_id": [], "step": [], "event": []})
    days = event_days(ev, step_km, daily_km, default_daily_km)
    if start_date is not None:
        month = _calendar_months(start_date, days)
    else:
        month = np.maximum(np.ceil(days / MONTH_DAYS), 1).astype(np.int64) if days.size else \
            np.zeros(0, dtype=np.int64)
    n_months = int(month.max()) if days.size else 0
    if last_day is not None and np.isfinite(last_day):
        n_months = max(n_months, int(_calendar_months(start_date, np.array([last_day]))[0])
                       if start_date is not None else int(np.ceil(last_day / MONTH_DAYS - 1e-9)))
    kind = ev["event"].astype(str).to_numpy() if len(ev) else np.zeros(0, dtype=str)
    months = np.arange(1, n_months + 1)
    rep = np.bincount(month[kind == "reprofile"], minlength=n_months + 1)[1:] if n_months else []
    rpl = np.bincount(month[kind == "replace"], minlength=n_months + 1)[1:] if n_months else []
    trains = np.zeros(n_months, dtype=np.int64)
    if fleet is not None and len(fleet) and len(ev):
        ts = fleet.set_index("wheel_id")["trainset"].reindex(ev["wheel_id"].to_numpy()).to_numpy()
        per = pd.Series(ts).groupby(month).nunique()
        for mth, cnt in per.items():
            trains[int(mth) - 1] = int(cnt)
    if start_date is not None:
        firsts = [_month_start(start_date, int(k)) for k in months]
        begins = np.array([max((d - start_date).days, 0) for d in firsts], dtype=float)
        ends = np.array([(_month_start(start_date, int(k) + 1) - start_date).days for k in months], dtype=float)
        labels = [f"{d.year:04d}-{d.month:02d}" for d in firsts]
    else:
        begins, ends, labels = (months - 1) * MONTH_DAYS, months * MONTH_DAYS, [None] * n_months
    if last_day is not None and np.isfinite(last_day) and n_months:
        ends = np.minimum(ends, max(float(last_day), float(days.max()) if days.size else 0.0))
    out = pd.DataFrame({"month": months, "calendar_month": pd.array(labels, dtype="string"),
                        "first_day": begins, "last_day": ends,
                        "reprofilings": np.asarray(rep, dtype=np.int64),
                        "replacements": np.asarray(rpl, dtype=np.int64)})
    out["total"] = out["reprofilings"] + out["replacements"]
    out["trainsets"] = trains if fleet is not None and len(fleet) else pd.NA
    return out[list(LOAD_COLUMNS)]


def cut_stats(events: pd.DataFrame | None) -> dict:
    """Material removed per reprofiling cut, ``diameter_before_mm − diameter_after_mm`` of the
    reprofile events: ``cuts``, ``mean_mm``, ``p95_mm``, ``max_mm``, ``total_mm`` (None where
    there is no cut)."""
    if events is None or not len(events):
        cut = np.zeros(0)
    else:
        rep = events[events["event"].astype(str) == "reprofile"]
        cut = (rep["diameter_before_mm"] - rep["diameter_after_mm"]).to_numpy(dtype=float)
        cut = cut[np.isfinite(cut)]
    if not cut.size:
        return {"cuts": 0, "mean_mm": None, "p95_mm": None, "max_mm": None, "total_mm": None}
    return {"cuts": int(cut.size), "mean_mm": float(cut.mean()), "p95_mm": float(np.percentile(cut, 95)),
            "max_mm": float(cut.max()), "total_mm": float(cut.sum())}
