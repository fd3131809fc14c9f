"""Which speeds grow which orders: the closed loop's linear growth rate per order over speed ×
diameter (``fleetwear growth-map``), and the lock threshold against Adler's estimate.

For every cell (speed, diameter) a round wheel is simulated first (its creep-force line f1
and vibration), then the wheel with a small probe profile: ``probe_um`` on the orders of one
residue class ``m ≡ j (mod groups)`` at a time, so that each order's own response
``G_m = (W_m(probe) − W_m(round)) / δ_m`` is measured with its neighbours ``groups`` orders
away (:func:`fleetwear.analysis.growth.growth_window`). The growth rate of order m is
``−Re G_m`` per revolution, reported per 10,000 km; > 0 grows, < 0 decays. ``locked`` says
whether the probe window's line sat on order m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.batch import WheelBatch
from ..physics import wear, wheel
from .growth import GrowthNumerics, WheelDynamics, from_coefficients, growth_window, probe_phase
from .polygon_growth import N_BINS

MAP_ORDERS = 60


@dataclass
class GrowthMap:
    """Growth rates of orders 1..M over a speed × diameter grid (arrays (speeds, diameters, M))."""

    speed_kmh: np.ndarray
    diameter_mm: np.ndarray
    orders: np.ndarray
    growth_per_10000km: np.ndarray     # −Re G per 10,000 km [-]: e-foldings of growth
    travel_rad_per_10000km: np.ndarray  # −Im G: how fast the order's pattern turns round the wheel
    locked: np.ndarray
    line_hz: np.ndarray                 # (speeds, diameters): f1 of the round wheel (NaN: stable)
    probe_um: float

    @classmethod
    def from_frame(cls, df, probe_um: float) -> "GrowthMap":
        """The map of :meth:`to_frame`'s table (a ``growth-map`` Parquet file read back)."""
        v, d, m = (np.unique(df[c].to_numpy()) for c in ("speed_kmh", "diameter_mm", "order"))
        df = df.sort_values(["speed_kmh", "diameter_mm", "order"])
        shape = (v.size, d.size, m.size)
        if len(df) != np.prod(shape):
            from ..errors import UserInputError
            raise UserInputError("growth map", f"{len(df)} rows", f"a full speed x diameter x order grid {shape}")
        grid = {c: df[c].to_numpy().reshape(shape) for c in ("growth_per_10000km", "travel_rad_per_10000km",
                                                             "locked", "line_hz")}
        return cls(v.astype(float), d.astype(float), m.astype(np.int64), grid["growth_per_10000km"],
                   grid["travel_rad_per_10000km"], grid["locked"].astype(bool), grid["line_hz"][:, :, 0],
                   float(probe_um))

    def to_frame(self):
        import pandas as pd
        s, d, m = np.meshgrid(self.speed_kmh, self.diameter_mm, self.orders, indexing="ij")
        f2 = wheel.rotation_frequency(s / 3.6, d / 1e3)
        return pd.DataFrame({
            "speed_kmh": s.ravel(), "diameter_mm": d.ravel(), "order": m.ravel().astype(np.int16),
            "growth_per_10000km": self.growth_per_10000km.ravel(),
            "travel_rad_per_10000km": self.travel_rad_per_10000km.ravel(),
            "locked": self.locked.ravel(),
            "line_hz": np.repeat(self.line_hz[:, :, None], self.orders.size, axis=2).ravel(),
            "line_over_f2": (np.repeat(self.line_hz[:, :, None], self.orders.size, axis=2) / f2).ravel(),
        })


def growth_map(params, speeds_kmh, diameters_mm, n_orders: int = MAP_ORDERS, probe_um: float = 0.1,
               groups: int = 10, load_n=None, damping_ratio=None, numerics: GrowthNumerics | None = None,
               engine=None) -> GrowthMap:
    """Linear growth rate of orders 1..``n_orders`` on a round wheel at every speed × diameter."""
    from ..engine.taichi_engine import default_engine
    numerics = numerics or GrowthNumerics()
    engine = engine or default_engine(params)
    v = np.asarray(speeds_kmh, dtype=float)
    d = np.asarray(diameters_mm, dtype=float)
    vv, dd = (a.ravel() for a in np.meshgrid(v, d, indexing="ij"))
    cells = vv.size
    k = N_BINS
    batch = WheelBatch.from_values(params, speed_kmh=vv, diameter_m=dd / 1e3, load_n=load_n,
                                   damping_ratio=damping_ratio)
    round_dev = np.zeros((cells, k))
    # 1. round wheels: their line and vibration start the probe windows warm, of the right length
    scout = growth_window(engine, params, batch, round_dev, np.zeros(cells), "closed-loop", numerics)
    dyn = WheelDynamics.cold(cells)
    dyn.take(np.arange(cells), scout, numerics.kick_m)
    # 2. the round wheel again (the reference) and one probe per residue class, side by side
    orders = np.arange(1, n_orders + 1)
    phase = probe_phase(orders)
    probes = [np.zeros((cells, k))]
    for j in range(groups):
        c = np.zeros((cells, k // 2 + 1), dtype=complex)
        sel = orders[(orders - 1) % groups == j]
        c[:, sel] = 1e-6 * probe_um * phase[sel - 1]
        probes.append(from_coefficients(c, k))
    times = len(probes)
    big = batch.subset(np.tile(np.arange(cells), times))
    win = growth_window(engine, params, big, np.concatenate(probes), np.zeros(cells * times), "closed-loop",
                        numerics, dyn.tile(times))
    w = win.wear_m.reshape(times, cells, -1)
    rate = np.zeros((cells, n_orders), dtype=complex)
    locked = np.zeros((cells, n_orders), dtype=bool)
    f2 = wheel.rotation_frequency(batch.speed_m_s, batch.diameter_m)
    line = win.line_hz.reshape(times, cells)
    lock = win.locked.reshape(times, cells)
    for j in range(groups):
        sel = orders[(orders - 1) % groups == j]
        rate[:, sel - 1] = (w[j + 1][:, sel] - w[0][:, sel]) / (1e-6 * probe_um * phase[sel - 1])
        locked[:, sel - 1] = _locked_order(lock[j + 1], line[j + 1], f2)[:, None] == sel[None, :]
    per = 1e4 * wear.revolutions_per_km(batch.diameter_m)[:, None]
    shape = (v.size, d.size, n_orders)
    return GrowthMap(v, d, orders, (-rate.real * per).reshape(shape), (-rate.imag * per).reshape(shape),
                     locked.reshape(shape), scout.line_hz.reshape(v.size, d.size), probe_um)


def _locked_order(locked, line_hz, f2):
    """The order a locked line sits on, ``round(f1/f2)``; 0 where it is not locked."""
    with np.errstate(invalid="ignore"):
        return np.where(locked, np.rint(np.nan_to_num(line_hz / f2)), 0).astype(int)


def adler_lock_hz(params, speed_kmh, diameter_mm, order, amplitude_m, limit_cycle_m, load_n=None):
    """Adler's estimate of the lock range [Hz] of the limit cycle to an order-m profile,
    ``Δf = F / (2 m ω A) / 2π``: F the creep-force modulation the profile's load causes on the
    sliding branch, ``g(Vb) |ΔFz| / P0`` [N], m the modal mass, ω = 2π f_n, A the limit-cycle
    amplitude [m] (Adler 1946, Proc. IRE 34, 351)."""
    from ..physics import friction, vertical
    p = params
    p0 = p.wheel_load_n_default if load_n is None else load_n
    v = np.asarray(speed_kmh, dtype=float) / 3.6
    dfz = np.abs(vertical.load_transfer(p, order, v, np.asarray(diameter_mm) / 1e3, p0)) * np.asarray(amplitude_m)
    fm, fs = friction.friction_limits(p0, p.mu_static, p.mu_sliding, p.friction_load_factor)
    g = friction.stribeck_curve(v * p.slip_ratio, fm, fs, p.stribeck_speed_m_s, p.stribeck_exponent)
    omega = 2.0 * np.pi * p.natural_frequency_hz
    return g * dfz / p0 / (2.0 * p.modal_mass_kg * omega * np.asarray(limit_cycle_m)) / (2.0 * np.pi)


def lock_threshold_um(params, order: int, detuning_hz, amplitudes_um, diameter_mm: float = 920.0,
                      numerics: GrowthNumerics | None = None, engine=None):
    """Smallest order-``order`` profile amplitude [µm] that locks the limit cycle onto
    ``order · f2``, for each detuning ``f1 − order f2`` [Hz] (the speed is aimed at it), and
    Adler's estimate of it (:func:`adler_lock_hz`). Returns ``(measured, adler, detuning)``:
    the thresholds (NaN: no lock up to the largest amplitude), Adler's, and the detuning of
    the speeds simulated [Hz] (within a fraction of a hertz of the one asked for)."""
    from ..engine.taichi_engine import default_engine
    numerics = numerics or GrowthNumerics()
    engine = engine or default_engine(params)
    det = np.atleast_1d(np.asarray(detuning_hz, dtype=float))
    amps = np.sort(np.asarray(amplitudes_um, dtype=float))
    d = diameter_mm / 1e3
    speeds_m_s = np.pi * d * (params.natural_frequency_hz - det) / order      # first guess of f1
    k = N_BINS
    th = 2 * np.pi * (np.arange(k) + 0.5) / k

    def round_wheels(speeds):
        b = WheelBatch.from_values(params, speed_m_s=speeds, diameter_m=d)
        return b, growth_window(engine, params, b, np.zeros((det.size, k)), np.zeros(det.size), "closed-loop",
                                numerics)

    batch, scout = round_wheels(speeds_m_s)
    speeds_m_s = np.pi * d * (scout.line_hz - det) / order       # the line moves with the speed: aim again
    batch, scout = round_wheels(speeds_m_s)
    # the detuning of the speeds simulated (not the target: the line moved again)
    f2 = wheel.rotation_frequency(speeds_m_s, d)
    measured_det = scout.line_hz - order * f2
    dyn = WheelDynamics.cold(det.size)
    dyn.take(np.arange(det.size), scout, numerics.kick_m)
    big = batch.subset(np.repeat(np.arange(det.size), amps.size))
    prof = np.tile(1e-6 * amps[:, None] * np.cos(order * th)[None, :], (det.size, 1))
    win = growth_window(engine, params, big, prof, np.zeros(big.n_wheels), "closed-loop", numerics,
                        dyn.subset(np.repeat(np.arange(det.size), amps.size)))
    on = (_locked_order(win.locked, win.line_hz, np.repeat(f2, amps.size)) == order).reshape(det.size, amps.size)
    measured = np.where(on.any(axis=1), amps[np.argmax(on, axis=1)], np.nan)
    per_um = adler_lock_hz(params, speeds_m_s * 3.6, diameter_mm, order, 1e-6, scout.amplitude_m)
    return measured, np.abs(measured_det) / per_um, measured_det


def fastest_orders(gm) -> list[dict]:
    """The order that grows fastest in each (speed, diameter) cell of a growth map:
    ``speed_kmh``, ``diameter_mm``, ``fastest_order``, ``growth_per_10000km``, ``line_hz``."""
    best = []
    for i, v in enumerate(gm.speed_kmh):
        for j, d in enumerate(gm.diameter_mm):
            m = int(np.argmax(gm.growth_per_10000km[i, j]))
            best.append({"speed_kmh": float(v), "diameter_mm": float(d), "fastest_order": m + 1,
                         "growth_per_10000km": float(gm.growth_per_10000km[i, j, m]),
                         "line_hz": float(gm.line_hz[i, j])})
    return best
