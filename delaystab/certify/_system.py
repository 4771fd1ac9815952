"""The characteristic function of a system as the certificate sees it (built once, cached).

``charfun(system)`` returns a :class:`CharFunction` with

* ``floats``: the floating evaluators tried in order on a segment (the exact expansion for small
  systems, then the matrix evaluator: cost O(n^3) per point, so the certificate is polynomial in
  n); a segment neither certifies goes to
* ``ball(mid, O, prec)``: ball arithmetic at increasing precision (the expansion's jets at 53
  bits, then the matrices, which are exact binary data, at 106, 212, 424 bits);
* ``root_bounds(g)``: the proven |s| <= R, Re s <= X for all roots with Re s >= g.
"""
from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from fractions import Fraction

import numpy as np

from .. import _checks
from .._linalg import UNIT_ROUNDOFF as _U
from .._linalg import (balance_scaling, det_expansion, expansion_cost, imag_root_bound,
                       imag_table, matrix_root_bound, norm_table)
from ..systems import LinearDDE, QuasiPolynomial, as_dde
from ._expansion import Expansion
from ._flint import acb, arb, flint
from ._matrix import MatrixEvaluator

PRECISIONS = (53, 106, 212, 424)
_EXPANSION_MAX_STATES = 8          # beyond, the expansion's cancellation and size do not pay
_EXACT_EAGER = 8                   # exact integer expansion up to n = 8 (~0.1 s at most)
_EXPANSION_MAX_TERMS = 4000        # (n+1)^(m+1) coefficient tensor


class CharFunction:
    """f(s) = det Delta(s) (``kind = "dde"``) or a retarded quasi-polynomial (``"qp"``)."""

    def __init__(self, kind, n, base_arb, expansion=None, matrix=None, norms=None, imag=None):
        self.kind, self.n = kind, n
        self.base_arb = list(base_arb)
        self.base = np.array([float(b.mid()) for b in self.base_arb])
        self.tau_single = float(np.max(self.base)) if self.base.size else 0.0
        self.expansion, self.matrix = expansion, matrix
        self.floats = [e for e in (expansion, matrix) if e is not None]
        self._norms = norms
        self._imag = imag

    # -- ball evaluation -------------------------------------------------------------------
    def ball(self, mid, O, prec: int):
        """(ok, phase, hopeless) of the segment mid + O at ``prec`` bits."""
        if self.expansion is not None and (prec == 53 or self.expansion.exact):
            return self.expansion.ball_check(mid, O, prec)
        return self.matrix.ball_check(mid, O, prec)

    def real_sign_ball(self, x: float, prec: int):
        """+1 / -1 when f(x) (x real) is certified nonzero, else 0."""
        with flint.ctx.workprec(prec):
            s = acb(x, 0.0)
            if self.expansion is not None and (prec == 53 or self.expansion.exact):
                F = self.expansion.f_ball(s, prec)
            else:
                F = self.matrix.f_ball(s, prec)
            re = F.real
            if re > 0:
                return 1
            if re < 0:
                return -1
        return 0

    # -- root bounds -------------------------------------------------------------------------
    def root_bounds(self, g: float):
        """(R, X): proven |s| <= R and Re s <= X for all roots with Re s >= g."""
        R = X = math.inf
        if self.expansion is not None:
            R = X = self.expansion.cauchy_bound(g)
        if self._norms is not None:
            Rm, Xm = matrix_root_bound(self._norms[0], self._norms[1], g)
            R, X = min(R, Rm), min(X, Xm)
        return R, min(X, R)

    def imag_bound(self, g: float) -> float:
        """Proven |Im s| <= Y for all roots with Re s >= g (inf when not available)."""
        if self._imag is None:
            return math.inf
        return imag_root_bound(self._imag, self._norms[1], g)

    def is_trivial(self) -> bool:
        """f = c s^n exactly (no matrix entries / only the principal monomial): all roots at 0."""
        if self.expansion is not None and self.expansion.is_trivial():
            return True
        return self.matrix is not None and all(not np.any(A) for A in self.matrix.mats)


# ---------------------------------------------------------------------------------------------
def _as_system(system):
    """A QuasiPolynomial as is (its coefficients are exact); anything else through ``as_dde``."""
    return system if isinstance(system, QuasiPolynomial) else as_dde(system)


def _system_key(system) -> bytes:
    h = hashlib.blake2b(digest_size=20)
    if isinstance(system, LinearDDE):
        h.update(b"dde")
        h.update(np.ascontiguousarray(system.A0).tobytes())
        for t, A in system.delays:
            h.update(np.float64(t).tobytes())
            h.update(np.ascontiguousarray(A).tobytes())
    else:
        h.update(b"qp")
        for d, p in system.terms:
            h.update(np.float64(d).tobytes())
            h.update(np.ascontiguousarray(p, dtype=float).tobytes())
            h.update(b"|")
    return h.digest()


_CACHE: "OrderedDict[bytes, CharFunction]" = OrderedDict()
_CACHE_SIZE = 64
_CACHE_LOCK = threading.Lock()    # charts may count from several threads


def charfun(system) -> CharFunction:
    """The (cached) :class:`CharFunction` of a LinearDDE, QuasiPolynomial or model.

    Raises
    ------
    TypeError
        Not a system.
    ValueError
        A neutral/advanced quasi-polynomial or one beyond the size limits.
    """
    system = _as_system(system)
    if isinstance(system, QuasiPolynomial):
        try:
            system.require_retarded("count_roots")
        except ValueError as exc:
            raise ValueError(f"system: {exc}") from None
    key = _system_key(system)
    with _CACHE_LOCK:
        cf = _CACHE.get(key)
        if cf is not None:
            _CACHE.move_to_end(key)
            return cf
    with flint.ctx.workprec(53):
        cf = _build_dde(system) if isinstance(system, LinearDDE) else _build_qp(system)
    with _CACHE_LOCK:
        _CACHE[key] = cf
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return cf


def _build_dde(dde: LinearDDE) -> CharFunction:
    n, m = dde.n, len(dde.delays)
    if n > _checks.MAX_STATES:
        raise ValueError(f"system has {n} states; at most {_checks.MAX_STATES} are supported")
    mats = _balanced([np.asarray(A, dtype=float) for A in dde.matrices])
    base_arb = [arb(float(t)) for t in dde.taus]
    expansion = None
    if n <= _EXPANSION_MAX_STATES and (n + 1) ** (m + 1) <= _EXPANSION_MAX_TERMS \
            and expansion_cost(n, m, check=False) <= _checks.MAX_EXPANSION_BYTES:
        # small systems: the exact integer expansion (cheap) gives coefficient balls of the
        # rounding size only; larger ones the float expansion with its proven radius
        expansion = (_exact_expansion(mats, base_arb) if n <= _EXACT_EAGER
                     else _float_expansion(mats, base_arb))
    matrix = MatrixEvaluator(mats, base_arb)
    norms = (norm_table(mats), np.asarray(dde.taus, dtype=float))
    # the imaginary-part bound from the exact matrices only (a quasi-polynomial's companion
    # realisation is rounded)
    return CharFunction("dde", n, base_arb, expansion, matrix, norms, imag_table(mats))


def _terms_of(T, n, m):
    """Monomials z^k of total degree <= n (the rest of the tensor is structurally zero)."""
    if not m:
        return np.zeros((1, 0), dtype=int), [()]
    idx = np.array([k for k in np.ndindex(*(n + 1,) * m) if sum(k) <= n], dtype=int)
    return idx, [tuple(k) for k in idx]


def _float_expansion(mats, base_arb):
    n, m = mats[0].shape[0], len(mats) - 1
    C, rad = det_expansion(mats[0], mats[1:], bound=True)
    idx, keys = _terms_of(C, n, m)
    cm = np.stack([C[(slice(None),) + k] for k in keys])
    cr = np.stack([rad[(slice(None),) + k] for k in keys])
    return Expansion(cm, cr, idx, base_arb, exact=False)


def _exact_expansion(mats, base_arb):
    """The expansion with exact integer coefficients (``Expansion.exact``: ball evaluations at
    any precision are then limited by the precision alone)."""
    n, m = mats[0].shape[0], len(mats) - 1
    Ci, shift = det_expansion(mats[0], mats[1:], exact=True)
    idx, keys = _terms_of(Ci, n, m)
    ints = [[int(Ci[(i,) + k]) for i in range(n + 1)] for k in keys]
    cm = np.array([[float(Fraction(v, 1 << shift)) for v in row] for row in ints], dtype=float)
    cr = np.abs(cm) * _U + 2.0 ** -1074 * (cm != 0)
    cr = np.where(np.array([[v == 0 for v in row] for row in ints]), 0.0, cr)
    return Expansion(cm, cr, idx, base_arb, exact=True, ints=(ints, shift))


def _balanced(mats):
    """D^{-1} Aj D with the balancing powers of two (det Delta is unchanged), when the scaling is
    exact for every entry (no underflow); else the matrices as given."""
    d = balance_scaling(mats)
    if np.all(d == 1.0):
        return mats
    out = [(A * d[None, :]) / d[:, None] for A in mats]
    back = [(B * d[:, None]) / d[None, :] for B in out]
    if all(np.array_equal(a, b) for a, b in zip(mats, back)) and \
            all(np.all(np.isfinite(B)) for B in out):
        return out
    return mats


def _build_qp(qp: QuasiPolynomial) -> CharFunction:
    n = qp.degree
    h0 = float(qp.delays[0])
    T = len(qp.delays)
    cm = np.zeros((T, n + 1))
    for t, p in enumerate(qp.coefficients):
        asc = np.asarray(p, dtype=float)[::-1]
        cm[t, :len(asc)] = asc
    # shifted delays h_t - h0 as exact balls (a nonvanishing factor exp(h0 s) keeps the zeros)
    idx = np.eye(T, dtype=int)[:, 1:] if T > 1 else np.zeros((1, 0), dtype=int)
    base_arb = [arb(float(d)) - arb(h0) for d in qp.delays[1:]]
    expansion = Expansion(cm, np.zeros_like(cm), idx, base_arb, exact=True)
    # the companion realisation's norms bound the roots too (its rounding is covered by the
    # 1e-10 inflation of matrix_root_bound)
    dde = qp.to_dde()
    norms = (norm_table([np.asarray(A) for A in dde.matrices]), np.asarray(dde.taus, float))
    return CharFunction("qp", n, base_arb, expansion, None, norms)
