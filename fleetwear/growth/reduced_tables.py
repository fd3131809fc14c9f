"""The reduced growth model's tables (:mod:`fleetwear.growth.reduced`): per operating cell of a
lattice over speed, load and damping, the linear gains G(f), the mean wear per revolution, the
creep-reversal amplitudes and the describing function of the orders next to the line; built on
demand, cached by content hash, interpolated to each wheel's operating point."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.schema import N_PROFILE_BINS
from ..physics import limit_cycle, loop_gain, stability, wear, wheel
from .cache import cache_root, note_unkept
from .window import MAX_MARCHED_ORDER, WheelDynamics, from_coefficients, growth_window
TABLE_VERSION = 5
"""Bumped whenever what a cell table holds or how it is built changes (part of the cache key)."""


REFERENCE_DIAMETER_M = 0.875
"""The diameter the tables are computed on [m]: a mid-life wheel of Table 1's (the gains depend
on the diameter only through the frequency; the describing profiles' order is the line's there)."""


@dataclass(frozen=True)
class ReducedGrid:
    """The reduced model's table numerics: the lattice of operating cells and the tables' axes.

    Attributes
    ----------
    speed_step_kmh, load_step_n, damping_step : lattice spacing [km/h, N, -]; the load and
        damping lattices pass through the preset's defaults, the speed lattice through 0
    frequency_step_hz : spacing of G(f) [Hz], ``fine_step_hz`` within ``fine_band_hz`` of f1
        and its harmonics (the Floquet response is singular at every multiple of f1), and below
        ``low_band_hz`` (the vertical path's resonance near 50 Hz turns G's phase by π); within
        ``harmonic_gap_hz`` of 2 f1, 3 f1, ... G is bridged across (:func:`_linear_part`)
    max_frequency_hz : top of G(f) [Hz] (orders above it keep the top value)
    places : the places u of the describing function [-]: dense next to u = 0, where a small
        order already locks the line, and never an integer (there the free line itself sits on
        an order and every window reads as locked)
    amplitudes_um : amplitudes of the describing function [µm]
    describing_windows : windows per describing profile, the last one measured [-]
    balance_points : time points per period of the harmonic balance [-]
    """

    speed_step_kmh: float = 3.0
    load_step_n: float = 12e3
    damping_step: float = 0.012
    frequency_step_hz: float = 15.0
    fine_step_hz: float = 2.5
    fine_band_hz: float = 80.0
    low_band_hz: float = 150.0
    harmonic_gap_hz: float = 10.0
    max_frequency_hz: float = 4500.0
    places: tuple = (-0.97, -0.8, -0.6, -0.45, -0.3, -0.2, -0.12, -0.06, -0.02,
                     0.02, 0.06, 0.12, 0.2, 0.3, 0.45, 0.6, 0.8, 0.97)
    amplitudes_um: tuple = (0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 14.0)
    describing_windows: int = 3
    balance_points: int = 512


@dataclass
class CellTable:
    """One operating cell's tables (module docstring); arrays as built by :func:`build_cells`."""

    speed_m_s: float
    load_n: float
    damping_ratio: float
    excited: bool
    f1_hz: float
    mean_wear_m_per_rev: float
    frequency_hz: np.ndarray         # (F,) [Hz]
    gain: np.ndarray                 # (F,) complex [1/rev]
    reversal_per_m: np.ndarray       # (F,) |δẋ| / Vb per metre of the order [1/m] (0 where self-excited)
    place: np.ndarray                # (U,) u [-]
    amplitude_m: np.ndarray          # (A,) [m]
    growth_per_rev: np.ndarray       # (U, A) γ [1/rev] (zeros where stable)
    locked: np.ndarray               # (U, A) the single-order window locked the line

    ARRAYS = ("frequency_hz", "gain", "reversal_per_m", "place", "amplitude_m", "growth_per_rev", "locked")

    def save(self, path: Path) -> None:
        scalars = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in self.ARRAYS}
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, scalars=json.dumps(scalars), **{k: getattr(self, k) for k in self.ARRAYS})
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> "CellTable":
        with np.load(path) as z:
            return cls(**json.loads(str(z["scalars"])), **{k: z[k] for k in cls.ARRAYS})


def cache_dir() -> Path:
    """Where cell tables are kept: ``$FLEETWEAR_CACHE/reduced`` or ``~/.cache/fleetwear/reduced``
    (:func:`fleetwear.growth.cache.cache_root`)."""
    return cache_root() / "reduced"


def cell_key(params, grid: ReducedGrid, node) -> str:
    """Content hash of a cell: the parameters, the grid and the node (speed, load, damping)."""
    text = json.dumps([TABLE_VERSION, dataclasses.asdict(params), dataclasses.asdict(grid),
                       [round(float(x), 9) for x in node]], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _frequencies(grid: ReducedGrid, f1_hz) -> np.ndarray:
    coarse = np.concatenate([
        np.arange(grid.fine_step_hz, grid.low_band_hz, grid.fine_step_hz),
        np.arange(grid.low_band_hz, grid.max_frequency_hz + 0.5 * grid.frequency_step_hz, grid.frequency_step_hz)])
    if not np.isfinite(f1_hz):
        return coarse
    band = np.arange(-grid.fine_band_hz, grid.fine_band_hz + 1e-9, grid.fine_step_hz)
    fine = (np.arange(1, int(grid.max_frequency_hz // f1_hz) + 1)[:, None] * f1_hz + band).ravel()
    return np.unique(np.concatenate([coarse, fine[fine > 0]]))


def _linear_part(params, grid: ReducedGrid, node):
    """(excited, f1, mean wear per rev, frequencies, G(f)) of one cell (no time stepping)."""
    p = params
    v, load, xi = node
    kappa = wear.wear_depth_per_pass(1.0, p.wear_coefficient_kg_per_n_m, p.wear_density_kg_per_m3,
                                     p.wear_band_width_m)
    diameter = REFERENCE_DIAMETER_M      # any: G depends on the diameter only through f = m V/(π D)
    f2 = wheel.rotation_frequency(v, diameter)
    rate, _ = stability.growth_rate(p, v, load, xi)
    cycle = limit_cycle.limit_cycle(p, v, load, xi, points=grid.balance_points) if float(rate) > 0 else None
    if cycle is None:
        f = _frequencies(grid, np.nan)
        g = loop_gain.wear_loop_gain(p, f / f2, v, diameter, load, xi).gain
        steady = float(np.abs(loop_gain.linearise_sliding(p, v, load).creep_force_n))
        reversal = 1.0 / loop_gain.creep_reversal_amplitude_m(p, f / f2, v, diameter, load, xi)
        return False, np.nan, kappa * steady, f, np.asarray(g, dtype=complex), reversal
    f = _frequencies(grid, cycle.frequency_hz)
    g = np.asarray(limit_cycle.self_excited_loop_gain(p, cycle, f / f2, v, diameter, load, xi).gain, dtype=complex)
    # at k f1 (k >= 2) the response is singular as at f1 (the neutral phase), which the linear
    # gain cannot resolve and no describing function here covers: G is bridged across
    k = np.round(f / cycle.frequency_hz)
    gap = (k >= 2) & (np.abs(f - k * cycle.frequency_hz) < grid.harmonic_gap_hz)
    g[gap] = np.interp(f[gap], f[~gap], g[~gap].real) + 1j * np.interp(f[gap], f[~gap], g[~gap].imag)
    mean_wear = kappa * float(np.mean(limit_cycle.wear_measure_n(p, cycle, v)))
    return True, cycle.frequency_hz, mean_wear, f, g, np.zeros(f.size)


def _describing(params, grid: ReducedGrid, cells, engine, reference):
    """γ(u, a) (cells, U, A) and the lock flags of every excited cell of ``cells`` (list of dicts with node and
    f1), from one batch of the windows of ``reference`` (the closed loop) on single-order profiles."""
    from ..engine.batch import WheelBatch
    from .numerics import GrowthNumerics
    place = np.asarray(grid.places, dtype=float)
    amp = np.asarray(grid.amplitudes_um, dtype=float) * 1e-6
    rows = []
    for c in cells:
        v, load, xi = c["node"]
        n = int(round(c["f1"] * np.pi * REFERENCE_DIAMETER_M / v))     # the order at the line mid-life
        for u in place:
            d = (n + u) * v / (np.pi * c["f1"])              # there f1/f2 = n + u
            for a in amp:
                rows.append((v, load, xi, d, n, a))
    rows = np.array(rows)
    k = rows.shape[0]
    bins = N_PROFILE_BINS
    coeffs = np.zeros((k, bins // 2 + 1), dtype=complex)
    coeffs[np.arange(k), rows[:, 4].astype(int)] = rows[:, 5]
    dev = from_coefficients(coeffs, bins)
    batch = WheelBatch.from_values(params, speed_m_s=rows[:, 0], load_n=rows[:, 1], damping_ratio=rows[:, 2],
                                   diameter_m=rows[:, 3])
    numerics, dyn = GrowthNumerics(), WheelDynamics.cold(k)
    theta = np.zeros(k)
    for _ in range(grid.describing_windows):
        win = growth_window(engine, params, batch, dev, theta, reference, numerics, dyn)
        dyn.take(np.arange(k), win, numerics.kick_m)
        theta = np.mod(theta + win.end_state.theta_rad[:k], 2.0 * np.pi)     # the next window goes on from there
    w = win.wear_m[np.arange(k), rows[:, 4].astype(int)]
    growth = (-np.real(w) / rows[:, 5]).reshape(len(cells), place.size, amp.size)
    return growth, np.asarray(win.locked, dtype=bool).reshape(len(cells), place.size, amp.size)


def build_cells(params, grid: ReducedGrid, nodes, reference, engine=None) -> list[CellTable]:
    """The :class:`CellTable` of every node (speed [m/s], load [N], damping [-]) of ``nodes``: the
    linear part per cell, the describing functions of all excited cells in one engine batch of
    the ``reference`` model's windows (:class:`~fleetwear.growth.models.ClosedLoop`)."""
    parts = [_linear_part(params, grid, node) for node in nodes]
    excited = [i for i, part in enumerate(parts) if part[0]]
    place = np.asarray(grid.places, dtype=float)
    amp = np.asarray(grid.amplitudes_um, dtype=float) * 1e-6
    growth = np.zeros((len(nodes), place.size, amp.size))
    locked = np.zeros((len(nodes), place.size, amp.size), dtype=bool)
    if excited:
        if engine is None:
            from ..engine.taichi_engine import default_engine
            engine = default_engine(params)
        g, lk = _describing(params, grid, [{"node": nodes[i], "f1": parts[i][1]} for i in excited], engine,
                                reference)
        growth[excited], locked[excited] = g, lk
    return [CellTable(float(node[0]), float(node[1]), float(node[2]), bool(part[0]), float(part[1]), float(part[2]),
                      part[3], part[4], part[5], place, amp, growth[i], locked[i])
            for i, (node, part) in enumerate(zip(nodes, parts))]


@dataclass
class ReducedTables:
    """The cell tables of one parameter set, built on demand and kept by content hash."""

    params: object
    reference: object                 # the model whose windows give the describing functions
    grid: ReducedGrid = field(default_factory=ReducedGrid)
    cells: dict = field(default_factory=dict)
    built: int = 0                    # cells built by this object (not read from the cache)

    def lattice(self, speed_m_s, load_n, damping_ratio):
        """Per wheel: the 8 corner nodes (n, 8, 3) and their trilinear weights (n, 8)."""
        p, g = self.params, self.grid
        axes = [(np.asarray(speed_m_s) * 3.6, 0.0, g.speed_step_kmh),
                (np.asarray(load_n), p.wheel_load_n_default, g.load_step_n),
                (np.asarray(damping_ratio), p.damping_ratio_default, g.damping_step)]
        lo, frac = [], []
        for x, origin, step in axes:
            s = (np.asarray(x, dtype=float) - origin) / step
            base = np.floor(s)
            lo.append(origin + base * step)
            frac.append(s - base)
        corners, weights = [], []
        for bits in np.ndindex(2, 2, 2):
            node = [lo[j] + bits[j] * axes[j][2] for j in range(3)]
            corners.append(np.stack([node[0] / 3.6, node[1], node[2]], axis=-1))
            weights.append(np.prod([frac[j] if bits[j] else 1.0 - frac[j] for j in range(3)], axis=0))
        return np.stack(corners, axis=1), np.stack(weights, axis=1)

    def ensure(self, nodes, engine=None) -> list[CellTable]:
        """The tables of ``nodes`` (m, 3), building (and caching) those not yet known."""
        keys = [cell_key(self.params, self.grid, node) for node in nodes]
        folder = cache_dir()
        missing = []
        for key, node in zip(keys, nodes):
            if key in self.cells:
                continue
            path = folder / f"{key}.npz"
            try:
                self.cells[key] = CellTable.load(path)
            except (OSError, ValueError, KeyError):
                missing.append((key, node))
        if missing:
            built = build_cells(self.params, self.grid, [node for _, node in missing], self.reference, engine)
            for (key, _), cell in zip(missing, built):
                self.cells[key] = cell
                try:
                    folder.mkdir(parents=True, exist_ok=True)
                    cell.save(folder / f"{key}.npz")
                except OSError as exc:
                    note_unkept(folder, exc)      # a read-only cache only costs a rebuild
            self.built += len(built)
        return [self.cells[key] for key in keys]

    def at(self, batch, engine=None) -> "WheelTables":
        """Every wheel's interpolated tables at its operating point (module docstring)."""
        corners, weights = self.lattice(batch.speed_m_s, batch.load_n, batch.damping_ratio)
        # a corner of weight 0 (a wheel on a lattice plane) is never built: corner 0 stands in
        corners = np.where((weights > 0)[..., None], corners, corners[:, :1])
        flat = corners.reshape(-1, 3)
        unique, inverse = np.unique(np.round(flat, 9), axis=0, return_inverse=True)
        tables = self.ensure(unique, engine)
        inverse = inverse.reshape(corners.shape[:2])
        n = batch.n_wheels
        own = stability.growth_rate(self.params, batch.speed_m_s, batch.load_n, batch.damping_ratio)[0] > 0
        cell_excited = np.array([t.excited for t in tables])[inverse]
        w = np.where(cell_excited == own[:, None], weights, 0.0)
        nearest = np.argmax(np.where(cell_excited == own[:, None], weights + 1.0, weights), axis=1)
        none = w.sum(axis=1) <= 0      # no corner on the wheel's side: the nearest one alone
        w[none] = 0.0
        w[none, nearest[none]] = 1.0
        w = w / w.sum(axis=1, keepdims=True)
        orders = np.arange(1, MAX_MARCHED_ORDER + 1)
        f2 = wheel.rotation_frequency(batch.speed_m_s, batch.diameter_m)
        f_orders = orders[None, :] * f2[:, None]
        out = WheelTables(own.copy(), np.zeros(n), np.zeros(n), np.zeros((n, orders.size), dtype=complex),
                          np.zeros((n, orders.size)), tables[0].place, tables[0].amplitude_m, np.zeros((n,) + tables[0].growth_per_rev.shape),
                          np.zeros((n,) + tables[0].locked.shape))
        for c, t in enumerate(tables):
            wc = np.where(inverse == c, w, 0.0).sum(axis=1)
            sel = np.flatnonzero(wc > 0)
            if sel.size == 0:
                continue
            wk = wc[sel]
            fq = f_orders[sel]
            g = np.interp(fq, t.frequency_hz, t.gain.real) + 1j * np.interp(fq, t.frequency_hz, t.gain.imag)
            out.gain[sel] += wk[:, None] * g
            out.reversal_per_m[sel] += wk[:, None] * np.interp(fq, t.frequency_hz, t.reversal_per_m)
            out.mean_wear_m_per_rev[sel] += wk * t.mean_wear_m_per_rev
            out.f1_hz[sel] += wk * (t.f1_hz if t.excited else 0.0)
            out.growth_per_rev[sel] += wk[:, None, None] * t.growth_per_rev
            out.locked[sel] += wk[:, None, None] * t.locked
        out.f1_hz[~own] = np.nan
        return out


@dataclass
class WheelTables:
    """The tables interpolated to each wheel's operating point ((n, ...) arrays)."""

    excited: np.ndarray
    f1_hz: np.ndarray
    mean_wear_m_per_rev: np.ndarray
    gain: np.ndarray                   # (n, M) G of orders 1..M [1/rev]
    reversal_per_m: np.ndarray         # (n, M) 1 / creep-reversal amplitude [1/m] (0: none)
    place: np.ndarray
    amplitude_m: np.ndarray
    growth_per_rev: np.ndarray         # (n, U, A)
    locked: np.ndarray                 # (n, U, A) in [0, 1]

    def subset(self, index) -> "WheelTables":
        """The wheels ``index`` (the tables' axes ``place`` and ``amplitude_m`` are shared)."""
        shared = ("place", "amplitude_m")
        return WheelTables(**{f.name: getattr(self, f.name) if f.name in shared else getattr(self, f.name)[index]
                              for f in dataclasses.fields(self)})

    def along_place(self, table, u):
        """``table`` (n, U, A) interpolated at each wheel's u (n,): (n, A)."""
        return interp_rows(table, self.place, u)


def interp_rows(table, grid, x):
    """Row i of ``table`` (n, K, ...) interpolated linearly on ``grid`` (K,) at x[i], held at the ends."""
    s = np.clip(np.searchsorted(grid, x) - 1, 0, grid.size - 2)
    f = np.clip((x - grid[s]) / (grid[s + 1] - grid[s]), 0.0, 1.0)
    f = f.reshape(f.shape + (1,) * (table.ndim - 2))
    rows = np.arange(x.size)
    return (1.0 - f) * table[rows, s] + f * table[rows, s + 1]
