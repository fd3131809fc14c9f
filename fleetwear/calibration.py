"""Fit free preset parameters to targets (Hopf points, frequency bands) from a TOML file.

:func:`load_targets` reads a targets file (``configs/calibration-targets.toml``),
:func:`residuals` is the smooth objective, :func:`calibrate` fits in two stages and
:func:`evaluate` checks every target again exactly. The file format, the objective and the
results: ``docs/model.md`` §5.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import qmc

from .errors import UserInputError, read_toml_file
from .physics import stability
from .physics.wheel import KMH
from .presets import PHYSICAL_RANGES, WheelRailParameters

FREEABLE = (
    "sigma0_n_per_m", "sigma1_n_s_per_m", "sigma2_n_s_per_m", "slip_ratio",
    "stribeck_speed_m_s", "stribeck_exponent", "friction_load_factor", "damping_ratio_default",
    "mu_static", "mu_sliding", "modal_mass_kg", "natural_frequency_hz",
)
_UNITS = {"beta": 1.0, "load": 1e3, "damping": 1.0}  # target unit -> SI


@dataclass(frozen=True)
class HopfTarget:
    vary: str
    target: float  # in beta [-], kN, or xi [-]
    tolerance: float
    beta: float | None = None
    load_kn: float | None = None
    damping_ratio: float | None = None

    def label(self) -> str:
        unit = {"beta": "", "load": " kN", "damping": ""}[self.vary]
        fixed = ", ".join(f"{k}={v:g}" for k, v in
                          (("beta", self.beta), ("load_kn", self.load_kn), ("xi", self.damping_ratio))
                          if v is not None)
        return f"hopf {self.vary} = {self.target:g}{unit} ± {self.tolerance:g} ({fixed})"


@dataclass(frozen=True)
class BandTarget:
    speed_kmh: tuple[float, float]
    band_hz: tuple[float, float]
    samples: int = 7

    def label(self) -> str:
        return (f"frequency in {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz over "
                f"{self.speed_kmh[0]:g}-{self.speed_kmh[1]:g} km/h")


@dataclass(frozen=True)
class LimitCycleBandTarget:
    speed_kmh: tuple[float, float]
    band_hz: tuple[float, float]
    samples: int = 4
    settle_s: float = 0.8  # from steady sliding + 0.1 µm to the limit cycle [s]
    measure_s: float = 0.25  # window whose creep-force line is measured [s]

    def label(self) -> str:
        return (f"limit-cycle creep-force line in {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz over "
                f"{self.speed_kmh[0]:g}-{self.speed_kmh[1]:g} km/h")


@dataclass(frozen=True)
class Targets:
    free: dict[str, tuple[float, float]]
    hopf: tuple[HopfTarget, ...]
    bands: tuple[BandTarget, ...]
    limit_cycle_bands: tuple[LimitCycleBandTarget, ...] = ()

    def linear_only(self) -> "Targets":
        return Targets(self.free, self.hopf, self.bands, ())


def load_targets(path) -> Targets:
    """Read and validate a targets TOML file; errors name the key."""
    path = Path(path)
    data = read_toml_file(path, "targets")
    where = path.name
    unknown = set(data) - {"free", "hopf", "frequency_band", "limit_cycle_band"}
    if unknown:
        k = sorted(unknown)[0]
        raise UserInputError(f"{where}: {k}", data[k],
                             "one of the sections free, hopf, frequency_band, limit_cycle_band")
    free = {}
    for name, bounds in data.get("free", {}).items():
        if name not in FREEABLE:
            raise UserInputError(f"{where}: free.{name}", bounds, f"a freeable parameter ({', '.join(FREEABLE)})")
        if (not isinstance(bounds, list) or len(bounds) != 2
                or not all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
                or not 0 <= bounds[0] < bounds[1]):
            raise UserInputError(f"{where}: free.{name}", bounds, "[low, high] with 0 <= low < high")
        lo, hi, why = PHYSICAL_RANGES[name]
        if not lo <= bounds[0] < bounds[1] <= hi:       # else the fit ends in a preset that is refused
            raise UserInputError(f"{where}: free.{name}", bounds, f"bounds within [{lo:g}, {hi:g}] ({why})")
        free[name] = (float(bounds[0]), float(bounds[1]))
    if not free:
        raise UserInputError(f"{where}: free", None, "at least one parameter to fit")
    hopf = []
    for i, t in enumerate(data.get("hopf", [])):
        key = f"{where}: hopf[{i}]"
        if t.get("vary") not in _UNITS:
            raise UserInputError(f"{key}.vary", t.get("vary"), "beta, load or damping")
        for k in ("target", "tolerance"):
            if not isinstance(t.get(k), (int, float)) or t[k] <= 0 and k == "tolerance":
                raise UserInputError(f"{key}.{k}", t.get(k), "a number (tolerance > 0)")
        extra = set(t) - {"vary", "target", "tolerance", "beta", "load_kn", "damping_ratio"}
        if extra:
            raise UserInputError(f"{key}.{sorted(extra)[0]}", t[sorted(extra)[0]],
                                 "one of vary, target, tolerance, beta, load_kn, damping_ratio")
        hopf.append(HopfTarget(t["vary"], float(t["target"]), float(t["tolerance"]),
                               t.get("beta"), t.get("load_kn"), t.get("damping_ratio")))
    bands = {"frequency_band": [], "limit_cycle_band": []}
    for section, cls in (("frequency_band", BandTarget), ("limit_cycle_band", LimitCycleBandTarget)):
        for i, t in enumerate(data.get(section, [])):
            key = f"{where}: {section}[{i}]"
            extra = set(t) - {"speed_kmh", "band_hz", "samples"}
            if extra:
                raise UserInputError(f"{key}.{sorted(extra)[0]}", t[sorted(extra)[0]],
                                     "one of speed_kmh, band_hz, samples")
            for k in ("speed_kmh", "band_hz"):
                v = t.get(k)
                if (not isinstance(v, list) or len(v) != 2
                        or not all(isinstance(b, (int, float)) for b in v) or not 0 < v[0] <= v[1]):
                    raise UserInputError(f"{key}.{k}", v, "[low, high] with 0 < low <= high")
            n = t.get("samples", cls.samples)
            if not isinstance(n, int) or n < 1:
                raise UserInputError(f"{key}.samples", n, "an integer >= 1")
            bands[section].append(cls(tuple(map(float, t["speed_kmh"])), tuple(map(float, t["band_hz"])), n))
    if not hopf and not bands["frequency_band"] and not bands["limit_cycle_band"]:
        raise UserInputError(f"{where}: hopf", None, "at least one [[hopf]] or band target")
    return Targets(free, tuple(hopf), tuple(bands["frequency_band"]), tuple(bands["limit_cycle_band"]))


def _fixed(params, t: HopfTarget):
    beta = 1.6 if t.beta is None else t.beta
    load = params.wheel_load_n_default if t.load_kn is None else t.load_kn * 1e3
    xi = params.damping_ratio_default if t.damping_ratio is None else t.damping_ratio
    return beta, load, xi


def _growth(params, t: HopfTarget, value):
    beta, load, xi = _fixed(params, t)
    if t.vary == "beta":
        beta = value
    elif t.vary == "load":
        load = value * 1e3
    else:
        xi = value
    return stability.growth_rate(params, params.speed_kmh_from_beta(beta) * KMH, load, xi)


def residuals(params: WheelRailParameters, targets: Targets) -> np.ndarray:
    """Smooth, tolerance-scaled residual vector (see module docstring)."""
    out = []
    for t in targets.hopf:
        h = 1e-3 * max(abs(t.target), 1e-2)
        g0, _ = _growth(params, t, t.target)
        gp, _ = _growth(params, t, t.target + h)
        gm, _ = _growth(params, t, t.target - h)
        slope = (gp - gm) / (2 * h)
        scale = max(abs(slope), 1e-12 * max(abs(g0), 1.0))
        out.append(float(np.clip(g0 / scale, -1e3, 1e3)) / t.tolerance)
    for b in targets.bands:
        v = np.linspace(*b.speed_kmh, b.samples) * KMH
        _, f = stability.growth_rate(params, v, params.wheel_load_n_default, params.damping_ratio_default)
        half = 0.5 * (b.band_hz[1] - b.band_hz[0]) or 1.0
        out.extend((np.maximum(b.band_hz[0] - f, 0) + np.maximum(f - b.band_hz[1], 0)) / half)
    for b in targets.limit_cycle_bands:
        f = limit_cycle_frequency(params, np.linspace(*b.speed_kmh, b.samples), b)
        half = 0.5 * (b.band_hz[1] - b.band_hz[0]) or 1.0
        out.extend((np.maximum(b.band_hz[0] - f, 0) + np.maximum(f - b.band_hz[1], 0)) / half)
    return np.asarray(out)


def limit_cycle_frequency(params, speeds_kmh, target: LimitCycleBandTarget | None = None):
    """Creep-force line [Hz] of the simulated wheel at each speed (Taichi engine).

    Starts at steady sliding displaced by 0.1 µm, runs ``settle_s`` and measures the dominant
    frequency of Fτ over the next ``measure_s`` (sub-Hz: FFT peak refined by a sine fit).
    """
    from .engine.batch import EngineState, WheelBatch
    from .engine.taichi_engine import default_engine
    t = target or LimitCycleBandTarget((0.0, 0.0), (0.0, 0.0))
    batch = WheelBatch.from_values(params, speed_kmh=np.asarray(speeds_kmh, dtype=float))
    engine = default_engine(params)
    res = engine.run(batch, EngineState.steady_sliding(params, batch, perturbation_m=1e-7), t.settle_s)
    res = engine.run(batch, res.state, t.measure_s, record_every=2, record=("force",))
    return res.frequency_hz(signal="force", last_fraction=1.0)


@dataclass
class TargetReport:
    label: str
    achieved: float | None
    residual: float | None  # achieved − target (Hopf), or distance outside the band [Hz]
    met: bool
    detail: str


def evaluate(params: WheelRailParameters, targets: Targets) -> list[TargetReport]:
    """Exact check of every target: Hopf points by root finding, bands by sampling."""
    reports = []
    for t in targets.hopf:
        beta, load, xi = _fixed(params, t)
        lo, hi = {"beta": (0.02, 3.0), "load": (1.0, 300.0), "damping": (0.0, 0.5)}[t.vary]
        pts = stability.hopf_points(params, t.vary, beta=beta, load_n=load, damping_ratio=xi,
                                    value_range=(lo * _UNITS[t.vary], hi * _UNITS[t.vary]))
        vals = [p["value"] / _UNITS[t.vary] for p in pts]
        if not vals:
            reports.append(TargetReport(t.label(), None, None, False, "no Hopf point in range"))
            continue
        best = min(vals, key=lambda v: abs(v - t.target))
        res = best - t.target
        reports.append(TargetReport(t.label(), best, res, abs(res) <= t.tolerance,
                                    f"all Hopf points: {', '.join(f'{v:.4g}' for v in vals)}"))
    for b in targets.bands:
        v = np.linspace(*b.speed_kmh, 4 * b.samples) * KMH
        _, f = stability.growth_rate(params, v, params.wheel_load_n_default, params.damping_ratio_default)
        out = float(max(b.band_hz[0] - f.min(), f.max() - b.band_hz[1], 0.0))
        reports.append(TargetReport(b.label(), None, out, out == 0.0,
                                    f"linear critical-mode frequency {f.min():.2f}-{f.max():.2f} Hz"))
    for b in targets.limit_cycle_bands:
        f = limit_cycle_frequency(params, np.linspace(*b.speed_kmh, 2 * b.samples + 1), b)
        out = float(max(b.band_hz[0] - f.min(), f.max() - b.band_hz[1], 0.0))
        reports.append(TargetReport(b.label(), None, out, out == 0.0,
                                    f"simulated creep-force line {f.min():.2f}-{f.max():.2f} Hz"))
    return reports


@dataclass
class CalibrationResult:
    params: WheelRailParameters
    reports: list[TargetReport]
    cost: float
    starts: int

    @property
    def all_met(self) -> bool:
        return all(r.met for r in self.reports)


def calibrate(start: WheelRailParameters, targets: Targets, name: str, starts: int = 16,
              seed: int = 0, progress: bool = False) -> CalibrationResult:
    """Least-squares fit of ``targets.free`` within bounds, from the preset and a Sobol' set of starts.

    Parameters whose bounds span more than a decade are fitted in log space. ``progress``
    shows a bar of the least-squares fits done (the starts, then the stage-2 fit of
    limit-cycle targets) on stderr when it is a terminal (off by default).
    """
    from .analysis.paper import progress_bar
    names = list(targets.free)
    lo = np.array([targets.free[n][0] for n in names])
    hi = np.array([targets.free[n][1] for n in names])
    logs = (lo > 0) & (hi / np.where(lo > 0, lo, 1) > 10)
    to_u = lambda x: np.where(logs, np.log(np.where(logs, x, 1)), x)
    from_u = lambda u: np.where(logs, np.exp(u), u)
    ulo, uhi = to_u(lo), to_u(hi)

    def params_at(u):
        return start.replace(**{n: float(v) for n, v in zip(names, from_u(u))})

    def fun_for(tg):
        size = len(tg.hopf) + sum(b.samples for b in tg.bands + tg.limit_cycle_bands)

        def fun(u):
            try:
                return residuals(params_at(u), tg)
            except (FloatingPointError, ValueError, ZeroDivisionError):
                return np.full(size, 1e3)
        return fun

    fun = fun_for(targets.linear_only())

    x0 = np.clip(np.array([getattr(start, n) for n in names]), lo, hi)
    candidates = [to_u(x0)]
    m = max(int(math.ceil(math.log2(max(starts - 1, 1)))), 0)
    sob = qmc.Sobol(len(names), scramble=True, seed=seed).random_base2(m)[: max(starts - 1, 1)]
    candidates += list(ulo + sob * (uhi - ulo))
    solutions = []
    stage2 = bool(targets.limit_cycle_bands)
    if progress and stage2:
        from . import taichi_runtime
        taichi_runtime.init()  # as limit_cycle_frequency would: its banner now, not across the bar
    bar = progress_bar(len(candidates) + stage2, "calibrate", "fit", progress)
    with np.errstate(all="ignore"), bar:
        for u0 in candidates:
            u0 = np.clip(u0, ulo + 1e-12 * (uhi - ulo), uhi - 1e-12 * (uhi - ulo))
            sol = least_squares(fun, u0, bounds=(ulo, uhi), x_scale="jac", max_nfev=400)
            solutions.append(sol)
            bar.update()
            bar.set_postfix_str(f"best cost {min(s.cost for s in solutions):.3g}")
            if sol.cost < 1e-10 and not stage2:
                bar.total = bar.n  # an exact fit: the other starts are not needed
                break
        solutions.sort(key=lambda s: s.cost)
        best = solutions[0]
        if targets.limit_cycle_bands:
            # Stage 2: simulated targets. The linear targets leave a family of solutions;
            # start from the member (among the good linear fits) that is best on all targets.
            full = fun_for(targets)
            good = [s for s in solutions if s.cost <= max(1e-8, 10 * solutions[0].cost)][:6]
            start_x = min(good, key=lambda s: float(np.sum(full(s.x) ** 2))).x
            bar.set_postfix_str("limit-cycle targets (simulated)", refresh=True)
            best = least_squares(full, start_x, bounds=(ulo, uhi), x_scale="jac",
                                 diff_step=1e-4, max_nfev=60)
            bar.update()
    fitted = params_at(best.x)
    freed = "; ".join(f"{n} in [{targets.free[n][0]:g}, {targets.free[n][1]:g}]" for n in names)
    fitted = fitted.replace(
        name=name,
        source=f"fleetwear calibrate from preset {start.name!r}; freed: {freed}",
        assumptions=tuple(start.assumptions) + (f"calibrated: {freed}",))
    return CalibrationResult(fitted, evaluate(fitted, targets), float(best.cost), len(candidates))


#: Most least-squares starts of :func:`calibrate_preset`.
MAX_STARTS = 1000
#: Largest seed of the starting points (the starts are drawn by NumPy from a 32-bit seed).
MAX_SEED = 2**32 - 1


def calibrate_preset(preset, targets, out, name: str | None = None, starts: int = 16, seed: int = 0,
                     progress: bool = False) -> dict:
    """Fit the free parameters of ``targets`` (a targets TOML file, :func:`load_targets`) from
    ``preset`` (:func:`calibrate`) and save the new preset ``name`` (default: ``out``'s stem) to
    ``out`` (.toml). Returns the JSON-ready summary: the fitted values, their bounds, each
    target's residual and whether all are met (``all_met``)."""
    from .io.paths import check_writable
    from .presets import load_preset
    start = preset if isinstance(preset, WheelRailParameters) else load_preset(preset)
    goals = load_targets(targets)
    path = Path(out)
    if not path.parent.exists():
        raise UserInputError("out", str(path), "a file in an existing directory")
    check_writable(path, "out", suffix=".toml")       # before minutes of fitting
    if int(starts) != starts or not 1 <= starts <= MAX_STARTS:
        raise UserInputError("starts", starts, f"an integer in 1..{MAX_STARTS}")
    if int(seed) != seed or not 0 <= seed <= MAX_SEED:
        raise UserInputError("seed", seed, f"an integer in 0..{MAX_SEED}")
    res = calibrate(start, goals, name or path.stem, starts=int(starts), seed=int(seed), progress=progress)
    res.params.save(path)
    rows = [{"target": r.label, "achieved": r.achieved, "residual": r.residual, "met": r.met,
             "detail": r.detail} for r in res.reports]
    return {"out": str(path), "preset": res.params.name, "fitted": {n: getattr(res.params, n) for n in goals.free},
            "bounds": goals.free, "targets": rows, "all_met": res.all_met, "cost": res.cost}
