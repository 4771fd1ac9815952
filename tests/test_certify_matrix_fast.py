"""The batched matrix evaluator of the certificate (issue 11: a count polynomial and cheap in n).

Every claim of the floating pass is checked against truths computed here: an accepted segment
claims that det Delta has no zero on it and that its argument stays within BETA of the returned
phase -- checked with det Delta and exp in mpmath at 30 digits from the matrices.  Counts of
dense systems n = 10 .. 60 are checked against the roots of their decoupled scalar equations
(simultaneously diagonalisable A_j = V diag(.) V^T with a random orthogonal V): Lambert W for one
delay, a dense Chebyshev collocation of each scalar equation for two, and mpmath Newton on det
Delta of the dense matrices for the roots next to the counting abscissa.  Hard cases: near-double
roots 1e-6 apart straddling the axis, a root 1e-12 right of the abscissa (ball arithmetic takes
over), a stiffness ratio 1e8, 60 states with two delays.
"""
import math

import mpmath as mp
import numpy as np
import pytest

import delaystab as ds
from delaystab import collocation
from delaystab.certify._matrix import BETA
from delaystab.certify._sides import Line
from delaystab.certify._system import charfun

DPS = 30


# -- truths ---------------------------------------------------------------------------------
def mp_det(dde, s):
    """det Delta(s) of the matrices as given (exact binary data), in mpmath."""
    n = dde.n
    M = mp.matrix(n, n)
    for i in range(n):
        for k in range(n):
            v = (s if i == k else 0) - mp.mpf(float(dde.A0[i, k]))
            for tau, A in dde.delays:
                v -= mp.mpf(float(A[i, k])) * mp.exp(-s * mp.mpf(tau))
            M[i, k] = v
    return mp.det(M)


def newton_det(dde, s0, steps=40):
    """mpmath Newton on det Delta from s0 (derivative by a complex-step-free central difference
    at 30 digits): the root, or None when it does not converge."""
    with mp.workdps(DPS):
        s = mp.mpc(s0)
        h = mp.mpf(10) ** -12
        for _ in range(steps):
            f = mp_det(dde, s)
            d = (mp_det(dde, s + h) - mp_det(dde, s - h)) / (2 * h)
            step = f / d
            s -= step
            if abs(step) < mp.mpf(10) ** -20 * max(1, abs(s)):
                return complex(s)
    return None


def lambert_roots(a, b, tau, g):
    """Roots of s = a + b e^{-s tau} with Re s > g (Lambert W, mpmath at 30 digits); the real
    parts decrease with the branch distance from the principal pair."""
    out = []
    with mp.workdps(DPS):
        z = mp.mpf(b) * tau * mp.exp(-mp.mpf(a) * tau)
        k = 0
        while True:
            vals = [a + mp.lambertw(z, kk) / tau for kk in ((0,) if k == 0 else (k, -k))]
            if k > 1 and max(mp.re(v) for v in vals) < g:
                return out
            out += [complex(v) for v in vals if mp.re(v) > g]
            k += 1


def scalar_roots_collocation(a, b, c, taus, N=80):
    """Roots of s = a + b e^{-s tau1} + c e^{-s tau2}: dense collocation at degrees N and 1.5 N
    (the converged part), each refined by mpmath Newton on the scalar equation."""
    dde = ds.LinearDDE([[a]], [(taus[0], [[b]]), (taus[1], [[c]])])
    out = []
    ev = collocation.eigenvalues(dde, N)
    ev2 = collocation.eigenvalues(dde, int(1.5 * N))
    for z in ev[np.isfinite(ev) & (np.abs(ev) < 0.3 * N)]:
        if np.min(np.abs(ev2 - z)) > 1e-6 * max(1.0, abs(z)):
            continue
        with mp.workdps(DPS):
            f = lambda s: s - a - b * mp.exp(-s * taus[0]) - c * mp.exp(-s * taus[1])  # noqa
            r = complex(mp.findroot(f, mp.mpc(z)))
        if not any(abs(r - q) < 1e-9 for q in out):
            out.append(r)
    return np.array(out)


def orthogonal(n, seed):
    V, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))
    return V


def dense(V, a, delays):
    """A0 = V diag(a) V^T, Aj = V diag(bj) V^T."""
    return ds.LinearDDE((V * a) @ V.T, [(t, (V * b) @ V.T) for t, b in delays])


# -- the floating pass's claims ---------------------------------------------------------------
def random_system(rng, n, m, scale):
    A0 = rng.standard_normal((n, n)) - rng.uniform(0, 2) * np.eye(n)
    delays = [(float(np.round(rng.uniform(0.2, 2.0), 3)), rng.standard_normal((n, n)))
              for _ in range(m)]
    if scale:                                   # hydraulic-like state scaling 1 .. 1e6
        T = 10.0 ** np.linspace(0, 6, n)
        A0 = (A0 * T[None, :]) / T[:, None]
        delays = [(t, (A * T[None, :]) / T[:, None]) for t, A in delays]
    return ds.LinearDDE(A0, delays)


def mp_point(side, j):
    P = mp.mpc(side.P.real, side.P.imag)
    Q = mp.mpc(side.Q.real, side.Q.imag)
    return P + (Q - P) * mp.mpf(int(j)) / side.den


def segments(side, rng, count):
    lev = rng.integers(2, 9, count)
    k = rng.integers(0, 1 << lev)
    w = np.int64(side.den) >> lev
    return k * w, (k + 1) * w


def float_check(cf, side, j0, j1):
    jm = (j0 + j1) // 2
    Z, eps, unsafe, Zub = side.exps(jm)
    r = side.half_length(j0, j1)
    return cf.matrix.float_check(side.points(jm), np.full(jm.size, side.dp), r, Z,
                                 np.broadcast_to(eps, Z.shape), Zub,
                                 side.max_abs_exps(Zub, r), unsafe)


@pytest.mark.parametrize("seed", range(4))
def test_accepted_cones_hold_against_mpmath(seed):
    rng = np.random.default_rng(300 + seed)
    n = int(rng.integers(9, 13))           # beyond the expansion: the matrix evaluator decides
    sys = random_system(rng, n, int(rng.integers(1, 3)), scale=seed % 2 == 1)
    cf = charfun(sys)
    assert cf.expansion is None
    accepted = 0
    with mp.workdps(DPS):
        for trial in range(4):
            x = rng.uniform(-2.0, 2.0)
            y0, y1 = sorted(rng.uniform(0.0, 8.0, 2))
            side = Line(complex(x, y0), complex(x, y1 + 0.2), 8, cf.base_arb) if trial % 2 else \
                Line(complex(x + 1.0, y1), complex(x - 1.0, y1), 8, cf.base_arb)
            j0, j1 = segments(side, rng, 40)
            ok, phase, _, _ = float_check(cf, side, j0, j1)
            for a, b, ph in list(zip(j0[ok], j1[ok], phase[ok]))[:5]:
                accepted += 1
                for t in np.linspace(0.0, 1.0, 4):
                    f = mp_det(sys, mp_point(side, int(a + round(t * (b - a)))))
                    assert f != 0
                    d = float(mp.arg(f)) - ph
                    d = (d + math.pi) % (2 * math.pi) - math.pi
                    assert abs(d) < BETA, (seed, trial, d)
    assert accepted >= 8


def test_segments_through_a_root_are_rejected():
    # 10 dense states; the mode s = -e^{-s} has its root -0.3181 + 1.3372j (Lambert W)
    V = orthogonal(10, 11)
    a = np.array([0.0, -1.0, -2.0, 0.3, -0.5, -3.0, -1.5, 0.1, -0.7, -2.2])
    b = np.array([-1.0, 0.5, -0.8, -0.9, 0.4, 1.2, -2.0, -0.3, 0.9, -1.1])
    sys = dense(V, a, [(1.0, b)])
    cf = charfun(sys)
    z = complex(mp.lambertw(-1, 0))
    root = newton_det(sys, z)                 # the dense (rounded) system's root near z
    assert root is not None and abs(root - z) < 1e-12
    side = Line(complex(root.real, 0.0), complex(root.real, 4.0), 1, cf.base_arb)
    jr = int(root.imag / 4.0 * side.den)
    for w in (1 << 24, 1 << 30, 1 << 36):
        j0 = np.array([jr - w, jr - w // 2, jr - 3 * w // 4], dtype=np.int64)
        ok, _, _, _ = float_check(cf, side, j0, j0 + 2 * w)
        assert not np.any(ok)


# -- counts of dense systems against their scalar equations -----------------------------------
def test_near_double_roots_straddling_the_axis():
    # modes s = -k e^{-s}, k = (pi/2)(1 -+ 1e-6): two pairs 1e-6 apart on both sides of the axis
    n = 12
    V = orthogonal(n, 5)
    rng = np.random.default_rng(6)
    a = np.concatenate([[0.0, 0.0], rng.uniform(-3.0, -0.8, n - 2)])
    b = np.concatenate([[-(math.pi / 2) * (1 - 1e-6), -(math.pi / 2) * (1 + 1e-6)],
                        rng.uniform(-0.5, 0.5, n - 2)])
    sys = dense(V, a, [(1.0, b)])
    truth = [z for ai, bi in zip(a, b) for z in lambert_roots(ai, bi, 1.0, 0.0)]
    near = [z for ai, bi in zip(a[:2], b[:2]) for z in lambert_roots(ai, bi, 1.0, -1e-3)]
    assert len(near) == 4 and len(truth) == 2
    # the dense matrices (rounded by V) have the same four roots: mpmath Newton on det Delta
    for z in near:
        r = newton_det(sys, z)
        assert r is not None and abs(r - z) < 1e-9 and (r.real > 0) == (z.real > 0)
    c = ds.count_roots(sys, 0.0)
    assert c.certified and c.on_boundary == 0
    assert int(c) == len(truth) == 2


def test_root_just_right_of_the_abscissa():
    # a root 1e-12 right of g: floating point cannot decide there, ball arithmetic takes over
    n = 12
    V = orthogonal(n, 8)
    rng = np.random.default_rng(9)
    a = np.concatenate([[-0.5], rng.uniform(-3.0, 0.5, n - 1)])
    b = np.concatenate([[-1.2], rng.uniform(-2.0, 2.0, n - 1)])
    sys = dense(V, a, [(1.0, b)])
    lam = max(lambert_roots(a[0], b[0], 1.0, -1.0), key=lambda z: z.real)
    r = newton_det(sys, lam)                 # the dense matrices' root, to 30 digits
    assert r is not None and abs(r - lam) < 1e-12
    g = r.real - 1e-12
    truth = sum(len(lambert_roots(ai, bi, 1.0, g)) for ai, bi in zip(a, b))
    others = [z for ai, bi in zip(a[1:], b[1:]) for z in lambert_roots(ai, bi, 1.0, g - 1e-4)]
    assert all(abs(z.real - g) > 1e-4 for z in others)          # only the pair r, conj(r)
    c = ds.count_roots(sys, g)
    assert c.certified, c.message
    assert c.n_evaluations > 0                                  # balls were needed
    # either counted right of g, or reported on the boundary band (both roots, near r)
    assert int(c) + c.on_boundary == truth
    if c.on_boundary:
        assert c.on_boundary == 2 and int(c) == truth - 2
        pts = np.asarray(c.boundary_points)
        assert np.min(np.abs(pts - r)) < 1e-6 and np.min(np.abs(pts - np.conj(r))) < 1e-6


def test_stiff_dense_system():
    # stiffness ratio 1e8: modes at -1e8, -1e4 and O(1), mixed by an orthogonal V
    n = 10
    V = orthogonal(n, 12)
    a = np.array([-1e8, -1e4, 0.2, -0.5, -1.0, 0.4, -2.0, -0.1, -3.0, -0.8])
    b = np.array([0.5, -2.0, -0.9, 0.6, -1.8, -0.2, 1.1, -0.7, 0.3, -1.5])
    sys = dense(V, a, [(0.5, b)])
    for g in (0.0, -0.3):
        roots = [z for ai, bi in zip(a, b) for z in lambert_roots(ai, bi, 0.5, g - 1e-2)]
        assert all(abs(z.real - g) > 1e-2 for z in roots)       # g far from every root
        truth = sum(1 for z in roots if z.real > g)
        # the dense matrices' roots next to g (mpmath Newton on det Delta) are those roots
        for z in sorted(roots, key=lambda z: abs(z.real - g))[:2]:
            rz = newton_det(sys, z)
            assert rz is not None and abs(rz - z) < 1e-6 * max(1.0, abs(z))
        c = ds.count_roots(sys, g)
        assert c.certified and c.on_boundary == 0 and c.method in ("float", "float+ball")
        assert int(c) == truth, (g, int(c), truth)


@pytest.mark.parametrize("n", [30, 60])
def test_dense_two_delay_system_against_scalar_collocation(n, blas_single):
    V = orthogonal(n, 20 + n)
    rng = np.random.default_rng(n)
    a = rng.uniform(-2.5, 0.3, n)
    b = rng.uniform(-1.2, 1.2, n)
    c = rng.uniform(-0.8, 0.8, n)
    taus = (0.7, 1.3)
    sys = dense(V, a, [(taus[0], b), (taus[1], c)])
    roots = np.concatenate([scalar_roots_collocation(ai, bi, ci, taus)
                            for ai, bi, ci in zip(a, b, c)])
    re = np.sort(roots.real[(roots.real > -1.2) & (roots.real < -0.2)])
    gaps = np.diff(re)
    i = int(np.argmax(gaps))
    g = 0.5 * (re[i] + re[i + 1])
    assert gaps[i] > 2e-3
    truth = int(np.count_nonzero(roots.real > g))
    assert truth > 5
    # the dense matrices have the scalar roots next to g (mpmath Newton on det Delta); n = 30
    # only (a 60 x 60 mpmath determinant per step is slow)
    if n == 30:
        for z in (re[i], re[i + 1]):
            z0 = roots[np.argmin(np.abs(roots.real - z))]
            rz = newton_det(sys, z0)
            assert rz is not None and abs(rz - z0) < 1e-8
    cnt = ds.count_roots(sys, g)
    assert cnt.certified and cnt.on_boundary == 0 and cnt.method in ("float", "float+ball")
    assert int(cnt) == truth, (n, g, int(cnt), truth)


def test_batched_factors_are_exact_triangles_with_the_right_permutation():
    # the proof needs X upper triangular, Y unit lower triangular (exactly), the row order q of
    # P D = L U and the sign of P; checked against numpy on a stack with a singular and a
    # non-finite member
    from delaystab.certify._matrix import _triangular_inverses
    rng = np.random.default_rng(4)
    n, K = 7, 6
    D = rng.standard_normal((K, n, n)) + 1j * rng.standard_normal((K, n, n))
    D[2, :, 3] = 0.0                                # exactly singular
    D[4, 0, 0] = np.inf
    finite = np.isfinite(D.sum(axis=(1, 2)))
    XT, YT, q, parity, sing = _triangular_inverses(np.ascontiguousarray(D.transpose(0, 2, 1)),
                                                   finite)
    X, Y = XT.transpose(0, 2, 1), YT.transpose(0, 2, 1)
    assert sing.tolist() == [False, False, True, False, True, False]
    for k in range(K):
        assert np.all(np.tril(X[k], -1) == 0) and np.all(np.triu(Y[k], 1) == 0)
        assert np.all(np.diagonal(Y[k]) == 1)
        if sing[k]:
            assert np.array_equal(X[k], np.eye(n)) and np.array_equal(q[k], np.arange(n))
            continue
        P = np.eye(n)[q[k]]                          # (P D)[i] = D[q[i]]
        assert np.allclose(P @ D[k] @ X[k] @ Y[k], np.eye(n), atol=1e-10)
        assert round(np.linalg.det(P)) == (-1) ** int(parity[k])
        # det(X Y) = prod X_ii and det D = sign(P) / prod X_ii (to rounding)
        d = np.linalg.det(D[k])
        assert abs(d * np.prod(np.diagonal(X[k])) * (-1) ** int(parity[k]) - 1) < 1e-10


def test_delay_free_system_beyond_the_expansion():
    # an ODE with 14 states (no delay: the matrix evaluator alone); truth: mpmath eigenvalues
    rng = np.random.default_rng(14)
    n = 14
    A = rng.standard_normal((n, n)) - 0.3 * np.eye(n)
    with mp.workdps(DPS):
        ev = np.array([complex(z) for z in mp.eig(mp.matrix(A.tolist()))[0]])
    re = np.sort(ev.real)
    gaps = np.diff(re)
    i = int(np.argmax(gaps))
    g = 0.5 * (re[i] + re[i + 1])
    assert gaps[i] > 1e-2
    c = ds.count_roots(ds.LinearDDE(A), g)
    assert charfun(ds.LinearDDE(A)).expansion is None
    assert c.certified and c.on_boundary == 0 and c.method in ("float", "float+ball")
    assert int(c) == int(np.count_nonzero(ev.real > g))
