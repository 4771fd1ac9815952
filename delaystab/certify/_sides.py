r"""Contour sides with exactly known points and rigorously enclosed exponentials.

A side runs from a corner P to a corner Q (floats, so the corners are exact numbers); its points
are the exact numbers p_j = P + (Q - P) j / den, j = 0..den, den = n0 2^LEVELS with n0 a power of
two, so bisection never leaves the grid.  The floating pass needs, at many such points, the
exponentials z_k(p) = exp(-h_k p) of the base delays h_k with a *proven* relative error, without
trusting the accuracy of a libm:

    z_k(p_j) = z_k(P) * prod_{coarse bits l of j} b_{k,l} * exp(-h_k (Q - P) j_fine / den),

where z_k(P) and the coarse factors b_{k,l} = exp(-h_k (Q - P) 2^l / den) are computed once per side
in ball arithmetic (python-flint), and the fine factor has |argument| <= 2^-6 and is a degree-7
Taylor polynomial evaluated in floating point (truncation < 2^-60, rounding bounded below).  Every
product of floats adds at most 3 u relative error (complex multiplication: sqrt(5) u, Brent,
Percival & Zimmermann 2007), so one relative bound ``eps`` covers all points of a side.
Magnitudes are carried as (mantissa, exponent) pairs, so that e^{+-h x} over long horizontal sides
does not overflow in intermediate products; a point whose exponential leaves [2^-900, 2^900] is
flagged *unsafe* and left to ball arithmetic.

:class:`SideSet` evaluates many points of many sides and all delays at once: the coarse factors
are multiplied in per 4-bit digit of j >> s from tables of their products (each table entry's
bound: its factors' bounds + 3u per product), computed only for the digits some point uses; two
vertical sides with the same grid, one run downwards, share their factors (complex conjugates:
the delays are real).
"""
from __future__ import annotations

import math

import numpy as np

from .._linalg import UNIT_ROUNDOFF as _U
from ._flint import abs_ub, acb, arb

LEVELS = 40              # dyadic levels below the initial grid (min width ~ 1e-12 of a side)
_FINE = 2.0 ** -6        # |argument| of the Taylor factor
_TAYLOR = 8              # terms: |w|^8/8! e^|w| < 2^-63 for |w| <= 2^-6
_SAFE_EXP = 900          # |log2 z| beyond this is left to ball arithmetic
_LN2 = arb(2).log()      # a ball containing ln 2 (valid at any working precision)
_ROWS = 1 << 16          # (points x delays x digits) per vectorised block of the coarse product
_DIGIT = 4               # bits per digit of the coarse product's tables
_MASK = (1 << _DIGIT) - 1


def _to_float(z) -> tuple[complex, float]:
    """(float midpoint, bound of |z - midpoint| / |midpoint|) of an acb ball; (nan, inf) if huge."""
    mid = complex(z.mid())
    if not (math.isfinite(mid.real) and math.isfinite(mid.imag)) or mid == 0:
        return complex("nan"), math.inf
    rad = float(z.rad().upper())
    # rad bounds the distance of the exact value from the (binary) midpoint of the ball; the
    # float conversion of that midpoint adds at most sqrt(2) u |mid|
    rel = (math.nextafter(rad, math.inf) / abs(mid)) * (1.0 + 4 * _U) + 2.0 * _U
    return mid, rel


def _scaled(w, log2_estimate: float):
    """exp(w) (w an acb ball) as (mantissa, exponent, relative error): exp(w) ~ mantissa 2^exponent,
    the exponent chosen from a float estimate of log2 |exp(w)| so that huge and tiny values stay
    representable."""
    if not math.isfinite(log2_estimate) or abs(log2_estimate) > 1e6:
        return complex("nan"), 0, math.inf      # far outside any double: ball arithmetic only
    E = int(round(log2_estimate))
    mant, rel = _to_float((w - E * _LN2).exp())
    return mant, E, rel


def anchor_at(c: complex, delays):
    """exp(-h_k c) in ball arithmetic at a point c (an anchor for nearby corners)."""
    vals = []
    cb = acb(c.real, c.imag)
    for h in delays:
        vals.append(_scaled(-(h * cb), -float(h.mid()) * c.real / math.log(2.0)))
    return (complex(c), vals)


def _from_anchor(anchor, k, h, P):
    """exp(-h P) = exp(-h c) exp(-h (P - c)) with the second factor a Taylor polynomial in
    floating point (|h (P - c)| <= 2^-6): (mantissa, exponent, relative error)."""
    c, vals = anchor
    z, E, e = vals[k]
    if not math.isfinite(e):
        return z, E, e
    hm = float(h.mid())
    w = -hm * (P - c)
    acc = 1.0 + 0j
    for q in range(_TAYLOR - 1, 0, -1):
        acc = 1.0 + acc * w / q
    # P - c rounds (u), h (mid vs ball: rad), Horner and truncation as in SideSet.exps
    dh = float(h.rad().upper()) + _U * abs(hm)
    err = e + 6 * _TAYLOR * _U + 2.0 ** -60 + 4 * _U * _FINE + dh * abs(P - c) * 1.02 + 3 * _U
    return z * acc, E, err


def _normalise(m: np.ndarray, e: np.ndarray):
    """Rescale complex mantissas to max(|re|, |im|) in [0.5, 1) by exact powers of two."""
    big = np.maximum(np.abs(m.real), np.abs(m.imag))
    _, k = np.frexp(np.where(big > 0, big, 1.0))
    return np.ldexp(m.real, -k) + 1j * np.ldexp(m.imag, -k), e + k


class Line:
    """Axis-parallel side from P to Q with ``n0`` (a power of two) initial segments.

    Parameters
    ----------
    P, Q : complex
        Corners (float coordinates: exact numbers); P -> Q is horizontal or vertical.
    n0 : int
        Initial number of segments, a power of two.
    delays : sequence of arb
        Exact base delays h_k (balls that contain them).
    """

    def __init__(self, P, Q, n0: int, delays, anchor=None):
        P, Q = complex(P), complex(Q)
        if not (P.real == Q.real or P.imag == Q.imag) or P == Q:
            raise ValueError("a side must be a non-degenerate axis-parallel segment")
        if n0 < 1 or n0 & (n0 - 1):
            raise ValueError("n0 must be a power of two")
        self.P, self.Q, self.n0 = P, Q, int(n0)
        self.vertical = P.real == Q.real
        self.den = self.n0 << LEVELS
        D = Q - P                                     # float difference (may be rounded)
        self.D = D
        self.length = abs(D.real + D.imag) * (1.0 + 4 * _U)     # upper bound of |Q - P|
        # |p_hat - p| for p_hat = P + D t computed in floats (t exact, D rounded)
        self.dp = 4.0 * _U * (abs(P) + abs(D)) * (1.0 + 8 * _U)
        self.delays = list(delays)
        m = len(self.delays)
        self._dQ = None
        self.zP = np.empty(m, dtype=complex)
        self.eP = np.empty(m, dtype=np.int64)
        self.epsP = np.empty(m)
        hub = [float(h.upper()) * (1.0 + 4 * _U) for h in self.delays]
        for k, h in enumerate(self.delays):
            if anchor is not None and hub[k] * abs(P - anchor[0]) * (1 + 4 * _U) <= _FINE:
                self.zP[k], self.eP[k], self.epsP[k] = _from_anchor(anchor, k, h, P)
            else:
                est = -float(h.mid()) * P.real / math.log(2.0)
                self.zP[k], self.eP[k], self.epsP[k] = _scaled(-(h * acb(P.real, P.imag)), est)
        # fine bits: |h (Q - P)| 2^s / den <= 2^-6, coarse factors above (computed on demand)
        self.s = np.empty(m, dtype=np.int64)
        self._coarse: list[dict] = [dict() for _ in range(m)]
        self._steps = None
        top = LEVELS + int(math.log2(self.n0)) + 1
        for k in range(m):
            mag = hub[k] * self.length
            q = self.den * _FINE / mag if mag > 0 else math.inf
            if not math.isfinite(q):
                self.s[k] = top
            else:   # 2^s / den * mag <= 2^-6  <=>  s <= log2(den 2^-6 / mag)
                self.s[k] = max(0, min(int(math.floor(math.log2(q))), top))

    @property
    def dQ(self):
        """Q - P exactly, as a ball."""
        if self._dQ is None:
            if self.vertical:
                self._dQ = acb(0, arb(self.Q.imag) - arb(self.P.imag))
            else:
                self._dQ = acb(arb(self.Q.real) - arb(self.P.real), 0)
        return self._dQ

    # -- geometry --------------------------------------------------------------------------
    def points(self, j) -> np.ndarray:
        """Float approximations p_hat of the exact points p_j (|p_hat - p| <= ``self.dp``)."""
        t = np.asarray(j, dtype=np.float64) / float(self.den)   # exact: den a power of two
        return self.P + self.D * t

    def half_length(self, j0, j1) -> np.ndarray:
        """Upper bound of half the length of the segments [p_j0, p_j1]."""
        return 0.5 * self.length * (np.asarray(j1, float) - np.asarray(j0, float)) / self.den \
            * (1.0 + 4 * _U)

    def ball(self, j0: int, j1: int):
        """(midpoint ball, offset ball O) with the exact segment inside mid + O (current precision)."""
        jm = j0 + j1                      # midpoint = P + (Q - P) jm / (2 den)
        num = arb(jm) / arb(2 * self.den)
        mid = acb(self.P.real, self.P.imag) + self.dQ * num
        half = arb(j1 - j0) / arb(2 * self.den) * abs(self.dQ)
        r = float(half.upper())
        O = acb(0, arb(0, r)) if self.vertical else acb(arb(0, r), 0)
        return mid, O

    # -- exponentials ------------------------------------------------------------------------
    def _factor(self, k: int, level: int):
        """exp(-h_k (Q - P) 2^level / den) as (mantissa, exponent, relative error), cached."""
        cache = self._coarse[k]
        v = cache.get(level)
        if v is None:
            if self._steps is None:
                den = arb(self.den)
                self._steps = [-(h * self.dQ) / den for h in self.delays]
            # the step ball times an exact power of two
            w = self._steps[k] * (1 << level)
            est = -float(self.delays[k].mid()) * self.D.real * 2.0 ** level / self.den \
                / math.log(2.0)
            v = _scaled(w, est)
            cache[level] = v
        return v

    def exps(self, j):
        """z_k(p_j) for all delays: (Z, eps, unsafe, Zub) (see :meth:`SideSet.exps`)."""
        j = np.asarray(j, dtype=np.int64)
        Z, eps, unsafe, Zub = SideSet([self]).exps(np.zeros(j.shape, np.int64), j)
        return Z, eps.max(axis=0) if eps.size else np.zeros(len(self.delays)), unsafe, Zub

    def max_abs_exps(self, Zub, r):
        """Upper bounds of max |z_k(s)| over the segments of half-length r centred at the points
        with bounds Zub: |z_k| is constant on vertical sides and varies by e^{h_k r} on
        horizontal ones (e^x <= 1 + 2x for 0 <= x <= 1; wider segments get inf)."""
        if self.vertical:
            return Zub
        h = np.array([float(d.upper()) for d in self.delays])
        x = np.asarray(r)[..., None] * h * (1.0 + 4 * _U)
        grow = np.where(x <= 1.0, 1.0 + 2.0 * x, math.inf)
        return Zub * grow * (1.0 + 4 * _U)


class SideSet:
    """The sides of one walk as arrays: points and exponentials of many segments of many sides
    and all delays in one vectorised pass (coarse factors from per-digit product tables).

    Parameters
    ----------
    sides : list of Line
        The sides (all with the same delays).
    """

    def __init__(self, sides):
        self.sides = list(sides)
        self.P = np.array([s.P for s in self.sides], dtype=complex)
        self.D = np.array([s.D for s in self.sides], dtype=complex)
        self.den = np.array([s.den for s in self.sides], dtype=np.int64)
        self.dp = np.array([s.dp for s in self.sides])
        self.length = np.array([s.length for s in self.sides])
        self.vertical = np.array([s.vertical for s in self.sides], dtype=bool)
        self.m = len(self.sides[0].delays) if self.sides else 0
        delays = self.sides[0].delays if self.sides else []
        ns = len(self.sides)
        self.zP = np.array([s.zP for s in self.sides], dtype=complex).reshape(ns, self.m)
        self.eP = np.array([s.eP for s in self.sides], dtype=np.int64).reshape(ns, self.m)
        self.epsP = np.array([s.epsP for s in self.sides], dtype=float).reshape(ns, self.m)
        self.s = np.array([s.s for s in self.sides], dtype=np.int64).reshape(ns, self.m)
        self.h = np.array([float(d.mid()) for d in delays])
        self.hub = np.array([float(d.upper()) for d in delays]) * (1.0 + 4 * _U)
        self.dh = np.array([float(d.rad().upper()) for d in delays]) + _U * np.abs(self.h)
        self.absD = np.abs(self.D.real) + np.abs(self.D.imag)
        m = self.m
        # per (side, delay): the normalised exponential at P, its error (inf: unsafe)
        self._zm, self._ze = _normalise(self.zP, self.eP)
        self._uP = ~np.isfinite(self.epsP)
        self._e0 = np.where(self._uP, 0.0, self.epsP)
        # the fine factor's argument -h_k (Q - P) (per unit of lo / den) and its error bound:
        # Horner rounding <= 2 TAYLOR * 3u relative (|w| small, all partial sums ~ 1),
        # truncation < 2^-60, the rounded argument (h, D: 3u relative) changes exp(w) by
        # <= 3u |w| e^|w|, the ball delay h differs from its float midpoint by dh
        self._w = -(self.h[None, :] * self.D[:, None])
        self._efine = (6 * _TAYLOR * _U + 2.0 ** -60 + 4 * _U * _FINE + 3 * _U
                       + self.dh[None, :] * self.absD[:, None] * 1.02)
        # coarse factors b_{k, s + l} by (side, delay, l), filled on demand, and their products
        # over 4-bit digits of j >> s: tables (side, delay, digit group, 16)
        L = max((int(d) >> int(q)).bit_length() for d, row in zip(self.den, self.s)
                for q in row) if ns and m else 0
        G = -(-L // _DIGIT)
        self._L, self._G = L, G
        self._bm = np.ones((ns, m, G * _DIGIT), dtype=complex)
        self._be = np.zeros((ns, m, G * _DIGIT), dtype=np.int64)
        self._berr = np.full((ns, m, G * _DIGIT), 3 * _U)
        self._bbad = np.zeros((ns, m, G * _DIGIT), dtype=bool)
        self._tm = np.ones((ns, m, G, 1 << _DIGIT), dtype=complex)
        self._te = np.zeros((ns, m, G, 1 << _DIGIT), dtype=np.int64)
        self._terr = np.zeros((ns, m, G, 1 << _DIGIT))
        self._tbad = np.zeros((ns, m, G, 1 << _DIGIT), dtype=bool)
        self._have = np.zeros((ns, m), dtype=np.int64)
        self._src = self._twins()

    def _twins(self):
        """Sides whose coarse factors are those of an earlier side: the same end coordinates
        along the side and grid (identical factors), or a vertical side run the other way
        (complex conjugates)."""
        seen, src = {}, {}
        for i, sd in enumerate(self.sides):
            ab = (sd.P.imag, sd.Q.imag) if sd.vertical else (sd.P.real, sd.Q.real)
            key = (sd.vertical, int(sd.den), tuple(self.s[i].tolist()))
            if (key, ab) in seen:
                src[i] = (seen[(key, ab)], False)
            elif sd.vertical and (key, ab[::-1]) in seen:
                src[i] = (seen[(key, ab[::-1])], True)
            else:
                seen[(key, ab)] = i
        return src

    def geometry(self, sid, j0, j1):
        """(midpoints p_hat, |p_hat - p| bounds, half-length bounds) of segments [j0, j1]."""
        jm = (j0 + j1) // 2
        den = self.den[sid].astype(np.float64)
        mh = self.P[sid] + self.D[sid] * (jm.astype(np.float64) / den)
        r = 0.5 * self.length[sid] * ((j1 - j0).astype(np.float64) / den) * (1.0 + 4 * _U)
        return jm, mh, self.dp[sid], r

    def _fill(self, sid, hi):
        """Compute (ball arithmetic, once) the coarse factors that the bits of ``hi`` use, and
        the digit tables of the (side, delay) pairs that got new factors."""
        need = np.zeros(self._have.shape, dtype=np.int64)
        np.bitwise_or.at(need, sid, hi)
        miss = need & ~self._have
        if not miss.any():
            return
        rs, ks = np.nonzero(miss)
        for side, k in zip(rs.tolist(), ks.tolist()):
            bits, l = int(miss[side, k]), 0
            line, s0 = self.sides[side], int(self.s[side, k])
            twin, conj = self._src.get(side, (None, False))
            while bits:
                if bits & 1:
                    if twin is None:
                        b, eb_exp, eb = line._factor(k, s0 + l)
                    else:        # exp(-h conj(D) t) = conj(exp(-h D t)) for real h
                        b, eb_exp, eb = self.sides[twin]._factor(k, s0 + l)
                        b = b.conjugate() if conj else b
                    if math.isfinite(eb):
                        self._bm[side, k, l] = b
                        self._be[side, k, l] = eb_exp
                        self._berr[side, k, l] = eb + 3 * _U      # and the product's rounding
                    else:
                        self._bbad[side, k, l] = True
                bits >>= 1
                l += 1
        self._have |= miss
        # digit tables: entry d = product of the factors of the set bits of d (each product of
        # floats <= sqrt(5) u, in the factors' 3u), plus 3u for multiplying it in
        R, G = rs.size, self._G
        bm = self._bm[rs, ks].reshape(R, G, _DIGIT)
        be = self._be[rs, ks].reshape(R, G, _DIGIT)
        br = self._berr[rs, ks].reshape(R, G, _DIGIT)
        bb = self._bbad[rs, ks].reshape(R, G, _DIGIT)
        T = np.ones((R, G, 1 << _DIGIT), dtype=complex)
        E = np.zeros((R, G, 1 << _DIGIT), dtype=np.int64)
        Er = np.zeros((R, G, 1 << _DIGIT))
        Bd = np.zeros((R, G, 1 << _DIGIT), dtype=bool)
        for i in range(_DIGIT):
            w = 1 << i
            T[:, :, w:2 * w] = T[:, :, :w] * bm[:, :, i, None]
            E[:, :, w:2 * w] = E[:, :, :w] + be[:, :, i, None]
            Er[:, :, w:2 * w] = Er[:, :, :w] + br[:, :, i, None]
            Bd[:, :, w:2 * w] = Bd[:, :, :w] | bb[:, :, i, None]
        Er[:, :, 1:] += 3 * _U
        self._tm[rs, ks], self._te[rs, ks], self._terr[rs, ks], self._tbad[rs, ks] = T, E, Er, Bd

    def exps(self, sid, j):
        """z_k(p_j) = exp(-h_k p_j) at grid points j of sides sid: (Z, eps, unsafe, Zub).

        |Z - z| <= eps |Z| (eps (K, m)), except where |z| < 2^-900: there Z = 0 and only
        |z| <= Zub holds; ``unsafe`` flags points beyond 2^900 (left to ball arithmetic).
        All sides and delays at once: z_k(P) times the coarse factors of the set bits of
        j >> s_k (a product over a (points, delays, levels) block) times the fine factor.
        """
        K, m = j.shape[0], self.m
        if m == 0:
            return (np.ones((K, 0), complex), np.zeros((K, 0)), np.zeros(K, dtype=bool),
                    np.ones((K, 0)))
        s = self.s[sid]
        hi = j[:, None] >> s
        lo = j[:, None] - (hi << s)
        mant = self._zm[sid]
        ex = self._ze[sid]
        e = self._e0[sid]
        unsafe = self._uP[sid].any(axis=1)
        top = int(hi.max()).bit_length() if K else 0
        if top:
            self._fill(sid, hi)
            G = -(-top // _DIGIT)
            shifts = _DIGIT * np.arange(G, dtype=np.int64)
            # flat table index ((side m + k) G_all + g) 16 + digit
            base = (sid[:, None] * m + np.arange(m)) * (self._G << _DIGIT)
            offs = np.arange(G, dtype=np.int64) << _DIGIT
            tm, te = self._tm.reshape(-1), self._te.reshape(-1)
            tr, tb = self._terr.reshape(-1), self._tbad.reshape(-1)
            rows = max(1, _ROWS // (m * G))
            for a in range(0, K, rows):
                sl = slice(a, a + rows)
                idx = (base[sl, :, None] + offs) + ((hi[sl, :, None] >> shifts) & _MASK)
                mant[sl] *= tm[idx].prod(axis=2)
                ex[sl] += te[idx].sum(axis=2)
                e[sl] += tr[idx].sum(axis=2)
                unsafe[sl] |= tb[idx].any(axis=(1, 2))
        # fine factor: Taylor polynomial of exp(w), w = -h (Q - P) lo / den, |w| <= 2^-6
        w = self._w[sid] * (lo.astype(np.float64) / self.den[sid].astype(np.float64)[:, None])
        acc = np.ones(w.shape, dtype=complex)
        for q in range(_TAYLOR - 1, 0, -1):    # Horner: 1 + w (1 + w/2 (1 + w/3 ...))
            acc = 1.0 + acc * w / q
        mant = mant * acc                       # exact where lo = 0 (acc = 1)
        e = e + np.where(lo != 0, self._efine[sid], 0.0)
        mant, ex = _normalise(mant, ex)
        eps = (e + 3 * _U) * (1.0 + 1e-6)
        unsafe |= (ex > _SAFE_EXP).any(axis=1)
        under = ex < -_SAFE_EXP
        exc = np.minimum(np.maximum(ex, -1100), 1100)
        with np.errstate(over="ignore", invalid="ignore"):   # beyond 2^900: unsafe anyway
            z = np.ldexp(mant.real, exc) + 1j * np.ldexp(mant.imag, exc)
        Z = np.where(under, 0.0, z)
        # |mantissa| <= sqrt(2) < 2, so |z| < 2^(ex + 1)
        Zub = np.where(under, np.ldexp(1.0, np.maximum(np.minimum(exc + 1, 0), -1000)),
                       abs_ub(z) * (1.0 + eps))
        unsafe |= ~np.isfinite(Z).all(axis=-1)
        return Z, eps, unsafe, Zub

    def max_abs_exps(self, sid, Zub, r):
        """Upper bounds of max |z_k(s)| over segments of half-length r: constant on vertical
        sides, within a factor e^{h_k r} <= 1 + 2 h_k r (h_k r <= 1) on horizontal ones."""
        x = np.asarray(r)[:, None] * self.hub[None, :]
        grow = np.where(x <= 1.0, 1.0 + 2.0 * x, math.inf) * (1.0 + 4 * _U)
        return np.where(self.vertical[sid][:, None], Zub, Zub * grow)


def pow2_at_least(x: float) -> int:
    """The smallest power of two >= max(1, x) (capped at 2^20)."""
    n = 1
    while n < x and n < (1 << 20):
        n <<= 1
    return n


class Arc:
    """The circle s = c + rho exp(i u), u = 2 pi j / den, as one closed side (ball exponentials).

    Points and exponentials are computed per point in ball arithmetic (slower than
    :class:`Line`; used for disk counts only).

    Parameters
    ----------
    c : complex
        Centre (float).
    rho : float
        Radius > 0.
    n0 : int
        Initial number of segments, a power of two.
    delays : sequence of arb
        Exact base delays.
    """

    vertical = False

    def __init__(self, c, rho, n0: int, delays):
        if n0 < 1 or n0 & (n0 - 1):
            raise ValueError("n0 must be a power of two")
        self.c, self.rho, self.n0 = complex(c), float(rho), int(n0)
        self.den = self.n0 << LEVELS
        self.delays = list(delays)
        self.length = 2 * math.pi * self.rho * (1.0 + 8 * _U)
        self._cb = acb(self.c.real, self.c.imag)
        self._pts: dict = {}
        self.dp = 0.0

    def _point_ball(self, num, den2):
        u = arb(num) / arb(den2) * 2 * arb.pi()
        return self._cb + self.rho * acb(u.cos(), u.sin())

    def points(self, j):
        out = np.empty(np.shape(j), dtype=complex)
        dp = 0.0
        for i, jj in enumerate(np.asarray(j).ravel()):
            p = self._point_ball(int(jj), self.den)
            out.flat[i] = complex(p.mid())
            dp = max(dp, float(p.rad().upper()) + 2 * _U * abs(out.flat[i]))
        self.dp = max(self.dp, dp * (1.0 + 4 * _U))
        return out

    def half_length(self, j0, j1):
        return 0.5 * self.length * (np.asarray(j1, float) - np.asarray(j0, float)) / self.den \
            * (1.0 + 4 * _U)

    def ball(self, j0: int, j1: int):
        mid = self._point_ball(j0 + j1, 2 * self.den)
        r = float((arb(j1 - j0) / arb(2 * self.den) * 2 * arb.pi() * self.rho).upper())
        return mid, acb(arb(0, r), arb(0, r))

    def exps(self, j):
        j = np.asarray(j, dtype=np.int64)
        m = len(self.delays)
        Z = np.empty(j.shape + (m,), dtype=complex)
        Zub = np.empty(j.shape + (m,))
        eps = np.zeros(m)
        unsafe = np.zeros(j.shape, dtype=bool)
        for i, jj in enumerate(j.ravel()):
            p = self._point_ball(int(jj), self.den)
            for k, h in enumerate(self.delays):
                z, e = _to_float((-(h * p)).exp())
                if not math.isfinite(e) or abs(z) > 2.0 ** _SAFE_EXP or abs(z) < 2.0 ** -_SAFE_EXP:
                    unsafe.flat[i] = True
                    z, e = 1.0, 0.0
                Z.reshape(-1, m)[i, k] = z
                Zub.reshape(-1, m)[i, k] = abs(z) * (1 + e) * (1 + 4 * _U)
                eps[k] = max(eps[k], e)
        return Z, eps * (1.0 + 1e-6), unsafe, Zub * (1.0 + 2e-6)

    def max_abs_exps(self, Zub, r):
        h = np.array([float(d.upper()) for d in self.delays])
        x = np.asarray(r)[..., None] * h * (1.0 + 4 * _U)
        return Zub * np.where(x <= 1.0, 1.0 + 2.0 * x, math.inf) * (1.0 + 4 * _U)


class ArcSet:
    """The :class:`SideSet` interface over arcs (per-point ball exponentials, grouped by side)."""

    def __init__(self, sides):
        self.sides = list(sides)

    def geometry(self, sid, j0, j1):
        jm = (j0 + j1) // 2
        mh = np.empty(jm.shape, dtype=complex)
        dm = np.empty(jm.shape)
        r = np.empty(jm.shape)
        for k in np.unique(sid):
            sel = sid == k
            side = self.sides[k]
            mh[sel] = side.points(jm[sel])
            dm[sel] = side.dp
            r[sel] = side.half_length(j0[sel], j1[sel])
        return jm, mh, dm, r

    def exps(self, sid, j):
        m = len(self.sides[0].delays)
        Z = np.empty((j.size, m), dtype=complex)
        Zub = np.empty((j.size, m))
        eps = np.empty((j.size, m))
        unsafe = np.zeros(j.size, dtype=bool)
        for k in np.unique(sid):
            sel = sid == k
            z, e, u, zu = self.sides[k].exps(j[sel])
            Z[sel], Zub[sel], eps[sel], unsafe[sel] = z, zu, e, u
        return Z, eps, unsafe, Zub

    def max_abs_exps(self, sid, Zub, r):
        out = np.empty(Zub.shape)
        for k in np.unique(sid):
            sel = sid == k
            out[sel] = self.sides[k].max_abs_exps(Zub[sel], r[sel])
        return out
