"""The fast floating walk (issue 11, speed): every shortcut still proves what it claims.

Checked here against truths computed independently of delaystab.certify:

* the vectorised side exponentials (all sides and delays of a walk at once, coarse factors
  filled on demand in any order) against mpmath exp at 30 digits;
* per-root Rouche disks against Lambert W roots at 30 digits (mpmath): a proven disk holds
  exactly one root, also for near-double roots 1e-6 .. 1e-10 apart and roots on the axis;
* half-plane counts whose end-point signs now come from the end segments' cones, against Lambert
  W counts, with the real end points on either sign of f, a real root within rounding of the
  left end point, and the long delay x' = -x(t - 1000);
* walks cut in advance near given approximate roots (``hints``) against walks without them, with
  hints on the contour itself;
* the Cauchy root bound against every Lambert W root right of the abscissa.
"""
import math

import mpmath as mp
import numpy as np
import pytest
from flint import arb

import delaystab as ds
from delaystab import LinearDDE, QuasiPolynomial
from delaystab.certify import count_roots, isolate_roots
from delaystab.certify._contour import Budget, Contour, rectangle_sides, walk
from delaystab.certify._counts import box_contour, count_contours
from delaystab.certify._isolate import _point_inclusions, _prepare
from delaystab.certify._sides import Line, SideSet
from delaystab.certify._system import charfun

mp.mp.dps = 30


def lambert_roots(a, b, tau, re_min, dps=30):
    """Roots of s = a + b e^{-s tau} with Re s > re_min: a + W_k(b tau e^{-a tau}) / tau over the
    branches k (real parts decrease with |k|), at ``dps`` digits."""
    with mp.workdps(dps):
        a, b, tau = mp.mpf(a), mp.mpf(b), mp.mpf(tau)
        z = b * tau * mp.exp(-a * tau)
        out = []
        for k in range(0, 2001):
            assert k < 2000, "too many roots for this truth: move re_min right"
            found = False
            for kk in ({k, -k} if k else {0}):
                lam = a + mp.lambertw(z, kk) / tau
                if lam.real > re_min:
                    out.append(complex(lam))
                    found = True
            if not found and k > 2:
                break
        return out


def mp_point(side, j):
    P = mp.mpc(side.P.real, side.P.imag)
    Q = mp.mpc(side.Q.real, side.Q.imag)
    return P + (Q - P) * mp.mpf(int(j)) / side.den


# ------------------------------------------------------------------------------------------
# side exponentials
# ------------------------------------------------------------------------------------------
def _check_exps(sides, taus, sid, j, Z, eps, unsafe, Zub):
    checked = 0
    for s, jj, row, er, ub, bad in zip(sid, j, Z, eps, Zub, unsafe):
        if bad:
            continue
        p = mp_point(sides[s], jj)
        for k, t in enumerate(taus):
            ex = mp.exp(-mp.mpf(t) * p)
            assert abs(ex) <= ub[k], (s, jj, k)
            if row[k] != 0:
                assert abs(mp.mpc(row[k]) - ex) <= er[k] * abs(row[k]), (s, jj, k)
                checked += 1
    return checked


@pytest.mark.parametrize("taus", [[1.0], [1.0, 2.7, 0.013], [1000.0], [24.99, 4.61, 0.3]])
def test_side_set_exponentials_of_many_sides_at_once(taus):
    delays = [arb(t) for t in taus]
    sides = [Line(0.3 + 0j, 0.3 + 25j, 64, delays),          # vertical, upwards
             Line(-2.5 + 25j, -2.5 + 0j, 64, delays),        # vertical, downwards (mirror)
             Line(25 + 25j, -3.0 + 25j, 16, delays),         # long horizontal
             Line(-0.5 + 1.0j, -0.5 + 1.0000001j, 4, delays),  # tiny
             Line(-30 + 3j, 40 + 3j, 32, delays)]            # e^{+-h x} across the range
    S = SideSet(sides)
    rng = np.random.default_rng(len(taus))
    total = 0
    # several calls in random order: the lazily filled factor tables must not depend on it
    for _ in range(3):
        sid = rng.integers(0, len(sides), 60)
        den = np.array([sides[s].den for s in sid], dtype=np.int64)
        j = (rng.random(60) * den).astype(np.int64)
        j[:5] = 0
        j[5:10] = den[5:10]
        Z, eps, unsafe, Zub = S.exps(sid, j)
        total += _check_exps(sides, taus, sid, j, Z, eps, unsafe, Zub)
        # the same points through a fresh set (other fill order) give the same enclosures
        Z2, eps2, unsafe2, _ = SideSet(sides).exps(sid[::-1], j[::-1])
        assert np.array_equal(unsafe2[::-1], unsafe)
        ok = ~unsafe
        assert np.allclose(Z2[::-1][ok], Z[ok], rtol=1e-13, atol=0)
    assert total > (20 if max(taus) > 100 else 100)


def test_side_exponentials_flag_what_doubles_cannot_hold():
    # e^{-1000 s} on Re s = -1: e^{1000} overflows a double: those points are unsafe (ball
    # arithmetic), never a wrong finite number; on Re s = +1.05 they underflow: Z = 0, Zub bounds
    delays = [arb(1000.0)]
    hot = Line(-1.0 + 0j, -1.0 + 2j, 8, delays)
    cold = Line(1.05 + 0j, 1.05 + 2j, 8, delays)
    S = SideSet([hot, cold])
    j = np.array([0, hot.den // 3, hot.den, 0, cold.den // 7], dtype=np.int64)
    sid = np.array([0, 0, 0, 1, 1])
    Z, eps, unsafe, Zub = S.exps(sid, j)
    assert np.all(unsafe[:3])
    assert not np.any(unsafe[3:]) and np.all(Z[3:] == 0)
    for jj, ub in zip(j[3:], Zub[3:]):
        assert abs(mp.exp(-1000 * mp_point(cold, jj))) <= ub[0]


# ------------------------------------------------------------------------------------------
# per-root Rouche disks
# ------------------------------------------------------------------------------------------
def _disk_truth(incs, roots):
    """Every proven disk holds exactly one true root (with its conjugate image for real roots)."""
    for inc in incs:
        if inc.shape != "disk" or not inc.certified:
            continue
        inside = [r for r in roots if abs(r - inc.center) <= inc.radius]
        assert len(inside) == 1, (inc, inside)


@pytest.mark.parametrize("a, b, tau", [(-1.0, -2.0, 1.0), (0.0, -1.2, 1.0), (-2.0, -6.0, 0.5),
                                       (0.5, -0.5, 1.0), (0.3, -1.1, 3.0)])
def test_rouche_disks_hold_exactly_one_lambert_root(a, b, tau):
    sys = LinearDDE([[a]], [(tau, [[b]])])
    truth = lambert_roots(a, b, tau, a - 4.0 / tau)
    up = np.array([r for r in truth if r.imag >= 0 and r.real > a - 3.0 / tau])
    # approximations a little off the roots, as a listing would give them
    approx = up * (1 + 3e-13) + 1e-13j
    incs = isolate_roots(sys, approx)
    assert all(i.certified for i in incs)
    assert sum(i.count for i in incs) >= len(up)
    _disk_truth(incs, truth)
    for inc in incs:
        if inc.count == 1:
            assert any(abs(r - inc.center) <= inc.radius for r in truth)


@pytest.mark.parametrize("sep", [1e-6, 1e-8, 1e-10])
def test_rouche_never_proves_one_root_for_a_near_double_pair(sep):
    # x' = diag(-k1, -k2) x(t - 1), k = (pi/2)(1 -+ d): two roots sep apart near +-i pi/2
    d = sep / math.pi
    k1, k2 = (math.pi / 2) * (1 - d), (math.pi / 2) * (1 + d)
    sys = LinearDDE(np.zeros((2, 2)), [(1.0, -np.diag([k1, k2]))])
    truth = lambert_roots(0.0, -k1, 1.0, -3.0, dps=40) + lambert_roots(0.0, -k2, 1.0, -3.0, dps=40)
    cf = charfun(sys)
    mid = complex(0.0, math.pi / 2)
    # disks at the midpoint of the pair, as wide as the pair and wider: never "one root"
    z = np.array([mid, mid, mid])
    e = np.array([sep, 4 * sep, 1e-3])
    scale = 1.0 + np.abs(z)
    got = _point_inclusions(cf, z, e, scale, np.full(3, 1.0))
    for inc in got.values():
        inside = [r for r in truth if abs(r - inc.center) <= inc.radius]
        assert len(inside) == 1, (sep, inc, inside)
    # the listing reports both roots, or one proven cluster of two, never a simple root for two
    spec = ds.spectrum(sys, n_roots=6)
    near = [r for r in truth if abs(r - mid) < 1e-3 or abs(r - mid.conjugate()) < 1e-3]
    assert len(near) == 4
    if spec.certified:
        for r in near:
            assert np.min(np.abs(spec.roots - r) - spec.error_bounds) <= 0.0


def test_rouche_at_a_root_on_the_axis():
    # x' = -(pi/2) x(t - 1): roots exactly +-i pi/2
    sys = LinearDDE([[0.0]], [(1.0, [[-math.pi / 2]])])
    truth = lambert_roots(0.0, -math.pi / 2, 1.0, -3.0, dps=40)
    incs = isolate_roots(sys, [1j * math.pi / 2])
    _disk_truth(incs, truth)
    assert incs[0].certified and incs[0].count == 1
    assert incs[0].box[0] <= 0.0 <= incs[0].box[1]     # the disk straddles the axis: undecided
    spec = ds.spectrum(sys, n_roots=4)
    assert not spec.stable and spec.n_undecided + spec.n_unstable >= 2


# ------------------------------------------------------------------------------------------
# half-plane counts: end-point signs from the end cones
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("a, b, tau, g", [
    (-1.0, -2.0, 1.0, -2.89), (-1.0, -2.0, 1.0, 0.0), (0.0, -1.2, 1.0, -0.5),
    (0.5, 0.3, 1.0, 0.0),        # f(g) < 0 at the right end... a real unstable root
    (0.5, 0.3, 1.0, 0.9),        # ... and g right of it
    (-3.0, 1.0, 2.0, -2.5),      # a real root left of g, f real-positive far right
    (0.0, -1.0, 1000.0, 0.0),    # the long delay
])
def test_half_plane_counts_match_lambert_w(a, b, tau, g):
    sys = LinearDDE([[a]], [(tau, [[b]])])
    truth = lambert_roots(a, b, tau, g)
    c = count_roots(sys, g)
    assert c.certified
    assert int(c) <= len(truth) <= int(c) + c.on_boundary


def test_real_root_within_rounding_of_the_left_end():
    # s = a + b e^{-s}: a real root r; count right of g = fl(r): the contour's end point is
    # within rounding of the root, so the walk must report it (boundary), never miscount
    a, b = -0.5, -0.2
    with mp.workdps(40):                       # the principal branch: the rightmost real root
        r = float((a + mp.lambertw(b * mp.exp(-a), 0)).real)
    lo = len(lambert_roots(a, b, 1.0, r + 1e-9))      # the root itself excluded
    hi = len(lambert_roots(a, b, 1.0, r - 1e-9))      # ... and included
    assert hi == lo + 1
    sys = LinearDDE([[a]], [(1.0, [[b]])])
    c = count_roots(sys, r)
    assert c.certified and c.on_boundary == 1
    assert lo <= int(c) + c.on_boundary and int(c) <= hi
    assert abs(c.boundary_points[0] - r) < 1e-6


def test_quasipolynomial_half_plane_count_both_end_signs():
    # s + e^{-s} (Vyhlidal-Zitek Ex. 1): f(x) > 0 for real x; s - e^{-s}: f(0) < 0
    for sign in (1.0, -1.0):
        qp = QuasiPolynomial([(0.0, [1.0, 0.0]), (1.0, [sign])])
        truth = lambert_roots(0.0, -sign, 1.0, -3.5)
        c = count_roots(qp, -3.5)
        assert c.certified and int(c) == len(truth)


# ------------------------------------------------------------------------------------------
# walks cut near approximate roots
# ------------------------------------------------------------------------------------------
def test_hints_never_change_a_count():
    sys = LinearDDE([[-1.0]], [(1.0, [[-2.0]])])
    cf = charfun(sys)
    truth = lambert_roots(-1.0, -2.0, 1.0, -2.89)
    contour = Contour(rectangle_sides(cf, -2.89, 40.0, 0.0, 40.0, half=True), half=True)
    boxes = [box_contour(cf, (r.real - 0.1, r.real + 0.1, r.imag - 0.1, r.imag + 0.1))
             for r in truth if r.imag > 0.2][:3]
    # a box whose side passes through a root: reported, never counted
    r0 = [r for r in truth if r.imag > 0.2][0]
    through = box_contour(cf, (r0.real, r0.real + 0.3, r0.imag - 0.1, r0.imag + 0.1))
    cons = [contour] + boxes + [through]
    good = np.array(truth + [t.conjugate() for t in truth])
    for hints in (None, good, good + 1e-3, np.array([r0, complex(r0.real, r0.imag + 0.05)])):
        res = count_contours(cf, cons, Budget(10_000), quick=True, hints=hints)
        ok, k, _ = res[0]
        assert ok and k == len(truth)
        for ok, k, _ in res[1:-1]:
            assert ok and k == 1
        ok, k, bad = res[-1]
        assert not ok or k in (0, 1)


def test_hints_on_a_side_leave_it_to_the_refinement():
    # an approximate root exactly on a side of the contour (distance 0): the pre-split must not
    # divide by zero or loop; the count stays right
    sys = LinearDDE([[-1.0]], [(1.0, [[-2.0]])])
    cf = charfun(sys)
    truth = lambert_roots(-1.0, -2.0, 1.0, -2.0)
    contour = Contour(rectangle_sides(cf, -2.0, 40.0, 0.0, 40.0, half=True), half=True)
    res = walk(cf, [contour], Budget(10_000), hints=np.array([-2.0 + 3j, 40.0 + 0j, 10 + 40j]))
    ok, total, _ = res[0]
    assert ok and round(total / math.pi) == len(truth)


# ------------------------------------------------------------------------------------------
# root bound and the listing's bookkeeping
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(8))
def test_cauchy_bound_encloses_lambert_roots(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-3, 1), rng.uniform(-4, 4)
    tau = float(rng.uniform(0.1, 5.0))
    # Re(a + W_k / tau) > g for 2 pi |k| < |b| tau e^{-g tau}: at most ~30 roots right of g
    g = max(float(rng.uniform(-3, 0.5)), (math.log(abs(b) * tau) - 5.2) / tau)
    qp = QuasiPolynomial([(0.0, [1.0, -a]), (tau, [-b])])
    R = charfun(qp).expansion.cauchy_bound(g)
    for r in lambert_roots(a, b, tau, g):
        assert abs(r) <= R


def test_prepare_merges_duplicates_and_conjugates():
    z = np.array([1 + 2j, 1 - 2j, 1 + 2j + 1e-15, -0.5, 3j])
    zz, e, scale = _prepare(z, None)
    assert zz.size == 3
    assert np.all(zz.imag >= 0)
    assert list(zz) == sorted(zz, key=lambda w: (-w.real, -w.imag))


@pytest.mark.parametrize("a, b, tau, g", [(-1e5, 3e5, 1e-5, -2e5), (-2.0, 1e6, 1e-6, -3e6),
                                          (-1e-3, -2e-3, 1e3, -3e-3)])
def test_cauchy_bound_of_stiff_scalings(a, b, tau, g):
    # the same Lambert-W geometry at scales 1e-3 .. 1e6 (hydraulic-like coefficients)
    qp = QuasiPolynomial([(0.0, [1.0, -a]), (tau, [-b])])
    R = charfun(qp).expansion.cauchy_bound(g)
    roots = lambert_roots(a, b, tau, g)
    assert roots and all(abs(r) <= R for r in roots)
    assert R < 1e3 * max(abs(r) for r in roots)          # and not absurdly loose


def test_cauchy_bound_of_a_delay_free_polynomial():
    # (s + 1e6)(s + 1)(s + 1e-3): |roots| <= R, and R within a factor 2 of 1e6
    c = np.poly([-1e6, -1.0, -1e-3])
    qp = QuasiPolynomial([(0.0, list(c))])
    R = charfun(qp).expansion.cauchy_bound(-2e6)
    assert 1e6 <= R <= 2.1e6
