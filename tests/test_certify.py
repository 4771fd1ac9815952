"""delaystab.certify: exact cases, roots on the boundary, hydraulic scaling, rigour of the
expansion bound, the RootCount object, bad input and speed.  Truths are computed here."""
import itertools
import json
import math
import pickle
import time
from fractions import Fraction

import numpy as np
import pytest
from scipy.special import lambertw

from delaystab import LinearDDE, QuasiPolynomial
from delaystab.certify import RootCount, count_roots, count_in_disk, root_bound
from delaystab._linalg import det_expansion


def delayed_integrator(k, tau):
    return LinearDDE([[0.0]], [(tau, [[-k]])])


def unstable_pairs(ktau):
    """x' = -k x(t - tau): a pair crosses into Re s > 0 at each k tau = pi/2 + 2 pi m."""
    return 2 * sum(1 for m in range(100) if math.pi / 2 + 2 * math.pi * m < ktau)


def moderate_system(seed, n=5, m=1):
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / math.sqrt(n) - 0.4 * np.eye(n)
    delays = [(float(rng.uniform(0.3, 1.5)), rng.standard_normal((n, n)) / math.sqrt(n)) for _ in range(m)]
    return LinearDDE(A0, delays)


# ------------------------------------------------------------------------------------------
# exact scalar cases
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("ktau", [0.1, 0.5, 1.0, 1.5, 1.6, 3.0, 7.0, 7.9, 8.0, 10.0, 14.0, 20.0])
def test_delayed_integrator_counts(ktau):
    for k in (0.5, 1.0, 30.0):
        c = count_roots(delayed_integrator(k, ktau / k), 0.0)
        assert c.certified and c.on_boundary == 0
        assert int(c) == unstable_pairs(ktau)


def test_lambert_w_scalar_with_shifted_abscissa():
    for a, b, tau in [(0.5, -1.0, 1.0), (-1.0, 2.0, 0.7), (0.2, 0.3, 2.0), (-2.0, -3.0, 0.4)]:
        z = b * tau * math.exp(-a * tau)
        roots = np.array([a + complex(lambertw(z, k)) / tau for k in range(-40, 41)])
        for g in (-1.3, -0.4, 0.0, 0.35):
            if np.min(np.abs(roots.real - g)) < 1e-6:
                continue
            c = count_roots(LinearDDE([[a]], [(tau, [[b]])]), g)
            assert c.certified and int(c) == int(np.sum(roots.real > g)), (a, b, tau, g, c)


def test_ode_counts_eigenvalues():
    rng = np.random.default_rng(1)
    for _ in range(10):
        A = rng.standard_normal((4, 4))
        ev = np.linalg.eigvals(A)
        g = float(rng.uniform(-1, 1))
        c = count_roots(LinearDDE(A), g)
        assert c.certified and int(c) == int(np.sum(ev.real > g))


def test_zero_system_is_exact():
    sys = LinearDDE(np.zeros((3, 3)), [(1.0, np.zeros((3, 3)))])
    assert int(count_roots(sys, -1.0)) == 3
    assert int(count_roots(sys, 1.0)) == 0
    c = count_roots(sys, 0.0)
    assert int(c) == 0 and c.on_boundary == 3 and c.method == "exact"


# ------------------------------------------------------------------------------------------
# roots on the boundary are reported, not counted at random
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [1.0, 3.7, 250.0])
def test_critical_delay_root_on_axis_is_on_boundary(k):
    tau = math.pi / (2 * k)                 # k tau = pi/2: roots +-ik on the axis
    c = count_roots(delayed_integrator(k, tau), 0.0)
    assert c.certified
    assert int(c) == 0
    assert c.on_boundary == 2
    assert 0 < c.delta <= 1e-6 * k
    pts = np.sort_complex(c.boundary_points)
    assert pts.size == 2
    assert np.allclose(pts, [-1j * k, 1j * k], atol=1e-6 * k)


def test_second_crossing_on_boundary():
    k, tau = 2.0, (math.pi / 2 + 2 * math.pi) / 2.0
    c = count_roots(delayed_integrator(k, tau), 0.0)
    assert c.certified and int(c) == 2 and c.on_boundary == 2


def test_boundary_for_quasipolynomial_input():
    k, tau = 1.0, math.pi / 2
    qp = QuasiPolynomial([(0.0, [1.0, 0.0]), (tau, [k])])       # s + k e^{-s tau}
    c = count_roots(qp, 0.0)
    assert c.certified and int(c) == 0 and c.on_boundary == 2


def test_double_root_on_boundary():
    # two copies of x' = -x(t - pi/2), mixed by a similarity: double roots +-i on the axis
    V = np.array([[2.0, 1.0], [1.0, 3.0]])
    A = V @ (-np.eye(2)) @ np.linalg.inv(V)
    c = count_roots(LinearDDE(np.zeros((2, 2)), [(math.pi / 2, A)]), 0.0)
    assert c.certified and int(c) == 0 and c.on_boundary == 4
    d = count_in_disk(LinearDDE(np.zeros((2, 2)), [(math.pi / 2, A)]), 1j, 1e-2)
    assert d.certified and int(d) == 2


def test_real_root_on_boundary():
    # x' = -x + x(t - 1): f(0) = 0 exactly, a simple real root at the origin
    c = count_roots(LinearDDE([[-1.0]], [(1.0, [[1.0]])]), 0.0)
    assert c.certified and int(c) == 0 and c.on_boundary == 1
    assert np.allclose(c.boundary_points, [0.0], atol=1e-6)


@pytest.mark.parametrize("eps", [1e-8, 1e-10, 1e-11, 1e-12, 1e-14, 0.0])
def test_never_wrong_near_the_axis(eps):
    # a pair at +-eps + i omega: counted exactly when separable, reported when not
    for sign in (1, -1):
        e = sign * eps
        omega, a = 1.3, -0.7
        s = complex(e, omega)
        tau = (math.pi - math.atan2(omega, e - a)) / omega
        b = ((s - a) * np.exp(s * tau)).real
        z = b * tau * math.exp(-a * tau)
        roots = np.array([a + complex(lambertw(z, kk)) / tau for kk in range(-30, 31)])
        c = count_roots(LinearDDE([[a]], [(tau, [[b]])]), 0.0)
        assert c.certified
        if c.on_boundary == 0:
            assert int(c) == int(np.sum(roots.real > 0)), (e, c)
        else:
            assert c.on_boundary == 2 and abs(e) < 1e-9
            assert int(c) == int(np.sum(roots.real > c.delta))


def test_boundary_with_shifted_abscissa():
    # s = a + b e^{-s tau} with a root at exactly g + i omega for the chosen g
    g, omega, a = -0.3, 1.7, -1.0
    s = complex(g, omega)
    tau = (math.pi - math.atan2(omega, g - a)) / omega
    b = ((s - a) * np.exp(s * tau)).real
    c = count_roots(LinearDDE([[a]], [(tau, [[b]])]), g)
    z = b * tau * math.exp(-a * tau)
    roots = np.array([a + complex(lambertw(z, kk)) / tau for kk in range(-30, 31)])
    assert c.certified and c.on_boundary == 2
    assert int(c) == int(np.sum(roots.real > g + 1e-6))


# ------------------------------------------------------------------------------------------
# disk counts
# ------------------------------------------------------------------------------------------
def test_count_in_disk_simple_and_empty():
    sys = delayed_integrator(1.0, 1.0)                    # rightmost pair -0.3181 +- 1.3372i
    lam = complex(lambertw(-1.0, 0))
    c = count_in_disk(sys, lam, 0.1)
    assert c.certified and int(c) == 1 and c.re_min is None and c.center == lam
    assert int(count_in_disk(sys, 5.0 + 0j, 1.0)) == 0


def test_count_in_disk_double_root_of_branch_point():
    a, tau = 0.5, 1.0
    b = -math.exp(a * tau - 1.0) / tau                    # b tau e^{-a tau} = -1/e
    sys = LinearDDE([[a]], [(tau, [[b]])])
    for r in (1e-2, 1e-4):
        c = count_in_disk(sys, a - 1.0 / tau, r)
        assert c.certified and int(c) == 2


def test_count_in_disk_circle_through_root():
    sys = LinearDDE([[-1.0]], [(1.0, [[1.0]])])           # root exactly at 0
    c = count_in_disk(sys, 1.0, 1.0)
    assert c.certified and int(c) == 0 and c.on_boundary == 1


# ------------------------------------------------------------------------------------------
# hydraulic scale: diagonal similarity to entries ~1e10 does not change the count
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_hydraulic_scale_matches_unscaled_twin(seed):
    base = moderate_system(seed)
    # a fast time scale as in the servo models: roots ~1e3, delay ~ms
    fast = LinearDDE(1e3 * base.A0, [(t / 1e3, 1e3 * A) for t, A in base.delays])
    for twin in (base, fast):
        scaled = twin.scaled([1.0, 1e3, 1e5, 1e8, 1e10])
        big = max(np.abs(scaled.A0).max(), max(np.abs(A).max() for _, A in scaled.delays))
        assert big > 1e9
        s = 1.0 if twin is base else 1e3
        for g in (0.0, -0.3 * s, -1.0 * s):
            c0, c1 = count_roots(twin, g), count_roots(scaled, g)
            assert c0.certified and c1.certified
            assert int(c0) == int(c1) and c0.on_boundary == c1.on_boundary == 0
            # the balanced root bound makes the contour scale-independent
            assert c1.bound <= 1.25 * c0.bound


def test_paper_models_if_available():
    models = pytest.importorskip("delaystab.models")
    try:
        names = models.names()
    except Exception:
        pytest.skip("models not available")
    from scipy.linalg import matrix_balance
    for name in names:
        try:
            sys = models.get(name).linear_dde()
        except Exception:
            continue
        assert int(count_roots(models.get(name), 0.0)) == int(count_roots(sys, 0.0))
        R, X = root_bound(sys, 0.0)
        assert X <= R <= sys.norm_bound(0.0) * (1 + 1e-9)
        M = sum(np.abs(A) for A in sys.matrices)
        _, (d, _) = matrix_balance(M, permute=False, separate=True)
        twin = sys.scaled(d)                              # balanced (powers of two: exact)
        for g in (0.0, -30.0):
            a, b = count_roots(sys, g), count_roots(twin, g)
            assert a.certified and b.certified and int(a) == int(b), name


# ------------------------------------------------------------------------------------------
# the rounding bound of the expansion contains the exact coefficients
# ------------------------------------------------------------------------------------------
def exact_expansion(mats):
    """det(sI - A0 - sum Aj z_j) in exact rationals by the permutation formula."""
    n, m = mats[0].shape[0], len(mats) - 1
    F = [[[Fraction(float(x)) for x in row] for row in A] for A in mats]
    out = {}
    for perm in itertools.permutations(range(n)):
        sign = 1
        for i in range(n):
            for j in range(i + 1, n):
                if perm[i] > perm[j]:
                    sign = -sign
        poly = {(0,) * (m + 1): Fraction(sign)}
        for r in range(n):
            c = perm[r]
            lin = {(0,) * (m + 1): -F[0][r][c]}
            if r == c:
                lin[(1,) + (0,) * m] = Fraction(1)
            for j in range(m):
                e = [0] * (m + 1)
                e[1 + j] = 1
                lin[tuple(e)] = lin.get(tuple(e), 0) - F[1 + j][r][c]
            new = {}
            for k1, v1 in poly.items():
                for k2, v2 in lin.items():
                    if v2:
                        k = tuple(a + b for a, b in zip(k1, k2))
                        new[k] = new.get(k, 0) + v1 * v2
            poly = new
        for k, v in poly.items():
            out[k] = out.get(k, 0) + v
    return out


@pytest.mark.parametrize("seed", range(6))
def test_expansion_bound_contains_exact_coefficients(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    mats = [rng.standard_normal((n, n)) * 10.0 ** rng.integers(-3, 4, size=(n, n)) for _ in range(m + 1)]
    if seed % 2:
        T = 10.0 ** np.linspace(0, 10, n)                  # hydraulic-like scaling
        mats = [(A * T[None, :]) / T[:, None] for A in mats]
    C, rad = det_expansion(mats[0], mats[1:], bound=True)
    exact = exact_expansion(mats)
    for idx in np.ndindex(*C.shape):
        e = exact.get(idx, Fraction(0))
        err = abs(Fraction(float(C[idx])) - e)
        assert err <= Fraction(float(rad[idx])), (idx, float(err), rad[idx])
    # the bound is a few hundred ulps of the largest coefficient, not a blanket
    assert np.max(rad) <= 1e-12 * np.max(np.abs(C))


def test_many_delays_counted_from_the_matrices():
    rng = np.random.default_rng(11)
    n, m = 3, 7                   # (n+1)^(m+1) = 65536 terms: det Delta from the matrices (LU)
    mats = [rng.standard_normal((n, n)) for _ in range(m + 1)]
    sys = LinearDDE(mats[0], [(0.1 * (j + 1), A) for j, A in enumerate(mats[1:])])
    R = 1.1 * (np.linalg.norm(mats[0], 2) + sum(np.linalg.norm(A, 2) for A in mats[1:]))
    c = count_roots(sys, 0.0)
    # independent: plain floating argument principle on the half disk
    th = np.linspace(-np.pi / 2, np.pi / 2, 20001)
    path = np.concatenate([R * np.exp(1j * th), 1j * np.linspace(R, -R, 20001)])
    v = sys.characteristic_function(path)
    w = np.sum(np.angle(v[1:] / v[:-1])) / (2 * np.pi)
    assert c.certified and abs(w - round(w)) < 1e-6 and int(c) == round(w)


# ------------------------------------------------------------------------------------------
# quasi-polynomial input
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_quasipolynomial_matches_dde(seed):
    sys = moderate_system(seed, n=3, m=2)
    qp = sys.quasipolynomial()
    shifted = QuasiPolynomial([(h + 0.75, 2.5 * p) for h, p in qp.terms])    # e^{-0.75 s} 2.5 f
    for g in (-0.5, 0.0, 0.2):
        a, b, c = count_roots(sys, g), count_roots(qp, g), count_roots(shifted, g)
        assert a.certified and b.certified and c.certified
        assert int(a) == int(b) == int(c)
    real = qp.to_dde()
    assert int(count_roots(real, 0.0)) == int(count_roots(sys, 0.0))


# ------------------------------------------------------------------------------------------
# the RootCount object
# ------------------------------------------------------------------------------------------
def test_rootcount_object():
    c = count_roots(delayed_integrator(2.0, 1.0), 0.0)
    assert isinstance(c, int) and isinstance(c, RootCount)
    assert c == 2 and c + 1 == 3 and c.count == 2
    assert c.certified and c.method == "float" and c.on_boundary == 0
    assert c.boundary_points.dtype == complex and c.boundary_points.size == 0
    assert c.n_float > 0 and c.radius > 0 and c.re_min == 0.0 and c.complete
    cb = count_roots(delayed_integrator(2.0, 1.0), 0.0, method="ball")
    assert cb == 2 and cb.certified and cb.method == "ball" and cb.n_evaluations > 0
    d = json.loads(json.dumps(c.to_dict()))
    assert d["count"] == 2 and d["certified"] is True and d["re_min"] == 0.0
    r = repr(c)
    assert "2 roots" in r and "Re s > 0" in r and "certified" in r
    c2 = pickle.loads(pickle.dumps(c))
    assert c2 == 2 and c2.certified and c2.n_float == c.n_float
    b = count_roots(delayed_integrator(1.0, math.pi / 2), 0.0)
    assert "on_boundary=2" in repr(b)


def test_user_radius_marks_incomplete():
    sys = delayed_integrator(1.0, 10.0)        # many unstable pairs
    full = count_roots(sys, 0.0)
    part = count_roots(sys, 0.0, radius=0.5)
    assert full.complete and not part.complete
    assert int(part) <= int(full)


def test_budget_exceeded_is_not_certified():
    c = count_roots(delayed_integrator(1.0, 1.0), -30.0, max_evaluations=1000)
    assert not c.certified and "budget" in c.message


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------
def test_root_bound_encloses_roots():
    for a, b, tau in [(0.5, -1.0, 1.0), (-1.0, 2.0, 0.7), (-2.0, -3.0, 0.4)]:
        z = b * tau * math.exp(-a * tau)
        roots = np.array([a + complex(lambertw(z, k)) / tau for k in range(-40, 41)])
        for g in (-1.0, 0.0, 0.3):
            R, X = root_bound(LinearDDE([[a]], [(tau, [[b]])]), g)
            right = roots[roots.real >= g]
            assert np.all(np.abs(right) <= R) and np.all(right.real <= X)


def test_bad_input():
    sys = delayed_integrator(1.0, 1.0)
    with pytest.raises(TypeError, match="system"):
        count_roots([[0.0]], 0.0)
    with pytest.raises(TypeError, match="system"):
        count_roots(None)
    with pytest.raises(TypeError, match="system"):
        count_in_disk(np.eye(2), 0.0, 1.0)
    neutral = QuasiPolynomial([(0.0, [1.0, 1.0]), (1.0, [0.5, 0.0])])   # s + 1 + 0.5 s e^{-s}
    with pytest.raises(ValueError, match="retarded"):
        count_roots(neutral, 0.0)
    with pytest.raises(ValueError, match="retarded"):
        count_in_disk(neutral, 0.0, 1.0)
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="re_min"):
            count_roots(sys, bad)
    with pytest.raises(TypeError, match="re_min"):
        count_roots(sys, 1j)
    with pytest.raises(TypeError, match="re_min"):
        count_roots(sys, "0")
    with pytest.raises(TypeError, match="re_min"):
        count_roots(sys, [0.0, 1.0])
    with pytest.raises(ValueError, match="radius"):
        count_roots(sys, 0.0, radius=-1.0)
    with pytest.raises(ValueError, match="radius"):
        count_in_disk(sys, 0.0, 0.0)
    with pytest.raises(ValueError, match="center"):
        count_in_disk(sys, complex(float("nan"), 0.0), 1.0)
    with pytest.raises(TypeError, match="center"):
        count_in_disk(sys, "1", 1.0)
    with pytest.raises(ValueError, match="re_min"):
        count_roots(sys, -800.0)                    # root bound e^{800} overflows


# ------------------------------------------------------------------------------------------
# speed: the spectrum module calls this on every certified spectrum
# ------------------------------------------------------------------------------------------
def test_speed_five_state_one_delay():
    times = []
    for seed in range(8):
        sys = moderate_system(100 + seed)
        count_roots(sys, 0.0)                       # expansion is cached per system
        t = time.process_time()
        c = count_roots(sys, 0.0)
        times.append(time.process_time() - t)
        assert c.certified
    # typically ~5 ms of CPU; generous bound against slow CI machines
    assert np.median(times) < 0.1, times


# ------------------------------------------------------------------------------------------
# the segment certificate: jet at the midpoint and the term-wise bound of |f'''| over a box
# ------------------------------------------------------------------------------------------
def test_jet_and_third_derivative_bound_enclose():
    import mpmath as mp
    from flint import acb
    from delaystab.certify._system import charfun
    rng = np.random.default_rng(3)
    A0 = rng.standard_normal((4, 4)) - np.eye(4)
    sys = LinearDDE(A0, [(0.4, rng.standard_normal((4, 4))), (1.1, rng.standard_normal((4, 4)))])
    ev = charfun(sys).expansion

    def mp_det(s):   # det Delta(s) in mpmath from the matrices, independent of the code
        M = mp.matrix(4, 4)
        for i in range(4):
            for k in range(4):
                v = (s if i == k else 0) - mp.mpf(sys.A0[i, k])
                for tau, A in sys.delays:
                    v -= mp.mpf(A[i, k]) * mp.exp(-s * mp.mpf(tau))
                M[i, k] = v
        return mp.det(M)
    with mp.workdps(30):
        for m in (0.3 + 2.0j, -1.5 + 7.0j, 2.0 + 0.5j):
            balls = ev.jet_ball(acb(m.real, m.imag))
            for k, ball in enumerate(balls):
                ref = complex(mp.diff(mp_det, mp.mpc(m), k))
                assert abs(complex(ball.mid()) - ref) <= float(ball.rad().upper()) + 1e-12 * abs(ref)
            # |f'''| over the box [Re m - r, Re m + r] x [Im m - r, Im m + r] at sampled points
            r = 0.2
            bound = ev.d3_bound(m.real - r, m.real + r, abs(m) + 2 * r)
            pts = m + r * (rng.uniform(-1, 1, 12) + 1j * rng.uniform(-1, 1, 12))
            d3 = [abs(complex(mp.diff(mp_det, mp.mpc(p), 3))) for p in pts]
            assert max(d3) <= bound
