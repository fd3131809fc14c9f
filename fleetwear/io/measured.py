"""Measured out-of-roundness of wheels (wayside systems, underfloor-lathe lasers), as CSV.

:func:`read_measurements` checks a file in the angle or the order form (one line naming the file,
row and column for every problem); :func:`on_model_grid` resamples each profile onto the model's
angle grid (a least-squares Fourier series). The forms, the resampling and the checks:
``docs/measurements.md``.
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import UserInputError
from ..physics.wheel import DIAMETER_RANGE_MM
from .schema import N_PROFILE_BINS

COMMON = ("wheel_id", "measured_at", "distance_km", "diameter_mm")
ANGLE_COLUMNS = (*COMMON, "angle_deg", "radius_deviation_um")
ORDER_COLUMNS = (*COMMON, "order", "amplitude_um", "phase_deg")

MAX_DEVIATION_UM = 3000.0
"""Largest radius deviation or amplitude taken as µm: beyond it the file is in other units."""

MAX_GAP_DEG = 30.0
"""Largest angle between neighbouring samples of a revolution (cyclically) [deg]."""

MIN_ANGLES = 16
"""Fewest samples of a revolution in the angle form."""

MAX_ORDER = N_PROFILE_BINS // 2 - 1
"""Highest order of the order form: the model's grid of K bins holds orders below K/2 (its Nyquist
order); a higher one would come back as another order (aliased)."""


@dataclass(frozen=True)
class Measurement:
    """One wheel in one campaign, on the model's grid."""

    wheel_id: int
    measured_at: str
    distance_km: float
    diameter_mm: float
    deviation_um: np.ndarray      # (K,) r(θ_k) − r̄ at θ_k = 2π (k + ½)/K [µm]


def _bad(path, row, column, value, expected):
    where = f"{path}, row {row}" + (f", column {column}" if column else "")
    return UserInputError(where, value, expected)


def read_measurements(path, allow_empty: bool = False) -> pd.DataFrame:
    """The rows of a measurement CSV, checked; a ``form`` attribute says which form it is. A
    file without rows is refused unless ``allow_empty``."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError("measurements", str(path), "an existing CSV file (docs/measurements.md)")
    try:
        df = pd.read_csv(path, dtype={"measured_at": str})
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise UserInputError(str(path), str(exc).splitlines()[0], "a CSV file") from None
    cols = set(df.columns)
    form = "angle" if "angle_deg" in cols else "order" if "order" in cols else None
    need = ANGLE_COLUMNS if form == "angle" else ORDER_COLUMNS
    missing = [c for c in (need if form else ANGLE_COLUMNS) if c not in cols]
    if form is None or missing:
        raise _bad(path, 1, missing[0] if missing else "angle_deg/order", "missing",
                   f"the columns {', '.join(ANGLE_COLUMNS)} (angle form) or {', '.join(ORDER_COLUMNS)} (order form)")
    numeric = [c for c in need if c != "measured_at"]
    for c in numeric:
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise _bad(path, i + 2, c, df[c].iloc[i], "a finite number")
        df[c] = v
    for c in ("wheel_id",) + (("order",) if form == "order" else ()):
        v = df[c].to_numpy()
        top = MAX_ORDER if c == "order" else 2 ** 62
        bad = (v != np.round(v)) | (v < (1 if c == "order" else 0)) | (v > top)
        if bad.any():
            i = int(np.argmax(bad))
            raise _bad(path, i + 2, c, v[i], f"a whole number in 1..{MAX_ORDER} (orders below the model grid's "
                       f"Nyquist order {N_PROFILE_BINS // 2}; a higher one would alias)" if c == "order"
                       else "a whole number >= 0")
        df[c] = v.astype(np.int64)
    df["measured_at"] = [_date(path, i + 2, v) for i, v in enumerate(df["measured_at"])]
    if len(df) == 0 and not allow_empty:
        raise UserInputError(str(path), "no rows", "at least one measured wheel (an empty survey: "
                             "allow_empty=True, or no `initial_profiles`)")
    km = df["distance_km"].to_numpy()
    if (km < 0).any():
        i = int(np.argmax(km < 0))
        raise _bad(path, i + 2, "distance_km", float(km[i]), "the wheel's mileage, >= 0 km")
    lo, hi = DIAMETER_RANGE_MM
    d = df["diameter_mm"].to_numpy()
    bad = (d < lo) | (d > hi)
    if bad.any():
        i = int(np.argmax(bad))
        hint = " (this looks like metres: units off by 1000)" if 0.5 < d[i] < 1.5 else ""
        raise _bad(path, i + 2, "diameter_mm", float(d[i]), f"a diameter in {lo:g}-{hi:g} mm{hint}")
    size = df["radius_deviation_um" if form == "angle" else "amplitude_um"].to_numpy()
    bad = np.abs(size) > MAX_DEVIATION_UM
    if form == "order":
        bad |= size < 0
    if bad.any():
        i = int(np.argmax(bad))
        col = "radius_deviation_um" if form == "angle" else "amplitude_um"
        raise _bad(path, i + 2, col, size[i], f"a deviation in µm, |value| <= {MAX_DEVIATION_UM:g} (a value "
                   "1000 times too large is in nm, or the file is in other units)")
    key = ["wheel_id", "measured_at", "angle_deg" if form == "angle" else "order"]
    dup = df.duplicated(key).to_numpy()
    if dup.any():
        i = int(np.argmax(dup))
        raise _bad(path, i + 2, key[-1], df[key[-1]].iloc[i], f"one row per wheel, campaign and {key[-1]} "
                   f"(wheel {df['wheel_id'].iloc[i]} on {df['measured_at'].iloc[i]} repeats it)")
    if form == "angle":
        _check_coverage(path, df)
    df.attrs["form"] = form
    return df


def _date(path, row, v) -> str:
    """A campaign date (``2026-03-14``), as ISO text (so that campaigns sort by date)."""
    try:
        return datetime.date.fromisoformat(str(v).strip()).isoformat()
    except ValueError:
        raise _bad(path, row, "measured_at", None if pd.isna(v) else v,
                   "a date YYYY-MM-DD (ISO 8601), e.g. 2026-03-14") from None


def _check_coverage(path, df):
    for (w, when), g in df.groupby(["wheel_id", "measured_at"], sort=False):
        a = np.sort(np.mod(g["angle_deg"].to_numpy(), 360.0))
        gap = np.max(np.diff(np.r_[a, a[0] + 360.0])) if a.size else 360.0
        if a.size < MIN_ANGLES or gap > MAX_GAP_DEG:
            row = int(g.index[0]) + 2
            raise _bad(path, row, "angle_deg", f"{a.size} angles, largest gap {gap:.0f} deg",
                       f"angles that cover a revolution (>= {MIN_ANGLES} samples, no gap above "
                       f"{MAX_GAP_DEG:g} deg) for wheel {w} on {when}")


def on_model_grid(df: pd.DataFrame, n_bins: int) -> list[Measurement]:
    """Every (wheel, campaign) of a checked measurement frame resampled onto the model grid
    θ_k = 2π (k + ½)/K, mean removed. Angle form: the least-squares Fourier series of the
    samples up to order min(K/2 − 1, samples/4); order form: the series as given."""
    theta = 2.0 * np.pi * (np.arange(n_bins) + 0.5) / n_bins
    out = []
    for (w, when), g in df.groupby(["wheel_id", "measured_at"], sort=True):
        if df.attrs.get("form") == "order":
            n = g["order"].to_numpy(dtype=float)
            amp, ph = g["amplitude_um"].to_numpy(), np.radians(g["phase_deg"].to_numpy())
            dev = (amp[:, None] * np.cos(n[:, None] * theta[None, :] + ph[:, None])).sum(axis=0)
        else:
            a = np.radians(g["angle_deg"].to_numpy())
            y = g["radius_deviation_um"].to_numpy()
            top = int(min(n_bins // 2 - 1, (a.size - 1) // 4))   # 4 samples per period: well conditioned on uneven angles
            orders = np.arange(1, top + 1)
            basis = np.hstack([np.ones((a.size, 1)), np.cos(np.outer(a, orders)), np.sin(np.outer(a, orders))])
            coef = np.linalg.lstsq(basis, y, rcond=None)[0]
            dev = np.cos(np.outer(theta, orders)) @ coef[1:top + 1] + np.sin(np.outer(theta, orders)) @ coef[top + 1:]
        first = g.iloc[0]
        out.append(Measurement(int(w), str(when), float(first["distance_km"]), float(first["diameter_mm"]),
                               dev - dev.mean()))
    return out


def campaigns(measurements: list[Measurement]) -> list[str]:
    """The campaign dates, in order."""
    return sorted({m.measured_at for m in measurements})


def one_per_wheel(measurements: list[Measurement], path) -> dict[int, Measurement]:
    """The measurements by wheel, refusing a wheel measured twice (``initial_profiles`` takes
    one campaign: the wheel's state at the start of the run)."""
    out = {}
    for m in measurements:
        if m.wheel_id in out:
            raise UserInputError(f"{path}, column wheel_id", m.wheel_id, "each wheel once (it is measured on "
                                 f"{out[m.wheel_id].measured_at} and {m.measured_at}; give one campaign)")
        out[m.wheel_id] = m
    return out


def order_amplitudes_um(deviation_um: np.ndarray, max_order: int) -> np.ndarray:
    """Amplitude of orders 1..max_order of profiles on the model grid [µm], (..., max_order)."""
    spec = np.fft.rfft(deviation_um, axis=-1)
    amp = 2.0 * np.abs(spec) / deviation_um.shape[-1]
    return amp[..., 1:max_order + 1]


__all__ = ["Measurement", "read_measurements", "on_model_grid", "campaigns", "one_per_wheel",
           "order_amplitudes_um", "ANGLE_COLUMNS", "ORDER_COLUMNS"]
