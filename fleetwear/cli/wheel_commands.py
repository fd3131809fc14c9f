"""The single-wheel subcommands: options in, one call of :mod:`fleetwear.api` (or of an
analysis function), its ``to_dict()`` out (``--json``) or a few lines for people."""
from __future__ import annotations


import numpy as np

from .. import api
from ..errors import UserInputError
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
                   numerics={"revolutions": args.revolutions, "spinup_s": args.spinup_s, "kick_m": args.kick_m,
                             "theta0_deg": args.theta0_deg},
                   roughness_um=args.roughness_um, seed=args.seed, feedback=not args.no_feedback)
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
    r = api.bifurcation(args.preset, args.vary, args.lo, args.hi, args.points, beta=args.beta,
                        load_kn=args.load_kn, damping_ratio=args.damping_ratio, window_s=args.window_s,
                        out=args.out, plot=args.plot, force=args.force)
    lines = [f"wrote {r.out}" + (f" and {r.plot}" if r.plot else "")]
    for h in r.hopf_points:
        lin = "" if h["linear_value"] is None else f" (linear analysis: {h['linear_value']:.4g})"
        lines.append(f"  Hopf point {h['value']:.4g} {r.unit}{lin}: {h['kind']}"
                     + (", hysteresis" if h["hysteresis"] else ""))
    if not r.hopf_points:
        lines.append("  no Hopf point in the swept range")
    emit(r, args.json, "\n".join(lines))


def _grid(spec: str, option: str) -> np.ndarray:
    from ..analysis.sweeps import MAX_GRID_POINTS
    try:
        if ":" in spec:
            lo, hi, step = (float(x) for x in spec.split(":"))
            if not (step > 0 and hi >= lo):
                raise ValueError
            count = (hi - lo) / step + 1          # counted before np.arange allocates it
        else:
            values = [float(x) for x in spec.split(",") if x.strip()]
            count = len(values)
    except ValueError:
        raise UserInputError(option, spec, "FROM:TO:STEP with STEP > 0, or a comma-separated list") from None
    if not count <= MAX_GRID_POINTS:
        raise UserInputError(option, spec, f"at most {MAX_GRID_POINTS} values (this gives {count:.4g})")
    return np.arange(lo, hi + 0.5 * step, step) if ":" in spec else np.array(values)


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
    r = api.growth_map(args.preset, _grid(args.speeds_kmh, "--speeds-kmh"), _grid(args.diameters_mm, "--diameters-mm"),
                       loads_kn=None if args.loads_kn is None else _grid(args.loads_kn, "--loads-kn"),
                       damping_ratios=None if args.damping_ratios is None else _grid(args.damping_ratios,
                                                                                     "--damping-ratios"),
                       orders=args.orders, probe_um=args.probe_um, method=args.method, wear_law=args.wear_law,
                       out=args.out, plot=args.plot, force=args.force)

    def line(b):
        where = f"  {b['speed_kmh']:5.0f} km/h, {b['diameter_mm']:.0f} mm, {b['load_kn']:g} kN, ξ {b['damping_ratio']:.4g}: "
        if b["fastest_order"] is None:
            return where + "self-excited, but no limit cycle found by the harmonic balance"
        return where + f"order {b['fastest_order']} grows fastest, {b['growth_per_10000km']:+.2f} per 10,000 km"
    emit(r, args.json, f"wrote {r.out}" + (f" and {r.plot}" if r.plot else "")
         + (f" (the plot: the first of {r.maps} maps)" if r.plot and r.maps > 1 else "") + "\n"
         + "\n".join(line(b) for b in r.fastest))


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
    only = [x.strip() for x in args.only.split(",") if x.strip()] if args.only else None
    r = api.paper(args.preset, args.out, only, revolutions=args.revolutions, step_km=args.step_km,
                  distance_km=args.distance_km, growth_model=args.growth_model, wear_law=args.wear_law,
                  aligned_revolutions=args.aligned_revolutions, progress=not args.no_progress)
    emit(r, args.json, f"wrote {', '.join(r.figures)} into {r.out}")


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
