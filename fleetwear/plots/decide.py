"""Figures of the decision studies: the Pareto front of a policy search and the Sobol indices
of a sensitivity study (``Figure`` objects on their own Agg canvas; pyplot is never used)."""
from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def _figure(figsize) -> Figure:
    fig = Figure(figsize=figsize, constrained_layout=True)
    FigureCanvasAgg(fig)
    return fig


def plot_pareto(trials, pareto, best=None, cost_unit: str = "cost units") -> Figure:
    """Cost against the p95 polygon level of every trial (grey: infeasible), the Pareto front
    (no trial is better in both) and the best feasible trial.

    ``trials``/``pareto``: frames with ``cost``, ``p95_level_db`` and ``feasible``; ``best``:
    the best trial's row (or None).
    """
    fig = _figure((6.4, 4.4))
    ax = fig.add_subplot(1, 1, 1)
    ok = trials["feasible"].to_numpy(dtype=bool)
    ax.scatter(trials.loc[~ok, "cost"], trials.loc[~ok, "p95_level_db"], c="0.7", s=18,
               label="infeasible trial")
    ax.scatter(trials.loc[ok, "cost"], trials.loc[ok, "p95_level_db"], c="tab:blue", s=18,
               label="feasible trial")
    if len(pareto):
        ax.step(pareto["cost"], pareto["p95_level_db"], where="post", c="tab:orange", lw=1.5,
                label="Pareto front")
    if best is not None:
        ax.scatter([best["cost"]], [best["p95_level_db"]], marker="*", s=220, c="tab:red",
                   zorder=5, label="best feasible policy")
    ax.set_xlabel(f"cost per wheel position and 10⁶ km [{cost_unit}]")
    ax.set_ylabel("polygon level, 95th percentile [dB re 1 µm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_sobol(indices) -> Figure:
    """First-order (S1) and total (ST) Sobol indices with their confidence intervals, one
    panel per output (``indices``: output, parameter, S1, S1_conf, ST, ST_conf)."""
    outputs = list(dict.fromkeys(indices["output"]))
    fig = _figure((4.6 * max(1, len(outputs)), 3.8))
    for k, out in enumerate(outputs):
        ax = fig.add_subplot(1, max(1, len(outputs)), k + 1)
        t = indices[indices["output"] == out]
        x = np.arange(len(t))
        ax.bar(x - 0.2, t["S1"], 0.4, yerr=t["S1_conf"], capsize=3, label="first order S1")
        ax.bar(x + 0.2, t["ST"], 0.4, yerr=t["ST_conf"], capsize=3, label="total ST")
        ax.set_xticks(x, [p.split(".")[-1] for p in t["parameter"]], rotation=30, ha="right", fontsize=8)
        ax.axhline(0.0, c="k", lw=0.6)
        ax.set_ylabel("Sobol index [-]")
        ax.set_title(out, fontsize=9)
        ax.legend(fontsize=7)
    return fig
