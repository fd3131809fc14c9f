"""The public API: what ``import fleetwear`` offers, and what the CLI is a thin skin over.

Fleet runs::

    import fleetwear
    fleetwear.init(threads=2)                      # optional: Taichi's CPU threads
    cfg = fleetwear.load_config("configs/crh3-fleet.toml", wheels=64, horizon_km=20_000)
    result = fleetwear.run(cfg)                    # in memory; out="runs/a" also writes a run directory
    result.lifecycle.groupby("step")["polygon_level_db"].median()
    result.summary.mean_wheel_life_years
    fleetwear.report(result, "report.html")
    again = fleetwear.load_run("runs/a")           # the same FleetResult, from disk

Single-wheel studies (:mod:`fleetwear.analysis.studies`): :func:`stability`, :func:`hopf`,
:func:`simulate`, :func:`evolve`, :func:`validate`, each returning a result with
``.to_dict()`` (what ``fleetwear <study> --json`` prints).

See ``docs/api.md``.
"""
from __future__ import annotations

import contextlib
from pathlib import Path

from . import _taichi
from .analysis.studies import evolve, hopf, simulate, stability, validate
from .errors import UserInputError
from .fleet.config import FleetConfig
from .fleet.result import FleetResult, FleetSummary

__all__ = ["init", "load_config", "run", "load_run", "report", "compare", "FleetConfig",
           "FleetResult", "FleetSummary", "stability", "hopf", "simulate", "evolve", "validate"]

REPORT_FILE = "report.html"


def init(threads: int | None = None) -> None:
    """Initialise Taichi (CPU, f64) for this process, with ``threads`` CPU threads (default
    ``$FLEETWEAR_THREADS`` or all cores).

    The one place Taichi is initialised. Calling it is optional: the first run or study
    initialises with the defaults. Call it first to choose the threads; a later call with
    other threads raises ``RuntimeError`` (Taichi cannot be re-initialised in a process).
    """
    _taichi.init(threads)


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
    from .fleet import config_from_dict
    from .fleet import load_config as load_file
    if isinstance(path_or_dict, FleetConfig):
        cfg = path_or_dict
    elif isinstance(path_or_dict, dict):
        cfg = config_from_dict(path_or_dict, name=str(path_or_dict.get("name", "fleet")))
    elif isinstance(path_or_dict, (str, Path)):
        cfg = load_file(path_or_dict)
    else:
        raise UserInputError("config", type(path_or_dict).__name__, "a TOML path, a dict or a FleetConfig")
    return cfg.with_overrides(**overrides) if overrides else cfg


def _client(workers, scheduler):
    if workers is None and scheduler is None:
        return contextlib.nullcontext(None)
    from .fleet.distributed import connect
    return connect(workers=workers, scheduler=scheduler)


def run(config, out=None, workers: int | None = None, scheduler: str | None = None,
        progress: bool = True, *, force: bool = False, resume: bool = False,
        write_report: bool = True, field_file=None, check_invariants: bool = False) -> FleetResult:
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
    """
    from .fleet.simulate import run_fleet
    cfg = load_config(config)
    finish = None
    if out is not None and write_report:
        def finish(result):
            report(result, Path(result.run_dir) / REPORT_FILE, field_file=field_file)
    with _client(workers, scheduler) as client:
        return run_fleet(cfg, out, progress=progress, force=force, resume=resume, client=client,
                         field_file=field_file, check_invariants=check_invariants,
                         before_complete=finish)


def load_run(run_dir) -> FleetResult:
    """The :class:`FleetResult` of a complete run directory (written by :func:`run` or
    ``fleetwear run``)."""
    from .reporting.rundir import load_run as read
    return read(run_dir)


def report(result, path=None, *, field_file=None) -> Path:
    """Write the self-contained HTML report of ``result`` (a :class:`FleetResult` or a run
    directory) to ``path`` (default: ``report.html`` in its run directory); returns the path."""
    from .reporting.html import write_report
    from .reporting.rundir import DEFAULT_FIELD_FILE
    if not isinstance(result, FleetResult):
        result = load_run(result)
    if path is None:
        if result.run_dir is None:
            raise UserInputError("path", None, "a file to write (an in-memory run has no run directory)")
        path = Path(result.run_dir) / REPORT_FILE
    return write_report(result, path, field_file=DEFAULT_FIELD_FILE if field_file is None else field_file)


def compare(results, path=None, *, field_file=None):
    """Compare runs (:class:`FleetResult` objects or run directories): returns the table
    (pandas, one row per run) and writes the HTML page to ``path`` when given."""
    from .reporting.compare import compare_runs
    from .reporting.rundir import DEFAULT_FIELD_FILE
    table, text = compare_runs(list(results), field_file=DEFAULT_FIELD_FILE if field_file is None else field_file)
    if path is not None:
        from .io.atomic import atomic_replace
        atomic_replace(Path(path), lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return table
