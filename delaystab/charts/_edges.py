r"""Crossings on one grid edge, found by root continuation along it.

A grid edge between two adjacent cells across which the unstable count changes holds a crossing
point: a root on the imaginary axis at some parameter value on the edge and some frequency.  The
seed Newton of ``_boundaries`` starts at the frequency of the root nearest the axis in one of the
two cells; where roots move fast with the parameters (two delays, a delay on a fast valve state) that
is another root than the one that crosses, and Newton converges to a crossing outside the edge --
the edge's own curve is then never traced and two regions with different counts merge.

Here the rightmost roots of the edge's first cell (collocation and Newton polish) are continued
along the edge to the second cell in steps short enough that no root jumps to another (the jump
limit of ``_tracking``, halved until every root converges and stays distinct); a root whose real
part changes sign between two steps brackets a crossing, which is then solved exactly on the edge
(Newton in (position, omega), the bracket bisected first if Newton leaves it).  Roots are also
continued backwards from the second cell when the forward tally does not reproduce the change of
the count.
"""
from __future__ import annotations

import numpy as np

from ._family import row_T
from ._tracking import colloc_cells, track_newton

_MAX_HALVINGS = 12   # a step is halved at most this often before a root is given up
_BISECTIONS = 30     # bisection steps of a bracket whose Newton solve left it


def _edge_geometry(kind, line, i0, nx, ny):
    """(u0, u1, v, other): the edge runs over u in [u0, u1] of the scaled coordinate ``other``
    (0 = a for 'h' edges, 1 = b for 'v' edges) at the fixed scaled coordinate v."""
    nal = (nx if kind == "h" else ny) - 1
    nl = (ny if kind == "h" else nx) - 1
    return i0 / nal, (i0 + 1) / nal, line / nl, (0 if kind == "h" else 1)


def _point(u, v, other):
    return (u, v) if other == 0 else (v, u)


def _polish(ev, ab, lam):
    """Newton from ``lam`` on the system at scaled ``ab``: (roots, converged within the jump limit)."""
    sy = ev.system(*ab)
    if getattr(sy, "A0", None) is None:  # the family failed there
        return lam, np.zeros(lam.shape, bool)
    T = row_T(sy.A0[None], np.asarray(sy.taus)[None], sy.As[None])
    return track_newton(*T, np.zeros(lam.size, int), lam)


def _distinct(lam, ok):
    """False where a converged root coincides with another converged one (a jump)."""
    out = ok.copy()
    idx = np.flatnonzero(ok)
    for q, k in enumerate(idx):
        d = np.abs(lam[idx[q + 1:]] - lam[k])
        if np.any(d <= 1e-7 * (1.0 + abs(lam[k]))):
            out[k] = False
            out[idx[q + 1:][d <= 1e-7 * (1.0 + abs(lam[k]))]] = False
    return out


def continue_roots(ev, v, other, ua, ub, lam, stats):
    """Continue the roots ``lam`` (upper half-plane) from u = ua to ub along the edge.

    Returns (us, path): the accepted positions and a (len(us), K) array of the roots there (NaN
    where a root was given up)."""
    lam = np.array(lam, complex)
    us, path = [ua], [lam.copy()]
    u, h = ua, (ub - ua) / 4.0
    hmin = abs(ub - ua) * 2.0 ** -_MAX_HALVINGS
    prev = None
    while (ub - u) * np.sign(ub - ua) > 0:
        h = np.sign(ub - ua) * min(abs(h), abs(ub - u))
        live = np.isfinite(lam)
        pred = lam if prev is None else lam + (lam - prev[0]) * (h / prev[1])
        pred = np.where(np.isfinite(pred), pred, lam)
        new, ok = _polish(ev, _point(u + h, v, other), np.where(live, pred, np.nan))
        ok = _distinct(new, ok & live)
        if np.all(ok[live]) or abs(h) <= hmin:
            given_up = live & ~ok
            stats["edge_roots_lost"] = stats.get("edge_roots_lost", 0) + int(given_up.sum())
            new = np.where(ok, new, np.nan)
            new = np.where(new.imag < 0, np.conj(new), new)
            prev = (lam, h)
            u, lam = u + h, new
            us.append(u)
            path.append(lam.copy())
            h *= 2.0
        else:
            h *= 0.5
    return np.array(us), np.array(path)


def _solve_in_bracket(ev, v, other, ua, ub, la, lb, static, newton_fixed):
    """The crossing of a root whose real part changes sign from ``la`` (at ua) to ``lb`` (at ub),
    solved exactly on the edge; None when it cannot be."""
    lo, hi = min(ua, ub), max(ua, ub)
    for _ in range(_BISECTIONS + 1):
        t = la.real / (la.real - lb.real) if la.real != lb.real else 0.5
        uc = ua + t * (ub - ua)
        lc = la + t * (lb - la)
        z = np.array([*_point(uc, v, other)] if static else [*_point(uc, v, other), abs(lc.imag) / ev.ws])
        free = [other] if static else [other, 2]
        zr = newton_fixed(ev, z, free)
        if zr is not None and lo - 1e-12 <= zr[other] <= hi + 1e-12 and (static or zr[2] > 1e-9):
            return zr
        # bisect the bracket on the continued root's real part
        um = 0.5 * (ua + ub)
        lm, ok = _polish(ev, _point(um, v, other), np.array([0.5 * (la + lb)]))
        if not ok[0]:
            return None
        lm = lm[0] if lm[0].imag >= 0 else np.conj(lm[0])
        if np.sign(lm.real) == np.sign(la.real):
            ua, la = um, lm
        else:
            ub, lb = um, lm
        lo, hi = min(ua, ub), max(ua, ub)
    return None


def edge_crossings(ev, kind, line, i0, nx, ny, N, M, want, stats, newton_fixed):
    """Crossing points on the grid edge (kind, line, i0) found by root continuation.

    Parameters
    ----------
    ev : _boundaries.Evaluator
    kind, line, i0 : str, int, int
        The edge (``_boundaries.EdgeBook`` convention).
    nx, ny : int
        Grid size.
    N, M : int
        Collocation degree and number of roots of the grid.
    want : int
        Change of the unstable count across the edge (second cell minus first).
    newton_fixed : callable
        ``_boundaries.newton_fixed`` (Newton on a grid line).

    Returns
    -------
    list of (z, static)
        Scaled crossing points (a, b, omega / ws) or, for a real root through s = 0, (a, b).
    """
    u0, u1, v, other = _edge_geometry(kind, line, i0, nx, ny)
    stats["edges_continued"] = stats.get("edges_continued", 0) + 1
    found: list = []
    tally = 0
    for ua, ub in ((u0, u1), (u1, u0)):
        sy = ev.system(*_point(ua, v, other))
        if getattr(sy, "A0", None) is None:
            continue
        roots = colloc_cells(sy.A0[None], np.asarray(sy.taus)[None], sy.As[None], [0], max(N, 20), M,
                             extra=2 * M)[0]
        roots = roots[np.isfinite(roots)]
        if not roots.size:
            continue
        us, path = continue_roots(ev, v, other, ua, ub, roots, stats)
        found_here, tally = [], 0
        for k in range(path.shape[1]):
            re = path[:, k].real
            for q in range(len(us) - 1):
                a_, b_ = path[q, k], path[q + 1, k]
                if not (np.isfinite(a_) and np.isfinite(b_)) or np.sign(a_.real) == np.sign(b_.real):
                    continue
                static = a_.imag == 0 and b_.imag == 0
                zr = _solve_in_bracket(ev, v, other, us[q], us[q + 1], a_, b_, static, newton_fixed)
                # the count rises along the direction of continuation where Re goes - -> +
                step = (1 if static else 2) * (1 if re[q + 1] > re[q] else -1)
                tally += step if ub > ua else -step
                if zr is not None:
                    found_here.append((zr, static))
                else:
                    stats["edge_solve_failures"] = stats.get("edge_solve_failures", 0) + 1
        found.extend(found_here)
        if tally == want:
            break
    if tally != want:
        stats["edges_unexplained"] = stats.get("edges_unexplained", 0) + 1
    return found
