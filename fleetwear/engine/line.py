"""The creep-force line f1 of a simulated window: where it is searched and how it is measured
(the fleet's ``frequency_hz``, the growth windows' lock, the paper's spectra)."""
from __future__ import annotations

import numpy as np

from ..errors import UserInputError

LINE_BAND = (0.75, 1.25)
"""Where the limit cycle's line is searched, as fractions of the lateral mode's f_n [-]. The
cycle's frequency is the mode's, pulled by the friction (harmonic balance: 576-582 Hz over
200-310 km/h, docs/wear.md §10) or by a lock (a few Hz). Outside lie the forced responses to a
large polygon's own orders: a pair order a ≈ N/2 at ~290 Hz and its third harmonic 3a ≈ 1.5 N
at ~860 Hz, which in a wheel with a 10 µm order-11 polygon is stronger than the line itself
(270 km/h, 920 mm: 210 N at 33 f2 = 857 Hz against 176 N at the locked 22 f2 = 571 Hz)."""


def self_excited_line_hz(result, min_frequency_hz, last_fraction=0.5, max_frequency_hz=None):
    """Frequency [Hz] of the creep-force line in ``min_frequency_hz`` .. ``max_frequency_hz``
    (default 3 ``min_frequency_hz``), per wheel.

    Lower lines (the nd·f2 response to eq. 15's dynamic load) are removed by an FFT high-pass
    before the peak is located and refined (:func:`fleetwear.engine.signal.dominant_frequency`).
    """
    from .signal import dominant_frequency
    f = result.force_n
    seg = f[..., int(round(f.shape[-1] * (1 - last_fraction))):]
    fs = 1.0 / (result.dt_s * result.record_every)
    spec = np.fft.rfft(seg - seg.mean(axis=-1, keepdims=True), axis=-1)
    spec[..., np.fft.rfftfreq(seg.shape[-1], 1.0 / fs) < min_frequency_hz] = 0.0
    high = np.fft.irfft(spec, n=seg.shape[-1], axis=-1)
    top = 3.0 * min_frequency_hz if max_frequency_hz is None else max_frequency_hz
    return dominant_frequency(high, fs, min_frequency_hz=min_frequency_hz, max_frequency_hz=top)


LINE_METHODS = ("refined", "spectral")
"""How the creep-force line f1 is measured (``line_method`` of the fleet run and the growth windows):

* ``"refined"`` - :func:`self_excited_line_hz`: high-pass, FFT
  peak, then a damped-sine least-squares fit per wheel (about 25 ms per wheel and step on
  one core, over 90 % of a run's time);
* ``"spectral"`` - the FFT peak alone (:func:`fleetwear.engine.signal.spectral_peak_frequency`
  over the same last half of the window, searched in the same :data:`LINE_BAND`): about 40 times
  cheaper; on 194 self-excited wheels of a 20-revolution window it differed from
  ``"refined"`` by 0.005 Hz rms (0.07 Hz at most; FFT bin 2.4 Hz).
"""

DEFAULT_LINE_METHOD = "spectral"  # FFT peak, interpolated (sub-Hz); 40x faster than the fit, same line to 0.07 Hz
"""``line_method`` of :func:`run_fleet` and :func:`simulate_into` when not given."""

def check_line_method(method: str) -> str:
    """``method`` if it is one of :data:`LINE_METHODS`, else a one-line :class:`UserInputError`."""
    if method not in LINE_METHODS:
        raise UserInputError("line_method", method, f"one of {', '.join(LINE_METHODS)}")
    return method


LINE_CHUNK_WHEELS = 256
"""Wheels analysed at a time by :func:`creep_force_line_hz` (bounds its memory)."""


def creep_force_line_hz(params, result, self_excited, method: str = "refined",
                        chunk_wheels: int | None = None) -> np.ndarray:
    """f1 [Hz] of the self-excited wheels of a window (NaN for the others); see
    :data:`LINE_METHODS`. Only the self-excited wheels are analysed, ``chunk_wheels`` at a
    time (default :data:`LINE_CHUNK_WHEELS`; the FFTs' temporaries are several times the
    force history, and every wheel is analysed on its own, so the chunking changes nothing
    in the result)."""
    from dataclasses import replace
    check_line_method(method)
    se = np.flatnonzero(np.asarray(self_excited, dtype=bool))
    out = np.full(np.size(self_excited), np.nan)
    f_min, f_max = (b * params.natural_frequency_hz for b in LINE_BAND)   # outside: a polygon's forced lines
    fs = 1.0 / (result.dt_s * result.record_every)
    chunk = int(chunk_wheels or LINE_CHUNK_WHEELS)
    for lo in range(0, se.size, chunk):
        idx = se[lo:lo + chunk]
        f = result.force_n[idx]
        with np.errstate(all="ignore"):
            if method == "refined":
                out[idx] = self_excited_line_hz(replace(result, force_n=f), f_min, max_frequency_hz=f_max)
            else:
                from .signal import spectral_peak_frequency
                seg = f[:, int(round(f.shape[-1] * 0.5)):]   # the last half, as self_excited_line_hz
                out[idx] = spectral_peak_frequency(seg, fs, min_frequency_hz=f_min, max_frequency_hz=f_max,
                                                   pad_factor=2)
    return out
