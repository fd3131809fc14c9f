"""Reports of fleet runs: the run report and the what-if comparison.

:func:`write_report` / :func:`build_report` (:mod:`~fleetwear.reporting.html`), :func:`worklist`
/ :func:`final_state` (:mod:`~fleetwear.reporting.worklist`), :func:`monthly_load` /
:func:`cut_stats` (:mod:`~fleetwear.reporting.workshop`), :func:`compare_runs` /
:func:`write_comparison` (:mod:`~fleetwear.reporting.compare`), :func:`read_run_dir`
(:mod:`~fleetwear.reporting.rundir`). The page and its parts: ``docs/outputs.md``, "The run report".
"""
from .compare import compare_runs, write_comparison
from .html import build_report, render_report, save_report_figures, write_report
from .rundir import RunData, config_from_metadata, read_run_dir, report_view
from .workshop import cut_stats, monthly_load
from .worklist import final_state, worklist

__all__ = ["build_report", "write_report", "render_report", "save_report_figures", "compare_runs",
           "write_comparison", "read_run_dir", "report_view", "config_from_metadata", "RunData",
           "worklist", "final_state", "monthly_load", "cut_stats"]
