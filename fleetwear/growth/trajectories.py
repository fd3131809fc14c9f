"""The closed loop's own trajectories per operating node, kept as tables: what the
``"trajectory-tables"`` growth model (:mod:`fleetwear.growth.table_model`) reads.

A node is a route's speed process, a diameter at reprofiling, a load, a damping ratio and a
realization (:class:`Node`). Its trajectory is the closed loop (:func:`fleetwear.growth.march.advance`)
run from a residual roughness through the route's speed process, one mileage step after the
other (:func:`build_trajectories`); each node's table is kept by content hash in the cache
(:class:`TrajectoryCache`). What a node holds, the lattice and the picks: ``docs/wear.md`` §13.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..streams import uniforms
from .cache import cache_root, note_unkept
from .window import MAX_MARCHED_ORDER

TABLE_VERSION = 1
"""Bumped whenever what a node's table holds or how it is built changes (part of the cache key)."""

TABLE_SEED = 0
"""The key of every draw of a node's trajectory (its speeds, its residual roughness): the tables
do not depend on ``run.seed``, so that runs of other seeds share them (the run's own draws, which
node a wheel follows and its starting age, are keyed on ``run.seed``)."""

SPEED_SCATTER_LIMIT_SD = 3.0
"""A speed process's normal scatter is truncated at this many ``sd_kmh`` (as the fleet's)."""

MIN_SPEED_KMH = 1.0
"""A drawn speed is at least this [km/h] (as the fleet's)."""


@dataclass(frozen=True)
class SpeedProcess:
    """A route's speed process: per ``hold_km`` of distance a cruise speed drawn with the
    distance ``shares``, plus a normal scatter of ``sd_kmh`` truncated at
    :data:`SPEED_SCATTER_LIMIT_SD` sd (the fleet's ``draw_step_speeds``, ``docs/config.md``)."""

    speeds_kmh: tuple
    shares: tuple
    sd_kmh: float
    hold_km: float

    def key(self) -> list:
        return [list(map(float, self.speeds_kmh)), list(map(float, self.shares)), float(self.sd_kmh),
                float(self.hold_km)]

    def speeds(self, u_cruise, u_scatter) -> np.ndarray:
        """Speeds [km/h] from two uniforms per draw (any shape): the cruise speed whose cumulative
        share first exceeds ``u_cruise``, plus the scatter at the quantile ``u_scatter``."""
        from scipy.special import ndtr, ndtri
        cum = np.cumsum(self.shares)
        cum[-1] = 1.0
        idx = np.minimum(np.searchsorted(cum, u_cruise, side="right"), len(cum) - 1)
        cruise = np.asarray(self.speeds_kmh, dtype=float)[idx]
        p_lo = float(ndtr(-SPEED_SCATTER_LIMIT_SD))
        z = ndtri(p_lo + (1.0 - 2.0 * p_lo) * np.asarray(u_scatter, dtype=float))
        return np.maximum(cruise + self.sd_kmh * z, MIN_SPEED_KMH)


@dataclass(frozen=True)
class TrajectoryGrid:
    """The lattice of nodes a wheel's cycle is picked from, and the tables' length.

    Attributes
    ----------
    diameter_step_mm : spacing of the diameters at reprofiling [mm] (the lattice passes through 0;
        10 mm moves f1/f2 by about 0.2 at 300 km/h, as a speed scatter of 3 km/h does)
    realizations : trajectories per node, each with its own speed draws and its residual roughness
        at a stratified quantile of the config's [-]
    length_km : distance since reprofiling a table covers [km]; past it a wheel keeps the last
        state and wears at the last step's rate

    The load and damping axes have three nodes each, a distribution's mean and the mean ± twice
    its standard deviation (:func:`fleetwear.fleet.run.tables.axis_nodes`).
    """

    diameter_step_mm: float = 10.0
    realizations: int = 1
    length_km: float = 300_000.0


@dataclass(frozen=True)
class Node:
    """One trajectory: the route's speed process, the diameter at reprofiling [mm], the load [N],
    the damping ratio [-], the realization and its residual roughness rms [µm]."""

    process: SpeedProcess
    diameter_mm: float
    load_n: float
    damping_ratio: float
    realization: int
    residual_rms_um: float

    def words(self) -> list:
        return [self.process.key(), round(self.diameter_mm, 6), round(self.load_n, 3), round(self.damping_ratio, 9),
                int(self.realization), round(self.residual_rms_um, 12)]


@dataclass
class Trajectory:
    """A node's table: its closed-loop trajectory after 0 .. K mileage steps of ``step_km``.

    Attributes
    ----------
    coeffs : (K+1, M) complex order coefficients of orders 1..M of the profile [m] (row 0: the residual)
    diameter_m : (K+1,) mean diameter [m]
    speed_kmh : (K,) the speed of each step [km/h]
    self_excited, locked : (K,) the step's last window's verdicts
    line_hz : (K,) its creep-force line [Hz] (NaN where not self-excited)
    """

    step_km: float
    coeffs: np.ndarray
    diameter_m: np.ndarray
    speed_kmh: np.ndarray
    self_excited: np.ndarray
    locked: np.ndarray
    line_hz: np.ndarray

    ARRAYS = ("coeffs", "diameter_m", "speed_kmh", "self_excited", "locked", "line_hz")

    def save(self, path: Path) -> None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, step_km=np.float64(self.step_km), **{k: getattr(self, k) for k in self.ARRAYS})
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> "Trajectory":
        with np.load(path, allow_pickle=False) as z:
            return cls(float(z["step_km"]), **{k: z[k] for k in cls.ARRAYS})


def node_key(params, numerics, feedback: bool, node: Node, step_km: float, n_steps: int, n_bins: int) -> str:
    """Content hash of a node's table: everything that decides its trajectory."""
    text = json.dumps([TABLE_VERSION, TABLE_SEED, dataclasses.asdict(params), dataclasses.asdict(numerics),
                       bool(feedback), node.words(), float(step_km), int(n_steps), int(n_bins)],
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def node_draw_key(node: Node) -> int:
    """A 62-bit integer naming the node among the draws of :data:`TABLE_SEED` (its speeds, its roughness)."""
    digest = hashlib.sha256(json.dumps(node.words(), default=str).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 2


def node_speeds(nodes, step_km: float, n_steps: int) -> np.ndarray:
    """Each node's speed [km/h] in steps 0 .. n_steps − 1, (n_steps, n): its process drawn per
    ``hold_km`` period, keyed on (:data:`TABLE_SEED`, the node)."""
    keys = np.array([node_draw_key(nd) for nd in nodes], dtype=np.int64)
    out = np.empty((n_steps, len(nodes)))
    for j, nd in enumerate(nodes):
        hold = float(nd.process.hold_km)
        period = np.floor(np.arange(n_steps) * float(step_km) / hold + 1e-9).astype(np.int64)
        out[:, j] = nd.process.speeds(uniforms(TABLE_SEED, "table_speed_cruise", keys[j], period),
                                      uniforms(TABLE_SEED, "table_speed_scatter", keys[j], period))
    return out


def node_roughness(nodes, n_bins: int) -> np.ndarray:
    """Each node's residual roughness [m], (n, n_bins): its rms over orders 1..M, phases keyed on
    (:data:`TABLE_SEED`, the node, the order)."""
    from .profiles import roughness_from_phases, roughness_orders
    keys = np.array([node_draw_key(nd) for nd in nodes], dtype=np.int64)
    n_orders = roughness_orders(n_bins)
    orders = np.arange(1, n_orders + 1, dtype=np.int64)
    phases = 2.0 * np.pi * uniforms(TABLE_SEED, "table_residual_phase", keys[:, None], orders[None, :])
    rms = np.array([nd.residual_rms_um for nd in nodes], dtype=float)
    return roughness_from_phases(rms, phases.reshape(len(nodes), n_orders), n_bins).reshape(len(nodes), -1)


def build_trajectories(params, reference, nodes, step_km: float, n_steps: int, numerics=None, feedback: bool = True,
                       engine=None, n_bins: int | None = None, progress=None) -> list[Trajectory]:
    """The ``reference`` model's (:class:`~fleetwear.growth.models.ClosedLoop`) trajectory of every
    node of ``nodes``, all marched in one batch: from its
    residual roughness (:func:`node_roughness`) at its diameter, load and damping, through its
    speeds (:func:`node_speeds`), ``n_steps`` steps of ``step_km`` [km]. The step control keeps what
    it learnt while a node's speed stays, as in a fleet run. ``progress(steps_done)`` is called
    after each step."""
    from ..engine.batch import WheelBatch
    from ..io.schema import N_PROFILE_BINS
    from .march import SubstepMemory, advance
    from .numerics import GrowthNumerics
    from .profiles import WheelProfiles
    from .window import WheelDynamics, order_coefficients
    bins = N_PROFILE_BINS if n_bins is None else int(n_bins)
    numerics = numerics or GrowthNumerics()
    n = len(nodes)
    if engine is None:
        from ..engine.taichi_engine import default_engine
        engine = default_engine(params)
    top = MAX_MARCHED_ORDER + 1
    speeds = node_speeds(nodes, step_km, n_steps)
    load = np.array([nd.load_n for nd in nodes], dtype=float)
    damping = np.array([nd.damping_ratio for nd in nodes], dtype=float)
    profiles = WheelProfiles(np.array([nd.diameter_mm for nd in nodes], dtype=float) * 1e-3,
                             node_roughness(nodes, bins))
    coeffs = np.zeros((n_steps + 1, n, top - 1), dtype=np.complex64)
    diameter = np.zeros((n_steps + 1, n))
    excited = np.zeros((n_steps, n), dtype=bool)
    locked = np.zeros((n_steps, n), dtype=bool)
    line = np.full((n_steps, n), np.nan, dtype=np.float32)
    coeffs[0] = order_coefficients(profiles.deviation_m)[:, 1:top]
    diameter[0] = profiles.diameter_m
    theta, dynamics, memory = np.zeros(n), WheelDynamics.cold(n), SubstepMemory.empty(n)
    last = np.full(n, np.nan)
    for k in range(n_steps):
        memory.valid &= speeds[k] == last
        last = speeds[k].copy()
        batch = profiles.batch_at_diameters(WheelBatch.from_values(params, speed_kmh=speeds[k], load_n=load,
                                                                   damping_ratio=damping))
        out = advance(engine, params, batch, profiles, theta, np.full(n, float(step_km)), reference, numerics,
                      dynamics, feedback=feedback, memory=memory)
        coeffs[k + 1] = order_coefficients(profiles.deviation_m)[:, 1:top]
        diameter[k + 1] = profiles.diameter_m
        excited[k], locked[k], line[k] = out.self_excited, out.locked, out.line_hz
        if progress is not None:
            progress(k + 1)
    return [Trajectory(float(step_km), coeffs[:, j], diameter[:, j], speeds[:, j], excited[:, j], locked[:, j],
                       line[:, j]) for j in range(n)]


def cache_dir() -> Path:
    """Where node tables are kept: ``$FLEETWEAR_CACHE/trajectories`` or ``~/.cache/fleetwear/trajectories``
    (:func:`fleetwear.growth.cache.cache_root`)."""
    return cache_root() / "trajectories"


@dataclass
class TrajectoryCache:
    """The node tables of one parameter set and numerics, built on demand and kept by content hash.

    ``ensure(nodes)`` returns the tables of ``nodes``, building those neither in memory nor in the
    cache folder in one batch (:func:`build_trajectories`); ``built`` counts the nodes this object
    built, ``build_wheel_steps`` the closed-loop wheel-steps they took.
    """

    params: object
    step_km: float
    n_steps: int
    reference: object = None          # the model whose trajectories the tables hold (the closed loop)
    numerics: object = None
    feedback: bool = True
    n_bins: int = 512
    tables: dict = dataclasses.field(default_factory=dict)
    built: int = 0
    build_wheel_steps: int = 0

    def key(self, node: Node) -> str:
        from .numerics import GrowthNumerics
        return node_key(self.params, self.numerics or GrowthNumerics(), self.feedback, node, self.step_km,
                        self.n_steps, self.n_bins)

    def missing(self, nodes) -> list[Node]:
        """The nodes of ``nodes`` whose tables are neither in memory nor in the cache (loading those that are)."""
        folder = cache_dir()
        out, seen = [], set()
        for nd in nodes:
            key = self.key(nd)
            if key in self.tables or key in seen:
                continue
            try:
                self.tables[key] = Trajectory.load(folder / f"{key}.npz")
            except (OSError, ValueError, KeyError):
                out.append(nd)
                seen.add(key)
        return out

    def ensure(self, nodes, engine=None, progress=None) -> list[Trajectory]:
        """The tables of ``nodes`` (building and caching the missing ones)."""
        todo = self.missing(nodes)
        if todo:
            built = build_trajectories(self.params, self.reference, todo, self.step_km, self.n_steps, self.numerics,
                                       self.feedback, engine, self.n_bins, progress)
            self.add(todo, built)
        return [self.tables[self.key(nd)] for nd in nodes]

    def add(self, nodes, tables) -> None:
        """Keep the built ``tables`` of ``nodes`` in memory and in the cache folder."""
        folder = cache_dir()
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            note_unkept(folder, exc)           # an unwritable cache only costs a rebuild
            folder = None
        for nd, tab in zip(nodes, tables):
            key = self.key(nd)
            self.tables[key] = tab
            if folder is not None:
                try:
                    tab.save(folder / f"{key}.npz")
                except OSError as exc:
                    note_unkept(folder, exc)
        self.built += len(nodes)
        self.build_wheel_steps += len(nodes) * self.n_steps
