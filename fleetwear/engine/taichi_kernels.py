"""The fleet kernel: the scheme of :mod:`fleetwear.engine.scheme` advancing every wheel over a window.

One launch of ``advance_kernel`` advances every wheel over a whole window. The wheel loop is
the outer, parallel loop; inside it a block of ``lanes`` wheels runs the time loop with its
state in local vectors (one per variable, named by :class:`Lane`, a value per lane), and the step
(``_lane_step``) is written per lane in a loop over the block that LLVM vectorises.

The layouts are declared once: :data:`PARAM_ROWS` (per-wheel parameters), :class:`Lane`
(the lane state), :class:`Profile` (the load-profile lookup), :data:`COEFFICIENTS` (shared floats) and :data:`COUNTS`
(shared integers). The compile-time switches are one :class:`KernelSwitches`; a switch that
is off costs nothing. Host side: :class:`fleetwear.engine.taichi_engine.TaichiEngine`; the
optimisations and what each bought: ``docs/performance.md``.
"""

from typing import NamedTuple

import taichi as ti

from .scheme import CREEP_SPEED_FLOOR_M_S, LOAD_FACTOR_FLOOR, PHI1_SERIES_MAX, TWO_PI
from .taichi_math import exp_f64, stribeck_f64

#: Rows of the per-wheel parameter array, in order (the host packs them in this order).
PARAM_ROWS = (
    "phi00", "phi01", "phi10", "phi11", "gamma0", "gamma1",  # full-step oscillator propagator
    "half_phi10", "half_phi11", "half_gamma1",  # half step: the mid-step velocity predictor
    "slip_speed", "sliding_force", "stribeck_drop", "load_coefficient",
    "load_rotation_cos", "load_rotation_sin", "angle_step", "inv_load",
    "load_cos0", "load_sin0", "bin_weight", "profile_pos0", "profile_step",
)
N_P = len(PARAM_ROWS)


class Param:
    """Row indices of :data:`PARAM_ROWS` (compile-time constants inside the kernel)."""
    PHI00, PHI01, PHI10, PHI11, GAMMA0, GAMMA1, HALF_PHI10, HALF_PHI11, HALF_GAMMA1 = range(9)
    SLIP_SPEED, SLIDING_FORCE, STRIBECK_DROP, LOAD_COEFFICIENT = range(9, 13)
    LOAD_ROTATION_COS, LOAD_ROTATION_SIN, ANGLE_STEP, INV_LOAD = range(13, 17)
    LOAD_COS0, LOAD_SIN0, BIN_WEIGHT, PROFILE_POS0, PROFILE_STEP = range(17, 22)


class Lane:
    """The lane state of a block: one vector (a value per wheel of the block) per variable, in
    this order. Separate vectors, not one matrix: LLVM keeps them apart and the step runs a few
    per cent faster with the load profile on."""
    X, V, Z, FORCE, THETA = range(5)  # the state in and out: rows of the state array too
    LOAD_COS, LOAD_SIN = 5, 6  # phasor of the dynamic load
    X_LO, X_HI = 7, 8  # extremes of x over the current run
    VISIT_SUM, VISIT_STEPS, VISIT_BIN = 9, 10, 11  # the current bin visit
    PARKED_BIN, PARKED_SUM, PARKED_STEPS = 12, 13, 14  # the last finished visit, until a flush
    REVOLUTION = 15
    TAPER_COS, TAPER_SIN = 16, 17  # the Hann weight's phasor
    N = 18


class Profile:
    """Rows of a block's load-profile lookup (the matrix ``PR``, read-only in the vectorised
    step): the two ΔFz samples round the mid-step angle and the fraction between them. The
    position in the profile [bins] is the vector ``PS``, written by the gather loop only."""
    LO, HI, FRAC = range(3)
    N = 3


#: The shared floats, in order.
COEFFICIENTS = (
    "inv_stribeck_speed", "stribeck_exponent", "bristle_rate_dt", "inv_bristle_rate_dt",
    "inv_bristle_stiffness", "sigma0", "sigma1_over_dt", "sigma2", "dt", "bin_scale",
    "last_bin", "last_slot", "taper_cos0", "taper_sin0", "taper_cos_step", "taper_sin_step",
)


class Coef:
    """Indices of :data:`COEFFICIENTS`."""
    (INV_VS, PHI, SZDT, INV_SZDT, INV_SZ, S0, S1DT, S2, DT, BIN_SCALE, LAST_BIN, LAST_SLOT,
     TAPER_COS0, TAPER_SIN0, TAPER_COS_STEP, TAPER_SIN_STEP) = range(16)


#: The shared integers, in order; the first three are the block's counters.
COUNTS = ("record_phase", "record_index", "flush_phase", "n_steps", "i_half", "i_q3",
          "record_every", "n_records", "flush_every", "repeat", "profile_bins")


class Count:
    """Indices of :data:`COUNTS`."""
    (RECORD_PHASE, RECORD_INDEX, FLUSH_PHASE, N_STEPS, I_HALF, I_Q3, RECORD_EVERY, N_RECORDS,
     FLUSH_EVERY, REPEAT, PROFILE_BINS) = range(11)


class KernelSwitches(NamedTuple):
    """The compile-time switches of one kernel (a value key: equal switches share a compile)."""
    dynamic_load: bool  # kd ≠ 0 for some wheel
    angle: bool  # bin the wear measure by wheel angle
    profile: bool  # the wheel's dynamic load profile ΔFz(θ) in Fz
    taper: bool  # Hann-weight each step of the binned measure
    work: bool  # bin the frictional work |Fτ Vr|/Vb instead of |Fτ|
    record_bits: int  # the recorded histories, bits of REC_BITS
    lanes: int  # wheels per block
    interleave: int  # independent copies of the step per inner iteration (divides lanes)


REC_BITS = {"x": 1, "v": 2, "z": 4, "force": 8}


def revolution_slot(rec_bits, bit):
    """Index of a recorded variable in the history array (only recorded ones are allocated)."""
    return bin(rec_bits & (bit - 1)).count("1")


@ti.func
def _lane_step(l, S: ti.template(), P: ti.template(), C: ti.template(), PR: ti.template(), sw: ti.template()):
    xx = S[Lane.X][l]
    vv = S[Lane.V][l]
    zz = S[Lane.Z][l]
    # 1. mid-step velocity predictor (force held at the previous step's average)
    vm = P[Param.HALF_PHI10, l] * xx + P[Param.HALF_PHI11, l] * vv + P[Param.HALF_GAMMA1, l] * S[Lane.FORCE][l]
    vr = P[Param.SLIP_SPEED, l] - vm
    ar0 = ti.abs(vr)
    ar = ti.select(ar0 > CREEP_SPEED_FLOOR_M_S, ar0, CREEP_SPEED_FLOOR_M_S)
    # 2. Stribeck curve at the mid-step load
    g = stribeck_f64(ar, P[Param.SLIDING_FORCE, l], P[Param.STRIBECK_DROP, l], C[Coef.INV_VS], C[Coef.PHI])
    thm = 0.0
    if ti.static(sw.angle or sw.profile):
        thm = S[Lane.THETA][l] + 0.5 * P[Param.ANGLE_STEP, l]
        thm = ti.select(thm >= TWO_PI, thm - TWO_PI, thm)
    if ti.static(sw.dynamic_load or sw.profile):
        fzf = 1.0
        if ti.static(sw.dynamic_load):
            fzf = 1.0 + P[Param.LOAD_COEFFICIENT, l] * S[Lane.LOAD_SIN][l]
        if ti.static(sw.profile):
            # ΔFz/P0 at mid-step, interpolated here: every lane meets the same code
            fzf = fzf + P[Param.INV_LOAD, l] * (PR[Profile.LO, l] * (1.0 - PR[Profile.FRAC, l])
                                                + PR[Profile.HI, l] * PR[Profile.FRAC, l])
            fzf = ti.select(fzf > LOAD_FACTOR_FLOOR, fzf, LOAD_FACTOR_FLOOR)
        g = g * fzf
    # 3. exact bristle update, Vr frozen; one division gives a·dt and 1/(a·dt)
    rr = 1.0 / (g * ar)
    y = C[Coef.SZDT] * ar * ar * rr
    e = exp_f64(-y)
    zss = ti.select(vr >= 0.0, g, -g) * C[Coef.INV_SZ]
    dz = zz - zss
    ser = 1.0 - y * 0.5 * (1.0 - y * (1.0 / 3.0) * (1.0 - y * 0.25 * (1.0 - y * 0.2 * (1.0 - y * (1.0 / 6.0)))))
    ph = ti.select(y < PHI1_SERIES_MAX, ser, (1.0 - e) * (g * g * rr * C[Coef.INV_SZDT]))
    dzn = dz * (e - 1.0)  # z_new − z
    # 4. step-averaged creep force
    f = C[Coef.S0] * (zss + dz * ph) + C[Coef.S1DT] * dzn + C[Coef.S2] * vr
    # 5. exact oscillator step under the constant force
    xn = P[Param.PHI00, l] * xx + P[Param.PHI01, l] * vv + P[Param.GAMMA0, l] * f
    vn = P[Param.PHI10, l] * xx + P[Param.PHI11, l] * vv + P[Param.GAMMA1, l] * f
    S[Lane.X][l] = xn
    S[Lane.V][l] = vn
    S[Lane.Z][l] = zz + dzn
    S[Lane.FORCE][l] = f
    if ti.static(sw.dynamic_load):
        c = S[Lane.LOAD_COS][l]
        s = S[Lane.LOAD_SIN][l]
        S[Lane.LOAD_COS][l] = c * P[Param.LOAD_ROTATION_COS, l] - s * P[Param.LOAD_ROTATION_SIN, l]
        S[Lane.LOAD_SIN][l] = s * P[Param.LOAD_ROTATION_COS, l] + c * P[Param.LOAD_ROTATION_SIN, l]
    if ti.static(sw.angle):
        # sum the wear measure × weight over the visit of the current bin; on leaving it, park
        # (bin, sum) until the next flush (at most one bin change in between), so that the
        # vectorised loop has no global stores. With `taper`, each step counts with the Hann
        # weight of its place in the window (docs/wear.md)
        q = ti.abs(f)
        if ti.static(sw.work):
            q = q * ar0 / P[Param.SLIP_SPEED, l]
        wt = 1.0
        if ti.static(sw.taper):
            wt = 0.5 - 0.5 * S[Lane.TAPER_COS][l]
            c = S[Lane.TAPER_COS][l]
            S[Lane.TAPER_COS][l] = c * C[Coef.TAPER_COS_STEP] - S[Lane.TAPER_SIN][l] * C[Coef.TAPER_SIN_STEP]
            S[Lane.TAPER_SIN][l] = S[Lane.TAPER_SIN][l] * C[Coef.TAPER_COS_STEP] + c * C[Coef.TAPER_SIN_STEP]
        kbin = ti.floor(thm * C[Coef.BIN_SCALE])
        kbin = ti.select(kbin > C[Coef.LAST_BIN], C[Coef.LAST_BIN], kbin)
        changed = kbin != S[Lane.VISIT_BIN][l]
        S[Lane.PARKED_BIN][l] = ti.select(changed, S[Lane.VISIT_BIN][l], S[Lane.PARKED_BIN][l])
        S[Lane.PARKED_SUM][l] = ti.select(changed, S[Lane.VISIT_SUM][l], S[Lane.PARKED_SUM][l])
        S[Lane.PARKED_STEPS][l] = ti.select(changed, S[Lane.VISIT_STEPS][l], S[Lane.PARKED_STEPS][l])
        S[Lane.VISIT_SUM][l] = ti.select(changed, 0.0, S[Lane.VISIT_SUM][l]) + q * P[Param.BIN_WEIGHT, l] * wt
        S[Lane.VISIT_STEPS][l] = ti.select(changed, 0.0, S[Lane.VISIT_STEPS][l]) + wt
        S[Lane.VISIT_BIN][l] = kbin
    if ti.static(sw.angle or sw.profile):
        th = S[Lane.THETA][l] + P[Param.ANGLE_STEP, l]
        S[Lane.THETA][l] = ti.select(th >= TWO_PI, th - TWO_PI, th)
    # extremum of x inside the step (v linear over the step) when v changes sign
    cross = vv * vn < 0.0
    den = ti.select(cross, vv - vn, 1.0)
    xe = ti.select(cross, xx + 0.5 * vv * vv * C[Coef.DT] / den, xn)
    lo = ti.select(xn < xe, xn, xe)
    hi = ti.select(xn > xe, xn, xe)
    S[Lane.X_LO][l] = ti.select(lo < S[Lane.X_LO][l], lo, S[Lane.X_LO][l])
    S[Lane.X_HI][l] = ti.select(hi > S[Lane.X_HI][l], hi, S[Lane.X_HI][l])


@ti.func
def _flush_visit(bins: ti.template(), col, kbin, force_sum, n_steps, rev, C: ti.template()):
    # add one bin visit to its revolution's slot (the last slot collects all later revolutions);
    # the revolution is tracked here, at the flushes, so that the vector loop carries none of it
    slot = ti.select(rev > C[Coef.LAST_SLOT], C[Coef.LAST_SLOT], rev)
    k = ti.cast(kbin + (C[Coef.LAST_BIN] + 1.0) * slot, ti.i32)
    kn = k + bins.shape[0] // 2
    bins[k, col] = bins[k, col] + force_sum
    bins[kn, col] = bins[kn, col] + n_steps


@ti.func
def _flush_parked(S: ti.template(), l, bins: ti.template(), base, C: ti.template()):
    # flush the parked visit; when the bin index fell, the current visit opens the next revolution
    _flush_visit(bins, base + l, S[Lane.PARKED_BIN][l], S[Lane.PARKED_SUM][l], S[Lane.PARKED_STEPS][l],
                 S[Lane.REVOLUTION][l], C)
    S[Lane.REVOLUTION][l] = S[Lane.REVOLUTION][l] + ti.select(S[Lane.PARKED_BIN][l] > S[Lane.VISIT_BIN][l], 1.0, 0.0)


@ti.func
def _gather_profile(PR: ti.template(), PS: ti.template(), P: ti.template(), K: ti.template(), prof: ti.template(),
                    base, sw: ti.template()):
    # the two profile samples round the mid-step angle and the fraction between them; the
    # gathers stay out of the vector loop, and no product is formed here (a lane of a
    # vectorised body and one of its remainder would round it apart)
    kp = K[Count.PROFILE_BINS]
    for l in range(sw.lanes):
        fl = ti.floor(PS[l])
        j0 = ti.cast(fl, ti.i32)
        j0 = ti.select(j0 < 0, j0 + kp, j0)
        j1 = ti.select(j0 + 1 >= kp, j0 + 1 - kp, j0 + 1)
        PR[Profile.LO, l] = prof[j0, base + l]
        PR[Profile.HI, l] = prof[j1, base + l]
        PR[Profile.FRAC, l] = PS[l] - fl
        ps = PS[l] + P[Param.PROFILE_STEP, l]
        PS[l] = ti.select(ps >= kp - 0.5, ps - kp, ps)


@ti.func
def _record(S: ti.template(), hist: ti.template(), base, ri, sw: ti.template()):
    # (var, wheel, sample) layout: each wheel's history is contiguous
    rec = ti.static(sw.record_bits)
    for l in range(sw.lanes):
        for var, bit in ti.static(((Lane.X, 1), (Lane.V, 2), (Lane.Z, 4), (Lane.FORCE, 8))):
            if ti.static(rec & bit):
                hist[ti.static(revolution_slot(rec, bit)), base + l, ri] = S[var][l]


@ti.func
def _block_steps(i0, i1, S: ti.template(), P: ti.template(), C: ti.template(), K: ti.template(),
                 PR: ti.template(), PS: ti.template(), hist: ti.template(), bins: ti.template(),
                 prof: ti.template(), base, sw: ti.template()):
    # Steps i0..i1 of one block, in runs of plain steps between events (a record, a flush of
    # the angle bins), so that the hot loop carries no bookkeeping.
    lanes = ti.static(sw.lanes)
    group = ti.static(sw.interleave)
    it = i0
    while it < i1:
        run = i1 - it
        if ti.static(sw.record_bits != 0):
            run = ti.min(run, K[Count.RECORD_EVERY] - K[Count.RECORD_PHASE])
        if ti.static(sw.angle):
            run = ti.min(run, K[Count.FLUSH_EVERY] - K[Count.FLUSH_PHASE])
        for _ in range(run):
            if ti.static(sw.profile):
                _gather_profile(PR, PS, P, K, prof, base, sw)
            for l0 in range(lanes // group):
                for gg in ti.static(range(group)):
                    _lane_step(l0 + gg * (lanes // group), S, P, C, PR, sw)
        it += run
        if ti.static(sw.angle):
            K[Count.FLUSH_PHASE] += run
            if K[Count.FLUSH_PHASE] == K[Count.FLUSH_EVERY]:
                K[Count.FLUSH_PHASE] = 0
                for l in range(lanes):
                    if S[Lane.PARKED_BIN][l] >= 0.0:
                        _flush_parked(S, l, bins, base, C)
                        S[Lane.PARKED_BIN][l] = -1.0
        if ti.static(sw.record_bits != 0):
            K[Count.RECORD_PHASE] += run
            if K[Count.RECORD_PHASE] == K[Count.RECORD_EVERY]:
                K[Count.RECORD_PHASE] = 0
                if K[Count.RECORD_INDEX] < K[Count.N_RECORDS]:
                    _record(S, hist, base, K[Count.RECORD_INDEX], sw)
                K[Count.RECORD_INDEX] += 1


@ti.kernel
def advance_kernel(wp: ti.types.ndarray(dtype=ti.f64, ndim=2), st: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   ext: ti.types.ndarray(dtype=ti.f64, ndim=2), hist: ti.types.ndarray(dtype=ti.f64, ndim=3),
                   bins: ti.types.ndarray(dtype=ti.f64, ndim=2), prof: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   coef: ti.types.ndarray(dtype=ti.f64, ndim=1), counts: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   sw: ti.template()):
    """Advance every wheel (a column of ``wp``/``st``) by ``counts[N_STEPS]`` steps; see the module."""
    lanes = ti.static(sw.lanes)
    n_blocks = st.shape[1] // lanes
    rep = counts[Count.REPEAT]
    # Taichi gives each CPU thread at least 512 iterations of a loop with a run-time bound:
    # repeat each block index `rep` times so that the blocks spread over all threads.
    for ib in range(n_blocks * rep):
        if ib % rep == 0:
            base = (ib // rep) * lanes
            C = ti.Vector([coef[i] for i in ti.static(range(len(COEFFICIENTS)))], dt=ti.f64)
            K = ti.Vector([counts[i] for i in ti.static(range(len(COUNTS)))], dt=ti.i32)
            P = ti.Matrix.zero(ti.f64, N_P, lanes)
            S = [ti.Vector.zero(ti.f64, lanes) for _ in ti.static(range(Lane.N))]
            PR = ti.Matrix.zero(ti.f64, Profile.N, lanes)
            PS = ti.Vector.zero(ti.f64, lanes)  # position in the load profile [bins]
            for l in range(lanes):
                for r in ti.static(range(N_P)):
                    P[r, l] = wp[r, base + l]
                for r in ti.static(range(Lane.THETA + 1)):
                    S[r][l] = st[r, base + l]
                S[Lane.TAPER_COS][l] = C[Coef.TAPER_COS0]
                S[Lane.TAPER_SIN][l] = C[Coef.TAPER_SIN0]
                S[Lane.LOAD_COS][l] = P[Param.LOAD_COS0, l]
                S[Lane.LOAD_SIN][l] = P[Param.LOAD_SIN0, l]
                S[Lane.VISIT_BIN][l] = -1.0
                S[Lane.PARKED_BIN][l] = -1.0
                PS[l] = P[Param.PROFILE_POS0, l]
            # three runs: the first half, then the third and the last quarter, over whose x the
            # min/max is kept; a run-time loop over one call site keeps the kernel's AST (and its
            # per-process compile time) a third of three unrolled copies; tracking the first half
            # too costs ~1 % and is reset before it counts
            for ph in range(3):
                if ph == 2:
                    for l in range(lanes):
                        ext[0, base + l] = S[Lane.X_LO][l]
                        ext[1, base + l] = S[Lane.X_HI][l]
                for l in range(lanes):
                    S[Lane.X_LO][l] = S[Lane.X][l]
                    S[Lane.X_HI][l] = S[Lane.X][l]
                i0 = 0
                i1 = K[Count.I_HALF]
                if ph == 1:
                    i0 = K[Count.I_HALF]
                    i1 = K[Count.I_Q3]
                elif ph == 2:
                    i0 = K[Count.I_Q3]
                    i1 = K[Count.N_STEPS]
                _block_steps(i0, i1, S, P, C, K, PR, PS, hist, bins, prof, base, sw)
            if ti.static(sw.angle):
                for l in range(lanes):
                    if S[Lane.PARKED_BIN][l] >= 0.0:
                        _flush_parked(S, l, bins, base, C)
                    if S[Lane.VISIT_BIN][l] >= 0.0:
                        _flush_visit(bins, base + l, S[Lane.VISIT_BIN][l], S[Lane.VISIT_SUM][l],
                                     S[Lane.VISIT_STEPS][l], S[Lane.REVOLUTION][l], C)
            for l in range(lanes):
                ext[2, base + l] = S[Lane.X_LO][l]
                ext[3, base + l] = S[Lane.X_HI][l]
                for r in ti.static(range(Lane.THETA + 1)):
                    st[r, base + l] = S[r][l]
