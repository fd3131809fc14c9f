"""Implementations of the CLI subcommands (argument checking, then library calls)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import UserInputError, require_nonnegative, require_positive
from ..physics import stability
from ..physics.wheel import KMH
from ..presets import available_presets, load_preset
from .main import emit


def _operating(args, params):
    """(speed_kmh, load_n, damping_ratio) from the CLI options, validated."""
    speed_kmh = None
    if getattr(args, "speed_kmh", None) is not None:
        speed_kmh = require_positive("--speed-kmh", args.speed_kmh)
    elif getattr(args, "beta", None) is not None:
        speed_kmh = float(params.speed_kmh_from_beta(require_positive("--beta", args.beta)))
    load_n = (params.wheel_load_n_default if args.load_kn is None
              else require_positive("--load-kn", args.load_kn) * 1e3)
    xi = (params.damping_ratio_default if args.damping_ratio is None
          else require_nonnegative("--damping-ratio", args.damping_ratio))
    return speed_kmh, load_n, xi


def cmd_presets(args):
    rows = []
    for name, path in available_presets().items():
        p = load_preset(name)
        rows.append({"name": name, "source": p.source, "file": str(path),
                     "assumptions": list(p.assumptions)})
    text = "\n".join(f"{r['name']:28s} {r['source']}" for r in rows)
    emit({"presets": rows}, args.json, text)


def cmd_stability(args):
    params = load_preset(args.preset)
    speed_kmh, load_n, xi = _operating(args, params)
    if speed_kmh is None:
        raise UserInputError("--speed-kmh/--beta", None, "one of them (the operating speed)")
    r = stability.analyse(params, speed_kmh * KMH, load_n, xi)
    out = {"preset": params.name, "speed_kmh": speed_kmh,
           "beta": float(params.beta_from_speed_kmh(speed_kmh)), "load_kn": load_n / 1e3,
           "damping_ratio": xi, "stable": r.stable, "growth_rate_per_s": r.growth_rate_per_s,
           "frequency_hz": r.frequency_hz,
           "eigenvalues": [[float(e.real), float(e.imag)] for e in r.eigenvalues],
           "routh_hurwitz": {"a1": r.coefficients[0], "a2": r.coefficients[1],
                             "a3": r.coefficients[2], "a1a2_minus_a3": r.hurwitz}}
    text = (f"{params.name} at {speed_kmh:g} km/h (β = {out['beta']:.4g}), P0 = {load_n/1e3:g} kN, "
            f"ξ = {xi:g}: {'stable' if r.stable else 'UNSTABLE (self-excited)'}; critical pair "
            f"growth {r.growth_rate_per_s:.4g} 1/s at {r.frequency_hz:.2f} Hz")
    emit(out, args.json, text)


_HOPF_UNIT = {"beta": (1.0, "β"), "load": (1e3, "kN"), "damping": (1.0, "ξ")}


def cmd_hopf(args):
    params = load_preset(args.preset)
    beta = 1.6 if args.beta is None else require_positive("--beta", args.beta)
    load_n = (params.wheel_load_n_default if args.load_kn is None
              else require_positive("--load-kn", args.load_kn) * 1e3)
    xi = (params.damping_ratio_default if args.damping_ratio is None
          else require_nonnegative("--damping-ratio", args.damping_ratio))
    scale, unit = _HOPF_UNIT[args.vary]
    rng = None
    if args.lo is not None or args.hi is not None:
        lo = require_nonnegative("--from", args.lo if args.lo is not None else 0.0)
        hi = require_positive("--to", args.hi if args.hi is not None else 0.0)
        if hi <= lo:
            raise UserInputError("--to", hi, f"a value above --from ({lo:g})")
        rng = (lo * scale, hi * scale)
    pts = stability.hopf_points(params, args.vary, beta=beta, load_n=load_n, damping_ratio=xi,
                                value_range=rng)
    vals = [p["value"] / scale for p in pts]
    freqs = []
    for p in pts:
        b, l, x = beta, load_n, xi
        if args.vary == "beta":
            b = p["value"]
        elif args.vary == "load":
            l = p["value"]
        else:
            x = p["value"]
        freqs.append(float(stability.growth_rate(params, params.speed_kmh_from_beta(b) * KMH, l, x)[1]))
    fixed = {k: v for k, v in (("beta", beta), ("load_kn", load_n / 1e3), ("damping_ratio", xi))
             if not k.startswith({"beta": "beta", "load": "load", "damping": "damping"}[args.vary])}
    out = {"preset": params.name, "vary": args.vary, "unit": unit, "fixed": fixed,
           "critical_values": vals,
           "points": [{"value": v, "direction": p["direction"], "frequency_hz": f}
                      for v, p, f in zip(vals, pts, freqs)]}
    text = (f"{params.name}: Hopf points along {args.vary} ({', '.join(f'{k}={v:g}' for k, v in fixed.items())}): "
            + (", ".join(f"{v:.5g} {unit} ({p['direction']}, {f:.2f} Hz)" for v, p, f in zip(vals, pts, freqs))
               or "none (no change of stability in range)"))
    emit(out, args.json, text)


def cmd_calibrate(args):
    from ..calibration import calibrate, load_targets
    start = load_preset(args.preset)
    targets = load_targets(args.targets)
    out = Path(args.out)
    if not out.parent.exists():
        raise UserInputError("--out", str(out), "a file in an existing directory")
    if args.starts < 1:
        raise UserInputError("--starts", args.starts, "an integer >= 1")
    res = calibrate(start, targets, args.name or out.stem, starts=args.starts, seed=args.seed)
    res.params.save(out)
    rows = [{"target": r.label, "achieved": r.achieved, "residual": r.residual, "met": r.met,
             "detail": r.detail} for r in res.reports]
    fitted = {n: getattr(res.params, n) for n in targets.free}
    obj = {"out": str(out), "fitted": fitted, "bounds": targets.free, "targets": rows,
           "all_met": res.all_met, "cost": res.cost}
    lines = [f"wrote {out} (preset {res.params.name!r}); fitted parameters:"]
    lines += [f"  {n} = {v:.6g}   bounds {targets.free[n]}" for n, v in fitted.items()]
    lines.append("targets:")
    for r in rows:
        res_s = "n/a" if r["residual"] is None else f"{r['residual']:+.3g}"
        lines.append(f"  [{'ok' if r['met'] else 'MISSED'}] {r['target']}: residual {res_s}; {r['detail']}")
    if not res.all_met:
        lines.append("not every target can be met within the bounds: see MISSED above")
    emit(obj, args.json, "\n".join(lines))
    return 0 if res.all_met else 1


def cmd_demo(args):
    from ..plots.stability import plot_critical_curves
    params = load_preset(args.preset)
    out = Path(args.out) / "stability"
    out.mkdir(parents=True, exist_ok=True)
    path = plot_critical_curves(params, out / "critical_curves.png")
    pts = stability.hopf_points(params, "beta", load_n=params.wheel_load_n_default)
    emit({"figures": [str(path)], "hopf_beta": [p["value"] for p in pts]}, args.json,
         f"wrote {path}; Hopf points in β: " + ", ".join(f"{p['value']:.4f}" for p in pts))


def cmd_bench(args):
    from .. import bench
    return bench.main(quick=args.quick)
