r"""f(s) = det Delta(s) evaluated from the matrices: cost O(n^3) per point, never 2^n.

*Floating pass* (``float_check``, batched over segments).  At a segment midpoint m, with Delta_hat
and Delta'_hat the float characteristic matrix and its derivative (entrywise error bounds from the
exponentials and the rounding of their assembly), an LU factorisation P Delta_hat = L U gives two
triangular float matrices X ~ U^{-1} (upper triangular by construction) and Y ~ L^{-1} (unit lower
triangular by construction), and R = X Y P^T.  R is an exact matrix whose determinant is known
exactly, det R = sign(P) prod X_ii; no error analysis of the LU itself is needed.  With
F(s) = R Delta(s) - I:

    f(s) = det(R)^{-1} det(I + F(s)),   F(s) = F(m) + (s - m) R Delta'(m) + R Q(s),
    |arg det(I + F(s))| <= |tr F(s)| + ||F(s)||_F^2 / (2 (1 - ||F(s)||_2))     (||F||_2 < 1),

from log det(I + F) = tr log(I + F) = tr F - sum_{k>=2} (-F)^k/k tr and |tr F^k| <= ||F||_F^2
||F||^{k-2}.  Q(s) = -sum_j Aj z_j(m) (e^{-tau_j (s-m)} - 1 + tau_j (s - m)) has
||R Q|| <= ||R||_F sum_j ||Aj||_F |z_j| 1.36 (tau_j r)^2 for tau_j r <= 1.  The matrix products are
computed in floating point with the bound |fl(AB) - AB| <= gamma |A| |B| (any summation order),
taken in Frobenius norms.  A segment is accepted when ||F||_F < 1 on it and the angular half-width
beta (the bound above plus the rounding of sum arg X_ii) is below 1.32 rad (75.6 deg); its cone is
centred at -arg det R.

*Ball pass* (``ball_check``): the same preconditioning in python-flint, det(R)^{-1} det(R Delta(B))
with Delta(B) the ball matrix over the segment box, at any precision (the data are exact binary
numbers, so higher precision resolves arbitrarily close roots).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .._linalg import UNIT_ROUNDOFF as _U, gamma
from ._flint import abs_lb, abs_ub, acb, acb_mat, flint

BETA = 1.32              # accepted angular half-width of a segment's cone (rad)
_getrf, _trtri = lapack.zgetrf, lapack.ztrtri
_CHUNK_BYTES = 1 << 26   # batch size of the LU pass (memory bound)


def _fro(A):
    """Upper bound of the Frobenius norms of a stack of matrices (last two axes)."""
    n2 = A.shape[-1] * A.shape[-2]
    V = np.ascontiguousarray(A).view(np.float64) if np.iscomplexobj(A) else A
    V = V.reshape(V.shape[0], -1)
    return np.sqrt(np.einsum("ki,ki->k", V, V)) * (1.0 + (2 * n2 + 4) * _U)


class MatrixEvaluator:
    """det(s I - A0 - sum_j Aj exp(-tau_j s)) from the matrices.

    Parameters
    ----------
    mats : list of (n, n) float arrays
        A0, A1, .., Am (exact binary data).
    base_arb : list of arb
        The delays tau_1..tau_m (exact, as balls).
    """

    def __init__(self, mats, base_arb):
        self.mats = [np.asarray(A, dtype=float) for A in mats]
        self.n = self.mats[0].shape[0]
        self.m = len(self.mats) - 1
        self.base_arb = list(base_arb)
        self.taus = np.array([float(b.mid()) for b in self.base_arb])
        self.taus_ub = np.array([math.nextafter(float(b.upper()), math.inf) for b in self.base_arb])
        self.F = np.array([float(_fro(A[None])[0]) for A in self.mats])    # ||Aj||_F bounds
        self.Aabs = [np.abs(A) for A in self.mats]
        self._acb_cache: dict = {}
        self.exact = True

    # -- floating pass -----------------------------------------------------------------------
    def float_check(self, mh, dm, r, Z, eps, Zub, Ymax, unsafe):
        """(ok, phase, hopeless, need) for segments (see the module notes); arguments as in
        :meth:`Expansion.float_check` (``Ymax`` unused: the remainder uses |z_j(m)| <= Zub).
        ``need`` estimates into how many pieces a failed segment should be cut."""
        K = mh.shape[0]
        n = self.n
        per = max(1, _CHUNK_BYTES // (16 * 8 * n * n))
        ok = np.zeros(K, dtype=bool)
        phase = np.zeros(K)
        hopeless = np.ones(K, dtype=bool)
        need = np.ones(K)
        for a in range(0, K, per):
            b = min(K, a + per)
            o, p, h, nd = self._float_chunk(mh[a:b], dm[a:b], r[a:b], Z[a:b], eps[a:b],
                                            Zub[a:b], unsafe[a:b])
            ok[a:b], phase[a:b], hopeless[a:b], need[a:b] = o, p, h, nd
        return ok, phase, hopeless, need

    def _float_chunk(self, mh, dm, r, Z, eps, Zub, unsafe):
        n, m, K = self.n, self.m, mh.shape[0]
        I = np.eye(n)
        sq = math.sqrt(n) * (1.0 + 2 * _U)
        gm = 2.0 * gamma(2 * n + 4)                 # complex dot products of length n
        ga = gamma(2 * m + 6)                       # assembly of Delta, Delta'
        with np.errstate(all="ignore"):
            D = mh[:, None, None] * I - self.mats[0]
            Dp = np.broadcast_to(I.astype(complex), (K, n, n)).copy()
            b0 = dm * sq + ga * (abs_ub(mh) * sq + self.F[0])
            b1 = ga * sq
            for j in range(m):
                A = self.mats[1 + j]
                zj = Z[:, j]
                az = abs_ub(zj)
                D = D - zj[:, None, None] * A
                Dp = Dp + (self.taus[j] * zj)[:, None, None] * A
                # exponential error, delay rounding (tau as float vs exact) and assembly rounding
                dt = self.taus_ub[j] - self.taus[j] + _U * self.taus[j]
                b0 = b0 + (eps[:, j] * az * self.F[1 + j]) * (1 + 4 * _U) \
                    + ga * az * self.F[1 + j]
                b1 = b1 + ((eps[:, j] * self.taus[j] + dt) * az * self.F[1 + j] * 1.01
                           + ga * self.taus[j] * az * self.F[1 + j])
                # an underflowed exponential (Z = 0) leaves out a term of size <= Zub ||Aj||
                zero = zj == 0
                b0 = b0 + np.where(zero, Zub[:, j] * self.F[1 + j], 0.0)
                b1 = b1 + np.where(zero, self.taus_ub[j] * Zub[:, j] * self.F[1 + j], 0.0)
            b0 = b0 * (1.0 + 8 * _U)
            b1 = b1 * (1.0 + 8 * _U)
            finite = np.all(np.isfinite(D), axis=(1, 2)) & np.all(np.isfinite(Dp), axis=(1, 2))
            D = np.where(finite[:, None, None], D, I)
            Dp = np.where(finite[:, None, None], Dp, I)
            X, Y, perm, parity, sing = _triangular_inverses(D)
            dX = np.diagonal(X, axis1=1, axis2=2)
            # det R = sign(perm) prod X_ii; the cone is centred at -arg det R
            phase = -np.sum(np.angle(dX), axis=1) + np.pi * parity
            phase = (phase + np.pi) % (2 * np.pi) - np.pi
            XY = X @ Y
            Rh = np.take_along_axis(XY, perm[:, None, :], axis=2)     # R = (X Y)[:, p]
            nX, nY = _fro(X), _fro(Y)
            eR = gm * nX * nY * (1.0 + 4 * _U)                        # ||R - Rh||_F
            nRh = _fro(Rh)
            nR = nRh + eR
            G0 = Rh @ D
            G1 = Rh @ Dp
            G0[:, np.arange(n), np.arange(n)] -= 1.0
            nD, nDp = _fro(D), _fro(Dp)
            err0 = (gm * nRh * nD + eR * nD + nR * b0) * (1.0 + 8 * _U)
            err1 = (gm * nRh * nDp + eR * nDp + nR * b1) * (1.0 + 8 * _U)
            gn = gamma(2 * n + 2)                                     # the traces' sums
            f0 = (_fro(G0) + err0) * (1.0 + 4 * _U)
            t0 = (abs_ub(np.trace(G0, axis1=1, axis2=2)) + gn * sq * _fro(G0) + sq * err0) \
                * (1.0 + 4 * _U)
            gF = (_fro(G1) + err1) * (1.0 + 4 * _U)
            tG = (abs_ub(np.trace(G1, axis1=1, axis2=2)) + gn * sq * _fro(G1) + sq * err1) \
                * (1.0 + 4 * _U)
            # remainder of the first-order expansion of the exponentials over the segment
            omega = np.zeros(K)
            too_long = np.zeros(K, dtype=bool)
            for j in range(m):
                x = r * self.taus_ub[j] * (1.0 + 2 * _U)
                too_long |= x > 1.0
                omega = omega + self.F[1 + j] * Zub[:, j] * 1.36 * x * x
            omega = omega * nR * (1.0 + 8 * _U)
            phiF = (f0 + r * gF + omega) * (1.0 + 4 * _U)
            T1 = (t0 + r * tG + sq * omega) * (1.0 + 4 * _U)
            beta = (T1 + phiF * phiF / (2.0 * (1.0 - phiF))) * (1.0 + 4 * _U) \
                + n * 16 * _U + 1e-12
            bad = unsafe | ~finite | sing | ~np.all(np.isfinite(dX), axis=1) | ~np.isfinite(f0)
            ok = (phiF < 1.0) & (beta < BETA) & ~bad & ~too_long
            # hopeless: even a segment shrunk to its midpoint would fail (the rounding of R Delta
            # alone, through the norm or the trace, is too large): ball arithmetic must decide
            with np.errstate(all="ignore"):
                beta0 = t0 + f0 * f0 / (2.0 * (1.0 - f0))
            hopeless = ~((f0 < 0.5) & (beta0 < 0.75 * BETA)) | bad
            need = np.maximum(r * np.maximum(tG, gF) / 0.6, r * self.taus_ub.max(initial=0.0))
        return ok, phase, hopeless, need

    # -- ball pass ---------------------------------------------------------------------------
    def _acb_data(self, prec):
        d = self._acb_cache.get(prec)
        if d is None:
            with flint.ctx.workprec(prec):
                d = [acb_mat([[acb(float(v)) for v in row] for row in A]) for A in self.mats]
            self._acb_cache[prec] = d
        return d

    def delta_ball(self, s, prec: int, order: int = 0):
        """The ball matrix Delta(s) (``order`` 1: Delta'(s)) over the (complex) ball s."""
        mats = self._acb_data(prec)
        n = self.n
        with flint.ctx.workprec(prec):
            zs = [(-(b * s)).exp() for b in self.base_arb]
            if order:
                zs = [b * z for b, z in zip(self.base_arb, zs)]     # -d/ds e^{-tau s} = tau e^..
            M = acb_mat(n, n)
            for i in range(n):
                for k in range(n):
                    v = acb(0) if order else -mats[0][i, k]
                    for j, z in enumerate(zs):
                        a = mats[1 + j][i, k]
                        if a != 0:
                            v = v + z * a if order else v - z * a
                    if i == k:
                        v = v + (1 if order else s)
                    M[i, k] = v
        return M

    def ball_check(self, mid, O, prec: int):
        """(ok, phase, hopeless) for the segment mid + O: det(R)^{-1} det(R Delta(mid + O))."""
        with flint.ctx.workprec(prec):
            Dm = self.delta_ball(mid, prec)
            Dmid = np.array([[complex(Dm[i, k].mid()) for k in range(self.n)]
                             for i in range(self.n)])
            try:
                Rf = np.linalg.inv(Dmid)
            except np.linalg.LinAlgError:
                return False, 0.0, True
            if not np.all(np.isfinite(Rf)):
                return False, 0.0, True
            R = acb_mat([[acb(v.real, v.imag) for v in row] for row in Rf])
            dR = R.det()
            # mean-value form: Delta(B) in Delta(mid) + O Delta'(B) entrywise (no dependency blow-up
            # of the individually large terms)
            DB = Dm + self.delta_ball(mid + O, prec, order=1) * O
            F = (R * DB).det() / dR
            c = complex(F.mid())
            rr = float(F.rad().upper()) * (1 + 1e-12)
            if math.isfinite(rr) and rr < 0.968 * float(abs_lb(c)):
                return True, math.atan2(c.imag, c.real), False
            fm = (R * Dm).det() / dR
            cm = complex(fm.mid())
            hopeless = not (float(fm.rad().upper()) < 0.4 * 0.968 * float(abs_lb(cm)))
        return False, 0.0, hopeless

    def f_ball(self, s, prec: int = 53):
        """Enclosure of det Delta(s) over the ball s."""
        with flint.ctx.workprec(prec):
            return self.delta_ball(s, prec).det()


def _triangular_inverses(D):
    """For each matrix of the stack: LAPACK getrf P D = L U, then X = triu(U^{-1}) and
    Y = unit lower triangular L^{-1} (trtri), the permutation p (R = (X Y)[:, p]) and its parity.
    Any float X, Y of these shapes are fine: det(X Y P^T) = sign prod X_ii exactly."""
    K, n, _ = D.shape
    X = np.empty_like(D)
    Y = np.empty_like(D)
    perm = np.empty((K, n), dtype=np.int64)
    parity = np.zeros(K, dtype=np.int64)
    sing = np.zeros(K, dtype=bool)
    eye = np.eye(n, dtype=D.dtype)
    base = np.arange(n)
    for k in range(K):
        lu, piv, info = _getrf(D[k])
        if info != 0:
            sing[k] = True
            X[k], Y[k], perm[k] = eye, eye, base
            continue
        u, info_u = _trtri(lu, lower=0)
        lo, info_l = _trtri(lu, lower=1, unitdiag=1)
        if info_u != 0 or info_l != 0:
            sing[k] = True
            X[k], Y[k], perm[k] = eye, eye, base
            continue
        X[k] = np.triu(u)
        Y[k] = np.tril(lo, -1) + eye
        # row interchanges -> the permutation q with (P D)[i] = D[q[i]]; R = (X Y)[:, q^-1]
        q = base.copy()
        for i, j in enumerate(piv):
            if j != i:
                q[i], q[j] = q[j], q[i]
                parity[k] ^= 1
        inv = np.empty(n, dtype=np.int64)
        inv[q] = base
        perm[k] = inv
    return X, Y, perm, parity, sing
