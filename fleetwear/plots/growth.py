"""The growth-rate map: orders against speed, coloured by the closed loop's growth rate, one
panel per wheel diameter, with the orders f1/f2, 2 f1/f2 and f1/(2 f2) drawn over it."""
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import SymLogNorm
from matplotlib.figure import Figure

from ..io.paths import PNG_SOFTWARE
from ..physics import wheel


def plot_growth_map(gm, path=None):
    """PNG of a :class:`~fleetwear.analysis.growth_map.GrowthMap`; returns the path (or, with no
    ``path``, the Figure)."""
    nd = gm.diameter_mm.size
    fig = Figure(figsize=(6.0 * nd, 5.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    lim = float(np.nanmax(np.abs(gm.growth_per_10000km))) or 1.0
    norm = SymLogNorm(linthresh=0.1, vmin=-lim, vmax=lim, base=10)
    dv = np.diff(gm.speed_kmh).min() if gm.speed_kmh.size > 1 else 10.0
    for j, d in enumerate(gm.diameter_mm):
        ax = fig.add_subplot(1, nd, j + 1)
        mesh = ax.pcolormesh(gm.speed_kmh, gm.orders, gm.growth_per_10000km[:, j, :].T, cmap="RdBu_r",
                             norm=norm, shading="nearest")
        f2 = wheel.rotation_frequency(gm.speed_kmh / 3.6, d / 1e3)
        ratio = gm.line_hz[:, j] / f2
        for k, style, lab in ((1.0, "-", "f1/f2"), (2.0, "--", "2 f1/f2"), (0.5, ":", "f1/(2 f2)")):
            ax.plot(gm.speed_kmh, k * ratio, "k" + style, lw=1.2, label=lab)
        lk = np.argwhere(gm.locked[:, j, :])
        if lk.size:
            ax.plot(gm.speed_kmh[lk[:, 0]], gm.orders[lk[:, 1]], "k.", ms=3, label="locked at the probe")
        ax.set_xlim(gm.speed_kmh.min() - dv / 2, gm.speed_kmh.max() + dv / 2)
        ax.set_ylim(0.5, gm.orders.max() + 0.5)
        ax.set_xlabel("speed [km/h]")
        ax.set_ylabel("polygon order")
        method, load, xi = (getattr(gm, k, v) for k, v in (("method", "closed-loop"), ("load_kn", np.nan),
                                                            ("damping_ratio", np.nan)))
        how = "linear loop gain" if method == "linear" else f"closed loop, probe {gm.probe_um:g} µm per order"
        at = f", {load:g} kN, ξ {xi:.3g}" if np.isfinite(load) and np.isfinite(xi) else ""
        ax.set_title(f"D = {d:.0f} mm{at}: {how}", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    cb = fig.colorbar(mesh, ax=fig.axes, shrink=0.9)
    cb.set_label("growth rate per 10,000 km (e-foldings; < 0 decays)")
    if path is None:
        return fig
    fig.savefig(path, dpi=90, metadata={"Software": PNG_SOFTWARE})
    return path
