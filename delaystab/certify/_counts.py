"""Counts on regions: the half-plane Re s > g (with roots on its boundary), disks and boxes."""
from __future__ import annotations

import math
import time

import numpy as np

from ._contour import Budget, BudgetExceeded, Contour, count_from_total, rectangle_sides, walk
from ._result import RootCount
from ._sides import Arc, pow2_at_least
from ._system import CharFunction

_MARGIN = 0.05           # relative distance of the right/top sides from the root bound


def half_plane_contour(cf: CharFunction, g: float, radius=None, float_limit=math.inf):
    """(contour or None, info): the half rectangle [g, X] x [0, H] enclosing every root with
    Re s >= g (None when the root bound alone excludes all roots); info holds H, complete, bound.

    Raises ``ValueError`` when the root bound is not finite and ``BudgetExceeded`` when the left
    side would need more segments than ``float_limit``.
    """
    R, X = cf.root_bounds(g)
    if not math.isfinite(R):
        raise ValueError(f"re_min={g!r} is too far left: the root bound |s| <= sum ||Aj|| "
                         "e^(-re_min tau_j) is not finite in double precision")
    R = max(R, 1e-300)     # only f = c s^n has R = 0 (handled before)
    Xb = min(R, X)             # Re s <= min(|s|, X), whatever the height
    # the height from the smaller of the modulus and the numerical-range bound on |Im s| (a
    # stiff system: ~1 instead of ~1e10), kept a fair fraction of the width (real roots only:
    # Y = 0)
    Y = min(R, cf.imag_bound(g))
    Hy = min(R, max(Y, _MARGIN * max(Xb - g, abs(Xb), abs(g), 1e-300)))
    H, complete = (Hy * (1.0 + _MARGIN), True) if radius is None else \
        (float(radius), float(radius) > Y)
    info = dict(H=H, complete=complete, bound=R)
    if Xb < g:             # no root has Re s >= g: it would satisfy Re s <= X < g
        return None, info
    Xc = Xb + _MARGIN * max(Xb - g, Y, abs(Xb), 1e-300)
    if H * cf.tau_single / math.pi > float_limit:
        raise BudgetExceeded
    return Contour(rectangle_sides(cf, g, Xc, 0.0, H, half=True), half=True), info


def half_plane_result(ok, total, bad, info, use_float, budget):
    """The dict of a half-plane count from its walk result."""
    if not ok:
        bad_left = [b for b in bad if b[0] >= 2]          # the left side and the point (g, 0)
        return dict(ok=False, count=0, method="ball", bad_left=bad_left,
                    bad_other=len(bad_left) != len(bad), **info)
    k, good = count_from_total(total, half=True)
    method = "float" if budget.used == 0 else "float+ball" if use_float else "ball"
    return dict(ok=good, count=k, method=method, bad_left=[], bad_other=not good, **info)


def _half_rect(cf: CharFunction, g: float, radius, budget, use_float=True):
    """Argument principle on the upper half of the rectangle [g, X] x [0, H]."""
    contour, info = half_plane_contour(cf, g, radius, budget.float_limit)
    if contour is None:
        return dict(ok=True, count=0, method="bound", bad_left=[], bad_other=False, **info)
    ok, total, bad = walk(cf, [contour], budget, use_float=use_float)[0]
    return half_plane_result(ok, total, bad, info, use_float, budget)


def _boundary_points(bad, scale):
    """Distinct approximate root locations near the uncertifiable segments (with conjugates)."""
    pts = []
    for _, m in bad:
        m = complex(m)
        if abs(m.imag) <= 1e-9 * scale:
            m = complex(m.real, 0.0)
        if not any(abs(m - p) <= 1e-6 * scale for p in pts):
            pts.append(m)
    out = []
    for p in pts:
        out.append(p)
        if p.imag != 0.0:
            out.append(p.conjugate())
    return np.array(sorted(out, key=lambda z: (-z.imag)), dtype=complex)


def _result(res, g, budget, t0, **kw):
    base = dict(certified=res["ok"], method=res.get("method", "ball"), n_evaluations=budget.used,
                n_float=budget.float_used, radius=res["H"], re_min=g, complete=res["complete"],
                bound=res["bound"], elapsed=time.perf_counter() - t0)
    base.update(kw)
    return RootCount(res.get("count", 0), **base)


def count_half_plane(cf: CharFunction, g: float, radius, delta, max_evaluations: int, t0: float,
                     use_float: bool = True) -> RootCount:
    """The certified count right of Re s = g (see :func:`delaystab.certify.count_roots`)."""
    if cf.is_trivial():
        n = cf.n
        on = n if g == 0 else 0
        return RootCount(n if g < 0 else 0, on_boundary=on, boundary_points=np.zeros(on, complex),
                         certified=True, method="exact", re_min=g, radius=0.0, bound=0.0,
                         message="f = c s^n: all roots at 0", elapsed=time.perf_counter() - t0)
    budget = Budget(max_evaluations)
    try:
        res = _half_rect(cf, g, radius, budget, use_float)
        if res["ok"]:
            return _result(res, g, budget, t0)
        if res["bad_other"]:
            return _result(res, g, budget, t0, certified=False,
                           message="contour could not be certified away from Re s = re_min "
                                   "(ill-conditioned evaluation)")
        # a root within rounding of Re s = g: count on both sides of a thin band
        scale = max(res["H"], abs(g), 1e-300)
        deltas = [delta] if delta is not None else [scale * 10.0 ** k for k in (-9, -7, -5, -3)]
        for d in deltas:
            hi = _half_rect(cf, g + d, radius, budget, use_float)
            if not hi["ok"]:
                continue
            lo = _half_rect(cf, g - d, radius, budget, use_float)
            if not lo["ok"]:
                continue
            n_hi, n_lo = hi["count"], lo["count"]
            pts = _boundary_points(res["bad_left"], scale)
            out = dict(hi)
            out["H"] = res["H"]
            return _result(out, g, budget, t0, on_boundary=n_lo - n_hi,
                           boundary_points=pts if n_lo > n_hi else np.zeros(0, complex),
                           delta=d, message=(f"{n_lo - n_hi} root(s) within {d:.2g} of Re s = {g:g}"
                                             if n_lo > n_hi else
                                             "contour near-miss resolved by shifted contours"))
        return _result(res, g, budget, t0, certified=False,
                       boundary_points=_boundary_points(res["bad_left"], scale),
                       message="roots on Re s = re_min could not be separated by shifted contours")
    except BudgetExceeded:
        return RootCount(0, certified=False, method="budget", n_evaluations=budget.used,
                         n_float=budget.float_used, re_min=g,
                         message=f"evaluation budget max_evaluations={max_evaluations} exceeded "
                                 f"({budget.used} ball, {budget.float_used} float evaluations)",
                         elapsed=time.perf_counter() - t0)


def _disk(cf, c, rho, budget, use_float):
    n0 = pow2_at_least(16 + math.ceil(2 * math.pi * rho * cf.tau_single / math.pi) + 2 * cf.n)
    ok, total, bad = walk(cf, [Contour([Arc(c, rho, n0, cf.base_arb)], half=False)], budget,
                          use_float=use_float)[0]
    if not ok:
        return dict(ok=False, count=0, bad=bad)
    k, good = count_from_total(total, half=False)
    return dict(ok=good, count=k, bad=[])


def count_disk(cf: CharFunction, c: complex, rho: float, delta, max_evaluations: int, t0: float,
               use_float: bool = True) -> RootCount:
    """The certified count in |s - c| < rho (see :func:`delaystab.certify.count_in_disk`)."""
    budget = Budget(max_evaluations)
    common = dict(method="float" if use_float else "ball", radius=rho, center=c, re_min=None)

    def done(value, **kw):
        return RootCount(value, n_evaluations=budget.used, n_float=budget.float_used,
                         elapsed=time.perf_counter() - t0, **{**common, **kw})
    try:
        res = _disk(cf, c, rho, budget, use_float)
        if res["ok"]:
            return done(res["count"])
        deltas = [delta] if delta is not None else [rho * 10.0 ** k for k in (-9, -7, -5, -3, -1)]
        for d in deltas:
            inner = _disk(cf, c, rho - d, budget, use_float)
            if not inner["ok"]:
                continue
            outer = _disk(cf, c, rho + d, budget, use_float)
            if not outer["ok"]:
                continue
            on = outer["count"] - inner["count"]
            pts = np.array(sorted({complex(m) for _, m in res["bad"]}, key=lambda z: z.imag), complex)
            return done(inner["count"], on_boundary=on, boundary_points=pts if on else pts[:0],
                        delta=d, message=f"{on} root(s) within {d:.2g} of the circle")
        return done(0, certified=False, boundary_points=np.array([m for _, m in res["bad"]], complex),
                    message="circle passes within rounding of a root; not separable")
    except BudgetExceeded:
        return done(0, certified=False, method="budget",
                    message=f"evaluation budget max_evaluations={max_evaluations} exceeded")


def box_contour(cf: CharFunction, box) -> Contour:
    """The contour of the box (x0, x1, y0, y1) with float corners; a box with y0 == -y1 is
    symmetric about the real axis and walked by its upper half (conjugates included)."""
    x0, x1, y0, y1 = box
    if y0 == -y1:
        return Contour(rectangle_sides(cf, x0, x1, 0.0, y1, half=True, n0=4), half=True)
    return Contour(rectangle_sides(cf, x0, x1, y0, y1, half=False, n0=4), half=False)


def count_contours(cf: CharFunction, contours, budget, use_float: bool = True,
                   quick: bool = True, ball: bool = True, hints=None):
    """Certified counts inside contours, all refined together: (ok, count, bad) per contour
    (``hints``: approximate roots, see :func:`._contour.walk`)."""
    out = []
    for c, (ok, total, bad) in zip(contours, walk(cf, contours, budget, use_float=use_float,
                                                  quick=quick, ball=ball, hints=hints)):
        if not ok:
            out.append((False, 0, bad))
            continue
        k, good = count_from_total(total, c.half)
        out.append((good, k, bad))
    return out


def count_boxes(cf: CharFunction, boxes, budget, use_float: bool = True, quick: bool = True,
                ball: bool = True):
    """Certified counts in axis-parallel boxes (:func:`box_contour`), all refined together:
    a list of (ok, count, bad) per box."""
    return count_contours(cf, [box_contour(cf, b) for b in boxes], budget, use_float, quick, ball)
