r"""Batch kernel: many scalar quasi-polynomials at once (one sample of a sweep each).

For a batch of B systems of one structure, det Delta_b(s) is the scalar quasi-polynomial

    f_b(s) = sum_k p_{bk}(s) exp(-h_{bk} s),    term 0 the principal one (h = 0, degree n),

with coefficients from the determinant expansion of :func:`delaystab._linalg.det_expansion` on the
balanced matrices (run for the whole batch at once by :mod:`._detbatch`, bitwise the same
coefficients and proven radii).  All
arrays carry the batch as their last axis, so every operation below is one numpy call over the whole
batch (the layout of the chart grid fill).

Two vectorised algorithms work on it:

* :meth:`QPBatch.newton` -- Newton ``lam <- lam - f/f'`` from many starting values per sample (the
  chart grid fill's kernel, ``charts._qp.newton_qp``);
* :meth:`QPBatch.count_right` -- the number of roots with Re s > gamma_b of every sample, by the
  argument principle on the line Re s = gamma_b and a large right half-circle.  It is a proof, not
  an estimate (the same argument as :mod:`delaystab.certify`, in floating point with a priori
  rounding bounds instead of ball arithmetic, and with first-order step control):

  - *line*: march omega = 0 .. Omega.  With |s| <= rho on a step [omega_a, omega_b], the exact f
    varies by at most (omega_b - omega_a) D(rho), D(rho) = sum_k w_k (|p_k'|(rho) + h_k |p_k|(rho)),
    w_k = exp(-h_k gamma) and |p|(r) = sum_j (|c_j| + rad_j) r^j (coefficient radii included);
    the computed values differ from the exact ones by at most E(rho) (coefficient radii plus
    8 (n + 4 + h rho) u sum_k w_k |p_k|(rho) for Horner, exponentials and the rounded delays).  A
    step is taken only if (omega_b - omega_a) D + 2 E <= 0.95 |f(omega_a)|: the exact f on the step
    and both computed end values then lie in one disk that excludes 0, so the continuous change
    of arg f on the step equals the principal value of arg(f_b / f_a).  f(gamma) is real; its sign
    is certified by |f(gamma)| > E.
  - *arc*: on |s - gamma| = Omega, Re s >= gamma, f = L s^n (1 + q) with
    |q| <= sum_j a_j |s|^{-j} (a_j: the coefficient magnitudes of s^{n-j}, weighted by w_k, over
    |L| - rad_L).  Omega - |gamma| = 3 max_j a_j^{1/j} gives |q| <= 1/2 (and no root beyond it):
    the arc adds 2 n atan2(Omega, gamma) + 2 Arg(f(gamma + i Omega) / (L (gamma + i Omega)^n)).
  - f has real coefficients, so the lower half mirrors the upper:
    count = (n atan2(Omega, gamma) + Arg(...) - Theta) / pi, Theta the arg change along the line.

  A sample whose line passes too close to a root (no admissible step), whose count is not an
  integer to rounding, or which exceeds the step budget is *undecided* (``-1``): the caller falls
  back to :func:`delaystab.count_roots` (ball arithmetic) there.
"""
from __future__ import annotations

import math

import numpy as np

from .. import _checks
from .._linalg import UNIT_ROUNDOFF, balance_scaling, expansion_cost
from ..charts._qp import newton_qp
from ._detbatch import det_expansion_batch

__all__ = ["QPBatch", "batchable"]

_SAFETY = 0.95          # accepted enclosure radius / |f(omega_a)| on a line step
_TINY = 1e-200          # coefficient radii below this are folded into one absolute bound
_MAX_STEPS = 20000      # per sample and line; beyond it the count is undecided
_MEMORY = 64e6          # bytes of live expansion tensors per sub-batch


def batchable(n: int, m: int) -> bool:
    """Whether systems with n states and m delays go through the batch (else ``spectrum``):
    within the determinant expansion's limits (``_checks.MAX_EXPANSION_STATES`` states,
    ``MAX_EXPANSION_BYTES`` for one system)."""
    return (n <= _checks.MAX_EXPANSION_STATES
            and expansion_cost(n, m, check=False) <= _checks.MAX_EXPANSION_BYTES)


def _horner_real(C, x):
    """sum_j C[j] x^(D-1-j) for C (D, M) descending, x (M,) real."""
    acc = C[0].copy()
    for j in range(1, C.shape[0]):
        acc *= x
        acc += C[j]
    return acc


class QPBatch:
    """Scalar characteristic quasi-polynomials of a batch of systems of one structure.

    Parameters
    ----------
    P : ndarray, shape (K, n + 1, B)
        Coefficients of p_{bk} in descending powers of s; term 0 is the principal term (degree n,
        leading coefficient nonzero, delay 0), the others have degree < n (retarded).
    R : ndarray, shape (K, n + 1, B)
        Proven radii of the coefficients (zeros for exact ones).
    H : ndarray, shape (K, B)
        Delays h_{bk} >= 0 (H[0] == 0).
    extra : ndarray, shape (B,), optional
        Absolute bound of the coefficients left out of P (radii below 1e-200 of monomials that are
        zero in every sample), folded into the rounding bound.
    zdeg : int
        Largest total degree in the exponentials of a left-out monomial (n for det expansions).

    Raises
    ------
    ValueError
        Shapes disagree, a delay is negative, or the quasi-polynomial is not retarded.
    """

    def __init__(self, P, R, H, extra=None, zdeg=0):
        P = np.ascontiguousarray(P, dtype=float)
        R = np.ascontiguousarray(R, dtype=float)
        H = np.ascontiguousarray(H, dtype=float)
        if P.ndim != 3 or R.shape != P.shape or H.shape != (P.shape[0], P.shape[2]):
            raise ValueError(f"QPBatch: P {P.shape}, R {R.shape}, H {H.shape} do not fit")
        if np.any(H < 0) or np.any(H[0] != 0):
            raise ValueError("QPBatch: delays must be >= 0 and the principal term's delay 0")
        if np.any(P[0, 0] == 0) or np.any(P[1:, 0] != 0) or np.any(R[1:, 0] != 0):
            raise ValueError("QPBatch: not retarded (the principal term must have the highest "
                             "degree, strictly)")
        self.P, self.R, self.H = P, R, H
        self.K, D, self.B = P.shape
        self.n = D - 1
        self.extra = np.zeros(self.B) if extra is None else np.asarray(extra, dtype=float)
        self.zdeg = int(zdeg)
        self.Pabs = np.abs(P) + R
        # derivative coefficients (descending): c_j (n - j), j = 0..n-1
        self.dpow = np.arange(self.n, 0, -1, dtype=float)
        self._terms_cache = None

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_systems(cls, systems) -> "QPBatch":
        """The batch of ``det Delta`` of LinearDDEs with one number of states and of delays.

        Parameters
        ----------
        systems : sequence of LinearDDE
            Each expanded as by ``det_expansion(..., bound=True)`` after the exact (powers of two)
            balancing similarity, which keeps the rounding radii small.

        Returns
        -------
        QPBatch

        Raises
        ------
        ValueError
            Empty batch, or the systems differ in their number of states or delays.
        """
        systems = list(systems)
        if not systems:
            raise ValueError("QPBatch.from_systems: empty batch")
        n, m = systems[0].n, len(systems[0].delays)
        B = len(systems)
        A0 = np.empty((n, n, B))
        As = np.empty((m, n, n, B))
        taus = np.empty((B, m))
        for b, dde in enumerate(systems):
            if dde.n != n or len(dde.delays) != m:
                raise ValueError("QPBatch.from_systems: all systems must have the same number of "
                                 f"states and delays ({n}, {m}); got ({dde.n}, {len(dde.delays)})")
            mats = dde.matrices
            d = balance_scaling(mats)
            D = d[None, :] / d[:, None]
            A0[:, :, b] = mats[0] * D
            for j in range(m):
                As[j, :, :, b] = mats[j + 1] * D
            taus[b] = dde.taus
        # the recursion's live tensors per sample (expansion_cost; x2 for the new row's): expand
        # in sub-batches that stay within _MEMORY bytes
        step = max(1, int(_MEMORY // (2 * expansion_cost(n, m, check=False))))
        parts = [det_expansion_batch(A0[:, :, i:i + step], As[..., i:i + step])
                 for i in range(0, B, step)]
        C = np.concatenate([p[0] for p in parts], axis=-1).reshape(n + 1, -1, B)
        Rd = np.concatenate([p[1] for p in parts], axis=-1).reshape(n + 1, -1, B)
        # C: (n+1 ascending powers of s, monomials in z, B)
        keep = np.any((C != 0) | (Rd > _TINY), axis=(0, 2))
        keep[0] = True                       # the principal term (no exponential)
        extra = np.sum(np.where(keep[None, :, None], 0.0, Rd), axis=(0, 1))
        if m:
            idx = np.array(np.unravel_index(np.flatnonzero(keep), (n + 1,) * m)).T.reshape(-1, m)
        else:
            idx = np.zeros((1, 0), dtype=np.intp)
        P = np.transpose(C[::-1, keep, :], (1, 0, 2))   # (K, n+1 descending, B)
        R = np.transpose(Rd[::-1, keep, :], (1, 0, 2))
        H = (idx.astype(float) @ taus.T) if m else np.zeros((1, B))
        return cls(P, R, H, extra=extra, zdeg=n)

    @classmethod
    def from_quasipolynomials(cls, qps) -> "QPBatch":
        """The batch of retarded QuasiPolynomials with one degree and one number of terms.

        Parameters
        ----------
        qps : sequence of QuasiPolynomial
            Exact coefficients (radii zero); the smallest delay is shifted to 0 (a factor without
            zeros).

        Returns
        -------
        QPBatch

        Raises
        ------
        ValueError
            Empty batch, a neutral/advanced quasi-polynomial, or differing structures.
        """
        qps = list(qps)
        if not qps:
            raise ValueError("QPBatch.from_quasipolynomials: empty batch")
        n, K = qps[0].degree, len(qps[0].delays)
        P = np.zeros((K, n + 1, len(qps)))
        H = np.zeros((K, len(qps)))
        for b, q in enumerate(qps):
            q.require_retarded("sweep")
            if q.degree != n or len(q.delays) != K:
                raise ValueError("QPBatch.from_quasipolynomials: all quasi-polynomials must have "
                                 "the same degree and number of terms")
            for k, (h, p) in enumerate(q.terms):
                P[k, n + 1 - len(p):, b] = p
                H[k, b] = h - q.delays[0]
        return cls(P, np.zeros_like(P), H)

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(self, s, c):
        """f and f' at points s (M,) of samples c (M,).

        Parameters
        ----------
        s : complex ndarray, shape (M,)
        c : int ndarray, shape (M,)
            Sample index of each point.

        Returns
        -------
        (f, fp, mag) : complex, complex, float ndarrays of shape (M,)
            mag = sum_k |p_k|(|s|) |exp(-h_k s)| (term-wise magnitude: |f| below ~1e-13 mag is
            rounding noise).
        """
        return self._eval(self.P[:, :, c], self.Pabs[:, :, c], self.H[:, c], np.asarray(s, complex))

    def _eval(self, G, Gabs, Hc, s):
        f = fp = None
        a = np.abs(s)
        mag = 0.0
        for k in range(self.K):
            p = G[k, 0] + 0j
            dp = np.zeros_like(s)
            for d in range(1, self.n + 1):
                dp = dp * s + p
                p = p * s + G[k, d]
            if k == 0:
                f, fp = p, dp
                mag = _horner_real(Gabs[0], a)
            else:
                e = np.exp(-Hc[k] * s)
                f = f + p * e
                fp = fp + (dp - Hc[k] * p) * e
                mag = mag + _horner_real(Gabs[k], a) * np.abs(e)
        return f, fp, mag

    def newton(self, lam, c, *, maxit: int = 40):
        """Newton's method lam <- lam - f/f' from starting values lam (M,) for samples c (M,).

        The iteration is the chart grid fill's kernel (``delaystab.charts._qp.newton_qp``, Horner
        per term, vectorised); a limit counts as a root only when |f(lam)| <= 1e-10 of the
        term-wise magnitude (backward error at the rounding level).

        Parameters
        ----------
        lam : complex array_like, shape (M,)
        c : int array_like, shape (M,)
        maxit : int

        Returns
        -------
        (lam, ok) : complex ndarray (M,), bool ndarray (M,)
            NaN where Newton did not converge to a root.
        """
        lam = np.array(lam, dtype=complex).ravel()
        c = np.asarray(c, dtype=np.intp).ravel()
        # tol: error left after the last step below 1e-13 relative (rounding level)
        lam, ok = newton_qp(self._terms, self.H.T, c, lam, tol=1e-13, maxit=maxit)
        good = np.flatnonzero(ok)
        if good.size:
            f, _, mag = self.evaluate(lam[good], c[good])
            with np.errstate(invalid="ignore"):
                ok[good[~(np.abs(f) <= 1e-10 * mag)]] = False
        lam[~ok] = np.nan
        return lam, ok

    @property
    def _terms(self):
        """Per term its (B, n + 1) descending coefficients: newton_qp's layout."""
        if self._terms_cache is None:
            self._terms_cache = tuple(np.ascontiguousarray(self.P[k].T) for k in range(self.K))
        return self._terms_cache

    # -- certified count right of a line ------------------------------------------------------
    def _weighted(self, gamma):
        """Per sample: magnitude polynomials on the line Re s = gamma (descending, (n+1, B))."""
        with np.errstate(over="ignore"):
            w = np.exp(-self.H * gamma[None, :])                      # (K, B) = |e^{-h s}|
        M = np.einsum("kjb,kb->jb", self.Pabs, w)                     # sum_k w_k |p_k|
        Mh = np.einsum("kjb,kb->jb", self.Pabs, w * self.H)           # sum_k w_k h_k |p_k|
        Dp = np.einsum("kjb,kb->jb", self.Pabs[:, :-1] * self.dpow[None, :, None], w)
        Dp = np.concatenate([np.zeros((1, self.B)), Dp], axis=0)      # |p'| (one degree less)
        Rw = np.einsum("kjb,kb->jb", self.R, w)
        return w, M, Mh, Dp, Rw

    def count_right(self, gamma, *, max_steps: int = _MAX_STEPS):
        """Certified number of roots with Re s > gamma_b of every sample (-1 where undecided).

        Parameters
        ----------
        gamma : float or ndarray, shape (B,)
            The line of each sample.
        max_steps : int
            Step budget per sample.

        Returns
        -------
        (count, steps) : int ndarray (B,), int ndarray (B,)
            ``count[b] == -1``: undecided (a root on or very near the line, or the budget ran out).
        """
        B, n, K = self.B, self.n, self.K
        gamma = np.broadcast_to(np.asarray(gamma, dtype=float), (B,)).copy()
        count = np.full(B, -1, dtype=np.int64)
        steps = np.zeros(B, dtype=np.int64)
        if not np.all(np.isfinite(gamma)):
            raise ValueError("count_right: gamma must be finite")
        u = UNIT_ROUNDOFF
        with np.errstate(all="ignore"):
            w, M, Mh, Dp, Rw = self._weighted(gamma)
            hmax = np.max(self.H, axis=0)
            # D(rho) = |f'| bound, E(rho) = rounding bound: descending polynomials in rho
            Dpoly = (Dp + Mh) * (1.0 + 1e-10)
            zb = np.exp(np.maximum(0.0, -gamma) * hmax) ** self.zdeg
            # E = 8u (n + 4) M + 8u rho Mh + radii + folded tiny radii (1 + rho)^n zb
            Epoly = 8 * u * (n + 4) * M + Rw
            Epoly[:-1] += 8 * u * Mh[1:]                              # rho * Mh: shift one power
            Epoly = Epoly * (1.0 + 1e-10)
            extra = self.extra * zb
            # arc radius: |q| <= 1/2 beyond Omega - |gamma| = 3 max_j a_j^(1/j)
            L = self.P[0, 0]
            Llo = np.abs(L) - self.R[0, 0]
            a = M[1:] / Llo                                           # a_j, j = 1..n
            jj = np.arange(1, n + 1, dtype=float)[:, None]
            r_arc = 3.0 * np.max(np.where(a > 0, a, 0.0) ** (1.0 / jj), axis=0) if n else np.zeros(B)
            Omega = np.abs(gamma) + np.maximum(r_arc, 1.0)
            okL = Llo > 0
            # start on the real axis: f(gamma) real with a certified sign
            f0, _, _ = self._eval(self.P, self.Pabs, self.H, gamma + 0j)
            E0 = _horner_real(Epoly, np.abs(gamma)) + extra * (1 + np.abs(gamma)) ** n
            start_ok = okL & np.isfinite(f0.real) & (np.abs(f0.real) > E0)
            act = np.flatnonzero(start_ok)
            fa = f0[act]
            om = np.zeros(act.size)
            theta = np.zeros(act.size)
            nst = np.zeros(act.size, dtype=np.int64)
            # first trial step from the bounds at rho = |gamma|
            D0 = _horner_real(Dpoly[:, act], np.abs(gamma[act]))
            trial = np.maximum((_SAFETY * np.abs(fa) - 2 * E0[act]) / D0, 0.0)
            G, Gabs, Hc = self.P[:, :, act], self.Pabs[:, :, act], self.H[:, act]
            g, Om, Dq, Eq, ex = gamma[act], Omega[act], Dpoly[:, act], Epoly[:, act], extra[act]
            while act.size:
                ob = np.minimum(om + trial, Om)
                rho = np.hypot(g, ob) * (1.0 + 4 * u)
                Dv = _horner_real(Dq, rho)
                Ev = _horner_real(Eq, rho) + ex * (1.0 + rho) ** n
                room = _SAFETY * np.abs(fa) - 2.0 * Ev
                dlt = np.minimum(room / Dv, ob - om)          # within [om, ob]: the bound holds
                good = np.isfinite(dlt) & (dlt > 1e-13 * (1.0 + Om)) & (room > 0)
                obn = np.where(good, np.where(dlt >= ob - om, ob, om + dlt), om)
                s = g + 1j * obn
                fb, _, _ = self._eval(G, Gabs, Hc, s)
                theta = theta + np.where(good, np.angle(fb / fa), 0.0)
                fa = np.where(good, fb, fa)
                om = obn
                nst += 1
                # grow the next trial step (the bound is pessimistic far out)
                trial = np.where(good, 2.0 * np.maximum(dlt, 1e-300), 0.0)
                fin = good & (om >= Om)
                dead = ~good | (nst >= max_steps) | ~np.isfinite(fa)
                if np.any(fin):
                    i = act[fin]
                    A = np.angle(fa[fin]) - np.angle(self.P[0, 0, i]) - n * np.arctan2(Om[fin], g[fin])
                    A = (A + np.pi) % (2 * np.pi) - np.pi
                    z = (n * np.arctan2(Om[fin], g[fin]) + A - theta[fin]) / np.pi
                    zr = np.rint(z)
                    # the computed end value must stay within a quarter of |L s^n| of L s^n
                    logsn = np.log(Llo[i]) + n * np.log(np.hypot(g[fin], Om[fin]))
                    valid = (np.abs(z - zr) < 0.25) & (np.log(Ev[fin] + 1e-300) < logsn + math.log(0.25))
                    count[i[valid]] = zr[valid].astype(np.int64)
                    steps[i] = nst[fin]
                steps[act[dead & ~fin]] = nst[dead & ~fin]
                keep = ~fin & ~dead
                act, fa, om, theta, nst, trial = act[keep], fa[keep], om[keep], theta[keep], nst[keep], trial[keep]
                G, Gabs, Hc = G[:, :, keep], Gabs[:, :, keep], Hc[:, keep]
                g, Om, Dq, Eq, ex = g[keep], Om[keep], Dq[:, keep], Eq[:, keep], ex[keep]
        return count, steps
