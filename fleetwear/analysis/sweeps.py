"""Sweeps that write files: the bifurcation diagram along one parameter and the growth map over
speed × diameter (× load × damping), each checked, computed, written to Parquet and plotted.
``fleetwear bifurcation`` and ``fleetwear growth-map`` call them through :mod:`fleetwear.api`;
the physics is in :mod:`.bifurcation` and :mod:`.growth_map` (``docs/model.md``, ``docs/wear.md``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserInputError, require_nonnegative, require_positive
from ..io.field import DIAMETER_RANGE_MM
from ..io.paths import check_replaceable, check_writable
from ..presets import DEFAULT_PRESET
from .studies import (DEFAULT_BETA, MAX_LOAD_KN, MAX_REVOLUTIONS, MAX_SPEED_KMH, MIN_SPEED_KMH, StudyResult,
                      check_range_start, checked_beta, checked_damping, checked_distance, checked_load_n,
                      checked_revolutions, preset_params)

#: Most points of a bifurcation sweep (each simulated up and down).
MAX_POINTS = 2001
#: Longest simulated window per point of a sweep [s].
MAX_WINDOW_S = 60.0
#: Most (speed, diameter, load, damping) cells of a growth map.
MAX_GRID_POINTS = 2000
#: Most orders of a growth map.
MAX_ORDERS = 120
#: Largest probe of a growth map [µm]: a probe stays a small perturbation of the round wheel.
MAX_PROBE_UM = 10.0


class BifurcationResult(StudyResult):
    """:func:`bifurcation`: the Hopf points found, the files written and the largest amplitude."""


class GrowthMapResult(StudyResult):
    """:func:`growth_map`: the fastest-growing order of each cell and the files written."""


def checked_output(path, parameter: str, suffix: str, force: bool = False) -> Path:
    """``path`` if a file of ``suffix`` may be written there (an existing directory; a file
    fleetwear did not write only with ``force``); else a one-line error naming ``parameter``."""
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise UserInputError(parameter, str(path), f"a {suffix} file name")
    if not p.parent.exists():
        raise UserInputError(parameter, str(path), "a file in an existing directory")
    return check_replaceable(check_writable(p, parameter), parameter, force)


def bifurcation(preset=DEFAULT_PRESET, vary: str = "beta", lo: float = 1.0, hi: float = 2.0,
                points: int = 39, *, beta=None, load_kn=None, damping_ratio=None, window_s: float = 0.8,
                out, plot=None, force: bool = False) -> BifurcationResult:
    """The limit-cycle amplitude along ``vary`` ("beta", "load" [kN] or "damping") from ``lo``
    to ``hi`` in ``points`` points, swept up and down (:func:`fleetwear.analysis.bifurcation.sweep`),
    the other two fixed (``beta``, ``load_kn``, ``damping_ratio``; None: the defaults), each
    point simulated for ``window_s`` [s]. Writes the sweep to ``out`` (.parquet) and, with
    ``plot``, the diagram (.png)."""
    from ..io.analysis import write_bifurcation
    from .bifurcation import UNITS, sweep
    options = {"preset": str(preset), "vary": vary, "lo": lo, "hi": hi, "points": points, "beta": beta,
               "load_kn": load_kn, "damping_ratio": damping_ratio, "window_s": window_s,
               "out": str(out), "plot": None if plot is None else str(plot), "force": force}
    params = preset_params(preset)
    if vary not in UNITS:
        raise UserInputError("vary", vary, f"one of {', '.join(UNITS)}")
    out = checked_output(out, "out", ".parquet", force)
    plot = checked_output(plot, "plot", ".png", force) if plot else None
    lo = require_nonnegative("lo", lo)
    top = {"beta": float(params.beta_from_speed_kmh(MAX_SPEED_KMH)), "load": MAX_LOAD_KN}.get(vary)
    hi = require_positive("hi", hi, top)
    if hi <= lo:
        raise UserInputError("hi", hi, f"a value above `lo` ({lo:g})")
    check_range_start(params, vary, lo)
    if vary == "damping" and hi >= 1:
        raise UserInputError("hi", hi, "a damping ratio < 1")
    if not 3 <= points <= MAX_POINTS:
        raise UserInputError("points", points, f"an integer in 3..{MAX_POINTS}")
    if window_s > MAX_WINDOW_S:
        raise UserInputError("window_s", window_s, f"at most {MAX_WINDOW_S:g} s per point")
    res = sweep(params, vary, np.linspace(lo, hi, points),
                beta=DEFAULT_BETA if beta is None else checked_beta(params, beta),
                load_n=checked_load_n(params, load_kn), damping_ratio=checked_damping(params, damping_ratio),
                window_s=require_positive("window_s", window_s))
    write_bifurcation(out, res, params, options)
    if plot:
        from ..plots.dynamics import plot_bifurcation
        plot_bifurcation(res, plot)
    return BifurcationResult({
        "preset": params.name, "vary": vary, "unit": UNITS[vary][0], "fixed": res.fixed,
        "out": str(out), "plot": str(plot) if plot else None, "hopf_points": res.hopf,
        "linear_hopf": res.linear_hopf,
        "max_amplitude_m": float(max(res.amplitude_m["up"].max(), res.amplitude_m["down"].max()))})


def _values(values, parameter: str) -> np.ndarray:
    try:
        a = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise UserInputError(parameter, values, "numbers") from None
    if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
        raise UserInputError(parameter, values, "one or more finite numbers")
    return a


def growth_map(preset=DEFAULT_PRESET, speeds_kmh=(200.0, 250.0, 300.0, 350.0),
               diameters_mm=(920.0, 875.0, 830.0), *, loads_kn=None, damping_ratios=None,
               orders: int = 60, probe_um: float = 0.1, method: str = "closed-loop", wear_law=None,
               out, plot=None, force: bool = False) -> GrowthMapResult:
    """The growth rate of every order 1..``orders`` over ``speeds_kmh`` × ``diameters_mm`` (×
    ``loads_kn`` × ``damping_ratios``; None: the preset's), by ``method`` ("closed-loop":
    probe windows of ``probe_um`` [µm]; "linear": the loop's transfer functions)
    (:func:`fleetwear.analysis.growth_map.growth_maps`). Writes the maps to ``out`` (.parquet)
    and, with ``plot``, the first map (.png)."""
    from ..io.analysis import write_growth_map
    from ..plots.growth import plot_growth_map
    from .growth_map import fastest_orders, growth_maps
    params = preset_params(preset, wear_law)
    speeds, diameters = _values(speeds_kmh, "speeds_kmh"), _values(diameters_mm, "diameters_mm")
    options = {"preset": str(preset), "speeds_kmh": speeds.tolist(), "diameters_mm": diameters.tolist(),
               "loads_kn": None if loads_kn is None else _values(loads_kn, "loads_kn").tolist(),
               "damping_ratios": None if damping_ratios is None else _values(damping_ratios, "damping_ratios").tolist(),
               "orders": orders, "probe_um": probe_um, "method": method, "wear_law": wear_law,
               "out": str(out), "plot": None if plot is None else str(plot), "force": force}
    lo, hi = DIAMETER_RANGE_MM
    if np.any(speeds < MIN_SPEED_KMH) or np.any(speeds > MAX_SPEED_KMH):
        raise UserInputError("speeds_kmh", options["speeds_kmh"], f"speeds in [{MIN_SPEED_KMH:g}, {MAX_SPEED_KMH:g}] km/h")
    if np.any((diameters < lo) | (diameters > hi)):
        raise UserInputError("diameters_mm", options["diameters_mm"], f"diameters in {lo:g}-{hi:g} mm")
    loads = (np.array([params.wheel_load_n_default]) if loads_kn is None else
             np.array([checked_load_n(params, x, "loads_kn") for x in _values(loads_kn, "loads_kn")]))
    dampings = (np.array([params.damping_ratio_default]) if damping_ratios is None else
                np.array([checked_damping(params, x, "damping_ratios") for x in _values(damping_ratios, "damping_ratios")]))
    cells = speeds.size * diameters.size * loads.size * dampings.size
    if cells > MAX_GRID_POINTS:
        raise UserInputError("speeds_kmh", options["speeds_kmh"], f"1 to {MAX_GRID_POINTS} cells of "
                             f"speed x diameter x load x damping (this is {cells})")
    if not 1 <= orders <= MAX_ORDERS:
        raise UserInputError("orders", orders, f"an integer in 1..{MAX_ORDERS}")
    if method not in ("closed-loop", "linear"):
        raise UserInputError("method", method, "one of closed-loop, linear")
    probe = require_positive("probe_um", probe_um, MAX_PROBE_UM)
    out = checked_output(out, "out", ".parquet", force)
    plot = checked_output(plot, "plot", ".png", force) if plot else None
    maps = growth_maps(params, speeds, diameters, loads, dampings, method=method, n_orders=orders, probe_um=probe)
    write_growth_map(out, maps, params, options)
    if plot:
        plot_growth_map(maps[0], plot)
    return GrowthMapResult({"preset": params.name, "method": method, "out": str(out),
                            "plot": str(plot) if plot else None, "maps": len(maps),
                            "fastest": [b for gm in maps for b in fastest_orders(gm)]})


class PaperResult(StudyResult):
    """:func:`paper`: the numbers of each figure written, by figure name."""


def paper(preset=DEFAULT_PRESET, out="reports/paper", only=None, *, revolutions: float = 20.0,
          step_km: float = 10_000.0, distance_km: float = 100_000.0, growth_model=None, wear_law=None,
          aligned_revolutions: int = 2, progress: bool = False) -> PaperResult:
    """The paper's figures ``only`` (names of :data:`fleetwear.analysis.paper.FIGURES`; None: all)
    into the directory ``out``, with their data (:func:`fleetwear.analysis.paper.reproduce`); the
    wear shapes (fig10bi) grown by ``growth_model`` over ``distance_km`` [km] in steps of
    ``step_km`` [km], the shortest window ``revolutions``."""
    from .paper import FIGURES, reproduce
    from ..growth.models import DEFAULT_GROWTH_MODEL
    params = preset_params(preset, wear_law)
    names = None
    if only:
        names = [only] if isinstance(only, str) else list(only)
        bad = [s for s in names if s not in FIGURES]
        if bad:
            raise UserInputError("only", bad[0], f"one of {', '.join(FIGURES)}")
    if int(aligned_revolutions) != aligned_revolutions or not 2 <= aligned_revolutions <= MAX_REVOLUTIONS:
        raise UserInputError("aligned_revolutions", aligned_revolutions, f"a whole number in 2..{MAX_REVOLUTIONS:g}")
    distance_km, step_km = checked_distance(distance_km, step_km)
    wear_options = {"revolutions": checked_revolutions(revolutions), "step_km": step_km, "distance_km": distance_km,
                    "growth_model": growth_model or DEFAULT_GROWTH_MODEL,
                    "aligned_revolutions": int(aligned_revolutions)}
    check_writable(out, "out", directory=True)
    found = reproduce(params, out, names, wear_options=wear_options, progress=progress)
    return PaperResult({"preset": params.name, "out": str(out), "figures": found})
