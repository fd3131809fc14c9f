"""The ``"dynamics"`` and ``"wear"`` sections: the engines on the plain window, and the cost of
binning the creep force by wheel angle."""
from __future__ import annotations

import numpy as np

from .common import alternate, best_wall_and_cpu, rounded, timed_fleet
from .peers import amplitude_error

#: angle bins of the wear benchmark: the wear-measure bins the growth model uses
#: (``growth.window.FORCE_BINS``; the profile itself has 512 points), each of the first 2
#: revolutions apart, as the coherent bound runs them
WEAR_BINS = 256
WEAR_SLOTS = 2
#: window of the wear benchmark [s]: a fleet window is R = 20 revolutions of the slowest wheel
#: (0.69 s at 300 km/h, 920 mm); the per-window costs (the bins' buffer, the phase-aligned mean)
#: are weighed against a window of that order, not against the 0.02 s dynamics window
WEAR_WINDOW_S = 0.5
#: engines whose accuracy sample also records x (for the frequency error)
RECORDING = ("taichi", "numpy")


def accuracy_sample(params, dt_s, speeds_kmh, duration_s, say=None):
    """The accuracy sample (start 1e-7 m off steady sliding, so the unstable wheels are near
    their limit cycle) and its Radau reference at rtol 1e-10: ``(batch, state, reference)``."""
    from ..engine.batch import EngineState, WheelBatch
    from ..engine.scipy_reference import RadauReference
    batch = WheelBatch.from_values(params, speed_kmh=np.asarray(speeds_kmh, dtype=float))
    state = EngineState.steady_sliding(params, batch, perturbation_m=1e-7)
    if say:
        say(f"Radau reference on {batch.n_wheels} wheels, {duration_s} s ...")
    ref = RadauReference(params, dt_s=dt_s).run(batch, state, duration_s, record_every=2, record=("x",))
    return batch, state, ref


def sample_errors(engines, batch, state, duration_s, ref):
    """Largest relative amplitude and frequency errors of each engine against ``ref`` on the
    accuracy sample [-]: ``(amplitude, frequency)``, each name → error (frequency only for
    the engines that record histories)."""
    amp, freq = {}, {}
    for name, eng in engines.items():
        if name in RECORDING:
            r = eng.run(batch, state, duration_s, record_every=2, record=("x",))
            freq[name] = float(np.max(np.abs(r.frequency_hz() / ref.frequency_hz() - 1.0)))
        else:
            r = eng.run(batch, state, duration_s)
        amp[name] = amplitude_error(r, ref)
    return amp, freq


def dynamics_rates(params, engines, sizes, duration_s, repeats, say=None, on_size=None):
    """Throughput of each engine (name → engine) on the timed fleet of each size [wheel-s/s]:
    ``{(name, n): rate}``. A warm-up window first (compile, or Taichi's offline cache), then
    the engines alternate, the best of ``repeats`` (int, or name → int) counting."""
    rates = {}
    for n in sizes:
        batch, state = timed_fleet(params, n)
        for eng in engines.values():
            eng.run(batch, state, 10 * eng.dt_s)
        best = alternate({k: (lambda e=e: e.run(batch, state, duration_s)) for k, e in engines.items()}, repeats)
        for k in engines:
            rates[(k, n)] = n * duration_s / best[k]
            if say:
                say(f"{k:13s} {n:6d} wheels: {rates[(k, n)]:.4g} wheel-s/s")
        if on_size:
            on_size()
    return rates


def wear_cost(params, tengine, n, wear_window_s=WEAR_WINDOW_S, slots=WEAR_SLOTS, repeats=5, say=None) -> dict:
    """The ``"wear"`` section: a fleet-like window of ``n`` wheels with and without the creep
    force binned by wheel angle (:data:`WEAR_BINS`, ``slots`` revolution slots) on Taichi."""
    batch, state = timed_fleet(params, n)
    tengine.run(batch, state, 10 * tengine.dt_s, angle_bins=WEAR_BINS, revolution_slots=slots)
    wear_s = float(wear_window_s)
    plain = binned = (np.inf, np.inf)
    for _ in range(max(2, repeats // 2)):  # windows 25x the dynamics one: fewer repeats
        plain = np.minimum(plain, best_wall_and_cpu(lambda: tengine.run(batch, state, wear_s), 1))
        binned = np.minimum(binned, best_wall_and_cpu(lambda: tengine.run(
            batch, state, wear_s, angle_bins=WEAR_BINS, revolution_slots=slots), 1))
    wear = {"wheels": int(n), "angle_bins": WEAR_BINS, "revolution_slots": slots, "window_s": rounded(wear_s),
            "wheel_seconds_per_second": rounded(n * wear_s / binned[0]),
            "slowdown": rounded(binned[0] / plain[0] - 1.0, 3),
            "slowdown_cpu": rounded(binned[1] / plain[1] - 1.0, 3)}
    if say:
        say(f"taichi {n:6d} wheels with {WEAR_BINS} angle bins, {slots} revolution slots: slowdown "
            f"{wear['slowdown']:.1%} wall, {wear['slowdown_cpu']:.1%} CPU")
    return wear
