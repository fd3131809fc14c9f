"""The fleet lifecycle simulation: every wheel of a fleet, mileage step by mileage step.

:func:`run_fleet` draws a fleet (:func:`~fleetwear.fleet.sampling.sample_fleet`), then for
each of the ``run.n_steps`` mileage steps of ``run.step_km``:

1. draws the trains' speeds (:func:`~fleetwear.fleet.sampling.draw_step_speeds`);
2. runs **one** dynamics window for all wheels at once
   (:func:`~fleetwear.analysis.polygon_growth.wear_window` on a
   :class:`~fleetwear.engine.taichi_engine.TaichiEngine`): a spin-up from steady sliding
   + 1e-8 m (not counted), then the measured window of ``run.window_revolutions`` turns of
   the slowest wheel from wheel angle θ = 0, so that a wheel's wear pattern depends on its
   operating point and current profile only (``docs/wear.md``); with
   ``physics.contact_feedback`` the current profile feeds back into the load through the
   preset's ``contact_stiffness_n_per_m``;
3. removes the window's wear scaled to the step
   (:func:`~fleetwear.analysis.polygon_growth.apply_window_wear`);
4. measures the wheel: self-excited or not (:meth:`WindowResult.self_excited`), the
   creep-force line f1 (:func:`~fleetwear.analysis.single.self_excited_line_hz`, NaN when
   not self-excited), the order spectrum of the profile, the dominant order in 10-40 and
   its amplitude and level (dB re 1 µm), the levels of orders 1-40;
5. applies the maintenance policy (:func:`plan_maintenance`).

Maintenance (``docs/config.md``)
--------------------------------
* **reprofile**, reason ``interval``: the km since the last reprofiling reach
  ``maintenance.interval_km``; reason ``threshold``: the highest single-order level over
  ``maintenance.threshold_orders`` **exceeds** ``maintenance.threshold_db`` (strictly).
  When both are due the reason is ``interval``.
* the cut: radially the polygon depth ``max(δr) − min(δr)`` plus ``cut_margin_mm``, so the
  diameter loses ``2 (depth + margin)``; the new profile is a residual roughness
  (:func:`~fleetwear.fleet.sampling.draw_residual_profile`, rms drawn from
  ``maintenance.residual_roughness_um``).
* **replace**, reason ``scrap``: a wheel whose diameter after the cut, or after the step's
  wear alone, is at or below ``fleet.scrap_diameter_mm`` is replaced by a new wheel of
  ``maintenance.replacement_diameter_mm`` with a residual roughness profile (one event:
  the reprofile it replaces is not logged).
* both reset the km since reprofiling; a replacement also resets the wheel's distance.

Between events the diameter only shrinks and r(θ) never increases (``check_invariants``
asserts it every step).

What a lifecycle row holds
--------------------------
The wheel's state at the **end** of the step, after maintenance: ``diameter_mm``, the
distances, ``dominant_order``, ``polygon_amplitude_um``, ``polygon_level_db`` and
``order_levels_db`` describe the profile the wheel leaves the step with (after a
reprofile: the residual; after a replacement: the new wheel). ``speed_kmh``,
``self_excited``, ``frequency_hz`` and ``mean_wear_mm`` describe the step's window. The
level that triggered a reprofile is in the events table (``polygon_level_db``: the
dominant order's level before the cut). ``distance_km`` counts from the start of the run
(the wheels' earlier mileage is unknown) or from the wheel's installation in the run; the
wheels start round, as if just reprofiled (distance since reprofiling 0).
A last step shorter than ``step_km`` (horizon not a multiple of the step) is scaled to its
own length.

Randomness: one ``numpy.random.Generator`` (:func:`~fleetwear.fleet.sampling.make_rng`),
drawn in a fixed order: the fleet, then per step the speeds, then the residual roughness of
that step's maintained wheels (their rms, then their phases, in wheel order). The engine is
deterministic whatever the thread count, so a config and seed give identical tables.

Outputs (a run directory, see :mod:`fleetwear.report.rundir`): ``lifecycle.parquet`` (one
row group per step), ``events.parquet``, ``profiles.parquet`` (the deviation of a fixed
sample of wheels every step), ``summary.json`` and ``report.html``. They are written into a
temporary directory beside ``out_dir`` and moved there at the end: a failed run leaves
nothing behind.
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserInputError
from .config import MAX_ORDER, FleetConfig
from .sampling import (draw_residual_profile, draw_step_speeds, make_rng, sample_distribution,
                       sample_fleet)

DOMINANT_BAND = (10, 40)
"""Orders searched for the dominant order of a wheel (``dominant_order`` column)."""

PROFILE_SAMPLE_WHEELS = 16
"""Wheels whose full profile goes to ``profiles.parquet`` (evenly spread over the ids)."""

LINE_METHODS = ("refined", "spectral")
"""How the creep-force line f1 is measured (``line_method`` of :func:`run_fleet`):

* ``"refined"`` - :func:`fleetwear.analysis.single.self_excited_line_hz`: high-pass, FFT
  peak, then a damped-sine least-squares fit per wheel (about 25 ms per wheel and step on
  one core, over 90 % of a run's time);
* ``"spectral"`` - the FFT peak alone (:func:`fleetwear.engine.signal.spectral_peak_frequency`
  over the same last half of the window, searched above the same 0.5 f_n): about 40 times
  cheaper; on 194 self-excited wheels of a 20-revolution window it differed from
  ``"refined"`` by 0.005 Hz rms (0.07 Hz at most; FFT bin 2.4 Hz).
"""

DEFAULT_LINE_METHOD = "spectral"  # FFT peak, interpolated (sub-Hz); 40x faster than the fit, same line to 0.07 Hz
"""``line_method`` of :func:`run_fleet` and :func:`simulate_into` when not given."""

RUN_FILES = ("lifecycle.parquet", "events.parquet", "profiles.parquet", "summary.json",
             "report.html")
"""Files of a run directory, as :func:`run_fleet` writes them."""

_EVENT_NONE, _EVENT_REPROFILE, _EVENT_REPLACE = 0, 1, 2   # codes into io.parquet.EVENT_VALUES
_REASON_INTERVAL, _REASON_THRESHOLD, _REASON_SCRAP = 0, 1, 2  # codes into REASON_VALUES

#: force history sampling of the fleet windows, in steps (dt 1.25e-5 s → 6.25 kHz, ten
#: samples per period of the ~580 Hz line; half the memory and FFT work of every 4 steps)
LINE_RECORD_EVERY = 8

LINE_CHUNK_WHEELS = 256
"""Wheels analysed at a time by :func:`creep_force_line_hz` (bounds its memory)."""


# -- maintenance -------------------------------------------------------------------------

@dataclass
class MaintenancePlan:
    """What :func:`plan_maintenance` decides for each wheel (arrays of length n)."""

    event: np.ndarray          # int8 code into EVENT_VALUES (0 none, 1 reprofile, 2 replace)
    reason: np.ndarray         # int8 code into REASON_VALUES (meaningful where event > 0)
    diameter_after_m: np.ndarray  # diameter after the event (unchanged where none) [m]

    @property
    def maintained(self) -> np.ndarray:
        return self.event > 0


def plan_maintenance(config: FleetConfig, diameter_m, deviation_m, order_levels_db,
                     km_since_reprofile) -> MaintenancePlan:
    """Decide reprofilings and replacements after a step (pure; see the module docstring).

    Parameters
    ----------
    config : FleetConfig
    diameter_m : (n,) diameter after the step's wear [m]
    deviation_m : (n, K) radius deviation after the step's wear [m]
    order_levels_db : (n, >= threshold high order) levels of orders 1, 2, ... [dB re 1 µm]
    km_since_reprofile : (n,) km since the last reprofiling, this step included
    """
    m, fl = config.maintenance, config.fleet
    d = np.asarray(diameter_m, dtype=float)
    n = d.size
    due_interval = np.zeros(n, dtype=bool)
    if m.interval_km is not None:
        due_interval = np.asarray(km_since_reprofile, dtype=float) >= m.interval_km * (1.0 - 1e-12)
    due_threshold = np.zeros(n, dtype=bool)
    if m.threshold_db is not None:
        lo, hi = m.threshold_orders
        worst = np.asarray(order_levels_db, dtype=float)[:, lo - 1:hi].max(axis=1)
        due_threshold = worst > m.threshold_db
    reprofile = due_interval | due_threshold
    dev = np.asarray(deviation_m, dtype=float)
    depth = dev.max(axis=1) - dev.min(axis=1)
    cut = np.where(reprofile, 2.0 * (depth + 1e-3 * m.cut_margin_mm), 0.0)
    after = d - cut
    scrap = after <= 1e-3 * fl.scrap_diameter_mm
    event = np.where(scrap, _EVENT_REPLACE, np.where(reprofile, _EVENT_REPROFILE, _EVENT_NONE))
    reason = np.where(scrap, _REASON_SCRAP, np.where(due_interval, _REASON_INTERVAL, _REASON_THRESHOLD))
    after = np.where(scrap, 1e-3 * m.replacement_diameter_mm, after)
    return MaintenancePlan(event.astype(np.int8), np.where(event > 0, reason, 0).astype(np.int8), after)


def profile_sample_ids(n_wheels: int, k: int = PROFILE_SAMPLE_WHEELS) -> np.ndarray:
    """Ids of the wheels whose profiles are kept: ``k`` evenly spread ids (all if fewer)."""
    return np.unique(np.round(np.linspace(0, n_wheels - 1, min(k, n_wheels))).astype(np.int64))


def creep_force_line_hz(params, result, self_excited, method: str = "refined",
                        chunk_wheels: int | None = None) -> np.ndarray:
    """f1 [Hz] of the self-excited wheels of a window (NaN for the others); see
    :data:`LINE_METHODS`. Only the self-excited wheels are analysed, ``chunk_wheels`` at a
    time (default :data:`LINE_CHUNK_WHEELS`; the FFTs' temporaries are several times the
    force history, and every wheel is analysed on its own, so the chunking changes nothing
    in the result)."""
    from dataclasses import replace
    if method not in LINE_METHODS:
        raise UserInputError("line_method", method, f"one of {', '.join(LINE_METHODS)}")
    se = np.flatnonzero(np.asarray(self_excited, dtype=bool))
    out = np.full(np.size(self_excited), np.nan)
    f_min = 0.5 * params.natural_frequency_hz
    fs = 1.0 / (result.dt_s * result.record_every)
    chunk = int(chunk_wheels or LINE_CHUNK_WHEELS)
    for lo in range(0, se.size, chunk):
        idx = se[lo:lo + chunk]
        f = result.force_n[idx]
        with np.errstate(all="ignore"):
            if method == "refined":
                from ..analysis.single import self_excited_line_hz
                out[idx] = self_excited_line_hz(replace(result, force_n=f), f_min)
            else:
                from ..engine.signal import spectral_peak_frequency
                seg = f[:, int(round(f.shape[-1] * 0.5)):]   # the last half, as self_excited_line_hz
                out[idx] = spectral_peak_frequency(seg, fs, min_frequency_hz=f_min, pad_factor=2)
    return out


# -- output directory --------------------------------------------------------------------

def _is_replaceable(path: Path) -> bool:
    """Whether ``--force`` may replace ``path``: an empty directory or a run directory."""
    if not path.is_dir() or path.is_symlink():
        return False
    entries = {p.name for p in path.iterdir()}
    return not entries or "lifecycle.parquet" in entries


def check_out_dir(out_dir, force: bool = False) -> Path:
    """Raise :class:`UserInputError` unless ``out_dir`` may be written (see :func:`run_fleet`)."""
    out = Path(out_dir)
    if out.exists() or out.is_symlink():
        if not force:
            raise UserInputError("--out", str(out), "a directory that does not exist yet "
                                 "(pass --force to replace an earlier run)")
        if not _is_replaceable(out):
            raise UserInputError("--out", str(out), "with --force, an earlier run directory "
                                 "(one with lifecycle.parquet) or an empty directory; refusing "
                                 "to replace anything else")
    if out.name in ("", ".", ".."):
        raise UserInputError("--out", str(out), "a directory name (not '.' or '..')")
    return out


def _make_parents(path: Path) -> list[Path]:
    """mkdir -p ``path``; returns the directories it created (outermost first)."""
    created = []
    p = path
    while not p.exists():
        created.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    return created[::-1]


def _umask_permissions(run_dir: Path) -> None:
    """Give the files the permissions of the umask (temporary files are created 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    for p in run_dir.iterdir():
        if p.is_file():
            p.chmod(0o666 & ~mask)


# -- the run -----------------------------------------------------------------------------

def _engine(params, threads: int):
    """A TaichiEngine, initialising Taichi with ``threads`` unless it already runs."""
    from .. import _taichi
    from ..engine.taichi_engine import TaichiEngine
    if _taichi.is_initialised() and _taichi.active_threads() != threads:
        warnings.warn(f"Taichi already runs with {_taichi.active_threads()} threads in this "
                      f"process; run.threads = {threads} is ignored (results do not depend on it)",
                      RuntimeWarning, stacklevel=3)
    else:
        _taichi.init(threads)
    return TaichiEngine(params), _taichi.active_threads()


def _progress(iterable, config, progress: bool):
    from tqdm import tqdm
    disable = not progress or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    return tqdm(iterable, total=config.run.n_steps, unit="step", disable=disable,
                desc=f"{config.name}: {config.fleet.wheels} wheels", dynamic_ncols=True)


def simulate_into(config: FleetConfig, run_dir, progress: bool = True,
                  check_invariants: bool = False, line_method: str = DEFAULT_LINE_METHOD) -> dict:
    """Simulate ``config`` and write the Parquet files into the existing ``run_dir``.

    The work of :func:`run_fleet` without the directory handling, the summary and the
    report. Returns ``{"threads", "steps", "profile_wheels"}``.
    """
    from ..analysis.polygon_growth import N_BINS, WheelProfiles, apply_window_wear, wear_window
    from ..engine.batch import WheelBatch
    from ..io.parquet import EVENTS_SCHEMA, LIFECYCLE_SCHEMA, N_ORDER_LEVELS, LifecycleWriter
    from ..io.profiles import profiles_schema
    from ..physics import polygon

    run_dir = Path(run_dir)
    rng = make_rng(config)
    sample = sample_fleet(config, rng)          # first: summary.py re-draws daily km this way
    params = config.physics.parameters
    kc = float(params.contact_stiffness_n_per_m) if config.physics.contact_feedback else 0.0
    engine, threads = _engine(params, config.run.threads)
    n, n_bins = sample.n_wheels, N_BINS
    n_orders = min(MAX_ORDER, N_ORDER_LEVELS)
    maint = config.maintenance
    step_km, horizon = float(config.run.step_km), float(config.run.horizon_km)

    profiles = WheelProfiles.round(1e-3 * sample.diameter_mm, n_bins)
    distance = np.zeros(n)
    since = np.zeros(n)
    wheel_id = sample.wheel_id.astype(np.int32)
    load_kn = sample.load_n / 1e3
    kept = profile_sample_ids(n)

    with LifecycleWriter(run_dir / "lifecycle.parquet", LIFECYCLE_SCHEMA, config=config) as lc_w, \
            LifecycleWriter(run_dir / "events.parquet", EVENTS_SCHEMA, config=config) as ev_w, \
            LifecycleWriter(run_dir / "profiles.parquet", profiles_schema(n_bins), config=config,
                            metadata={"fleetwear.profile_wheels": kept.tolist()}) as pr_w:
        for step in _progress(range(config.run.n_steps), config, progress):
            km = min(step_km, horizon - step * step_km)
            speed_kmh = draw_step_speeds(config, sample, rng)
            batch = WheelBatch.from_values(params, speed_kmh=speed_kmh, load_n=sample.load_n,
                                           damping_ratio=sample.damping_ratio,
                                           diameter_m=profiles.diameter_m)
            res = wear_window(engine, params, batch, profiles, config.run.window_revolutions,
                              contact_stiffness_n_per_m=kc,
                              record_every=LINE_RECORD_EVERY)
            if check_invariants:
                d_before, r_before = profiles.diameter_m.copy(), profiles.radius_m
            # the profile's quasi-static feedback is integrated over the step (kc > 0 only)
            fb = {"contact_stiffness_n_per_m": kc, "load_n": batch.load_n} if kc > 0 else {}
            wear_m = apply_window_wear(params, profiles, res, km, **fb)
            if check_invariants:
                assert np.all(profiles.diameter_m <= d_before), "diameter grew in a step"
                assert np.all(profiles.radius_m <= r_before + 1e-15), "r(θ) grew in a step"
                del r_before
            se = res.self_excited()
            freq = creep_force_line_hz(params, res, se, line_method)
            distance += km
            since += km

            # maintenance, on the state after the step's wear
            spectrum = polygon.order_spectrum(profiles.deviation_m)
            levels = polygon.order_level_db(spectrum[:, 1:n_orders + 1])
            dom_before, amp_before = polygon.dominant_order(profiles.deviation_m, band=DOMINANT_BAND)
            plan = plan_maintenance(config, profiles.diameter_m, profiles.deviation_m, levels, since)
            hit = np.flatnonzero(plan.maintained)
            if hit.size:
                ev_w.write({
                    "wheel_id": wheel_id[hit], "step": np.full(hit.size, step, dtype=np.int32),
                    "distance_km": distance[hit].copy(), "event": plan.event[hit],
                    "diameter_before_mm": 1e3 * profiles.diameter_m[hit],
                    "diameter_after_mm": 1e3 * plan.diameter_after_m[hit],
                    "polygon_level_db": polygon.order_level_db(amp_before[hit]),
                    "reason": plan.reason[hit],
                })
                amp_um = sample_distribution(maint.residual_roughness_um, hit.size, rng)
                residual = draw_residual_profile(amp_um, n_bins, rng)
                profiles.diameter_m[hit] = plan.diameter_after_m[hit]
                profiles.deviation_m[hit] = residual
                since[hit] = 0.0
                distance[hit[plan.event[hit] == _EVENT_REPLACE]] = 0.0
                spectrum[hit] = polygon.order_spectrum(residual)
                levels[hit] = polygon.order_level_db(spectrum[hit, 1:n_orders + 1])
            dom, amp = polygon.dominant_order(profiles.deviation_m, band=DOMINANT_BAND) if hit.size \
                else (dom_before, amp_before)
            if n_orders < N_ORDER_LEVELS:
                levels = np.pad(levels, ((0, 0), (0, N_ORDER_LEVELS - n_orders)),
                                constant_values=polygon.LEVEL_FLOOR_DB)

            steps = np.full(n, step, dtype=np.int32)
            lc_w.write({
                "wheel_id": wheel_id, "step": steps, "distance_km": distance.copy(),
                "distance_since_reprofile_km": since.copy(),
                "diameter_mm": 1e3 * profiles.diameter_m, "speed_kmh": speed_kmh,
                "load_kn": load_kn, "damping_ratio": sample.damping_ratio,
                "self_excited": se, "frequency_hz": freq,
                "dominant_order": np.asarray(dom, dtype=np.int16),
                "polygon_amplitude_um": 1e6 * amp,
                "polygon_level_db": polygon.order_level_db(amp),
                "mean_wear_mm": 1e3 * wear_m, "event": plan.event, "order_levels_db": levels,
            })
            pr_w.write({
                "wheel_id": wheel_id[kept], "step": steps[kept], "distance_km": distance[kept],
                "diameter_mm": 1e3 * profiles.diameter_m[kept],
                "deviation_um": 1e6 * profiles.deviation_m[kept],
            })
    return {"threads": threads, "steps": config.run.n_steps, "profile_wheels": int(kept.size)}


def summarise_run(config: FleetConfig, run_dir, wall_time_s=None, field_file=None) -> dict:
    """``summarise`` of the Parquet files in ``run_dir`` with the field check (no writing)."""
    import pyarrow.parquet as pq

    from ..io.field import read_field_cases
    from ..report.rundir import DEFAULT_FIELD_FILE
    from .summary import LIFECYCLE_COLUMNS, summarise
    run_dir = Path(run_dir)
    field_file = DEFAULT_FIELD_FILE if field_file is None else Path(field_file)
    cases = read_field_cases(field_file) if field_file.is_file() else None
    lc = pq.read_table(run_dir / "lifecycle.parquet", columns=list(LIFECYCLE_COLUMNS)).to_pandas()
    ev = pq.read_table(run_dir / "events.parquet").to_pandas()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return summarise(lc, ev, config, cases, wall_time_s=wall_time_s)


def run_fleet(config: FleetConfig, out_dir, progress: bool = True, *, force: bool = False,
              field_file=None, report: bool = True, check_invariants: bool = False,
              line_method: str = DEFAULT_LINE_METHOD) -> dict:
    """Simulate a fleet's wheel lifecycle and write a run directory; returns the summary.

    Parameters
    ----------
    config : FleetConfig
        The checked config, CLI overrides applied (:meth:`FleetConfig.with_overrides`).
    out_dir : str or Path
        The run directory to create (its parents are created). It must not exist, unless
        ``force``: then an earlier run directory (or an empty directory) there is replaced,
        and only once the new run is complete.
    progress : bool
        A tqdm bar over the steps on stderr (only when stderr is a terminal).
    field_file : path, optional
        Field cases for the field check (default: Dong & Cao 2022, Table 1).
    report : bool
        Write ``report.html`` (:func:`fleetwear.report.build_report`).
    check_invariants : bool
        Assert every step that the diameter and r(θ) did not grow (costs two copies of the
        profiles per step).
    line_method : {"refined", "spectral"}
        How f1 (``frequency_hz``) is measured, see :data:`LINE_METHODS`.

    Returns
    -------
    dict
        The summary (:func:`fleetwear.fleet.summary.summarise`, with ``field_check``),
        plus ``threads`` (the engine's CPU threads) and ``steps``, as written to
        ``summary.json``; and ``run_dir`` (the path, not in the file).

    Raises
    ------
    UserInputError
        ``out_dir`` exists (without ``force``), or ``force`` would replace something that
        is not a run directory. Nothing is written then.
    """
    from .summary import write_summary
    t0 = time.perf_counter()
    if line_method not in LINE_METHODS:
        raise UserInputError("line_method", line_method, f"one of {', '.join(LINE_METHODS)}")
    out = check_out_dir(out_dir, force)
    created = _make_parents(out.parent)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    run_dir = work / out.name     # the final name already, so the report's labels are right
    old = work / (out.name + ".old")
    try:
        run_dir.mkdir()
        info = simulate_into(config, run_dir, progress=progress, check_invariants=check_invariants,
                             line_method=line_method)
        summary = summarise_run(config, run_dir, wall_time_s=time.perf_counter() - t0,
                                field_file=field_file)
        summary["threads"] = info["threads"]
        summary["steps"] = info["steps"]
        summary["line_method"] = line_method
        write_summary(summary, run_dir / "summary.json")
        if report:
            from ..report.html import build_report
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                build_report(run_dir, **({} if field_file is None else {"field_file": field_file}))
        _umask_permissions(run_dir)
        if out.exists() or out.is_symlink():
            check_out_dir(out, force)   # it may have changed while we ran
            os.replace(out, old)
        os.replace(run_dir, out)
    except BaseException:
        if old.exists() and not out.exists():
            os.replace(old, out)        # put the earlier run back
        shutil.rmtree(work, ignore_errors=True)
        for p in reversed(created):
            try:
                p.rmdir()
            except OSError:
                break
        raise
    shutil.rmtree(work, ignore_errors=True)
    summary["run_dir"] = str(out)
    return summary
