"""Growth checked against repeated measurements (``fleetwear validate`` with a growth file).

For every wheel measured in two or more campaigns (:mod:`fleetwear.io.measured`), the model
runs from the first campaign's profile and diameter over the mileage to each later campaign
(:func:`fleetwear.analysis.polygon_growth.evolve`, at one operating speed), and the predicted
order spectrum is compared with the measured one, orders 10-40:

* **dominant-order hit**: the predicted dominant order equals the measured one;
* **level error**: the mean |L_predicted − L_measured| over the orders [dB re 1 µm];
* **growth-rate correlation**: Pearson's r between the predicted and the measured change of
  level per 10,000 km, over the orders (per wheel), and pooled over all wheels and orders.
"""
from __future__ import annotations

import numpy as np

from .._record import Record
from ..errors import UserInputError
from ..io.measured import order_amplitudes_um, on_model_grid, read_measurements
from ..physics import polygon

BAND = (10, 40)
"""Orders compared [-]."""


class GrowthCheck(Record):
    """Per wheel and overall: ``hit_rate``, ``level_error_db``, ``growth_correlation``,
    ``wheels`` (a list of per-pair dicts)."""


def _levels_db(deviation_um) -> np.ndarray:
    amp_m = 1e-6 * order_amplitudes_um(np.asarray(deviation_um, dtype=float), BAND[1])
    return polygon.order_level_db(amp_m)[..., BAND[0] - 1:BAND[1]]


def _corr(a, b):
    a, b = np.ravel(a), np.ravel(b)
    if a.size < 3 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def check_growth(params, path, speed_kmh: float = 300.0, growth_model=None, revolutions=None) -> GrowthCheck:
    """Run each measured wheel from its first campaign to its later ones and compare (see the
    module docstring); ``params`` a :class:`~fleetwear.presets.WheelRailParameters`."""
    from ..growth.models import DEFAULT_GROWTH_MODEL
    from ..growth.numerics import GrowthNumerics
    from ..growth.simulation import WheelSimulation
    from ..io.schema import N_PROFILE_BINS
    from ..growth.profiles import WheelProfiles
    from .polygon_growth import evolve
    ms = on_model_grid(read_measurements(path), N_PROFILE_BINS)
    by_wheel = {}
    for m in ms:
        by_wheel.setdefault(m.wheel_id, []).append(m)
    pairs = []
    for w, seq in sorted(by_wheel.items()):
        seq = sorted(seq, key=lambda m: m.measured_at)
        for later in seq[1:]:
            dist = later.distance_km - seq[0].distance_km
            if not dist > 0:
                raise UserInputError(f"{path}, column distance_km", later.distance_km,
                                     f"a mileage above the first campaign's ({seq[0].distance_km:g} km) "
                                     f"for wheel {w} on {later.measured_at}")
            pairs.append((seq[0], later, dist))
    if not pairs:
        raise UserInputError(str(path), f"{len(by_wheel)} wheel(s), one campaign each",
                             "two or more campaigns of the same wheels")
    numerics = GrowthNumerics() if revolutions is None else GrowthNumerics(revolutions=float(revolutions))
    rows = []
    for dist in sorted({p[2] for p in pairs}):          # one batch per mileage
        group = [p for p in pairs if p[2] == dist]
        first = np.array([p[0].deviation_um for p in group]) * 1e-6
        d_m = np.array([p[0].diameter_mm for p in group]) / 1e3
        hist = evolve(WheelSimulation(params, growth_model or DEFAULT_GROWTH_MODEL, numerics), speed_kmh,
                      diameter_m=d_m, distance_km=dist, step_km=min(dist, 10000.0),
                      profiles=WheelProfiles(d_m.copy(), first.copy()))
        predicted = hist.profiles.deviation_m * 1e6
        for i, (a, b, _) in enumerate(group):
            l0, lp, lm = _levels_db(a.deviation_um), _levels_db(predicted[i]), _levels_db(b.deviation_um)
            orders = np.arange(BAND[0], BAND[1] + 1)
            rows.append({"wheel_id": a.wheel_id, "from": a.measured_at, "to": b.measured_at, "distance_km": dist,
                         "measured_order": int(orders[np.argmax(lm)]), "predicted_order": int(orders[np.argmax(lp)]),
                         "level_error_db": float(np.mean(np.abs(lp - lm))),
                         "growth_correlation": _corr((lp - l0) / dist * 1e4, (lm - l0) / dist * 1e4),
                         "_dp": (lp - l0) / dist * 1e4, "_dm": (lm - l0) / dist * 1e4})
    hits = [r["measured_order"] == r["predicted_order"] for r in rows]
    pooled = _corr(np.concatenate([r["_dp"] for r in rows]), np.concatenate([r["_dm"] for r in rows]))
    for r in rows:
        r["hit"] = r["measured_order"] == r["predicted_order"]
        del r["_dp"], r["_dm"]
    return GrowthCheck({"preset": params.name, "file": str(path), "speed_kmh": float(speed_kmh),
                        "growth_model": growth_model or DEFAULT_GROWTH_MODEL, "band": list(BAND),
                        "pairs": len(rows), "hit_rate": float(np.mean(hits)),
                        "level_error_db": float(np.mean([r["level_error_db"] for r in rows])),
                        "growth_correlation": pooled, "wheels": rows})
