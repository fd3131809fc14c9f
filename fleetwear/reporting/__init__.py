"""Post-processing of run directories: the run report and the what-if comparison.

* :func:`build_report` - ``run_dir/report.html``, one self-contained page per run
  (:mod:`fleetwear.report.html`);
* :func:`compare_runs` / :func:`write_comparison` - a table and a page comparing runs
  (:mod:`fleetwear.report.compare`);
* :func:`load_run` - read a run directory (:mod:`fleetwear.report.rundir`).
"""
from .compare import compare_runs, write_comparison
from .html import build_report, render_report, save_report_figures
from .rundir import RunData, config_from_metadata, load_run

__all__ = ["build_report", "render_report", "save_report_figures", "compare_runs",
           "write_comparison", "load_run", "config_from_metadata", "RunData"]
