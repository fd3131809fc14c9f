"""Figures of the linear stability analysis (Fig. 4 of Dong & Cao 2022)."""
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..physics import stability
from ..physics.wheel import KMH


def plot_critical_curves(params, path, betas=None, load_range_n=(20e3, 200e3),
                         damping_range=(0.0, 0.3)):
    """Fig. 4: P0-β and ξ-β critical curves, with the stable and unstable sides shaded."""
    betas = np.linspace(0.05, 2.4, 80) if betas is None else betas
    fig = Figure(figsize=(15, 4.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    # (a) P0-β: sign of the growth rate on a grid, and the Hopf curve.
    loads = np.linspace(*load_range_n, 120)
    B, P = np.meshgrid(betas, loads)
    rate, _ = stability.growth_rate(params, params.speed_kmh_from_beta(B) * KMH, P,
                                    params.damping_ratio_default)
    ax = axes[0]
    ax.contourf(B, P / 1e3, rate > 0, levels=[-0.5, 0.5, 1.5], colors=["#e8f1fb", "#fbe3e0"])
    ax.contour(B, P / 1e3, rate, levels=[0.0], colors="k", linewidths=1.5)
    ax.set(xlabel="speed ratio β = V / %g km/h [-]" % params.beta_reference_speed_kmh,
           ylabel="wheel load P0 [kN]",
           title=f"(a) P0–β critical curve, ξ = {params.damping_ratio_default:.4g}")
    ax.text(0.55, 0.85, "unstable\n(self-excited)", transform=ax.transAxes, color="#a33")
    ax.text(0.05, 0.1, "stable", transform=ax.transAxes, color="#246")
    # (b) ξ-β
    xis = np.linspace(*damping_range, 120)
    B, X = np.meshgrid(betas, xis)
    rate, _ = stability.growth_rate(params, params.speed_kmh_from_beta(B) * KMH,
                                    params.wheel_load_n_default, X)
    ax = axes[1]
    ax.contourf(B, X, rate > 0, levels=[-0.5, 0.5, 1.5], colors=["#e8f1fb", "#fbe3e0"])
    ax.contour(B, X, rate, levels=[0.0], colors="k", linewidths=1.5)
    ax.set(xlabel="speed ratio β [-]", ylabel="damping ratio ξ [-]",
           title=f"(b) ξ–β critical curve, P0 = {params.wheel_load_n_default / 1e3:g} kN")
    # (c) growth rate and frequency of the critical pair along β
    rate, freq = stability.growth_rate(params, params.speed_kmh_from_beta(betas) * KMH,
                                       params.wheel_load_n_default, params.damping_ratio_default)
    ax = axes[2]
    ax.plot(betas, rate, "C3")
    ax.axhline(0, color="k", lw=0.8)
    ax.set(xlabel="speed ratio β [-]", ylabel="growth rate Re λ [1/s]",
           title="(c) critical pair at the defaults")
    ax2 = ax.twinx()
    ax2.plot(betas, freq, "C0--")
    ax2.set_ylabel("frequency Im λ / 2π [Hz]", color="C0")
    fig.suptitle(f"Linear stability of steady sliding — preset {params.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
