"""The state the growth models march: each wheel's profile (:class:`WheelProfiles`), and the
keyed random roughness a wheel starts from (:func:`initial_roughness`), as if just reprofiled:
growth needs a seed. The single-wheel studies and the fleet start their wheels alike from here."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import UserInputError
from ..io.schema import N_PROFILE_BINS
from ..streams import uniforms
from .window import MAX_MARCHED_ORDER

#: rms of the roughness a wheel starts from when none is given [µm] (the fleet's default
#: residual median; an assumption, docs/config.md)
INITIAL_ROUGHNESS_UM = 1.0
#: the roughness covers orders 1 .. this (every marched order has a seed)
ROUGHNESS_MAX_ORDER = MAX_MARCHED_ORDER


@dataclass
class WheelProfiles:
    """Diameters and radius deviations of a batch of wheels (wheel-fixed frame).

    Attributes
    ----------
    diameter_m : (n,) mean diameter D [m]
    deviation_m : (n, K) radius deviation δr(θ) from D/2 at the bin centres θ_k = 2π (k + ½)/K [m] (mean zero)
    """

    diameter_m: np.ndarray
    deviation_m: np.ndarray

    @classmethod
    def round(cls, diameter_m, n_bins=N_PROFILE_BINS):
        d = np.atleast_1d(np.asarray(diameter_m, dtype=float)).copy()
        return cls(d, np.zeros((d.size, n_bins)))

    @property
    def radius_m(self) -> np.ndarray:
        """Absolute radius r(θ) = D/2 + δr(θ) [m], (n, K)."""
        return 0.5 * self.diameter_m[:, None] + self.deviation_m

    def copy(self) -> "WheelProfiles":
        return WheelProfiles(self.diameter_m.copy(), self.deviation_m.copy())

    def batch_at_diameters(self, batch, index=None):
        """The profile owns a wheel's diameter; the engine's :class:`~fleetwear.engine.batch.WheelBatch`
        carries a copy. ``batch`` (or its wheels ``index``) at these wheels' worn diameters: the
        one place a batch takes them."""
        sub = batch if index is None else batch.subset(index)
        return dataclasses.replace(sub, diameter_m=(self.diameter_m if index is None else self.diameter_m[index]).copy())


def roughness_from_phases(amplitude_um, phases_rad, n_bins: int) -> np.ndarray:
    """A random roughness [m] of rms ``amplitude_um`` µm spread evenly over orders 1 ..
    ``phases_rad.shape[-1]`` at the given phases (``phases_rad``: (n, n_orders) for an (n,)
    amplitude, or (n_orders,) for a scalar); each order then has the level
    ``20 lg(amplitude_um) − 10 lg(n_orders)`` dB re 1 µm."""
    amp = np.asarray(amplitude_um, dtype=float)
    if amp.ndim > 1 or not np.all(np.isfinite(amp)) or np.any(amp < 0):
        raise UserInputError("residual amplitude_um", amplitude_um, "finite amplitudes >= 0 [µm]")
    k = int(n_bins)
    a = np.atleast_1d(amp)
    phases = np.asarray(phases_rad, dtype=float).reshape(a.size, -1)
    n_orders = phases.shape[1]
    per_order = a[:, None] * 1e-6 * np.sqrt(2.0 / n_orders)  # Σ A²/2 = rms²
    spec = np.zeros((a.size, k // 2 + 1), dtype=complex)
    spec[:, 1:n_orders + 1] = 0.5 * k * per_order * np.exp(1j * phases)
    r = np.fft.irfft(spec, n=k, axis=-1)
    return r[0] if amp.ndim == 0 else r


def roughness_orders(n_bins: int, max_order: int = ROUGHNESS_MAX_ORDER) -> int:
    """Orders of a roughness profile: ``min(max_order, (n_bins - 1) // 2)`` (checked)."""
    k = int(n_bins)
    if k < 3:
        raise UserInputError("n_bins", n_bins, "at least 3 samples per revolution")
    n_orders = min(int(max_order), (k - 1) // 2)
    if n_orders < 1:
        raise UserInputError("max_order", max_order, "an order >= 1")
    return n_orders


def initial_roughness(seed: int, wheel_ids, rms_um, n_bins: int = N_PROFILE_BINS,
                      max_order: int = ROUGHNESS_MAX_ORDER) -> np.ndarray:
    """The roughness [m], (n, n_bins), a wheel starts from: rms ``rms_um`` (n,) [µm] over orders
    1 .. ``max_order``, phases keyed on (``seed``, wheel id, order), so that a wheel of a fleet
    run and the same wheel in :func:`evolve` start alike (:mod:`fleetwear.streams`)."""
    ids = np.atleast_1d(np.asarray(wheel_ids, dtype=np.int64))
    n_orders = roughness_orders(n_bins, max_order)
    orders = np.arange(1, n_orders + 1, dtype=np.int64)
    phases = 2.0 * np.pi * uniforms(seed, "initial_phase", ids[:, None], orders[None, :])
    rms = np.broadcast_to(np.asarray(rms_um, dtype=float), ids.shape)
    return roughness_from_phases(rms, phases.reshape(ids.size, n_orders), n_bins).reshape(ids.size, -1)
