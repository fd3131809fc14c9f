"""Reports of fleet runs: the run report and the what-if comparison.

* :func:`write_report` - one self-contained page of a
  :class:`~fleetwear.fleet.run.result.FleetResult` (and its ``worklist.csv``); :func:`build_report`
  - the same for a run directory, into ``run_dir/report.html`` (:mod:`fleetwear.reporting.html`);
* :func:`worklist` / :func:`final_state` - the wheels due for reprofiling at the end of a run
  (:mod:`fleetwear.reporting.worklist`); :func:`monthly_load` / :func:`cut_stats` - the
  workshop's load per month and the material per cut (:mod:`fleetwear.reporting.workshop`);
* :func:`compare_runs` / :func:`write_comparison` - a table and a page comparing runs, with
  differences to the first run and their bootstrap confidence intervals
  (:mod:`fleetwear.reporting.compare`, :mod:`fleetwear.fleet.run.metrics`);
* :func:`read_run_dir` - read a run directory back into its ``FleetResult``
  (:mod:`fleetwear.reporting.rundir`).
"""
from .compare import compare_runs, write_comparison
from .html import build_report, render_report, save_report_figures, write_report
from .rundir import RunData, config_from_metadata, read_run_dir, report_view
from .workshop import cut_stats, monthly_load
from .worklist import final_state, worklist

__all__ = ["build_report", "write_report", "render_report", "save_report_figures", "compare_runs",
           "write_comparison", "read_run_dir", "report_view", "config_from_metadata", "RunData",
           "worklist", "final_state", "monthly_load", "cut_stats"]
