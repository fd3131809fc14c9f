"""Which speeds grow which orders: the growth rate per order over speed × diameter × load × damping.

:func:`growth_map` / :func:`growth_maps` (``fleetwear growth-map``) by ``method`` "closed-loop"
(probe windows) or "linear" (the transfer functions); :func:`lock_threshold_um` against
:func:`adler_lock_hz`. Both methods, the probe by residue classes and the columns:
``docs/wear.md`` §10, "The analysis"; the lock threshold: §4.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.batch import WheelBatch
from ..physics import loop_gain, stability, wear, wheel
from ..growth.models import ClosedLoop
from ..growth.numerics import GrowthNumerics
from ..growth.window import WheelDynamics, from_coefficients, growth_window, probe_phase
from ..io.schema import N_PROFILE_BINS

MAP_ORDERS = 60
METHODS = ("closed-loop", "linear")


@dataclass
class GrowthMap:
    """Growth rates of orders 1..M over a speed × diameter grid (arrays (speeds, diameters, M))
    at one load and damping ratio."""

    speed_kmh: np.ndarray
    diameter_mm: np.ndarray
    orders: np.ndarray
    growth_per_10000km: np.ndarray     # −Re G per 10,000 km [-]: e-foldings of growth
    travel_rad_per_10000km: np.ndarray  # −Im G: how fast the order's pattern turns round the wheel
    locked: np.ndarray
    line_hz: np.ndarray                 # (speeds, diameters): f1 of the round wheel (NaN: stable)
    probe_um: float
    load_kn: float = float("nan")
    damping_ratio: float = float("nan")
    method: str = "closed-loop"
    self_excited: np.ndarray | None = None          # (speeds, diameters): steady sliding unstable
    vertical_growth_per_10000km: np.ndarray | None = None   # linear: the vertical path alone
    lateral_growth_per_10000km: np.ndarray | None = None    # linear: what the lateral dynamics add
    lock_hz_per_um: np.ndarray | None = None    # linear, self-excited: Adler's lock half-width per µm of the order
    limit_cycle_um: np.ndarray | None = None    # (speeds, diameters): amplitude of the lateral limit cycle [µm]
    locked_wear_um_per_10000km: np.ndarray | None = None    # (speeds, diameters) linear: the locked line's wear

    def __post_init__(self):
        shape = self.growth_per_10000km.shape
        if self.self_excited is None:
            self.self_excited = np.isfinite(self.line_hz)
        for name, sh in (("vertical_growth_per_10000km", shape), ("lateral_growth_per_10000km", shape),
                         ("lock_hz_per_um", shape), ("limit_cycle_um", shape[:2]),
                         ("locked_wear_um_per_10000km", shape[:2])):
            if getattr(self, name) is None:
                setattr(self, name, np.full(sh, np.nan))

    @classmethod
    def from_frame(cls, df, probe_um: float, load_kn=None, damping_ratio=None) -> "GrowthMap":
        """The map of :meth:`to_frame`'s table (a ``growth-map`` Parquet file read back); of a
        table over several loads or damping ratios, the one at ``load_kn`` and ``damping_ratio``
        (default: the first of each)."""
        from ..errors import UserInputError
        for col, want in (("load_kn", load_kn), ("damping_ratio", damping_ratio)):
            if col in df.columns:
                values = np.unique(df[col].to_numpy())
                pick = values[0] if want is None else want
                if not np.any(np.isclose(values, pick)):
                    raise UserInputError(col, want, f"one of the map's values {values.tolist()}")
                df = df[np.isclose(df[col].to_numpy(), pick)]
        v, d, m = (np.unique(df[c].to_numpy()) for c in ("speed_kmh", "diameter_mm", "order"))
        df = df.sort_values(["speed_kmh", "diameter_mm", "order"])
        shape = (v.size, d.size, m.size)
        if len(df) != np.prod(shape):
            raise UserInputError("growth map", f"{len(df)} rows", f"a full speed x diameter x order grid {shape}")
        cols = ["growth_per_10000km", "travel_rad_per_10000km", "locked", "line_hz"]
        extra = [c for c in ("self_excited", "vertical_growth_per_10000km", "lateral_growth_per_10000km",
                             "lock_hz_per_um", "limit_cycle_um", "locked_wear_um_per_10000km") if c in df.columns]
        grid = {c: df[c].to_numpy().reshape(shape) for c in cols + extra}
        first = df.iloc[0]
        return cls(v.astype(float), d.astype(float), m.astype(np.int64), grid["growth_per_10000km"],
                   grid["travel_rad_per_10000km"], grid["locked"].astype(bool), grid["line_hz"][:, :, 0],
                   float(probe_um), float(first.get("load_kn", np.nan)), float(first.get("damping_ratio", np.nan)),
                   str(first.get("method", "closed-loop")),
                   grid["self_excited"][:, :, 0].astype(bool) if "self_excited" in grid else None,
                   grid.get("vertical_growth_per_10000km"), grid.get("lateral_growth_per_10000km"),
                   grid.get("lock_hz_per_um"),
                   *(grid[c][:, :, 0] if c in grid else None for c in ("limit_cycle_um", "locked_wear_um_per_10000km")))

    def to_frame(self):
        import pandas as pd
        s, d, m = np.meshgrid(self.speed_kmh, self.diameter_mm, self.orders, indexing="ij")
        f2 = wheel.rotation_frequency(s / 3.6, d / 1e3)
        per_cell = (lambda a: np.repeat(np.asarray(a)[:, :, None], self.orders.size, axis=2).ravel())
        n = s.size
        return pd.DataFrame({
            "speed_kmh": s.ravel(), "diameter_mm": d.ravel(), "order": m.ravel().astype(np.int16),
            "growth_per_10000km": self.growth_per_10000km.ravel(),
            "travel_rad_per_10000km": self.travel_rad_per_10000km.ravel(),
            "locked": self.locked.ravel(),
            "line_hz": per_cell(self.line_hz),
            "line_over_f2": (per_cell(self.line_hz) / f2.ravel()),
            "load_kn": np.full(n, self.load_kn), "damping_ratio": np.full(n, self.damping_ratio),
            "method": np.full(n, self.method, dtype=object), "self_excited": per_cell(self.self_excited),
            "vertical_growth_per_10000km": self.vertical_growth_per_10000km.ravel(),
            "lateral_growth_per_10000km": self.lateral_growth_per_10000km.ravel(),
            "lock_hz_per_um": self.lock_hz_per_um.ravel(), "limit_cycle_um": per_cell(self.limit_cycle_um),
            "locked_wear_um_per_10000km": per_cell(self.locked_wear_um_per_10000km),
        })


@dataclass
class _Cells:
    """The flat cells of a grid (speed, diameter, load, damping), the speed varying slowest."""

    speed_kmh: np.ndarray
    diameter_mm: np.ndarray
    load_n: np.ndarray
    damping_ratio: np.ndarray
    axes: tuple          # (speeds [km/h], diameters [mm], loads [N], damping ratios), as given

    @classmethod
    def grid(cls, params, speeds_kmh, diameters_mm, loads_n=None, damping_ratios=None) -> "_Cells":
        axes = [np.atleast_1d(np.asarray(a, dtype=float)) for a in (
            speeds_kmh, diameters_mm, params.wheel_load_n_default if loads_n is None else loads_n,
            params.damping_ratio_default if damping_ratios is None else damping_ratios)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return cls(*(a.ravel() for a in mesh), tuple(axes))

    def split(self, flat):
        """(cells, ...) -> one (speeds, diameters, ...) array per (load, damping) pair, the
        load varying slowest (the order of :meth:`pairs`)."""
        s, d, nl, nx = (a.size for a in self.axes)
        a = np.asarray(flat).reshape((s, d, nl, nx) + np.shape(flat)[1:])
        return [a[:, :, i, j] for i in range(nl) for j in range(nx)]

    def pairs(self):
        """The (load [N], damping ratio) of each map, in :meth:`split`'s order."""
        return [(float(ld), float(xi)) for ld in self.axes[2] for xi in self.axes[3]]


def growth_maps(params, speeds_kmh, diameters_mm, loads_n=None, damping_ratios=None, method: str = "closed-loop",
                n_orders: int = MAP_ORDERS, probe_um: float = 0.1, groups: int = 10,
                numerics: GrowthNumerics | None = None, engine=None) -> list[GrowthMap]:
    """One :class:`GrowthMap` per (load [N], damping ratio) pair, each over speed × diameter, by
    ``method`` (:data:`METHODS`). The closed loop simulates every cell of every map in one batch."""
    if method not in METHODS:
        from ..errors import UserInputError
        raise UserInputError("method", method, f"one of {', '.join(METHODS)}")
    cells = _Cells.grid(params, speeds_kmh, diameters_mm, loads_n, damping_ratios)
    rates = (_linear_rates if method == "linear" else _closed_loop_rates)(
        params, cells, n_orders=n_orders, probe_um=probe_um, groups=groups, numerics=numerics, engine=engine)
    unstable = stability.growth_rate(params, cells.speed_kmh / 3.6, cells.load_n, cells.damping_ratio)[0] > 0
    per = 1e4 * wear.revolutions_per_km(cells.diameter_mm / 1e3)[:, None]
    parts = {k: cells.split(v) for k, v in (
        ("growth", -rates["gain"].real * per), ("travel", -rates["gain"].imag * per),
        ("vertical", -rates["vertical"].real * per), ("lateral", -rates["lateral"].real * per),
        ("locked", rates["locked"]), ("line", rates["line_hz"]), ("unstable", unstable),
        ("lock", rates["lock_hz_per_um"]), ("cycle", rates["limit_cycle_um"]),
        ("locked_wear", rates["locked_wear_um_per_10000km"]))}
    v, d = cells.axes[:2]
    orders = np.arange(1, n_orders + 1)
    return [GrowthMap(v, d, orders, parts["growth"][i], parts["travel"][i], parts["locked"][i], parts["line"][i],
                      probe_um if method == "closed-loop" else 0.0, ld / 1e3, xi, method, parts["unstable"][i],
                      parts["vertical"][i], parts["lateral"][i], parts["lock"][i], parts["cycle"][i],
                      parts["locked_wear"][i])
            for i, (ld, xi) in enumerate(cells.pairs())]


def growth_map(params, speeds_kmh, diameters_mm, n_orders: int = MAP_ORDERS, probe_um: float = 0.1,
               groups: int = 10, load_n=None, damping_ratio=None, numerics: GrowthNumerics | None = None,
               engine=None, method: str = "closed-loop") -> GrowthMap:
    """Growth rate of orders 1..``n_orders`` on a round wheel at every speed × diameter, at one
    load [N] and damping ratio (the preset's by default)."""
    return growth_maps(params, speeds_kmh, diameters_mm, load_n, damping_ratio, method, n_orders, probe_um, groups,
                       numerics, engine)[0]


def _linear_rates(params, cells: _Cells, n_orders: int, **_) -> dict:
    """The loop gain per cell and order from the transfer functions: about steady sliding where it
    is stable (:func:`fleetwear.physics.loop_gain.wear_loop_gain`), about the limit cycle by
    harmonic balance and Floquet where it is not (:mod:`fleetwear.physics.limit_cycle`), with the
    lock of Adler's reduction there; NaN where the balance finds no cycle."""
    from ..physics import limit_cycle
    col = (lambda a: np.asarray(a, dtype=float)[:, None])
    orders = np.arange(1, n_orders + 1)
    n = cells.speed_kmh.size
    speed = cells.speed_kmh / 3.6
    diam = cells.diameter_mm / 1e3
    g = loop_gain.wear_loop_gain(params, orders[None, :], col(speed), col(diam), col(cells.load_n),
                                 col(cells.damping_ratio))
    out = {"gain": g.gain, "vertical": g.vertical, "lateral": g.lateral,
           "locked": np.zeros((n, n_orders), dtype=bool), "line_hz": np.full(n, np.nan),
           "lock_hz_per_um": np.full((n, n_orders), np.nan), "limit_cycle_um": np.zeros(n),
           "locked_wear_um_per_10000km": np.full(n, np.nan)}
    unstable = stability.growth_rate(params, speed, cells.load_n, cells.damping_ratio)[0] > 0
    per = 1e4 * wear.revolutions_per_km(diam)
    kappa = wear.wear_depth_per_pass(1.0, params.wear_coefficient_kg_per_n_m, params.wear_density_kg_per_m3,
                                     params.wear_band_width_m)
    points = {}
    for i in np.flatnonzero(unstable):          # one cycle per (speed, load, damping): D enters only through mΩ
        points.setdefault((speed[i], cells.load_n[i], cells.damping_ratio[i]), []).append(i)
    for (v, load, xi), idx in points.items():
        cycle = limit_cycle.limit_cycle(params, v, load, xi)
        for key in ("gain", "vertical", "lateral"):
            out[key][idx] = np.nan
        if cycle is None:
            continue
        red = limit_cycle.phase_reduction(params, cycle, xi, v, load)
        for i in idx:
            sg = limit_cycle.self_excited_loop_gain(params, cycle, orders, v, diam[i], load, xi)
            out["gain"][i], out["vertical"][i], out["lateral"][i] = sg.gain, sg.vertical, sg.lateral
            out["lock_hz_per_um"][i] = limit_cycle.lock_range_hz_per_um(params, red, orders, v, diam[i], load)
            out["locked_wear_um_per_10000km"][i] = kappa * abs(red.wear_harmonic_n) * per[i] * 1e6
        out["line_hz"][idx] = cycle.frequency_hz
        out["limit_cycle_um"][idx] = cycle.amplitude_m * 1e6
    return out


def _closed_loop_rates(params, cells: _Cells, n_orders: int, probe_um: float, groups: int,
                       numerics: GrowthNumerics | None, engine) -> dict:
    """The closed loop's probe gains per cell and order (module docstring)."""
    from ..engine.taichi_engine import default_engine
    numerics = numerics or GrowthNumerics()
    engine = engine or default_engine(params)
    n = cells.speed_kmh.size
    k = N_PROFILE_BINS
    batch = WheelBatch.from_values(params, speed_kmh=cells.speed_kmh, diameter_m=cells.diameter_mm / 1e3,
                                   load_n=cells.load_n, damping_ratio=cells.damping_ratio)
    round_dev = np.zeros((n, k))
    # 1. round wheels: their line and vibration start the probe windows warm, of the right length
    scout = growth_window(engine, params, batch, round_dev, np.zeros(n), ClosedLoop(), numerics)
    dyn = WheelDynamics.cold(n)
    dyn.take(np.arange(n), scout, numerics.kick_m)
    # 2. the round wheel again (the reference) and one probe per residue class, side by side
    orders = np.arange(1, n_orders + 1)
    phase = probe_phase(orders)
    probes = [np.zeros((n, k))]
    for j in range(groups):
        c = np.zeros((n, k // 2 + 1), dtype=complex)
        sel = orders[(orders - 1) % groups == j]
        c[:, sel] = 1e-6 * probe_um * phase[sel - 1]
        probes.append(from_coefficients(c, k))
    times = len(probes)
    big = batch.subset(np.tile(np.arange(n), times))
    win = growth_window(engine, params, big, np.concatenate(probes), np.zeros(n * times), ClosedLoop(),
                        numerics, dyn.tile(times))
    w = win.wear_m.reshape(times, n, -1)
    rate = np.zeros((n, n_orders), dtype=complex)
    locked = np.zeros((n, n_orders), dtype=bool)
    f2 = wheel.rotation_frequency(batch.speed_m_s, batch.diameter_m)
    line = win.line_hz.reshape(times, n)
    lock = win.locked.reshape(times, n)
    for j in range(groups):
        sel = orders[(orders - 1) % groups == j]
        rate[:, sel - 1] = (w[j + 1][:, sel] - w[0][:, sel]) / (1e-6 * probe_um * phase[sel - 1])
        locked[:, sel - 1] = _locked_order(lock[j + 1], line[j + 1], f2)[:, None] == sel[None, :]
    nan = np.full((n, n_orders), np.nan, dtype=complex)
    return {"gain": rate, "vertical": nan, "lateral": nan, "locked": locked, "line_hz": scout.line_hz,
            "lock_hz_per_um": nan.real, "limit_cycle_um": scout.amplitude_m * 1e6,
            "locked_wear_um_per_10000km": np.full(n, np.nan)}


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
    k = N_PROFILE_BINS
    th = 2 * np.pi * (np.arange(k) + 0.5) / k

    def round_wheels(speeds):
        b = WheelBatch.from_values(params, speed_m_s=speeds, diameter_m=d)
        return b, growth_window(engine, params, b, np.zeros((det.size, k)), np.zeros(det.size), ClosedLoop(),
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
    win = growth_window(engine, params, big, prof, np.zeros(big.n_wheels), ClosedLoop(), numerics,
                        dyn.subset(np.repeat(np.arange(det.size), amps.size)))
    on = (_locked_order(win.locked, win.line_hz, np.repeat(f2, amps.size)) == order).reshape(det.size, amps.size)
    measured = np.where(on.any(axis=1), amps[np.argmax(on, axis=1)], np.nan)
    per_um = adler_lock_hz(params, speeds_m_s * 3.6, diameter_mm, order, 1e-6, scout.amplitude_m)
    return measured, np.abs(measured_det) / per_um, measured_det


def fastest_orders(gm) -> list[dict]:
    """The order that grows fastest in each (speed, diameter) cell of a growth map:
    ``speed_kmh``, ``diameter_mm``, ``fastest_order``, ``growth_per_10000km``, ``line_hz``, the
    map's ``load_kn`` and ``damping_ratio``, and ``self_excited`` (None and NaN where the map's
    method does not derive the cell: the linear method past the Hopf point)."""
    best = []
    for i, v in enumerate(gm.speed_kmh):
        for j, d in enumerate(gm.diameter_mm):
            rates = gm.growth_per_10000km[i, j]
            m = int(np.nanargmax(rates)) if np.isfinite(rates).any() else None   # NaN: not derived here
            best.append({"speed_kmh": float(v), "diameter_mm": float(d),
                         "fastest_order": None if m is None else m + 1,
                         "growth_per_10000km": float("nan") if m is None else float(rates[m]),
                         "line_hz": float(gm.line_hz[i, j]), "load_kn": gm.load_kn,
                         "damping_ratio": gm.damping_ratio, "self_excited": bool(gm.self_excited[i, j])})
    return best
