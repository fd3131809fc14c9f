"""The R-linear march of the pairs (fleetwear.growth.conjugate) against a tight ODE solution,
and the two-probe split of a response into its C-linear and conjugate parts."""
import numpy as np
from scipy.integrate import solve_ivp

from fleetwear.growth import conjugate
from fleetwear.growth.march import closed_loop_update

ORDERS = 12


def _random(shape, rng, scale=1.0):
    return scale * (rng.normal(size=shape) + 1j * rng.normal(size=shape))


def test_partners_pair_a_with_n_minus_a_and_the_lock_with_itself():
    p = conjugate.partner_index(np.array([8, 0, 30]), ORDERS)
    assert p[0].tolist() == [6, 5, 4, 3, 2, 1, 0, 7] + [-1] * 4     # order 4 = N/2 and order 8 = N: themselves
    assert (p[1] == -1).all() and (p[2] == -1).all()                # no lock; N beyond the marched orders


def test_pair_march_is_the_exact_solution_with_h_turning_with_the_line():
    rng = np.random.default_rng(1)
    n = 3
    r = _random((n, ORDERS), rng)
    g, h, s = (_random((n, ORDERS), rng, 1e-3) for _ in range(3))
    pair = np.array([8, 7, 0])
    partner = conjugate.partner_index(pair, ORDERS)
    h = np.where(partner >= 0, h, 0.0)
    spin = conjugate.line_spin(r, conjugate.wear_rate(r, g, h, s, partner), pair)
    revs = np.array([300.0, 500.0, 100.0])

    def rate(t, y, i):
        rr = (y[:ORDERS] + 1j * y[ORDERS:])[None]
        w = conjugate.wear_rate(rr, g[i:i + 1], h[i:i + 1] * np.exp(-1j * spin[i:i + 1] * t), s[i:i + 1],
                                partner[i:i + 1])[0]
        return np.concatenate([-w.real, -w.imag])

    ref = []
    for i in range(n):
        sol = solve_ivp(rate, (0, revs[i]), np.concatenate([r[i].real, r[i].imag]), args=(i,),
                        method="DOP853", rtol=1e-11, atol=1e-13)
        ref.append(sol.y[:ORDERS, -1] + 1j * sol.y[ORDERS:, -1])
    new = closed_loop_update(r, g, s, revs)
    conjugate.update_pairs(new, r, g, h, s, revs, partner, spin)
    assert np.abs(new - np.array(ref)).max() < 1e-9 * np.abs(ref).max()
    assert np.any(spin != 0) and np.all(spin[2] == 0)


def test_two_probes_separate_the_conjugate_response():
    rng = np.random.default_rng(2)
    r, g, h = _random((2, ORDERS), rng), _random((2, ORDERS), rng, 1e-3), _random((2, ORDERS), rng, 1e-3)
    partner = conjugate.partner_index(np.array([9, 6]), ORDERS)
    h = np.where(partner >= 0, h, 0.0)
    probe = _random((2, ORDERS), rng, 1e-2)
    wear = lambda x: conjugate.wear_rate(x, g, h, 0.0, partner)              # noqa: E731
    g_est, h_est = conjugate.two_probe_gains(wear(r), wear(r + probe), wear(r + 1j * probe), probe, partner)
    assert np.allclose(g_est, g, rtol=1e-9, atol=1e-15) and np.allclose(h_est, h, rtol=1e-9, atol=1e-15)
    # one probe alone reads the conjugate part into G, by the probe's phase
    single = (wear(r + probe) - wear(r)) / probe
    assert np.abs(single - g)[partner >= 0].min() > 1e-6


def test_a_pair_grows_at_its_eigenvalue():
    g = np.full((1, ORDERS), 1e-4 + 2e-4j)
    h = np.zeros((1, ORDERS), dtype=complex)
    partner = conjugate.partner_index(np.array([8]), ORDERS)
    h[0, 3] = 5e-4                                       # order 4, its own partner: |H| > |Im G|
    grow = conjugate.growth_rates(g, h, partner)
    assert np.isclose(grow[0, 3], -1e-4 + np.sqrt(5e-4 ** 2 - 2e-4 ** 2))
    assert np.isclose(grow[0, 0], -1e-4)


def test_the_load_coefficients_of_a_wheel_do_not_depend_on_its_batch():
    """80 wheels x 257 complex orders is above numpy's 256 KiB elision threshold: an operator on
    a temporary that large runs in place and rounds apart (docs/wear.md §4), so the window's
    products are explicit ufunc calls and each wheel's row is the same as on its own."""
    from fleetwear.growth.window import load_profile_coefficients, rotate
    from fleetwear.engine.batch import WheelBatch
    from fleetwear.presets import DEFAULT_PRESET, load_preset
    p = load_preset(DEFAULT_PRESET)
    rng = np.random.default_rng(3)
    n = 80
    batch = WheelBatch.from_values(p, speed_kmh=rng.uniform(200, 320, n), load_n=rng.uniform(7e4, 9e4, n),
                                   damping_ratio=np.full(n, 0.0765), diameter_m=rng.uniform(0.83, 0.92, n))
    dev = 1e-6 * rng.normal(size=(n, 512))
    whole = load_profile_coefficients(p, batch, dev)
    angle = rng.uniform(0.0, 6.0, n)
    turned = rotate(whole, angle)
    for i in (0, 37, 79):
        one = load_profile_coefficients(p, batch.subset([i]), dev[i:i + 1])
        assert np.array_equal(one[0], whole[i])
        assert np.array_equal(rotate(one, angle[i:i + 1])[0], turned[i])
