"""The floating pass of the certificate: every claim it makes is checked against mpmath.

The float evaluators claim, for an accepted segment, that arg f(s) stays within a cone of
half-angle < 76 deg around the returned phase and that f has no zero there; the sides claim a
relative error bound of their exponentials.  Truths: det Delta(s) and exp in mpmath at 30 digits,
from the matrices (independent of the code under test).
"""
import math

import mpmath as mp
import numpy as np
import pytest
from flint import arb

from delaystab import LinearDDE, QuasiPolynomial
from delaystab.certify._expansion import ACCEPT
from delaystab.certify._matrix import BETA
from delaystab.certify._sides import LEVELS, Line
from delaystab.certify._system import charfun

mp.mp.dps = 30
_EXP_HALF = math.asin(ACCEPT)


def mp_det(sys, s):
    n = sys.n
    M = mp.matrix(n, n)
    for i in range(n):
        for k in range(n):
            v = (s if i == k else 0) - mp.mpf(sys.A0[i, k])
            for tau, A in sys.delays:
                v -= mp.mpf(A[i, k]) * mp.exp(-s * mp.mpf(tau))
            M[i, k] = v
    return mp.det(M)


def mp_point(side, j):
    P = mp.mpc(side.P.real, side.P.imag)
    Q = mp.mpc(side.Q.real, side.Q.imag)
    return P + (Q - P) * mp.mpf(int(j)) / side.den


def random_system(rng, n, m, scale=False):
    A0 = rng.standard_normal((n, n)) - rng.uniform(0, 2) * np.eye(n)
    delays = [(float(np.round(rng.uniform(0.2, 2.0), 3)), rng.standard_normal((n, n)))
              for _ in range(m)]
    if scale:                                   # hydraulic-like state scaling
        T = 10.0 ** np.linspace(0, 6, n)
        A0 = (A0 * T[None, :]) / T[:, None]
        delays = [(t, (A * T[None, :]) / T[:, None]) for t, A in delays]
    return LinearDDE(A0, delays)


def check_cones(sys, evaluator, half_angle, rng, nseg=30):
    """Random segments near the roots and far away; every accepted cone is checked."""
    cf = charfun(sys)
    ev = getattr(cf, evaluator)
    accepted = 0
    for trial in range(6):
        x = rng.uniform(-2.0, 1.5)
        y0, y1 = sorted(rng.uniform(0.0, 6.0, 2))
        if trial % 2:
            side = Line(complex(x, y0), complex(x, y1 + 0.1), 8, cf.base_arb)
        else:
            side = Line(complex(x, y1 + 0.1), complex(x - 1.5, y1 + 0.1), 8, cf.base_arb)
        lev = rng.integers(3, 9, nseg)
        k = rng.integers(0, 1 << lev)
        w = np.int64(side.den) >> lev
        j0, j1 = k * w, (k + 1) * w
        jm = (j0 + j1) // 2
        Z, eps, unsafe, Zub = side.exps(jm)
        r = side.half_length(j0, j1)
        ok, phase, _, _ = ev.float_check(side.points(jm), np.full(jm.size, side.dp), r, Z,
                                         np.broadcast_to(eps, Z.shape), Zub,
                                         side.max_abs_exps(Zub, r), unsafe)
        for a, b, ph in list(zip(j0[ok], j1[ok], phase[ok]))[:8]:
            accepted += 1
            for t in np.linspace(0.0, 1.0, 5):
                s = mp_point(side, int(a + round(t * (b - a))))
                f = mp_det(sys, s)
                assert f != 0
                d = float(mp.arg(f)) - ph
                d = (d + math.pi) % (2 * math.pi) - math.pi
                assert abs(d) < half_angle, (sys, evaluator, complex(s), d)
    return accepted


@pytest.mark.parametrize("seed", range(6))
def test_expansion_cones_contain_the_argument(seed):
    rng = np.random.default_rng(100 + seed)
    sys = random_system(rng, int(rng.integers(1, 5)), int(rng.integers(1, 3)), scale=seed % 3 == 2)
    assert check_cones(sys, "expansion", _EXP_HALF, rng) > 10


@pytest.mark.parametrize("seed", range(6))
def test_matrix_cones_contain_the_argument(seed):
    rng = np.random.default_rng(200 + seed)
    n = int(rng.integers(2, 12))
    sys = random_system(rng, n, int(rng.integers(1, 3)), scale=seed % 3 == 2)
    assert check_cones(sys, "matrix", BETA, rng) > 10


def test_segments_through_a_root_are_never_accepted():
    # x' = -x(t - 1): roots -0.3181 +- 1.3372j; segments crossing them must fail
    sys = LinearDDE([[0.0]], [(1.0, [[-1.0]])])
    cf = charfun(sys)
    z = complex(mp.lambertw(-1, 0))
    side = Line(complex(z.real, 0.0), complex(z.real, 4.0), 1, cf.base_arb)
    # many short segments around the root's imaginary part
    den = side.den
    jr = int(z.imag / 4.0 * den)
    for w in (1 << 20, 1 << 26, 1 << 30, 1 << 34):
        j0 = np.array([jr - w, jr - w // 2, jr - 3 * w // 4], dtype=np.int64)
        j1 = j0 + 2 * w
        jm = (j0 + j1) // 2
        Z, eps, unsafe, Zub = side.exps(jm)
        r = side.half_length(j0, j1)
        for ev in cf.floats:
            ok, _, _, _ = ev.float_check(side.points(jm), np.full(3, side.dp), r, Z,
                                         np.broadcast_to(eps, Z.shape), Zub,
                                         side.max_abs_exps(Zub, r), unsafe)
            assert not np.any(ok)


@pytest.mark.parametrize("P, Q, n0, taus", [
    (0.3 + 0j, 0.3 + 25j, 64, [1.0, 2.7]),
    (25 + 25j, -3.0 + 25j, 16, [1.0, 0.3]),
    (-0.5 + 1.0j, -0.5 + 1.0000001j, 4, [1000.0]),
    (2 + 0j, 2 + 5j, 1, [1e-3]),
    (1.05 + 0j, 1.05 + 2.1j, 1024, [1000.0]),         # e^{-1050}: below double range
    (-30 + 3j, 40 + 3j, 32, [10.0]),                  # e^{+300} .. e^{-400}
])
def test_side_exponentials_within_their_bound(P, Q, n0, taus):
    side = Line(P, Q, n0, [arb(t) for t in taus])
    rng = np.random.default_rng(0)
    j = rng.integers(0, side.den + 1, 120)
    j[:3] = [0, side.den, side.den // 2]
    Z, eps, unsafe, Zub = side.exps(j)
    for jj, row, ub, bad in zip(j, Z, Zub, unsafe):
        if bad:
            continue
        p = mp_point(side, jj)
        for k, t in enumerate(taus):
            ex = mp.exp(-t * p)
            assert abs(ex) <= ub[k]
            if row[k] != 0:
                assert abs(mp.mpc(row[k]) - ex) <= eps[k] * abs(row[k])
    # float points within the stated distance of the exact ones
    pts = side.points(j)
    for jj, ph in zip(j[:40], pts[:40]):
        assert abs(mp.mpc(ph) - mp_point(side, jj)) <= side.dp


def test_quasipolynomial_and_its_dde_count_alike_with_either_evaluator():
    qp = QuasiPolynomial([(0.0, [1.0, 2.0, 3.0]), (0.7, [0.5, -1.0]), (1.3, [2.0])])
    dde = qp.to_dde()
    from delaystab import count_roots
    for g in (-1.0, 0.0):
        a, b, c = count_roots(qp, g), count_roots(dde, g), count_roots(qp, g, method="ball")
        assert a.certified and b.certified and c.certified
        assert int(a) == int(b) == int(c)


def test_levels_leave_room_for_the_initial_grid():
    assert LEVELS + 21 < 63        # grid indices n0 2^LEVELS fit in int64 for n0 <= 2^20
