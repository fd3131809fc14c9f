"""Accuracy studies of the scheme (its command line is ``studies/accuracy.py``).

* :func:`convergence_study` – error of the end state on a halving sequence of steps against a
  fine solution (the observed order is log2 of successive error ratios);
* :func:`radau_agreement` – limit-cycle amplitude and frequency of the Taichi engine against
  :class:`~fleetwear.engine.scipy_reference.RadauReference`;
* :func:`study` – the first on the cases of ``docs/numerics.md`` §3 and, with ``radau``, the
  second on those of §5.

The numbers quoted in ``docs/numerics.md`` come from this module.
"""
from __future__ import annotations

import numpy as np

from ..presets import load_preset
from .base import DEFAULT_DT_S
from .batch import EngineState, WheelBatch


def _engine(params, dt_s, backend):
    if backend == "numpy":
        from .numpy_reference import NumpyEngine
        return NumpyEngine(params, dt_s=dt_s)
    from .taichi_engine import default_engine
    return default_engine(params, dt_s=dt_s)


def convergence_study(params, speeds_kmh, duration_s=0.02, dts=(8e-5, 4e-5, 2e-5, 1e-5, 5e-6),
                      reference_dt_s=6.25e-7, perturbation_m=1e-7, backend="taichi") -> dict:
    """End-state error against a fine solution for each step in ``dts`` [s].

    The error is max(|Δx|/A, |Δẋ|/(ωA)) with A the amplitude of the fine solution over the last
    quarter and ω = 2π·580 Hz (dimensionless). Returns ``{"dts": ..., "errors": (n_speeds, n_dts),
    "orders": (n_speeds, n_dts − 1)}``.
    """
    b = WheelBatch.from_values(params, speed_kmh=np.asarray(speeds_kmh, dtype=float))
    s = EngineState.steady_sliding(params, b, perturbation_m=perturbation_m)
    ref = _engine(params, reference_dt_s, backend).run(b, s, duration_s)
    A = np.maximum(ref.amplitude_m, 1e-30)
    w = 2 * np.pi * 580.0
    errs = []
    for dt in dts:
        r = _engine(params, dt, backend).run(b, s, duration_s)
        errs.append(np.maximum(np.abs(r.state.x_m - ref.state.x_m) / A,
                               np.abs(r.state.v_m_s - ref.state.v_m_s) / (w * A)))
    errs = np.array(errs).T
    with np.errstate(divide="ignore", invalid="ignore"):
        orders = np.log2(errs[:, :-1] / errs[:, 1:])
    return {"speeds_kmh": list(map(float, speeds_kmh)), "dts": list(dts), "errors": errs, "orders": orders}


def radau_agreement(params, speeds_kmh, duration_s, perturbation_m=1e-7, dt_s=DEFAULT_DT_S, record_every=2,
                    backend="taichi") -> dict:
    """Relative amplitude / frequency differences and verdicts of an engine against Radau."""
    from .scipy_reference import RadauReference
    b = WheelBatch.from_values(params, speed_kmh=np.asarray(speeds_kmh, dtype=float))
    s = EngineState.steady_sliding(params, b, perturbation_m=perturbation_m)
    ref = RadauReference(params, dt_s=dt_s).run(b, s, duration_s, record_every=record_every, record=("x",))
    r = _engine(params, dt_s, backend).run(b, s, duration_s, record_every=record_every, record=("x",))
    return {
        "speeds_kmh": list(map(float, speeds_kmh)),
        "amplitude_m": r.amplitude_m, "amplitude_radau_m": ref.amplitude_m,
        "amplitude_rel_error": r.amplitude_m / ref.amplitude_m - 1.0,
        "frequency_hz": r.frequency_hz(), "frequency_radau_hz": ref.frequency_hz(),
        "frequency_rel_error": r.frequency_hz() / ref.frequency_hz() - 1.0,
        "self_excited": r.self_excited(), "self_excited_radau": ref.self_excited(),
        "radau_wall_s": ref.extra["wall_s"],
    }


def _jsonable(d):
    return {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def study(radau: bool = False, backend: str = "taichi") -> dict:
    """The numbers of ``docs/numerics.md`` §3 and §5, JSON-ready: :func:`convergence_study` on
    both presets (seconds) and, with ``radau``, :func:`radau_agreement` inside and outside the
    calibrated preset's self-excited band and on the literal preset (about 40 s more)."""
    out = {}
    cal = load_preset("dong-cao-2022-calibrated")
    lit = load_preset("dong-cao-2022")
    out["convergence_calibrated"] = _jsonable(convergence_study(cal, [100.0, 180.0, 288.0], backend=backend))
    out["convergence_literal"] = _jsonable(convergence_study(lit, [100.0, 300.0], backend=backend))
    if radau:
        out["radau_calibrated_inside"] = _jsonable(radau_agreement(cal, [180.0, 288.0], 0.06, backend=backend))
        out["radau_calibrated_outside"] = _jsonable(radau_agreement(cal, [27.0, 342.0], 0.04, perturbation_m=1e-8,
                                                                    backend=backend))
        out["radau_literal"] = _jsonable(radau_agreement(lit, [100.0, 300.0], 0.04, perturbation_m=1e-8,
                                                         backend=backend))
    return out
