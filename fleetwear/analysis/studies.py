"""The single-wheel studies of the public API, each a function returning a result object.

:func:`stability`, :func:`hopf`, :func:`simulate`, :func:`evolve` and :func:`validate` check
their inputs (one-line :class:`~fleetwear.errors.UserInputError`), run the analysis and
return a :class:`StudyResult`: its entries are attributes (``r.frequency_hz``) and
:meth:`StudyResult.to_dict` gives the JSON-ready dict that ``fleetwear <study>`` prints as JSON
prints, key for key.

Inputs are in the units of their names: speeds [km/h], loads [kN], diameters [mm],
distances [km]; ``preset`` is a preset name, a preset TOML path or a
:class:`~fleetwear.presets.WheelRailParameters`.
"""
from __future__ import annotations

import numpy as np

from .._record import Record
from ..errors import UserInputError, require_nonnegative, require_positive
from ..growth import models
from ..io.field import DIAMETER_RANGE_MM
from ..io.paths import check_writable
from ..physics import polygon, wheel
from ..physics.stability import analyse, growth_rate, hopf_points
from ..physics.polygon import DOMINANT_BAND
from ..physics.wheel import KMH
from ..presets import DEFAULT_PRESET, WheelRailParameters, load_preset

DEFAULT_BETA = 1.6
"""Speed ratio β held fixed by :func:`hopf` when the speed is not the varied parameter [-]."""

MAX_SPEED_KMH = 600.0
"""Highest train speed a study accepts [km/h] (the wheel-rail record is 574.8 km/h)."""

MIN_SPEED_KMH = 1.0
"""Lowest train speed a study accepts [km/h]: at a standstill nothing slides (the fleet's speed
draws are clipped to it too); near 0 the creep model divides by the speed."""

MAX_LOAD_KN = 500.0
"""Highest static wheel load a study accepts [kN] (high-speed wheels carry 60-90 kN)."""

MIN_LOAD_KN = 1.0
"""Lowest static wheel load a study accepts [kN]: a wheel on the rail carries more (and near 0 the
contact's stiffness overflows)."""

MAX_REVOLUTIONS = 1000.0
"""Longest window of a study, in wheel revolutions [-] (its force history grows with it)."""

MAX_ROUGHNESS_UM = 100.0
"""Largest roughness rms a wheel starts from (:func:`evolve`'s ``roughness_um``; the fleet's residual
roughness, ``maintenance.residual_roughness_um``) [µm]: 40 dB re 1 µm, above the levels at which
wheels are reprofiled (10-20 dB)."""

MAX_SPINUP_S = 60.0
"""Longest cold spin-up before a window [s] (:func:`evolve`'s ``spinup_s``; a sweep point's window has the same bound)."""

MAX_KICK_M = 1e-3
"""Largest displacement that starts a cold spin-up [m] (:func:`evolve`'s ``kick_m``): the limit cycle is µm-scale."""

MAX_ND = 256
"""Most load cycles per revolution of eq. 15 (``nd``): the profile grid's Nyquist order
(:data:`fleetwear.io.schema.N_PROFILE_BINS` / 2)."""

FIELD_FREQUENCY_TOLERANCE = 0.01
"""Relative tolerance of :func:`validate`'s frequency check, where a case has a measured f1 [-]."""


class StudyResult(Record):
    """The result of a study: a read-only mapping with attribute access and ``to_dict()``."""


class StabilityResult(StudyResult):
    """:func:`stability`: ``stable``, ``growth_rate_per_s``, ``frequency_hz``, ``eigenvalues``, ..."""


class HopfResult(StudyResult):
    """:func:`hopf`: ``critical_values`` and ``points`` (value, direction, frequency_hz)."""


class SimulateResult(StudyResult):
    """:func:`simulate`: the limit cycle of one window and the polygon grown by :func:`evolve`."""


class EvolveResult(StudyResult):
    """:func:`evolve`: the polygon through mileage (``history``) and where it ends; the final
    radius profile as ``profile_m`` [m]."""

    __slots__ = ("profile_m",)


class ValidateResult(StudyResult):
    """:func:`validate`: the predicted order and f1 of each field case, and ``all_ok``."""


MAX_DISTANCE_KM = 1e8
"""The longest distance a single-wheel study runs [km] (100 million km, tens of wheel lives; the
fleet's ``run.horizon_km`` has the same bound)."""

MAX_STUDY_STEPS = 100_000
"""The most mileage steps a single-wheel study takes (``distance_km / step_km``)."""


def checked_distance(distance_km, step_km) -> tuple[float, float]:
    """A study's distance in (0, :data:`MAX_DISTANCE_KM`] and its step, in at most
    :data:`MAX_STUDY_STEPS` steps [km]."""
    distance_km = require_positive("distance_km", distance_km, MAX_DISTANCE_KM)
    step_km = require_positive("step_km", step_km, MAX_DISTANCE_KM)
    _check_steps(distance_km, step_km)
    return distance_km, step_km


def _check_steps(distance_km: float, step_km: float) -> None:
    if distance_km / step_km > MAX_STUDY_STEPS:
        raise UserInputError("step_km", step_km, f"a step of at least {distance_km / MAX_STUDY_STEPS:g} km "
                             f"({distance_km:g} km in at most {MAX_STUDY_STEPS:,} steps)")


def preset_params(preset, wear_law: str | None = None) -> WheelRailParameters:
    """The parameters of ``preset`` (a name, a TOML path or parameters), with ``wear_law``
    in place of the preset's own where given."""
    params = preset if isinstance(preset, WheelRailParameters) else load_preset(preset)
    return params.replace(wear_law=wear_law) if wear_law else params


def checked_load_n(params, load_kn, option: str = "load_kn"):
    """Wheel load [N] from ``load_kn`` [kN] (in [:data:`MIN_LOAD_KN`, :data:`MAX_LOAD_KN`]), or the preset's default."""
    if load_kn is None:
        return params.wheel_load_n_default
    p0 = _at_most(option, require_positive(option, load_kn), MAX_LOAD_KN, "kN")
    if p0 < MIN_LOAD_KN:
        raise UserInputError(option, load_kn, f"a load in [{MIN_LOAD_KN:g}, {MAX_LOAD_KN:g}] kN")
    return p0 * 1e3


def _at_most(option: str, value: float, maximum: float, unit: str) -> float:
    if value > maximum:
        raise UserInputError(option, value, f"at most {maximum:g} {unit}")
    return value


def checked_speed_kmh(speed_kmh, option: str = "speed_kmh") -> float:
    """A train speed in [:data:`MIN_SPEED_KMH`, :data:`MAX_SPEED_KMH`] [km/h]."""
    v = _at_most(option, require_positive(option, speed_kmh), MAX_SPEED_KMH, "km/h")
    if v < MIN_SPEED_KMH:
        raise UserInputError(option, speed_kmh, f"a speed in [{MIN_SPEED_KMH:g}, {MAX_SPEED_KMH:g}] km/h")
    return v


def checked_beta(params, beta, option: str = "beta") -> float:
    """A speed ratio β whose speed is in [:data:`MIN_SPEED_KMH`, :data:`MAX_SPEED_KMH`] [-]."""
    lo, hi = (float(params.beta_from_speed_kmh(v)) for v in (MIN_SPEED_KMH, MAX_SPEED_KMH))
    b = require_positive(option, beta)
    if not lo <= b <= hi:
        raise UserInputError(option, beta, f"a speed ratio in [{lo:.4g}, {hi:.4g}] "
                             f"(= {MIN_SPEED_KMH:g}-{MAX_SPEED_KMH:g} km/h)")
    return b


def checked_revolutions(revolutions) -> float:
    """A window length in (0, :data:`MAX_REVOLUTIONS`] revolutions."""
    return _at_most("revolutions", require_positive("revolutions", revolutions), MAX_REVOLUTIONS,
                    "revolutions")


def checked_damping(params, damping_ratio, option: str = "damping_ratio"):
    """Modal damping ratio ξ in [0, 1), or the preset's default [-]."""
    if damping_ratio is None:
        return params.damping_ratio_default
    xi = require_nonnegative(option, damping_ratio)
    if xi >= 1:
        raise UserInputError(option, xi, "a damping ratio in [0, 1)")
    return xi


def check_range_start(params, vary: str, lo: float) -> None:
    """The start of a range along ``vary`` (a Hopf search, a sweep): a speed ratio of at least
    :data:`MIN_SPEED_KMH`, a load of at least :data:`MIN_LOAD_KN` (no sliding without them)."""
    if vary == "beta" and lo < float(params.beta_from_speed_kmh(MIN_SPEED_KMH)):
        raise UserInputError("lo", lo, f"a speed ratio >= {float(params.beta_from_speed_kmh(MIN_SPEED_KMH)):.4g} "
                             f"(= {MIN_SPEED_KMH:g} km/h)")
    if vary == "load" and lo < MIN_LOAD_KN:
        raise UserInputError("lo", lo, f"a load >= {MIN_LOAD_KN:g} kN")


def _diameter_m(diameter_mm):
    if diameter_mm is None:
        return None
    d_mm = require_positive("diameter_mm", diameter_mm)
    lo, hi = DIAMETER_RANGE_MM
    if not lo <= d_mm <= hi:
        raise UserInputError("diameter_mm", d_mm, f"a wheel diameter in {lo:g}-{hi:g} mm")
    return d_mm / 1e3


def _wheel_inputs(params, speed_kmh, diameter_mm, load_kn, damping_ratio, kd, nd):
    """One wheel's operating point, checked: ``(speed_kmh, load_n, damping_ratio, kd, nd,
    diameter_m)``, None where the preset's default applies."""
    speed_kmh = checked_speed_kmh(speed_kmh)
    load_n = None if load_kn is None else checked_load_n(params, load_kn)
    xi = None if damping_ratio is None else checked_damping(params, damping_ratio)
    kd = None if kd is None else require_nonnegative("kd", kd)
    if kd is not None and kd >= 1:
        raise UserInputError("kd", kd, "a dynamic load coefficient in [0, 1)")
    nd = None if nd is None else _at_most("nd", require_nonnegative("nd", nd), MAX_ND, "load cycles per revolution")
    return speed_kmh, load_n, xi, kd, nd, _diameter_m(diameter_mm)


def stability(preset=DEFAULT_PRESET, speed_kmh=None, *, beta=None, load_kn=None,
              damping_ratio=None) -> StabilityResult:
    """Linear stability of steady sliding at one operating point (eqs. 16-20, Routh-Hurwitz)."""
    params = preset_params(preset)
    if speed_kmh is not None:
        speed_kmh = checked_speed_kmh(speed_kmh)
    elif beta is not None:
        speed_kmh = float(params.speed_kmh_from_beta(checked_beta(params, beta)))
    else:
        raise UserInputError("speed_kmh/beta", None, "one of them (the operating speed)")
    load_n, xi = checked_load_n(params, load_kn), checked_damping(params, damping_ratio)
    r = analyse(params, speed_kmh * KMH, load_n, xi)
    return StabilityResult({
        "preset": params.name, "speed_kmh": speed_kmh,
        "beta": float(params.beta_from_speed_kmh(speed_kmh)), "load_kn": load_n / 1e3,
        "damping_ratio": xi, "stable": r.stable, "growth_rate_per_s": r.growth_rate_per_s,
        "frequency_hz": r.frequency_hz,
        "eigenvalues": [[float(e.real), float(e.imag)] for e in r.eigenvalues],
        "routh_hurwitz": {"a1": r.coefficients[0], "a2": r.coefficients[1],
                          "a3": r.coefficients[2], "a1a2_minus_a3": r.hurwitz}})


_HOPF_UNIT = {"beta": (1.0, "β"), "load": (1e3, "kN"), "damping": (1.0, "ξ")}


def hopf(preset=DEFAULT_PRESET, vary: str = "beta", *, beta=None, load_kn=None, damping_ratio=None,
         lo=None, hi=None) -> HopfResult:
    """Hopf points along ``vary`` (``"beta"``, ``"load"`` [kN] or ``"damping"``) with the
    others fixed, and the linear frequency at each (linear analysis)."""
    if vary not in _HOPF_UNIT:
        raise UserInputError("vary", vary, f"one of {', '.join(_HOPF_UNIT)}")
    params = preset_params(preset)
    beta_max = float(params.beta_from_speed_kmh(MAX_SPEED_KMH))
    beta = DEFAULT_BETA if beta is None else checked_beta(params, beta)
    load_n, xi = checked_load_n(params, load_kn), checked_damping(params, damping_ratio)
    scale, unit = _HOPF_UNIT[vary]
    rng = None
    if lo is not None or hi is not None:
        top = {"beta": beta_max, "load": MAX_LOAD_KN, "damping": 1.0}[vary]
        lo = _at_most("lo", require_nonnegative("lo", lo if lo is not None else 0.0), top, unit)
        hi = _at_most("hi", require_positive("hi", hi if hi is not None else 0.0), top, unit)
        if hi <= lo:
            raise UserInputError("hi", hi, f"a value above `lo` ({lo:g})")
        check_range_start(params, vary, lo)
        rng = (lo * scale, hi * scale)
    pts = hopf_points(params, vary, beta=beta, load_n=load_n, damping_ratio=xi, value_range=rng)
    at = {"beta": beta, "load": load_n, "damping": xi}
    freqs = []
    for p in pts:
        point = {**at, vary: p["value"]}
        freqs.append(float(growth_rate(params, params.speed_kmh_from_beta(point["beta"]) * KMH,
                                              point["load"], point["damping"])[1]))
    vals = [p["value"] / scale for p in pts]
    fixed = {k: v for k, v in (("beta", beta), ("load_kn", load_n / 1e3), ("damping_ratio", xi))
             if not k.startswith(vary)}
    return HopfResult({"preset": params.name, "vary": vary, "unit": unit, "fixed": fixed,
                       "critical_values": vals,
                       "points": [{"value": v, "direction": p["direction"], "frequency_hz": f}
                                  for v, p, f in zip(vals, pts, freqs)]})


def simulate(preset=DEFAULT_PRESET, speed_kmh=300.0, *, diameter_mm=None, load_kn=None,
             damping_ratio=None, kd=None, nd=None, revolutions=40.0, distance_km=10000.0,
             step_km=10000.0, plot_prefix=None, options=None) -> SimulateResult:
    """One wheel: the limit cycle of a ``revolutions`` window (frequency, amplitude, f1/f2) and
    the polygon after ``distance_km`` as :func:`evolve` grows it (the same defaults).

    ``plot_prefix``: also write PREFIX_time.png, PREFIX_spectrum.png, PREFIX_polar.png and
    the histories and spectrum as Parquet (``options``: recorded in their metadata).
    """
    from pathlib import Path

    from . import single
    params = preset_params(preset)
    speed_kmh, load_n, xi, kd, nd, d_m = _wheel_inputs(params, speed_kmh, diameter_mm, load_kn,
                                                       damping_ratio, kd, nd)
    revs = checked_revolutions(revolutions)
    if revs < 4:
        raise UserInputError("revolutions", revs, "at least 4 revolutions")
    distance_km, step_km = checked_distance(distance_km, step_km)
    if plot_prefix:
        if not Path(plot_prefix).parent.exists():
            raise UserInputError("plot_prefix", plot_prefix, "a prefix in an existing directory")
        check_writable(f"{plot_prefix}_time.png", "plot_prefix")
    run = single.simulate(params, speed_kmh, load_n=load_n, damping_ratio=xi, kd=kd, nd=nd,
                          diameter_m=d_m, revolutions=revs, angle_bins=512)
    b = run.batch
    out = {"preset": params.name, "speed_kmh": speed_kmh, "load_kn": float(b.load_n[0]) / 1e3,
           "damping_ratio": float(b.damping_ratio[0]), "diameter_mm": float(b.diameter_m[0]) * 1e3,
           "kd": float(b.dynamic_load_coefficient[0]), "nd": float(b.dynamic_load_ratio[0]),
           "revolutions": revs, "self_excited": bool(run.self_excited[0]),
           "frequency_hz": float(run.frequency_hz[0]), "amplitude_m": float(run.amplitude_m[0]),
           "rotation_hz": float(run.rotation_hz[0]),
           "frequency_over_rotation": float(run.polygon_order_exact[0])}
    grown = evolve(params, speed_kmh, diameter_mm=diameter_mm, distance_km=distance_km, step_km=step_km,
                   load_kn=load_kn, damping_ratio=damping_ratio, kd=kd, nd=nd)
    out.update({"distance_km": distance_km, "growth_model": grown["growth_model"],
                "polygon_order": grown["dominant_order"], "uniform": grown["uniform"], "reason": grown["reason"],
                "polygon_amplitude_um": grown["polygon_amplitude_um"],
                "polygon_level_db": grown["polygon_level_db"]})
    if grown["uniform"]:
        out["note"] = grown["note"]
    if plot_prefix:
        out.update(_simulate_files(plot_prefix, run, params, speed_kmh, distance_km, out,
                                   grown.profile_m, single.force_spectrum, options or {}))
    return SimulateResult(out)


def _simulate_files(prefix, run, params, speed_kmh, distance_km, out, profile_m, force_spectrum, options):
    from ..io.analysis import write_histories, write_spectra
    from ..plots.dynamics import plot_force_spectrum, plot_time_and_phase
    from ..plots.polar import plot_polar_profile_file
    plot_time_and_phase(run, 0, f"{prefix}_time.png")
    f, a = force_spectrum(run)
    marks = [(run.frequency_hz[0], f"f1 = {run.frequency_hz[0]:.2f} Hz")]
    if run.batch.dynamic_load_coefficient[0] > 0:
        fnd = run.batch.dynamic_load_ratio[0] * run.rotation_hz[0]
        marks.append((fnd, f"nd·f2 = {fnd:.1f} Hz"))
    plot_force_spectrum(f, a, [f"{speed_kmh:g} km/h"], f"{prefix}_spectrum.png", marks=marks)
    write_histories(f"{prefix}_history.parquet", run, params, options)
    write_spectra(f"{prefix}_spectrum.parquet", f, a, [f"{speed_kmh:g} km/h"], params, options)
    plot_polar_profile_file(profile_m, out["diameter_mm"] / 1e3, f"{prefix}_polar.png",
                            title=f"{speed_kmh:g} km/h after {distance_km:,.0f} km: " + (
                                "uniform" if out["uniform"] else f"order {out['polygon_order']}")
                            + f", {out['polygon_level_db']:.1f} dB")
    return {"plots": [f"{prefix}_time.png", f"{prefix}_spectrum.png", f"{prefix}_polar.png"],
            "data": [f"{prefix}_history.parquet", f"{prefix}_spectrum.parquet"]}


#: The numerical choices of :func:`evolve` (its ``numerics``); no result may depend on them.
EVOLVE_NUMERICS = ("revolutions", "spinup_s", "kick_m", "theta0_deg")


def evolve(preset=DEFAULT_PRESET, speed_kmh=300.0, *, diameter_mm=None, distance_km=100000.0,
           step_km=10000.0, load_kn=None, damping_ratio=None, kd=None, nd=None, growth_model=None,
           wear_law=None, numerics: dict | None = None, roughness_um=1.0, seed=0,
           feedback=True) -> EvolveResult:
    """One wheel through ``distance_km``: its polygon grown by the wear-dynamics loop
    (:func:`fleetwear.analysis.polygon_growth.evolve`).

    ``numerics``: the numerical choices, a dict of :data:`EVOLVE_NUMERICS`: the shortest window
    ``revolutions``, the cold spin-up ``spinup_s`` [s], its kick ``kick_m`` [m] (each left out
    at :class:`~fleetwear.growth.numerics.GrowthNumerics`' default) and the angle origin of the
    wheel-fixed frame ``theta0_deg`` [deg] (0). The result also carries the final radius
    profile r(θ) as ``profile_m`` [m] (not in ``to_dict()``).
    """
    from ..growth.models import DEFAULT_GROWTH_MODEL
    from ..growth.numerics import GrowthNumerics
    from ..growth.simulation import WheelSimulation
    from . import polygon_growth
    choices = dict(numerics or {})
    unknown = sorted(set(choices) - set(EVOLVE_NUMERICS))
    if unknown:
        raise UserInputError("numerics", unknown[0], f"one of {', '.join(EVOLVE_NUMERICS)}")
    spinup_s, kick_m, revolutions = (choices.get(k) for k in ("spinup_s", "kick_m", "revolutions"))
    theta0_deg = float(choices.get("theta0_deg") or 0.0)
    params = preset_params(preset, wear_law)
    speed_kmh, load_n, xi, kd, nd, d_m = _wheel_inputs(params, speed_kmh, diameter_mm, load_kn,
                                                       damping_ratio, kd, nd)
    distance_km, step_km = checked_distance(distance_km, step_km)
    numerics = {k: require_positive(k, v, top) for k, v, top in
                (("spinup_s", spinup_s, MAX_SPINUP_S), ("kick_m", kick_m, MAX_KICK_M)) if v is not None}
    if revolutions is not None:
        numerics["revolutions"] = checked_revolutions(revolutions)
    if not -360.0 <= theta0_deg <= 360.0:
        raise UserInputError("theta0_deg", theta0_deg, "an angle in [-360, 360] deg")
    rough = _at_most("roughness_um", require_nonnegative("roughness_um", roughness_um), MAX_ROUGHNESS_UM, "µm")
    if int(seed) != seed or not 0 <= seed <= 2**63 - 1:
        raise UserInputError("seed", seed, "an integer >= 0 and < 2**63")
    simulation = WheelSimulation(params, growth_model or DEFAULT_GROWTH_MODEL, GrowthNumerics(**numerics),
                                 feedback=feedback)
    hist = polygon_growth.evolve(simulation, speed_kmh, diameter_m=d_m, distance_km=distance_km, step_km=step_km,
                                 load_n=load_n, damping_ratio=xi, kd=kd, nd=nd, origin_rad=np.radians(theta0_deg),
                                 seed=int(seed), roughness_um=rough)
    order, amp, grown = hist.grown(DOMINANT_BAND)
    spectrum = hist.order_amplitude_m[-1, 0]
    top = np.argsort(spectrum[1:])[::-1][:5] + 1
    out = {"preset": params.name, "growth_model": hist.growth_model, "wear_law": params.wear_law,
           "speed_kmh": speed_kmh,
           "diameter_mm": float(hist.diameter_m[0, 0] * 1e3 if d_m is None else d_m * 1e3),
           "distance_km": distance_km, "dominant_order": int(order[0]) if grown[0] else None,
           "uniform": not bool(grown[0]),
           "polygon_amplitude_um": float(amp[0] * 1e6), "polygon_level_db": float(polygon.order_level_db(amp[0])),
           "largest_orders": [{"order": int(m), "amplitude_um": float(spectrum[m] * 1e6)} for m in top],
           "windows": int(hist.windows.sum()), "history": hist.history(0)}
    if not grown[0]:
        out["note"] = (f"uniform: no order of {DOMINANT_BAND[0]}-{DOMINANT_BAND[1]} stands "
                       f"{polygon.GROWN_MARGIN_DB:g} dB above the band's median level")
    from .polygon_growth import order_reason
    f2 = wheel.rotation_frequency(speed_kmh / 3.6, hist.diameter_m[-1, 0])
    out["reason"] = order_reason(out["dominant_order"], hist.frequency_hz[-1, 0] / f2, bool(hist.self_excited[-1, 0]))
    model = models.growth_model(hist.growth_model)
    if not model.closed_loop:
        out["note"] = f"an {model.kind}"
    r = EvolveResult(out)
    object.__setattr__(r, "profile_m", hist.profiles.radius_m[0])
    return r


def validate(preset=DEFAULT_PRESET, field=None, *, revolutions=20.0, distance_km=50000.0,
             growth_model=None, wear_law=None) -> ValidateResult:
    """Grow each field case's polygon (:func:`evolve`, all cases at once) and compare its
    dominant order with the case's range and, where the case has one, f1 with the measured
    frequency (within :data:`FIELD_FREQUENCY_TOLERANCE`). ``field``: a field CSV
    (:func:`fleetwear.io.field.read_field_cases`; default: Dong & Cao 2022, Table 1)."""
    from ..io.field import DEFAULT_FIELD_FILE, read_field_cases
    from ..growth.models import DEFAULT_GROWTH_MODEL
    from ..growth.numerics import GrowthNumerics
    from ..growth.simulation import WheelSimulation
    from . import polygon_growth
    params = preset_params(preset, wear_law)
    field_file = str(DEFAULT_FIELD_FILE) if field is None else str(field)
    cases = read_field_cases(field_file)
    revs = checked_revolutions(revolutions)
    dist = require_positive("distance_km", distance_km, MAX_DISTANCE_KM)
    simulation = WheelSimulation(params, growth_model or DEFAULT_GROWTH_MODEL, GrowthNumerics(revolutions=revs))
    hist = polygon_growth.evolve(simulation, cases["speed_kmh"].to_numpy(float),
                                 diameter_m=cases["diameter_mm"].to_numpy(float) / 1e3,
                                 distance_km=dist, step_km=min(dist, 10000.0))
    order, _, grown = hist.grown(DOMINANT_BAND)
    rows = []
    for i, c in enumerate(cases.itertuples(index=False)):
        f = float(hist.frequency_hz[-1, i])
        ok = bool(grown[i] and c.order_low <= order[i] <= c.order_high)
        if np.isfinite(c.frequency_hz):
            ok = ok and abs(f / c.frequency_hz - 1) <= FIELD_FREQUENCY_TOLERANCE
        rows.append({"case": c.case, "predicted_order": int(order[i]) if grown[i] else None,
                     "predicted_frequency_hz": f,
                     "order_low": int(c.order_low), "order_high": int(c.order_high),
                     "measured_frequency_hz": None if not np.isfinite(c.frequency_hz) else float(c.frequency_hz),
                     "self_excited": bool(hist.self_excited[-1, i]), "ok": ok})
    return ValidateResult({"preset": params.name, "field": field_file, "growth_model": hist.growth_model,
                           "distance_km": dist, "cases": rows, "all_ok": all(r["ok"] for r in rows)})
