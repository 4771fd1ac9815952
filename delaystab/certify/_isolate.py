r"""Proven inclusions of roots near given approximations: simple roots and clusters.

Each approximation gets a small box; the certified count in the box (:func:`._counts.count_boxes`,
all boxes of a call refined together in one floating pass) proves how many roots it holds.  A box
with count 1 proves a *simple* root (existence and uniqueness: the argument principle counts with
multiplicity); a box with count k > 1 is a *cluster* — a multiple root or roots closer than the
approximations resolved — which is subdivided (quadrants; boxes symmetric about the real axis
split into two symmetric halves and two upper boxes) and re-counted until every root is isolated
or the budget, the depth or the precision (ball arithmetic up to 424 bits) runs out; what remains
is reported as a cluster: a box, the number of roots in it (proven), and no claim beyond.

Boxes are either in the upper half-plane (their conjugates hold the conjugate roots) or symmetric
about the real axis (y0 = -y1, conjugates included in the count).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _checks
from .._json import jsonable
from .._linalg import blas_single
from ..systems import QuasiPolynomial
from ._contour import Budget, BudgetExceeded
from ._counts import box_contour, count_boxes, count_contours, half_plane_contour
from ._result import RootCount
from ._sides import _scaled
from ._flint import abs_lb, abs_ub, acb, flint
from ._system import _as_system, charfun

_MAX_DEPTH = 24          # subdivision levels of a cluster box
_SHRINK_BALL_STATES = 16  # ball arithmetic in the final shrinking of an inclusion up to this n


@dataclass
class Inclusion:
    """A box proven (``certified``) to contain exactly ``count`` roots, with multiplicity.

    Parameters
    ----------
    center : complex
        The best estimate of the root (count 1: a polished root inside the box) or the centre of
        the cluster.
    radius : float
        A disk |s - center| <= radius contains the box (a proven error bound of ``center`` for
        count 1).
    count : int
        Roots in the box, with multiplicity (conjugates included for a symmetric box).
    certified : bool
        The count is proven (False: the box could not be certified; ``count`` is the number of
        approximations it was meant to hold).
    box : tuple of float
        (x0, x1, y0, y1).
    symmetric : bool
        The box is symmetric about the real axis (y0 = -y1).
    members : complex ndarray
        The approximations (or polished roots) inside.
    message : str
        Why a box is uncertified or a cluster unresolved.
    shape : {"box", "disk"}
        The region the count is proven for: the box, or the disk |s - center| <= radius (a
        Rouche test at the root; ``box`` is then its bounding box).

    Examples
    --------
    >>> import delaystab as ds
    >>> from delaystab.certify import isolate_roots
    >>> inc = isolate_roots(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])]), [-0.3181315 + 1.3372357j])
    >>> inc[0].count, inc[0].certified, inc[0].radius < 1e-6
    (1, True, True)
    """

    center: complex
    radius: float
    count: int
    certified: bool
    box: tuple
    symmetric: bool
    members: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    message: str = ""
    shape: str = "box"

    @property
    def is_cluster(self) -> bool:
        """More than one root (counted with multiplicity, conjugates of a symmetric box too)."""
        return self.count > 1 and not (self.symmetric and self.count == 2 and
                                       self.members.size == 1 and self.members[0].imag != 0)

    def contains(self, z) -> bool:
        """``z`` lies in the closed box (or its mirror image for an upper box)."""
        z = complex(z)
        x0, x1, y0, y1 = self.box
        return x0 <= z.real <= x1 and (y0 <= z.imag <= y1 or y0 <= -z.imag <= y1)

    def to_dict(self) -> dict:
        """Plain JSON-able data (:func:`delaystab._json.jsonable`)."""
        return jsonable({"center": self.center, "radius": self.radius, "count": self.count,
                         "certified": self.certified, "box": list(self.box),
                         "symmetric": self.symmetric, "members": self.members,
                         "message": self.message, "shape": self.shape})


def _box_of(z: complex, r: float, sym_limit: float):
    """Box of half-size r around z: symmetric about the real axis when it would reach it."""
    x0, x1 = z.real - r, z.real + r
    if z.imag - r <= sym_limit:
        h = max(abs(z.imag) + r, r)
        return (x0, x1, -h, h), True
    return (x0, x1, z.imag - r, z.imag + r), False


def _expected(members, symmetric):
    return sum(1 if (symmetric and z.imag == 0) else (2 if symmetric else 1) for z in members)


def _newton(system, z0, steps: int = 40, deflate=()):
    """Newton on det Delta (Jacobi's formula: f'/f = tr(Delta^-1 Delta')) or the
    quasi-polynomial, optionally deflated by known roots (f / prod (s - w))."""
    z = complex(z0)
    last = math.inf
    defl = [complex(w) for w in deflate]
    for _ in range(steps):
        with np.errstate(all="ignore"):
            if isinstance(system, QuasiPolynomial):
                f, df = system(z), system.derivative(z, 1)
                if not (np.isfinite(f) and np.isfinite(df)) or f == 0:
                    return z
                logd = df / f
            else:
                M = system.characteristic_matrix(z)
                Md = system.characteristic_matrix_derivative(z)
                try:
                    logd = np.trace(np.linalg.solve(M, Md))
                except np.linalg.LinAlgError:
                    return z
            logd = logd - sum(1.0 / (z - w) for w in defl if z != w)
            if not np.isfinite(logd) or logd == 0:
                return None
            step = 1.0 / logd
        z = z - step
        a = abs(step)
        if a <= 4e-16 * max(abs(z), 1e-300) or (a >= 0.5 * last and a <= 1e-12 * (1 + abs(z))):
            return z
        last = a
    return z if last <= 1e-8 * (1 + abs(z)) else None


def isolate_roots(system, approx, errors=None, *, separation=None, max_evaluations: int = 100_000,
                  refine: bool = True) -> list:
    """Prove simple roots and clusters near approximations (boxes with certified counts).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        As for :func:`count_roots`.
    approx : array_like of complex
        Approximate roots (a conjugate pair may be given by either member).
    errors : array_like of float, optional
        Estimated absolute error of each approximation (e.g. the last Newton step); default
        1e-12 (1 + |z|).
    separation : float, optional
        Boxes stay within this distance of their approximation (default: a quarter of the
        distance to the nearest other approximation).
    max_evaluations : int
        Budget of ball evaluations for all boxes together (the floating pass gets 50 times it).
    refine : bool
        Subdivide clusters to separate their roots.

    Returns
    -------
    list of Inclusion
        One per distinct root or cluster (upper half-plane and real axis), rightmost first.

    Raises
    ------
    TypeError, ValueError
        As for :func:`count_roots`; non-finite approximations.

    Examples
    --------
    >>> import delaystab as ds
    >>> inc = isolate_roots(ds.LinearDDE([[-1.0]]), [-1.0])          # x' = -x: the root -1
    >>> inc[0].count, inc[0].certified, inc[0].symmetric
    (1, True, True)
    """
    max_evaluations = _checks.integer(max_evaluations, "max_evaluations", lo=1)
    sys = _as_system(system)
    z, e, scale = _prepare(approx, errors)
    if z.size == 0:
        return []
    cf = charfun(sys)
    budget = Budget(max_evaluations)
    with flint.ctx.workprec(53), blas_single():
        try:
            return _isolate(cf, sys, z, e, scale, separation, budget, refine)[0]
        except BudgetExceeded:
            return _unproven(z)


def _unproven(z):
    return [Inclusion(complex(w), math.inf, 1, False, (w.real, w.real, w.imag, w.imag), False,
                      np.array([w]), "evaluation budget exceeded") for w in z]


def _prepare(approx, errors):
    """Approximations in the closed upper half-plane, coincident ones merged, with errors."""
    z = np.asarray(approx, dtype=complex).ravel()
    if not np.all(np.isfinite(z)):
        raise ValueError("approx must be finite complex numbers")
    e = (np.full(z.shape, math.nan) if errors is None
         else np.asarray(errors, dtype=float).ravel())
    if e.shape != z.shape:
        raise ValueError(f"errors has {e.size} entries for {z.size} approximations")
    z = np.where(z.imag < 0, z.conj(), z)
    scale = 1.0 + np.abs(z)
    e = np.where(np.isfinite(e) & (e > 0), e, 1e-12 * scale)
    # within its error of the real axis: a real root (a box symmetric about the axis), not a
    # pair whose members are closer than the approximation resolves
    z = np.where(z.imag <= 4.0 * e, z.real + 0j, z)
    # an approximation within (4 times) its own error estimate of a better one is that root:
    # keep the better (a genuine near-double partner shows as a count of 2 in its box)
    order = np.argsort(e / scale, kind="stable")
    z, e, scale = z[order], e[order], scale[order]
    keep = []
    tol = 4.0 * e + 1e-14 * scale
    for i in range(z.size):
        if not (keep and np.any(np.abs(z[keep] - z[i]) <= tol[i])):
            keep.append(i)
    keep = np.array(keep, dtype=int)
    z, e, scale = z[keep], e[keep], scale[keep]
    order = np.lexsort((-z.imag, -z.real))
    return z[order], e[order], scale[order]


def isolate_and_count(system, approx, errors, re_min: float, *, max_evaluations: int = 200_000):
    """:func:`isolate_roots` and the certified count right of ``re_min`` in one floating walk.

    The count falls back to :func:`delaystab.certify.count_roots` (ball arithmetic, shifted
    contours) when the floating pass cannot certify the half-plane contour.

    Returns
    -------
    (list of Inclusion, RootCount or None)
        None when no count is possible (``re_min`` so far left that the root bound overflows;
        the reason is in the ValueError re-raised by ``count_roots``).
    """
    from . import count_roots
    t0 = time.perf_counter()
    sys = _as_system(system)
    z, e, scale = _prepare(approx, errors)
    cf = charfun(sys)
    budget = Budget(max_evaluations)
    g = float(re_min)
    with flint.ctx.workprec(53), blas_single():
        try:
            contour, info = half_plane_contour(cf, g, None, budget.float_limit)
        except (ValueError, BudgetExceeded):
            contour, info = None, None
        if cf.is_trivial():
            contour, info = None, None
        try:
            incs, xres = (_isolate(cf, sys, z, e, scale, None, budget, True,
                                   extra=[contour] if contour is not None else [])
                          if z.size else ([], [(False, 0, [])] if contour is not None else []))
        except BudgetExceeded:
            return _unproven(z), count_roots(sys, g, max_evaluations=max_evaluations)
    if contour is not None and xres and xres[0][0]:
        cnt = RootCount(xres[0][1], certified=True, method="float", n_float=budget.float_used,
                        n_evaluations=budget.used, radius=info["H"], re_min=g,
                        complete=info["complete"], bound=info["bound"],
                        elapsed=time.perf_counter() - t0)
    elif contour is None and info is not None:
        cnt = RootCount(0, certified=True, method="bound", re_min=g, radius=info["H"],
                        bound=info["bound"], elapsed=time.perf_counter() - t0)
    else:
        cnt = count_roots(sys, g, max_evaluations=max_evaluations)
    return incs, cnt


def _point_inclusions(cf, z, e, scale, sep):
    """Rouche tests at the approximations themselves (no contour): a small disk (the error
    bound) and a larger one (no other root within 1e-6 relative, or within 0.45 of the
    separation) must each hold exactly one root.  Returns {index: Inclusion}."""
    ev = cf.expansion
    if ev is None or z.size == 0:
        return {}
    m = len(cf.base_arb)
    Z = np.zeros((z.size, m), dtype=complex)
    eps = np.zeros((z.size, m))
    fine = np.ones(z.size, dtype=bool)
    hm = [-float(h.mid()) / math.log(2.0) for h in cf.base_arb]
    for i, w in enumerate(z.tolist()):
        wb = acb(w.real, w.imag)
        for k, h in enumerate(cf.base_arb):
            v, E, err = _scaled(-(h * wb), hm[k] * w.real)
            if abs(E) > 900 or not math.isfinite(err):
                fine[i] = False
                continue
            Z[i, k] = complex(math.ldexp(v.real, E), math.ldexp(v.imag, E))
            eps[i, k] = err
    Zub = abs_ub(Z) * (1 + eps)
    # the error bound radius from |f| + its rounding over |f'| (small), and the isolation
    # radius (big): both disks tested on one jet at the approximations
    probe = np.maximum(64.0 * e, 2.0 ** -44 * scale)
    isolation = np.minimum(0.45 * sep, 1e-6 * scale)

    def radii(f0, f1, e0):
        with np.errstate(all="ignore"):
            small = 4.0 * (abs_ub(f0) + e0) / abs_lb(f1)
        small = np.where(np.isfinite(small) & (small > 0), small, probe)
        small = np.maximum(small, 2.0 ** -48 * scale)
        return np.stack([small, np.maximum(isolation, small)], axis=1)
    ok2, f0, f1, e0 = ev.rouche(z, Z, eps, Zub, radii)
    small = radii(f0, f1, e0)[:, 0]
    ok = np.concatenate([ok2[:, 0], ok2[:, 1]])
    out = {}
    for i in range(z.size):
        if not (fine[i] and ok[i] and ok[z.size + i] and small[i] < 0.45 * sep[i]):
            continue
        w, r = complex(z[i]), float(small[i]) * (1.0 + 1e-15)
        if w.imag == 0:
            box, sym = (w.real - r, w.real + r, -r, r), True
        elif r < w.imag:
            box, sym = (w.real - r, w.real + r, w.imag - r, w.imag + r), False
        else:
            continue                  # a disk across the axis: the box path decides
        out[i] = Inclusion(w, r, 1, True, box, sym, np.array([w]), shape="disk")
    return out


def _isolate(cf, sys, z, e, scale, separation, budget, refine, extra=()):
    hints = np.concatenate([z, z[z.imag != 0].conj()])   # every approximation, for the walk
    # distances to the other approximations and to the conjugates
    allz = np.concatenate([z, z.conj()])
    sep = np.empty(z.size)
    for a in range(0, z.size, 256):          # row blocks: memory O(256 n)
        ii = np.arange(a, min(a + 256, z.size))
        d = np.abs(allz[None, :] - z[ii, None])
        d[ii - a, ii] = math.inf
        d[ii - a, z.size + ii] = np.where(z[ii].imag != 0, d[ii - a, z.size + ii], math.inf)
        sep[ii] = d.min(axis=1)
    if separation is not None:
        sep = np.minimum(sep, 4.0 * float(separation))
    # Rouche at the approximations first; boxes (moderate: a near-double root within 1e-6 of
    # an approximation shows as a count of 2; tight: the error bounds) for the rest
    done = _point_inclusions(cf, z, e, scale, sep)
    if done:
        rest = np.array([i for i in range(z.size) if i not in done], dtype=int)
        pre = list(done.values())
        if rest.size == 0 and not extra:
            return pre, []
        z, e, scale, sep = z[rest], e[rest], scale[rest], sep[rest]
    else:
        pre = []
    r_tight = np.maximum(64.0 * e, 2.0 ** -44 * scale)
    r_mod = np.maximum(r_tight, 1e-6 * scale)
    r_mod = np.where(np.isfinite(sep), np.minimum(r_mod, 0.25 * sep), r_mod)
    r_mod = np.maximum(r_mod, 2.0 ** -44 * scale)
    groups = _groups(z, r_mod, sep)
    boxes, members = [], []
    for g in groups:
        zs = z[g]
        if len(g) == 1:
            box, sym = _box_of(zs[0], float(r_mod[g[0]]), 0.0)
        else:
            c = complex(np.mean(zs.real), np.mean(zs.imag))
            rad = float(np.max(np.abs(zs - c)) + np.max(r_mod[g]))
            box, sym = _box_of(c, rad * 1.5, 0.0)
        boxes.append((box, sym))
        members.append(zs)
    # one floating walk: the moderate boxes, three tight sizes per single approximation, and the
    # caller's extra contours (the count right of gamma of a spectrum)
    tight = []                      # (group, box, sym, w)
    for gi, (g, (box, sym)) in enumerate(zip(groups, boxes)):
        if len(g) != 1:
            continue
        i = g[0]
        w = complex(z[i].real, 0.0) if sym else complex(z[i])
        for fac in (4.0, 64.0, 1024.0):
            half = min(float(r_tight[i]) * fac, 0.25 * (box[1] - box[0]))
            tb, ts = ((w.real - half, w.real + half, -half, half), True) if sym \
                else _box_of(w, half, 0.0)
            tight.append((gi, tb, ts, w))
    contours = ([box_contour(cf, b) for b, _ in boxes] + [box_contour(cf, t[1]) for t in tight]
                + list(extra))
    res = count_contours(cf, contours, budget, ball=False, hints=hints)
    nb, nt = len(boxes), len(tight)
    results, tres, xres = res[:nb], res[nb:nb + nt], res[nb + nt:]
    redo = [k for k, (ok, _, _) in enumerate(results) if not ok]
    if redo:                         # ball arithmetic only where floating point could not decide
        again = count_boxes(cf, [boxes[k][0] for k in redo], budget, ball=True)
        for k, r in zip(redo, again):
            results[k] = r
    best = {}
    for (gi, tb, ts, w), (ok, k, _) in zip(tight, tres):
        if ok and k == 1 and gi not in best:
            best[gi] = (tb, ts, w)
    out = []
    retry = []
    for gi, ((box, sym), mem, (ok, cnt, _)) in enumerate(zip(boxes, members, results)):
        if not ok:
            retry.append((box, sym, mem))
        elif cnt == 1 and len(mem) == 1:
            if gi in best:
                tb, ts, w = best[gi]
                out.append(Inclusion(w, _radius(tb, w), 1, True, tb, ts, mem))
            else:
                w = complex(mem[0].real, 0.0) if sym else complex(mem[0])
                out.append(_shrink(cf, Inclusion(w, _radius(box, w), 1, True, box, sym, mem),
                                   budget))
        else:
            out.extend(_classify(cf, sys, box, sym, mem, cnt, budget, refine))
    # boxes through a root: grow (4x) then shrink (1/16), a few times
    for box, sym, mem in retry:
        done = False
        for fac in (4.0, 0.0625, 16.0):
            c = complex(np.mean(mem.real), np.mean(mem.imag))
            half = 0.5 * (box[1] - box[0]) * fac
            nb, nsym = _box_of(c, half, 0.0)
            (ok, cnt, _), = _count(cf, [nb], budget)
            if ok:
                out.extend(_classify(cf, sys, nb, nsym, mem, cnt, budget, refine))
                done = True
                break
        if not done:
            c = complex(np.mean(mem.real), np.mean(mem.imag))
            out.append(Inclusion(c, _radius(box, c), _expected(mem, sym), False, box, sym, mem,
                                 "box could not be certified (a root within rounding of it)"))
    out = pre + out
    out.sort(key=lambda inc: (-inc.center.real, -inc.center.imag))
    return out, xres


def _groups(z, r, sep):
    """Indices grouped where approximations are closer than 4 times their box half-sizes."""
    n = z.size
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for i in range(n):
        for k in range(i + 1, n):
            if abs(z[i] - z[k]) < 4.0 * (r[i] + r[k]):
                parent[find(i)] = find(k)
    out: dict = {}
    for i in range(n):
        out.setdefault(find(i), []).append(i)
    return list(out.values())


def _radius(box, c):
    x0, x1, y0, y1 = box
    corners = [complex(x0, y0), complex(x0, y1), complex(x1, y0), complex(x1, y1)]
    return float(max(abs(p - c) for p in corners)) * (1.0 + 1e-15)


def _classify(cf, sys, box, sym, mem, cnt, budget, refine):
    """Inclusions from one certified box count."""
    if cnt == 0:
        return []                                   # no root here: the approximation was spurious
    if cnt == 1 and len(mem) == 1:
        # one root: in an upper box a simple root; in a symmetric box a simple real root (a
        # non-real root would bring its conjugate)
        c = complex(mem[0].real, 0.0) if sym else complex(mem[0])
        return [Inclusion(c, _radius(box, c), 1, True, box, sym, mem)]
    if refine:
        return _refine(cf, sys, box, sym, cnt, mem, budget)
    c = complex(np.mean(mem.real), 0.0 if sym else np.mean(mem.imag))
    return [Inclusion(c, _radius(box, c), cnt, True, box, sym, mem,
                      "cluster not resolved (refinement off)")]


def _children(box, sym, split):
    x0, x1, y0, y1 = box
    xm = x0 + split * (x1 - x0)
    if sym:
        h = y1
        hm = h * split
        return [((x0, xm, -hm, hm), True), ((xm, x1, -hm, hm), True),
                ((x0, xm, hm, h), False), ((xm, x1, hm, h), False)]
    ym = y0 + split * (y1 - y0)
    return [((x0, xm, y0, ym), False), ((xm, x1, y0, ym), False),
            ((x0, xm, ym, y1), False), ((xm, x1, ym, y1), False)]


def _refine(cf, sys, box, sym, cnt, mem, budget, depth: int = 0, stuck: int = 0):
    """Subdivide a box with ``cnt`` roots until each root is alone (then polish it).  When the
    whole count stays in one shrinking child for several levels (a multiple root, or roots
    closer than any precision here resolves), the box is shrunk geometrically around it while
    the count holds, and reported as a cluster."""
    width = box[1] - box[0]
    cscale = 1.0 + max(abs(box[0]), abs(box[1]), abs(box[2]), abs(box[3]))
    if cnt == 1:
        return [_single(cf, sys, box, sym, mem, budget)]
    if stuck >= 3:
        return [_cluster(cf, box, sym, cnt, mem, budget)]
    if depth >= _MAX_DEPTH or width <= 2.0 ** -42 * cscale \
            or budget.float_used > budget.float_limit // 2:
        c = complex(0.5 * (box[0] + box[1]), 0.0 if sym else 0.5 * (box[2] + box[3]))
        return [Inclusion(c, _radius(box, c), cnt, True, box, sym, mem,
                          f"cluster of {cnt} roots not separated (box width {width:.2g})")]
    found = _deflated_members(cf, sys, box, sym, cnt, mem, budget) if stuck == 0 else None
    if found is not None:
        return found
    for split in (0.4173, 0.5871, 0.5):
        kids = _children(box, sym, split)
        res = _count(cf, [b for b, _ in kids], budget)
        if not all(ok for ok, _, _ in res):
            continue
        total = sum(k * (2 if sym and not s else 1) for (b, s), (_, k, _) in zip(kids, res))
        if total != cnt:
            continue
        out = []
        alone = sum(1 for (_, _, k) in [(b, s, k) for (b, s), (_, k, _) in zip(kids, res)]
                    if k) == 1
        for (b, s), (_, k, _) in zip(kids, res):
            if k == 0:
                continue
            inside = np.array([w for w in mem if _in_box(w, b, s)], dtype=complex)
            whole = alone and k * (2 if sym and not s else 1) == cnt
            out.extend(_refine(cf, sys, b, s, k, inside, budget, depth + 1,
                               stuck + 1 if whole else 0))
        return out
    c = complex(0.5 * (box[0] + box[1]), 0.0 if sym else 0.5 * (box[2] + box[3]))
    return [Inclusion(c, _radius(box, c), cnt, True, box, sym, mem,
                      f"cluster of {cnt} roots: sub-boxes could not be certified")]


def _cluster(cf, box, sym, cnt, mem, budget):
    """A box holding ``cnt`` roots shrunk around its centre by 1/16 while the count holds."""
    x0, x1, y0, y1 = box
    c = complex(0.5 * (x0 + x1), 0.0 if sym else 0.5 * (y0 + y1))
    if len(mem):
        c = complex(np.mean(mem.real), 0.0 if sym else np.mean(mem.imag))
    best = box
    half = 0.5 * (x1 - x0)
    floor = 2.0 ** -44 * (1 + abs(c))
    while half > floor:
        half /= 16.0
        nb = (c.real - half, c.real + half, -half, half) if sym else \
            (c.real - half, c.real + half, c.imag - half, c.imag + half)
        if not sym and nb[2] <= 0:
            break
        (ok, k, _), = _count(cf, [nb], budget)
        if not (ok and k == (cnt if sym else cnt)):
            break
        best = nb
    return Inclusion(c, _radius(best, c), cnt, True, best, sym, mem,
                     f"cluster of {cnt} roots (a multiple root, or closer than resolved)")


def _deflated_members(cf, sys, box, sym, cnt, mem, budget):
    """Find the missing roots of a cluster box by Newton deflated by the known ones, then prove
    each alone in a box of a quarter of the separations; None when that does not work out."""
    x0, x1, y0, y1 = box
    known = [complex(w) for w in mem]
    pairs = lambda ws: sum(1 if (sym and w.imag == 0) else (2 if sym else 1) for w in ws)  # noqa
    width = x1 - x0
    c = complex(0.5 * (x0 + x1), 0.0 if sym else 0.5 * (y0 + y1))
    starts = [c + 0.3 * width * complex(math.cos(t), math.sin(t)) for t in (0.3, 2.2, 4.1, 5.3)]
    starts = [w + 0.05 * width * (1 + 1j) for w in known] + starts
    for s0 in starts:
        if pairs(known) >= cnt:
            break
        defl = known + [w.conjugate() for w in known if w.imag != 0]
        w = _newton(sys, s0, deflate=defl)
        if w is None or not _in_box(w, box, sym) or \
                any(abs(w - k) <= 1e-10 * (1 + abs(w)) for k in known):
            w = _hp_newton(cf, s0, deflate=defl)        # closer than floats resolve
        if w is None or not _in_box(w, box, sym):
            continue
        if sym and abs(w.imag) <= 1e-14 * (1 + abs(w)):
            w = complex(w.real, 0.0)
        if w.imag < 0:
            w = w.conjugate()
        if all(abs(w - k) > 1e-15 * (1 + abs(w)) for k in known):
            known.append(w)
    if pairs(known) != cnt or len(known) < 2:
        return None
    kz = np.array(known)
    allz = np.concatenate([kz, kz.conj()])
    boxes = []
    for i, w in enumerate(kz):
        d = np.abs(allz - w)
        d[i] = math.inf
        if w.imag == 0:
            d[len(kz) + i] = math.inf
        half = 0.25 * float(np.min(d))
        if not half > 2.0 ** -44 * (1 + abs(w)):
            return None
        boxes.append((_box_of(w, half, 0.0), w))
    res = _count(cf, [b for (b, _), _ in boxes], budget)
    out = []
    for ((b, s), w), (ok, k, _) in zip(boxes, res):
        if not (ok and k == (1 if (w.imag == 0 or not s) else 2)) or not _in_box(w, box, sym):
            return None
        out.append(Inclusion(w, _radius(b, w), k, True, b, s, np.array([w])))
    return [_shrink(cf, inc, budget) for inc in out]


def _hp_newton(cf, z, steps: int = 40, deflate=()):
    """Newton on the exact expansion in ball arithmetic at 212 bits (the midpoints only),
    optionally deflated by known roots (f / prod (s - w)): the data are exact binary numbers, so
    a simple root far closer to its neighbours than double precision resolves is still found;
    None when there is no exact expansion or Newton does not settle."""
    ev = cf.expansion
    if ev is None or not ev.exact:
        return None
    w = complex(z)
    with flint.ctx.workprec(212):
        s = acb(w.real, w.imag)
        defl = [acb(d.real, d.imag) for d in deflate]
        for _ in range(steps):
            f, df, _ = ev.jet_ball(s, 212)
            if f.contains(0) and f.rad() < 1e-60:
                break
            logd = df / f
            for d in defl:
                logd = logd - 1 / (s - d)
            if logd.contains(0):
                return None
            step = (1 / logd).mid()
            s = (s - step).mid()
            if abs(complex(step)) <= 1e-45 * (1 + abs(w)):
                break
        else:
            return None
        out = complex(s)
    return out if math.isfinite(out.real) and math.isfinite(out.imag) else None


def _shrink(cf, inc, budget):
    """A count-1 inclusion made as tight as the data allow: the root re-polished in high
    precision, then boxes of 1/16, 1/256, ... of the size (floating pass first, ball
    arithmetic where it cannot resolve) until one is no longer certified."""
    if inc.count != 1 or not inc.certified:
        return inc
    z = inc.center
    w = _hp_newton(cf, z)
    if w is None or not inc.contains(w):
        w = z
    if inc.symmetric and inc.count == 1:
        w = complex(w.real, 0.0)
    elif w.imag < 0:
        w = w.conjugate()
    best = inc
    half = 0.5 * (inc.box[1] - inc.box[0])
    floor = 2.0 ** -46 * (1 + abs(w))
    while half > floor:
        half = max(half / 256.0, floor)
        nb, ns = ((w.real - half, w.real + half, -half, half), True) if inc.symmetric \
            else _box_of(w, half, 0.0)
        if not ns and nb[2] <= 0:
            break
        # ball arithmetic costs O(n^3) ball operations per segment (~0.3 s at n = 60): a
        # tighter box is worth it only for small systems
        (ok, k, _), = _count(cf, [nb], budget, ball=cf.n <= _SHRINK_BALL_STATES)
        if not (ok and k == 1):
            break
        best = Inclusion(w, _radius(nb, w), 1, True, nb, ns, inc.members)
    return best


def _count(cf, boxes, budget, ball: bool = True):
    """Certified box counts: a floating pass for all boxes, ball arithmetic (quick) only for
    the boxes floating point could not certify (``ball=False``: those stay uncertified)."""
    res = count_boxes(cf, boxes, budget, ball=False)
    redo = [i for i, (ok, _, _) in enumerate(res) if not ok]
    if redo and ball:
        again = count_boxes(cf, [boxes[i] for i in redo], budget, ball=True)
        for i, r in zip(redo, again):
            res[i] = r
    return res


def _in_box(w, b, s):
    x0, x1, y0, y1 = b
    return x0 <= w.real <= x1 and (y0 <= w.imag <= y1 or (s and y0 <= -w.imag <= y1))


def _single(cf, sys, box, sym, mem, budget):
    """A box proven to hold one root: polish it and shrink the box around it."""
    x0, x1, y0, y1 = box
    start = complex(mem[0]) if len(mem) else complex(0.5 * (x0 + x1), 0.5 * (y0 + y1))
    if sym:
        start = complex(start.real, 0.0)
    z = None
    for s0 in (start, complex(0.5 * (x0 + x1), 0.0 if sym else 0.5 * (y0 + y1))):
        z = _newton(sys, s0)
        if z is not None and sym:
            z = complex(z.real, 0.0)
        if z is not None and _in_box(z, box, sym):
            break
    if z is not None and _in_box(z, box, sym):
        scale = 1.0 + abs(z)
        rr = max(2.0 ** -44 * scale, 1e-3 * (x1 - x0))
        for _ in range(3):
            nb, ns = _box_of(z, rr, 0.0) if not sym else ((z.real - rr, z.real + rr, -rr, rr), True)
            if nb[0] >= x0 and nb[1] <= x1 and (ns or nb[2] >= y0) and nb[3] <= max(y1, abs(y0)):
                (ok, k, _), = _count(cf, [nb], budget)
                if ok and k == 1:
                    return Inclusion(z, _radius(nb, z), 1, True, nb, ns, np.array([z]))
            rr *= 64.0
    c = complex(0.5 * (x0 + x1), 0.0 if sym else 0.5 * (y0 + y1))
    return Inclusion(c, _radius(box, c), 1, True, box, sym, np.asarray(mem, complex),
                     "simple root proven in the box; not polished further")
