"""The peers of the Taichi engine: SciPy's Radau at the reference and at equal accuracy, and
the Numba twin of the scheme (:mod:`fleetwear.engine.numba_peer`)."""
from __future__ import annotations

import numpy as np

from .common import alternate, rounded, timed_fleet

#: rtols tried for the Radau of equal accuracy, loosest first: the first whose amplitude error
#: on the accuracy sample is at most Taichi's is taken
MATCHED_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
#: Numba layouts timed: 1 wheel per ``prange`` iteration (the plain twin), and blocks of 16
#: wheels with the lane loop inside the time loop (the Taichi kernel's layout)
NUMBA_LANES = (1, 16)


def amplitude_error(result, reference) -> float:
    """Largest relative error of the limit-cycle amplitude against the reference [-]."""
    return float(np.max(np.abs(result.amplitude_m / reference.amplitude_m - 1.0)))


def matched_rtol(params, dt_s, batch, state, duration_s, reference, target, rtols=MATCHED_RTOLS):
    """The loosest rtol of ``rtols`` (loosest first) whose Radau amplitude error against
    ``reference`` on ``batch`` is at most ``target`` [-].

    Returns ``(rtol, error, scan)``, ``scan`` listing every rtol tried with its error; when
    none qualifies, the tightest is returned (the caller sees its error exceed the target).
    """
    from ..engine.scipy_reference import RadauReference
    scan, err = [], np.inf
    for rtol in rtols:
        err = amplitude_error(RadauReference(params, dt_s=dt_s, rtol=rtol).run(batch, state, duration_s), reference)
        scan.append({"rtol": rtol, "max_rel_error": rounded(err, 3)})
        if err <= target:
            return rtol, err, scan
    return rtols[-1], err, scan


def radau_rates(params, dt_s, rtols: dict, n_wheels, duration_s, repeats) -> dict:
    """Radau throughput at each rtol of ``rtols`` (name → rtol) [wheel-s/s]: one wheel per
    solve, as it would be used on its own, on ``n_wheels`` wheels of the timed fleet; for
    each wheel the rtols alternate, the best of ``repeats`` counts, and the wheels' times add."""
    from ..engine.scipy_reference import RadauReference
    batch, state = timed_fleet(params, max(n_wheels, 1) * 8)
    pick = np.linspace(1, batch.n_wheels - 2, max(n_wheels, 1)).astype(int)
    solvers = {k: RadauReference(params, dt_s=dt_s, rtol=r) for k, r in rtols.items()}
    wall = dict.fromkeys(rtols, 0.0)
    for i in pick:
        b, s = batch.subset([i]), state.subset([i])
        best = alternate({k: (lambda r=r: r.run(b, s, duration_s)) for k, r in solvers.items()},
                         {k: (repeats if isinstance(repeats, int) else repeats[k]) for k in solvers})
        for k in wall:
            wall[k] += best[k]
    return {k: len(pick) * duration_s / w for k, w in wall.items()}


def numba_label(lanes) -> str:
    """Engine name of a Numba layout in the JSON: ``numba`` (plain twin) or ``numba_blocked``."""
    return "numba" if int(lanes) == 1 else "numba_blocked"


def numba_engines(params, dt_s, lanes, batch, state, threads=None):
    """The Numba twins of ``lanes`` (:data:`NUMBA_LANES`) compiled on ``(batch, state)`` (a
    short window), with Numba at ``threads`` (default: all of its pool).

    Returns ``(engines, compile_s)``: name → :class:`~fleetwear.engine.numba_peer.NumbaPeer`
    and name → the first call's wall time [s] (Numba's JIT compile, once per process); both
    empty without Numba.
    """
    from ..engine import numba_peer
    if not numba_peer.numba_available():
        return {}, {}
    if threads is not None:
        numba_peer.set_threads(min(int(threads), numba_peer.max_threads()))
    engines, compile_s = {}, {}
    for lanes_ in lanes:
        name = numba_label(lanes_)
        engines[name] = numba_peer.NumbaPeer(params, dt_s=dt_s, lanes=lanes_)
        compile_s[name] = engines[name].warm_up(batch, state)
    return engines, compile_s


def numba_info(compile_s, errors) -> dict | str:
    """The ``"numba"`` section: version, threads, threading layer, SVML, compile time [s] and
    amplitude error against Radau [-] of each layout; ``"not installed"`` without Numba."""
    from ..engine import numba_peer
    if not numba_peer.numba_available():
        return "not installed"
    import numba
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel region has run yet
        layer = None
    return {"version": numba.__version__, "threads": int(numba.get_num_threads()), "threading_layer": layer,
            "svml": bool(getattr(numba.config, "USING_SVML", False)), "fastmath": True,
            "lanes": {numba_label(n): n for n in NUMBA_LANES if numba_label(n) in compile_s},
            "numba_compile_s": {k: rounded(v, 3) for k, v in compile_s.items()},
            "max_rel_error": {k: rounded(v, 3) for k, v in errors.items()}}
