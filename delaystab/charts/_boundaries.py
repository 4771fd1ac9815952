r"""Crossing curves: where a characteristic root lies on the imaginary axis, det Delta(i omega; x, y) = 0.

For a loop-form model on (k, tau0) the curves are closed forms (``_closed_form``, built on
:mod:`delaystab.exact`).  Any other pair is traced by pseudo-arclength continuation of the two real
equations Re, Im det Delta(i omega; p, q) / S = 0 in (p, q, omega) (S = the balanced Hadamard bound
of |det|, ``_linalg.hadamard_scale``), with a Newton corrector.  The static boundary omega = 0
(det Delta(0) = 0, a real root crossing at s = 0) is traced with one equation in (p, q).

No segment is missed inside the window at grid resolution: every grid edge between two adjacent
cells across which a tracked root near the axis changes the sign of its real part, the unstable
count changes, or det Delta(0) changes sign, is a seed (``grid_seeds``): the crossing is solved
exactly on that grid line (Newton in (p or q, omega)) and, unless an already traced curve crosses
that edge at that omega, continued in both directions to the window edges (or until it closes).
Cells where a tracked root is within one cell's variation of the axis without a sign change seed
too (tangent curves).  A curve component that cuts no grid edge an odd number of times (a loop
smaller than a cell) can be missed; it changes no cell's count.  Every returned point is verified:
|det Delta(i omega)| <= 1e-10 * S.

Crossing direction: at each curve point the root s = i omega moves with the parameters as
ds/dp = -F_p / F_s (F = det Delta); crossing a curve with omega > 0 changes the count by 2 (a
conjugate pair), with omega = 0 by 1.  The exact crossings of the curves with the grid lines
between adjacent cells are kept in an ``EdgeBook``: they cut the grid into regions.
"""
from __future__ import annotations

import math

import numpy as np

from .._linalg import hadamard_scale
from ..certify import count_roots
from ._edges import edge_crossings
from ._family import Sys, _Family
from ._result import Curve

BOUNDARY_RTOL = 1e-10  # acceptance of a boundary point: |det Delta(i w)| <= this * S


class _NanSys:
    bal = None

    def G(self, s):
        return complex(np.nan, np.nan)


_NAN_SYS = _NanSys()


class Evaluator:
    """G(a, b, s) = det Delta(s) / S at scaled parameters a, b in [0, 1] (S: ``_linalg.hadamard_scale``).

    The residual of a crossing point is dimensionless; derivatives in a, b are central differences
    (through the bilinear surrogate when the family was verified bilinear, else through the family,
    a black box), the derivative in s uses the same system.  Returned points are verified on the
    family itself (``residual``)."""

    def __init__(self, fam: _Family, xr, yr, ws, surrogate=None, bal=None):
        self.fam = fam
        self.bal = bal
        self.x0, self.x1 = xr
        self.y0, self.y1 = yr
        self.ws = ws
        self.surrogate = surrogate
        self.n_calls = 0
        self._cache: dict = {}

    def xy(self, a, b):
        return self.x0 + a * (self.x1 - self.x0), self.y0 + b * (self.y1 - self.y0)

    def system(self, a, b):
        key = (float(a), float(b))
        v = self._cache.get(key)
        if v is None:
            if self.surrogate is not None:
                v = self.surrogate(a, b)
            else:
                self.n_calls += 1
                try:
                    v = Sys.of(self.fam(*self.xy(a, b)))
                except Exception:  # noqa: BLE001 - e.g. a delay <= 0 where a Newton step left the window
                    self.n_errors = getattr(self, "n_errors", 0) + 1
                    return _NAN_SYS
            v.bal = self.bal
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = v
        return v

    def G(self, a, b, s):
        return self.system(a, b).G(s)

    # z = (a, b, w) with s = i w ws (oscillatory crossing) or z = (a, b) with s = 0 (static)
    def R(self, z):
        if len(z) == 2:
            return np.array([self.G(z[0], z[1], 0.0).real])
        g = self.G(z[0], z[1], 1j * z[2] * self.ws)
        return np.array([g.real, g.imag])

    def RJ(self, z, h=1e-7, cols=None):
        r0 = self.R(z)
        J = np.zeros((len(r0), len(z)))
        for k in (range(len(z)) if cols is None else cols):
            e = np.zeros(len(z))
            e[k] = h * (max(1.0, abs(z[k])) if k == 2 else 1.0)
            J[:, k] = (self.R(z + e) - self.R(z - e)) / (2 * e[k])
        return r0, J

    def true_evaluator(self):
        return self if self.surrogate is None else Evaluator(self.fam, (self.x0, self.x1), (self.y0, self.y1),
                                                              self.ws, None, self.bal)

    def residual(self, x, y, omega):
        """|det Delta(i omega)| / S of the family's own system at unscaled parameters (inf where
        the family fails: the point is not verified)."""
        self.n_calls += 1
        try:
            dde = self.fam(x, y)
        except Exception:  # noqa: BLE001 - user code: an unverifiable point is dropped
            self.n_errors = getattr(self, "n_errors", 0) + 1
            return math.inf
        s = 1j * omega
        return float(abs(np.linalg.det(dde.characteristic_matrix(s))) / hadamard_scale(dde, s, self.bal))


def newton_fixed(ev, z, free, tol=1e-14, maxit=14, want_J=False):
    """Newton on R(z) = 0 over the coordinates ``free`` (the others fixed); None if no convergence."""
    z = np.array(z, float)
    best = None
    hist = []
    dz = np.full(len(free), np.inf)
    for _ in range(maxit):
        r, J = ev.RJ(z, cols=free)
        nr = np.linalg.norm(r)
        hist.append(nr)
        if best is None or nr < best[0]:
            best = (nr, z.copy())
        if len(hist) > 4 and hist[-1] > 0.5 * hist[-4]:
            break  # no progress: not near a curve
        Jf = J[:, free]
        if not (np.all(np.isfinite(Jf)) and np.all(np.isfinite(r))):
            return None  # the family failed near z (LAPACK would print on stdout for NaN input)
        try:
            dz = np.linalg.lstsq(Jf, -r, rcond=None)[0]
        except np.linalg.LinAlgError:
            return None
        # damp wild steps (a seed far from the curve)
        nd = np.linalg.norm(dz)
        if nd > 0.05:
            dz *= 0.05 / nd
        z[free] += dz
        if not np.all(np.isfinite(z)):
            return None
        if np.linalg.norm(dz) <= 1e-13 * (1 + np.linalg.norm(z[free])):
            break
    # a root needs both a small residual and a converged step (Newton's step is scale invariant,
    # a badly scaled residual alone is not evidence)
    if not (len(hist) and np.linalg.norm(dz) <= 1e-9):
        return None
    r, J = ev.RJ(z, cols=free) if want_J else (ev.R(z), None)
    if np.linalg.norm(r) <= 1e-12:
        return (z, J) if want_J else z
    return None


def _tangent(J, tprev=None):
    if J.shape[1] == 3:
        t = np.cross(J[0], J[1])
    else:
        t = np.array([-J[0, 1], J[0, 0]])
    nt = np.linalg.norm(t)
    if nt == 0 or not np.isfinite(nt):
        return None
    t = t / nt
    if tprev is not None and t @ tprev < 0:
        t = -t
    return t


def _trace_dir(ev, z0, J0, t0, hab, max_steps, stats):
    """Pseudo-arclength continuation from z0 along +t0 until the window edge, omega -> 0, or back
    at z0 (closed curve).  Returns (points, jacobians, residuals, closed); the Jacobian kept for a
    point is the corrector's (finite differences at the predictor), enough for tangents and
    crossing directions."""
    pts, Js, res = [z0.copy()], [J0], [float(np.linalg.norm(ev.R(z0)))]
    z, t = z0.copy(), t0.copy()
    h = hab
    closed = False
    dim = len(z0)
    for step in range(max_steps):
        # step length: at most hab in the (a, b) plane and 10 % of omega
        lim = hab / max(np.linalg.norm(t[:2]), 1e-12)
        if dim == 3:
            lim = min(lim, 0.1 * max(z[2], 1e-3) / max(abs(t[2]), 1e-12))
        h = min(h, lim)
        ok = False
        while h > 1e-9 * hab:
            zp = z + h * t
            zc = zp.copy()
            r, J = ev.RJ(zc)
            conv = False
            for it in range(8):
                A = np.vstack([J, t])
                rhs = -np.concatenate([r, [t @ (zc - zp)]])
                if not (np.all(np.isfinite(A)) and np.all(np.isfinite(rhs))):
                    break  # the family failed here: a shorter step
                try:
                    dz = np.linalg.solve(A, rhs)
                except np.linalg.LinAlgError:
                    break
                zc = zc + dz
                r = ev.R(zc)
                if np.linalg.norm(r) <= 1e-13 and np.linalg.norm(dz) <= 1e-11:
                    conv = True
                    break
                if it == 3:
                    _, J = ev.RJ(zc)
            if conv or (np.linalg.norm(r) <= 1e-12 and np.linalg.norm(dz) <= 1e-10):
                ok = True
                break
            h *= 0.5
        if not ok:
            stats["trace_failures"] += 1
            break
        # leaving the window: put the last point exactly on the edge
        viol = [(k, 0.0 if zc[k] < 0 else 1.0) for k in range(2) if zc[k] < 0 or zc[k] > 1]
        if viol:
            fr = []
            for k, v in viol:
                fr.append(((v - z[k]) / (zc[k] - z[k]) if zc[k] != z[k] else 0.0, k, v))
            f, k, v = min(fr)
            ze = z + f * (zc - z)
            ze[k] = v
            free = [q for q in range(dim) if q != k]
            zr = newton_fixed(ev, ze, free)
            if zr is not None and np.all(zr[:2] >= -1e-12) and np.all(zr[:2] <= 1 + 1e-12):
                zr[:2] = np.clip(zr[:2], 0.0, 1.0)
                pts.append(zr)
                Js.append(J)
                res.append(float(np.linalg.norm(ev.R(zr))))
            break
        if dim == 3 and zc[2] <= 1e-9:
            break  # the oscillatory curve met omega = 0
        tn = _tangent(J, t)
        if tn is None:
            stats["trace_failures"] += 1
            break
        pts.append(zc.copy())
        Js.append(J)
        res.append(float(np.linalg.norm(r)))
        if step > 3 and np.linalg.norm((zc - z0)[:2]) < 1.5 * hab and (
                dim == 2 or abs(zc[2] - z0[2]) < 0.2 * max(z0[2], 1e-3)) and t @ (z0 - zc) > 0:
            pts.append(z0.copy())
            Js.append(J0)
            res.append(res[0])
            closed = True
            break
        z, t = zc, tn
        h = min(2.0 * h, hab * 4)
    return pts, Js, res, closed


def trace_curve(ev, z0, hab, max_steps, stats):
    _, J = ev.RJ(z0)
    t = _tangent(J)
    if t is None:
        return None
    fwd, Jf, rf, closed = _trace_dir(ev, z0, J, t, hab, max_steps, stats)
    if closed:
        return np.array(fwd), Jf, np.array(rf), True
    bwd, Jb, rb, _ = _trace_dir(ev, z0, J, -t, hab, max_steps, stats)
    return (np.array(bwd[::-1] + fwd[1:]), Jb[::-1] + Jf[1:], np.array(rb[::-1] + rf[1:]), False)


def ds_from_J(ev, z, J, k):
    """ds/dz_k of the root on the axis at z from the Jacobian of R (columns a, b[, w])."""
    if len(z) == 2:
        hs = 1e-7
        gs = ((ev.G(z[0], z[1], hs) - ev.G(z[0], z[1], -hs)) / (2 * hs)).real
        return -J[0, k] / gs
    gk = J[0, k] + 1j * J[1, k]
    gw = J[0, 2] + 1j * J[1, 2]
    gs = gw / (1j * ev.ws)
    return -gk / gs


class EdgeBook:
    """Exact crossings of the boundary curves with the grid lines between adjacent cell centres.

    'h' edges (j, i): between cells (i, j) and (i+1, j) on the line y = y_j;
    'v' edges (i, j): between (i, j) and (i, j+1) on x = x_i.
    Each record: (position along the line (scaled), omega, jump) with jump the change of the
    unstable count when the edge is crossed in the increasing direction."""

    def __init__(self, nx, ny):
        self.nx, self.ny = nx, ny
        self.rec: dict = {}

    def add(self, kind, line, pos, omega, jump, curve_id):
        n_along = self.nx if kind == "h" else self.ny
        u = pos * (n_along - 1)
        i = int(min(max(math.floor(u), 0), n_along - 2))
        key = (kind, line, i)
        lst = self.rec.setdefault(key, [])
        for r in lst:
            if abs(r[1] - omega) <= 1e-7 * (1 + abs(omega)) and abs(r[0] - pos) <= 1e-7:
                return False
        lst.append((pos, omega, jump, curve_id))
        return True

    def any_near(self, kind, line, i, reach=1):
        return any((kind, line, q) in self.rec for q in range(i - reach, i + reach + 1))

    def has(self, kind, line, i, omega, rtol):
        for r in self.rec.get((kind, line, i), ()):
            if abs(r[1] - omega) <= rtol * (1 + abs(omega)):
                return True
        return False


def record_crossings(ev, pts, book, curve_id, stats, static):
    """Refine every crossing of the polyline pts (scaled z) with the grid lines and record it."""
    nx, ny = book.nx, book.ny
    dim = 2 if static else 3
    for kind, coord, nl in (("h", 1, ny), ("v", 0, nx)):
        u = pts[:, coord] * (nl - 1)
        for k in range(len(pts) - 1):
            u0, u1 = u[k], u[k + 1]
            lo, hi = min(u0, u1), max(u0, u1)
            cand = range(int(math.ceil(lo - 1e-9)), int(math.floor(hi + 1e-9)) + 1)
            for line in cand:
                if line < 0 or line > nl - 1:
                    continue
                v = line / (nl - 1)
                d0, d1 = pts[k, coord] - v, pts[k + 1, coord] - v
                at_end = (abs(d1) <= 1e-12 and k + 1 == len(pts) - 1) or (abs(d0) <= 1e-12 and k == 0)
                if not (d0 * d1 < 0 or at_end):
                    continue
                f = d0 / (d0 - d1) if d0 != d1 else 0.0
                zg = pts[k] + f * (pts[k + 1] - pts[k])
                zg[coord] = v
                free = [q for q in range(dim) if q != coord]
                zr = newton_fixed(ev, zg, free, want_J=True)
                if zr is None:
                    stats["refine_failures"] += 1
                    zr, Jr = zg, ev.RJ(zg, cols=free)[1]
                else:
                    zr, Jr = zr
                other = 1 - coord
                if zr[other] < -1e-12 or zr[other] > 1 + 1e-12:
                    continue
                along = ds_from_J(ev, zr, Jr, other).real  # along the line: increasing the other parameter
                mult = 1 if static else 2
                jump = int(np.sign(along)) * mult
                omega = 0.0 if static else zr[2] * ev.ws
                book.add(kind, line, float(zr[other]), float(omega), jump, curve_id)


def curve_from_scaled(ev, pts, kind, static, stats, closed=False, branch=None, Js=None, res=None, ds=None):
    """Unscaled Curve with per-point directions and residuals |det Delta(i w)| / S <= 1e-10
    (points failing the check are corrected again or dropped).

    ``Js``: Jacobians of the continuation (directions from them, residuals ``res`` from the
    corrector); ``ds``: (ds/dx, ds/dy) arrays of a closed form.  Otherwise both are evaluated."""
    xs, ys, om, dx, dy, rr = [], [], [], [], [], []
    for q, z in enumerate(pts):
        x, y = ev.xy(z[0], z[1])
        r = ev.residual(x, y, 0.0 if static else z[2] * ev.ws)  # on the family itself
        J = Js[q] if Js is not None else None
        if not r <= BOUNDARY_RTOL:
            evt = ev.true_evaluator()
            zr = newton_fixed(evt, z, [0, 1] if static else [0, 1, 2])
            if zr is not None:
                x, y = ev.xy(zr[0], zr[1])
                r = ev.residual(x, y, 0.0 if static else zr[2] * ev.ws)
            if zr is None or not r <= BOUNDARY_RTOL:
                stats["dropped_points"] += 1
                continue
            z, J = zr, None
            stats["corrected_points"] = stats.get("corrected_points", 0) + 1
        if ds is not None and J is None and r <= BOUNDARY_RTOL and q < len(ds[0]):
            sx, sy = ds[0][q], ds[1][q]
        else:
            if J is None:
                _, J = ev.RJ(z)
            sx, sy = ds_from_J(ev, z, J, 0), ds_from_J(ev, z, J, 1)
        xs.append(x)
        ys.append(y)
        om.append(0.0 if static else z[2] * ev.ws)
        dx.append(int(np.sign(np.real(sx))))
        dy.append(int(np.sign(np.real(sy))))
        rr.append(r)
    if len(xs) < 2:
        return None
    return Curve(np.column_stack([xs, ys, om]), kind, np.array(dx, int), np.array(dy, int),
                 np.array(rr), closed, branch)


def grid_seeds(ny, nx, near, nun, det0, near_real):
    """Seeds (kind, line, i0, pos, omega, static, weak) from sign changes between adjacent cells
    (weak: no change of the unstable count -- the root nearest the axis changed sides or is near
    it without crossing -- so the count needs no curve here)."""
    seeds = []
    for kind in ("h", "v"):
        if kind == "h":
            N1, N2 = near[:, :-1], near[:, 1:]
            C1, C2 = nun[:, :-1], nun[:, 1:]
            D1, D2 = det0[:, :-1], det0[:, 1:]
            nl, na = ny, nx
        else:
            N1, N2 = near[:-1, :].T, near[1:, :].T
            C1, C2 = nun[:-1, :].T, nun[1:, :].T
            D1, D2 = det0[:-1, :].T, det0[1:, :].T
            nl, na = nx, ny
        r1, r2 = N1.real, N2.real
        fin = np.isfinite(r1) & np.isfinite(r2)
        sc = fin & (np.sign(r1) != np.sign(r2))
        cc = (C1 != C2) & (C1 >= 0) & (C2 >= 0)
        for line, i in zip(*np.nonzero(sc | cc)):
            f = abs(r1[line, i]) / (abs(r1[line, i]) + abs(r2[line, i])) if fin[line, i] and sc[line, i] else 0.5
            pos = (i + f) / (na - 1)
            oms = [w for w in (N1[line, i].imag, N2[line, i].imag) if np.isfinite(w)]
            for w in (oms[:1] if sc[line, i] and not cc[line, i] else oms):
                seeds.append((kind, int(line), int(i), pos, float(w), False, not cc[line, i]))
        # tangent approach: |Re| within the local variation of Re along the line, no sign change
        if na >= 3:
            rr = near.real if kind == "h" else near.real.T
            var = np.abs(np.diff(rr, axis=1))
            lv = np.fmax(np.pad(var, ((0, 0), (1, 0)), constant_values=np.nan),
                         np.pad(var, ((0, 0), (0, 1)), constant_values=np.nan))
            ar = np.abs(rr)
            pl = np.pad(ar, ((0, 0), (1, 1)), constant_values=np.inf)
            locmin = (ar <= pl[:, :-2]) & (ar <= pl[:, 2:])
            tg = np.isfinite(rr) & (ar < 0.5 * lv) & locmin
            for line, i in zip(*np.nonzero(tg)):
                ii = min(i, na - 2)
                w = (near if kind == "h" else near.T)[line, i].imag
                seeds.append((kind, int(line), int(ii), i / (na - 1), float(w), False, True))
        sd = np.isfinite(D1) & np.isfinite(D2) & (np.sign(D1) * np.sign(D2) < 0)
        for line, i in zip(*np.nonzero(sd)):
            f = abs(D1[line, i]) / (abs(D1[line, i]) + abs(D2[line, i]))
            seeds.append((kind, int(line), int(i), (i + f) / (na - 1), 0.0, True, False))
    return seeds


def new_stats():
    """Counters of the boundary tracing (reported in ``Chart.diagnostics`` as boundary_*)."""
    return dict(trace_failures=0, refine_failures=0, dropped_points=0, seeds=0, seeds_newton=0,
                seeds_failed=0, curves_from_seeds=0)


def _seed_point(kind, line, pos, w, static, nx, ny, ws):
    """Scaled start point and free coordinates of the Newton solve of a seed on its grid line."""
    v = line / ((ny if kind == "h" else nx) - 1)
    if kind == "h":
        return (np.array([pos, v]) if static else np.array([pos, v, w / ws])), ([0] if static else [0, 2])
    return (np.array([v, pos]) if static else np.array([v, pos, w / ws])), ([1] if static else [1, 2])


def _count_change(nun, kind, line, i0):
    """Change of the unstable count across the edge (second cell minus first), or None when a
    cell is not computed."""
    c1, c2 = (nun[line, i0], nun[line, i0 + 1]) if kind == "h" else (nun[i0, line], nun[i0 + 1, line])
    return None if c1 < 0 or c2 < 0 else int(c2 - c1)


def _explained(book, kind, line, i0, change):
    """The crossings recorded on the edge add up to the change of the count across it."""
    return sum(r[2] for r in book.rec.get((kind, line, i0), ())) == change


def _trace_new(ev, book, curves, zr, kind, line, static, hab, max_curve_steps, stats):
    """Trace the curve through the crossing ``zr`` on a grid line unless the book has it already;
    record its grid crossings.  True when a curve was added."""
    nx, ny = book.nx, book.ny
    if not static:
        zr[2] = abs(zr[2])
        if zr[2] <= 1e-9:
            return False
    other = 0 if kind == "h" else 1
    if zr[other] < 0 or zr[other] > 1:
        return False
    nal = (nx if kind == "h" else ny) - 1
    i2 = int(min(max(math.floor(zr[other] * nal), 0), nal - 1))
    omega = 0.0 if static else zr[2] * ev.ws
    if book.has(kind, line, i2, omega, 1e-6):
        return False
    tr = trace_curve(ev, zr, hab, max_curve_steps, stats)
    if tr is None:
        return False
    pts, Js, rs, closed = tr
    c = curve_from_scaled(ev, pts, "continuation", static, stats, closed=closed, Js=Js, res=rs)
    if c is None:
        return False
    curves.append(c)
    stats["curves_from_seeds"] += 1
    record_crossings(ev, pts, book, len(curves) - 1, stats, static)
    # the seed's own edge must now be recorded; if refinement missed it, record the seed
    if not book.has(kind, line, i2, omega, 1e-6):
        _, Jz = ev.RJ(zr)
        book.add(kind, line, float(zr[other]), float(omega),
                 int(np.sign(ds_from_J(ev, zr, Jz, other).real)) * (1 if static else 2), len(curves) - 1)
    return True


def continue_from_seeds(ev, book, curves, grid, hab, max_curve_steps, stats, closed_form=False, N=20, M=6):
    """Trace by continuation every crossing curve that a grid seed finds and no curve in
    ``curves`` already cuts; appends to ``curves`` and records the grid crossings in ``book``.

    An edge across which the count changes is done once the crossings recorded on it add up to
    the change.  Its seed Newton starts at the frequency of the root nearest the axis in one of
    the two cells, which may be another root than the one that crosses (Newton then converges
    outside the edge); an edge still not explained after it is solved by root continuation
    along the edge (``_edges.edge_crossings``, collocation degree ``N``, ``M`` roots).

    With ``closed_form`` the closed form has enumerated every oscillatory crossing curve in
    (0, omega_bound]: an edge it already cuts (or one next to such an edge) and a weak seed (no
    change of the count) need no continuation; a change of the count that no closed-form curve
    explains is still traced, as a check of the closed form (``closed_form_missed``)."""
    ny, nx = grid["abscissa"].shape
    ws = ev.ws
    nun = grid["n_unstable"]
    seeds = grid_seeds(ny, nx, grid["near"], nun, grid["det0"], grid["near_real"])
    stats["seeds"] = len(seeds)
    solved: set = set()

    counts: dict = {}

    def certified(i, j):
        """The certified unstable count of cell (i, j) (``certify.count_roots``), or None."""
        if (i, j) not in counts:
            counts[(i, j)] = None
            try:
                dde = ev.fam(*ev.xy(i / (nx - 1), j / (ny - 1)))
            except Exception:  # noqa: BLE001 - user code: no certified count here
                return None
            try:
                rc = count_roots(dde, 0.0)
            except ValueError:  # a size limit of the certificate
                return None
            if rc.certified and rc.on_boundary == 0:
                counts[(i, j)] = int(rc)
        return counts[(i, j)]

    def true_change(kind, line, i0, change):
        """The change of the count across an edge from the certified counts of its two cells
        (the grid's where they are not available); a grid count found wrong is counted."""
        ends = ((i0, line), (i0 + 1, line)) if kind == "h" else ((line, i0), (line, i0 + 1))
        c1, c2 = certified(*ends[0]), certified(*ends[1])
        if c1 is None or c2 is None:
            return change
        if c2 - c1 != change:
            stats["edges_grid_count_corrected"] = stats.get("edges_grid_count_corrected", 0) + 1
        return c2 - c1

    def solve_edge(kind, line, i0, change):
        """Root continuation along an edge whose recorded crossings do not add up to ``change``
        -- unless the certified counts of its two cells show that the grid's change is wrong and
        the recorded crossings explain the true one."""
        solved.add((kind, line, i0))
        change = true_change(kind, line, i0, change)
        if _explained(book, kind, line, i0, change):
            return
        for ze, st in edge_crossings(ev, kind, line, i0, nx, ny, N, M, change, stats, newton_fixed):
            _trace_new(ev, book, curves, ze, kind, line, st, hab, max_curve_steps, stats)

    for kind, line, i0, pos, w, static, weak in seeds:
        key = (kind, line, i0)
        change = _count_change(nun, kind, line, i0)
        if change is not None and not weak and _explained(book, kind, line, i0, change):
            continue
        if change is not None and not weak:
            # a change of the grid's count no recorded crossing explains: wrong cell counts (the
            # grid's tracking lost a root) make such edges too -- their Newton would search in vain
            change = true_change(kind, line, i0, change)
            if _explained(book, kind, line, i0, change):
                continue
        if static:
            if book.has(kind, line, i0, 0.0, 1e-12):
                continue
        elif not (change is not None and not weak) and book.has(kind, line, i0, w, 0.25):
            continue
        elif closed_form and (weak or (change is None and book.any_near(kind, line, i0))):
            stats["seeds_skipped_closed_form"] = stats.get("seeds_skipped_closed_form", 0) + 1
            continue
        z, free = _seed_point(kind, line, pos, w, static, nx, ny, ws)
        stats["seeds_newton"] += 1
        zr = newton_fixed(ev, z, free)
        if zr is None:
            stats["seeds_failed"] += 1
        else:
            _trace_new(ev, book, curves, zr, kind, line, static, hab, max_curve_steps, stats)
        # a count change still unexplained, or a crossing recorded on an edge without one (its
        # partner crossing in the other direction is missing): continue the roots along the edge
        if (change is not None and key not in solved and not _explained(book, kind, line, i0, change)
                and (not weak or key in book.rec)):
            solve_edge(kind, line, i0, change)
    # every edge a traced curve cuts: its crossings must add up to the change of the count (a
    # curve running next to another whose jump cancels its own cuts edges without a count change)
    budget = 4 * len(curves) + 8
    for key in list(book.rec):
        if budget <= 0:
            break
        change = _count_change(nun, *key)
        if change is not None and key not in solved and not _explained(book, *key, change):
            budget -= 1
            solve_edge(*key, change)
    if closed_form and stats["curves_from_seeds"]:
        stats["closed_form_missed"] = stats["curves_from_seeds"]
