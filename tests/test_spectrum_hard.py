"""The hard cases of the certificate (issue 11): every one right or reported uncertified.

Truths are computed here: Lambert W in mpmath at 40 digits for scalar and decoupled systems,
mpmath Newton and the argument principle by mpmath quadrature for the others.
"""
import math

import mpmath as mp
import numpy as np
import pytest

import delaystab as ds
from delaystab import exact

mp.mp.dps = 40


def lambert_roots(a, b, tau, branches):
    """Roots of s = a + b e^{-s tau}: a + W_k(b tau e^{-a tau}) / tau, at 40 digits."""
    a, b, tau = mp.mpf(a), mp.mpf(b), mp.mpf(tau)
    z = b * tau * mp.exp(-a * tau)
    return [a + mp.lambertw(z, k) / tau for k in branches]


def listed_within_bound(sp, truth):
    """Every true root lies within the proven error bound of a listed root."""
    for t in truth:
        t = complex(t)
        d = np.abs(sp.roots - t)
        i = int(np.argmin(d))
        assert d[i] <= sp.error_bounds[i], (t, sp.roots[i], d[i], sp.error_bounds[i])


@pytest.mark.parametrize("e", [1e-6, 1e-8, 1e-10])
def test_near_double_roots_of_decoupled_loops(e):
    # x' = diag(-k1, -k2) x(t - 1): the roots of s + k e^{-s} = 0 for each k; k2 > pi/2 > k1
    k1, k2 = math.pi / 2 * (1 - e), math.pi / 2 * (1 + e)
    sp = ds.spectrum(ds.LinearDDE(np.zeros((2, 2)), [(1.0, np.diag([-k1, -k2]))]))
    truth = [r for k in (k1, k2) for r in lambert_roots(0, -k, 1, (0, -1, 1, -2))]
    n_true = sum(1 for r in truth if r.real > 0)
    assert n_true == 2
    assert sp.certified and sp.stability_certified
    assert sp.n_unstable == n_true and sp.n_undecided == 0 and not sp.stable
    listed_within_bound(sp, [r for r in truth if r.real > sp.gamma])
    # the two roots near i pi/2 are listed separately, one on each side of the axis
    near = sp.roots[np.abs(sp.roots - 1.5707963j) < 1e-5]
    assert near.size == 2 and (near.real > 0).sum() == 1
    assert not any(abs(c.center - 1.5707963j) < 1e-3 for c in sp.clusters)
    # a pair further left may be reported as a cluster (closer than resolved): its disk holds
    # both true roots (of any branch the listing reaches)
    truth = [r for k in (k1, k2) for r in lambert_roots(0, -k, 1, range(-8, 8))]
    assert min(float(r.real) for r in truth) < sp.gamma
    for c in sp.clusters:
        inside = [t for t in truth if abs(complex(t) - c.center) <= c.radius]
        assert len(inside) == c.count, (c, inside)


def test_two_real_roots_across_the_axis():
    # a + b = 3.3e-17: two real roots -3.768e-8 and +1.768e-8, not a double root
    a, b = 0.9999999900000003, -0.99999999
    sp = ds.spectrum(ds.LinearDDE([[a]], [(1.0, [[b]])]))
    truth = lambert_roots(a, b, 1.0, (0, -1))
    assert sorted(float(mp.re(t)) for t in truth)[0] < 0 < sorted(float(mp.re(t)) for t in truth)[1]
    assert sp.certified and sp.stability_certified
    assert sp.n_unstable == 1 and sp.n_undecided == 0 and not sp.stable and not sp.marginal
    listed_within_bound(sp, truth)
    assert np.max(sp.error_bounds[np.abs(sp.roots) < 1e-6]) < 1e-12


def test_root_exactly_at_zero_is_marginal_never_stable():
    a = 0.999999997                      # Delta(0) = -a - (-a) = 0 exactly
    sys = ds.LinearDDE([[a]], [(1.0, [[-a]])])
    assert sys.characteristic_function(0.0) == 0.0
    sp = ds.spectrum(sys)
    assert sp.marginal and not sp.stable and sp.n_unstable == 0 and sp.n_undecided >= 1
    assert sp.stability_certified
    assert not ds.stable(sys)
    c = ds.count_roots(sys, 0.0)
    assert int(c) == 0 and c.on_boundary >= 1


def test_delay_free_system_counted_like_any_other():
    sp = ds.spectrum(ds.LinearDDE(np.diag([1.0, 2.0, -3.0])), n_roots=1)
    assert sp.roots.size == 1 and abs(sp.roots[0] - 2.0) < 1e-14
    assert sp.n_unstable == 2 and sp.stability_certified and not sp.stable
    sp = ds.spectrum(ds.LinearDDE(np.diag([1.0, 2.0, -3.0])), re_min=1.5)
    assert sp.n_unstable == 2


def mid_example():
    """The multiplicity-induced-dominancy quasi-polynomial of Mazanti, Boussaada & Niculescu
    (J. Differential Equations 286, 2021), Prop. 6.1: a root of multiplicity 6 at s0 (eq. (6.10a)),
    with the coefficients of (6.10b)-(6.10f) (the example of the QPmR authors' multiplicity
    demos)."""
    kappa, k, tau = 1.964, -0.67036, 0.66
    r0 = -3.0 - 9 ** (1 / 3) + 3 ** (1 / 3)
    s0 = r0 / tau - 1 / kappa
    om = math.sqrt(-kappa * (s0 ** 3 + 9 / tau * s0 ** 2 + 36 / tau ** 2 * s0 + 60 / tau ** 3))
    xi = -3 * s0 / (2 * om) - 9 / (2 * om * tau) - 1 / (2 * om * kappa)
    b0 = -(3 * kappa * (s0 ** 2 * tau ** 2 - 8 * s0 * tau + 20) * math.exp(s0 * tau)) \
        / (k * om ** 2 * tau ** 3)
    b1 = (6 * kappa * (s0 * tau - 4) * math.exp(s0 * tau)) / (k * om ** 2 * tau ** 2)
    b2 = (-3 * kappa * math.exp(s0 * tau)) / (k * om ** 2 * tau)
    p0 = [1.0, 2 * om * xi + 1 / kappa, om ** 2 + 2 * om * xi / kappa, om ** 2 / kappa]
    p1 = [-b2 * k * om ** 2 / kappa, -b1 * k * om ** 2 / kappa, -b0 * k * om ** 2 / kappa]
    return ds.QuasiPolynomial([(0.0, p0), (tau, p1)]), s0


def mp_qp(qp, s):
    return sum(mp.polyval([mp.mpf(c) for c in p], s) * mp.exp(-mp.mpf(h) * s)
               for h, p in qp.terms)


def mp_count_in_circle(f, c, r, n=4000):
    """Argument principle by the winding of f along a circle, in mpmath."""
    pts = [c + r * mp.expj(2 * mp.pi * k / n) for k in range(n + 1)]
    vals = [f(p) for p in pts]
    w = sum(mp.arg(vals[k + 1] / vals[k]) for k in range(n))
    return int(mp.nint(w / (2 * mp.pi)))


def test_six_fold_dominant_root_is_found_and_proven():
    qp, s0 = mid_example()
    f = lambda s: mp_qp(qp, s)              # noqa: E731
    # truth: six roots of the given (rounded) data within 0.1 of s0, none right of it
    assert mp_count_in_circle(f, mp.mpf(s0), mp.mpf("0.1")) == 6
    sp = ds.spectrum(qp)
    assert sp.certified and sp.stability_certified and sp.stable
    cluster = sp.roots[np.abs(sp.roots - s0) < 0.1]
    assert cluster.size == 6
    # each listed member is within its bound of a true root (mpmath Newton from it)
    for z, b in zip(sp.roots, sp.error_bounds):
        if abs(z - s0) < 0.1:
            t = mp.findroot(f, mp.mpc(z), tol=mp.mpf(10) ** -30)
            assert abs(complex(t) - z) <= b
    assert abs(sp.abscissa - s0) < 0.1        # -8.40 before
    sp2 = ds.spectrum(qp, re_min=-6.5)
    assert np.count_nonzero(np.abs(sp2.roots - s0) < 0.1) == 6 and sp2.certified


def nep_gallery_dep_double():
    """NEP-PACK's ``nep_gallery("dep_double")`` (E. Jarlebring, LAA 2012): a delay eigenvalue
    problem with a double non-semisimple eigenvalue at 3 pi i (exact data)."""
    pi = math.pi
    den = 8 + 5 * pi
    a1 = 2 / 5 * (65 * pi + 32) / den
    a2 = 9 * pi ** 2 * (13 + 5 * pi) / den
    a3 = 324 / 5 * pi ** 2 * (5 * pi + 4) / den
    b1 = (260 * pi + 128 + 225 * pi ** 2) / (10 * den)
    b2 = 45 * pi ** 2 / den
    b3 = 81 * pi ** 2 * (40 * pi + 32 + 25 * pi ** 2) / (10 * den)
    A0 = np.array([[0, 1, 0], [0, 0, 1], [-a3, -a2, -a1]])
    A1 = np.array([[0, 0, 0], [0, 0, 0], [-b3, -b2, -b1]])
    return ds.LinearDDE(A0, [(1.0, A1)])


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


def test_double_root_at_3_pi_i_on_the_axis():
    sys = nep_gallery_dep_double()
    f = lambda s: mp_det(sys, s)           # noqa: E731
    c3 = mp.mpc(0, 3 * mp.pi)
    assert mp_count_in_circle(f, c3, mp.mpf("1e-4"), 800) == 2
    sp = ds.spectrum(sys)
    assert sp.certified and sp.stability_certified and not sp.stable
    near = np.abs(sp.roots - 3j * math.pi) < 1e-4
    assert near.sum() == 2                 # the double root (split by the rounding of the data)
    # truth: the two members by mpmath Newton from offset starts (Newton from a double root's
    # centre converges linearly)
    z0 = complex(sp.roots[near][0])
    members = []
    for off in (1e-6, -1e-6, 1e-6j, -1e-6j):
        t = complex(mp.findroot(f, mp.mpc(z0 + off), tol=mp.mpf(10) ** -30, maxsteps=200))
        if all(abs(t - u) > 1e-12 for u in members):
            members.append(t)
    assert len(members) == 2
    for z, b in zip(sp.roots[near], sp.error_bounds[near]):
        assert all(abs(t - z) <= b for t in members)     # honest bounds (1e6 too small before)
    # a cluster is listed at its centroid, which is well-conditioned: the mean of the members
    if sp.clusters:
        assert abs(np.mean(members) - z0) <= 1e-12 * abs(z0)
    # the unstable count, independently: a fine floating winding number (LU determinants) on
    # the rectangle [0.05, H] x [-H, H], H from ||A0|| + ||A1|| (every root with Re s >= 0)
    H = 1.05 * (np.linalg.norm(sys.A0, 2) + np.linalg.norm(sys.delays[0][1], 2))
    y = np.linspace(-H, H, 400001)
    x = np.linspace(0.05, H, 40001)
    path = np.concatenate([0.05 + 1j * y[::-1], x + 1j * (-H), H + 1j * y, x[::-1] + 1j * H])
    v = sys.characteristic_function(path)
    w = np.sum(np.angle(v[1:] / v[:-1])) / (2 * np.pi)
    assert abs(w - round(w)) < 1e-6 and round(w) == 2        # 0.705 +- 2.741j
    # the roots within 0.05 of the axis: each listed one verified by mpmath; their side is
    # proven (the box) or reported undecided, never counted stable
    axis = sp.roots[np.abs(sp.roots.real) < 0.05]
    assert sp.n_unstable + sp.n_undecided >= 2 + np.count_nonzero(axis.real > 0)
    assert sp.n_unstable >= 2


def test_long_delay_count_is_honest():
    # x' = -x(t - 1000): 318 roots with Re s > 0 (Lambert W); the listing cannot hold them all
    sys = ds.LinearDDE([[0.0]], [(1000.0, [[-1.0]])])
    truth = exact.scalar_unstable_count(0.0, -1.0, 1000.0)
    assert truth == 318
    c = ds.count_roots(sys, 0.0)
    assert c.certified and int(c) == truth
    sp = ds.spectrum(sys)
    assert sp.stability_certified and sp.n_unstable == truth and not sp.stable
    assert not sp.certified and sp.message            # the listing says why it is incomplete
    assert sp.roots.size < truth


def test_tiny_delay_refused_without_lapack_noise(capfd):
    with pytest.raises(ValueError, match="delays\\[0\\] tau"):
        ds.spectrum(ds.LinearDDE([[-1.0]], [(1e-320, [[0.5]])]))
    out, err = capfd.readouterr()
    assert out == "" and "DGEBAL" not in err


def test_stiffness_ratio_1e10_is_certified():
    # det Delta = (s + 1e10) (s + 1 + 0.5 e^{-s}) - e^{-2 s}.  For Re s >= 0,
    # |s + 1 + 0.5 e^{-s}| >= 1 - 0.5 > 1e-10 >= |e^{-2 s} / (s + 1e10)|: no root there (stable);
    # the slow roots are those of s = -1 - 0.5 e^{-s} (Lambert W) moved by ~1e-10.
    sys = ds.LinearDDE(np.diag([-1e10, -1.0]), [(1.0, np.array([[0.0, 1e5], [1e-5, -0.5]]))])
    sp = ds.spectrum(sys, n_roots=4)
    assert sp.stability_certified and sp.stable and sp.n_unstable == 0
    assert sp.certified
    slow = lambert_roots(-1.0, -0.5, 1.0, (0, -1, 1, -2))
    listed_within = [min(abs(sp.roots - complex(t))) for t in slow if float(mp.re(t)) > sp.gamma]
    assert listed_within and max(listed_within) < 1e-8
    f = lambda s: mp_det(sys, s)           # noqa: E731
    for z, b in zip(sp.roots, sp.error_bounds):
        t = mp.findroot(f, mp.mpc(z), tol=mp.mpf(10) ** -30)
        assert abs(complex(t) - z) <= b
    c = ds.count_roots(sys, 0.0)
    assert c.certified and int(c) == 0 and c.on_boundary == 0


def test_stiff_unstable_with_a_short_delay():
    # diag(-1e10, 0.1), tau = 0.01: the slow equation s = 0.1 + 0.05 e^{-0.01 s} (+ ~1e-10) has one
    # real root near 0.15 right of the axis and no other (Lambert W: branches k != 0 lie far left)
    sys = ds.LinearDDE(np.diag([-1e10, 0.1]), [(0.01, np.array([[0.0, 1e5], [1e-5, 0.05]]))])
    truth = lambert_roots(0.1, 0.05, 0.01, range(-40, 40))
    n_true = sum(1 for r in truth if r.real > 0)
    assert n_true == 1
    c = ds.count_roots(sys, 0.0)
    assert c.certified and int(c) == n_true and c.on_boundary == 0
    sp = ds.spectrum(sys, n_roots=1)
    assert sp.stability_certified and sp.n_unstable == 1 and not sp.stable
    rightmost = max(truth, key=lambda r: float(mp.re(r)))
    assert abs(sp.roots[0] - complex(rightmost)) < 1e-8
