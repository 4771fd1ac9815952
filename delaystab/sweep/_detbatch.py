r"""Batched form of :func:`delaystab._linalg.det_expansion` (adapter, to be folded into it).

``det_expansion_batch(A0, As)`` runs the Laplace recursion of ``det_expansion`` with a trailing
batch axis: one pass of numpy calls expands det(s I - A0_b - sum_j As_b[j] z_j) for all b at once,
instead of one pass per system (the recursion is Python-bound: ~n 2^(n-1) small products).  Every
sample sees exactly the floating-point operations of ``det_expansion`` in the same order (entries
that are zero in one sample but not in another add exact zeros), so the coefficients *and* the
proven radii are bitwise those of ``det_expansion`` (tested); the error analysis is the one
documented there (Higham, Lemmas 3.1/3.5, K = (m + 2) n (n + 1) / 2).

This is a temporary second home of the one determinant expansion: the request to core is to let
``_linalg.det_expansion`` take the batch axis itself, after which this module goes.
"""
from __future__ import annotations

import numpy as np

from .._linalg import UNIT_ROUNDOFF, expansion_cost, gamma

__all__ = ["det_expansion_batch"]

_ETA = 2.0 ** -1074


def det_expansion_batch(A0, As):
    """Coefficients and proven radii of det(s I - A0_b - sum_j As_b[j] z_j) for a batch.

    Parameters
    ----------
    A0 : ndarray, shape (n, n, B)
    As : ndarray, shape (m, n, n, B)

    Returns
    -------
    (C, rad) : ndarrays of shape (n+1,)*(m+1) + (B,)
        As ``det_expansion(A0[..., b], As[..., b], bound=True)`` for every b.

    Raises
    ------
    ValueError
        The expansion overflows double precision in some sample, or one system is beyond
        ``det_expansion``'s limits (``_linalg.expansion_cost``).
    """
    A0 = np.asarray(A0, dtype=float)
    n, _, B = A0.shape
    As = np.asarray(As, dtype=float).reshape(-1, n, n, B)
    m = As.shape[0]
    expansion_cost(n, m)
    shape = (n + 1,) * (m + 1)
    E = np.zeros((n, n, m + 2, B))
    E[:, :, 0] = -A0
    E[:, :, 1] = np.eye(n)[:, :, None]
    for j in range(m):
        E[:, :, 2 + j] = -As[j]
    Eabs = np.abs(E)
    src = [tuple([slice(None)] + [slice(0, n) if k == d else slice(None) for k in range(m + 1)])
           for d in range(m + 1)]
    dst = [tuple([slice(None)] + [slice(1, n + 1) if k == d else slice(None) for k in range(m + 1)])
           for d in range(m + 1)]
    one = np.zeros((2,) + shape + (B,))
    one[(slice(None),) + (0,) * (m + 1)] = 1.0
    dets = {0: one}
    bshape = (2,) + (1,) * (m + 1) + (B,)
    for r in range(n):
        new: dict = {}
        for S, P in dets.items():
            for c in range(n):
                if (S >> c) & 1:
                    continue
                e = E[r, c]
                nz = np.flatnonzero(np.any(e != 0, axis=1))
                if nz.size == 0:
                    continue
                sgn = -1.0 if bin(S >> (c + 1)).count("1") % 2 else 1.0
                w = np.stack([sgn * e, Eabs[r, c]])           # (2, m+2, B)
                out = None
                for k in nz:
                    wk = w[:, k].reshape(bshape)
                    if k == 0:
                        t = wk * P
                        out = t if out is None else out + t
                    else:
                        if out is None:
                            out = np.zeros_like(P)
                        out[dst[k - 1]] = out[dst[k - 1]] + wk * P[src[k - 1]]
                T = S | (1 << c)
                new[T] = new[T] + out if T in new else out
        dets = new
        if not dets:
            break
    full = dets.get((1 << n) - 1)
    if full is None:
        full = np.zeros((2,) + shape + (B,))
    C, Cabs = full[0], full[1]
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(Cabs))):
        raise ValueError("system matrices are too large to expand det(Delta) in double precision "
                         "(overflow); rescale the states")
    K = (m + 2) * n * (n + 1) // 2
    g = gamma(K)
    rel = g / (1.0 - g) * (1.0 + 8 * UNIT_ROUNDOFF)
    rowsum = Eabs.sum(axis=(1, 2))                            # (n, B)
    eps_abs = np.zeros(B)
    for r in range(n):
        eps_abs = (1.0 + g) * (rowsum[r] * eps_abs + (m + 2) * (r + 1) * _ETA)
    deg = sum(np.indices(shape))[..., None]
    rad = rel * Cabs * (1.0 + 4 * UNIT_ROUNDOFF) + np.where(deg <= n, eps_abs * 2.0, 0.0)
    return C, rad
