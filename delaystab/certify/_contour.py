r"""The argument principle along certified contour segments.

A contour is a list of sides (:mod:`._sides`); the walk cuts every side into dyadic segments and
certifies each with a *cone*: a float phase phi_k and a proven half-width beta_k < 76 deg with
arg f(s) in (phi_k - beta_k, phi_k + beta_k) (mod 2 pi) and f(s) != 0 on the segment.  Two
consecutive cones overlap at their common point, so the continuous argument changes between their
centres by the principal value of phi_{k+1} - phi_k (|true change| < 152 deg); summed around the
contour this is exactly 2 pi (closed) or pi (half contour of a real function, from the real axis
to the real axis) times the number of enclosed roots.  At the real end points of a half contour
arg f is exactly 0 or pi, and the end segments' cones (half-width < 76 deg) contain it: the sign
of the cosine of their centre is the sign of f there, no separate evaluation needed.  Only atan2 is trusted to 1e-7 rad per phase (any libm is ~1e-16 accurate); the
rounding to the nearest multiple guards the sum.

All contours of a call are refined together: each round evaluates every pending segment of every
contour in one vectorised floating pass (:meth:`CharFunction.floats`), cuts the failures (into
more pieces when few are left: a round costs more than the pieces), and
hands segments that floating point cannot resolve (its own rounding is as large as |f|) to ball
arithmetic, whose precision grows (53 ... 424 bits) when a ball evaluation is hopeless.  A segment
that fails at the finest width and the highest precision marks a root within rounding of the
contour: the walk reports it (``bad``) instead of guessing.  Known approximate roots (``hints``)
cut the initial segments near them before the first pass, so that a listing's half-plane count
usually needs one round.
"""
from __future__ import annotations

import math

import numpy as np

from ._flint import acb, flint
from .._linalg import UNIT_ROUNDOFF as _U
from ._sides import _FINE, LEVELS, ArcSet, Line, SideSet, anchor_at, pow2_at_least
from ._system import PRECISIONS, CharFunction

_CHUNK = 50_000          # segments per vectorised float call (memory bound)
_FEW = 64                # at most this many failed segments: cut each into _BOOST times more
_BOOST = 4.0             # pieces (a round costs ~0.2 ms whatever its size; pieces ~2 us with the
                         # expansion -- not with the matrix evaluator alone, ~50 us at n = 30)
_HINT_RATIO = 0.35       # initial r sum 1/|m - w| over known approximate roots w


class BudgetExceeded(Exception):
    """The evaluation budget of one call is spent."""


class Budget:
    """Ball evaluations (``used`` <= ``limit``) and float segment evaluations (<= 50 limit)."""

    def __init__(self, limit: int):
        self.limit = int(limit)
        self.used = 0
        self.float_used = 0
        self.float_limit = 50 * int(limit)

    def spend_ball(self, k: int = 1):
        self.used += k
        if self.used > self.limit:
            raise BudgetExceeded

    def spend_float(self, k: int):
        self.float_used += k
        if self.float_used > self.float_limit:
            raise BudgetExceeded


class Contour:
    """Sides in path order; ``half``: the path runs from the real axis to the real axis (the
    count of a real-symmetric region is its argument change / pi)."""

    def __init__(self, sides, half: bool):
        self.sides = list(sides)
        self.half = half


def _float_eval(cf: CharFunction, S, sid, j0, j1, budget, evaluators=None):
    """One vectorised floating pass over segments [j0, j1] of sides ``sid`` of the set ``S``:
    (ok, phase, hopeless, need) arrays."""
    K = sid.size
    budget.spend_float(K)
    jm, mh, dm, r = S.geometry(sid, j0, j1)
    Z, eps, unsafe, Zub = S.exps(sid, jm)
    Ymax = S.max_abs_exps(sid, Zub, r)
    evs = list(cf.floats if evaluators is None else evaluators)
    if K <= _CHUNK and evs:
        # the first evaluator on every segment: no gathers
        ok, phase, hopeless, need = evs[0].float_check(mh, dm, r, Z, eps, Zub, Ymax, unsafe)
        todo = ~ok & hopeless
        if len(evs) == 1 or not todo.any():
            return ok, phase, hopeless, need
        ok, phase, hopeless, need = ok.copy(), phase.copy(), hopeless.copy(), need.copy()
        start = 1
    else:
        ok = np.zeros(K, dtype=bool)
        phase = np.zeros(K)
        hopeless = np.ones(K, dtype=bool)
        need = np.full(K, 2.0)
        todo = np.ones(K, dtype=bool)
        start = 0
    for n_ev, ev in enumerate(evs[start:], start):
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            break
        for a in range(0, idx.size, _CHUNK):
            sl = idx[a:a + _CHUNK]
            o, p, h, nd = ev.float_check(mh[sl], dm[sl], r[sl], Z[sl], eps[sl], Zub[sl],
                                         Ymax[sl], unsafe[sl])
            ok[sl] = o
            phase[sl] = p
            hopeless[sl] = hopeless[sl] & h
            if n_ev == 0:
                need[sl] = nd
        # the next evaluator only where this one was limited by its own rounding: a segment
        # that is merely too long is split instead
        todo &= ~ok & hopeless
    return ok, phase, hopeless, need


def _ball_segment(cf, side, j0, j1, budget, prec_index=0, max_prec=len(PRECISIONS), minw=4):
    """Certify [j0, j1] in balls, bisecting and raising the precision; returns (cones, bad)."""
    cones, bad = [], []
    stack = [(j0, j1, prec_index)]
    while stack:
        a, b, pi = stack.pop()
        budget.spend_ball()
        prec = PRECISIONS[pi]
        with flint.ctx.workprec(prec):
            mid, O = side.ball(a, b)
            ok, ph, hopeless = cf.ball(mid, O, prec)
        if ok:
            cones.append((a, ph))
            continue
        if (hopeless or b - a < minw) and pi + 1 < max_prec:
            stack.append((a, b, pi + 1))
            continue
        if hopeless or b - a < minw:
            bad.append(complex(mid.mid()))
            continue
        c = (a + b) // 2
        stack.append((c, b, pi))
        stack.append((a, c, pi))
    return cones, bad


def _split(sid, j0, j1, need, boost: float = 1.0):
    """Cut failed segments into 2^q equal pieces, 2^q ~ the estimated need (2 .. 8, times
    ``boost`` when few segments are pending: one more round costs more than extra pieces),
    never below the finest width 2."""
    if j0.size == 0:
        return sid, j0, j1
    top = 8.0 * boost
    with np.errstate(invalid="ignore", over="ignore"):
        want = np.clip(np.nan_to_num(need * boost, nan=2.0, posinf=top), 2.0, top)
    width = j1 - j0                   # powers of two
    q = np.minimum(np.ceil(np.log2(want)).astype(np.int64),
                   np.floor(np.log2(width // 2)).astype(np.int64))
    q = np.maximum(q, 1)
    pieces = np.int64(1) << q
    w = width >> q
    rep = np.repeat(np.arange(pieces.size), pieces)
    k = np.arange(rep.size, dtype=np.int64) - (np.cumsum(pieces) - pieces)[rep]
    a = j0[rep] + k * w[rep]
    return sid[rep], a, a + w[rep]


def _presplit(S, sid, j0, j1, hints):
    """Cut initial segments near approximate roots ``hints`` so that r sum_w 1 / |m - w| (a
    first-order estimate of r |f'/f| from the known roots) stays below ~0.35: the pieces the
    first floating pass would otherwise ask for, without a round trip."""
    _, mh, _, r = S.geometry(sid, j0, j1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = r * (1.0 / np.abs(mh[:, None] - hints[None, :])).sum(axis=1)
        want = np.nan_to_num(q / _HINT_RATIO, nan=64.0, posinf=64.0)
    cut = want > 1.0
    if not cut.any():
        return sid, j0, j1
    s2, a2, b2 = _split(sid[cut], j0[cut], j1[cut], want[cut] / 8.0, 8.0)
    keep = ~cut
    return (np.concatenate([sid[keep], s2]), np.concatenate([j0[keep], a2]),
            np.concatenate([j1[keep], b2]))


def walk(cf: CharFunction, contours, budget, use_float: bool = True, quick: bool = False,
         ball: bool = True, hints=None):
    """Certified argument changes of several contours: list of (ok, total, bad) per contour.

    ``total`` is the argument change in radians (a multiple of 2 pi, or of pi for half
    contours, when ok); ``bad`` lists (side index, approximate point) where the contour passes
    within rounding of a root.  ``quick``: give up earlier on a segment (widths down to 2^-24 of a
    side, ball arithmetic up to 106 bits) -- for small boxes that can simply be moved;
    ``ball=False``: floating pass only (a segment it cannot certify is reported bad);
    ``hints``: approximate roots (both of a conjugate pair), to cut the initial segments near
    them (a heuristic: any tiling is certified alike).
    """
    minw = 1 << (LEVELS - 24) if quick else 4
    max_prec = 2 if quick else len(PRECISIONS)
    evaluators = cf.floats
    nsides = [len(c.sides) for c in contours]
    first = np.concatenate([[0], np.cumsum(nsides)])
    sides = [s for c in contours for s in c.sides]
    owner = np.repeat(np.arange(len(contours)), nsides)
    n0 = np.array([s.n0 for s in sides], dtype=np.int64)
    sid = np.repeat(np.arange(len(sides)), n0)
    j0 = np.concatenate([np.arange(k, dtype=np.int64) for k in n0]) << LEVELS
    j1 = j0 + (np.int64(1) << LEVELS)
    acc_s, acc_a, acc_p = [], [], []
    to_ball = []
    if use_float:
        S = SideSet(sides) if all(isinstance(s, Line) for s in sides) else ArcSet(sides)
        if hints is not None and len(hints) and isinstance(S, SideSet):
            sid, j0, j1 = _presplit(S, sid, j0, j1, np.asarray(hints, dtype=complex))
        while sid.size:
            ok, ph, hopeless, need = _float_eval(cf, S, sid, j0, j1, budget, evaluators)
            acc_s.append(sid[ok])
            acc_a.append(j0[ok])
            acc_p.append(ph[ok])
            if ok.all():
                break
            fail = ~ok
            # floating point is out of its depth where the predicted piece would be narrower
            # than the finest width (a high multiplicity, an ill-conditioned cluster): those go
            # to ball arithmetic at once instead of being split without end
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                hopeless = hopeless | ~((j1 - j0).astype(float) / np.maximum(need, 1.0)
                                        >= 2.0 * minw)
            split = fail & ~hopeless & (j1 - j0 >= 2 * minw)
            rest = fail & ~split
            if rest.any():
                to_ball.extend(zip(sid[rest].tolist(), j0[rest].tolist(), j1[rest].tolist()))
            nsplit = int(np.count_nonzero(split))
            cheap = cf.expansion is not None
            sid, j0, j1 = _split(sid[split], j0[split], j1[split], need[split],
                                 _BOOST if cheap and nsplit <= _FEW else 1.0)
    else:
        to_ball = list(zip(sid.tolist(), j0.tolist(), j1.tolist()))
    bad = [[] for _ in contours]
    ball_s, ball_a, ball_p = [], [], []
    for k, a, b in to_ball:
        side = sides[k]
        if ball:
            cs, bd = _ball_segment(cf, side, a, b, budget, max_prec=max_prec, minw=minw)
        else:
            cs, bd = [], [side.points(np.array([(a + b) // 2]))[0]]
        for aa, ph in cs:
            ball_s.append(k)
            ball_a.append(aa)
            ball_p.append(ph)
        bad[owner[k]].extend((k - first[owner[k]], z) for z in bd)
    if ball_s:
        acc_s.append(np.array(ball_s, dtype=np.int64))
        acc_a.append(np.array(ball_a, dtype=np.int64))
        acc_p.append(np.array(ball_p, dtype=float))
    cs = np.concatenate(acc_s) if acc_s else np.zeros(0, np.int64)
    ca = np.concatenate(acc_a) if acc_a else np.zeros(0, np.int64)
    cp = np.concatenate(acc_p) if acc_p else np.zeros(0)
    order = np.lexsort((ca, cs))
    cs, cp = cs[order], cp[order]
    bounds = np.searchsorted(cs, first)
    out = []
    for ci, c in enumerate(contours):
        if bad[ci]:
            out.append((False, math.nan, bad[ci]))
            continue
        phases = cp[bounds[ci]:bounds[ci + 1]]
        if c.half:
            # f is real on the axis, so arg f is 0 or pi at the end points; the end segments'
            # cones (half-width < 76 deg, centred within 1e-7 rad) contain it: the sign of the
            # cosine of their centre is the sign of f there
            s0 = 0.0 if math.cos(phases[0]) > 0 else math.pi
            s1 = 0.0 if math.cos(phases[-1]) > 0 else math.pi
            phases = np.concatenate([[s0], phases, [s1]])
        else:
            phases = np.concatenate([phases, phases[:1]])
        d = np.diff(phases)
        d = (d + math.pi) % (2 * math.pi) - math.pi
        out.append((True, float(np.sum(d)), []))
    return out


def count_from_total(total: float, half: bool):
    """(count, ok): total / pi (half) or / 2 pi rounded, ok when within 0.25 of an integer."""
    q = total / (math.pi if half else 2 * math.pi)
    k = int(round(q))
    return k, abs(q - k) <= 0.25


def rectangle_sides(cf, x0, x1, y0, y1, *, half: bool, n0=None):
    """Sides of the rectangle [x0, x1] x [y0, y1], counter-clockwise (``half``: y0 = 0 and the
    path starts at (x1, 0) and ends at (x0, 0), the real-axis edge left out).  Small rectangles
    take their corner exponentials from one ball evaluation at the centre."""
    tau = cf.tau_single
    H = y1 - y0
    W = x1 - x0

    def nv(L):
        return n0 or pow2_at_least(4 + math.ceil(L * tau / math.pi))

    def nh(L):
        return n0 or pow2_at_least(4 + math.ceil(min(0.5 * L * tau, 1e6)))
    c = [complex(x1, y0), complex(x1, y1), complex(x0, y1), complex(x0, y0)]
    hmax = max((float(h.upper()) for h in cf.base_arb), default=0.0)
    centre = complex(0.5 * (x0 + x1), 0.5 * (y0 + y1))
    anchor = anchor_at(centre, cf.base_arb) if hmax * (W + H) <= 2 * _FINE else None
    sides = [Line(c[0], c[1], nv(H), cf.base_arb, anchor),
             Line(c[1], c[2], nh(W), cf.base_arb, anchor),
             Line(c[2], c[3], nv(H), cf.base_arb, anchor)]
    if not half:
        sides.append(Line(c[3], c[0], nh(W), cf.base_arb, anchor))
    return sides


__all__ = ["Budget", "BudgetExceeded", "Contour", "walk", "count_from_total", "rectangle_sides",
           "acb"]
