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
