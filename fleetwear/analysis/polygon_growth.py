"""From dynamics windows to mileage: the wheel's out-of-round profile grows by wear.

A dynamics window of R revolutions gives the creep force binned by the wheel-fixed angle θ,
hence the wear per revolution ``Δr(θ) = Kw F̄(θ) / (ρ b)`` (eq. 2 of Dong & Cao 2022). A
mileage step of ``step_km`` multiplies it by the step's revolutions ``1000 step_km / (π D)``.
The windows of successive steps continue one another (warm start: the dynamics state and the
wheel angle carry over), so a vibration whose phase drifts against the wheel (f1/f2 far from
a whole number) spreads its wear round the wheel from window to window and step to step,
while a phase-locked one (f1/f2 ≈ N) piles up at the same angles. See ``docs/wear.md``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.batch import EngineState, WheelBatch
from ..physics import polygon, wear, wheel

N_BINS = 512  # profile resolution: 512 points round the wheel, 5.6 mm at 920 mm (docs/wear.md)


@dataclass
class WheelProfiles:
    """Diameters and radius deviations of a batch of wheels (wheel-fixed frame).

    Attributes
    ----------
    diameter_m : (n,) mean diameter D [m]
    deviation_m : (n, K) radius deviation δr(θ) from D/2 at θ_k = 2π k/K [m] (mean zero)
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


def apply_window_wear(params, profiles: WheelProfiles, result, step_km) -> np.ndarray:
    """Remove the wear of ``step_km`` [km], scaled from the window ``result``; in place.

    Returns the mean radial wear of the step per wheel [m]. Wear is never negative: the
    radius at every θ can only decrease (eq. 3).
    """
    per_rev = wear.wear_depth_per_pass(result.mean_force_by_angle_n(), params.wear_coefficient_kg_per_n_m,
                                       params.wear_density_kg_per_m3, params.wear_band_width_m)
    revs = step_km * wear.revolutions_per_km(profiles.diameter_m)
    depth = np.maximum(per_rev, 0.0) * revs[:, None]
    k = profiles.deviation_m.shape[1]
    if depth.shape[1] != k:
        raise ValueError(f"window has {depth.shape[1]} angle bins, profiles have {k}")
    radius = wear.apply_wear(profiles.radius_m, depth)
    mean_r = radius.mean(axis=1)
    profiles.diameter_m[:] = 2.0 * mean_r
    profiles.deviation_m[:] = radius - mean_r[:, None]
    return depth.mean(axis=1)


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


def evolve(params, speed_kmh, diameter_m=None, distance_km=50_000.0, step_km=5_000.0,
           revolutions=20.0, load_n=None, damping_ratio=None, kd=None, nd=None,
           contact_stiffness_n_per_m=None, n_bins=N_BINS, engine=None, profiles=None,
           perturbation_m=1e-8) -> GrowthHistory:
    """Grow the polygons of wheels run at fixed operating points over ``distance_km``.

    Each of the ``distance_km / step_km`` steps runs one window of ``revolutions`` turns
    (continuing the previous one) and removes its wear scaled to the step. With a contact
    stiffness (the preset's by default) the current profile feeds back into the load.
    """
    from ..engine.taichi_engine import TaichiEngine
    engine = engine or TaichiEngine(params)
    batch = WheelBatch.from_values(params, speed_kmh=speed_kmh, load_n=load_n,
                                   damping_ratio=damping_ratio, dynamic_load_coefficient=kd,
                                   dynamic_load_ratio=nd, diameter_m=diameter_m)
    profiles = profiles.copy() if profiles is not None else WheelProfiles.round(batch.diameter_m, n_bins)
    kc = params.contact_stiffness_n_per_m if contact_stiffness_n_per_m is None else contact_stiffness_n_per_m
    n_steps = int(round(distance_km / step_km))
    if n_steps < 1 or abs(n_steps * step_km - distance_km) > 1e-6 * distance_km:
        raise ValueError(f"distance_km = {distance_km} must be a whole number of steps of {step_km} km")
    state = EngineState.steady_sliding(params, batch, perturbation_m=perturbation_m)
    hist = {k: [] for k in ("amp", "d", "ex", "f")}
    duration = window_duration_s(batch, revolutions, engine.dt_s)
    for _ in range(n_steps):
        res = engine.run(batch, state, duration, record_every=4, record=("force",), angle_bins=n_bins,
                         radius_profile_m=profiles.deviation_m if kc > 0 else None,
                         contact_stiffness_n_per_m=kc)
        state = res.state
        apply_window_wear(params, profiles, res, step_km)
        hist["amp"].append(polygon.order_spectrum(profiles.deviation_m))
        hist["d"].append(profiles.diameter_m.copy())
        hist["ex"].append(res.self_excited())
        hist["f"].append(res.frequency_hz(signal="force", last_fraction=0.5))
    return GrowthHistory(step_km * np.arange(1, n_steps + 1), np.array(hist["amp"]), np.array(hist["d"]),
                         np.array(hist["ex"]), np.array(hist["f"]), profiles)
