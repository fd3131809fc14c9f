"""One wheel (or a few) simulated over R revolutions: time histories, phase portrait,
creep-force spectrum (Figs. 6, 8a,b and 10a of Dong & Cao 2022)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.batch import EngineState, WheelBatch
from ..engine.line import LINE_BAND, self_excited_line_hz
from ..physics import wheel

#: record every this many steps (dt = 2e-5 s → 12.5 kHz, well above the 580 Hz line)
RECORD_EVERY = 4


@dataclass
class WheelRun:
    """A simulated window for a batch of wheels and what was measured on it."""

    batch: WheelBatch
    result: object  # engine.batch.WindowResult
    revolutions: float
    self_excited: np.ndarray
    frequency_hz: np.ndarray  # dominant line of the creep force over the last half [Hz]
    amplitude_m: np.ndarray  # limit-cycle amplitude (half peak-to-peak of x, last quarter) [m]
    rotation_hz: np.ndarray  # f2 = V/(πD) [Hz]

    @property
    def polygon_order_exact(self) -> np.ndarray:
        """f1/f2 (eq. 4 of the paper), unrounded [-]."""
        return self.frequency_hz / self.rotation_hz


def simulate(params, speed_kmh, load_n=None, damping_ratio=None, kd=None, nd=None,
             diameter_m=None, revolutions=40.0, angle_bins=0, perturbation_m=1e-8,
             engine=None, load_profile_n=None) -> WheelRun:
    """Simulate wheels from steady sliding (+ a small kick) for ``revolutions`` turns.

    The window is ``revolutions / f2`` of the slowest wheel. Histories of x, ẋ, z and Fτ are
    recorded every ``RECORD_EVERY`` steps; with ``angle_bins`` the creep force is also binned by
    wheel angle (the input of the wear model).
    """
    from ..engine.taichi_engine import default_engine
    engine = engine or default_engine(params)
    batch = WheelBatch.from_values(params, speed_kmh=speed_kmh, load_n=load_n,
                                   damping_ratio=damping_ratio, dynamic_load_coefficient=kd,
                                   dynamic_load_ratio=nd, diameter_m=diameter_m)
    f2 = wheel.rotation_frequency(batch.speed_m_s, batch.diameter_m)
    duration = float(np.ceil(revolutions / f2.min() / engine.dt_s) * engine.dt_s)
    state = EngineState.steady_sliding(params, batch, perturbation_m=perturbation_m)
    res = engine.run(batch, state, duration, record_every=RECORD_EVERY, angle_bins=angle_bins,
                     load_profile_n=load_profile_n)
    lo, hi = (b * params.natural_frequency_hz for b in LINE_BAND)
    freq = self_excited_line_hz(res, lo, max_frequency_hz=hi)
    return WheelRun(batch, res, revolutions, res.self_excited(), freq, res.amplitude_m, f2)


def force_spectrum(run: WheelRun, last_fraction=0.5):
    """One-sided amplitude spectrum of Fτ − mean over the last part of the window.

    Returns (frequency_hz (M,), amplitude_n (n_wheels, M)), Hann window, amplitude-corrected.
    """
    f = run.result.force_n
    start = int(round(f.shape[-1] * (1 - last_fraction)))
    seg = f[..., start:]
    seg = seg - seg.mean(axis=-1, keepdims=True)
    w = np.hanning(seg.shape[-1])
    spec = np.abs(np.fft.rfft(seg * w, axis=-1)) * 2.0 / w.sum()
    fs = 1.0 / (run.result.dt_s * run.result.record_every)
    return np.fft.rfftfreq(seg.shape[-1], 1.0 / fs), spec
