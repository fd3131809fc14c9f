"""Reports of fleet runs: the run report and the what-if comparison.

* :func:`write_report` - one self-contained page of a
  :class:`~fleetwear.fleet.result.FleetResult`; :func:`build_report` - the same for a run
  directory, into ``run_dir/report.html`` (:mod:`fleetwear.reporting.html`);
* :func:`compare_runs` / :func:`write_comparison` - a table and a page comparing runs
  (:mod:`fleetwear.reporting.compare`);
* :func:`load_run` - read a run directory back into its ``FleetResult``
  (:mod:`fleetwear.reporting.rundir`).
"""
from .compare import compare_runs, write_comparison
from .html import build_report, render_report, save_report_figures, write_report
from .rundir import RunData, config_from_metadata, load_run, report_view

__all__ = ["build_report", "write_report", "render_report", "save_report_figures", "compare_runs",
           "write_comparison", "load_run", "report_view", "config_from_metadata", "RunData"]
