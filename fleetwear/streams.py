"""Counter-based random numbers keyed on (seed, stream, wheel or trainset id, step, ...).

Every random number of a fleet run is a pure function of its key, so a wheel's draws do not
depend on its shard, worker or batch. :func:`uniforms` of a stream of :data:`STREAMS`,
:func:`hash_words` (the SplitMix64 finaliser chained over the key). The keys, the generator and
its cost: ``docs/scale-out.md``, "Why the rows do not depend on the split".
"""
from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_BELOW_ONE = float(np.nextafter(1.0, 0.0))
_U53 = 2.0 ** -53

STREAMS = {
    "route": 1,            # per trainset: the random order of the route apportioning
    "daily_km": 2,         # per trainset
    "diameter": 3,         # per wheel: the initial diameter
    "load": 4,             # per wheel
    "damping": 5,          # per wheel
    "speed_cruise": 6,     # per trainset and step: which cruise speed of the route
    "speed_scatter": 7,    # per trainset and step: the normal scatter around it
    "residual_rms": 8,     # per wheel and step: rms of the residual profile of a maintained wheel
    "residual_phase": 9,   # per wheel, step and order: phase of the residual profile
    "initial_rms": 10,     # per wheel: rms of the roughness a wheel starts a run (or evolve) with
    "initial_phase": 11,   # per wheel and order: its phases
    "table_speed_cruise": 12,    # per trajectory node and speed period: its cruise speed (growth.trajectories)
    "table_speed_scatter": 13,   # per trajectory node and speed period: the scatter around it
    "table_residual_phase": 14,  # per trajectory node and order: the phases of its residual roughness
    "table_pick": 15,            # per wheel, cycle and axis: which lattice node a wheel's cycle follows
    "initial_age": 16,           # per wheel: the distance since its last reprofiling at the run's start
    "audit": 17,                 # per run: the offset of the wheels an audit re-runs with the closed loop
}
"""Stream constants: the second word of every key (after the seed)."""


def _mix(x: np.ndarray) -> np.ndarray:
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def hash_words(*words) -> np.ndarray:
    """64-bit hashes of keys given word by word (each an int or an integer array;
    arrays broadcast). Returns a uint64 array of the broadcast shape (at least 1-d)."""
    arrays = [np.atleast_1d(np.asarray(w)).astype(np.int64).astype(np.uint64) for w in words]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    h = np.zeros(shape, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for a in arrays:
            h = _mix(h + _GOLDEN * (a + np.uint64(1)))
    return h


def uniforms(seed: int, stream: str, *ids) -> np.ndarray:
    """Uniforms in the open interval (0, 1), one per broadcast element of ``ids``.

    Parameters
    ----------
    seed : int
        ``run.seed`` (>= 0).
    stream : str
        A key of :data:`STREAMS` (what is drawn).
    *ids : int or integer array_like
        The rest of the key, e.g. ``(wheel_id,)`` or ``(trainset, step)`` or
        ``(wheel_id[:, None], step, order[None, :])``.

    The 53 high bits of the hash give ``(k + 0.5) 2^-53``, never 0; for the one k = 2^53 - 1,
    whose k + 0.5 rounds up to 2^53, the largest double below 1 instead: never exactly 1 either,
    so an inverse CDF of it is always finite (every other draw unchanged).
    """
    return unit_interval(hash_words(int(seed), STREAMS[stream], *ids))


def unit_interval(h) -> np.ndarray:
    """64-bit hashes ``h`` (uint64) as uniforms in (0, 1) (:func:`uniforms`)."""
    return np.minimum(((np.asarray(h, dtype=np.uint64) >> np.uint64(11)).astype(np.float64) + 0.5) * _U53,
                      _BELOW_ONE)
