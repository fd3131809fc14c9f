"""The public API: what ``import fleetwear`` offers, and what the CLI is a thin skin over.

Fleet runs (:func:`run`, :func:`load_run`, :func:`report`, :func:`compare`), single-wheel studies
(:mod:`fleetwear.analysis.studies`, :mod:`fleetwear.analysis.sweeps`); all of it: ``docs/api.md``::

    cfg = fleetwear.load_config("configs/crh3-fleet.toml", wheels=64, horizon_km=20_000)
    result = fleetwear.run(cfg, out="runs/a")      # out=None: in memory only
    again = fleetwear.load_run("runs/a")           # the same FleetResult, from disk
"""
from __future__ import annotations

import contextlib
from pathlib import Path

from . import API_NAMES, taichi_runtime
from .analysis.studies import evolve, hopf, simulate, stability, validate
from .analysis.sweeps import bifurcation, growth_map, paper
from .errors import UserInputError
from .fleet.config import FleetConfig
from .fleet.run.result import FleetResult, FleetSummary

__all__ = list(API_NAMES)

def init(threads: int | None = None) -> None:
    """Initialise Taichi (CPU, f64) for this process, with ``threads`` CPU threads (default
    ``$FLEETWEAR_THREADS`` or all cores).

    The one place Taichi is initialised. Calling it is optional: the first run or study
    initialises with the defaults. Call it first to choose the threads; a later call with
    other threads raises ``RuntimeError`` (Taichi cannot be re-initialised in a process).
    """
    taichi_runtime.init(threads)


def load_config(path_or_dict, **overrides) -> FleetConfig:
    """A checked, frozen :class:`FleetConfig`.

    Parameters
    ----------
    path_or_dict : str, Path, dict or FleetConfig
        A fleet TOML file (``docs/config.md``), the same content as a dict (as
        :func:`tomllib.load` gives it), or a config (returned with the overrides applied).
    **overrides
        ``wheels``, ``horizon_km``, ``seed``, ``threads``, ``shard_wheels``: as the CLI's
        options of the same names (:meth:`FleetConfig.with_overrides`).

    Raises
    ------
    UserInputError
        A bad key or value, with its key path (one line).
    """
    from . import fleet
    if isinstance(path_or_dict, FleetConfig):
        cfg = path_or_dict
    elif isinstance(path_or_dict, dict):
        cfg = fleet.config_from_dict(path_or_dict, name=str(path_or_dict.get("name", "fleet")))
    elif isinstance(path_or_dict, (str, Path)):
        cfg = fleet.load_config(path_or_dict)
    else:
        raise UserInputError("config", type(path_or_dict).__name__, "a TOML path, a dict or a FleetConfig")
    return cfg.with_overrides(**overrides) if overrides else cfg


def _client(workers, scheduler):
    if workers is None and scheduler is None:
        return contextlib.nullcontext(None)
    from .fleet.run.distributed import connect
    return connect(workers=workers, scheduler=scheduler)


def run(config, out=None, workers: int | None = None, scheduler: str | None = None,
        progress: bool = True, *, force: bool = False, resume: bool = False,
        write_report: bool = True, field_file=None, check_invariants: bool = False,
        initial_profiles=None) -> FleetResult:
    """Simulate a fleet's wheel lifecycle; returns a :class:`FleetResult`.

    Parameters
    ----------
    config : FleetConfig, path or dict
        Anything :func:`load_config` takes.
    out : str or Path, optional
        A run directory to write as the run goes (Parquet parts and checkpoints, so that an
        interrupted run resumes with ``resume=True``), then ``wheels.parquet``,
        ``summary.json`` and ``report.html`` (unless ``write_report=False``). None: the run
        stays in memory.
    workers, scheduler
        Run the shards on a local Dask cluster of ``workers`` processes, or on the cluster at
        ``scheduler`` (``tcp://HOST:PORT``); see ``docs/scale-out.md``.
    progress : bool
        A progress bar on stderr (when it is a terminal).
    force, resume
        Replace an earlier run directory at ``out``, or continue the interrupted one there.
    field_file : path, optional
        Field cases of the field check (default: Dong & Cao 2022, Table 1).
    initial_profiles : path, optional
        Measured wheels (``docs/measurements.md``, one campaign): each listed wheel starts
        from its measured diameter and profile; the others are sampled as usual.
    """
    from .fleet.run.simulate import run_fleet
    cfg = load_config(config)
    initial = measured_start(initial_profiles, cfg) if initial_profiles is not None else None
    finish = None
    if out is not None and write_report:
        def finish(result):
            from .fleet.run.rundir import REPORT_FILE
            report(result, Path(result.run_dir) / REPORT_FILE, field_file=field_file)
    with _client(workers, scheduler) as client:
        return run_fleet(cfg, out, progress=progress, force=force, resume=resume, client=client,
                         field_file=field_file, check_invariants=check_invariants,
                         before_complete=finish, initial_profiles=initial)


def validate_growth(preset=None, path=None, *, speed_kmh: float = 300.0, growth_model=None, out=None):
    """Growth checked against repeated measurements (``docs/measurements.md``): each wheel of
    the file run by the model from its first campaign to its later ones at ``speed_kmh``;
    returns the check (hit rate, level error, growth-rate correlation; ``.to_dict()``) and
    writes its page to ``out`` when given."""
    from .analysis.growth_check import check_growth
    from .analysis.studies import checked_speed_kmh, preset_params
    from .io.paths import check_writable
    from .presets import DEFAULT_PRESET
    if out is not None:
        check_writable(out, "out", suffix=".html")
    init()
    result = check_growth(preset_params(preset or DEFAULT_PRESET), path, checked_speed_kmh(speed_kmh), growth_model)
    if out is not None:
        from .reporting.measured import write_growth_check
        write_growth_check(result.to_dict(), out)
    return result


def measured_start(path, config=None) -> dict:
    """The measured wheels of a measurement CSV (one campaign) on the model's grid, by wheel id;
    with ``config``, the wheel ids are checked against its fleet before anything is fitted."""
    from .io.schema import N_PROFILE_BINS
    from .fleet.run.simulate import check_measured
    from .io.measured import on_model_grid, one_per_wheel, read_measurements
    rows = read_measurements(path)
    if config is not None:
        first = rows.drop_duplicates("wheel_id")
        check_measured(config, first["wheel_id"].tolist(), first["diameter_mm"].tolist(), str(path))
    return one_per_wheel(on_model_grid(rows, N_PROFILE_BINS), path)


def load_run(run_dir) -> FleetResult:
    """The :class:`FleetResult` of a complete run directory (written by :func:`run` or
    ``fleetwear run``)."""
    from .reporting.rundir import read_run_dir
    return read_run_dir(run_dir)


def report(result, path=None, *, field_file=None, growth_map=None, force: bool = False) -> Path:
    """Write the self-contained HTML report of ``result`` (a :class:`FleetResult` or a run
    directory) to ``path`` (default: ``report.html`` in its run directory); returns the path.
    ``growth_map``: a ``fleetwear growth-map`` Parquet file, drawn in its own section. A page or
    worklist there that fleetwear did not write (or an annotated worklist) is replaced only with
    ``force``."""
    from .fleet.run.rundir import REPORT_FILE
    from .reporting.html import write_report
    from .reporting.rundir import DEFAULT_FIELD_FILE
    if not isinstance(result, FleetResult):
        result = load_run(result)
    if path is None:
        if result.run_dir is None:
            raise UserInputError("path", None, "a file to write (an in-memory run has no run directory)")
        path = Path(result.run_dir) / REPORT_FILE
    if growth_map is not None:
        from .io.analysis import read_growth_map
        read_growth_map(growth_map)            # a bad file: one line, before anything is written
    return write_report(result, path, field_file=DEFAULT_FIELD_FILE if field_file is None else field_file,
                        growth_map=growth_map, force=force)


def report_files(page) -> list[Path]:
    """The files of the report at ``page``: the page and, beside it, its worklist CSV where there
    is one (:func:`fleetwear.reporting.html.worklist_path`)."""
    from .reporting.html import worklist_path
    page = Path(page)
    csv = worklist_path(page)
    return [page] + ([csv] if csv.is_file() else [])


def unlike_runs(results) -> list[str]:
    """Sentences on the runs of ``results`` that differ from the first in horizon, mileage step
    or growth model (:func:`fleetwear.reporting.compare.unlike`; the compare page shows them)."""
    from .reporting.compare import unlike
    return unlike([r if isinstance(r, FleetResult) else load_run(r) for r in results])


def compare(results, path=None, *, field_file=None, force: bool = False):
    """Compare runs (:class:`FleetResult` objects or run directories): returns the table
    (pandas, one row per run) and writes the HTML page to ``path`` when given (a file there that
    fleetwear did not write is replaced only with ``force``)."""
    from .reporting.compare import compare_runs
    from .reporting.html import check_page_target
    from .reporting.rundir import DEFAULT_FIELD_FILE
    results = list(results)
    dirs = [Path(r).resolve() if isinstance(r, (str, Path)) else (r.run_dir and Path(r.run_dir).resolve())
            for r in results]
    seen = [d for d in dirs if d is not None]
    if len(seen) != len(set(seen)):      # `compare A A`: allowed, but said
        import warnings
        same = next(d for d in seen if seen.count(d) > 1)
        warnings.warn(f"compare: {same} is given twice: a run compared with itself, every difference is 0",
                      UserWarning, stacklevel=2)
    if path is not None:
        check_page_target(path, "path", force)
    table, text = compare_runs(results, field_file=DEFAULT_FIELD_FILE if field_file is None else field_file)
    if path is not None:
        from .io.paths import write_page
        write_page(path, text)
    return table


def study_space(space, trials=None, samples=None):
    """The space of an :func:`optimise` or :func:`sensitivity` study, checked: ``space`` (a space
    TOML path or a :class:`~fleetwear.decide.space.Space`; ``docs/optimise.md``) with ``trials``
    (an optimisation's) or ``samples`` (Saltelli's base samples, a power of 2) in place of its own.

    Raises
    ------
    UserInputError
        A bad space file, or ``trials`` / ``samples`` out of range (one line).
    """
    import dataclasses

    from .decide.evaluate import OUTPUTS
    from .decide.space import MAX_TRIALS, Space, load_space, power_of_two
    sp = space if isinstance(space, Space) else load_space(space, outputs_allowed=OUTPUTS)
    if trials is not None:
        if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
            raise UserInputError("trials", trials, f"an integer in 1..{MAX_TRIALS}")
        sp = dataclasses.replace(sp, trials=int(trials))
    if samples is not None:
        sp = dataclasses.replace(sp, samples=power_of_two("samples", samples))
    return sp


def _bar(total: int, progress: bool, desc: str):
    import sys

    from tqdm import tqdm
    return tqdm(total=total, unit="run", desc=desc, dynamic_ncols=True,
                disable=not progress or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty()))


def optimise(config, space, out=None, workers=None, scheduler=None, trials=None, progress=True) -> dict:
    """Search the maintenance policy of ``config`` over ``space`` (a space TOML path or a
    :class:`~fleetwear.decide.space.Space`; ``docs/optimise.md``): each trial a fleet run with
    the config's seed. With ``out``, writes the trials (Parquet), the Pareto front (PNG), a page
    and the best policy as ``best.toml`` there. Returns the summary (what the CLI prints as JSON)."""
    from .decide.optimise import optimise_policy
    from .decide.outputs import optimisation_summary, write_optimisation
    cfg, sp = load_config(config), study_space(space, trials=trials)
    with _client(workers, scheduler) as client, _bar(sp.trials, progress, f"{cfg.name}: trials") as bar:
        opt = optimise_policy(cfg, sp, client=client, on_trial=bar.update)
    return write_optimisation(opt, cfg, out) if out is not None else optimisation_summary(opt, cfg)


def sensitivity(config, space, out=None, workers=None, scheduler=None, samples=None, progress=True) -> dict:
    """Sobol indices (first-order and total, bootstrap intervals) of the fleet outputs of
    ``config`` over the inputs of ``space``; with ``out``, writes the indices and the samples
    (Parquet), a bar chart and a page there. Returns the summary (what the CLI prints as JSON)."""
    from .decide.outputs import sensitivity_summary, write_sensitivity
    from .decide.sensitivity import fleet_sensitivity, runs_needed
    cfg, sp = load_config(config), study_space(space, samples=samples)
    with _client(workers, scheduler) as client, _bar(runs_needed(sp), progress, f"{cfg.name}: runs") as bar:
        sens = fleet_sensitivity(cfg, sp, client=client, on_sample=bar.update)
    return write_sensitivity(sens, cfg, sp, out) if out is not None else sensitivity_summary(sens, cfg, sp)


def calibrate(preset, targets, out, *, name: str | None = None, starts: int = 16, seed: int = 0,
              progress: bool = False) -> dict:
    """Fit a preset's free parameters to the Hopf and frequency targets of a TOML file
    (``docs/model.md``) and save the new preset to ``out`` (.toml); returns the summary
    (:func:`fleetwear.calibration.calibrate_preset`)."""
    from .calibration import calibrate_preset
    return calibrate_preset(preset, targets, out, name=name, starts=starts, seed=seed, progress=progress)


def demo(out="reports/demo", preset=None, *, fleet: bool = True, paper: bool = False, wheels=None,
         horizon_km=None, progress: bool = True) -> dict:
    """The default studies into the directory ``out``: the stability figure, a run of the shipped
    fleet config and, with ``paper``, the paper's figures (``fleet``, with ``wheels`` and
    ``horizon_km`` overrides; it replaces only an earlier demo run there). Returns what was
    written (``figures``, ``hopf_beta``, ``paper``, and ``fleet``'s directory and field check)."""
    from .analysis.paper import progress_bar, reproduce
    from .data import demo_config_path
    from .fleet.run.rundir import RunDir
    from .io.paths import check_writable
    from .physics.stability import hopf_points
    from .plots.stability import plot_critical_curves
    from .presets import DEFAULT_PRESET, load_preset
    params = load_preset(preset or DEFAULT_PRESET)
    cfg = load_config(demo_config_path(), wheels=wheels, horizon_km=horizon_km) if fleet else None
    out = check_writable(out, "out", directory=True)
    if cfg is not None and (out / cfg.name).exists():     # the fleet run replaces an earlier demo run there
        why = RunDir(out / cfg.name).replaceable()
        if why is not None:
            raise UserInputError("out", str(out / cfg.name), "a folder that holds only an earlier demo run "
                                 f"(move your files out of it, or give another `out`); refusing this one: {why}")
    stages = ["stability figure"] + ["paper figures"] * paper + ["fleet run"] * (cfg is not None)
    if progress and len(stages) > 1 and not taichi_runtime.is_initialised():
        # Taichi's banner now, not across the bars; with the threads the first stage would take
        taichi_runtime.init(None if paper else cfg.run.threads)
    with progress_bar(len(stages), "demo", "stage", progress) as bar:
        bar.set_postfix_str(stages[0], refresh=True)
        (out / "stability").mkdir(parents=True, exist_ok=True)
        path = plot_critical_curves(params, out / "stability" / "critical_curves.png")
        pts = hopf_points(params, "beta", load_n=params.wheel_load_n_default)
        bar.update()
        found = {}
        if paper:
            bar.set_postfix_str("paper figures", refresh=True)
            found = reproduce(params, out / "paper", progress=progress)
            bar.update()
        obj = {"figures": [str(path)], "hopf_beta": [p["value"] for p in pts], "paper": list(found)}
        if cfg is not None:
            bar.set_postfix_str("fleet run", refresh=True)
            s = run(cfg, out / cfg.name, progress=progress, force=True).summary
            bar.update()
            obj["fleet"] = {"out": str(out / cfg.name), "field_check_ok": s.field_check_ok,
                            "wall_time_s": s.wall_time_s}
    return obj

