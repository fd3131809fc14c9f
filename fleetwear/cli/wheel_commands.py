"""The single-wheel subcommands: options in, one call of :mod:`fleetwear.api` (or of an
analysis function), its ``to_dict()`` out (``--json``) or a few lines for people."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import api
from ..errors import UserInputError, require_nonnegative, require_positive
from ..io.paths import check_replaceable, check_writable
from .command import (Command, add_growth_model, add_operating, add_preset, add_wear_law, add_wheel,
                      options_record, wheel_kwargs)
from .output import emit


def _args_stability(p):
    add_preset(p)
    add_operating(p)


def cmd_stability(args):
    r = api.stability(args.preset, args.speed_kmh, beta=args.beta, load_kn=args.load_kn,
                      damping_ratio=args.damping_ratio)
    text = (f"{r.preset} at {r.speed_kmh:g} km/h (β = {r.beta:.4g}), P0 = {r.load_kn:g} kN, "
            f"ξ = {r.damping_ratio:g}: {'stable' if r.stable else 'UNSTABLE (self-excited)'}; critical pair "
            f"growth {r.growth_rate_per_s:.4g} 1/s at {r.frequency_hz:.2f} Hz")
    emit(r, args.json, text)


def _args_hopf(p):
    add_preset(p)
    p.add_argument("--vary", choices=["beta", "load", "damping"], required=True,
                   help="the parameter searched: speed ratio β, wheel load [kN] or damping ratio ξ")
    p.add_argument("--beta", type=float, help="fixed speed ratio when not varied (default 1.6)")
    p.add_argument("--load-kn", type=float, help="fixed P0 [kN] when not varied")
    p.add_argument("--damping-ratio", type=float, help="fixed ξ when not varied")
    p.add_argument("--from", dest="lo", type=float, help="search range start (β, kN or ξ)")
    p.add_argument("--to", dest="hi", type=float, help="search range end (β, kN or ξ)")


def cmd_hopf(args):
    r = api.hopf(args.preset, args.vary, beta=args.beta, load_kn=args.load_kn,
                 damping_ratio=args.damping_ratio, lo=args.lo, hi=args.hi)
    text = (f"{r.preset}: Hopf points along {r.vary} ({', '.join(f'{k}={v:g}' for k, v in r.fixed.items())}): "
            + (", ".join(f"{p['value']:.5g} {r.unit} ({p['direction']}, {p['frequency_hz']:.2f} Hz)"
                         for p in r.points) or "none (no change of stability in range)"))
    emit(r, args.json, text)


def _args_simulate(p):
    add_wheel(p)
    p.add_argument("--revolutions", type=float, default=40.0, help="simulated wheel revolutions")
    p.add_argument("--distance-km", type=float, default=10000.0,
                   help="distance the polygon is grown over, as `fleetwear evolve` [km]")
    p.add_argument("--step-km", type=float, default=10000.0, help="mileage step of that growth [km]")
    p.add_argument("--plot-prefix", help="write PREFIX_time.png, PREFIX_spectrum.png, PREFIX_polar.png")


def cmd_simulate(args):
    r = api.simulate(args.preset, args.speed_kmh, **wheel_kwargs(args), revolutions=args.revolutions,
                     distance_km=args.distance_km, step_km=args.step_km, plot_prefix=args.plot_prefix,
                     options=options_record(args))
    text = (f"{r.preset} at {r.speed_kmh:g} km/h: " + ("SELF-EXCITED" if r.self_excited else "stable")
            + f", amplitude {r.amplitude_m*1e6:.4g} µm, creep-force line {r.frequency_hz:.2f} Hz,"
            f" rotation {r.rotation_hz:.3f} Hz, f1/f2 = {r.frequency_over_rotation:.3f}"
            f"; after {r.distance_km:,.0f} km: "
            + ("uniform" if r.uniform else f"order {r.polygon_order}, {r.polygon_amplitude_um:.3g} µm")
            + f" ({r.polygon_level_db:.1f} dB); {r.reason}")
    emit(r, args.json, text)


def _args_evolve(p):
    add_wheel(p)
    p.add_argument("--distance-km", type=float, default=100000.0, help="distance run [km]")
    p.add_argument("--step-km", type=float, default=10000.0, help="mileage step reported [km]")
    add_growth_model(p)
    add_wear_law(p)
    p.add_argument("--spinup-s", type=float, default=0.2, help="cold spin-up before a window [s]")
    p.add_argument("--kick-m", type=float, default=1e-7, help="displacement that starts a cold spin-up [m]")
    p.add_argument("--theta0-deg", type=float, default=0.0,
                   help="angle origin of the wheel-fixed frame, from the first contact point [deg]")
    p.add_argument("--revolutions", type=float, default=20.0, help="shortest measured window [revolutions]")
    p.add_argument("--roughness-um", type=float, default=1.0, help="rms of the starting roughness [µm]")
    p.add_argument("--seed", type=int, default=0, help="seed of the starting roughness's phases")
    p.add_argument("--no-feedback", action="store_true", help="the profile does not act on the load")


def cmd_evolve(args):
    r = api.evolve(args.preset, args.speed_kmh, **wheel_kwargs(args), distance_km=args.distance_km,
                   step_km=args.step_km, growth_model=args.growth_model, wear_law=args.wear_law,
                   revolutions=args.revolutions, spinup_s=args.spinup_s, kick_m=args.kick_m,
                   theta0_deg=args.theta0_deg, roughness_um=args.roughness_um, seed=args.seed,
                   feedback=not args.no_feedback)
    text = "\n".join([f"{r.preset} ({r.growth_model}, wear law {r.wear_law}) at {r.speed_kmh:g} km/h:"]
                     + [f"  {h['distance_km']:9,.0f} km: "
                        + ("uniform,  " if h["uniform"] else f"order {h['dominant_order']:2d}, ")
                        + f"{h['polygon_amplitude_um']:7.3f} µm ({h['polygon_level_db']:6.1f} dB)"
                        f"{'  locked' if h['locked'] else ''}" for h in r.history] + [f"  {r.reason}"])
    emit(r, args.json, text)


def _args_validate(p):
    p.add_argument("--field", help="CSV: case,train,speed_kmh,diameter_mm,order_low,order_high,frequency_hz,source "
                                   "(default: the shipped Table 1 of Dong & Cao 2022)")
    add_preset(p)
    p.add_argument("--revolutions", type=float, default=20.0, help="shortest measured window [revolutions]")
    p.add_argument("--distance-km", type=float, default=50000.0, help="distance each case is run [km]")
    add_growth_model(p)
    add_wear_law(p)
    p.add_argument("--growth", metavar="FILE",
                   help="instead: check growth against two or more measurement campaigns of the same "
                        "wheels (CSV, docs/measurements.md)")
    p.add_argument("--speed-kmh", type=float, default=300.0,
                   help="--growth: the wheels' operating speed between the campaigns [km/h]")
    p.add_argument("--out", help="--growth: also write an HTML page to this .html file")


def cmd_validate_growth(args):
    r = api.validate_growth(args.preset, args.growth, speed_kmh=args.speed_kmh, growth_model=args.growth_model,
                            out=args.out)
    corr = "n/a" if r.growth_correlation is None else f"{r.growth_correlation:+.2f}"
    text = "\n".join([f"{r.file}: {r.pairs} wheel(s): dominant order hit rate {r.hit_rate:.0%}, mean level "
                      f"error {r.level_error_db:.1f} dB, growth-rate correlation {corr}"]
                     + [f"  wheel {w['wheel_id']}: measured order {w['measured_order']}, predicted "
                        f"{w['predicted_order']}, level error {w['level_error_db']:.1f} dB" for w in r.wheels])
    emit(r, args.json, text)


def cmd_validate(args):
    if args.growth is not None:
        return cmd_validate_growth(args)
    r = api.validate(args.preset, args.field, revolutions=args.revolutions, distance_km=args.distance_km,
                     growth_model=args.growth_model, wear_law=args.wear_law)
    text = "\n".join(f"[{'ok' if c['ok'] else 'FAIL'}] {c['case']}: order {c['predicted_order']} "
                     f"(field {c['order_low']}-{c['order_high']}), f1 {c['predicted_frequency_hz']:.1f} Hz"
                     + (f" (field {c['measured_frequency_hz']:g})" if c["measured_frequency_hz"] else "")
                     for c in r.cases)
    emit(r, args.json, text)
    return 0 if r.all_ok else 1


MAX_POINTS = 2001
"""Most points of a bifurcation sweep (each one a simulated window, up and down)."""

MAX_WINDOW_S = 60.0
"""Longest simulated time per bifurcation point [s]."""

MAX_GRID_POINTS = 2000
"""Most (speed, diameter) cells of a growth map."""


def _check_out(path_str, option, suffix, force: bool = False):
    path = Path(path_str)
    if path.suffix.lower() != suffix:
        raise UserInputError(option, path_str, f"a {suffix} file name")
    if not path.parent.exists():
        raise UserInputError(option, path_str, "a file in an existing directory")
    return check_replaceable(check_writable(path, option), option, force)


def _args_bifurcation(p):
    add_preset(p)
    p.add_argument("--force", action="store_true", help="replace files at --out/--plot that fleetwear did not write")
    p.add_argument("--vary", choices=["beta", "load", "damping"], required=True,
                   help="the parameter swept: speed ratio β, wheel load [kN] or damping ratio ξ")
    p.add_argument("--from", dest="lo", type=float, required=True, help="start (β, kN or ξ)")
    p.add_argument("--to", dest="hi", type=float, required=True, help="end (β, kN or ξ)")
    p.add_argument("--points", type=int, default=39, help="points of the sweep (each simulated up and down)")
    p.add_argument("--beta", type=float, help="fixed β when not varied (default 1.6)")
    p.add_argument("--load-kn", type=float, help="fixed P0 [kN] when not varied")
    p.add_argument("--damping-ratio", type=float, help="fixed ξ when not varied")
    p.add_argument("--window-s", type=float, default=0.8, help="simulated time per point [s]")
    p.add_argument("--out", required=True, help="output .parquet file")
    p.add_argument("--plot", help="output .png file")


def cmd_bifurcation(args):
    from ..analysis.bifurcation import UNITS, sweep
    from ..analysis.studies import DEFAULT_BETA, checked_damping, checked_load_n, preset_params
    from ..io.analysis import write_bifurcation
    params = preset_params(args.preset)
    out = _check_out(args.out, "--out", ".parquet", args.force)
    plot = _check_out(args.plot, "--plot", ".png", args.force) if args.plot else None
    lo = require_nonnegative("--from", args.lo)
    hi = require_positive("--to", args.hi)
    if hi <= lo:
        raise UserInputError("--to", hi, f"a value above --from ({lo:g})")
    if args.vary in ("beta", "load") and lo <= 0:
        raise UserInputError("--from", lo, "a speed ratio > 0" if args.vary == "beta" else "a load > 0 kN")
    if args.vary == "damping" and hi >= 1:
        raise UserInputError("--to", hi, "a damping ratio < 1")
    if not 3 <= args.points <= MAX_POINTS:
        raise UserInputError("--points", args.points, f"an integer in 3..{MAX_POINTS}")
    if args.window_s > MAX_WINDOW_S:
        raise UserInputError("--window-s", args.window_s, f"at most {MAX_WINDOW_S:g} s per point")
    beta = DEFAULT_BETA if args.beta is None else require_positive("--beta", args.beta)
    res = sweep(params, args.vary, np.linspace(lo, hi, args.points), beta=beta,
                load_n=checked_load_n(params, args.load_kn), damping_ratio=checked_damping(params, args.damping_ratio),
                window_s=require_positive("--window-s", args.window_s))
    write_bifurcation(out, res, params, options_record(args))
    if plot:
        from ..plots.dynamics import plot_bifurcation
        plot_bifurcation(res, plot)
    unit = UNITS[args.vary][0]
    obj = {"preset": params.name, "vary": args.vary, "unit": unit, "fixed": res.fixed,
           "out": str(out), "plot": str(plot) if plot else None, "hopf_points": res.hopf,
           "linear_hopf": res.linear_hopf,
           "max_amplitude_m": float(max(res.amplitude_m["up"].max(), res.amplitude_m["down"].max()))}
    lines = [f"wrote {out}" + (f" and {plot}" if plot else "")]
    for h in res.hopf:
        lin = "" if h["linear_value"] is None else f" (linear analysis: {h['linear_value']:.4g})"
        lines.append(f"  Hopf point {h['value']:.4g} {unit}{lin}: {h['kind']}"
                     + (", hysteresis" if h["hysteresis"] else ""))
    if not res.hopf:
        lines.append("  no Hopf point in the swept range")
    emit(obj, args.json, "\n".join(lines))


def _grid(spec: str, option: str) -> np.ndarray:
    try:
        if ":" in spec:
            lo, hi, step = (float(x) for x in spec.split(":"))
            if not (step > 0 and hi >= lo):
                raise ValueError
            return np.arange(lo, hi + 0.5 * step, step)
        return np.array([float(x) for x in spec.split(",") if x.strip()])
    except ValueError:
        raise UserInputError(option, spec, "FROM:TO:STEP with STEP > 0, or a comma-separated list") from None


def _args_growth_map(p):
    add_preset(p)
    p.add_argument("--force", action="store_true", help="replace files at --out/--plot that fleetwear did not write")
    p.add_argument("--speeds-kmh", default="200:350:10", help="FROM:TO:STEP or a comma list [km/h]")
    p.add_argument("--diameters-mm", default="920,875,830", help="comma list [mm]")
    p.add_argument("--orders", type=int, default=60, help="orders 1..N")
    p.add_argument("--probe-um", type=float, default=0.1, help="closed-loop: probe amplitude per order [µm]")
    p.add_argument("--method", choices=["closed-loop", "linear"], default="closed-loop",
                   help="closed-loop: probe windows simulated; linear: the loop's transfer functions, in seconds "
                        "(about steady sliding, or about the limit cycle by harmonic balance past the Hopf point)")
    p.add_argument("--loads-kn", help="comma list or FROM:TO:STEP of wheel loads P0 [kN] (default: the preset's)")
    p.add_argument("--damping-ratios", help="comma list or FROM:TO:STEP of damping ratios ξ (default: the preset's)")
    p.add_argument("--out", default="reports/growth_map.parquet", help="output .parquet file")
    p.add_argument("--plot", default="reports/growth_map.png", help="output .png file")
    add_wear_law(p)


def cmd_growth_map(args):
    from ..analysis.growth_map import fastest_orders, growth_maps
    from ..analysis.studies import checked_damping, checked_load_n, preset_params
    from ..io.analysis import write_growth_map
    from ..io.field import DIAMETER_RANGE_MM
    from ..plots.growth import plot_growth_map
    params = preset_params(args.preset, args.wear_law)
    speeds = _grid(args.speeds_kmh, "--speeds-kmh")
    diameters = _grid(args.diameters_mm, "--diameters-mm")
    lo, hi = DIAMETER_RANGE_MM
    if speeds.size == 0 or np.any(speeds <= 0):
        raise UserInputError("--speeds-kmh", args.speeds_kmh, "speeds > 0 km/h")
    if diameters.size == 0 or np.any((diameters < lo) | (diameters > hi)):
        raise UserInputError("--diameters-mm", args.diameters_mm, f"diameters in {lo:g}-{hi:g} mm")
    loads = (np.array([params.wheel_load_n_default]) if args.loads_kn is None else
             np.array([checked_load_n(params, x, "--loads-kn") for x in _grid(args.loads_kn, "--loads-kn")]))
    dampings = (np.array([params.damping_ratio_default]) if args.damping_ratios is None else
                np.array([checked_damping(params, x, "--damping-ratios")
                          for x in _grid(args.damping_ratios, "--damping-ratios")]))
    cells = speeds.size * diameters.size * loads.size * dampings.size
    if loads.size == 0 or dampings.size == 0 or cells > MAX_GRID_POINTS:
        raise UserInputError("--speeds-kmh", args.speeds_kmh, f"1 to {MAX_GRID_POINTS} cells of "
                             f"speed x diameter x load x damping (this is {cells})")
    if not 1 <= args.orders <= 120:
        raise UserInputError("--orders", args.orders, "an integer in 1..120")
    probe = require_positive("--probe-um", args.probe_um)
    out = _check_out(args.out, "--out", ".parquet", args.force)
    plot = _check_out(args.plot, "--plot", ".png", args.force) if args.plot else None
    maps = growth_maps(params, speeds, diameters, loads, dampings, method=args.method, n_orders=args.orders,
                       probe_um=probe)
    write_growth_map(out, maps, params, options_record(args))
    if plot:
        plot_growth_map(maps[0], plot)
    best = [b for gm in maps for b in fastest_orders(gm)]
    obj = {"preset": params.name, "method": args.method, "out": str(out), "plot": str(plot) if plot else None,
           "fastest": best}

    def line(b):
        where = f"  {b['speed_kmh']:5.0f} km/h, {b['diameter_mm']:.0f} mm, {b['load_kn']:g} kN, ξ {b['damping_ratio']:.4g}: "
        if b["fastest_order"] is None:
            return where + "self-excited, but no limit cycle found by the harmonic balance"
        return where + f"order {b['fastest_order']} grows fastest, {b['growth_per_10000km']:+.2f} per 10,000 km"
    emit(obj, args.json, f"wrote {out}" + (f" and {plot}" if plot else "")
         + (f" (the plot: the first of {len(maps)} maps)" if plot and len(maps) > 1 else "") + "\n"
         + "\n".join(line(b) for b in best))


def _args_paper(p):
    add_preset(p)
    p.add_argument("--out", default="reports/paper", help="directory for the figures and their data")
    p.add_argument("--only", help="comma-separated subset, e.g. fig5,fig9")
    p.add_argument("--revolutions", type=float, default=20.0, help="fig10bi: shortest window [revolutions]")
    p.add_argument("--step-km", type=float, default=10000.0, help="fig10bi: mileage step [km]")
    p.add_argument("--distance-km", type=float, default=100000.0, help="fig10bi: distance [km]")
    add_growth_model(p, "fig10bi: growth model")
    add_wear_law(p)
    p.add_argument("--aligned-revolutions", type=int, default=2,
                   help="fig10bi, coherent-bound: revolutions binned apart and phase-aligned")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (figures done) on stderr")


def cmd_paper(args):
    from ..analysis import paper
    from ..analysis.studies import preset_params
    params = preset_params(args.preset, args.wear_law)
    only = None
    if args.only:
        only = [s.strip() for s in args.only.split(",") if s.strip()]
        bad = [s for s in only if s not in paper.FIGURES]
        if bad:
            raise UserInputError("--only", bad[0], f"one of {', '.join(paper.FIGURES)}")
    if args.aligned_revolutions < 2:
        raise UserInputError("--aligned-revolutions", args.aligned_revolutions, "a whole number >= 2")
    wear_options = {"revolutions": require_positive("--revolutions", args.revolutions),
                    "step_km": require_positive("--step-km", args.step_km),
                    "distance_km": require_positive("--distance-km", args.distance_km),
                    "growth_model": args.growth_model, "aligned_revolutions": args.aligned_revolutions}
    check_writable(args.out, "--out", directory=True)
    found = paper.reproduce(params, args.out, only, wear_options=wear_options, progress=not args.no_progress)
    emit({"preset": params.name, "out": args.out, "figures": found}, args.json,
         f"wrote {', '.join(found)} into {args.out}")


COMMANDS = (
    Command("stability", "linear stability of steady sliding at one operating point", _args_stability, cmd_stability),
    Command("hopf", "Hopf points along one parameter (linear analysis)", _args_hopf, cmd_hopf),
    Command("bifurcation", "limit-cycle amplitude along one parameter, sweeping up and down",
            _args_bifurcation, cmd_bifurcation),
    Command("simulate", "simulate one wheel: limit cycle, frequency, spectrum, polygon", _args_simulate, cmd_simulate),
    Command("evolve", "one wheel through mileage: its polygon grown by the wear-dynamics loop",
            _args_evolve, cmd_evolve),
    Command("growth-map", "growth rate per order over speed x diameter (Parquet + PNG)",
            _args_growth_map, cmd_growth_map),
    Command("validate", "simulate every case of a field CSV and check order and frequency",
            _args_validate, cmd_validate),
    Command("paper", "reproduce the paper's figures (PNG + Parquet) into --out", _args_paper, cmd_paper),
)
