"""Fleet sampling: keyed per-wheel / per-trainset streams, deterministic, shard-independent,
truncation and shares respected."""
from pathlib import Path

import numpy as np
import pytest

from fleetwear.errors import UserInputError
from fleetwear.fleet import (draw_residual_profile, draw_step_speeds, load_config,
                             make_rng, parse_config, parse_distribution, sample_distribution, sample_fleet)
from fleetwear.fleet.run.sampling import (apportion, distribution_ppf, draw_maintenance_residuals,
                                      speed_range_kmh)
from fleetwear.streams import uniforms
from fleetwear.physics.polygon import order_spectrum

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "crh3-fleet.toml")


@pytest.fixture(scope="module")
def mixed():
    """Two routes, one of them with two cruise speeds; 64 trainsets."""
    return parse_config("""
[fleet]
trainsets = 64
car_load_n = [80e3, 75e3, 75e3, 75e3, 75e3, 75e3, 75e3, 90e3]
[operation]
route_shares = {a = 0.75, b = 0.25}
[operation.routes.a]
speeds_kmh = [300.0, 250.0]
shares = [0.8, 0.2]
speed_sd_kmh = 0.0
[operation.routes.b]
speeds_kmh = [200.0]
speed_sd_kmh = 2.0
[maintenance]
interval_km = 2e5
""")


def draw_all(config, seed):
    config = config.with_overrides(seed=seed)
    s = sample_fleet(config)
    return s, draw_step_speeds(config, s, 0), draw_maintenance_residuals(config, [0, 5, 9, 700], 0, 128)


def test_same_seed_same_arrays(cfg):
    a, va, ra = draw_all(cfg, 3)
    b, vb, rb = draw_all(cfg, 3)
    for name in ("wheel_id", "trainset", "car", "position", "diameter_mm", "load_n", "damping_ratio",
                 "route", "daily_km", "trainset_route", "trainset_daily_km"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_array_equal(ra, rb)
    assert make_rng(cfg).random() == np.random.default_rng(cfg.run.seed).random()


def test_different_seed_different_arrays(cfg):
    a, va, ra = draw_all(cfg, 3)
    b, vb, rb = draw_all(cfg, 4)
    for x, y in [(a.diameter_mm, b.diameter_mm), (a.load_n, b.load_n),
                 (a.damping_ratio, b.damping_ratio), (a.daily_km, b.daily_km), (va, vb), (ra, rb)]:
        assert not np.array_equal(x, y)


def test_fleet_layout_and_dtypes(cfg):
    s = sample_fleet(cfg)
    n = cfg.fleet.wheels
    assert s.n_wheels == n and s.n_trainsets == cfg.fleet.trainsets
    assert s.wheel_id.dtype == np.int32 and s.route.dtype == np.int32
    np.testing.assert_array_equal(s.wheel_id, np.arange(n))
    assert s.car.max() == cfg.fleet.cars_per_trainset - 1
    assert s.position.max() == cfg.fleet.wheels_per_car - 1
    # route and daily mileage are per trainset
    for ts in range(s.n_trainsets):
        sel = s.trainset == ts
        assert np.unique(s.route[sel]).size == 1 and np.unique(s.daily_km[sel]).size == 1
    # truncation and ranges of the config respected
    fl = cfg.fleet
    assert fl.scrap_diameter_mm <= s.diameter_mm.min() and s.diameter_mm.max() <= fl.new_diameter_mm
    assert fl.load_n.low <= s.load_n.min() and s.load_n.max() <= fl.load_n.high
    assert fl.damping_ratio.low <= s.damping_ratio.min() <= s.damping_ratio.max() <= fl.damping_ratio.high


def test_partial_last_trainset(cfg):
    s = sample_fleet(cfg.with_overrides(wheels=100))
    assert s.n_wheels == 100 and s.n_trainsets == 2
    assert (s.trainset == 1).sum() == 36


@pytest.mark.parametrize("spec", [
    {"dist": "normal", "mean": 0.0, "sd": 1.0, "low": -0.5, "high": 2.0},
    {"dist": "normal", "mean": 0.0, "sd": 1.0, "low": 3.0},  # far in the tail
    {"dist": "lognormal", "median": 1.0, "sigma": 0.5, "low": 0.8, "high": 1.5},
    {"dist": "uniform", "low": 2.0, "high": 3.0},
])
def test_truncation_respected(spec):
    d = parse_distribution(spec)
    x = sample_distribution(spec, 20000, np.random.default_rng(5))
    lo, hi = d.support()
    assert x.dtype == np.float64 and x.shape == (20000,)
    assert lo <= x.min() and x.max() <= hi
    assert x.mean() == pytest.approx(d.expected_value(), abs=4 * x.std() / np.sqrt(x.size))


def test_distribution_moments():
    rng = np.random.default_rng(11)
    x = sample_distribution({"dist": "normal", "mean": 5.0, "sd": 2.0}, 50000, rng)
    assert x.mean() == pytest.approx(5.0, abs=0.05) and x.std() == pytest.approx(2.0, rel=0.02)
    y = sample_distribution({"dist": "lognormal", "median": 2.0, "sigma": 0.3}, 50000, rng)
    assert np.median(y) == pytest.approx(2.0, rel=0.01)
    assert np.log(y).std() == pytest.approx(0.3, rel=0.02)
    z = sample_distribution({"dist": "choice", "values": [1.0, 2.0, 5.0], "shares": [0.5, 0.3, 0.2]},
                            50000, rng)
    assert set(np.unique(z)) == {1.0, 2.0, 5.0}
    for v, p in [(1.0, 0.5), (2.0, 0.3), (5.0, 0.2)]:
        assert (z == v).mean() == pytest.approx(p, abs=0.01)
    np.testing.assert_array_equal(sample_distribution(7, 3, rng), [7.0, 7.0, 7.0])
    with pytest.raises(UserInputError):
        sample_distribution({"dist": "normal", "mean": 1.0}, 3, rng)


def test_route_shares_and_speed_shares(mixed):
    s = sample_fleet(mixed)
    counts = np.bincount(s.trainset_route, minlength=2)
    np.testing.assert_array_equal(counts, [48, 16])  # 0.75 / 0.25 of 64, exactly
    speeds = np.stack([draw_step_speeds(mixed, s, step) for step in range(200)])
    on_a = s.route == 0
    va = speeds[:, on_a]
    assert set(np.unique(va)) == {250.0, 300.0}  # speed_sd_kmh = 0
    assert (va == 300.0).mean() == pytest.approx(0.8, abs=0.02)
    vb = speeds[:, ~on_a]
    assert vb.mean() == pytest.approx(200.0, abs=0.2) and vb.std() == pytest.approx(2.0, rel=0.1)
    # a whole trainset runs at one speed
    for ts in range(s.n_trainsets):
        assert np.unique(speeds[0, s.trainset == ts]).size == 1


def test_car_loads(mixed):
    s = sample_fleet(mixed)
    means = [s.load_n[s.car == c].mean() for c in range(8)]
    assert means[0] == pytest.approx(80e3, rel=0.01)
    assert means[7] == pytest.approx(90e3, rel=0.01)
    assert means[3] == pytest.approx(75e3, rel=0.01)


def test_speeds_clipped():
    c = parse_config("[fleet]\nwheels = 640\n[operation.routes.slow]\nspeeds_kmh = [2.0]\n"
                     "speed_sd_kmh = 5.0\n[maintenance]\ninterval_km = 1e5\n")
    v = draw_step_speeds(c, sample_fleet(c), 0)
    assert v.min() == 1.0 and v.shape == (640,)
    assert speed_range_kmh(c) == (1.0, 17.0)                      # 2 km/h +- 3 sd of 5 km/h


def test_a_speed_is_held_over_its_distance_whatever_the_step():
    base = "[fleet]\nwheels = 64\n[maintenance]\ninterval_km = 1e5\n"
    ten = parse_config(base + "[run]\nstep_km = 10000\n")
    five = parse_config(base + "[run]\nstep_km = 5000\n")
    s = sample_fleet(ten)
    v10 = np.array([draw_step_speeds(ten, s, k) for k in range(4)])
    v5 = np.array([draw_step_speeds(five, s, k) for k in range(8)])
    np.testing.assert_array_equal(v5[0::2], v10)                  # the same draw for 10,000 km
    np.testing.assert_array_equal(v5[1::2], v10)
    assert np.unique(v10[:, 0]).size == 4                         # a new draw per 10,000 km
    held = parse_config(base + "[operation]\nspeed_hold_km = 20000\n")
    v20 = np.array([draw_step_speeds(held, s, k) for k in range(4)])
    np.testing.assert_array_equal(v20[1], v20[0])
    with pytest.raises(UserInputError, match="operation.speed_hold_km"):
        parse_config(base + "[operation]\nspeed_hold_km = -1\n")


def test_apportion():
    np.testing.assert_array_equal(apportion([0.7, 0.3], 16), [11, 5])
    np.testing.assert_array_equal(apportion([1 / 3] * 3, 10), [4, 3, 3])
    assert apportion([0.5, 0.5], 0).sum() == 0


def test_residual_profile():
    rng = np.random.default_rng(0)
    r = draw_residual_profile(np.array([1.0, 2.5, 0.0]), 256, rng, max_order=40)
    assert r.shape == (3, 256)
    np.testing.assert_allclose(np.sqrt((r ** 2).mean(axis=1)), [1e-6, 2.5e-6, 0.0], rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(r.mean(axis=1), 0.0, atol=1e-20)
    amp = order_spectrum(r)
    assert np.all(amp[:, 41:] < 1e-18)  # orders 1..40 only
    np.testing.assert_allclose(amp[0, 1:41], 1e-6 * np.sqrt(2 / 40), rtol=1e-9)
    # by default every order the wear model marches carries the residual (1..127)
    full = order_spectrum(draw_residual_profile(1.0, 512, rng))
    np.testing.assert_allclose(full[1:128], 1e-6 * np.sqrt(2 / 127), rtol=1e-9)
    assert np.all(full[128:] < 1e-18)
    one = draw_residual_profile(1.0, 64, rng)  # K = 64 resolves orders up to 31
    assert one.shape == (64,) and np.sqrt((one ** 2).mean()) == pytest.approx(1e-6)
    with pytest.raises(UserInputError):
        draw_residual_profile(-1.0, 64, rng)
    with pytest.raises(UserInputError):
        draw_residual_profile(1.0, 2, rng)


def test_draws_depend_only_on_seed_and_ids(cfg):
    """A shard of wheels (any ids, any order) gets exactly the values of the whole fleet."""
    big = cfg.with_overrides(wheels=1000)
    whole = sample_fleet(big)
    ids = np.array([999, 3, 64, 65, 500])
    part = sample_fleet(big, ids)
    for name in ("diameter_mm", "load_n", "damping_ratio", "route", "daily_km", "trainset", "car"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[ids], err_msg=name)
    np.testing.assert_array_equal(draw_step_speeds(big, part, 7), draw_step_speeds(big, whole, 7)[ids])
    np.testing.assert_array_equal(draw_maintenance_residuals(big, ids, 4, 64),
                                  draw_maintenance_residuals(big, np.arange(1000), 4, 64)[ids])
    # a different step or wheel draws differently
    assert not np.array_equal(draw_step_speeds(big, whole, 7), draw_step_speeds(big, whole, 8))
    with pytest.raises(TypeError, match="keyed"):
        sample_fleet(big, make_rng(1))


def test_the_extreme_hashes_map_inside_the_open_unit_interval():
    """The largest hash's (2^53 - 1 + 0.5) 2^-53 rounds to 1.0 in float64 (an infinite inverse-CDF
    draw); it maps to the largest double below 1, the smallest hash above 0, all others unchanged."""
    from fleetwear.streams import unit_interval
    h = np.array([0, 2**64 - 1, 2**64 - 2**11, 12345 << 11], dtype=np.uint64)
    u = unit_interval(h)
    assert u[0] > 0 and u[1] < 1 and u[2] < 1 and u[1] == np.nextafter(1.0, 0.0)
    assert u[3] == (12345 + 0.5) * 2.0 ** -53


def test_keyed_uniforms():
    u = uniforms(1, "load", np.arange(200_000))
    assert u.dtype == np.float64 and 0.0 < u.min() and u.max() < 1.0
    assert u.mean() == pytest.approx(0.5, abs=0.003) and u.var() == pytest.approx(1 / 12, rel=0.01)
    assert np.corrcoef(u[:-1], u[1:])[0, 1] == pytest.approx(0.0, abs=0.01)   # neighbours
    np.testing.assert_array_equal(uniforms(1, "load", [5, 6]), u[5:7])
    assert not np.array_equal(uniforms(2, "load", [5, 6]), u[5:7])          # seed
    assert not np.array_equal(uniforms(1, "damping", [5, 6]), u[5:7])       # stream
    grid = uniforms(1, "residual_phase", np.arange(3)[:, None], 2, np.arange(4)[None, :])
    assert grid.shape == (3, 4) and np.unique(grid).size == 12
    np.testing.assert_array_equal(distribution_ppf({"dist": "choice", "values": [1.0, 2.0],
                                                    "shares": [0.25, 0.75]}, [0.1, 0.3, 0.9]),
                                  [1.0, 2.0, 2.0])
