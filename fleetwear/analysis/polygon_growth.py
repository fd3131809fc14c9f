"""From dynamics windows to mileage: the wheel's out-of-round profile grows by wear.

A dynamics window of R revolutions gives the creep force binned by the wheel-fixed angle θ,
each of its first revolutions apart: the wear per revolution ``Δr(θ) = Kw F(θ) / (ρ b)``
(eq. 2 of Dong & Cao 2022). A vibration at ``f1 = (N + δ) f2`` meets the wheel δ cycles later
on every revolution. :func:`fleetwear.engine.revolutions.phase_aligned_mean` measures that drift per order and turns
the revolutions back onto the first before averaging them, so the per-revolution pattern is
the wheel's wear in one revolution, whatever R (a plain average would keep only
``|sin(π δ R)/(R sin(π δ))|`` of the order-N part, a function of the window, not of the
wheel). A mileage step of ``step_km`` then removes that pattern ``1000 step_km / (π D)``
times in the wheel-fixed frame: the vibration is taken to keep its phase against the wheel
from one revolution and one step to the next (phase lock), which is how the field's
polygons build up at ``round(f1/f2)``.

Every step's window starts the same way: a spin-up from steady sliding (not counted), then
the measured window from wheel angle θ = 0. Without contact feedback the pattern depends on
the operating point alone, so the polygon grows linearly with mileage and the result does
not depend on the mileage step or on R (tested). See ``docs/wear.md``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.batch import EngineState, WheelBatch
from ..errors import UserInputError
from ..physics import polygon, wear, wheel

N_BINS = 512  # profile resolution: 512 points round the wheel, 5.6 mm at 920 mm (docs/wear.md)
#: wheel-angle bins of the creep force in the kernel: 256 resolve orders up to 128 (the band of
#: interest is 10-40) at a third of the kernel cost of 512 (docs/performance.md); the wear
#: pattern is interpolated spectrally onto the N_BINS-point profile
FORCE_BINS = 256


def resample_periodic(values, n_out):
    """Band-limited (FFT) resampling of periodic rows (..., n_in) onto ``n_out`` points."""
    v = np.asarray(values, dtype=float)
    n_in = v.shape[-1]
    if n_in == n_out:
        return v
    spec = np.fft.rfft(v, axis=-1)
    keep = min(n_in, n_out) // 2 + 1
    out = np.zeros(v.shape[:-1] + (n_out // 2 + 1,), dtype=complex)
    out[..., :keep] = spec[..., :keep]
    if n_in < n_out and n_in % 2 == 0:
        out[..., n_in // 2] *= 0.5  # split the Nyquist term of the coarse grid
    return np.fft.irfft(out, n=n_out, axis=-1) * (n_out / n_in)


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
    def round(cls, diameter_m, n_bins=N_BINS):
        d = np.atleast_1d(np.asarray(diameter_m, dtype=float)).copy()
        return cls(d, np.zeros((d.size, n_bins)))

    @property
    def radius_m(self) -> np.ndarray:
        """Absolute radius r(θ) = D/2 + δr(θ) [m], (n, K)."""
        return 0.5 * self.diameter_m[:, None] + self.deviation_m

    def copy(self) -> "WheelProfiles":
        return WheelProfiles(self.diameter_m.copy(), self.deviation_m.copy())


def window_duration_s(batch: WheelBatch, revolutions, dt_s) -> float:
    """Window that gives the slowest-turning wheel ``revolutions`` turns, in whole steps [s]."""
    f2 = wheel.rotation_frequency(batch.speed_m_s, batch.diameter_m)
    return float(np.ceil(revolutions / f2.min() / dt_s) * dt_s)


def _bins_to_points(per_bin, n_points):
    """Values on K bins [2πk/K, 2π(k+1)/K) → values at the profile's bin centres on n points."""
    kb = per_bin.shape[-1]
    spec = np.fft.rfft(per_bin, axis=-1)
    # shift from the coarse bin centres (k+½)/K to the fine ones (j+½)/n: phase of each order
    m = np.arange(spec.shape[-1])
    spec = spec * np.exp(2j * np.pi * m * (0.5 / n_points - 0.5 / kb))
    return np.maximum(resample_periodic(np.fft.irfft(spec, n=kb, axis=-1), n_points), 0.0)


def apply_window_wear(params, profiles: WheelProfiles, result, step_km,
                      contact_stiffness_n_per_m=0.0, load_n=None) -> np.ndarray:
    """Remove the wear of ``step_km`` [km], scaled from the window ``result``; in place.

    Without feedback the per-revolution pattern ``W(θ)`` is removed ``n`` times (the step's
    revolutions). With a contact stiffness k_c the pattern contains the quasi-static response
    to the profile, ``w̄ k_c δr(θ)/P0`` (friction ∝ load on the sliding branch), which levels
    the profile at the rate ``λ = w̄ k_c / P0`` per revolution; that part is integrated exactly
    over the step and the rest ``D(θ)`` is held: ``δr ← δr e^(−λn) − D (1 − e^(−λn))/λ``.

    The window's creep force is averaged over the steps that fell in each angle bin
    (``WindowResult.mean_force_by_angle_n``): a bin spans a non-integer number of steps, and a
    plain sum would print that ±1-step sampling pattern (~1 % of the mean wear) into the profile.

    Returns the mean radial wear of the step per wheel [m]. Wear never adds material: the
    radius at every θ can only decrease (eq. 3).
    """
    force = result.force_angle_aligned_n if result.force_angle_aligned_n is not None \
        else result.mean_force_by_angle_n()
    per_rev = np.maximum(wear.wear_depth_per_pass(
        force, params.wear_coefficient_kg_per_n_m,
        params.wear_density_kg_per_m3, params.wear_band_width_m), 0.0)
    k = profiles.deviation_m.shape[1]
    if per_rev.shape[1] != k:  # force bins → profile points (bin centres are offset by half a bin)
        per_rev = _bins_to_points(per_rev, k)
    revs = step_km * wear.revolutions_per_km(profiles.diameter_m)
    mean_rev = per_rev.mean(axis=1)
    old = profiles.radius_m
    if contact_stiffness_n_per_m > 0:
        p0 = np.asarray(load_n if load_n is not None else params.wheel_load_n_default, dtype=float)
        lam = mean_rev * contact_stiffness_n_per_m / p0  # [1/rev]
        dyn = per_rev - mean_rev[:, None] - lam[:, None] * profiles.deviation_m
        decay = np.exp(-lam * revs)
        with np.errstate(invalid="ignore", divide="ignore"):
            gain = np.where(lam * revs > 1e-12, (1.0 - decay) / lam, revs)
        dev = profiles.deviation_m * decay[:, None] - dyn * gain[:, None]
        radius = 0.5 * profiles.diameter_m[:, None] - (mean_rev * revs)[:, None] + dev
    else:
        radius = wear.apply_wear(old, per_rev * revs[:, None])
    radius = np.minimum(radius, old)  # eq. 3: wear only removes material
    mean_r = radius.mean(axis=1)
    removed = 0.5 * profiles.diameter_m - mean_r
    profiles.diameter_m[:] = 2.0 * mean_r
    profiles.deviation_m[:] = radius - mean_r[:, None]
    return removed


@dataclass
class GrowthHistory:
    """Polygon growth of a batch of wheels over mileage steps."""

    distance_km: np.ndarray  # (steps,)
    order_amplitude_m: np.ndarray  # (steps, n, K/2+1) order spectrum after each step
    diameter_m: np.ndarray  # (steps, n)
    self_excited: np.ndarray  # (steps, n)
    frequency_hz: np.ndarray  # (steps, n) creep-force line of each window
    profiles: WheelProfiles = None
    extra: dict = field(default_factory=dict)

    def dominant(self, band=(10, 40), step=-1):
        """(order, amplitude [m]) of the largest order in ``band`` after ``step``."""
        amp = self.order_amplitude_m[step]
        lo, hi = band
        sub = amp[:, lo:hi + 1]
        i = np.argmax(sub, axis=1)
        return lo + i, sub[np.arange(sub.shape[0]), i]


#: revolutions binned apart for the phase-aligned wear, by default: each costs 4 kB of bins per
#: wheel, kernel time and an FFT; 2, 4 and 8 give the same dominant amplitudes within 0.9 %
#: (docs/wear.md), and 2 keeps the binning within the 25 % of the dynamics (docs/performance.md)
MAX_ALIGNED_REVOLUTIONS = 2
SPINUP_S = 0.2  # from steady sliding + 0.1 µm to the limit cycle (~0.24 µm; growth 10-300 1/s) [s]
SPINUP_PERTURBATION_M = 1e-7  # the kick that starts the spin-up [m]


def wear_window(engine, params, batch: WheelBatch, profiles: WheelProfiles, revolutions,
                contact_stiffness_n_per_m=0.0, spinup_s=SPINUP_S, perturbation_m=SPINUP_PERTURBATION_M,
                record_every=4, duration_s=None, aligned_revolutions=None):
    """One measured window of ``revolutions`` turns after a spin-up, binned by wheel angle.

    The window lasts ``revolutions`` turns of the slowest wheel of ``batch``, or ``duration_s``
    [s] if given (so that a wheel's result does not depend on the other wheels of its batch).
    The first ``aligned_revolutions`` revolutions (default: ``ceil(revolutions)``, at most
    :data:`MAX_ALIGNED_REVOLUTIONS`) are binned apart and phase-aligned
    (``WindowResult.force_angle_aligned_n``, :mod:`fleetwear.engine.revolutions`).

    Returns the :class:`~fleetwear.engine.batch.WindowResult` of the measured window (with the
    creep-force history recorded every ``record_every`` steps, for the line frequency).
    """
    kc = float(contact_stiffness_n_per_m)
    prof = profiles.deviation_m if kc > 0 else None
    state = EngineState.steady_sliding(params, batch, perturbation_m=perturbation_m)
    spin = engine.run(batch, state, float(np.ceil(spinup_s / engine.dt_s) * engine.dt_s),
                      radius_profile_m=prof, contact_stiffness_n_per_m=kc)
    s = spin.state
    start = EngineState(s.x_m, s.v_m_s, s.z_m, s.force_n, s.t_s, np.zeros_like(s.theta_rad))
    if aligned_revolutions is not None and int(aligned_revolutions) < 2:
        raise UserInputError("aligned_revolutions", aligned_revolutions, "a whole number >= 2")
    if duration_s is None:
        duration_s = window_duration_s(batch, revolutions, engine.dt_s)
    else:
        duration_s = float(np.ceil(duration_s / engine.dt_s - 1e-9) * engine.dt_s)
    return engine.run(batch, start, duration_s, record_every=record_every,
                      record=("force",), angle_bins=min(FORCE_BINS, profiles.deviation_m.shape[1]),
                      revolution_slots=min(int(np.ceil(revolutions)), MAX_ALIGNED_REVOLUTIONS)
                      if aligned_revolutions is None else int(aligned_revolutions),
                      radius_profile_m=prof, contact_stiffness_n_per_m=kc)


def evolve(params, speed_kmh, diameter_m=None, distance_km=50_000.0, step_km=5_000.0,
           revolutions=20.0, load_n=None, damping_ratio=None, kd=None, nd=None,
           contact_stiffness_n_per_m=None, n_bins=N_BINS, engine=None, profiles=None,
           aligned_revolutions=None) -> GrowthHistory:
    """Grow the polygons of wheels run at fixed operating points over ``distance_km``.

    Each of the ``distance_km / step_km`` steps runs :func:`wear_window` and removes its wear
    scaled to the step. With a contact stiffness (the preset's by default, 0 = off) the
    current profile feeds back into the load, so the pattern changes as the polygon grows.
    """
    from ..engine.taichi_engine import TaichiEngine
    from .single import self_excited_line_hz
    engine = engine or TaichiEngine(params)
    batch = WheelBatch.from_values(params, speed_kmh=speed_kmh, load_n=load_n,
                                   damping_ratio=damping_ratio, dynamic_load_coefficient=kd,
                                   dynamic_load_ratio=nd, diameter_m=diameter_m)
    profiles = profiles.copy() if profiles is not None else WheelProfiles.round(batch.diameter_m, n_bins)
    kc = params.contact_stiffness_n_per_m if contact_stiffness_n_per_m is None else contact_stiffness_n_per_m
    n_steps = int(round(distance_km / step_km))
    if n_steps < 1 or abs(n_steps * step_km - distance_km) > 1e-6 * distance_km:
        raise ValueError(f"distance_km = {distance_km} must be a whole number of steps of {step_km} km")
    hist = {k: [] for k in ("amp", "d", "ex", "f", "wear")}
    res = None
    for k in range(n_steps):
        if res is None or kc > 0:  # without feedback every window is the same: run it once
            res = wear_window(engine, params, batch, profiles, revolutions, kc,
                              aligned_revolutions=aligned_revolutions)
            line = self_excited_line_hz(res, 0.5 * params.natural_frequency_hz)
        hist["wear"].append(apply_window_wear(params, profiles, res, step_km,
                                               contact_stiffness_n_per_m=kc, load_n=batch.load_n))
        hist["amp"].append(polygon.order_spectrum(profiles.deviation_m))
        hist["d"].append(profiles.diameter_m.copy())
        hist["ex"].append(res.self_excited())
        hist["f"].append(line)
    return GrowthHistory(step_km * np.arange(1, n_steps + 1), np.array(hist["amp"]), np.array(hist["d"]),
                         np.array(hist["ex"]), np.array(hist["f"]), profiles,
                         extra={"mean_wear_m": np.array(hist["wear"]), "last_window": res})
