"""The scheme of :mod:`fleetwear.engine.scheme` in Numba: the peer a user would write instead.

:class:`NumbaPeer` twins the engines' plain dynamics window in two layouts (``lanes=1``: one wheel
per ``prange``; ``lanes=L``: blocks as the Taichi kernel), on the rows :data:`PARAM_ROWS`,
:data:`LANE_ROWS` and :data:`COEFFICIENTS`; for the benchmark and its tests only. Numba is imported
lazily (the ``bench`` and ``test`` extras). What it does and leaves out: ``docs/numerics.md``, "The
Numba peer"; what it measures: ``docs/performance.md``.
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import UserInputError
from .base import DEFAULT_DT_S, EngineBase
from .scheme import CREEP_SPEED_FLOOR_M_S, EXP_ARG_MIN, PHI1_SERIES_MAX, TWO_PI

_KERNELS = {}  # (lanes, dynamic load) -> the window kernel (compiled on its first call, once per process)

#: Rows of the per-wheel parameter array, in order (the 9 rows of ``c.oscillator`` first).
PARAM_ROWS = (
    "phi00", "phi01", "phi10", "phi11", "gamma0", "gamma1",  # full-step oscillator propagator
    "half_phi10", "half_phi11", "half_gamma1",  # half step: the mid-step velocity predictor
    "slip_speed", "sliding_force", "stribeck_drop", "load_coefficient",
    "load_rotation_cos", "load_rotation_sin", "load_cos0", "load_sin0",
)
(ROW_PHI00, ROW_PHI01, ROW_PHI10, ROW_PHI11, ROW_GAMMA0, ROW_GAMMA1,
 ROW_HALF_PHI10, ROW_HALF_PHI11, ROW_HALF_GAMMA1,
 ROW_SLIP_SPEED, ROW_SLIDING_FORCE, ROW_STRIBECK_DROP, ROW_LOAD_COEFFICIENT,
 ROW_LOAD_ROTATION_COS, ROW_LOAD_ROTATION_SIN, ROW_LOAD_COS0, ROW_LOAD_SIN0) = range(len(PARAM_ROWS))

#: The shared floats, in order.
COEFFICIENTS = ("dt", "inv_stribeck_speed", "stribeck_exponent", "bristle_rate_dt", "inv_bristle_rate_dt",
                "inv_bristle_stiffness", "sigma0", "sigma1_over_dt", "sigma2")
(COEF_DT, COEF_INV_VS, COEF_PHI, COEF_SZDT, COEF_INV_SZDT, COEF_INV_SZ, COEF_S0, COEF_S1DT,
 COEF_S2) = range(len(COEFFICIENTS))

#: Rows of a block's lane state (``lanes`` > 1); the first four are the rows of the state array.
LANE_ROWS = ("x", "v", "z", "force", "load_cos", "load_sin", "x_lo", "x_hi")
LANE_X, LANE_V, LANE_Z, LANE_FORCE, LANE_LOAD_COS, LANE_LOAD_SIN, LANE_X_LO, LANE_X_HI = range(len(LANE_ROWS))
N_LANE_ROWS = len(LANE_ROWS)


def numba_available() -> bool:
    """Whether Numba can be imported here."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _build(lanes, dyn):
    """Define the window kernel for blocks of ``lanes`` wheels (1: one wheel per ``prange``
    iteration), with the dynamic load term compiled in or out (``dyn``, a constant of the
    closure); Numba compiles it on its first call.

    The kernel is ``window(st, ext, wp, k, counts)``: the state ``(4, n)`` (x, v, z, F; advanced
    in place), the extremes ``(4, n)`` (out), the per-wheel parameters ``(17, n)`` (rows
    :data:`PARAM_ROWS`), the shared floats as a tuple (:data:`COEFFICIENTS`; a value, free to
    pass to the inlined helpers) and the tuple ``(n_steps, i_half, i_q3)``.
    """
    from numba import njit, prange

    floor, arg_min, series_max = CREEP_SPEED_FLOOR_M_S, EXP_ARG_MIN, PHI1_SERIES_MAX

    @njit(fastmath=True, inline="always")
    def step(i, x, v, z, f, sph, wp, k):
        # 1. mid-step velocity predictor (force held at the previous step's average)
        vm = wp[ROW_HALF_PHI10, i] * x + wp[ROW_HALF_PHI11, i] * v + wp[ROW_HALF_GAMMA1, i] * f
        vr = wp[ROW_SLIP_SPEED, i] - vm
        ar = max(abs(vr), floor)
        # 2. Stribeck curve at the mid-step load
        g = wp[ROW_SLIDING_FORCE, i] + wp[ROW_STRIBECK_DROP, i] * np.exp(
            max(-np.exp(k[COEF_PHI] * np.log(ar * k[COEF_INV_VS])), arg_min))
        if dyn:
            g *= 1.0 + wp[ROW_LOAD_COEFFICIENT, i] * sph
        # 3. exact bristle update with Vr frozen; one division gives a·dt and 1/(a·dt)
        rr = 1.0 / (g * ar)
        y = ar * ar * rr * k[COEF_SZDT]
        e = np.exp(max(-y, arg_min))
        zss = (g if vr >= 0.0 else -g) * k[COEF_INV_SZ]
        dz = z - zss
        if y < series_max:
            ph = 1.0 - y * 0.5 * (1.0 - y * (1.0 / 3.0) * (1.0 - y * 0.25 * (1.0 - y * 0.2 * (1.0 - y * (1.0 / 6.0)))))
        else:
            ph = g * g * rr * k[COEF_INV_SZDT] * (1.0 - e)
        dzn = dz * (e - 1.0)  # z_new − z
        # 4. step-averaged creep force
        fn = k[COEF_S0] * (zss + dz * ph) + k[COEF_S1DT] * dzn + k[COEF_S2] * vr
        # 5. exact oscillator step under the constant force
        xn = wp[ROW_PHI00, i] * x + wp[ROW_PHI01, i] * v + wp[ROW_GAMMA0, i] * fn
        vn = wp[ROW_PHI10, i] * x + wp[ROW_PHI11, i] * v + wp[ROW_GAMMA1, i] * fn
        return xn, vn, z + dzn, fn

    @njit(fastmath=True, inline="always")
    def rotate(i, cph, sph, wp):
        # the dynamic load's phasor, one step on
        cr, sr = wp[ROW_LOAD_ROTATION_COS, i], wp[ROW_LOAD_ROTATION_SIN, i]
        return cph * cr - sph * sr, sph * cr + cph * sr

    @njit(fastmath=True, inline="always")
    def track(x, v, xn, vn, lo, hi, dt):
        # extremum of x inside the step (v linear over the step) when v changes sign
        xe = xn
        if v * vn < 0.0:
            xe = x + 0.5 * v * v * dt / (v - vn)
        return min(lo, xn, xe), max(hi, xn, xe)

    @njit(parallel=True, fastmath=True)
    def window(st, ext, wp, k, counts):
        # the plain twin: one wheel per prange iteration, its state in scalars
        n_steps, i_half, i_q3 = counts
        for i in prange(st.shape[1]):
            x, v, z, f = st[LANE_X, i], st[LANE_V, i], st[LANE_Z, i], st[LANE_FORCE, i]
            cph, sph = wp[ROW_LOAD_COS0, i], wp[ROW_LOAD_SIN0, i]
            lo = hi = x
            for it in range(n_steps):
                if it == i_half:
                    lo = hi = x
                if it == i_q3:
                    ext[0, i], ext[1, i] = lo, hi
                    lo = hi = x
                xn, vn, z, f = step(i, x, v, z, f, sph, wp, k)
                if dyn:
                    cph, sph = rotate(i, cph, sph, wp)
                if it >= i_half:
                    lo, hi = track(x, v, xn, vn, lo, hi, k[COEF_DT])
                x, v = xn, vn
            ext[2, i], ext[3, i] = lo, hi
            st[LANE_X, i], st[LANE_V, i], st[LANE_Z, i], st[LANE_FORCE, i] = x, v, z, f

    @njit(fastmath=True, inline="always")
    def block_steps(i0, i1, tracking, b0, ls, wp, k):
        # steps i0..i1 of the block at wheel b0, its lane state ls (rows LANE_ROWS) in place
        for _ in range(i0, i1):
            for l in range(lanes):
                i = b0 + l
                x, v = ls[LANE_X, l], ls[LANE_V, l]
                xn, vn, zn, fn = step(i, x, v, ls[LANE_Z, l], ls[LANE_FORCE, l], ls[LANE_LOAD_SIN, l], wp, k)
                if dyn:
                    ls[LANE_LOAD_COS, l], ls[LANE_LOAD_SIN, l] = rotate(
                        i, ls[LANE_LOAD_COS, l], ls[LANE_LOAD_SIN, l], wp)
                if tracking:
                    ls[LANE_X_LO, l], ls[LANE_X_HI, l] = track(
                        x, v, xn, vn, ls[LANE_X_LO, l], ls[LANE_X_HI, l], k[COEF_DT])
                ls[LANE_X, l], ls[LANE_V, l], ls[LANE_Z, l], ls[LANE_FORCE, l] = xn, vn, zn, fn

    @njit(fastmath=True, inline="always")
    def restart_extremes(ls):
        # a new run of the min/max of x, from the current x
        for l in range(lanes):
            ls[LANE_X_LO, l] = ls[LANE_X_HI, l] = ls[LANE_X, l]

    @njit(parallel=True, fastmath=True)
    def blocked(st, ext, wp, k, counts):
        # blocks of `lanes` wheels per prange iteration, the lane loop inside the time loop:
        # independent wheels interleave (latency hidden, partly vectorised); n is a multiple of lanes
        n_steps, i_half, i_q3 = counts
        for ib in prange(st.shape[1] // lanes):
            b0 = ib * lanes
            ls = np.empty((N_LANE_ROWS, lanes))
            pb = wp[:, b0:b0 + lanes].copy()  # the block's parameters, as the Taichi kernel's P
            ls[LANE_X:LANE_FORCE + 1] = st[:, b0:b0 + lanes]
            ls[LANE_LOAD_COS] = wp[ROW_LOAD_COS0, b0:b0 + lanes]
            ls[LANE_LOAD_SIN] = wp[ROW_LOAD_SIN0, b0:b0 + lanes]
            block_steps(0, i_half, False, 0, ls, pb, k)
            restart_extremes(ls)
            block_steps(i_half, i_q3, True, 0, ls, pb, k)
            ext[0, b0:b0 + lanes] = ls[LANE_X_LO]
            ext[1, b0:b0 + lanes] = ls[LANE_X_HI]
            restart_extremes(ls)
            block_steps(i_q3, n_steps, True, 0, ls, pb, k)
            ext[2, b0:b0 + lanes] = ls[LANE_X_LO]
            ext[3, b0:b0 + lanes] = ls[LANE_X_HI]
            st[:, b0:b0 + lanes] = ls[LANE_X:LANE_FORCE + 1]

    return window if lanes == 1 else blocked


def kernel(lanes=1, dyn=False):
    """The Numba window kernel for ``lanes`` and the dynamic load on or off, defined on first
    use (``ImportError`` without Numba)."""
    key = (int(lanes), bool(dyn))
    if key not in _KERNELS:
        _KERNELS[key] = _build(*key)
    return _KERNELS[key]


def set_threads(n: int) -> None:
    """Numba's threads for ``prange`` (``numba.set_num_threads``; at most :func:`max_threads`)."""
    import numba
    numba.set_num_threads(int(n))


def max_threads() -> int:
    """Size of Numba's thread pool (``NUMBA_NUM_THREADS``, default all cores)."""
    import numba
    return int(numba.config.NUMBA_NUM_THREADS)


def _pad(a, n_pad):
    """Pad the last axis to ``n_pad`` by repeating the last wheel (its copies are discarded)."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1] == n_pad:
        return np.ascontiguousarray(a)
    return np.pad(a, [(0, 0)] * (a.ndim - 1) + [(0, n_pad - a.shape[-1])], mode="edge")


def _parameter_rows(c, state):
    """The per-wheel parameter array, rows in the order of :data:`PARAM_ROWS` (``(17, n)``)."""
    load_cos0, load_sin0 = c.load_phase_mid_step(state.t_s)
    rows = dict(zip(PARAM_ROWS[:9], c.oscillator))
    rows.update(
        slip_speed=c.slip_speed_m_s, sliding_force=c.sliding_force_n, stribeck_drop=c.stribeck_drop_n,
        load_coefficient=c.load_coefficient, load_rotation_cos=c.load_rotation_cos,
        load_rotation_sin=c.load_rotation_sin, load_cos0=load_cos0, load_sin0=load_sin0)
    wp = np.empty((len(PARAM_ROWS), c.n_wheels))
    for r, name in enumerate(PARAM_ROWS):
        wp[r] = rows[name]
    return wp


class NumbaPeer(EngineBase):
    """Numba twin of the plain window: ``NumbaPeer(params, dt_s=1.25e-5, lanes=1).run(batch, state, duration_s)``.

    Parameters
    ----------
    params : WheelRailParameters
    dt_s : float  time step [s]
    lanes : int
        1: one wheel per ``prange`` iteration (the plain twin); L > 1: blocks of L wheels, the
        loop over the block inside the time loop (the layout of the Taichi kernel)

    The ``run`` API and :class:`~fleetwear.engine.batch.WindowResult` of the fleet engines
    (amplitude, end state); histories, angle bins and load profiles are not supported. The
    first call compiles (:meth:`warm_up` does it and returns the seconds it took).
    """

    name = "numba"

    def __init__(self, params, dt_s=DEFAULT_DT_S, lanes=1):
        super().__init__(params, dt_s)
        if int(lanes) < 1:
            raise UserInputError("lanes", lanes, "a positive integer")
        self.lanes = int(lanes)

    def warm_up(self, batch, state) -> float:
        """Compile the kernel (a no-op after the first time in a process) on a short window;
        returns the wall time of that call [s]."""
        t = time.perf_counter()
        self.run(batch, state, 4 * self.dt_s)
        return time.perf_counter() - t

    def _advance(self, c, state, n_steps, i_half, i_q3, record_every, n_rec, record,
                 angle_bins, profile, revolution_slots, taper, work):
        if record or angle_bins or profile is not None:
            raise UserInputError("NumbaPeer.run", "histories / angle_bins / load_profile_n",
                                 "the plain window only (the benchmark's peer)")
        n = c.n_wheels
        n_pad = -(-n // self.lanes) * self.lanes
        st = _pad(np.stack([state.x_m, state.v_m_s, state.z_m, state.force_n]), n_pad)
        ext = np.empty((4, n_pad))
        coefficients = {
            "dt": c.dt_s, "inv_stribeck_speed": c.inv_stribeck_speed_s_per_m,
            "stribeck_exponent": c.stribeck_exponent, "bristle_rate_dt": c.bristle_rate_dt_m_per_n,
            "inv_bristle_rate_dt": 1.0 / c.bristle_rate_dt_m_per_n,
            "inv_bristle_stiffness": c.inv_bristle_stiffness_m_per_n, "sigma0": c.sigma0_n_per_m,
            "sigma1_over_dt": c.sigma1_over_dt_n_per_m, "sigma2": c.sigma2_n_s_per_m}
        window = kernel(self.lanes, c.dynamic_load)
        k = tuple(float(coefficients[name]) for name in COEFFICIENTS)
        window(st, ext, _pad(_parameter_rows(c, state), n_pad), k, (int(n_steps), int(i_half), int(i_q3)))
        theta = np.mod(state.theta_rad + n_steps * c.angle_step_rad, TWO_PI)  # θ does not enter the step
        return {"x": st[0, :n].copy(), "v": st[1, :n].copy(), "z": st[2, :n].copy(), "force": st[3, :n].copy(),
                "theta": theta, "extremes": ext[:, :n].copy(), "history": {}}
