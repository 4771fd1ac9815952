"""The collocation on the delayed directions only (low-rank delays) and the degree choice.

Truths: the full generator matrix of Breda, Maset & Vermiglio (the reduced one must reproduce its
eigenvalues, and leave out exactly the eigenvalues of (2/tau) D_N[1:, 1:] of the unread
directions), mpmath Newton at 40 digits on det Delta for the characteristic roots, and Lambert W.
"""
import mpmath as mp
import numpy as np
import pytest

import delaystab as ds
from delaystab import collocation
from delaystab._linalg import balance

mp.mp.dps = 40


def _servo_like(rng, n=5, r=1, m=1):
    """A stable-ish n-state plant closed through r delayed directions (m delays)."""
    A0 = rng.standard_normal((n, n)) - 2 * np.eye(n)
    delays = []
    for j in range(m):
        B = rng.standard_normal((n, r))
        C = rng.standard_normal((r, n))
        delays.append((0.3 + 0.4 * j, 0.8 * B @ C))
    return ds.LinearDDE(A0, delays)


def _match(a, b):
    """Largest relative distance from each value of a to the nearest of b."""
    return max(float(np.min(np.abs(b - z)) / (1 + abs(z))) for z in a)


@pytest.mark.parametrize("n,r,m", [(5, 1, 1), (5, 2, 1), (6, 1, 2), (8, 3, 2)])
def test_reduced_matrix_has_the_full_eigenvalues_less_the_unread_directions(n, r, m):
    rng = np.random.default_rng(10 * n + r + m)
    dde = _servo_like(rng, n, r, m)
    C = collocation.delay_row_space(dde)
    assert C.shape == (min(n, r * m), n)
    np.testing.assert_allclose(C @ C.T, np.eye(C.shape[0]), atol=1e-14)
    for _, A in dde.delays:                      # Aj = (Aj C^T) C: C spans every row space
        np.testing.assert_allclose(A @ C.T @ C, A, atol=1e-13 * np.abs(A).max())
    N = 12
    full = collocation.eigenvalues(dde, N)
    red = collocation.eigenvalues(dde, N, reduced=True)
    k = C.shape[0]
    assert red.size == n + k * N and full.size == n * (N + 1)
    # the left-out ones: eigenvalues of (2/tau) D[1:, 1:], each (n - k) more times in the full
    tau = dde.tau_max
    spur = np.linalg.eigvals((2.0 / tau) * collocation.differentiation_matrix(N)[1:, 1:])
    both = np.concatenate([red] + [spur] * (n - k))
    # every full eigenvalue is one of the reduced or a spurious one, and vice versa (these
    # eigenvalues are ill-conditioned far left: a relative 1e-6 still separates them)
    assert _match(full, both) < 1e-6 and _match(both, full) < 1e-6
    # and the rightmost (converged) ones agree to rounding
    top = red[np.argsort(-red.real)][:6]
    assert _match(top, full) < 1e-10


def _mp_det(dde, s):
    """det Delta(s) in mpmath by Gaussian elimination with partial pivoting (mpmath's own LU
    stops on an exactly zero column)."""
    n = int(dde.n)
    M = [[(s if i == k else 0) - mp.mpf(float(dde.A0[i, k]))
          - sum(mp.mpf(float(A[i, k])) * mp.exp(-mp.mpf(tj) * s) for tj, A in dde.delays)
          for k in range(n)] for i in range(n)]
    det = mp.mpf(1)
    for c in range(n):
        p = max(range(c, n), key=lambda i: abs(M[i][c]))
        if M[p][c] == 0:
            return mp.mpf(0)
        if p != c:
            M[c], M[p] = M[p], M[c]
            det = -det
        det *= M[c][c]
        for i in range(c + 1, n):
            f = M[i][c] / M[c][c]
            M[i] = [a - f * b for a, b in zip(M[i], M[c])]
    return det


def test_reduced_collocation_converges_to_the_roots_of_the_servo_models():
    # the paper's EHS with its control delay: one delayed direction, 5 states
    dde = ds.systems.as_dde(ds.models.get("ehs-control-delay"))
    assert collocation.delay_row_space(dde).shape[0] == 1
    bal, _ = balance(dde)
    ev = collocation.eigenvalues(bal, 24, reduced=True)
    ev = ev[np.isfinite(ev)]
    sp = ds.spectrum(dde, n_roots=6)
    for lam in sp.roots:
        # truth: mpmath Newton from the listed root, independent of the collocation
        t = complex(mp.findroot(lambda s: _mp_det(dde, s), mp.mpc(complex(lam)), tol=mp.mpf(10) ** -30))
        assert abs(t - lam) <= 1e-12 * abs(t)
        # the reduced collocation eigenvalue nearest to it is a good start (basin of Newton)
        assert np.min(np.abs(ev - t)) <= 1e-3 * abs(t)


def test_scalar_listing_short_at_the_first_degree_is_not_certified_twice():
    # x' = -x - 2 x(t - 1) with 12 roots: N = 20 resolves 6 pairs only (one chain), so the first
    # degree of a scalar equation is 2 (K + 2); a degree still too small is skipped before any
    # proof.  Truth: Lambert W branches at 40 digits.
    scalar = ds.LinearDDE([[-1.0]], [(1.0, [[-2.0]])])
    sp = ds.spectrum(scalar, n_roots=12)
    assert sp.certified
    assert sum(1 for h in sp.history if not h.get("skipped")) == 1
    assert sp.history[0]["N"] >= 28
    # with a two-state copy (the old guess, N = 20) the short listing is skipped
    two = ds.LinearDDE(np.diag([-1.0, -1.0]), [(1.0, np.diag([-2.0, -2.0]))])
    sp2 = ds.spectrum(two, n_roots=12)
    assert sp2.certified and sp2.history[0].get("skipped")
    assert sum(1 for h in sp2.history if not h.get("skipped")) == 1
    z = mp.mpf(-2) * mp.exp(1)
    truth = sorted((complex(-1 + mp.lambertw(z, k)) for k in range(-7, 7)),
                   key=lambda c: (-c.real, -c.imag))[:12]
    for t in truth:
        assert np.min(np.abs(sp.roots - t)) <= 1e-13 * abs(t)


def test_finite_spectrum_with_delays_stops_skipping():
    # det Delta = (s + 1)(s + 2): the delay only couples a nilpotent direction, two roots in all
    s = ds.LinearDDE([[-1.0, 0.0], [0.0, -2.0]], [(1.0, [[0.0, 1.0], [0.0, 0.0]])])
    for kw in ({}, {"n_roots": 12}):
        sp = ds.spectrum(s, **kw)
        assert sp.certified and sp.stable
        np.testing.assert_allclose(np.sort(sp.roots.real), [-2.0, -1.0], atol=1e-14)
        assert len(sp.history) <= 3


def test_delay_row_space_edge_cases():
    assert collocation.delay_row_space(ds.LinearDDE([[1.0]])).shape == (0, 1)
    zero = ds.LinearDDE([[-1.0, 0], [0, -2.0]], [(1.0, np.zeros((2, 2)))])
    assert collocation.delay_row_space(zero).shape[0] in (0, 2)
    full = ds.LinearDDE(np.zeros((2, 2)), [(1.0, np.eye(2))])
    np.testing.assert_array_equal(collocation.delay_row_space(full), np.eye(2))
    # a zero delay matrix leaves A0's eigenvalues
    ev = collocation.eigenvalues(zero, 8, reduced=True)
    assert np.min(np.abs(ev + 1)) < 1e-12 and np.min(np.abs(ev + 2)) < 1e-12
