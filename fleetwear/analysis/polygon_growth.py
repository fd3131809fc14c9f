"""The wheel's out-of-round profile over mileage: one or a few wheels at fixed operating points.

:func:`evolve` runs the growth models of :mod:`fleetwear.growth.models` over a distance in
mileage steps; it is what ``fleetwear evolve``, ``simulate`` over a distance, ``validate`` and the
paper's Fig. 10b-i run, and a fleet run steps its wheels through the same
:func:`~fleetwear.growth.march.advance`. Every wheel starts from a keyed random roughness
(:func:`fleetwear.growth.profiles.initial_roughness`), as if just reprofiled: growth needs a
seed. See ``docs/wear.md``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.batch import WheelBatch
from ..errors import UserInputError
from ..io.schema import N_PROFILE_BINS
from ..physics import polygon
from ..growth.march import SubstepMemory
from ..growth.models import DEFAULT_GROWTH_MODEL
from ..growth.profiles import INITIAL_ROUGHNESS_UM, WheelProfiles, initial_roughness
from ..growth.simulation import WheelSimulation
from ..growth.window import WheelDynamics, from_coefficients, order_coefficients, rotate


def order_reason(order, line_over_f2, self_excited: bool) -> str:
    """Why an order grew, from where it lies against the wheel's line ``f1/f2`` (docs/wear.md §4,
    §10): next to the line (the limit cycle pulled or locked by the profile), next to its second
    harmonic (2N + 1 at f1/f2 ≈ N + ½), a pair of the line (a ≈ N/2, 3a ≈ 1.5 N: the conjugate
    coupling), or, where the wheel is not self-excited, the forced response of the profile's load."""
    if order is None or order < 1:
        return "uniform: no order stands out of the roughness"
    if not self_excited or not np.isfinite(line_over_f2):
        return (f"order {order}: the forced response to the profile's load (steady sliding is stable: "
                "the vertical path and the lightly damped lateral mode)")
    r = float(line_over_f2)
    for k, what in ((1.0, "next to the line f1/f2 = {r:.2f}: the limit cycle pulled or locked by the profile"),
                    (2.0, "next to 2 f1/f2 = {k_r:.2f}: the line's second harmonic"),
                    (0.5, "next to f1/(2 f2) = {k_r:.2f}: a pair (a, N - a) of the line, its conjugate coupling"),
                    (1.5, "next to 1.5 f1/f2 = {k_r:.2f}: the third harmonic of a pair order")):
        if abs(order - k * r) < 1.0:
            return f"order {order}, " + what.format(r=r, k_r=k * r)
    return f"order {order}: {order / r:.2f} f1/f2, neither next to the line nor to its harmonics"


@dataclass
class GrowthHistory:
    """Polygon growth of a batch of wheels over mileage steps (the state after each step)."""

    distance_km: np.ndarray  # (steps,)
    order_amplitude_m: np.ndarray  # (steps, n, K/2+1) order spectrum after each step
    diameter_m: np.ndarray  # (steps, n)
    self_excited: np.ndarray  # (steps, n) of the step's last window
    frequency_hz: np.ndarray  # (steps, n) creep-force line of the step's last window
    locked: np.ndarray  # (steps, n) the line sits on a multiple of f2
    windows: np.ndarray  # (steps, n) dynamics windows (substeps) of the step
    growth_model: str = DEFAULT_GROWTH_MODEL
    profiles: WheelProfiles = None
    extra: dict = field(default_factory=dict)

    def history(self, wheel: int = 0, band=(10, 40)) -> list[dict]:
        """Per step: distance, dominant order in ``band`` (None where the wheel is uniform, see
        :func:`~fleetwear.physics.polygon.grown_order`), its amplitude [µm] and level [dB re 1 µm],
        and whether the last window was locked (the ``history`` of ``fleetwear evolve``)."""
        rows = []
        for k, d in enumerate(self.distance_km):
            order, amp, grown = self.grown(band, step=k)
            rows.append({"distance_km": float(d),
                         "dominant_order": int(order[wheel]) if grown[wheel] else None,
                         "uniform": not bool(grown[wheel]),
                         "polygon_amplitude_um": float(amp[wheel] * 1e6),
                         "polygon_level_db": float(polygon.order_level_db(amp[wheel])),
                         "locked": bool(self.locked[k, wheel]), "windows": int(self.windows[k, wheel])})
        return rows

    def grown(self, band=(10, 40), step=-1):
        """``(order, amplitude [m], grown)`` after ``step``: the largest order in ``band``, 0 where
        it does not stand :data:`~fleetwear.physics.polygon.GROWN_MARGIN_DB` above the band's
        median (the wheel is uniform)."""
        return polygon.grown_from_spectrum(self.order_amplitude_m[step], band)

    def dominant(self, band=(10, 40), step=-1):
        """(order, amplitude [m]) of the largest order in ``band`` after ``step``."""
        amp = self.order_amplitude_m[step]
        lo, hi = band
        sub = amp[:, lo:hi + 1]
        i = np.argmax(sub, axis=1)
        return lo + i, sub[np.arange(sub.shape[0]), i]


def evolve(simulation, speed_kmh, diameter_m=None, distance_km=100_000.0, step_km=10_000.0,
           load_n=None, damping_ratio=None, kd=None, nd=None, profiles: WheelProfiles | None = None,
           origin_rad=0.0, seed: int = 0, wheel_ids=None, roughness_um=INITIAL_ROUGHNESS_UM,
           n_bins=N_PROFILE_BINS) -> GrowthHistory:
    """Grow the polygons of wheels run at fixed operating points over ``distance_km`` [km].

    Parameters
    ----------
    simulation : :class:`~fleetwear.growth.simulation.WheelSimulation` (growth model,
        numerics, engine, feedback), or WheelRailParameters for its defaults
    speed_kmh, diameter_m, load_n, damping_ratio, kd, nd : operating point of each wheel
        (scalars or arrays; the preset's defaults where None)
    distance_km, step_km : distance [km] in steps of ``step_km`` (the last may be shorter); a
        step is what a fleet run reports, the closed loop subdivides it as it needs
    profiles : start profiles; by default :func:`initial_roughness` of ``roughness_um`` µm rms,
        keyed on ``seed`` and ``wheel_ids`` (default 0, 1, ...), ``n_bins`` samples
    origin_rad : where the wheel-fixed angle origin lies, measured from the material point at
        the contact at the start [rad]: the profiles are expressed in that frame (turned by
        it) and the contact starts at angle ``origin_rad``. A numerical choice: the results
        come out turned by exactly it (``tests/test_growth.py``)
    """
    sim = simulation if isinstance(simulation, WheelSimulation) else WheelSimulation(simulation)
    params, model = sim.params, sim.model
    batch = WheelBatch.from_values(params, speed_kmh=speed_kmh, load_n=load_n, damping_ratio=damping_ratio,
                                   dynamic_load_coefficient=kd, dynamic_load_ratio=nd, diameter_m=diameter_m)
    n = batch.n_wheels
    if profiles is None:
        ids = np.arange(n) if wheel_ids is None else np.asarray(wheel_ids)
        profiles = WheelProfiles(batch.diameter_m.copy(), initial_roughness(seed, ids, roughness_um, n_bins))
    else:
        profiles = profiles.copy()
    origin = np.broadcast_to(np.asarray(origin_rad, dtype=float), (n,)).copy()
    if np.any(origin != 0):       # v'(θ') = v(θ' − origin): the same wheel, labelled from another origin
        profiles.deviation_m = from_coefficients(rotate(order_coefficients(profiles.deviation_m), -origin),
                                                 profiles.deviation_m.shape[-1])
    distance_km = float(distance_km)
    step_km = float(step_km)
    if not (np.isfinite(distance_km) and distance_km > 0 and np.isfinite(step_km) and step_km > 0):
        raise UserInputError("distance_km / step_km", (distance_km, step_km), "finite distances > 0 [km]")
    n_steps = max(int(np.ceil(distance_km / step_km - 1e-9)), 1)    # a distance far below a step: one short step
    theta = origin
    dynamics = WheelDynamics.cold(n)
    memory = SubstepMemory.empty(n)                 # the operating point stays: so does the step control
    hist = {k: [] for k in ("amp", "d", "ex", "f", "lock", "win", "wear")}
    done = 0.0
    for k in range(n_steps):
        km = min(step_km, distance_km - done)
        step = sim.advance(batch, profiles, theta, np.full(n, km), dynamics, memory)
        done += km
        hist["amp"].append(polygon.order_spectrum(profiles.deviation_m))
        hist["d"].append(profiles.diameter_m.copy())
        for key, val in (("ex", step.self_excited), ("f", step.line_hz), ("lock", step.locked),
                         ("win", step.windows), ("wear", step.mean_wear_m)):
            hist[key].append(val.copy())
    distances = np.minimum(step_km * np.arange(1, n_steps + 1), distance_km)
    return GrowthHistory(distances, np.array(hist["amp"]), np.array(hist["d"]), np.array(hist["ex"]),
                         np.array(hist["f"]), np.array(hist["lock"]), np.array(hist["win"]),
                         model.name, profiles,
                         extra={"mean_wear_m": np.array(hist["wear"]), "theta_rad": theta})
