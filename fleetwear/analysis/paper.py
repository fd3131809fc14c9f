"""Reproduce the figures of Dong & Cao (2022) into one folder (``fleetwear paper``).

Each figure function writes PNG files (and Parquet data where the figure has any) and returns
a dict of the numbers it found, which ``fleetwear paper`` prints as JSON.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..growth import models
from ..physics import stability
from .bifurcation import sweep
from .single import force_spectrum, simulate

FIGURES = ("fig4", "fig5", "fig6", "fig7", "fig8ab", "fig9", "fig10a", "fig10bi")


def fig4(params, out: Path) -> dict:
    from ..plots.stability import plot_critical_curves
    path = plot_critical_curves(params, out / "fig4_critical_curves.png")
    return {"png": str(path)}


def _bifurcation(params, out, name, vary, values, **fixed):
    from ..io.analysis import write_bifurcation
    from ..plots.dynamics import plot_bifurcation
    res = sweep(params, vary, values, **fixed)
    write_bifurcation(out / f"{name}.parquet", res, params, {"vary": vary, **fixed})
    plot_bifurcation(res, out / f"{name}.png")
    return {"png": str(out / f"{name}.png"), "hopf_points": res.hopf, "linear_hopf": res.linear_hopf}


def fig5(params, out):
    return _bifurcation(params, out, "fig5_bifurcation_beta", "beta", np.linspace(0.1, 2.0, 39),
                        load_n=params.wheel_load_n_default)


def fig7(params, out):
    return _bifurcation(params, out, "fig7_bifurcation_load", "load", np.linspace(65, 80, 31), beta=1.6)


def fig9(params, out):
    return _bifurcation(params, out, "fig9_bifurcation_damping", "damping", np.linspace(0, 0.15, 31),
                        beta=1.6, load_n=params.wheel_load_n_default)


def fig6(params, out):
    """Time histories and phase portraits at 36, 180, 324 km/h (the paper's) and at 27 and
    342 km/h (β = 0.15, 1.9: clearly stable; 36 and 324 sit on the Hopf points)."""
    from ..plots.dynamics import plot_time_and_phase
    speeds = np.array([27.0, 36.0, 180.0, 324.0, 342.0])
    run = simulate(params, speeds, revolutions=12)
    from ..io.analysis import write_histories
    write_histories(out / "fig6_histories.parquet", run, params, {"speeds_kmh": speeds.tolist()})
    found = {}
    for i, v in enumerate(speeds):
        path = out / f"fig6_time_phase_{v:.0f}kmh.png"
        plot_time_and_phase(run, i, path)
        found[f"{v:.0f}"] = {"self_excited": bool(run.self_excited[i]),
                             "amplitude_m": float(run.amplitude_m[i]), "png": str(path)}
    return found


def fig8ab(params, out):
    """Creep-force spectra with the vertical dynamic force of eq. 15 (β = 1.6, P0 = 80 kN)."""
    from ..plots.dynamics import plot_force_spectrum
    kd = np.array([0.0025, 0.025, 0.25])
    found = {}
    speed = params.speed_kmh_from_beta(1.6)
    for nd in (1.0, 3.0):
        run = simulate(params, np.full(3, speed), kd=kd, nd=np.full(3, nd), revolutions=40)
        f, a = force_spectrum(run)
        from ..io.analysis import write_spectra
        write_spectra(out / f"fig8_spectrum_nd{nd:.0f}.parquet", f, a, [f"kd={k:g}" for k in kd], params,
                      {"beta": 1.6, "kd": kd.tolist(), "nd": nd})
        f2 = run.rotation_hz[0]
        plot_force_spectrum(f, a, [f"kd = {k:g}, nd = {nd:g}" for k in kd],
                            out / f"fig8_spectrum_nd{nd:.0f}.png", fmax_hz=700,
                            title=f"Creep-force spectrum, β = 1.6, nd = {nd:g} (Fig. 8)",
                            marks=[(nd * f2, f"nd·f2 = {nd * f2:.1f} Hz"),
                                   (run.frequency_hz[0], f"f1 = {run.frequency_hz[0]:.1f} Hz")])
        found[f"nd{nd:.0f}"] = {"self_excited_line_hz": run.frequency_hz.tolist()}
    return found


def fig10a(params, out):
    """Creep-force spectra across the unstable window (the "fixed frequency", §5.1)."""
    from ..plots.dynamics import plot_force_spectrum
    speeds = np.array([198.0, 234.0, 252.0, 270.0, 288.0, 308.0])
    run = simulate(params, speeds, revolutions=30)
    f, a = force_spectrum(run)
    from ..io.analysis import write_spectra
    write_spectra(out / "fig10a_spectra.parquet", f, a, [f"{v:.0f} km/h" for v in speeds], params,
                  {"speeds_kmh": speeds.tolist()})
    plot_force_spectrum(f, a, [f"{v:.0f} km/h: {fl:.2f} Hz" for v, fl in zip(speeds, run.frequency_hz)],
                        out / "fig10a_spectra.png", fmax_hz=800,
                        title="Creep-force spectra in the unstable window (Fig. 10a)")
    lin = stability.growth_rate(params, speeds / 3.6, params.wheel_load_n_default,
                                params.damping_ratio_default)[1]
    return {"speeds_kmh": speeds.tolist(), "line_hz": run.frequency_hz.tolist(),
            "linear_frequency_hz": lin.tolist(), "png": str(out / "fig10a_spectra.png")}


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True):
    """A tqdm bar of ``total`` ``unit``s on stderr, shown only when ``enabled`` and stderr is a
    terminal (as the fleet run's); a nested one is cleared when done. Used by the long
    commands: ``paper``, ``calibrate``, ``bench`` and ``demo``."""
    from tqdm import tqdm
    disable = not enabled or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, dynamic_ncols=True,
                file=sys.stderr, leave=None)


def reproduce(params, out_dir, only=None, wear_options=None, progress: bool = False) -> dict:
    """Write the figures ``only`` (default :data:`FIGURES`) into ``out_dir`` and return the
    numbers of each, by name. ``wear_options`` are :func:`fig10bi`'s keywords; ``progress``
    shows a bar of the figures done on stderr when it is a terminal (off by default)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(only or FIGURES)
    if progress and set(names) - {"fig4"}:
        from .. import taichi_runtime
        taichi_runtime.init()  # as the figures would: its banner now, not across the bar
    found = {}
    with progress_bar(len(names), "paper", "figure", progress) as bar:
        for name in names:
            bar.set_postfix_str(name, refresh=True)
            found[name] = (globals()[name](params, out, **(wear_options or {})) if name == "fig10bi"
                           else globals()[name](params, out))
            bar.update()
    return found


def fig10bi(params, out, distance_km=100_000.0, step_km=10_000.0, revolutions=20.0,
            growth_model=models.DEFAULT_GROWTH_MODEL, aligned_revolutions=2):
    """Circumferential wear shapes (Fig. 10b-i) and the Table 1 wheels, grown by ``growth_model``
    from the same keyed roughness (1 µm rms, seed 0, wheel ids 0..12) over ``distance_km``: the
    dominant order (band 10-40) and its level (``docs/wear.md``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from ..physics.polygon import order_level_db
    from ..plots.polar import plot_polar_profile
    from ..growth.numerics import GrowthNumerics
    from ..growth.simulation import WheelSimulation
    from .polygon_growth import evolve
    cases = [(27, 920), (36, 920), (198, 920), (234, 920), (252, 920), (270, 920), (288, 920),
             (308, 920), (324, 920), (342, 920), (300, 915), (300, 875), (300, 830)]
    speeds = np.array([c[0] for c in cases], dtype=float)
    diam = np.array([c[1] for c in cases], dtype=float) / 1e3
    simulation = WheelSimulation(params, growth_model, GrowthNumerics(revolutions=revolutions,
                                                                      aligned_revolutions=aligned_revolutions))
    hist = evolve(simulation, speeds, diameter_m=diam, distance_km=distance_km, step_km=step_km)
    order, amp, grown = hist.grown((10, 40))
    rows = []
    fig = Figure(figsize=(30, 22))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 5, subplot_kw={"projection": "polar"})
    fig.subplots_adjust(hspace=0.75, wspace=0.55, top=0.93, bottom=0.06)
    common = float(np.abs(hist.profiles.deviation_m).max())  # one scale for every panel
    for i, ((v, d), ax) in enumerate(zip(cases, axes.flat)):
        line = float(hist.frequency_hz[-1, i])
        spec = hist.order_amplitude_m[-1, i]
        top = int(np.argmax(spec[1:]) + 1)
        rows.append({"speed_kmh": v, "diameter_mm": d, "dominant_order": int(order[i]) if grown[i] else None,
                     "uniform": not bool(grown[i]),
                     "amplitude_um": float(amp[i] * 1e6), "level_db": float(order_level_db(amp[i])),
                     "largest_order": top, "largest_amplitude_um": float(spec[top] * 1e6),
                     "line_hz": line, "f1_over_f2": line / (v / 3.6 / (np.pi * d / 1e3)),
                     "locked": bool(hist.locked[-1, i]), "self_excited": bool(hist.self_excited[-1, i]),
                     "windows": int(hist.windows[:, i].sum())})
        r = hist.profiles.radius_m[i]
        plot_polar_profile(ax, r, diameter_m=d / 1e3, exaggeration=_nice_exaggeration(0.25 * r.mean() / common) if common > 0 else None,
                           title=f"{v:g} km/h, D = {d:g} mm: " + (f"N = {order[i]}" if grown[i] else "uniform")
                           + f", {order_level_db(amp[i]):.1f} dB")
    for ax in axes.flat[len(cases):]:
        ax.set_visible(False)
    kind = "closed loop" if models.growth_model(growth_model).closed_loop else "coherent bound (an upper bound)"
    fig.suptitle(f"Wear shapes after {distance_km:,.0f} km ({kind}, {params.wear_law} wear law), "
                 f"one common scale")
    fig.savefig(out / "fig10bi_wear_shapes.png", dpi=70)
    return {"cases": rows, "growth_model": growth_model, "wear_law": params.wear_law,
            "png": str(out / "fig10bi_wear_shapes.png")}


def _nice_exaggeration(x):
    """Largest 1, 2 or 5 × 10^k at or below x (the common magnification of Fig. 10b-i)."""
    e = 10.0 ** np.floor(np.log10(x))
    return next(m * e for m in (5.0, 2.0, 1.0, 0.5) if m * e <= x)
