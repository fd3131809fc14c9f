"""Frequency of the lateral vibration from a sampled history, with sub-Hz resolution.

Two steps, vectorised over any leading axes (one row per wheel):

1. :func:`spectral_peak_frequency` – Hann window, zero-padded FFT, and a parabola through the
   log-magnitude of the peak bin and its neighbours (exact for a Gaussian peak; the Hann peak
   is close to one). Bias: a few hundredths of a bin.
2. :func:`fit_damped_sine` – least squares of ``c + e^(σ t) (A cos ωt + B sin ωt)`` started from
   step 1 (Levenberg-Marquardt on all five parameters). For a limit cycle σ ≈ 0; for a decaying
   wheel σ is its decay rate. The error is set by the noise, not by the bin width.

:func:`dominant_frequency` chains them.
"""
from __future__ import annotations

import numpy as np


def fast_fft_length(n: int) -> int:
    """The smallest 5-smooth number (2^a 3^b 5^c) >= ``n``: pocketfft is several times slower
    on lengths with a large prime factor (8600 = 2^3 5^2 43 took 4x as long as 8640)."""
    best = 1 << max(0, int(n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def spectral_peak_frequency(signal, sample_rate_hz, min_frequency_hz=1.0, max_frequency_hz=None,
                            pad_factor=4):
    """Frequency [Hz] of the largest spectral peak of each row of ``signal`` (..., n).

    Parameters
    ----------
    signal : array_like (..., n)  samples, uniformly spaced
    sample_rate_hz : float  [Hz]
    min_frequency_hz, max_frequency_hz : float  search band [Hz] (max: Nyquist)
    pad_factor : int  zero padding of the FFT (finer grid for the interpolation), rounded up to
        a fast FFT length (:func:`fast_fft_length`)
    """
    y = np.asarray(signal, dtype=float)
    n = y.shape[-1]
    if n < 8:
        raise ValueError("spectral_peak_frequency: need at least 8 samples")
    fs = float(sample_rate_hz)
    y = y - y.mean(axis=-1, keepdims=True)
    nfft = fast_fft_length(int(pad_factor) * n)
    spec = np.abs(np.fft.rfft(y * np.hanning(n), n=nfft, axis=-1))
    freqs = np.fft.rfftfreq(nfft, d=1.0 / fs)
    fmax = 0.5 * fs if max_frequency_hz is None else float(max_frequency_hz)
    band = (freqs >= min_frequency_hz) & (freqs <= fmax)
    band[[0, -1]] = False  # keep a neighbour on both sides
    masked = np.where(band, spec, -np.inf)
    k = np.argmax(masked, axis=-1)
    take = lambda off: np.take_along_axis(spec, (k + off)[..., None], axis=-1)[..., 0]
    tiny = np.finfo(float).tiny
    a, b, c = (np.log(np.maximum(take(o), tiny)) for o in (-1, 0, 1))
    den = a - 2.0 * b + c
    delta = np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)
    return (k + np.clip(delta, -0.5, 0.5)) * fs / nfft


def fit_damped_sine(signal, sample_rate_hz, frequency_hz, iterations=20, chunk_rows=256):
    """Least-squares fit of ``c + e^(σ t)(A cos 2πft + B sin 2πft)`` to each row of ``signal``.

    Parameters
    ----------
    signal : array_like (..., n)  samples [any unit]
    sample_rate_hz : float  [Hz]
    frequency_hz : array_like (...)  start value of f [Hz] (e.g. :func:`spectral_peak_frequency`)
    iterations : int  Levenberg-Marquardt iterations

    Returns
    -------
    dict of arrays (...): ``frequency_hz`` [Hz], ``growth_rate_per_s`` σ [1/s] (t measured from
    the middle of the record), ``amplitude`` sqrt(A² + B²) at the middle, ``offset`` c,
    ``rms_residual`` and ``converged`` (bool).
    """
    y = np.asarray(signal, dtype=float)
    n = y.shape[-1]
    lead = y.shape[:-1]
    y = y.reshape(-1, n)
    f0 = np.broadcast_to(np.asarray(frequency_hz, dtype=float), lead).reshape(-1)
    parts = [_fit_rows(y[i:i + chunk_rows], f0[i:i + chunk_rows], float(sample_rate_hz), int(iterations))
             for i in range(0, y.shape[0], int(chunk_rows))]
    return {k: np.concatenate([p[k] for p in parts]).reshape(lead) for k in parts[0]}


def _fit_rows(y, f0, sample_rate_hz, iterations):
    m, n = y.shape
    t = (np.arange(n) - 0.5 * (n - 1)) / float(sample_rate_hz)  # centred: well conditioned
    scale = np.maximum(np.abs(y - y.mean(axis=1, keepdims=True)).max(axis=1), np.finfo(float).tiny)
    yn = (y - y.mean(axis=1, keepdims=True)) / scale[:, None]
    omega = 2 * np.pi * f0
    sigma = np.zeros(m)

    def linear_part(om, sg):
        e = np.exp(sg[:, None] * t)
        basis = np.stack([np.ones((m, n)), e * np.cos(om[:, None] * t), e * np.sin(om[:, None] * t)], axis=-1)
        coef = np.linalg.solve(np.einsum("mni,mnj->mij", basis, basis) + 1e-300 * np.eye(3),
                               np.einsum("mni,mn->mi", basis, yn)[..., None])[..., 0]
        return coef

    def residual(prm):
        c, A, B, om, sg = prm.T
        e = np.exp(sg[:, None] * t)
        co, si = np.cos(om[:, None] * t), np.sin(om[:, None] * t)
        model = c[:, None] + e * (A[:, None] * co + B[:, None] * si)
        return yn - model, e, co, si

    coef = linear_part(omega, sigma)
    prm = np.column_stack([coef, omega, sigma])
    r, e, co, si = residual(prm)
    cost = np.einsum("mn,mn->m", r, r)
    lam = np.full(m, 1e-3)
    for _ in range(iterations):
        c, A, B, om, sg = prm.T
        osc = A[:, None] * co + B[:, None] * si
        J = np.stack([np.ones((m, n)), e * co, e * si,
                      e * t * (-A[:, None] * si + B[:, None] * co), e * t * osc], axis=-1)
        JtJ = np.einsum("mni,mnj->mij", J, J)
        g = np.einsum("mni,mn->mi", J, r)
        d = np.sqrt(np.maximum(np.einsum("mii->mi", JtJ), np.finfo(float).tiny))
        A_ = JtJ / (d[:, :, None] * d[:, None, :])
        A_ = A_ + lam[:, None, None] * np.eye(5)
        step = np.linalg.solve(A_, (g / d)[..., None])[..., 0] / d
        trial = prm + step
        r2, e2, co2, si2 = residual(trial)
        cost2 = np.einsum("mn,mn->m", r2, r2)
        ok = np.isfinite(cost2) & (cost2 <= cost)
        prm = np.where(ok[:, None], trial, prm)
        r = np.where(ok[:, None], r2, r)
        e = np.where(ok[:, None], e2, e)
        co = np.where(ok[:, None], co2, co)
        si = np.where(ok[:, None], si2, si)
        cost = np.where(ok, cost2, cost)
        lam = np.where(ok, np.maximum(lam * 0.3, 1e-12), lam * 10.0)
    c, A, B, om, sg = prm.T
    rms = np.sqrt(cost / n)
    return {
        "frequency_hz": np.abs(om) / (2 * np.pi),
        "growth_rate_per_s": sg,
        "amplitude": np.hypot(A, B) * scale,
        "offset": c * scale + y.mean(axis=1),
        "rms_residual": rms * scale,
        "converged": np.isfinite(om) & (rms < 0.5),
    }


def dominant_frequency(signal, sample_rate_hz, refine=True, min_frequency_hz=1.0,
                       max_frequency_hz=None):
    """Dominant frequency [Hz] of each row of ``signal`` (..., n).

    The spectral peak (:func:`spectral_peak_frequency`), refined by a damped-sine fit
    (:func:`fit_damped_sine`) when ``refine``; where the fit does not converge or moves the
    frequency by more than two FFT bins, the spectral estimate is kept.
    """
    y = np.asarray(signal, dtype=float)
    f0 = spectral_peak_frequency(y, sample_rate_hz, min_frequency_hz, max_frequency_hz)
    if not refine:
        return f0
    fit = fit_damped_sine(y, sample_rate_hz, f0)
    f1 = fit["frequency_hz"]
    bin_hz = float(sample_rate_hz) / y.shape[-1]
    good = fit["converged"] & (np.abs(f1 - f0) < 2.0 * bin_hz)
    return np.where(good, f1, f0)
