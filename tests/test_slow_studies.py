"""Long studies, excluded from `make test`; run with `make test-slow`."""
import numpy as np
import pytest

from fleetwear.analysis.bifurcation import sweep

pytestmark = pytest.mark.slow


def test_fine_sweep_resolves_the_subcritical_fold_at_beta2(calibrated):
    # docs/model.md §6: the large cycle outlives β2 = 1.8 up to a fold near β = 1.838
    res = sweep(calibrated, "beta", np.linspace(1.74, 1.86, 25), load_n=80e3, window_s=2.0)
    up, down = res.amplitude_m["up"], res.amplitude_m["down"]
    beyond = (res.values > 1.808) & (res.values < 1.83)
    assert np.all(up[beyond] > 1e-7) and np.all(down[beyond] < 1e-9)  # hysteresis (down: decaying kicks)
    fold = res.values[np.flatnonzero(up > 1e-7).max()]
    assert 1.83 <= fold <= 1.845
    h = [p for p in res.hopf if abs(p["value"] - 1.8) < 0.01]
    assert h and h[0]["kind"] == "subcritical"


def test_fleet_statistics_stay_within_their_monte_carlo_interval():
    """Issue 20 item 7: a dt 1e-4 shorter, a 5,000 km step (the speeds still held for
    operation.speed_hold_km) and the probe x 2 move the summary's statistics and modal orders by
    less than their own 95 % interval (32 wheels, 40,000 km; docs/wear.md §5)."""
    from fleetwear.data import demo_config_path
    from fleetwear.fleet import load_config
    from fleetwear.fleet.run.numerics_check import check
    res = check(load_config(demo_config_path()).with_overrides(wheels=32, horizon_km=40_000.0))
    assert set(res["variants"]) == {"dt 1e-4 shorter", "step 5,000 km", "probe x 2"}
    for name, v in res["variants"].items():
        assert v["all_inside"], (name, v)
