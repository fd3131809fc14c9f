"""The reduced-order growth model (fleetwear.growth.reduced): its tables against the physics
they are built from, its numerics, and its march against the closed loop where it applies."""
import numpy as np
import pytest

from fleetwear.analysis.polygon_growth import evolve
from fleetwear.engine.batch import WheelBatch
from fleetwear.growth import reduced, reduced_tables
from fleetwear.growth.models import Reduced
from fleetwear.growth.simulation import WheelSimulation
from fleetwear.physics import limit_cycle, loop_gain, wheel

NODE_KMH = 288.0          # a lattice node at the preset's load and damping: one cell to build


@pytest.fixture(scope="module")
def params(calibrated):
    return calibrated


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    import os
    old = os.environ.get("FLEETWEAR_CACHE")
    os.environ["FLEETWEAR_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        del os.environ["FLEETWEAR_CACHE"]
    else:
        os.environ["FLEETWEAR_CACHE"] = old


@pytest.fixture(scope="module")
def model(cache, params):
    m = Reduced()
    m.tables(params).at(WheelBatch.from_values(params, speed_kmh=[NODE_KMH], diameter_m=[0.92]))
    return m


def test_a_wheel_on_a_lattice_node_builds_one_cell_and_the_cache_gives_it_back(model, params):
    t = model.tables(params)
    assert t.built == 1 and len(t.cells) == 1
    again = reduced_tables.ReducedTables(params, t.reference)      # a new object reads the cell from the cache
    wt = again.at(WheelBatch.from_values(params, speed_kmh=[NODE_KMH], diameter_m=[0.92]))
    assert again.built == 0
    cell = next(iter(t.cells.values()))
    assert np.array_equal(next(iter(again.cells.values())).growth_per_rev, cell.growth_per_rev)
    assert cell.excited and wt.excited[0] and abs(wt.f1_hz[0] - cell.f1_hz) < 1e-12


def test_tabulated_gains_are_the_limit_cycles_at_every_order_off_the_line(model, params):
    """G(f) interpolated onto the orders of a wheel equals the Floquet gain evaluated at them
    (the diameter enters only through the frequency), away from the two orders next to f1/f2
    and the bridged singularities at 2 f1, 3 f1, ..."""
    d = 0.905
    v = NODE_KMH / 3.6
    wt = model.tables(params).at(WheelBatch.from_values(params, speed_kmh=[NODE_KMH], diameter_m=[d]))
    orders = np.arange(1, 61)
    cycle = limit_cycle.limit_cycle(params, v, params.wheel_load_n_default, params.damping_ratio_default,
                                    points=model.grid.balance_points)
    direct = limit_cycle.self_excited_loop_gain(params, cycle, orders, v, d, params.wheel_load_n_default,
                                                params.damping_ratio_default).gain
    f2 = wheel.rotation_frequency(v, d)
    near, _ = reduced.near_orders(wt.f1_hz, np.array([f2]))
    k = np.round(orders * f2 / wt.f1_hz[0])
    bridged = (k >= 2) & (np.abs(orders * f2 - k * wt.f1_hz[0]) < model.grid.harmonic_gap_hz)
    off = ~np.isin(orders, near[0]) & ~bridged
    err = (np.abs(wt.gain[0, :60] - direct) / np.abs(direct))[off]
    assert np.max(err) < 0.03, (orders[off][np.argmax(err)], np.max(err))


def test_describing_function_grows_the_order_below_the_line_and_decays_the_one_above(model, params):
    cell = next(iter(model.tables(params).cells.values()))
    small = cell.amplitude_m < 0.3e-6               # below any lock: the linear gain's sign
    # u = f1/f2 − m > 0: the order's line below f1. At |u| = 0.02 the line drifts 0.4 cycles over
    # a 20-revolution window against an unlocked order, too little to average it out
    below, above = cell.place >= 0.06, cell.place <= -0.06
    assert np.all(cell.growth_per_rev[np.ix_(below, small)] > 0)
    assert np.all(cell.growth_per_rev[np.ix_(above, small)] < 0)
    # a small detuning locks the line from a smaller amplitude than a large one
    first = [cell.amplitude_m[np.argmax(row)] if row.any() else np.inf for row in cell.locked]
    u = cell.place
    assert first[np.argmin(np.abs(u - 0.06))] < first[np.argmin(np.abs(u - 0.6))]


def test_reduced_follows_the_closed_loop_while_the_polygon_grows(model, params):
    """288 km/h, 920 mm (f1/f2 = 20.95): order 20 grows unlocked, then locks the line (docs/wear.md
    §11-§12); to 50,000 km the reduced model stays within 15 % of the closed loop."""
    kw = dict(diameter_m=0.92, distance_km=50_000.0, wheel_ids=[0])
    closed = evolve(params, NODE_KMH, **kw)
    red = evolve(WheelSimulation(params, model), NODE_KMH, **kw)
    a_closed, a_red = closed.order_amplitude_m[:, 0, 20], red.order_amplitude_m[:, 0, 20]
    assert np.all(np.abs(a_red / a_closed - 1.0) < 0.15), a_red / a_closed
    # the mean wear per revolution is the cycle's: the diameters agree to 3 %
    worn_closed, worn_red = 0.92 - closed.diameter_m[-1, 0], 0.92 - red.diameter_m[-1, 0]
    assert abs(worn_red / worn_closed - 1.0) < 0.03, worn_red / worn_closed


def test_reduced_results_do_not_depend_on_the_substeps_or_the_angle_origin(model, params):
    kw = dict(diameter_m=0.92, distance_km=100_000.0, wheel_ids=[0])
    base = evolve(WheelSimulation(params, model), NODE_KMH, **kw)
    fine = Reduced(model.grid, substeps=2 * model.substeps)      # the same cells (cache): only the march differs
    halved = evolve(WheelSimulation(params, fine), NODE_KMH, **kw)
    turned = evolve(WheelSimulation(params, model), NODE_KMH, origin_rad=1.3, **kw)
    a = base.order_amplitude_m[-1, 0, 20]
    assert abs(halved.order_amplitude_m[-1, 0, 20] / a - 1.0) < 0.01
    assert np.allclose(turned.order_amplitude_m, base.order_amplitude_m, rtol=1e-9, atol=1e-15)


def test_a_stable_wheels_growing_order_stops_at_creep_reversal(cache, params):
    """Past the Hopf point's damping (ξ = 0.11 > ξc at 300 km/h) the forced resonance grows an
    order until its lateral vibration reverses the creep speed (docs/wear.md §10)."""
    m = Reduced()
    hist = evolve(WheelSimulation(params, m), 300.0, diameter_m=0.875, damping_ratio=0.111, distance_km=300_000.0,
                  step_km=50_000.0, wheel_ids=[0])
    assert not hist.self_excited.any()
    order, amp = hist.dominant((10, 40))
    cap = loop_gain.creep_reversal_amplitude_m(params, order[0], 300 / 3.6, hist.diameter_m[-1, 0],
                                               params.wheel_load_n_default, 0.111)
    assert amp[0] > 0.5 * cap and amp[0] < 1.05 * cap, (amp[0], cap)
