"""The two derivations of the growth rate side by side: the closed loop's probes and the linear gain.

:func:`compare` on :data:`CHECK_GRID` (or ``SELF_EXCITED_GRID``, ``QUICK_GRID``), judged by
:func:`agreement` and summed up by :func:`summary`; :func:`paired` marks the conjugate-coupled
orders no per-order gain describes. The criterion and the tables: ``docs/wear.md`` §10, "The two
derivations agree". Command line: ``studies/linear_check.py``.
"""
from __future__ import annotations

import numpy as np

from .growth_map import growth_maps

#: 5 speeds [km/h] x 3 diameters [mm] x 3 loads [N] x 3 damping ratios: the check of docs/wear.md §10
CHECK_GRID = dict(speeds_kmh=(250.0, 280.0, 300.0, 330.0, 350.0), diameters_mm=(920.0, 875.0, 830.0),
                  loads_n=(60e3, 70e3, 80e3), damping_ratios=(0.09, 0.12, 0.15))
#: self-excited cells (past the Hopf point: the harmonic balance and Floquet side of the linear method)
SELF_EXCITED_GRID = dict(speeds_kmh=(200.0, 250.0, 270.0, 288.0, 300.0), diameters_mm=(920.0, 875.0, 830.0),
                         loads_n=(70e3, 80e3, 90e3), damping_ratios=(0.0645, 0.0765))
QUICK_GRID = dict(speeds_kmh=(300.0, 330.0, 350.0), diameters_mm=(875.0,), loads_n=(70e3,), damping_ratios=(0.12,))
#: the closed loop's probe [µm]: small against the amplitude at which the forced lateral vibration
#: reaches creep reversal (0.6 µm on the resonant order at 250 km/h, 830 mm, 60 kN, ξ 0.09:
#: there the map's default 0.1 µm probe is already in the saturating range, docs/wear.md §10)
CHECK_PROBE_UM = 0.01
#: a self-excited order m with 2m this close to an odd multiple of f1/f2 couples to its own conjugate
#: (m ≈ (k/2) f1/f2: the degenerate pair a = N − a of the line or of its harmonics): no complex gain
#: describes it (docs/wear.md §4)
PAIRED_WITHIN = 0.5
#: a self-excited order this close to a multiple of f1/f2 [orders], or a cell whose line lies this
#: close to an order, is as good as locked (then every order a also couples to its partner N − a)
NEARLY_LOCKED_WITHIN = 0.05
#: the agreement asked of the two derivations (per 10,000 km)
RELATIVE_TOLERANCE = 0.10
ABSOLUTE_TOLERANCE = 0.2


def agreement(linear, closed, rtol: float = RELATIVE_TOLERANCE, atol: float = ABSOLUTE_TOLERANCE):
    """Per value: ``(within, same_sign)`` of two growth rates (either may be an array):
    ``|linear − closed| <= max(atol, rtol |closed|)``, and equal signs wherever either rate is
    larger than ``atol`` in magnitude (True where both are small)."""
    lin, cl = np.asarray(linear, dtype=float), np.asarray(closed, dtype=float)
    within = np.abs(lin - cl) <= np.maximum(atol, rtol * np.abs(cl))
    big = (np.abs(lin) > atol) | (np.abs(cl) > atol)
    return within, ~big | (np.sign(lin) == np.sign(cl))


def compare(params, speeds_kmh, diameters_mm, loads_n, damping_ratios, n_orders: int = 40, engine=None,
            probe_um: float = CHECK_PROBE_UM):
    """Both methods on one grid; returns a pandas frame with a row per (cell, order) where both
    apply: ``linear``, ``closed_loop`` [per 10,000 km], ``within``, ``same_sign``, and the
    vertical and lateral parts of the linear rate."""
    import pandas as pd
    lin = growth_maps(params, speeds_kmh, diameters_mm, loads_n, damping_ratios, method="linear", n_orders=n_orders)
    cl = growth_maps(params, speeds_kmh, diameters_mm, loads_n, damping_ratios, method="closed-loop",
                     n_orders=n_orders, engine=engine, probe_um=probe_um)
    frames = []
    for a, b in zip(lin, cl):
        fa, fb = a.to_frame(), b.to_frame()
        keep = ~fb["locked"].to_numpy()
        frames.append(pd.DataFrame({
            "speed_kmh": fa["speed_kmh"], "diameter_mm": fa["diameter_mm"], "load_kn": fa["load_kn"],
            "damping_ratio": fa["damping_ratio"], "order": fa["order"], "linear": fa["growth_per_10000km"],
            "closed_loop": fb["growth_per_10000km"], "vertical": fa["vertical_growth_per_10000km"],
            "lateral": fa["lateral_growth_per_10000km"], "self_excited": fa["self_excited"],
            "line_over_f2": fa["line_over_f2"], "line_hz": fa["line_hz"], "closed_loop_line_hz": fb["line_hz"],
            "lock_hz_per_um": fa["lock_hz_per_um"]})[keep])
    df = pd.concat(frames, ignore_index=True)
    df["within"], df["same_sign"] = agreement(df["linear"].to_numpy(), df["closed_loop"].to_numpy())
    df["paired"] = paired(df["order"].to_numpy(), df["line_over_f2"].to_numpy(), df["self_excited"].to_numpy())
    return df


def paired(order, line_over_f2, self_excited):
    """True where a self-excited order couples to a conjugate (:data:`PAIRED_WITHIN`,
    :data:`NEARLY_LOCKED_WITHIN`): a per-order complex gain is not defined there, in either method."""
    m, r = np.asarray(order, dtype=float), np.asarray(line_over_f2, dtype=float)
    odd = np.arange(1, 9, 2)[:, None]
    near = np.any(np.abs(2.0 * m[None, :] - odd * r[None, :]) < PAIRED_WITHIN, axis=0)
    whole = np.arange(1, 5)[:, None]
    near |= np.any(np.abs(m[None, :] - whole * r[None, :]) < NEARLY_LOCKED_WITHIN, axis=0)
    locked = np.abs(r - np.rint(r)) < NEARLY_LOCKED_WITHIN
    return np.asarray(self_excited, dtype=bool) & (near | locked)


def summary(df, cells_asked: int) -> dict:
    """The numbers ``docs/wear.md`` §10 quotes from :func:`compare`'s frame (the rows not
    :func:`paired`; those are counted apart)."""
    pairs = int(df["paired"].sum())
    df = df[~df["paired"]]
    err = np.abs(df["linear"] - df["closed_loop"])
    cells = df.groupby(["speed_kmh", "diameter_mm", "load_kn", "damping_ratio"]).ngroups
    worst = df.loc[err.idxmax()] if len(df) else None
    return {"cells_asked": cells_asked, "cells_compared": int(cells), "rows": int(len(df)),
            "paired_rows_left_out": pairs, "self_excited_rows": int(df["self_excited"].sum()),
            "within_share": float(df["within"].mean()), "same_sign_share": float(df["same_sign"].mean()),
            "max_abs_error_per_10000km": float(err.max()), "p99_abs_error_per_10000km": float(err.quantile(0.99)),
            "worst": None if worst is None else {k: (float(v) if k != "order" else int(v)) for k, v in worst.items()}}
