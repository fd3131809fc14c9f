"""Per-revolution angle bins → one revolution's creep force, the drift between revolutions removed.

The engines bin the creep force by wheel angle θ, each of the first S revolutions of a window
in its own slot (``revolution_slots``). :func:`phase_aligned_mean` turns those slots into the
force of one revolution at the phase of the first (``WindowResult.force_angle_aligned_n``), so
that the big per-revolution arrays never leave the engine. See ``docs/wear.md``.
"""
from __future__ import annotations

import numpy as np

CHUNK_WHEELS = 512
"""Wheels per chunk of :func:`phase_aligned_mean` (bounds its FFT temporaries)."""


def phase_aligned_mean(sums, counts, revolutions, steps, plain, workers: int = 1) -> np.ndarray:
    """Creep force per revolution by wheel angle, with the drift between revolutions removed [N].

    A line at ``f1 = (N + δ) f2`` meets the wheel δ cycles later every revolution: in revolution
    k the order-m coefficient of the binned force is ``c_m e^(i 2π δ k)``. A plain average over
    R revolutions keeps ``|sin(π δ R)/(R sin(π δ))|`` of it, a factor that depends on R, not on
    the wheel. This estimator measures the phase advance per revolution of every order,
    ``φ_m = arg Σ_k c_m^(k+1) conj(c_m^(k))``, turns each revolution back by ``k φ_m`` and
    averages: ``ĉ_m = (1/M) Σ_k c_m^(k) e^(−i k φ_m)`` over the M complete revolutions kept
    (``revolution_slots``), the phase of the first revolution. Content locked to the wheel
    (eq. 15's ``nd f2`` load) has φ_m = 0 and is averaged as it is. The mean (order 0) is that
    of the whole window. See ``docs/wear.md``.

    Parameters
    ----------
    sums : (n, S + 1, K) sum over the steps of slot s (revolution s of the window, counted from
        the start angle; slot S: all later ones) and bin k of ``Fτ (Ω dt)/(2π/K)`` [N]
    counts : (n, S + 1, K) number of those steps (whole numbers, any dtype)
    revolutions : (n,) revolutions in the window [-]
    steps : int  steps in the window
    plain : (n, K) mean force per bin over the whole window [N]
        (:meth:`WindowResult.mean_force_by_angle_n`): its mean is kept, and it is returned as it
        is for a wheel with fewer than two complete revolutions in the slots
    workers : int  threads over the chunks of wheels (NumPy's FFTs and ufuncs release the GIL)

    Returns
    -------
    (n, K) force per bin [N]
    """
    plain = np.asarray(plain, dtype=float)
    revolutions = np.asarray(revolutions, dtype=float)
    out = np.empty_like(plain)

    def chunk(lo):
        sl = slice(lo, lo + CHUNK_WHEELS)
        # contiguous (wheel, slot, K) copies: every wheel then meets the same SIMD code paths,
        # so that its result does not depend on the other wheels of the batch (shards)
        out[sl] = _aligned_chunk(plain[sl], np.ascontiguousarray(sums[sl], dtype=float),
                                 np.ascontiguousarray(counts[sl], dtype=float), revolutions[sl], steps)

    starts = range(0, plain.shape[0], CHUNK_WHEELS)
    if workers > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(max_workers=int(workers)) as pool:
            list(pool.map(chunk, starts))
    else:
        for lo in starts:
            chunk(lo)
    return out


def _aligned_chunk(plain, sums, counts, revolutions, steps):
    """:func:`phase_aligned_mean` of (n, K) ``plain`` and (n, S + 1, K) slots → (n, K)."""
    n, n_slots, kb = sums.shape[0], sums.shape[1] - 1, sums.shape[2]   # the last slot: later revolutions
    n_orders = kb // 2 + 1
    width = -(-n_orders // 8) * 8                      # rows a multiple of the SIMD width: no tails
    weight = (revolutions * kb / steps)[:, None]       # Ω dt K / 2π per wheel
    spectra, complete = [], []
    for k in range(n_slots):
        cnt = counts[:, k]
        ok = np.all(cnt > 0, axis=1) & (k + 1 <= revolutions * (1 + 1e-12))
        mean = np.divide(sums[:, k], cnt * weight, out=np.zeros((n, kb)), where=cnt > 0)
        spec = np.zeros((n, width), dtype=complex)
        spec[:, :n_orders] = np.fft.rfft(mean, axis=-1)
        spectra.append(spec if ok.all() else spec * ok[:, None])
        complete.append(ok)
    rho = np.zeros((n, width), dtype=complex)         # Σ_k c^(k+1) conj(c^(k)): phase advance per revolution
    for k in range(n_slots - 1):
        pair = (complete[k] & complete[k + 1])[:, None]
        rho += spectra[k + 1] * np.conj(spectra[k]) if pair.all() else spectra[k + 1] * np.conj(spectra[k]) * pair
    mag = np.abs(rho)
    back = np.divide(np.conj(rho), mag, out=np.ones((n, width), dtype=complex), where=mag > 0)  # e^(−iφ)
    aligned = spectra[0].copy()
    turn = back.copy()
    for k in range(1, n_slots):
        aligned += spectra[k] * turn
        turn *= back
    m = np.sum(complete, axis=0)
    aligned /= np.maximum(m, 1)[:, None]
    # order 0: the mean of the whole window (summed by the FFT: a row reduction's order, and so its
    # last bit, would depend on the number of rows)
    aligned[:, 0] = np.fft.rfft(np.nan_to_num(plain), axis=-1)[:, 0]
    return np.where((m >= 2)[:, None], np.fft.irfft(aligned[:, :n_orders], n=kb, axis=-1), plain)
