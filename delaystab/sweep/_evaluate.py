"""Evaluation of a block of parameter points: rightmost roots, unstable counts, certificates.

``evaluate_points(family, fixed, names, values, refs)`` is what one chunk of a sweep runs (in the
calling process or on a worker).  Per point it returns the spectral abscissa, the rightmost root,
the number of unstable roots, whether a root lies on the imaginary axis, whether the answer is
certified, and which method gave it:

``batch``
    Newton on the scalar quasi-polynomial from the seeds (the reference spectra's roots),
    vectorised over the block (:class:`~delaystab.sweep._batch.QPBatch`), then the certified batch
    count right of a line gamma in the first clear gap below the rightmost root: the listing is
    complete when the count equals the number of listed roots right of gamma.  The number of
    unstable roots is the listing's when gamma < 0, else a second batch count at Re s = 0.
``repaired``
    As ``batch``, after Newton from the roots of the nearest verified points of the block found the
    roots the first pass missed.
``count_roots``
    The unstable count (or a listing check) came from :func:`delaystab.count_roots` (ball
    arithmetic): a root within rounding of the line or of the axis (a point on the boundary).
``spectrum``
    :func:`delaystab.spectrum` of that point: what the batch could not decide, and every point of
    a system too large for the determinant expansion (``_batch.batchable``: more than
    ``_checks.MAX_EXPANSION_STATES`` = 14 states, or too many delays).
``failed``
    The family refused the parameters (``ValueError``); the point has no value.
"""
from __future__ import annotations

import numpy as np

from .._linalg import blas_single
from ..certify import count_roots
from ..spectrum import spectrum
from ..systems import LinearDDE, QuasiPolynomial
from ._batch import QPBatch, batchable

__all__ = ["evaluate_points", "reference_roots", "References", "METHODS", "ModelFamily"]

METHODS = ("batch", "repaired", "count_roots", "spectrum", "failed")
_BATCH, _REPAIRED, _COUNT, _SPECTRUM, _FAILED = range(5)
_EPS = np.finfo(float).eps
_DUP_RTOL = 1e-9        # two Newton limits closer than this (relative) are one root
_REAL_SNAP = 1e-12      # |Im| below this (relative): a real root
_AXIS_RTOL = 1e-9       # a root this close to the axis (relative): decided by count_roots
_MAX_ERRORS = 5


class ModelFamily:
    """A model as a picklable family: ``ModelFamily(model)(**p) == model.linear_dde(**p)``.

    Parameters
    ----------
    model : delaystab model
        Anything with ``linear_dde(**overrides)`` and ``parameters``.
    """

    def __init__(self, model):
        self.model = model

    def __call__(self, **kw):
        return self.model.linear_dde(**kw)

    def __repr__(self):
        return f"ModelFamily({getattr(self.model, 'name', self.model)!r})"


def _empty(m):
    return {"abscissa": np.full(m, np.nan), "root": np.full(m, np.nan + 0j),
            "n_unstable": np.full(m, -1, dtype=np.int64), "on_axis": np.zeros(m, bool),
            "certified": np.zeros(m, bool), "method": np.full(m, _FAILED, dtype=np.int8),
            "errors": []}


def _system(obj, where):
    if isinstance(obj, (LinearDDE, QuasiPolynomial)):
        return obj
    raise TypeError(f"the family returned {type(obj).__name__} at {where}; it must return a "
                    "LinearDDE or a QuasiPolynomial")


def _key(sysobj):
    if isinstance(sysobj, LinearDDE):
        return ("dde", sysobj.n, len(sysobj.delays))
    return ("qp", sysobj.degree, len(sysobj.delays))


def _listing(lam):
    """(B, S) Newton limits (NaN = none) -> (B, S) distinct upper-half roots, rightmost first.

    Duplicates are adjacent once sorted by real part (a third root whose real part falls between
    two copies within 1e-9 is not merged; the listing then exceeds the certified count and the
    point is repaired or sent to the spectrum, so this cannot produce a wrong answer).
    """
    lam = np.where(lam.imag < 0, np.conj(lam), lam)
    small = np.abs(lam.imag) <= _REAL_SNAP * (1.0 + np.abs(lam))
    lam = np.where(small, lam.real + 0j, lam)
    key = np.where(np.isfinite(lam), -lam.real, np.inf)
    order = np.argsort(key, axis=1, kind="stable")
    lam = np.take_along_axis(lam, order, axis=1)
    dup = np.zeros(lam.shape, bool)
    for k in range(1, 4):
        if k >= lam.shape[1]:
            break
        a, b = lam[:, k:], lam[:, :-k]
        close = np.abs(a - b) <= _DUP_RTOL * (1.0 + np.abs(b))
        dup[:, k:] |= close & ~dup[:, :-k]
    lam = np.where(dup, np.nan, lam)
    key = np.where(np.isfinite(lam), -lam.real, np.inf)
    order = np.argsort(key, axis=1, kind="stable")
    return np.take_along_axis(lam, order, axis=1)


def _gamma(L):
    """Per row of listings: a line in the first clear gap below the rightmost root."""
    B = L.shape[0]
    re = np.where(np.isfinite(L), L.real, -np.inf)
    x1 = re[:, 0]
    gam = np.full(B, np.nan)
    for b in range(B):
        r = re[b][np.isfinite(re[b])]
        if r.size == 0:
            continue
        u = r[np.concatenate([[True], np.diff(r) < -1e-12 * (1.0 + np.abs(r[1:]))])]
        gaps = -np.diff(u[:5])
        scale = 1.0 + abs(u[0])
        if gaps.size == 0:
            gam[b] = u[0] - max(1.0, 0.5 * abs(u[0]))
            continue
        wide = np.flatnonzero(gaps >= 1e-3 * scale)
        i = int(wide[0]) if wide.size else int(np.argmax(gaps))
        gam[b] = u[i] - 0.5 * gaps[i]
    return gam, x1


def _listed_right(L, gam):
    """Number of listed roots (conjugates counted) right of gamma."""
    fin = np.isfinite(L) & (L.real > gam[:, None])
    return np.sum(np.where(fin, np.where(L.imag == 0, 1, 2), 0), axis=1)


def _n_unstable_listed(L):
    band = 64 * _EPS * np.maximum(np.abs(L), 1.0)
    fin = np.isfinite(L)
    unst = fin & (L.real > band)
    near = fin & (np.abs(L.real) <= _AXIS_RTOL * (1.0 + np.abs(L)))
    return np.sum(np.where(unst, np.where(L.imag == 0, 1, 2), 0), axis=1), near.any(axis=1)


def _solve(qb, seeds_per_sample):
    """Newton from (B, S) seeds; returns the (B, S) listing."""
    B, S = seeds_per_sample.shape
    c = np.repeat(np.arange(B), S)
    lam, _ = qb.newton(seeds_per_sample.ravel(), c)
    return _listing(lam.reshape(B, S))


def _group(qb, refs, coords, out, idx, systems):
    """Evaluate one structure group (indices ``idx`` into the block) in place in ``out``."""
    B = len(idx)
    # first pass: the roots of each point's nearest reference point
    dref = np.sum((coords[:, None, :] - refs.coords[None, :, :]) ** 2, axis=2)
    L = _solve(qb, refs.roots[np.argmin(dref, axis=1)])
    allseeds = refs.roots[np.isfinite(refs.roots)]
    method = np.full(B, _BATCH, dtype=np.int8)
    done = np.zeros(B, bool)
    for rnd in range(3):
        todo = np.flatnonzero(~done)
        if todo.size == 0:
            break
        gam, _ = _gamma(L[todo])
        ok_g = np.isfinite(gam)
        Z, _ = _subset(qb, todo).count_right(np.where(ok_g, gam, 0.0))
        listed = _listed_right(L[todo], np.where(ok_g, gam, 0.0))
        good = ok_g & (Z == listed) & (Z >= 0)
        done[todo[good]] = True
        bad = todo[~good]
        ver = np.flatnonzero(done)
        if rnd == 2 or bad.size == 0:
            break
        # missing roots (or an unlisted root on the line): Newton again from every reference
        # root and from the roots of the nearest verified points of this block
        parts = [L[bad], np.broadcast_to(allseeds, (bad.size, allseeds.size))]
        if ver.size:
            dist = np.sum((coords[bad][:, None, :] - coords[ver][None, :, :]) ** 2, axis=2)
            near = np.argsort(dist, axis=1)[:, :min(3 if rnd == 0 else 8, ver.size)]
            parts.append(L[ver[near]].reshape(bad.size, -1))
        Lb = _solve(_subset(qb, bad), np.concatenate(parts, axis=1))
        width = max(L.shape[1], Lb.shape[1])
        L = _pad(L, width)
        L[bad] = _pad(Lb, width)
        method[bad] = _REPAIRED
    # unstable counts of the certified listings
    gam, x1 = _gamma(L)
    nun, near_axis = _n_unstable_listed(L)
    need0 = done & (gam >= 0)
    if np.any(need0):
        i0 = np.flatnonzero(need0)
        Z0, _ = _subset(qb, i0).count_right(np.zeros(i0.size))
        nun[i0] = np.where(Z0 >= 0, Z0, -1)
        near_axis[i0] |= Z0 < 0
    for b in np.flatnonzero(done):
        j = idx[b]
        root = L[b, 0]
        out["abscissa"][j] = root.real
        out["root"][j] = root
        out["certified"][j] = True
        out["method"][j] = method[b]
        if near_axis[b] or nun[b] < 0:
            # a root within rounding of the axis (or no certified count at 0): ball arithmetic
            c0 = count_roots(systems[j], re_min=0.0)
            out["n_unstable"][j] = int(c0)
            out["on_axis"][j] = bool(getattr(c0, "on_boundary", 0))
            out["certified"][j] = bool(getattr(c0, "certified", True))
            out["method"][j] = _COUNT
        else:
            out["n_unstable"][j] = nun[b]
    for b in np.flatnonzero(~done):
        _by_spectrum(systems[idx[b]], out, idx[b])


def _pad(L, width):
    if L.shape[1] >= width:
        return L
    return np.concatenate([L, np.full((L.shape[0], width - L.shape[1]), np.nan + 0j)], axis=1)


def _subset(qb, rows):
    extra = qb.extra[rows]
    return QPBatch(qb.P[:, :, rows], qb.R[:, :, rows], qb.H[:, rows], extra=extra, zdeg=qb.zdeg)


def _by_spectrum(sysobj, out, j):
    sp = spectrum(sysobj)
    up = sp.roots[sp.roots.imag >= 0] if sp.roots.size else sp.roots
    out["abscissa"][j] = sp.abscissa
    out["root"][j] = up[0] if up.size else np.nan
    out["n_unstable"][j] = sp.n_unstable
    out["on_axis"][j] = sp.on_boundary.size > 0
    out["certified"][j] = bool(sp.certified)
    out["method"][j] = _SPECTRUM


class References:
    """Roots of the family at reference points: the Newton seeds of every block.

    Parameters
    ----------
    points : ndarray, shape (R, d)
        Reference parameter points.
    roots : list of complex ndarrays
        Upper half-plane roots of each reference spectrum.
    lo, hi : ndarray, shape (d,)
        The parameter box: coordinates are scaled by it to find a point's nearest reference.
    """

    def __init__(self, points, roots, lo, hi):
        self.points = np.asarray(points, dtype=float)
        S = max(1, max(len(r) for r in roots))
        self.roots = np.full((len(roots), S), np.nan + 0j)
        for i, r in enumerate(roots):
            self.roots[i, :len(r)] = r
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.coords = self.scale(self.points)

    def scale(self, values):
        """Coordinates of ``values`` (m, d) in the unit box."""
        w = self.hi - self.lo
        return (np.asarray(values, float) - self.lo) / np.where(w > 0, w, 1.0)


def reference_roots(family, fixed, names, points, lo, hi, n_roots=12):
    """Spectra of the family at reference points -> :class:`References` (points it refuses are
    left out).

    Parameters
    ----------
    family : callable
    fixed : dict
    names : sequence of str
    points : ndarray, shape (R, d)
    lo, hi : ndarray, shape (d,)
    n_roots : int
        Rightmost roots of each reference spectrum used as seeds.

    Returns
    -------
    References

    Raises
    ------
    ValueError
        The family refuses every reference point.
    """
    kept, roots, first = [], [], None
    with blas_single():
        for p in np.asarray(points, float):
            kw = dict(fixed)
            kw.update({nm: float(v) for nm, v in zip(names, p)})
            try:
                s = _system(family(**kw), kw)
            except ValueError as exc:
                first = first or exc
                continue
            sp = spectrum(s, n_roots=n_roots, certify=False)   # seeds only: the batch certifies
            up = sp.roots[sp.roots.imag >= 0]
            kept.append(p)
            roots.append(up)
    if not kept:
        raise ValueError(f"the family refuses every reference point of the parameter box "
                         f"(first error: {first})")
    return References(np.array(kept), roots, lo, hi)


def evaluate_points(family, fixed, names, values, refs):
    """Rightmost root, unstable count and certificate of ``family(**fixed, **point)`` per point.

    Parameters
    ----------
    family : callable
        ``family(**kwargs) -> LinearDDE or QuasiPolynomial``.
    fixed : dict
        Keyword arguments passed unchanged to every call.
    names : sequence of str
        Parameter names (columns of ``values``).
    values : ndarray, shape (m, d)
        The points.
    refs : References
        Newton seeds: the roots of the nearest reference point first, all of them for repairs.

    Returns
    -------
    dict
        Arrays of length m: ``abscissa``, ``root`` (rightmost, Im >= 0), ``n_unstable``,
        ``on_axis``, ``certified``, ``method`` (index into ``METHODS``); ``errors``: the first
        messages of refused points as (row, message).

    Raises
    ------
    TypeError
        The family returned something other than a LinearDDE or QuasiPolynomial (any exception
        other than ``ValueError`` from the family is propagated: it is a defect, not a refusal).
    """
    values = np.asarray(values, dtype=float)
    m = values.shape[0]
    out = _empty(m)
    systems: list = [None] * m
    groups: dict = {}
    for j in range(m):
        kw = dict(fixed)
        kw.update({nm: float(v) for nm, v in zip(names, values[j])})
        try:
            s = family(**kw)
        except ValueError as exc:  # the model refuses this parameter point
            if len(out["errors"]) < _MAX_ERRORS:
                out["errors"].append((j, f"{type(exc).__name__}: {exc}"))
            continue
        s = _system(s, kw)
        systems[j] = s
        groups.setdefault(_key(s), []).append(j)
    coords = refs.scale(values)
    with blas_single():
        for key, idx in groups.items():
            idx = np.asarray(idx)
            group = [systems[j] for j in idx]
            if key[0] == "dde" and not batchable(key[1], key[2]):
                for j in idx:
                    _by_spectrum(systems[j], out, j)
                continue
            try:
                qb = (QPBatch.from_systems(group) if key[0] == "dde"
                      else QPBatch.from_quasipolynomials(group))
            except ValueError:  # overflow of the expansion: the spectrum decides
                for j in idx:
                    _by_spectrum(systems[j], out, j)
                continue
            _group(qb, refs, coords[idx], out, idx, systems)
    return out
