r"""Linear-algebra kernels shared by the analyses: one definition of each.

* :func:`balance_scaling` / :func:`balance` -- the diagonal similarity that balances
  |A0| + sum |Aj| (hydraulic states mix metres and pascals: raw entries span ten decades);
* :func:`norm_table` / :func:`matrix_root_bound` -- the one proven root bound
  |s| <= ||A0|| + sum ||Aj|| e^{-g tau_j}, Re s <= mu(A0) + ..., smallest over the 1-, 2-, inf-norms
  of the given and the balanced matrices;
* :func:`residual_scale`, :func:`hadamard_scale` -- the magnitudes against which a residual of
  Delta(lambda) or det Delta(lambda) is small;
* :func:`det_expansion` -- det(sI - A0 - sum Aj z_j) as an exact-structure polynomial in
  (s, z_1..z_m), optionally with a proven bound on its rounding error;
* :func:`blas_single` -- single-threaded BLAS inside hot loops of small eigenproblems.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from fractions import Fraction

import numpy as np
from scipy.linalg import matrix_balance
from threadpoolctl import ThreadpoolController

from . import _checks

__all__ = ["balance_scaling", "balance", "norm_table", "matrix_root_bound", "residual_scale",
           "hadamard_scale", "det_expansion", "expansion_cost", "blas_single", "UNIT_ROUNDOFF",
           "imag_table", "imag_root_bound",
           "gamma"]

UNIT_ROUNDOFF = 2.0 ** -53      # binary64
_ETA = 2.0 ** -1074             # smallest subnormal: absolute underflow error per product


def gamma(k: int) -> float:
    """Higham's gamma_k = k u / (1 - k u): relative error bound of a k-term product."""
    ku = k * UNIT_ROUNDOFF
    return ku / (1.0 - ku)


# ---------------------------------------------------------------------------------------------
# Balancing
# ---------------------------------------------------------------------------------------------
def balance_scaling(mats) -> np.ndarray:
    """Diagonal scaling d (powers of 2) such that D^{-1} (sum_j |A_j|) D is balanced, D = diag(d).

    Parameters
    ----------
    mats : sequence of (n, n) arrays
        A0, A1, ..., Am.

    Returns
    -------
    ndarray, shape (n,)
        All ones when no scaling helps (n = 1, diagonal matrices) or balancing fails; otherwise
        finite positive powers of two (the similarity is exact in floating point).
    """
    S = sum(np.abs(np.asarray(A, dtype=float)) for A in mats)
    n = S.shape[0]
    if n == 1 or not np.any(S - np.diag(np.diag(S))):
        return np.ones(n)
    _, (d, _) = matrix_balance(S, permute=False, separate=True)
    d = np.asarray(d, dtype=float)
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        return np.ones(n)
    return d


def balance(dde):
    """The balanced similar system and its scaling: ``(dde.scaled(d), d)``.

    The spectrum is invariant; the balanced matrices keep Newton, the residuals and the root bound
    well conditioned.

    Parameters
    ----------
    dde : LinearDDE

    Returns
    -------
    (LinearDDE, ndarray)
        The scaled system (``dde`` itself when d is all ones) and d.
    """
    d = balance_scaling(dde.matrices)
    if np.all(d == 1.0):
        return dde, d
    return dde.scaled(d), d


# ---------------------------------------------------------------------------------------------
# Root bounds
# ---------------------------------------------------------------------------------------------
def _similar_sets(mats):
    """The matrices as given and, when it differs, their balanced similarity D^{-1} Aj D."""
    mats = [np.asarray(A, dtype=float) for A in mats]
    scalings = [np.ones(mats[0].shape[0])]
    d = balance_scaling(mats)
    if not np.all(d == 1.0):
        scalings.append(d)
    return [[(A * d[None, :]) / d[:, None] for A in mats] for d in scalings]


def norm_table(mats) -> np.ndarray:
    """Rows (||A0||, mu(A0), ||A1||, .., ||Am||) for the 1-, 2-, inf-norms of the given matrices and
    of their balanced similarity transform (independent of re_min: compute once per system)."""
    rows = []
    for sc in _similar_sets(mats):
        A0 = sc[0]
        dg = np.diag(A0)
        for ord_ in (1, 2, np.inf):
            norms = [np.linalg.norm(A, ord_) for A in sc]
            if ord_ == 1:
                mu = np.max(dg + np.sum(np.abs(A0), axis=0) - np.abs(dg))
            elif ord_ == np.inf:
                mu = np.max(dg + np.sum(np.abs(A0), axis=1) - np.abs(dg))
            else:
                mu = np.max(np.linalg.eigvalsh(0.5 * (A0 + A0.T)))
            rows.append([norms[0], mu] + norms[1:])
    return np.array(rows, dtype=float)


def matrix_root_bound(table, taus, g: float):
    """(R, X): |s| <= R and Re s <= X for every root with Re s >= g of x' = A0 x + sum Aj x(t - tau_j).

    From s v = (A0 + sum Aj e^{-s tau_j}) v: |s| <= ||A0|| + sum ||Aj|| e^{-g tau_j} and
    Re s <= mu(A0) + sum ||Aj|| e^{-g tau_j} for any induced norm and its logarithmic norm mu, also
    after a similarity; the smallest bound of each kind over ``table`` (:func:`norm_table`) is kept,
    inflated for the rounding of the norms.

    Returns
    -------
    (float, float)
        (inf, inf) when e^{-g tau} overflows.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        w = np.exp(-g * np.asarray(taus, dtype=float))
        tail = table[:, 2:] @ w if table.shape[1] > 2 else np.zeros(table.shape[0])
    R_best = float(np.min(table[:, 0] + tail))
    X_best = float(np.min(table[:, 1] + tail))
    if not (math.isfinite(R_best) and math.isfinite(X_best)):
        return math.inf, math.inf
    R_best = R_best * (1.0 + 1e-10)
    X_best = X_best + abs(X_best) * 1e-10 + 1e-10 * R_best
    return R_best, X_best


def imag_table(mats) -> np.ndarray:
    """Rows (||(A0 - A0^T)/2||_2, ||A1||_2, .., ||Am||_2) of the given matrices and of their balanced
    similarity transform, for :func:`imag_root_bound`."""
    rows = []
    for sc in _similar_sets(mats):
        rows.append([np.linalg.norm(0.5 * (sc[0] - sc[0].T), 2)]
                    + [np.linalg.norm(A, 2) for A in sc[1:]])
    return np.array(rows, dtype=float)


def imag_root_bound(table, taus, g: float) -> float:
    """Y with |Im s| <= Y for every root with Re s >= g (the numerical range).

    A root s has a unit vector v with s = v* (A0 + sum Aj e^{-s tau_j}) v, and Im v* A0 v =
    v* K v with K = (A0 - A0^T)/(2i) Hermitian, so |Im s| <= ||K||_2 + sum ||Aj||_2 e^{-g tau_j},
    also after a similarity (the smallest over ``table`` of :func:`imag_table` is kept, inflated
    for the rounding of the norms).  For a stiff, nearly symmetric A0 this is far below the
    modulus bound of :func:`matrix_root_bound` (diag(-1e10, -1): about 1 instead of 1e10).
    Returns inf when e^{-g tau} overflows.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        w = np.exp(-g * np.asarray(taus, dtype=float))
        tail = table[:, 1:] @ w if table.shape[1] > 1 else np.zeros(table.shape[0])
    Y = float(np.min(table[:, 0] + tail))
    if not math.isfinite(Y):
        return math.inf
    return Y * (1.0 + 1e-10) + 1e-300


# ---------------------------------------------------------------------------------------------
# Residual scales
# ---------------------------------------------------------------------------------------------
def residual_scale(dde, lam) -> np.ndarray:
    """|lambda| + ||A0||_2 + sum ||Aj||_2 e^{-Re(lambda) tau_j}: the size of the terms of Delta(lambda).

    sigma_min(Delta(lambda)) divided by this is the relative backward error of a computed root.
    """
    lam = np.asarray(lam, dtype=complex)
    scale = np.abs(lam) + np.linalg.norm(dde.A0, 2)
    for t, A in dde.delays:
        scale = scale + np.linalg.norm(A, 2) * np.exp(-lam.real * t)
    return scale


def hadamard_scale(dde, s, d=None) -> float:
    """prod_i ||row_i(D^{-1} (|s| I + |A0| + sum_j |e^{-s tau_j}| |Aj|) D)||_2, D = diag(d).

    The Hadamard bound of |det Delta(s)| from the magnitudes of the terms (before cancellation),
    after the balancing similarity (which leaves det Delta unchanged): the natural magnitude
    against which a residual |det Delta(s)| is small.
    """
    s = complex(s)
    T = np.abs(dde.A0) + abs(s) * np.eye(dde.n)
    for tau, A in dde.delays:
        T = T + math.exp(-s.real * tau) * np.abs(A)
    if d is not None:
        T = T * (d[None, :] / d[:, None])
    return float(np.prod(np.sqrt(np.einsum("ij,ij->i", T, T))))


# ---------------------------------------------------------------------------------------------
# Determinant expansion
# ---------------------------------------------------------------------------------------------
def expansion_cost(n: int, m: int, *, check: bool = True) -> float:
    """Peak bytes of :func:`det_expansion` for n states and m delays (refused beyond the limits).

    The Laplace recursion keeps, at row r, one (n+1)^(m+1) tensor (signed and absolute) per
    column subset of size r: at most C(n, n/2) of them.

    Parameters
    ----------
    n, m : int
        States and distinct delays.
    check : bool
        Raise ``ValueError`` (naming the limit) instead of returning an oversized cost.

    Returns
    -------
    float
        Estimated peak memory in bytes.
    """
    peak = float(math.comb(n, n // 2)) * 16.0 * float(n + 1) ** (m + 1)
    if check and (n > _checks.MAX_EXPANSION_STATES or peak > _checks.MAX_EXPANSION_BYTES):
        raise ValueError(
            f"the exact expansion of det(Delta) for n = {n} states and {m} delay(s) would need "
            f"~{peak / 1e6:.3g} MB and ~2^{n} products; it is limited to n <= "
            f"{_checks.MAX_EXPANSION_STATES} states and {_checks.MAX_EXPANSION_BYTES / 1e6:g} MB "
            "(_checks.MAX_EXPANSION_STATES / MAX_EXPANSION_BYTES); evaluate det(Delta) from the "
            "matrices instead (characteristic_function, delaystab.certify)")
    return peak


def _laplace(E, Eabs, n: int, m: int, shape):
    """Laplace expansion by minors over column subsets of the matrix of linear forms E
    (n, n, m + 2); with Eabs the same recursion on |entries| runs alongside (stacked on axis 0).
    Works on float or (exact) Python-integer object arrays."""
    exact = E.dtype == object
    k0 = 1 if Eabs is None else 2
    src = [tuple([slice(None)] + [slice(0, n) if k == d else slice(None) for k in range(m + 1)])
           for d in range(m + 1)]
    dst = [tuple([slice(None)] + [slice(1, n + 1) if k == d else slice(None) for k in range(m + 1)])
           for d in range(m + 1)]
    one = np.zeros((k0,) + shape, dtype=object if exact else float)
    if exact:
        one[...] = 0
    one[(slice(None),) + (0,) * (m + 1)] = 1
    dets = {0: one}
    for r in range(n):
        new: dict = {}
        for S, P in dets.items():
            for c in range(n):
                if (S >> c) & 1:
                    continue
                e = E[r, c]
                nz = [k for k in range(m + 2) if e[k] != 0]
                if not nz:
                    continue          # structural zero: contributes exactly nothing
                # sign: number of columns of the minor to the right of c
                sgn = -1 if bin(S >> (c + 1)).count("1") % 2 else 1
                w = np.stack([sgn * e, Eabs[r, c]]) if Eabs is not None else (sgn * e)[None, :]
                out = None
                for k in nz:
                    wk = w[:, k].reshape((k0,) + (1,) * (m + 1))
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
        full = np.zeros((k0,) + shape, dtype=object if exact else float)
        if exact:
            full[...] = 0
    return full


def det_expansion(A0, As, *, bound: bool = False, exact: bool = False):
    r"""Coefficients of det(s I - A0 - sum_j As[j] z_j) as a polynomial in (s, z_1, .., z_m).

    Laplace expansion by minors over column subsets (2^n n products of sparse polynomials), so
    every coefficient is an exact sum of products of the entries: no interpolation error, but a
    cost exponential in n (callers limit n).

    Parameters
    ----------
    A0 : (n, n) array
    As : (m, n, n) array or sequence of (n, n) arrays
    exact : bool
        Exact integer coefficients instead (see below).
    bound : bool
        Also return a proven bound on the rounding error of every coefficient: the same recursion
        on |entries| gives, coefficientwise, the sum of |products| over permutations, and the error
        analysis of sums of products (Higham, *Accuracy and Stability*, Lemmas 3.1/3.5) bounds the
        error by gamma_K times that sum, K = (m + 2) n (n + 1) / 2, plus an underflow term.

    Returns
    -------
    C : ndarray, shape (n+1,)*(m+1)
        C[d, i_1, .., i_m] is the coefficient of s^d z_1^i_1 ... z_m^i_m.
    rad : ndarray, same shape (only with ``bound=True``)
        |C_exact - C| <= rad coefficientwise.

    With ``exact=True`` the recursion runs on Python integers (the float entries scaled by a
    common power of two) and returns ``(Cint, shift)``: object array of ints with
    C_exact = Cint / 2^shift, the exact coefficients of the exact determinant (small n only).

    Raises
    ------
    ValueError
        The expansion overflows double precision, or it would need more than
        ``_checks.MAX_EXPANSION_STATES`` states or ``_checks.MAX_EXPANSION_BYTES`` of memory.
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    As = np.asarray(As, dtype=float).reshape(-1, n, n)
    m = As.shape[0]
    expansion_cost(n, m)
    shape = (n + 1,) * (m + 1)
    # entry (r, c) as the linear form [const, s, z_1..z_m]
    E = np.zeros((n, n, m + 2))
    E[:, :, 0] = -A0
    E[:, :, 1] = np.eye(n)
    for j in range(m):
        E[:, :, 2 + j] = -As[j]
    Eabs = np.abs(E)
    if exact:
        # every float is an integer times a power of two: scale all linear forms by 2^sigma
        # (det scales by 2^(n sigma)) and run the recursion on Python integers
        sigma = max(int(Fraction(float(x)).denominator).bit_length() - 1 for x in E.ravel())
        Ei = np.empty(E.shape, dtype=object)
        for idx in np.ndindex(*E.shape):
            Ei[idx] = int(Fraction(float(E[idx])) * (1 << sigma))
        full = _laplace(Ei, None, n, m, shape)
        return full[0], n * sigma
    full = _laplace(E, Eabs, n, m, shape)
    C, Cabs = full[0], full[1]
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(Cabs))):
        raise ValueError("system matrices are too large to expand det(Delta) in double precision "
                         "(overflow); rescale the states")
    if not bound:
        return C
    K = (m + 2) * n * (n + 1) // 2
    g = gamma(K)
    rel = g / (1.0 - g) * (1.0 + 8 * UNIT_ROUNDOFF)
    # absolute part: underflowed products, amplified by later rows (row sums of |entries|)
    rowsum = Eabs.sum(axis=(1, 2))
    eps_abs = 0.0
    for r in range(n):
        eps_abs = (1.0 + g) * (rowsum[r] * eps_abs + (m + 2) * (r + 1) * _ETA)
    # a monomial s^i z^k has i + |k| <= n: elsewhere the coefficient is structurally zero
    deg = sum(np.indices(shape))
    rad = rel * Cabs * (1.0 + 4 * UNIT_ROUNDOFF) + np.where(deg <= n, eps_abs * 2.0, 0.0)
    return C, rad


# ---------------------------------------------------------------------------------------------
# Threads
# ---------------------------------------------------------------------------------------------
_TPC = ThreadpoolController()


@contextmanager
def blas_single():
    """Limit BLAS to one thread for the duration.

    Small dense eigenproblems (50-300 wide) run several times slower with multi-threaded OpenBLAS
    on two cores; parameter sweeps parallelise across processes instead.
    """
    with _TPC.limit(limits=1, user_api="blas"):
        yield
