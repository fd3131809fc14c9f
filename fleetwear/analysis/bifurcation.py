"""Bifurcation diagrams by simulation (Figs. 5, 7, 9 of Dong & Cao 2022).

The limit-cycle amplitude is followed along one parameter in both directions (numerical
continuation: each point starts from the state the previous point ended in), so a
hysteresis loop of a subcritical Hopf bifurcation shows as two different branches.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.batch import EngineState, WheelBatch
from ..physics import stability
from ..physics.stability import UNITS  # re-exported: fleetwear.analysis.bifurcation.UNITS
from ..physics.wheel import KMH

#: amplitude below which a point counts as at rest [m]
REST_AMPLITUDE_M = 1e-9


@dataclass
class SweepResult:
    """Amplitudes along the sweep; ``values`` in the varied parameter's unit (β, kN or ξ)."""

    vary: str
    values: np.ndarray
    amplitude_m: dict  # "up"/"down" -> (N,) half peak-to-peak of x over the last quarter
    growth_rate_per_s: dict  # "up"/"down" -> (N,) amplitude growth over the last half
    frequency_hz: dict  # "up"/"down" -> (N,) dominant frequency of x
    linear_growth_rate_per_s: np.ndarray
    linear_hopf: list
    fixed: dict
    hopf: list = field(default_factory=list)

    def oscillating(self, direction):
        return ((self.amplitude_m[direction] > REST_AMPLITUDE_M)
                & (self.growth_rate_per_s[direction] > -2.0))


def _operating(params, vary, v_si, beta, load_n, xi):
    speed = params.speed_kmh_from_beta(v_si if vary == "beta" else beta) * KMH
    load = v_si if vary == "load" else load_n
    damp = v_si if vary == "damping" else xi
    return speed, load, damp


def sweep(params, vary, values, beta=1.6, load_n=None, damping_ratio=None, window_s=0.8,
          perturbation_m=1e-8, engine=None) -> SweepResult:
    """Continuation sweeps up and down ``values`` (β [-], P0 [kN] or ξ [-]).

    The up and the down sweep run side by side as two wheels of one batch; each point is a
    window of ``window_s`` [s] that continues from the previous point's state, shifted to the
    new equilibrium. A state at rest gets a ``perturbation_m`` [m] kick so that an unstable
    equilibrium shows.
    """
    from ..engine.taichi_engine import default_engine
    engine = engine or default_engine(params)
    load_n = params.wheel_load_n_default if load_n is None else load_n
    xi = params.damping_ratio_default if damping_ratio is None else damping_ratio
    unit, scale = UNITS[vary]
    vals = np.asarray(values, dtype=float)
    n = vals.size
    order = {"up": np.arange(n), "down": np.arange(n)[::-1]}
    amp = {d: np.zeros(n) for d in order}
    rate = {d: np.zeros(n) for d in order}
    freq = {d: np.full(n, np.nan) for d in order}
    state = prev_eq = last = None
    rec_every = 4
    for k in range(n):
        idx = np.array([order["up"][k], order["down"][k]])
        speed, load, damp = _operating(params, vary, vals[idx] * scale, beta, load_n, xi)
        batch = WheelBatch.from_values(params, speed_m_s=np.broadcast_to(speed, 2).copy(),
                                       load_n=np.broadcast_to(load, 2).copy(),
                                       damping_ratio=np.broadcast_to(damp, 2).copy())
        eq = stability.steady_sliding(params, batch.speed_m_s, batch.load_n)
        if state is None:
            state = EngineState.steady_sliding(params, batch, perturbation_m=perturbation_m)
        else:
            x = state.x_m + (eq[0] - prev_eq[0])
            z = state.z_m + (eq[2] - prev_eq[2])
            at_rest = last.amplitude_m < perturbation_m
            x = np.where(at_rest, eq[0] + perturbation_m, x)
            v = np.where(at_rest, 0.0, state.v_m_s)
            z = np.where(at_rest, eq[2], z)
            state = EngineState.from_xvz(params, batch, x, v, z, t_s=state.t_s, theta_rad=state.theta_rad)
        last = engine.run(batch, state, window_s, record_every=rec_every, record=("x",))
        state, prev_eq = last.state, eq
        f = last.frequency_hz(signal="x", last_fraction=0.25)
        for j, d in enumerate(("up", "down")):
            amp[d][idx[j]] = last.amplitude_m[j]
            rate[d][idx[j]] = last.growth_rate_per_s[j]
            freq[d][idx[j]] = f[j]
    speed, load, damp = _operating(params, vary, vals * scale, beta, load_n, xi)
    lin_rate, _ = stability.growth_rate(params, speed, load, damp)
    lin = [p["value"] / scale for p in stability.hopf_points(
        params, vary, beta=beta, load_n=load_n, damping_ratio=xi,
        value_range=(vals.min() * scale, vals.max() * scale))]
    fixed = {k: v for k, v in (("beta", beta), ("load_kn", load_n / 1e3), ("damping_ratio", xi))
             if not k.startswith(vary[:4])}
    res = SweepResult(vary, vals, amp, rate, freq, lin_rate, lin, fixed)
    res.hopf = detect_hopf(res)
    return res


def _rate_zero(values, rate, amplitude, idx):
    """Zero of the measured decay rate, extrapolated linearly from rest-side points ``idx``
    whose amplitude is still far above round-off (there the measured rate is the linear one)."""
    ok = [i for i in idx if 0 <= i < values.size and amplitude[i] > 1e-16 and rate[i] < -1e-3]
    if len(ok) < 2:
        return None
    slope, icpt = np.polyfit(values[ok[:2]], rate[ok[:2]], 1)
    return float(-icpt / slope) if slope != 0 else None


def _amplitude_zero(values, amplitude, converged, idx):
    """Zero of A², extrapolated from converged oscillating points ``idx`` (A² is linear in the
    distance from a supercritical Hopf point)."""
    ok = [i for i in idx if 0 <= i < values.size and converged[i]]
    if len(ok) < 2:
        return None, ok
    slope, icpt = np.polyfit(values[ok[:2]], amplitude[ok[:2]] ** 2, 1)
    return (float(-icpt / slope) if slope != 0 else None), ok


def detect_hopf(res: SweepResult) -> list:
    """Hopf points seen in the sweeps, each judged super- or subcritical.

    An onset is where a sweep arriving from rest starts to oscillate. Its location is the zero
    of the measured decay rate, extrapolated from the two rest points before it (there the
    simulated rate equals the linear one); failing that, on a supercritical branch, the zero
    of A² extrapolated from the branch; failing that, the middle of the bracketing interval.

    It is **subcritical** when the up and down sweeps disagree beside it (hysteresis: both
    settled, amplitudes a factor 3 apart), or when the branch does not follow the square-root
    law towards it: the amplitude at the oscillating point nearest the onset exceeds 1.2× the
    √-law value scaled from the next point (a finite amplitude at the Hopf point, the mark of
    a fold beyond it). Otherwise supercritical.
    """
    v = res.values
    out = []
    osc = {d: res.oscillating(d) for d in ("up", "down")}
    settled = {d: np.abs(res.growth_rate_per_s[d]) < 1.0 for d in osc}
    converged = {d: osc[d] & settled[d] for d in osc}
    for i in range(v.size - 1):
        for d in ("up", "down"):
            if osc[d][i] == osc[d][i + 1]:
                continue
            step = 1 if osc[d][i + 1] else -1
            if (d == "up") != (step == 1):
                continue  # this sweep leaves the branch here; the other one arrives from rest
            i_osc = i + 1 if step == 1 else i
            i_rest = i if step == 1 else i + 1
            amp, rate = res.amplitude_m[d], res.growth_rate_per_s[d]
            value = _rate_zero(v, rate, amp, [i_rest, i_rest - step, i_rest - 2 * step])
            # branch points to judge the √ law by; a point sitting on the Hopf point itself
            # (within a quarter of the grid spacing) has not settled and says nothing
            h = abs(v[1] - v[0])
            ref0 = min(res.linear_hopf, key=lambda x: abs(x - v[i_osc])) if res.linear_hopf else None
            cand = [i_osc + k * step for k in range(4)]
            if ref0 is not None:
                cand = [j for j in cand if 0 <= j < v.size and abs(v[j] - ref0) > 0.25 * h]
            a0, branch = _amplitude_zero(v, amp, converged[d], cand[:3])
            method = "decay rate"
            other = "down" if d == "up" else "up"
            win = np.arange(max(i - 2, 0), min(i + 4, v.size))
            both = win[settled[d][win] & settled[other][win]]
            hi = np.maximum(res.amplitude_m[d][both], res.amplitude_m[other][both])
            lo = np.minimum(res.amplitude_m[d][both], res.amplitude_m[other][both])
            hysteresis = bool(np.any((hi > REST_AMPLITUDE_M) & (hi > 3.0 * lo)))
            jump = False
            if len(branch) >= 2:
                guess = value if value is not None else 0.5 * (v[i] + v[i + 1])
                ref = res.linear_hopf and min(res.linear_hopf, key=lambda h: abs(h - guess)) or guess
                d1, d2 = abs(v[branch[0]] - ref), abs(v[branch[1]] - ref)
                if d2 > d1 > 0:
                    jump = bool(amp[branch[0]] > 1.2 * amp[branch[1]] * np.sqrt(d1 / d2))
            subcritical = hysteresis or jump
            if value is None:
                # A² extrapolation holds only on a supercritical branch; otherwise the bracket
                if a0 is not None and not subcritical:
                    value, method = a0, "amplitude"
                else:
                    value, method = 0.5 * (v[i] + v[i + 1]), "bracket"
            lin = min(res.linear_hopf, key=lambda h: abs(h - value)) if res.linear_hopf else None
            out.append({"value": float(value), "linear_value": lin, "method": method,
                        "kind": "subcritical" if subcritical else "supercritical",
                        "hysteresis": hysteresis, "jump": jump, "sweep": d,
                        "direction": "destabilising" if step == 1 else "stabilising"})
    out.sort(key=lambda h: h["value"])
    return out
