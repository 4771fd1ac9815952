r"""f(s) = sum_t P_t(s) exp(-h_t s) with enclosed coefficients: floating pass and ball jets.

The coefficients c_ti of a ``LinearDDE`` come from :func:`delaystab._linalg.det_expansion` with its
proven rounding radius (balls that contain the exact coefficients of the exact determinant); those
of a ``QuasiPolynomial`` are exact.  h_t = idx_t . base are sums of the base delays.

*Floating pass* (``float_check``, vectorised over segments).  At a segment midpoint m (float
m_hat, |m - m_hat| <= dm) with exponentials Z (relative error eps, :mod:`._sides`), f, f' and f''
are computed in floating point together with bounds of their errors: the sums of |terms| times
the rounding factor of the evaluation (gamma of its length, complex: doubled) plus the relative
error of the powers and exponentials, plus the coefficient radii.  With M3 >= max |f'''| over the
segment (term-wise, from upper bounds of |q3_ti| and of |z_j|), the third-order Taylor form

    |f(s) - f_hat(m)| <= e0 + r (|f1| + e1) + r^2/2 (|f2| + e2) + r^3/6 M3 =: rho,  |s - m| <= r,

puts f over the segment in the disk D(f_hat(m), rho); the segment is accepted when
rho < 0.968 |f_hat(m)| (angular half-width < 75.5 deg).  All bound computations use +, *, /, sqrt
on non-negative numbers and are inflated by proven factors.

*Ball pass* (``ball_check``): the same Taylor form with f, f', f'' enclosed at the midpoint ball in
python-flint and the term-wise |f'''| bound over the box (second-order box form as a fallback).
"""
from __future__ import annotations

import math

import numpy as np

from .._linalg import UNIT_ROUNDOFF as _U, gamma
from ._flint import _abs_scaled, abs_lb, acb, acb_mat, arb, flint

ACCEPT = 0.968           # enclosure radius / |centre| accepted on a segment


def _mid_rad(rows):
    """Float midpoints and radius bounds (covering the conversion) of a table of real balls."""
    mid = np.array([[float(v.real.mid()) for v in row] for row in rows], dtype=float)
    rad = np.array([[float(v.real.rad().upper()) for v in row] for row in rows], dtype=float)
    return mid, rad * (1.0 + 4 * _U) + _U * np.abs(mid)


class Expansion:
    """f(s) = sum_t (sum_i c_ti s^i) prod_j z_j(s)^idx_tj with ball coefficients.

    Parameters
    ----------
    cmid, crad : (T, n+1) arrays
        Coefficients (ascending powers of s) and radii: |c_exact - cmid| <= crad.
    idx : (T, m) int array
        Exponents of the base exponentials z_j = exp(-base_j s) in each term.
    base_arb : list of arb
        The exact base delays (balls containing them).
    exact : bool
        The coefficients are exact (quasi-polynomial input, or ``ints`` given): ball
        evaluations at higher precision then tighten without limit.
    ints : (list of lists of int, int), optional
        Exact coefficients as integers and a power-of-two shift (c = int / 2^shift), row t of
        term t (the float ``cmid`` are their roundings, ``crad`` the rounding bounds).
    """

    def __init__(self, cmid, crad, idx, base_arb, *, exact: bool, ints=None):
        keep = np.any((cmid != 0) | (crad != 0), axis=1)
        keep[0] = True
        self.cmid, self.crad, self.idx = cmid[keep], crad[keep], idx[keep].astype(int)
        # exact integer coefficients (c = int / 2^shift) for ball evaluations at any precision
        self.ints = None if ints is None else ([r for r, k in zip(ints[0], keep) if k], ints[1])
        self.exact = exact
        self.T, self.n = self.cmid.shape[0], self.cmid.shape[1] - 1
        self.base_arb = list(base_arb)
        self.m = len(self.base_arb)
        self.base = np.array([float(b.mid()) for b in self.base_arb])
        self.h = self.idx @ self.base if self.m else np.zeros(self.T)
        self.maxpow = self.idx.max(axis=0) if self.idx.size else np.zeros(self.m, int)
        self._ball: dict = {}
        B = self._ball_data(53)
        # float tables of the derivative coefficients (from their balls) and |q3| bounds
        self.qmid, self.qrad = _mid_rad(B["Q"])
        self.q2mid, self.q2rad = _mid_rad(B["Q2"])
        self.A3 = np.array([[math.nextafter(float(abs(q).upper()), math.inf) for q in row]
                            for row in B["Q3"]], dtype=float).reshape(self.T, self.n + 1)
        self.cabs = np.abs(self.cmid)
        self._eta = 2.0 * gamma(2 * (self.n + self.T + 4))
        # f, f', f'' stacked: one product per table for the three values and their error sums
        self._C3 = np.ascontiguousarray(np.concatenate([self.cmid, self.qmid, self.q2mid]).T)
        self._A3 = np.ascontiguousarray(
            np.concatenate([self.cabs, np.abs(self.qmid), np.abs(self.q2mid)]).T)
        self._R3 = np.ascontiguousarray(np.concatenate([self.crad, self.qrad, self.q2rad]).T)
        self._AR3 = np.ascontiguousarray(np.concatenate([self._A3, self._R3], axis=1))
        self._pos = (self.idx > 0).astype(float).T          # (m, T): term t uses z_j
        self._hub = np.array([float(b.upper()) for b in self.base_arb]) * (1 + 4 * _U)
        self._gsum = 1.0 + 4 * (self.n + self.T + 8) * _U

    # -- ball data per precision ---------------------------------------------------------------
    def _ball_data(self, prec: int) -> dict:
        B = self._ball.get(prec)
        if B is not None:
            return B
        with flint.ctx.workprec(prec):
            h_arb = []
            for t in range(self.T):
                h = arb(0)
                for j, k in enumerate(self.idx[t]):
                    if k:
                        h += int(k) * self.base_arb[j]
                h_arb.append(h)
            n, T = self.n, self.T
            if self.ints is not None:
                rows, shift = self.ints
                scale = arb(2) ** (-shift)
                C = [[acb(arb(flint.fmpz(v)) * scale) for v in row] for row in rows]
            elif self.exact:
                C = [[acb(float(self.cmid[t, i])) for i in range(n + 1)] for t in range(T)]
            else:
                C = [[acb(arb(float(self.cmid[t, i]), float(self.crad[t, i])))
                      for i in range(n + 1)] for t in range(T)]

            def deriv(rows):
                return [[((i + 1) * rows[t][i + 1] if i < n else acb(0)) - h_arb[t] * rows[t][i]
                         for i in range(n + 1)] for t in range(T)]
            Q = deriv(C)
            Q2 = deriv(Q)
            Q3 = deriv(Q2)
            B = dict(h=h_arb, Q=Q, Q2=Q2, Q3=Q3, C=acb_mat(C), Q2m=acb_mat(Q2),
                     CQQ2=acb_mat([C[t] + Q[t] + Q2[t] for t in range(T)]))
        self._ball[prec] = B
        return B

    # -- floating pass ---------------------------------------------------------------------------
    def _terms(self, Z, dtype=complex):
        """E_t = prod_j Z_j^idx_tj (powers by repeated multiplication), shape (K, T)."""
        K = Z.shape[0]
        E = None
        for j in range(self.m):
            p = int(self.maxpow[j])
            zp = np.empty((K, p + 1), dtype=dtype)
            zp[:, 0] = 1.0
            if p:
                zp[:, 1:] = Z[:, j:j + 1]
                np.multiply.accumulate(zp[:, 1:], axis=1, out=zp[:, 1:])
            g = zp[:, self.idx[:, j]]
            E = g if E is None else E * g
        return np.ones((K, self.T), dtype=dtype) if E is None else E

    def _powers(self, x):
        """x^0 .. x^n by repeated multiplication, shape (K, n + 1)."""
        P = np.empty((x.shape[0], self.n + 1), dtype=x.dtype)
        P[:, 0] = 1.0
        if self.n:
            P[:, 1:] = x[:, None]
            np.multiply.accumulate(P[:, 1:], axis=1, out=P[:, 1:])
        return P

    def _jet(self, mh, dm, Z, eps, Zub):
        """f, f', f'' at the points mh in floating point and bounds of their errors.

        Returns (F, Ferr, Mabs, bad): F (K, 3) holds f, f', f'' and |f^(k)(m) - F[:, k]| <=
        Ferr[:, k] for the exact points m with |m - mh| <= dm; Mabs >= |m|; ``bad`` flags
        points outside the analysed range.
        """
        n, T, K = self.n, self.T, mh.shape[0]
        gpow = 1.0 + 4 * (n + 2) * _U
        E = self._terms(Z)
        if self.m:
            epsE = (((eps + 3 * _U) @ self.maxpow.astype(float)) * 1.01)[:, None]
            # E_t computed as 0 (an underflowed z_j it uses): only |E_t| <= Eub_t is known
            under = ((Z == 0) @ self._pos) > 0
        else:
            epsE, under = 0.0, np.zeros((K, T), dtype=bool)
        Eub = self._terms(Zub, float) * gpow           # >= |E| and >= |E_hat| / (1 + epsE)
        Eabs = Eub * (1.0 + epsE)
        F = ((self._powers(mh) @ self._C3).reshape(K, 3, T) * E[:, None, :]).sum(axis=2)
        am = _abs_scaled(mh)
        Mabs = (am * (1.0 + 8 * _U) + dm) * (1.0 + 2 * _U)
        lb = am * (1.0 - 8 * _U)
        kappa = n * (3 * _U + np.where(lb > 0, dm / np.where(lb > 0, lb, 1.0), 0.0)) * 1.01
        kappa = np.where((lb > 0) | (dm == 0), kappa, np.inf)
        Mp = self._powers(Mabs) * gpow
        eta = ((self._eta + kappa) * 1.05)[:, None] + 1.05 * epsE
        # sum_t (eta P + Prad) Eabs + P Eund for f, f', f'' (P = |coefficients| |m|^i; Eund:
        # the terms computed as 0); gsum: the rounding of the bound sums themselves
        PP = (Mp @ self._AR3).reshape(K, 2, 3, T)
        P, Pr = PP[:, 0], PP[:, 1]
        W = (eta[:, :, None] * P + Pr) * Eabs[:, None, :]
        if under.any():
            W += P * np.where(under, Eub, 0.0)[:, None, :]
        Ferr = W.sum(axis=2) * self._gsum + 2.0 ** -1000
        bad = ~np.isfinite(F[:, 0]) | ~np.isfinite(Ferr[:, 0]) | (kappa > 1e-6) \
            | (Mabs > 2.0 ** 200)
        return F, Ferr, Mabs, bad

    def _m3(self, Mabs, r, Ymax):
        """Term-wise bound of |f'''| over |s| <= Mabs + r with |z_j(s)| <= Ymax."""
        n, T = self.n, self.T
        W = self._terms(Ymax, float) * (1.0 + 4 * (n + 2) * _U)
        Sp = self._powers((Mabs + r) * (1.0 + 2 * _U))
        return ((W @ self.A3) * Sp).sum(axis=1) * (1.0 + 2 * (n + T + 4) * _U)

    def float_check(self, mh, dm, r, Z, eps, Zub, Ymax, unsafe):
        """Certify segments in floating point: (ok, phase, hopeless, need) (see module notes).

        ``mh`` midpoints, ``dm`` bounds of |m - mh|, ``r`` half-lengths (0: a point),
        ``Z``/``eps`` ((K, m): exponentials at the midpoints and their relative error bounds;
        Z = 0 where they underflow; ``Zub`` bounds |z| at the midpoints), ``Ymax`` upper bounds
        of |z_j| over each segment.  ``need`` estimates into how many pieces a failed segment
        should be cut.
        """
        with np.errstate(all="ignore"):
            F, Fe, Mabs, bad = self._jet(mh, dm, Z, eps, Zub)
            M3 = self._m3(Mabs, r, Ymax)
            Fa = _abs_scaled(F)
            Fub = Fa * (1.0 + 8 * _U)
            flb = Fa[:, 0] * (1.0 - 8 * _U)
            rho = (Fe[:, 0] + r * (Fub[:, 1] + Fe[:, 1]) + 0.5 * r * r * (Fub[:, 2] + Fe[:, 2])
                   + (r * r * r / 6.0) * M3) * self._gsum + 2.0 ** -1000
            bad = bad | unsafe | ~np.isfinite(rho)
            ok = (rho < ACCEPT * flb) & ~bad
            hopeless = ~(Fe[:, 0] < 0.4 * flb) | bad
            # first order: pieces for r |f'| / |f| ~ 0.55
            need = r * Fub[:, 1] / np.maximum(0.55 * flb, 1e-300)
        return ok, np.angle(F[:, 0]), hopeless, need

    def rouche(self, mh, Z, eps, Zub, rho):
        """Disks |s - mh| <= rho proven to hold exactly one (simple) root (bool per point).

        Rouche against g(s) = f1_hat (s - mh): on the circle |f - g| <= |f(mh)| + e1 rho +
        (|f2| + e2) rho^2 / 2 + M3 rho^3 / 6 < |f1_hat| rho = |g|, so f has as many zeros in the
        disk as g: one.  ``mh`` are exact points (floats), Z their exponentials.  ``rho``: (K,)
        radii; or a function (f0, f1, e0) -> (K, q) radii chosen from the jet at mh (one
        evaluation for all of them; ``ok`` is then (K, q)).  Returns (ok, f0, f1, e0).
        """
        with np.errstate(all="ignore"):
            F, Fe, Mabs, bad = self._jet(mh, np.zeros(mh.shape), Z, eps, Zub)
            R = rho(F[:, 0], F[:, 1], Fe[:, 0]) if callable(rho) else np.asarray(rho, float)
            cols = R[:, None] if R.ndim == 1 else R
            Fa = _abs_scaled(F)
            f0ub, f1lb = Fa[:, 0] * (1.0 + 8 * _U), Fa[:, 1] * (1.0 - 8 * _U)
            f2ub = Fa[:, 2] * (1.0 + 8 * _U)
            ok = np.empty(cols.shape, dtype=bool)
            for q in range(cols.shape[1]):
                rq = cols[:, q]
                x = rq[:, None] * self._hub
                Ymax = Zub * np.where(x <= 1.0, 1.0 + 2.0 * x, np.inf) * (1 + 4 * _U)
                M3 = self._m3(Mabs, rq, Ymax)
                lhs = (f0ub + Fe[:, 0] + rq * Fe[:, 1] + 0.5 * rq * rq * (f2ub + Fe[:, 2])
                       + (rq * rq * rq / 6.0) * M3) * self._gsum * (1 + 8 * _U) + 2.0 ** -1000
                ok[:, q] = (lhs < rq * f1lb) & ~bad & np.isfinite(lhs)
        return (ok[:, 0] if R.ndim == 1 else ok), F[:, 0], F[:, 1], Fe[:, 0]

    # -- ball pass -------------------------------------------------------------------------------
    def _exps_ball(self, s, B):
        zs = [(-(b * s)).exp() for b in self.base_arb]
        out = []
        for t in range(self.T):
            v = acb(1)
            for j, k in enumerate(self.idx[t]):
                if k:
                    v = v * zs[j] ** int(k)
            out.append(v)
        return out

    def jet_ball(self, s, prec: int = 53):
        """Enclosures of f, f', f'' at the ball s."""
        B = self._ball_data(prec)
        k = self.n + 1
        with flint.ctx.workprec(prec):
            e = acb_mat(1, self.T)
            for i, v in enumerate(self._exps_ball(s, B)):
                e[0, i] = v
            r = e * B["CQQ2"]
            K3 = acb_mat(3, k)
            for i in range(3 * k):
                K3[i // k, i % k] = r[0, i]
            p = acb_mat(k, 1)
            pi = acb(1)
            p[0, 0] = pi
            for i in range(1, k):
                pi = pi * s
                p[i, 0] = pi
            q = K3 * p
        return q[0, 0], q[1, 0], q[2, 0]

    def f_ball(self, s, prec: int = 53):
        """Enclosure of f over the ball s."""
        return self.jet_ball(s, prec)[0]

    def _d2_ball(self, s, prec):
        B = self._ball_data(prec)
        with flint.ctx.workprec(prec):
            p = [acb(1)]
            for _ in range(self.n):
                p.append(p[-1] * s)
            v = B["Q2m"] * acb_mat(self.n + 1, 1, p)
            e = acb_mat(1, self.T, self._exps_ball(s, B))
            return (e * v)[0, 0]

    def d3_bound(self, xlo: float, xhi: float, rho: float) -> float:
        """Proven upper bound of |f'''(s)| over {xlo <= Re s <= xhi, |s| <= rho}."""
        ys = []
        for bj in self.base_arb:
            u = 0.0
            for x in (xlo, xhi):
                v = (-(bj * arb(x))).exp()
                u = max(u, math.nextafter(float(v.upper()), math.inf))
            ys.append(u)
        with np.errstate(all="ignore"):
            w = np.ones(self.T)
            for j, y in enumerate(ys):
                w = w * y ** self.idx[:, j].astype(float)
            b = w @ self.A3
            acc = 0.0
            for bi in b[::-1]:
                acc = acc * rho + bi
        K = int(np.sum(self.maxpow)) + self.m + self.T + 2 * self.n + 8
        acc = acc * (1.0 + 4.0 * gamma(K)) + 2.0 ** -1000
        return acc if math.isfinite(acc) else math.inf

    def ball_check(self, mid, O, prec: int):
        """(ok, phase, hopeless) for the segment mid + O in ball arithmetic at ``prec`` bits."""
        fm, dfm, d2m = self.jet_ball(mid, prec)
        with flint.ctx.workprec(prec):
            O2 = O * O
            F = fm + dfm * O + d2m * O2 * 0.5
            c = complex(F.mid())
            rr = float(F.rad().upper()) * (1 + 1e-12)
            ac = float(abs_lb(c))
            if rr < ACCEPT * ac and math.isfinite(rr):
                Bx = mid + O
                rO = math.nextafter(float(abs(O).upper()), math.inf)
                rho = math.nextafter(float(abs(Bx).upper()), math.inf)
                lo = math.nextafter(float(Bx.real.lower()), -math.inf)
                hi = math.nextafter(float(Bx.real.upper()), math.inf)
                rem = self.d3_bound(lo, hi, rho) * (rO * rO * rO) / 6.0 * (1 + 1e-12)
                if (rr + rem) * (1 + 1e-12) < ACCEPT * ac:
                    return True, math.atan2(c.imag, c.real), False
                F = fm + dfm * O + self._d2_ball(mid + O, prec) * O2 * 0.5
                c = complex(F.mid())
                rr = float(F.rad().upper()) * (1 + 1e-12)
                if rr < ACCEPT * float(abs_lb(c)) and math.isfinite(rr):
                    return True, math.atan2(c.imag, c.real), False
        cm = complex(fm.mid())
        hopeless = not (float(fm.rad().upper()) < 0.4 * ACCEPT * float(abs_lb(cm)))
        return False, 0.0, hopeless

    # -- root bound ------------------------------------------------------------------------------
    def cauchy_bound(self, g: float) -> float:
        """rho with |s| <= rho for every root with Re s >= g, from |c_lead| |s|^n <= sum |rest|."""
        n = self.n
        lead_t = int(np.argmin(self.h))
        lead = abs(self.cmid[lead_t, n]) - self.crad[lead_t, n]
        if not lead > 0:
            return math.inf
        h = self._ball_data(53)["h"]
        w = np.array([math.nextafter(float((-(h[t] - h[lead_t]) * arb(g)).exp().upper()), math.inf)
                      for t in range(self.T)])
        mags = np.abs(self.cmid) + self.crad
        mags[lead_t, n] = 0.0           # the principal term s^n itself
        with np.errstate(over="ignore", invalid="ignore"):
            b = (mags * w[:, None]).sum(axis=0) * (1.0 + 4 * gamma(self.T))
        # retarded: no other term reaches degree n, so b[n] is exactly 0
        if not np.all(np.isfinite(b)) or b[n] > 0:
            return math.inf
        b = b[:n] / lead * (1.0 + 1e-12)
        if not np.any(b > 0):
            return 0.0

        bl = [float(v) for v in b]

        def positive(x):  # x^n > sum b_i x^i, i.e. 1 > sum b_i y^(n - i), y = 1/x, with a margin
            # Horner in y over nonnegative terms: relative rounding <= 2 (n + 1) u << 1e-9
            y = 1.0 / x
            v = 0.0
            for bi in bl:
                v = (v + bi) * y
            return math.isfinite(v) and 1.0 > v * (1.0 + 1e-9)
        # the root rho of x^n = sum b_i x^i has b_i <= rho^(n - i) for every i, and
        # sum b_i (2F)^(i - n) < 1 for F = max b_i^(1/(n - i)): bisect in [F, 2F] (a bracket
        # only -- the bound returned is checked below)
        F = max(bi ** (1.0 / (n - i)) for i, bi in enumerate(bl) if bi > 0)
        lo, hi = F * (1.0 - 1e-9), 2.0 * F * 1.01
        if not (math.isfinite(hi) and positive(hi)):
            hi, lo = max(1.0, float(b.sum())) * 1.001, 0.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if positive(mid):
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-6 * hi:
                break
        hi *= 1.0 + 1e-6
        return float(hi) if positive(hi) else float(max(1.0, b.sum()) * 1.001)

    def is_trivial(self) -> bool:
        """f = c s^n exactly: every root at 0."""
        return self.T == 1 and not np.any(self.cmid[0, :-1]) and not np.any(self.crad[0, :-1])
