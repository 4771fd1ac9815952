"""Chebyshev collocation (pseudospectral) discretisation of the infinitesimal generator.

For x'(t) = A0 x(t) + sum_j Aj x(t - tau_j) the state is the history segment on [-tau_max, 0].
Breda, Maset & Vermiglio (SIAM J. Sci. Comput. 27, 2005) discretise the generator at the Chebyshev
extremal nodes theta_i = tau_max (cos(i pi / N) - 1) / 2, i = 0..N: block rows 1..N differentiate the
interpolant, (2/tau_max) D_N (x) I; block row 0 imposes the boundary condition
x'(0) = A0 x(0) + sum_j Aj x(-tau_j), with x(-tau_j) read off the interpolant by barycentric
Lagrange weights.  The eigenvalues of the (n (N+1))-square matrix converge spectrally to the
rightmost characteristic roots.

*Low-rank delays.*  When the delayed terms act through r < n directions (the row space of
[A1; ..; Am] has dimension r: a control, measurement or valve delay in the servo models, r = 1 or
2; a scalar quasi-polynomial's companion form), only y = C x (C: r x n, orthonormal rows spanning
that row space, so Aj = (Aj C^T) C) needs a history.  Block rows 1..N then act on the y_k = C x_k
alone, giving an (n + r N)-square matrix (:func:`reduced_generator_matrix`) whose eigenvalues are
those of the full matrix except the eigenvalues of (2/tau_max) D_N[1:, 1:] (the differentiation of
the directions that no delay reads, spurious in both): an eigenvector (x_k) of the full matrix gives
(x_0, C x_1, .., C x_N) of the reduced one, and conversely x_1..x_N follow from the rows 1..N
whenever lambda is not an eigenvalue of (2/tau_max) D_N[1:, 1:].  For the 5-state servo models
with one delay the matrix shrinks from 5 (N+1) to N + 5.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from . import _checks
from .systems import LinearDDE

__all__ = ["chebyshev_nodes", "differentiation_matrix", "lagrange_row", "generator_matrix",
           "reduced_generator_matrix", "delay_row_space", "eigenvalues", "max_degree", "check_size", "N_MIN", "N_MAX"]

N_MIN = 2
N_MAX = 600


def _check_N(N, name: str = "N") -> int:
    return _checks.integer(N, name, lo=N_MIN, hi=N_MAX)


def max_degree(n: int) -> int:
    """Largest degree N whose generator matrix n (N + 1) stays within ``_checks.MAX_COLLOCATION_SIZE``.

    Parameters
    ----------
    n : int
        Number of states.

    Returns
    -------
    int
        min(N_MAX, MAX_COLLOCATION_SIZE // n - 1); below N_MIN the system is too large to
        collocate at all.
    """
    return min(N_MAX, _checks.MAX_COLLOCATION_SIZE // int(n) - 1)


def check_size(n: int, N: int) -> None:
    """Refuse a generator matrix wider than ``_checks.MAX_COLLOCATION_SIZE`` (time and memory).

    Parameters
    ----------
    n : int
        Number of states.
    N : int
        Collocation degree.

    Returns
    -------
    None

    Raises
    ------
    ValueError
        n (N + 1) > MAX_COLLOCATION_SIZE, naming N and the largest allowed degree.
    """
    if n * (N + 1) > _checks.MAX_COLLOCATION_SIZE:
        raise ValueError(
            f"N = {N} with {n} states gives a {n * (N + 1)}-wide collocation eigenproblem; the "
            f"limit is n (N + 1) <= {_checks.MAX_COLLOCATION_SIZE} (_checks.MAX_COLLOCATION_SIZE), "
            f"so N <= {max_degree(n)} for this system")


def chebyshev_nodes(N: int) -> np.ndarray:
    """Chebyshev extremal nodes x_i = cos(i pi / N), i = 0..N, on [-1, 1] (x_0 = 1).

    Parameters
    ----------
    N : int
        Degree >= 1.

    Returns
    -------
    ndarray, shape (N + 1,)
        Computed as sin(pi (N - 2i) / (2N)), exactly antisymmetric.
    """
    # sin form is symmetric to rounding, unlike cos(i pi / N)
    return np.sin(np.pi * (N - 2 * np.arange(N + 1)) / (2 * N))


def differentiation_matrix(N: int) -> np.ndarray:
    """Chebyshev differentiation matrix on the extremal nodes (Trefethen, Spectral Methods, ch. 6).

    The diagonal is the negative row sum, which keeps D applied to constants exactly zero.

    Parameters
    ----------
    N : int
        Degree >= 1.

    Returns
    -------
    ndarray, shape (N + 1, N + 1)
    """
    x = chebyshev_nodes(N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return D


def lagrange_row(N: int, xi: float) -> np.ndarray:
    """Values of the N+1 Lagrange basis polynomials on the extremal nodes at xi in [-1, 1].

    Barycentric formula with the weights (-1)^i (halved at the ends); a node hit exactly gives
    the unit vector.

    Parameters
    ----------
    N : int
        Degree >= 1.
    xi : float
        Point in [-1, 1].

    Returns
    -------
    ndarray, shape (N + 1,)
    """
    x = chebyshev_nodes(N)
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    d = xi - x
    hit = np.flatnonzero(np.abs(d) <= 4 * np.finfo(float).eps)
    if hit.size:
        row = np.zeros(N + 1)
        row[hit[0]] = 1.0
        return row
    t = w / d
    return t / t.sum()


def generator_matrix(dde: LinearDDE, N: int) -> np.ndarray:
    """The (n (N+1))-square collocation matrix of the infinitesimal generator of ``dde``.

    Parameters
    ----------
    dde : LinearDDE
    N : int
        Collocation degree in [N_MIN, N_MAX] with n (N + 1) <= ``_checks.MAX_COLLOCATION_SIZE``.

    Returns
    -------
    ndarray
        A0 itself (a copy) for an ODE.

    Raises
    ------
    ValueError
        N out of range or the matrix too large; entries that overflow (a delay so small that
        2 N^2 / tau is not finite).

    Examples
    --------
    >>> import numpy as np
    >>> from delaystab import LinearDDE
    >>> from delaystab.collocation import generator_matrix
    >>> generator_matrix(LinearDDE([[-1.0]], [(1.0, [[0.5]])]), 10).shape
    (11, 11)
    """
    N = _check_N(N)
    n = dde.n
    if not dde.delays:
        return dde.A0.copy()
    check_size(n, N)
    tau = dde.tau_max
    D = differentiation_matrix(N)
    with np.errstate(over="ignore", invalid="ignore"):
        M = np.kron((2.0 / tau) * D, np.eye(n))
        M[:n, :] = _top_row(dde, N, tau)
    return _check_finite(M, N, tau)


def delay_row_space(dde: LinearDDE):
    """Orthonormal rows C spanning the row space of [A1; ..; Am] (the directions delays read).

    Parameters
    ----------
    dde : LinearDDE

    Returns
    -------
    ndarray, shape (r, n)
        r = numerical rank (singular values above n m eps sigma_max); r = n (C = I) when the
        delays read every direction, r = 0 for a system without delays.
    """
    n = dde.n
    if not dde.delays:
        return np.zeros((0, n))
    S = np.vstack([A for _, A in dde.delays])
    if not np.all(np.isfinite(S)):
        return np.eye(n)
    _, sv, Vh = np.linalg.svd(S, full_matrices=False)
    if sv.size == 0 or sv[0] == 0:
        return np.zeros((0, n))
    r = int(np.count_nonzero(sv > n * len(dde.delays) * np.finfo(float).eps * sv[0]))
    return np.eye(n) if r >= n else Vh[:r]


def _top_row(dde, N, tau):
    """Block row 0: x'(0) = A0 x(0) + sum_j Aj x(-tau_j) on the interpolant (n x n (N + 1))."""
    n = dde.n
    top = np.zeros((n, n * (N + 1)))
    top[:, :n] += dde.A0
    for tj, A in dde.delays:
        row = lagrange_row(N, 1.0 - 2.0 * tj / tau)
        top += np.kron(row[None, :], A)
    return top


def _check_finite(M, N, tau):
    if not np.all(np.isfinite(M)):
        raise ValueError(f"the collocation matrix of degree N = {N} overflows: the delays "
                         f"(tau_max = {tau:g}) are too small against the degree (2 N^2 / tau_max "
                         "is not finite in double precision)")
    return M


def reduced_generator_matrix(dde: LinearDDE, N: int, C=None) -> np.ndarray:
    """The (n + r N)-square collocation matrix on the delayed directions y = C x only.

    Same eigenvalues as :func:`generator_matrix` except those of (2/tau_max) D_N[1:, 1:] (see
    the module notes); the unknowns are x(0) and y(theta_1) .. y(theta_N).

    Parameters
    ----------
    dde : LinearDDE
    N : int
        Collocation degree (as :func:`generator_matrix`).
    C : ndarray (r, n), optional
        Orthonormal rows containing the row space of every Aj (default
        :func:`delay_row_space`).

    Returns
    -------
    ndarray

    Raises
    ------
    ValueError
        As :func:`generator_matrix`.

    Examples
    --------
    >>> import numpy as np
    >>> from delaystab import LinearDDE
    >>> from delaystab.collocation import reduced_generator_matrix
    >>> A1 = np.outer([0.0, 1.0], [-1.0, -0.5])                 # a rank-one feedback delay
    >>> reduced_generator_matrix(LinearDDE([[0, 1], [-4, -1.0]], [(0.2, A1)]), 10).shape
    (12, 12)
    """
    N = _check_N(N)
    n = dde.n
    if not dde.delays:
        return dde.A0.copy()
    check_size(n, N)
    C = delay_row_space(dde) if C is None else np.asarray(C, dtype=float)
    r = C.shape[0]
    tau = dde.tau_max
    D = differentiation_matrix(N)
    with np.errstate(over="ignore", invalid="ignore"):
        top = _top_row(dde, N, tau)
        M = np.zeros((n + r * N, n + r * N))
        M[:n, :n] = top[:, :n]
        # Aj x_k = (Aj C^T) y_k for k >= 1: the delayed reads of the history columns
        M[:n, n:] = (top[:, n:].reshape(n, N, n) @ C.T).reshape(n, N * r)
        M[n:, :n] = np.kron((2.0 / tau) * D[1:, :1], C)
        M[n:, n:] = np.kron((2.0 / tau) * D[1:, 1:], np.eye(r))
    return _check_finite(M, N, tau)


def eigenvalues(dde: LinearDDE, N: int, *, reduced: bool = False) -> np.ndarray:
    """Eigenvalues of the collocation matrix (unpolished approximations of the roots).

    Parameters
    ----------
    dde : LinearDDE
    N : int
        Collocation degree (see :func:`generator_matrix`).
    reduced : bool
        Use :func:`reduced_generator_matrix` when the delays read r < n directions (the same
        approximations of the roots at a fraction of the cost; the spurious eigenvalues of the
        unread directions are left out).

    Returns
    -------
    complex ndarray, shape (n (N + 1),) or (n + r N,) when reduced
        In LAPACK's order; only the rightmost part converges to characteristic roots (spectral
        accuracy for |lambda| tau_max well below N).

    Raises
    ------
    ValueError
        As :func:`generator_matrix`; the matrix is checked finite before LAPACK sees it (LAPACK
        prints its own messages on stdout for NaN input).

    Examples
    --------
    >>> import numpy as np
    >>> from delaystab import LinearDDE
    >>> from delaystab.collocation import eigenvalues
    >>> ev = eigenvalues(LinearDDE([[0.0]], [(1.0, [[-1.0]])]), 20)   # x' = -x(t - 1)
    >>> z = ev[np.argmax(ev.real)]
    >>> bool(abs(z.real + 0.3181) < 1e-4 and abs(abs(z.imag) - 1.3372) < 1e-4)
    True
    """
    if reduced and dde.delays:
        C = delay_row_space(dde)
        M = reduced_generator_matrix(dde, N, C) if C.shape[0] < dde.n else \
            generator_matrix(dde, N)
    else:
        M = generator_matrix(dde, N)
    return sla.eigvals(M, overwrite_a=True, check_finite=False)
