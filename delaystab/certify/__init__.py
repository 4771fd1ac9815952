r"""Certified counting of characteristic roots: the argument principle with proven error bounds.

``count_roots(system, re_min)`` returns the number of roots of f(s) = det Delta(s) (a
``LinearDDE``) or of a retarded ``QuasiPolynomial`` with Re s > re_min, with multiplicity, as an
integer that cannot be wrong; ``count_in_disk`` counts the roots in a disk; ``count_roots_batch``
counts many systems in one call; ``isolate_roots`` proves simple roots and clusters near given
approximations (used by :func:`delaystab.spectrum`).

Why the count is rigorous
-------------------------
1. *The contour encloses every root with Re s >= re_min.*  From s v = (A0 + sum Aj e^{-s tau_j}) v,
   |s| <= ||A0|| + sum ||Aj|| e^{-g tau_j} and Re s <= mu(A0) + sum ||Aj|| e^{-g tau_j} for any
   induced norm / logarithmic norm mu (:func:`delaystab._linalg.matrix_root_bound`, over the given
   and a balanced similarity), and a Cauchy bound on the exact expansion of det Delta where it is
   formed.  The rectangle [g, X] x [-H, H] with a 5 % margin contains them all.
2. *f is enclosed on every segment of the contour* (:mod:`._contour`): a vectorised floating pass
   with proven error bounds — the exponentials from ball-arithmetic factors and Taylor
   polynomials (:mod:`._sides`), f from the exact-structure expansion with its proven coefficient
   radii for small systems (:mod:`._expansion`) or from the matrices through an LU-based
   preconditioner R with exactly known det R (:mod:`._matrix`, cost O(n^3) per point) — and ball
   arithmetic (python-flint) at increasing precision where floating point cannot decide.
3. *No winding is lost*: each accepted segment's image lies in a cone of half-angle < 76 deg, so
   consecutive cone centres differ by less than 152 deg and the winding is the sum of principal
   values.  The half contour starts and ends on the real axis, where f is real and its certified
   sign fixes the argument exactly; the sum is exactly pi times the count.
4. *Roots on the contour are not guessed.*  A segment that cannot be certified at the finest width
   (~1e-12 of a side) and the highest precision (424 bits) is reported; the count is then redone on
   Re s = g +- delta (both certified), the value is the count right of g + delta and
   ``on_boundary`` the number of roots in the band |Re s - g| <= delta.
"""
from __future__ import annotations

import time

from .. import _checks
from .._linalg import blas_single
from ._counts import count_disk, count_half_plane
from ._flint import flint
from ._isolate import Inclusion, isolate_roots
from ._result import RootCount
from ._system import charfun

__all__ = ["RootCount", "Inclusion", "count_roots", "count_roots_batch", "count_in_disk",
           "root_bound", "isolate_roots"]

_METHODS = ("auto", "ball")


def count_roots(system, re_min: float = 0.0, *, radius=None, delta=None,
                max_evaluations: int = 200_000, method: str = "auto") -> RootCount:
    r"""Certified number of characteristic roots with Re s > re_min (with multiplicity).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        A linear retarded delay system (roots of det Delta) or a retarded quasi-polynomial; a
        model object with ``linear_dde()`` (``delaystab.models``) is linearised first.
    re_min : float
        The abscissa g; roots with Re s > g are counted.
    radius : float, optional
        Half-height of the counting rectangle [g, X] x [-radius, radius].  Default: the proven
        root modulus bound plus 5 %, so that every root with Re s >= g is enclosed.  A smaller
        value counts only the roots in the rectangle (``result.complete`` is then False).
    delta : float, optional
        Half-width of the boundary band used when a root lies within rounding of Re s = g.
        Default: tried from 1e-9 of the contour size upwards until both shifted counts certify.
    max_evaluations : int
        Budget (>= 1) of ball-arithmetic segment evaluations; floating segment evaluations are
        limited to 50 times this.  Beyond it the result is returned uncertified
        (``method == "budget"``) with the reason in ``message``.
    method : {"auto", "ball"}
        ``"auto"``: the floating pass with proven error bounds, ball arithmetic only where it
        cannot decide (polynomial in the number of states: the matrix evaluator costs O(n^3) per
        point).  ``"ball"``: every segment in ball arithmetic (slow; an independent check).

    Returns
    -------
    RootCount
        An ``int``: the number of roots with Re s > re_min (> re_min + delta when roots lie on
        the boundary; those are reported in ``.on_boundary`` and ``.boundary_points``).

    Raises
    ------
    TypeError
        ``system`` of the wrong type, an argument of the wrong type.
    ValueError
        Non-finite ``re_min``, a neutral/advanced quasi-polynomial, non-positive ``radius`` or
        ``delta``, ``max_evaluations`` < 1, an unknown ``method``, or ``re_min`` so far left
        that the root bound (growing like e^{-re_min tau}) is not finite.

    Examples
    --------
    >>> import delaystab as ds
    >>> sys = ds.LinearDDE([[0.0]], delays=[(1.0, [[-2.0]])])   # x' = -2 x(t - 1): k tau > pi/2
    >>> int(count_roots(sys, 0.0))
    2
    """
    t0 = time.perf_counter()
    g = _checks.real(re_min, "re_min")
    if radius is not None:
        radius = _checks.positive(radius, "radius")
    if delta is not None:
        delta = _checks.positive(delta, "delta")
    max_evaluations = _checks.integer(max_evaluations, "max_evaluations", lo=1)
    method = _checks.choice(method, "method", _METHODS)
    cf = charfun(system)
    with flint.ctx.workprec(53), blas_single():
        return count_half_plane(cf, g, radius, delta, max_evaluations, t0,
                                use_float=method == "auto")


def count_roots_batch(systems, re_min: float = 0.0, **kw) -> list:
    """:func:`count_roots` for many systems (e.g. the cells of a stability chart).

    The characteristic functions are built once per distinct system (cached by their exact
    matrices) and every count runs the floating pass with proven bounds, so a batch of small
    systems costs a few hundred microseconds each.

    Parameters
    ----------
    systems : iterable of LinearDDE, QuasiPolynomial or model
        The systems.
    re_min : float or sequence of float
        One abscissa for all, or one per system.
    **kw
        Further keywords of :func:`count_roots` (``radius``, ``delta``, ``max_evaluations``,
        ``method``).

    Returns
    -------
    list of RootCount
        In the order of ``systems``.

    Raises
    ------
    TypeError, ValueError
        As :func:`count_roots`; ``re_min`` of another length than ``systems``.

    Examples
    --------
    >>> import delaystab as ds
    >>> sys = [ds.LinearDDE([[0.0]], [(1.0, [[-k]])]) for k in (1.0, 2.0, 8.0)]
    >>> [int(c) for c in count_roots_batch(sys)]
    [0, 2, 4]
    """
    systems = list(systems)
    if isinstance(re_min, (list, tuple)) or getattr(re_min, "ndim", 0) == 1:
        gs = list(re_min)
        if len(gs) != len(systems):
            raise ValueError(f"re_min has {len(gs)} entries for {len(systems)} systems")
    else:
        gs = [re_min] * len(systems)
    return [count_roots(s, g, **kw) for s, g in zip(systems, gs)]


def root_bound(system, re_min: float = 0.0):
    """Proven bounds (R, X): every root with Re s >= re_min has |s| <= R and Re s <= X.

    The smallest of the induced 1-, 2-, inf-norm bounds ||A0|| + sum ||Aj|| e^{-re_min tau_j}
    (and log-norm bounds mu(A0) + ...) over the given and a diagonally balanced similarity, and a
    Cauchy bound on the exact expansion of det Delta (or on the quasi-polynomial) where it is
    formed.  Unlike ``LinearDDE.norm_bound`` it is insensitive to badly scaled states.

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        As for :func:`count_roots`.
    re_min : float
        Only roots with Re s >= re_min are bounded.

    Returns
    -------
    (float, float)
        R (may be inf when e^{-re_min tau} overflows) and X (<= R).

    Raises
    ------
    TypeError, ValueError
        As for :func:`count_roots`.

    Examples
    --------
    >>> import delaystab as ds
    >>> R, X = ds.root_bound(ds.LinearDDE([[-1.0]], [(1.0, [[0.5]])]), 0.0)
    >>> R >= 1.5 and X <= -0.5 + 1e-9                       # |s| <= 1 + 0.5, Re s <= -1 + 0.5
    True
    """
    g = _checks.real(re_min, "re_min")
    cf = charfun(system)
    if cf.is_trivial():
        return 0.0, 0.0
    with flint.ctx.workprec(53), blas_single():
        return cf.root_bounds(g)


def count_in_disk(system, center, radius, *, delta=None, max_evaluations: int = 200_000,
                  method: str = "auto") -> RootCount:
    r"""Certified number of roots in the open disk |s - center| < radius (with multiplicity).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        As for :func:`count_roots`.
    center : complex
        Centre of the disk.
    radius : float
        Radius > 0.
    delta : float, optional
        Half-width of the annulus used when a root lies within rounding of the circle, in
        (0, radius).
    max_evaluations : int
        Budget of ball evaluations (>= 1).
    method : {"auto", "ball"}
        As for :func:`count_roots` (points of a circle need ball exponentials either way).

    Returns
    -------
    RootCount
        ``.on_boundary`` counts the roots in radius - delta < |s - center| <= radius + delta
        when the circle passes within rounding of a root (the value then counts |s - c| <
        radius - delta).

    Raises
    ------
    TypeError
        ``system`` of the wrong type, ``center`` not a number.
    ValueError
        Non-finite ``center``, ``radius`` <= 0, ``delta`` out of range.

    Examples
    --------
    >>> import delaystab as ds
    >>> sys = ds.LinearDDE([[0.0]], delays=[(1.0, [[-1.0]])])   # x' = -x(t-1): -0.318 +- 1.337j
    >>> int(ds.count_in_disk(sys, -0.3181 + 1.3372j, 0.01))
    1
    """
    t0 = time.perf_counter()
    c = _checks.complex_number(center, "center")
    rho = _checks.positive(radius, "radius")
    if delta is not None:
        delta = _checks.real(delta, "delta", lo=0.0, hi=rho, lo_open=True, hi_open=True)
    max_evaluations = _checks.integer(max_evaluations, "max_evaluations", lo=1)
    method = _checks.choice(method, "method", _METHODS)
    cf = charfun(system)
    with flint.ctx.workprec(53), blas_single():
        return count_disk(cf, c, rho, delta, max_evaluations, t0, use_float=method == "auto")
