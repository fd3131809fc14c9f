"""The fleet dynamics engine: the scheme of :mod:`fleetwear.engine.scheme` in one Taichi kernel.

:class:`TaichiEngine` is the host side (the kernel: :mod:`fleetwear.engine.taichi_kernels`, its
math: :mod:`fleetwear.engine.taichi_math`); it never initialises Taichi, :func:`default_engine`
does both. The scheme and its compile-time switches: ``docs/numerics.md`` §2; how the kernel is
built and what each optimisation bought: ``docs/performance.md``.
"""

import math
import warnings

import numpy as np
import taichi as ti  # kernels are defined at import but compiled on first call, after taichi_runtime.init()

from .. import taichi_runtime
from .base import DEFAULT_DT_S, EngineBase
from .scheme import TWO_PI, taper_phasor
from .taichi_kernels import (COEFFICIENTS, COUNTS, PARAM_ROWS, REC_BITS, KernelSwitches, Lane,
                             advance_kernel, revolution_slot)
from .taichi_math import math_kernel, rhs_kernel

NOT_INITIALISED = ("Taichi is not initialised in this process: call fleetwear.init(threads=...) first "
                   "(the engine never initialises it itself)")


def _require_taichi():
    """Raise ``RuntimeError`` unless :func:`fleetwear.taichi_runtime.init` has run in this process."""
    if not taichi_runtime.is_initialised():
        raise RuntimeError(NOT_INITIALISED)


@ti.data_oriented
class TaichiEngine(EngineBase):
    """Taichi backend (CPU, float64).

    ``TaichiEngine(params, dt_s=1.25e-5, lanes=16, interleave=4).run(batch, state, duration_s, ...)``

    Parameters
    ----------
    params : WheelRailParameters
    dt_s : float  time step [s]
    lanes : int  wheels per block of the parallel loop (the vectorised inner loop runs over them)
    interleave : int  independent copies of the step per inner iteration (must divide ``lanes``)

    Taichi must be initialised first (:func:`fleetwear.init`, which also sets the CPU threads);
    otherwise ``RuntimeError``. :func:`default_engine` does both.
    """

    name = "taichi"

    def __init__(self, params, dt_s=DEFAULT_DT_S, lanes=16, interleave=4):
        _require_taichi()
        super().__init__(params, dt_s)
        if lanes < 1 or interleave < 1 or lanes % interleave:
            raise ValueError(f"lanes ({lanes}) must be a positive multiple of interleave ({interleave})")
        self.lanes = int(lanes)
        self.interleave = int(interleave)

    @property
    def postprocess_threads(self) -> int:
        return taichi_runtime.active_threads() or 1

    # -- helpers ------------------------------------------------------------------------
    def _zeroed_bins(self, shape):
        """The angle-bin buffer, kept between windows: a fresh one of up to ~150 MB costs more in
        page faults than the kernel's binning itself. Only reductions of it leave ``run``."""
        buf = getattr(self, "_bins_buffer", None)
        if buf is None or buf.shape != shape:
            buf = self._bins_buffer = np.zeros(shape)
        else:
            buf.fill(0.0)
        return buf

    @staticmethod
    def _pad(a, n_pad):
        """Pad the last axis to n_pad by repeating the last wheel (padding lanes are discarded)."""
        a = np.asarray(a, dtype=np.float64)
        if a.shape[-1] == n_pad:
            return np.ascontiguousarray(a)
        pad = [(0, 0)] * (a.ndim - 1) + [(0, n_pad - a.shape[-1])]
        return np.pad(a, pad, mode="edge")

    def _advance(self, c, state, n_steps, i_half, i_q3, record_every, n_rec, record,
                 angle_bins, profile, revolution_slots, taper, work):
        n = c.n_wheels
        L = self.lanes
        n_pad = -(-n // L) * L
        kp = profile.shape[1] if profile is not None else 1
        wp = self._pad(_parameter_rows(c, state, angle_bins, kp), n_pad)
        st = self._pad(np.stack([state.x_m, state.v_m_s, state.z_m, state.force_n, state.theta_rad]), n_pad)
        ext = np.zeros((4, n_pad))
        rec_bits = sum(REC_BITS[k] for k in record)
        n_vars = bin(rec_bits).count("1")
        hist = np.empty((n_vars, n_pad, n_rec)) if rec_bits else np.zeros((1, 1, 1))
        n_slots = revolution_slots + 1 if revolution_slots else 1  # + the slot of later revolutions
        bins = self._zeroed_bins((2 * angle_bins * n_slots, n_pad)) if angle_bins else np.zeros((2, 1))
        use_prof = profile is not None
        prof = self._pad(np.ascontiguousarray(profile.T), n_pad) if use_prof else np.zeros((1, 1))
        n_blocks = n_pad // L
        threads = taichi_runtime.active_threads() or 1
        flush_every = 1
        if angle_bins:
            # steps per bin >= flush_every + 1 guarantees at most one bin change between flushes
            steps_per_bin = (TWO_PI / angle_bins) / max(float(np.max(c.angle_step_rad)), 1e-300)
            flush_every = int(max(1, min(1 << 20, math.floor(steps_per_bin) - 1)))
        kbins = max(angle_bins, 1)
        taper_cos0, taper_sin0, taper_cos_step, taper_sin_step = taper_phasor(n_steps)
        coefficients = {
            "inv_stribeck_speed": c.inv_stribeck_speed_s_per_m, "stribeck_exponent": c.stribeck_exponent,
            "bristle_rate_dt": c.bristle_rate_dt_m_per_n, "inv_bristle_rate_dt": 1.0 / c.bristle_rate_dt_m_per_n,
            "inv_bristle_stiffness": c.inv_bristle_stiffness_m_per_n, "sigma0": c.sigma0_n_per_m,
            "sigma1_over_dt": c.sigma1_over_dt_n_per_m, "sigma2": c.sigma2_n_s_per_m, "dt": c.dt_s,
            "bin_scale": kbins / TWO_PI, "last_bin": float(kbins - 1),
            "last_slot": float(max(bins.shape[0] // 2 // kbins, 1) - 1),
            "taper_cos0": taper_cos0, "taper_sin0": taper_sin0,
            "taper_cos_step": taper_cos_step, "taper_sin_step": taper_sin_step}
        counts = {
            "record_phase": 0, "record_index": 0, "flush_phase": 0, "n_steps": n_steps, "i_half": i_half,
            "i_q3": i_q3, "record_every": max(record_every, 1), "n_records": n_rec, "flush_every": flush_every,
            # Taichi gives each CPU thread at least 512 iterations of a run-time-bounded loop
            "repeat": max(1, -(-512 * threads // n_blocks)) if threads > 1 else 1,
            "profile_bins": prof.shape[0]}
        switches = KernelSwitches(
            dynamic_load=c.dynamic_load, angle=bool(angle_bins), profile=use_prof, taper=bool(taper),
            work=bool(work), record_bits=rec_bits, lanes=L, interleave=self.interleave)
        advance_kernel(wp, st, ext, hist, bins, prof,
                       np.array([coefficients[k] for k in COEFFICIENTS], dtype=np.float64),
                       np.array([counts[k] for k in COUNTS], dtype=np.int32), switches)
        theta = st[Lane.THETA, :n]
        if not (angle_bins or use_prof):  # θ does not enter the step: advance it in one go
            theta = np.mod(state.theta_rad + n_steps * c.angle_step_rad, TWO_PI)
        out = {"x": st[Lane.X, :n].copy(), "v": st[Lane.V, :n].copy(), "z": st[Lane.Z, :n].copy(),
               "force": st[Lane.FORCE, :n].copy(), "theta": theta.copy(), "extremes": ext[:, :n].copy(),
               "history": {k: hist[revolution_slot(rec_bits, REC_BITS[k]), :n] for k in record}}
        if angle_bins:
            # (n, slots, K) views of the kernel's (sums | counts, slot, K, wheel) rows: no copy
            raw = bins.reshape(2, n_slots, angle_bins, n_pad)[..., :n]
            out["bins"] = np.moveaxis(raw[0], 2, 0)
            out["bin_steps"] = np.moveaxis(raw[1], 2, 0)
        return out

    # -- checks -------------------------------------------------------------------------
    def evaluate_rhs(self, batch, state_xvz, time_s=0.0, precise_stribeck=False):
        """Right-hand side and creep force from the kernel's own friction functions
        (``precise_stribeck``: the Stribeck curve from the full-degree exp and log, not the
        step's lower-degree ones, :func:`fleetwear.engine.taichi_math.stribeck_f64`).

        Parameters
        ----------
        batch : WheelBatch
        state_xvz : (3, n) array  (x [m], ẋ [m/s], z [m])
        time_s : float or (n,) array  t [s]

        Returns
        -------
        dict of (n,) arrays: ``xdot`` [m/s], ``vdot`` [m/s²], ``zdot`` [m/s], ``force_n`` Fτ [N],
        ``stribeck_n`` g(Vr) at the load of time t [N]. Compare with
        :func:`fleetwear.physics.wheel.lateral_dynamics_rhs` / ``creep_force``.
        """
        p = self.params
        n = batch.n_wheels
        y = np.empty((4, n))
        y[:3] = np.asarray(state_xvz, dtype=float)
        y[3] = np.broadcast_to(np.asarray(time_s, dtype=float), (n,))
        base = batch.load_n * p.friction_load_factor
        wp = np.ascontiguousarray(np.stack([
            batch.speed_m_s * p.slip_ratio, p.mu_sliding * base, (p.mu_static - p.mu_sliding) * base,
            batch.dynamic_load_coefficient, batch.dynamic_load_ratio * batch.angular_speed_rad_s,
            np.broadcast_to(p.modal_damping_n_s_per_m(batch.damping_ratio), (n,))]))
        out = np.empty((5, n))
        rhs_kernel(wp, y, out, 1.0 / p.stribeck_speed_m_s, p.stribeck_exponent,
                    p.bristle_stiffness_zdot_n_per_m, p.sigma0_n_per_m, p.sigma1_n_s_per_m,
                    p.sigma2_n_s_per_m, p.modal_stiffness_n_per_m, p.modal_mass_kg, bool(precise_stribeck))
        return dict(zip(("xdot", "vdot", "zdot", "force_n", "stribeck_n"), out))


def _parameter_rows(c, state, angle_bins, profile_bins):
    """The per-wheel parameter array, rows in the order of :data:`PARAM_ROWS` (``(22, n)``)."""
    load_cos0, load_sin0 = c.load_phase_mid_step(state.t_s)
    rows = dict(zip(PARAM_ROWS[:9], c.oscillator))
    rows.update(
        slip_speed=c.slip_speed_m_s, sliding_force=c.sliding_force_n, stribeck_drop=c.stribeck_drop_n,
        load_coefficient=c.load_coefficient, load_rotation_cos=c.load_rotation_cos,
        load_rotation_sin=c.load_rotation_sin, angle_step=c.angle_step_rad, inv_load=1.0 / c.load_n,
        load_cos0=load_cos0, load_sin0=load_sin0, bin_weight=c.angle_step_rad * angle_bins / TWO_PI,
        # the profile position of the first mid-step angle, in profile bins from the first
        # centre; it then advances by the angle step (additions only: the same in every lane)
        profile_pos0=np.mod(state.theta_rad + 0.5 * c.angle_step_rad, TWO_PI) * (profile_bins / TWO_PI) - 0.5,
        profile_step=c.angle_step_rad * (profile_bins / TWO_PI))
    wp = np.empty((len(PARAM_ROWS), c.n_wheels))
    for r, name in enumerate(PARAM_ROWS):
        wp[r] = rows[name]
    return wp


def math_check(x, lower_degree=False):
    """The kernel's exp and log at ``x`` (exp(x), ln(|x| + 1e-300)); for tests. ``lower_degree``:
    those of the Stribeck curve (:func:`fleetwear.engine.taichi_math.exp7_f64`, ``log3_f64``).

    Like :class:`TaichiEngine`, it needs :func:`fleetwear.init` to have run (else ``RuntimeError``).
    """
    _require_taichi()
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty((4, x.size))
    math_kernel(x, out)
    return (out[2], out[3]) if lower_degree else (out[0], out[1])


def default_engine(params, threads: int | None = None, dt_s: float | None = None, **kw) -> TaichiEngine:
    """The one place an entry point sets up Taichi and its engine: initialise Taichi
    (:func:`fleetwear.taichi_runtime.init`) with ``threads`` unless it already runs, then return
    ``TaichiEngine(params, dt_s, **kw)`` (None: the default step).

    When Taichi already runs with other threads, ``threads`` is ignored with a
    ``RuntimeWarning`` (results do not depend on it), so a caller's earlier
    ``fleetwear.init(threads=...)`` wins. The engine class itself never initialises Taichi.
    """
    if threads is not None and taichi_runtime.is_initialised() and taichi_runtime.active_threads() != threads:
        warnings.warn(f"Taichi already runs with {taichi_runtime.active_threads()} threads in this "
                      f"process; threads = {threads} is ignored (results do not depend on it)",
                      RuntimeWarning, stacklevel=3)
    else:
        taichi_runtime.init(threads)
    return TaichiEngine(params, dt_s=DEFAULT_DT_S if dt_s is None else dt_s, **kw)
