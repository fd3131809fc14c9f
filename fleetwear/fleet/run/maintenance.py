"""The maintenance policy: which wheels are reprofiled or replaced after a step
(:func:`plan_maintenance`; the rules: ``docs/config.md``, [maintenance])."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...io.schema import EventCode, ReasonCode
from ..config import FleetConfig


@dataclass
class MaintenancePlan:
    """What :func:`plan_maintenance` decides for each wheel (arrays of length n)."""

    event: np.ndarray          # int8 EventCode (none, reprofile, replace)
    reason: np.ndarray         # int8 ReasonCode (meaningful where event > 0)
    diameter_after_m: np.ndarray  # diameter after the event (unchanged where none) [m]

    @property
    def maintained(self) -> np.ndarray:
        return self.event > EventCode.NONE


def plan_maintenance(config: FleetConfig, diameter_m, deviation_m, order_levels_db,
                     km_since_reprofile) -> MaintenancePlan:
    """Decide reprofilings and replacements after a step (pure; see
    ``docs/config.md`` for the rules).

    Parameters
    ----------
    config : FleetConfig
    diameter_m : (n,) diameter after the step's wear [m]
    deviation_m : (n, K) radius deviation after the step's wear [m]
    order_levels_db : (n, >= threshold high order) levels of orders 1, 2, ... [dB re 1 µm]
    km_since_reprofile : (n,) km since the last reprofiling, this step included [km]
    """
    m, fl = config.maintenance, config.fleet
    d = np.asarray(diameter_m, dtype=float)
    n = d.size
    due_interval = np.zeros(n, dtype=bool)
    if m.interval_km is not None:
        due_interval = np.asarray(km_since_reprofile, dtype=float) >= m.interval_km * (1.0 - 1e-12)
    due_threshold = np.zeros(n, dtype=bool)
    if m.threshold_db is not None:
        lo, hi = m.threshold_orders
        worst = np.asarray(order_levels_db, dtype=float)[:, lo - 1:hi].max(axis=1)
        due_threshold = worst > m.threshold_db
    reprofile = due_interval | due_threshold
    dev = np.asarray(deviation_m, dtype=float)
    depth = dev.max(axis=1) - dev.min(axis=1)
    cut = np.where(reprofile, 2.0 * (depth + 1e-3 * m.cut_margin_mm), 0.0)
    after = d - cut
    scrap = after <= 1e-3 * fl.scrap_diameter_mm
    event = np.where(scrap, EventCode.REPLACE, np.where(reprofile, EventCode.REPROFILE, EventCode.NONE))
    reason = np.where(scrap, ReasonCode.SCRAP,
                      np.where(due_interval, ReasonCode.INTERVAL, ReasonCode.THRESHOLD))
    after = np.where(scrap, 1e-3 * m.replacement_diameter_mm, after)
    return MaintenancePlan(event.astype(np.int8), np.where(event > 0, reason, 0).astype(np.int8), after)
