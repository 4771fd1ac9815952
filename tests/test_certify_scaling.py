"""count_roots is polynomial in the number of states (issue 11): random n-state systems with one
delay (A0 = randn(n, n) - 3 I, A1 = 0.5 randn(n, n), tau = 1) counted right against a dense
collocation truth, at an abscissa in a wide gap of the true spectrum (far from every root).

The truth: eigenvalues of the collocation matrix at two degrees (N and 1.5 N), Newton-polished on
the characteristic matrix; only abscissas where both degrees agree are used.  n = 8, 16, 30 always;
n = 60 with DELAYSTAB_SLOW=1 (the dense truth is a ~2000-wide eigenproblem); a dense 60-state
system with a Lambert W truth (simultaneously diagonalisable A0, A1) always.  The times are
measured in benchmarks/spectrum.py (n = 30 within 20x of n = 8), not asserted here.
"""
import os

import numpy as np
import pytest

import delaystab as ds
from delaystab import collocation
from delaystab.spectrum import polish

SIZES = [8, 16, 30] + ([60] if os.environ.get("DELAYSTAB_SLOW") else [])


def random_system(n, seed=1):
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) - 3 * np.eye(n)
    A1 = 0.5 * rng.standard_normal((n, n))
    return ds.LinearDDE(A0, [(1.0, A1)])


def collocation_roots(sys, N):
    ev = collocation.eigenvalues(sys, N)
    ev = ev[np.isfinite(ev) & (np.abs(ev) < 0.8 * N)]          # the resolved part
    lam, _, conv = polish(sys, ev)
    return lam[conv]


@pytest.mark.parametrize("n", SIZES)
def test_count_roots_against_dense_collocation(n, blas_single):
    sys = random_system(n)
    R, _ = ds.root_bound(sys, -1.0)
    N = min(int(R) + 10, collocation.max_degree(n) * 2 // 3)
    a, b = collocation_roots(sys, N), collocation_roots(sys, int(1.3 * N))
    # abscissas in the widest gaps of the real parts within [-1, 1]
    re = np.sort(np.unique(np.round(a.real, 9)))
    re = re[(re > -1.0) & (re < 1.0)]
    gaps = np.diff(re)
    picks = [0.5 * (re[i] + re[i + 1]) for i in np.argsort(-gaps)[:2]] if gaps.size else [0.0]
    for g in picks:
        truth_a = int(np.count_nonzero(a.real > g))
        truth_b = int(np.count_nonzero(b.real > g))
        assert truth_a == truth_b                       # the dense truth is converged here
        c = ds.count_roots(sys, g)
        assert c.certified and c.on_boundary == 0
        assert int(c) == truth_a, (n, g, int(c), truth_a)
        assert c.method in ("float", "float+ball")


def lambert_count(a, b, tau, g):
    """Roots of s = a + b e^{-s tau} with Re s > g (Lambert W; real parts decrease with the
    branch distance from the principal pair), in mpmath at 30 digits."""
    import mpmath as mp
    with mp.workdps(30):
        z = mp.mpf(b) * tau * mp.exp(-mp.mpf(a) * tau)
        count, k = 0, 0
        while True:
            vals = [mp.re(a + mp.lambertw(z, kk) / tau) for kk in ((0,) if k == 0 else (k, -k))]
            if k > 1 and max(vals) < g:
                return count
            count += sum(1 for v in vals if v > g)
            k += 1


@pytest.mark.parametrize("n", [60])
def test_dense_60_state_system_with_lambert_w_truth(n, blas_single):
    # A0 = V diag(a) V^T, A1 = V diag(b) V^T with a random orthogonal V: a dense system whose
    # roots are those of n scalar equations s = a_i + b_i e^{-s} (to the rounding of V, ~1e-14)
    rng = np.random.default_rng(7)
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    a = rng.uniform(-3.0, 0.5, n)
    b = rng.uniform(-2.5, 2.5, n)
    sys = ds.LinearDDE((V * a) @ V.T, [(1.0, (V * b) @ V.T)])
    # abscissas far (> 1e-3) from every true root: a gap of the principal branches' real parts
    g = 0.0
    c = ds.count_roots(sys, g)
    truth = sum(lambert_count(ai, bi, 1.0, g) for ai, bi in zip(a, b))
    assert truth == sum(lambert_count(ai, bi, 1.0, g - 1e-3) for ai, bi in zip(a, b)) \
        == sum(lambert_count(ai, bi, 1.0, g + 1e-3) for ai, bi in zip(a, b))
    assert truth > 10                       # a real test: many roots right of g
    assert c.certified and c.on_boundary == 0 and c.method in ("float", "float+ball")
    assert int(c) == truth, (int(c), truth)
