"""Figures of a wheel polygon: the circumferential shape in polar form and its order spectrum.

Both functions draw on a given Axes or make their own :class:`matplotlib.figure.Figure`
(no pyplot state, no window; save with ``fig.savefig``) and return the figure.
Levels are in dB re 1 µm, ``L = 10 lg(A² / 2)`` with A in µm (EN 15610 / ISO 3095);
orders and wavelengths ``π D / N`` follow Dong & Cao (2022), eqs. 4-5.
"""
import matplotlib
import matplotlib.ticker
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import UserInputError
from ..physics import polygon

_UM = 1e6  # [µm per m]


def _nice_floor(x):
    """Largest 1, 2 or 5 × 10^k that is <= x (x > 0)."""
    e = 10.0 ** np.floor(np.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * e <= x:
            return m * e
    return e


def _profiles(radius_m):
    r = np.asarray(radius_m, dtype=float)
    if r.ndim == 1:
        r = r[None, :]
    if r.ndim != 2 or r.shape[-1] < 3:
        raise UserInputError("radius_m", r.shape, "shape (K,) or (M, K) with K >= 3")
    return r


def plot_polar_profile(ax, radius_m, exaggeration=None, reference_radius_m=None, labels=None,
                       title=None, diameter_m=None, band=(10, 40)):
    """Draw r(θ) as its deviation from a reference circle, magnified, in polar form.

    The reference circle (dashed) is the mean radius r̄. A deviation δ(θ) = r(θ) − r̄
    is drawn at distance ``r̄ + exaggeration · δ`` from the centre, so the wheel keeps
    its round outline while a polygon of a few µm becomes visible. The radial tick
    labels give the true deviation δ [µm].

    Parameters
    ----------
    ax : matplotlib polar Axes or None
        Axes to draw on (``projection="polar"``); None makes a new figure.
    radius_m : array_like (K,) or (M, K)
        One profile, or M profiles overlaid (e.g. before / after a wear run), sampled at
        ``θ_k = 2π k / K`` [m].
    exaggeration : float, optional
        Magnification of the deviation [-]; by default the largest deviation is drawn at
        about 25 % of r̄, rounded down to 1, 2 or 5 × 10^k.
    reference_radius_m : float, optional
        r̄ [m]; default the mean of all profiles.
    labels : sequence of str, optional
        Legend entries, one per profile.
    title : str, optional
        Axes title; default names the exaggeration and r̄.
    diameter_m : float, optional
        Wheel diameter for the note on the dominant order's wavelength [m]; default 2 r̄.
    band : (int, int) or None, default (10, 40)
        Orders whose largest member is also named in the note under the plot [-].

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = _profiles(radius_m)
    m, k = r.shape
    r_ref = float(r.mean()) if reference_radius_m is None else float(reference_radius_m)
    if not r_ref > 0:
        raise UserInputError("reference_radius_m", reference_radius_m, "a radius > 0 [m]")
    dev_um = (r - r_ref) * _UM
    dmax = float(np.abs(dev_um).max())
    if exaggeration is None:
        exaggeration = _nice_floor(0.25 * r_ref * _UM / dmax) if dmax > 0 else 1.0
    exaggeration = float(exaggeration)
    if not exaggeration > 0:
        raise UserInputError("exaggeration", exaggeration, "a magnification > 0")

    if ax is None:
        fig = Figure(figsize=(6.4, 7.9), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(projection="polar")
    elif getattr(ax, "name", None) != "polar":
        raise UserInputError("ax", ax, "a polar Axes (projection='polar') or None")
    fig = ax.figure
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)

    span = max(dmax, 1e-9) * 1.15
    ref_dist_um = r_ref * _UM / exaggeration  # reference circle's distance from the centre
    ax.set_rorigin(-ref_dist_um - span)        # radial coordinate is δ [µm]; 0 = circle
    ax.set_rlim(-span, span)
    th = np.append(polygon.sample_angles(k), 2 * np.pi)
    full = np.linspace(0.0, 2 * np.pi, 721)
    ax.plot(full, np.zeros_like(full), ls="--", lw=1.0, color="0.45",
            label=f"reference circle r̄ = {r_ref * 1e3:.1f} mm")
    colors = ["C0", "C3", "C2", "C1", "C4", "C5"]
    for i in range(m):
        lab = labels[i] if labels is not None else ("profile" if m == 1 else f"profile {i + 1}")
        ax.plot(th, np.append(dev_um[i], dev_um[i, 0]), lw=1.6, color=colors[i % len(colors)],
                label=lab)
    ax.set_rlabel_position(0.0)  # along the top radius: the labels stack, not crowd
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(nbins=4, symmetric=True))
    ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:+.4g} µm"
                                                                   if v else "0"))
    ax.tick_params(axis="y", labelsize=7, labelcolor="0.3")
    for t in ax.get_yticklabels():
        t.set_bbox(dict(facecolor="white", edgecolor="none", alpha=0.7, pad=0.5))
    ax.grid(True, color="0.85", lw=0.6)
    if title is None:
        title = (f"Wheel out-of-roundness: deviation δ from r̄ = {r_ref * 1e3:.1f} mm, "
                 f"drawn ×{exaggeration:g}")
    ax.set_title(title, fontsize=10, y=1.0, pad=30)  # fixed y: laid out, clears the 0° label
    # summary of the first profile: peak-to-peak, largest order overall and in the band
    d = 2 * r_ref if diameter_m is None else float(diameter_m)
    ptp = polygon.out_of_roundness(r[0]) * _UM
    parts = [f"peak-to-peak {ptp:.1f} µm"]
    bands = [("largest order", (1, k // 2))]
    if band is not None and band[0] <= k // 2:
        bands.append((f"largest in {band[0]}–{band[1]}", band))
    for name, b in bands:
        n, a = polygon.dominant_order(r[0], band=b)
        parts.append(f"{name}: N = {int(n)}, A = {a * _UM:.1f} µm "
                     f"({polygon.order_level_db(a):.1f} dB re 1 µm), "
                     f"λ = πD/N = {polygon.wavelength_m(n, d) * 1e3:.0f} mm")
    # The summary goes in the legend (below the axes), which constrained layout makes room for.
    leg = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=min(m + 1, 3),
                    fontsize=8, frameon=False, title="\n".join(parts), title_fontsize=8)
    leg.set_in_layout(True)
    return fig


def plot_order_spectrum(ax, radius_m, max_order=None, band=(10, 40), diameter_m=None,
                        reference_m=polygon.REFERENCE_ROUGHNESS_M, floor_db=None, title=None):
    """Bar chart of the level of each polygon order, in dB re 1 µm.

    Parameters
    ----------
    ax : matplotlib Axes or None
        Axes to draw on; None makes a new figure.
    radius_m : array_like (K,)
        One profile sampled at ``θ_k = 2π k / K`` [m].
    max_order : int, optional
        Highest order shown; default ``min(K//2, 60)`` [-].
    band : (int, int), default (10, 40)
        Orders shaded as the band of interest; the largest order in it is marked [-].
    diameter_m : float, optional
        Wheel diameter D; if given, the marked order's wavelength πD/N is noted [m].
    reference_m : float, default 1e-6
        Reference roughness [m].
    floor_db : float, optional
        Bottom of the bars [dB]; default 60 dB below the highest bar, in 10 dB steps.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = np.asarray(radius_m, dtype=float)
    if r.ndim != 1:
        raise UserInputError("radius_m", r.shape, "one profile, shape (K,)")
    amp = polygon.order_spectrum(r)
    n_max = amp.size - 1 if max_order is None else int(max_order)
    n_max = min(n_max, amp.size - 1) if max_order is not None else min(n_max, 60)
    if n_max < 1:
        raise UserInputError("max_order", max_order, "an order >= 1")
    orders = np.arange(1, n_max + 1)
    level = polygon.order_level_db(amp[1:n_max + 1], reference_m)
    if floor_db is None:
        floor_db = 10.0 * np.floor((level.max() - 60.0) / 10.0)
    shown = np.maximum(level, floor_db)

    if ax is None:
        fig = Figure(figsize=(7.5, 3.8), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    fig = ax.figure
    lo, hi = band
    ax.axvspan(lo - 0.5, hi + 0.5, color="#fff2cc", zorder=0,
               label=f"orders {lo}–{hi}")
    colors = np.where((orders >= lo) & (orders <= hi), "C0", "0.6")
    ax.bar(orders, shown - floor_db, bottom=floor_db, width=0.8, color=colors, zorder=2)
    if lo <= n_max and lo <= amp.size - 1:
        n, a = polygon.dominant_order(r, band=(lo, min(hi, n_max)))
        lv = polygon.order_level_db(a, reference_m)
        txt = f"N = {int(n)}: {lv:.1f} dB"
        if diameter_m is not None:
            txt += f"\nλ = {polygon.wavelength_m(n, diameter_m) * 1e3:.0f} mm"
        ax.bar([n], [max(lv, floor_db) - floor_db], bottom=floor_db, width=0.8, color="C3",
               zorder=3)
        ax.annotate(txt, (n, max(lv, floor_db)), xytext=(6, 4), textcoords="offset points",
                    fontsize=8, color="C3", va="bottom")
    n_top = int(orders[np.argmax(level)])
    if not lo <= n_top <= hi:  # name the highest bar too when it lies outside the band
        ax.annotate(f"N = {n_top}: {level.max():.1f} dB", (n_top, shown.max()), xytext=(6, 4),
                    textcoords="offset points", fontsize=8, color="0.35", va="bottom")
    top = max(float(shown.max()), floor_db + 10.0)
    ax.set_ylim(floor_db, 10.0 * np.ceil((top + 6.0) / 10.0))
    ax.set_xlim(0.3, n_max + 0.7)
    ax.set_xlabel("polygon order N [-]")
    ax.set_ylabel("level [dB re 1 µm]")
    ax.grid(True, axis="y", color="0.88", lw=0.6, zorder=1)
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    ax.set_title(title or "Polygon order spectrum, L = 10 lg(A²/2), A in µm", fontsize=10)
    return fig


def plot_polar_profile_file(radius_m, diameter_m, path, title=None):
    """:func:`plot_polar_profile` of one wheel into a PNG file; returns the path."""
    fig = plot_polar_profile(None, radius_m, diameter_m=diameter_m, title=title)
    fig.savefig(path, dpi=100)
    return path
