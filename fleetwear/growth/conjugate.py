"""The R-linear part of the march: an order's wear that follows the conjugate of its partner.

A locked wheel's wear is ``W = G r + H conj(r_p) + S``: :func:`two_probe_gains` and
:func:`grouped_gains` separate G and H from two probes a quarter period apart (:data:`PROBE_GROUPS`),
:func:`line_spin` turns H with the line, :func:`update_pairs` marches each pair exactly. The
equations: ``docs/wear.md`` §4, "The R-linear march, in equations"; why: "The pairs, resolved".
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def pair_orders(line_hz, locked, rotation_hz) -> np.ndarray:
    """N (n,) [-] of each wheel whose line is locked to an order (``N f2``); 0 elsewhere."""
    with np.errstate(invalid="ignore"):
        n = np.where(np.asarray(locked, dtype=bool) & np.isfinite(line_hz),
                     np.rint(np.asarray(line_hz) / np.asarray(rotation_hz)), 0.0)
    return n.astype(np.int64)


def partner_index(pair_order, orders: int) -> np.ndarray:
    """Column (0-based, over orders 1..``orders``) of each order's partner, −1 for none: N − a for
    a < N, and N itself for the locked order (the lock turns its phase and its amplitude apart)."""
    a = np.arange(1, orders + 1)
    n = np.asarray(pair_order)[:, None]
    p = np.where(a[None, :] == n, n, n - a[None, :])
    return np.where((p >= 1) & (p <= orders) & (n > 0), p - 1, -1)


def conj_partner(r, partner) -> np.ndarray:
    """``conj(r_p)`` per order (0 where the order has no partner), r (n, M) complex."""
    got = np.take_along_axis(r, np.maximum(partner, 0), axis=1)
    return np.where(partner >= 0, np.conj(got), 0.0)


def two_probe_gains(w, w_probe, w_quarter, probe, partner):
    """``(G, H)`` [1/rev] per order from the wear W, W' of r + δ and W'' of r + iδ (n, M): the
    parts of the response linear in δ and in its conjugate. H is 0 where no partner is set."""
    d1, d2 = w_probe - w, w_quarter - w
    g = np.divide(d1 - 1j * d2, 2.0 * probe)
    cp = conj_partner(probe, partner)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(partner >= 0, np.divide(0.5 * (d1 + 1j * d2), np.where(partner >= 0, cp, 1.0)), 0.0)
    return g, h


#: the orders probed together on a locked wheel, by their place against N: below (the pairs
#: a, N − a), N itself, above (the sidebands a + N of the orders below)
PROBE_GROUPS = ("below", "line", "above")


def probe_groups(probe, pair_order) -> list[np.ndarray]:
    """The probe (n, M) split by :data:`PROBE_GROUPS`: a perturbation of the locked order turns
    the limit cycle and with it every pair's wear, and order a + N is a sideband of order a,
    so each group is probed with the others held (two windows each, δ and iδ)."""
    a = np.arange(1, probe.shape[1] + 1)[None, :]
    n = np.asarray(pair_order)[:, None]
    return [np.where(mask, probe, 0.0) for mask in (a < n, a == n, a > n)]


def grouped_gains(w, w_groups, probe, pair_order, partner):
    """``(G, H)`` per order from the wear of each group's two probes ``w_groups`` (δ, iδ per
    group of :func:`probe_groups`)."""
    g, h = np.zeros_like(w), np.zeros_like(w)
    for j, part in enumerate(probe_groups(probe, pair_order)):
        on = part != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            gj, hj = two_probe_gains(w, w_groups[2 * j], w_groups[2 * j + 1], np.where(on, part, 1.0), partner)
        g, h = np.where(on, gj, g), np.where(on, hj, h)
    return g, h


def wear_rate(r, g, h, s, partner) -> np.ndarray:
    """``W = G r + H conj(r_p) + S`` [m/rev]."""
    return np.multiply(g, r) + np.multiply(h, conj_partner(r, partner)) + s


def _pairs(partner):
    """(wheel, a, b) of every pair a <= b (0-based columns), b = partner of a."""
    wheel, a = np.nonzero((partner >= 0) & (partner >= np.arange(partner.shape[1])[None, :]))
    return wheel, a, partner[wheel, a]


def line_spin(r, w, pair_order) -> np.ndarray:
    """Rate [rad/rev] at which each order's H turns: the locked line follows the phase of r_N,
    which turns at ``Ω = Im(W_N / r_N)`` per revolution (``dr/dn = −W``), so that H_a ∝ r_N turns
    by −Ω n and the lock's own H_N ∝ r_N² / |r_N| by −2Ω n; 0 for an order without a partner."""
    n = np.asarray(pair_order)
    col = np.clip(n - 1, 0, r.shape[1] - 1)[:, None]
    rn, wn = np.take_along_axis(r, col, axis=1)[:, 0], np.take_along_axis(w, col, axis=1)[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = np.where((n > 0) & (np.abs(rn) > 0), np.divide(wn, np.where(np.abs(rn) > 0, rn, 1.0)).imag, 0.0)
    on_line = np.arange(1, r.shape[1] + 1)[None, :] == n[:, None]
    return np.where(partner_index(n, r.shape[1]) >= 0, omega[:, None] * np.where(on_line, 2.0, 1.0), 0.0)


def _pair_matrix(g, h, spin, wheel, a, b):
    """A of each pair in the frame that turns with its H (``r = u e^(−i spin n / 2)``)."""
    half = 0.5j * spin[wheel, a]
    m = np.empty((wheel.size, 2, 2), dtype=complex)
    m[:, 0, 0], m[:, 0, 1] = g[wheel, a] - half, h[wheel, a]
    m[:, 1, 0], m[:, 1, 1] = np.conj(h[wheel, b]), np.conj(g[wheel, b] - half)
    return m


def growth_rates(g, h, partner, spin=None) -> np.ndarray:
    """Growth rate per order [1/rev]: −Re G, or for a pair the larger of −Re λ over the
    eigenvalues λ of its A (both orders of the pair grow together)."""
    grow = -g.real.copy()
    spin = np.zeros(g.shape) if spin is None else spin
    wheel, a, b = _pairs(partner)
    if wheel.size:
        m = _pair_matrix(g, h, spin, wheel, a, b)
        half = 0.5 * (m[:, 0, 0] + m[:, 1, 1])
        det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
        root = np.sqrt(np.multiply(half, half) - det)
        rate = np.maximum(-(half + root).real, -(half - root).real)
        grow[wheel, a] = rate
        grow[wheel, b] = rate
    return grow


def update_pairs(r_new, r, g, h, s, n, partner, spin=None) -> np.ndarray:
    """Overwrite the paired orders of ``r_new`` with the exact march of their pair over n (n_wheels,)
    revolutions, H turning at ``spin`` [rad/rev] (:func:`line_spin`) and S held; the unpaired
    orders keep what the scalar update gave. Returns H at the end of the march."""
    spin = np.zeros(g.shape) if spin is None else spin
    nn = np.asarray(n, dtype=float)
    h_end = np.multiply(h, np.exp(-1j * spin * nn[:, None]))
    wheel, a, b = _pairs(partner)
    if wheel.size == 0:
        return h_end
    om = spin[wheel, a]
    # y = [u_a, conj u_b, σ_a, conj σ_b]: the pair in the turning frame and its rest S, which turns
    # against it there
    aug = np.zeros((wheel.size, 4, 4), dtype=complex)
    aug[:, :2, :2] = -_pair_matrix(g, h, spin, wheel, a, b)
    aug[:, 0, 2] = aug[:, 1, 3] = -1.0
    aug[:, 2, 2], aug[:, 3, 3] = 0.5j * om, -0.5j * om
    e = expm(aug * nn[wheel, None, None])
    y0 = np.stack([r[wheel, a], np.conj(r[wheel, b]), s[wheel, a], np.conj(s[wheel, b])], axis=1)
    y = np.einsum("kij,kj->ki", e, y0)
    turn = np.exp(-0.5j * om * nn[wheel])
    ra, rb = np.multiply(y[:, 0], turn), np.multiply(np.conj(y[:, 1]), turn)
    self_pair = a == b
    r_new[wheel, a] = np.where(self_pair, 0.5 * (ra + rb), ra)
    r_new[wheel[~self_pair], b[~self_pair]] = rb[~self_pair]
    return h_end
