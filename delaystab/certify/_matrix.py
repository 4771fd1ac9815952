r"""f(s) = det Delta(s) evaluated from the matrices: cost O(n^3) per point, never 2^n.

*Floating pass* (``float_check``, batched over segments).  At a segment midpoint m (float m_hat,
|m - m_hat| <= dm; exponentials z_j = e^{-tau_j m} as floats Z_j with relative error eps_j, or
only |z_j| <= Zub_j where they underflow) the float matrix Delta_hat(m) is factorised by LAPACK,
P Delta_hat = L U, and two triangular float matrices X ~ U^{-1} (upper triangular by
construction) and Y ~ L^{-1} (unit lower triangular by construction) are formed.  The exact
product X Y has the exactly known determinant prod X_ii; no error analysis of the LU (nor of
Delta_hat, which only feeds the factorisation) is needed.  With the exact matrices

    F(s) = P Delta(s) X Y - I,    det(I + F(s)) = sign(P) prod X_ii f(s),
    F(s) = F(m) + t P Delta'(m) X Y - sum_j z_j c_j(t) P Aj X Y,   t = s - m, |t| <= r,

c_j(t) = e^{-tau_j t} - 1 + tau_j t, |c_j| <= (e - 2) (tau_j r)^2 for tau_j r <= 1 (the series
sum_{k>=2} x^k / k! / x^2 grows with x), and from log det(I + F) = tr F - sum_{k>=2} tr(-F)^k / k,
|tr F^k| <= ||F||_F^2 ||F||_2^{k-2}:

    |arg det(I + F(s))| <= |tr F(s)| + ||F(s)||_F^2 / (2 (1 - ||F(s)||_F))     (||F||_F < 1),
                        <= |tr F(s)| + |tr F(s)^2| / 2 + ||F(s)||_F^3 / (3 (1 - ||F(s)||_F)),

the second form with |tr F^2| <= r^2 |tr((P G)^2)| + (the terms with F(m) and the remainder, by
|tr AB| <= ||A||_F ||B||_F), G = Delta'(m) X Y: |tr (P G)^2| is far below ||G||_F^2 where G is
strongly non-normal (a contour between many roots), so such segments may be longer.

Everything is assembled from the float products M = fl(X Y) and W_j = fl(Aj M) (real matrix times
complex: one real product on the (n, 2n) view of M): Delta(m) X Y = m X Y - sum_j z_j Aj X Y
with z_0 = 1 and Delta'(m) X Y = X Y + sum_j tau_j z_j Aj X Y, P applied by reading rows q_i
(norms and tr(P A) = sum_i A[q_i, i] without moving data).  The remainder enters through
||Aj X Y||_F and |tr(P Aj X Y)| (a scalar times Aj X Y), not through ||X Y|| ||Aj||.  Products of
floats obey |fl(AB) - AB| <= gamma |A| |B| (any summation order, plus an underflow term), taken
in Frobenius norms; every bound is summed from non-negative terms and inflated by (1 + c u).  A
segment is accepted when ||F||_F < 1 on it and the angular half-width beta (the bound above plus
the rounding of sum arg X_ii) is below 1.32 rad (75.6 deg); its cone is centred at
-arg(sign(P) prod X_ii).

*Ball pass* (``ball_check``): the same preconditioning in python-flint, det(R)^{-1} det(R Delta(B))
with Delta(B) the ball matrix over the segment box, at any precision (the data are exact binary
numbers, so higher precision resolves arbitrarily close roots).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .._linalg import _ETA, UNIT_ROUNDOFF as _U, gamma
from ._flint import abs_lb, abs_ub, acb, acb_mat, flint

BETA = 1.32              # accepted angular half-width of a segment's cone (rad)
_getrf, _trtri, _laswp = lapack.zgetrf, lapack.ztrtri, lapack.dlaswp
_CHUNK_BYTES = 1 << 21   # the products [M, Aj M] of one batch (~ a core's L2 cache: 2x faster at
                         # n = 60 than 4x larger batches)
_E2 = 0.7183             # >= e - 2 >= (e^x - 1 - x) / x^2 for 0 <= x <= 1
_TARGET = 0.95           # pieces of a failed segment are cut to reach this fraction of BETA


def _fro(A, axes: int = 2):
    """Upper bounds of the Frobenius norms over the last ``axes`` axes of a stack of matrices
    (a C-contiguous array)."""
    V = A.view(np.float64) if np.iscomplexobj(A) else A
    V = V.reshape(V.shape[:V.ndim - axes] + (-1,))
    N = V.shape[-1]
    return np.sqrt(np.einsum("...i,...i->...", V, V)) * (1.0 + (2 * N + 4) * _U)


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
        self.F = np.array([float(_fro(A, 2)) for A in self.mats])    # ||Aj||_F bounds
        self._AT = np.array([A.T.ravel() for A in self.mats]).astype(complex)   # rows Aj^T
        self._Aall = np.array(self.mats)
        self._acb_cache: dict = {}
        self.exact = True

    # -- floating pass -----------------------------------------------------------------------
    def float_check(self, mh, dm, r, Z, eps, Zub, Ymax, unsafe):
        """(ok, phase, hopeless, need) for segments (see the module notes); arguments as in
        :meth:`Expansion.float_check` (``Ymax`` unused: the remainder uses |z_j(m)| <= Zub).
        ``need`` estimates into how many pieces a failed segment should be cut."""
        K = mh.shape[0]
        n = self.n
        per = max(4, _CHUNK_BYTES // (16 * (2 + self.m) * n * n))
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
        sq = math.sqrt(n) * (1.0 + 2 * _U)
        gm = 2.0 * gamma(2 * n + 4)           # complex dot products of length n
        gr = 1.5 * gamma(n + 2)               # real times complex matrix (real, imaginary apart)
        ga = 2.0 * gamma(2 * m + 16)          # Phi, G from the products (dots of length m + 2)
        gn = gamma(2 * n + 2)                 # the traces' sums
        g2 = 2.0 * gamma(2 * n * n + 4)       # tr(A A) as a sum of n^2 complex products
        tiny = 4.0 * n * n * _ETA             # underflow in a matrix product (Frobenius)
        up = 1.0 + 128 * _U                   # rounding of a bound expression (depth < 128)
        diag = np.arange(n)
        with np.errstate(all="ignore"):
            # Delta_hat(m)^T = m_hat I - A0^T - sum Z_j Aj^T, only to be factorised (its
            # rounding does not enter the bounds)
            coef = np.empty((K, m + 1), dtype=complex)
            coef[:, 0], coef[:, 1:] = -1.0, -Z
            Dt = (coef @ self._AT).reshape(K, n, n)
            Dt[:, diag, diag] += mh[:, None]
            finite = np.isfinite(Dt.sum(axis=(1, 2))) & np.isfinite(mh)
            XT, YT, q, parity, sing = _triangular_inverses(Dt, finite)
            dX = np.diagonal(XT, axis1=1, axis2=2)
            # det(X Y) = prod X_ii: the cone is centred at -arg(sign(P) prod X_ii)
            phase = -np.sum(np.angle(dX), axis=1) + np.pi * parity
            phase = (phase + np.pi) % (2 * np.pi) - np.pi
            # B = [M, A0 M, .., Am M] with M = fl(X Y); Aj M as one real product on the
            # (n, 2n) real view of M
            B = np.empty((K, m + 2, n, n), dtype=complex)
            np.matmul(XT.transpose(0, 2, 1), YT.transpose(0, 2, 1), out=B[:, 0])
            Bv = B.view(np.float64)
            np.matmul(self._Aall[None], Bv[:, :1], out=Bv[:, 1:])
            flat = B.reshape(K, m + 2, n * n)
            idx = q * n + diag                                      # entries (q_i, i)
            nX, nY = _fro(XT), _fro(YT)
            nB = _fro(flat, 1)                                       # (K, m + 2)
            tB = np.take_along_axis(flat, idx[:, None, :], axis=2).sum(axis=2)   # tr(P B_a)
            nM, nW = nB[:, 0], nB[:, 1:]
            eM = (gm * nX * nY + tiny) * up                         # ||X Y - M_hat||_F
            eW = (self.F[None, :] * (eM + gr * nM)[:, None] + tiny) * up   # ||Aj M - W_hat||
            nWe = (nW + eW) * up                                    # ||Aj X Y||_F
            tW = (abs_ub(tB[:, 1:]) + gn * sq * nW + sq * eW) * up  # |tr(P Aj X Y)|
            # Phi(m) = Delta(m) X Y - P^T and G = Delta'(m) X Y as combinations of B
            C = np.empty((K, 2, m + 2), dtype=complex)
            C[:, 0, 0], C[:, 0, 1], C[:, 0, 2:] = mh, -1.0, -Z
            C[:, 1, 0], C[:, 1, 1], C[:, 1, 2:] = 1.0, 0.0, self.taus * Z
            SG = C @ flat
            S = SG[:, 0]
            S[np.arange(K)[:, None], idx] -= 1.0
            nSG = _fro(SG, 1)
            aZ, aM = abs_ub(Z), abs_ub(mh)
            under = Z == 0                 # an underflowed exponential: |z_j| <= Zub only
            Wz = nWe[:, 1:]
            e0 = dm * (nM + eM) + aM * eM + eW[:, 0] \
                + np.sum(aZ * eW[:, 1:] + eps * aZ * Wz + np.where(under, Zub * Wz, 0.0), axis=1) \
                + ga * (aM * nM + nW[:, 0] + np.sum(aZ * nW[:, 1:], axis=1) + sq) \
                + (m + 2) * n * 4 * _ETA
            dt = self.taus_ub - self.taus + _U * self.taus
            e1 = eM + np.sum(self.taus * aZ * (eW[:, 1:] + eps * Wz) + dt * Zub * Wz
                             + np.where(under, self.taus_ub * Zub * Wz, 0.0), axis=1) \
                + ga * (nM + np.sum(self.taus * aZ * nW[:, 1:], axis=1)) + (m + 2) * n * 4 * _ETA
            e0, e1 = e0 * up, e1 * up
            tSG = abs_ub(np.take_along_axis(SG, idx[:, None, :], axis=2).sum(axis=2))
            f0 = (nSG[:, 0] + e0) * up                              # ||F(m)||_F
            t0 = (tSG[:, 0] + gn * sq * nSG[:, 0] + sq * e0) * up   # |tr F(m)|
            gF = (nSG[:, 1] + e1) * up                              # ||P Delta'(m) X Y||_F
            tG = (tSG[:, 1] + gn * sq * nSG[:, 1] + sq * e1) * up   # |tr(P Delta'(m) X Y)|
            # remainder of the first-order expansion: -sum_j z_j c_j(t) P Aj X Y with
            # |c_j| = |e^{-tau_j t} - 1 + tau_j t| <= (e - 2) (tau_j r)^2 for tau_j r <= 1
            x = r[:, None] * self.taus_ub * (1.0 + 2 * _U)
            too_long = np.any(x > 1.0, axis=1)
            c = Zub * (_E2 * x * x)
            omF = np.sum(c * Wz, axis=1) * up
            omT = np.sum(c * tW[:, 1:], axis=1) * up
            phiF = (f0 + r * gF + omF) * up
            T1 = (t0 + r * tG + omT) * up
            # the second-order term from |tr((P G)^2)| (small for a non-normal G whose norm
            # exceeds its trace), the k >= 3 tail by norms
            Gq = SG[:, 1].reshape(K, n, n)[np.arange(K)[:, None], q]          # P G
            tGG = (abs_ub(np.einsum("kij,kji->k", Gq, Gq)) + g2 * nSG[:, 1] * nSG[:, 1]
                   + e1 * (2.0 * nSG[:, 1] + e1)) * up                 # |tr((P G_exact)^2)|
            beta = (T1 + _tail(r, f0, gF, omF, tGG, phiF)) * up + n * 16 * _U + 1e-12
            bad = unsafe | sing | ~np.all(np.isfinite(dX), axis=1) | ~np.isfinite(f0)
            ok = (phiF < 1.0) & (beta < BETA) & ~bad & ~too_long
            # hopeless: even a segment shrunk to its midpoint would fail (the rounding of
            # Delta X Y alone, through the norm or the trace, is too large): balls must decide
            beta0 = t0 + f0 * f0 / (2.0 * (1.0 - f0))
            hopeless = ~((f0 < 0.5) & (beta0 < 0.75 * BETA)) | bad
            need = self._need(r, f0, t0, gF, tG, omF, omT, tGG)
        return ok, phase, hopeless, need

    def _need(self, r, f0, t0, gF, tG, omF, omT, tGG):
        """Into how many pieces (1, 2, 4, .., 64) a segment should be cut for its pieces to pass,
        predicted from the midpoint's values (the norms scale with r, the remainders with r^2)."""
        k = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0])[:, None]
        rk, ok2 = r / k, omF / (k * k)
        phi = f0 + rk * gF + ok2
        b = t0 + rk * tG + omT / (k * k) + _tail(rk, f0, gF, ok2, tGG, phi)
        fits = (phi < 0.95) & (b < _TARGET * BETA) & (r * self.taus_ub.max(initial=0.0) <= k)
        first = np.argmax(fits, axis=0)
        return np.where(fits.any(axis=0), k[first, 0], 64.0)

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


def _tail(r, f0, gF, omF, tGG, phi):
    r"""Upper bound of |log det(I + F) - tr F| over a segment, ||F||_F <= phi < 1 (else inf or
    nan: not accepted):  sum_{k>=2} |tr F^k| / k with |tr F^k| <= ||F||_F^2 ||F||_2^{k-2}, or
    |tr F^2| / 2 + ||F||_F^2 ||F||_2 / (3 (1 - ||F||_2)) with F = F(m) + t G + Rem and
    |tr F^2| <= r^2 |tr G^2| + f0^2 + 2 f0 (r ||G|| + omF) + omF (2 r ||G|| + omF)."""
    up = 1.0 + 64 * _U
    with np.errstate(all="ignore"):
        rg = r * gF
        q2 = (r * r * tGG + f0 * f0 + 2.0 * f0 * (rg + omF) + omF * (2.0 * rg + omF)) * up
        first = phi * phi / (2.0 * (1.0 - phi)) * up
        second = (0.5 * q2 + phi * phi * phi / (3.0 * (1.0 - phi))) * up
        return np.where(phi < 1.0, np.minimum(first, second), np.inf)


def _triangular_inverses(Dt, finite):
    """For each matrix D of the stack (given as the C-ordered transposes Dt, overwritten):
    LAPACK getrf P D = L U in place, then U^{-1} and L^{-1} in place (trtri); returns the
    transposes XT, YT of X = triu(U^{-1}) and Y = unit lower triangular L^{-1}, the row order q
    ((P D)[i] = D[q[i]]) and the parity of P.  Any float X, Y of these shapes are fine:
    det(P D X Y) = sign(P) det D prod X_ii exactly.  Matrices that are not ``finite`` or
    singular get X = Y = I (flagged)."""
    K, n, _ = Dt.shape
    piv = np.empty((K, n), dtype=np.int64)
    qf = np.empty((K, n))
    sing = ~finite
    base = np.arange(n)
    col = base.astype(float)[:, None]
    for k in range(K):
        if sing[k]:
            continue
        a = Dt[k].T                                 # D itself, Fortran ordered: no copy
        lu, p, info = _getrf(a, overwrite_a=1)
        u, info_u = _trtri(lu, lower=0, overwrite_c=1)
        lo, info_l = _trtri(u, lower=1, unitdiag=1, overwrite_c=1)
        if info or info_u or info_l or not np.may_share_memory(lo, a):
            sing[k] = True        # (or the wrappers copied: then nothing was inverted in place)
            continue
        piv[k] = p
        qf[k] = _laswp(col, p)[:, 0]              # the row order q: (P D)[i] = D[q[i]]
    Dt[sing] = np.eye(n)
    piv[sing] = base
    qf[sing] = base
    # Dt[k] holds (U^{-1} upper + L^{-1} strictly lower)^T
    XT = np.tril(Dt)
    YT = np.triu(Dt, 1)
    YT[:, base, base] = 1.0
    q = qf.astype(np.int64)
    parity = np.count_nonzero(piv != base, axis=1) & 1       # one transposition per pivot move
    return XT, YT, q, parity, sing
