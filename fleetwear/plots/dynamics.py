"""Figures of the simulated dynamics: time histories, phase portraits, spectra, bifurcations."""
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io.paths import PNG_SOFTWARE
from ..physics.stability import UNITS


def _figure(figsize):
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def plot_time_and_phase(run, i=0, path=None, title=None):
    """Fig. 6: x(t) and the phase portrait (x, ẋ) of wheel ``i`` of a :class:`WheelRun`."""
    r = run.result
    t = r.time_s
    x = r.x_m[i] * 1e6
    v = r.v_m_s[i] * 1e3
    x0 = x[-len(x) // 4:].mean()
    fig = _figure((15, 4.2))
    a, z, b = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.5, 1, 1]})
    a.plot(t, x - x0, lw=0.4, color="C0")
    a.set(xlabel="time t [s]", ylabel="lateral displacement x − x₀ [µm]", title="whole window")
    last = t >= t[-1] - 0.01
    z.plot(t[last] * 1e3, x[last] - x0, lw=1.0, color="C0")
    z.set(xlabel="time t [ms]", ylabel="x − x₀ [µm]", title="last 10 ms")
    b.plot(x - x0, v - v[-len(v) // 4:].mean(), lw=0.3, color="C3")
    b.set(xlabel="x − x₀ [µm]", ylabel="ẋ [mm/s]")
    verdict = "self-excited (limit cycle)" if run.self_excited[i] else "stable (decays)"
    speed = run.batch.speed_kmh[i]
    fig.suptitle(title or f"V = {speed:.0f} km/h, P0 = {run.batch.load_n[i]/1e3:g} kN, "
                 f"ξ = {run.batch.damping_ratio[i]:.4g}: {verdict}; "
                 f"A = {run.amplitude_m[i]*1e6:.3g} µm, f = {run.frequency_hz[i]:.2f} Hz")
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=110, metadata={"Software": PNG_SOFTWARE})
    return fig


def plot_force_spectrum(freq_hz, amplitude_n, labels, path=None, title=None, fmax_hz=800.0,
                        marks=()):
    """Fig. 10a / 8a,b: creep-force amplitude spectra of several runs, on a log scale."""
    fig = _figure((10, 4.5))
    ax = fig.subplots()
    sel = freq_hz <= fmax_hz
    floor = 1e-7 * max(float(np.max(amplitude_n[:, sel])), 1e-30)
    for amp, lab in zip(amplitude_n, labels):
        ax.semilogy(freq_hz[sel], np.maximum(amp[sel], floor), lw=0.9, label=lab)
    for f, lab in marks:
        ax.axvline(f, color="0.5", lw=0.8, ls="--")
        ax.text(f, ax.get_ylim()[1], lab, rotation=90, va="top", ha="right", fontsize=8, color="0.3")
    ax.set(xlabel="frequency [Hz]", ylabel="creep-force amplitude |Fτ| [N]",
           title=title or "Lateral creep-force spectrum")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=110, metadata={"Software": PNG_SOFTWARE})
    return fig


def plot_bifurcation(res, path=None, title=None):
    """Figs. 5, 7, 9: limit-cycle amplitude along the parameter, up and down sweeps."""
    unit, _ = UNITS[res.vary]
    fig = _figure((8.5, 4.6))
    ax = fig.subplots()
    ax.plot(res.values, res.amplitude_m["up"] * 1e6, "o-", ms=4, color="C0", label="sweep up")
    ax.plot(res.values, res.amplitude_m["down"] * 1e6, "s--", ms=5, mfc="none", color="C3",
            label="sweep down")
    for h in res.linear_hopf:
        ax.axvline(h, color="k", lw=0.8, ls=":")
        ax.text(h, ax.get_ylim()[1] * 0.98, f" linear Hopf\n {h:.4g}", va="top", fontsize=8)
    for h in res.hopf:
        ax.plot([h["value"]], [0], marker="^", ms=10, color="C2" if h["kind"] == "supercritical" else "C1")
        ax.annotate(f"{h['kind']}\n{h['value']:.4g}", (h["value"], 0), textcoords="offset points",
                    xytext=(0, 14), ha="center", fontsize=8)
    name = {"beta": "speed ratio β [-]", "load": "wheel load P0 [kN]", "damping": "damping ratio ξ [-]"}
    ax.set(xlabel=name[res.vary], ylabel="limit-cycle amplitude of x [µm]",
           title=title or f"Bifurcation diagram along {res.vary} "
           f"({', '.join(f'{k} = {v:g}' for k, v in res.fixed.items())})")
    ax.legend(loc="center right", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=110, metadata={"Software": PNG_SOFTWARE})
    return fig
