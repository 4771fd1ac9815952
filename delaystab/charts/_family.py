"""The family of a chart: (x, y) -> LinearDDE, its checks and probes, and the systems of a grid row
as stacked arrays (one family call per cell, or -- for a family verified affine in x -- interpolated
from the row ends)."""
from __future__ import annotations

import inspect
from itertools import permutations

import numpy as np

from .. import _checks
from ..systems import LinearDDE, as_dde

_KNOWN_UNITS = {"k": "1/s", "tau0": "s", "tau": "s", "tau_f": "s", "tau1": "s", "tau2": "s"}


def _signature_names(fn):
    """(named keyword parameters, required ones, takes **kwargs) of a callable."""
    try:
        ps = list(inspect.signature(fn).parameters.values())
    except (TypeError, ValueError):  # no signature (a builtin): accept any name
        return set(), set(), True
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return ({p.name for p in ps if p.kind in kinds},
            {p.name for p in ps if p.kind in kinds and p.default is p.empty},
            any(p.kind is p.VAR_KEYWORD for p in ps))


class _Family:
    """A picklable wrapper: (xv, yv) -> LinearDDE with the fixed parameters applied.

    Fixed values are passed through as given (e.g. ``{"form": "reduced"}`` or a branch name); only
    the two axis values are converted to float."""

    def __init__(self, family, xname, yname, fixed):
        self.family = family
        self.xname, self.yname = xname, yname  # yname None: a one-parameter family
        self.axes = tuple(nm for nm in (xname, yname) if nm is not None)
        self.fixed = dict(fixed or {})
        self.is_model = _checks.is_model(family)
        self.units = {}
        self.required = set()
        self.aliases = {}  # a model's alias name -> the parameter it determines (e.g. kA -> k)
        if self.is_model:
            self.aliases = dict(getattr(family, "aliases", None) or {})
            self.names = set(family.parameters) | set(self.aliases)
            # keyword options of linear_dde itself (branch=, form=)
            self.names |= _signature_names(family.linear_dde)[0]
            alias_units = getattr(family, "alias_units", None)
            self.units = dict(alias_units() if callable(alias_units) else {})
            self.units.update(getattr(family.parameters, "units", None) or {})
        elif callable(family):
            names, self.required, var = _signature_names(family)
            self.names = None if var else names  # None: decided by probing
        else:
            raise TypeError(f"family must be a callable or a delaystab model, got {type(family).__name__}")

    @property
    def label(self):
        return getattr(self.family, "name", None) or getattr(self.family, "__name__", None) or repr(self.family)

    @property
    def loop_form(self) -> bool:
        """A model whose characteristic equation is 1 + k G1(s) e^{-s tau0} = 0."""
        return self.is_model and bool(getattr(self.family, "loop_form", False))

    def validate_names(self):
        for nm in (*self.axes, *self.fixed):
            if not isinstance(nm, str) or not nm:
                raise TypeError(f"parameter names must be non-empty strings, got {nm!r}")
        if self.xname == self.yname:
            raise ValueError(f"x and y must be different parameters, both are {self.xname!r}")
        for nm in self.axes:
            if nm in self.fixed:
                raise ValueError(f"{nm!r} is a chart axis and cannot also be in fixed=")
        if self.names is not None:
            for nm in (*self.axes, *self.fixed):
                if nm not in self.names:
                    raise ValueError(f"{nm!r} is not a parameter of the family {self.label}; "
                                     f"parameters: {sorted(self.names)}")
            given = {*self.axes, *self.fixed}
            for nm in given:
                if nm in self.aliases and self.aliases[nm] in given:
                    raise ValueError(f"{nm!r} determines {self.aliases[nm]!r} in {self.label}: give one of "
                                     f"them (as an axis or in fixed=), not both")
            missing = self.required - given
            if missing:
                raise ValueError(f"the family needs values for {sorted(missing)}: pass them in fixed=")

    def kwargs(self, xv, yv=None):
        kw = dict(self.fixed)
        kw[self.xname] = float(xv)
        if self.yname is not None:
            kw[self.yname] = float(yv)
        return kw

    def raw(self, xv, yv=None):
        kw = self.kwargs(xv, yv)
        if self.is_model:
            return self.family.linear_dde(**kw)
        return self.family(**kw)

    def __call__(self, xv, yv=None) -> LinearDDE:
        return as_dde(self.raw(xv, yv), "the family's value")

    def at(self, **values) -> LinearDDE:
        """The system at the axis values given by name (e.g. ``at(k=2.0, tau0=0.01)``)."""
        return self(values[self.xname], values[self.yname])

    def nominal(self):
        """(x, y) of a model's own parameter values (its operating point), else None."""
        if not self.is_model:
            return None
        p = self.family.parameters
        v = tuple(p.get(nm) if nm in p else self._alias_value(nm) for nm in self.axes)
        return tuple(float(t) for t in v) if all(isinstance(t, (int, float)) for t in v) else None

    def _alias_value(self, nm):
        """A model's own value of an alias parameter (from its derived quantities), or None."""
        if nm not in self.aliases or not callable(getattr(self.family, "derived", None)):
            return None
        try:
            return self.family.derived().get(nm)
        except (ValueError, TypeError):  # the model's own values do not determine it
            return None

    def units_for(self, units):
        u = dict(_KNOWN_UNITS)
        u.update(self.units)
        u.update(units or {})
        return u.get(self.xname), u.get(self.yname)


def probe(fam: _Family, xr, yr):
    """The family's systems at the corners and the centre of the window, before any work.

    A probe point where the family raises is skipped (its cells will be marked failed by the
    grid fill); when it raises at all five, a 5 x 5 lattice of interior points is tried, and only
    a family that works at none of them is refused.

    Raises
    ------
    ValueError
        The family raised at every probe point (the message names the first point and error) or
        changes its state dimension over the window.
    TypeError
        It returned something that is not a system.
    """
    (xlo, xhi), (ylo, yhi) = xr, yr
    first = ((xlo, ylo), (xhi, ylo), (xlo, yhi), (xhi, yhi), (0.5 * (xlo + xhi), 0.5 * (ylo + yhi)))
    inner = [(xlo + a * (xhi - xlo), ylo + b * (yhi - ylo)) for a in (0.1, 0.3, 0.5, 0.7, 0.9)
             for b in (0.1, 0.3, 0.5, 0.7, 0.9)]
    probes, failures = [], []
    for pts in (first, inner):
        for xv, yv in pts:
            kw = fam.kwargs(xv, yv)
            try:
                out = fam.raw(xv, yv)
            except Exception as exc:  # noqa: BLE001 - any failure of user code: that point is skipped
                failures.append(f"{kw}: {type(exc).__name__}: {exc}")
                continue
            probes.append(as_dde(out, f"the family's value at {kw}"))
        if probes:
            break
    if not probes:
        raise ValueError(f"the family {fam.label} raised at every probe point ({len(failures)} in the window); "
                         f"first at {failures[0]}")
    n = probes[0].n
    if any(p.n != n for p in probes):
        raise ValueError(f"the family changes its state dimension over the window: {[p.n for p in probes]}")
    return probes


def axis(spec, which):
    """(name, lo, hi, n) of an axis argument, checked (``_checks``) and the grid size limited."""
    if not isinstance(spec, (tuple, list)) or len(spec) != 4:
        raise TypeError(f"{which} must be a tuple (name, lo, hi, n), got {spec!r}")
    name, lo, hi, n = spec
    if not isinstance(name, str) or not name:
        raise TypeError(f"{which}: the parameter name must be a non-empty string, got {name!r}")
    lo = _checks.real(lo, f"{which} lo")
    hi = _checks.real(hi, f"{which} hi")
    if not lo < hi:
        raise ValueError(f"{which}: lo must be < hi, got lo={lo:g}, hi={hi:g}")
    n = _checks.integer(n, f"{which}: the number of points", lo=2)
    if n > _checks.MAX_GRID_CELLS // 2:
        raise ValueError(f"{which}: {n} points is too many; a chart has at most "
                         f"{_checks.MAX_GRID_CELLS} cells (delaystab._checks.MAX_GRID_CELLS)")
    return name, lo, hi, n


def grid_size(nx, ny):
    """Refuse a grid of more than ``_checks.MAX_GRID_CELLS`` cells before any memory is taken."""
    if nx * ny > _checks.MAX_GRID_CELLS:
        raise ValueError(f"x, y: a {nx} x {ny} grid has {nx * ny} cells; at most "
                         f"{_checks.MAX_GRID_CELLS} are allowed (delaystab._checks.MAX_GRID_CELLS)")


# ---------------------------------------------------------------------------------------------
# Systems as padded arrays
# ---------------------------------------------------------------------------------------------
def _close(a, b, rtol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= rtol * (np.abs(a) + np.abs(b)).max(initial=0.0) + 1e-300))


def arrays_of(dde: LinearDDE, m: int, ref=None):
    """(A0, taus (m,), As (m, n, n)) with zero padding (tau = 0, A = 0 adds nothing).

    With ``ref`` = (taus, As) of a reference system with the same number of delay terms, the
    terms are permuted to match the reference's matrices: a LinearDDE sorts its delays, so two
    delays that change order across the window would otherwise swap slots (and the arrays would
    not be affine in the parameters although the system is)."""
    n = dde.n
    taus = np.zeros(m)
    As = np.zeros((m, n, n))
    for j, (t, A) in enumerate(dde.delays):
        taus[j] = t
        As[j] = A
    if ref is not None and len(dde.delays) == m and 1 < m <= 4:
        best = min(permutations(range(m)), key=lambda p: sum(np.sum((As[p[q]] - ref[1][q]) ** 2) for q in range(m)))
        taus, As = taus[list(best)], As[list(best)]
    return dde.A0, taus, As


class Sys:
    """A system as padded arrays (fast characteristic matrix, no validation)."""

    __slots__ = ("A0", "taus", "As", "n", "_eye", "bal")

    def __init__(self, A0, taus, As, bal=None):
        self.A0, self.taus, self.As, self.n = A0, taus, As, A0.shape[0]
        self._eye = np.eye(self.n)
        self.bal = bal

    @classmethod
    def of(cls, dde, m=None, ref=None):
        return cls(*arrays_of(dde, max(1, len(dde.delays)) if m is None else m, ref))

    @property
    def delays(self):
        return tuple(zip(self.taus, self.As))

    def char(self, s):
        return s * self._eye - self.A0 - np.tensordot(np.exp(-s * self.taus), self.As, 1)

    def G(self, s):
        """det Delta(s) / S(s), S the balanced Hadamard bound (``_linalg.hadamard_scale``)."""
        from .._linalg import hadamard_scale
        s = complex(s)
        return complex(np.linalg.det(self.char(s))) / hadamard_scale(self, s, self.bal)


class Bilinear:
    """Surrogate sys(a, b) = bilinear interpolation of the four corner systems, used only after it
    reproduced the family at interior check points to 1e-12 (typical: a gain entering linearly,
    delays entering as delays)."""

    def __init__(self, corners):
        cs = (corners[0][0], corners[0][1], corners[1][0], corners[1][1])
        self.st = [np.stack([c[q] for c in cs]) for q in range(3)]

    def __call__(self, a, b):
        w = np.array(((1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b))
        return Sys(*(np.tensordot(w, S, 1) for S in self.st))

    def stack(self, a, b):
        """(A0, taus, As) stacked over the points (a[p], b[p]) (row layout of ``RowBuilder``)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        w = np.stack(((1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b), axis=1)
        return tuple(np.tensordot(w, S, 1) for S in self.st)


def probe_bilinear(fam, xr, yr):
    """A :class:`Bilinear` surrogate of the family over the window, or None when it is not
    bilinear (or any probe fails)."""
    try:
        pts = {}
        for a in (0.0, 1.0):
            for b in (0.0, 1.0):
                pts[(a, b)] = fam(xr[0] + a * (xr[1] - xr[0]), yr[0] + b * (yr[1] - yr[0]))
        m = {len(d.delays) for d in pts.values()}
        if len(m) != 1:
            return None
        m = max(1, m.pop())
        ref = arrays_of(pts[(0.0, 0.0)], m)
        ref = (ref[1], ref[2])
        c = [[arrays_of(pts[(a, b)], m, ref) for b in (0.0, 1.0)] for a in (0.0, 1.0)]
        bl = Bilinear(c)
        for a, b in ((0.3819660113, 0.6180339887), (0.7236, 0.1273), (0.0912, 0.8871), (0.5, 0.5), (0.9, 0.95)):
            d = fam(xr[0] + a * (xr[1] - xr[0]), yr[0] + b * (yr[1] - yr[0]))
            if len(d.delays) != len(pts[(0.0, 0.0)].delays):
                return None
            got = arrays_of(d, m, ref)
            want = bl(a, b)
            if not (_close(got[0], want.A0) and _close(got[1], want.taus) and _close(got[2], want.As)):
                return None
        return bl
    except Exception:  # noqa: BLE001 - user code failed somewhere: no surrogate, the family is called
        return None


def probe_affine(fam: _Family, xs, ys):
    """True when the family's matrices and delays are affine in x on three probe rows."""
    try:
        for yv in (ys[0], ys[len(ys) // 2], ys[-1]):
            pts = [xs[0], xs[-1], xs[0] + 0.3819660113 * (xs[-1] - xs[0]), xs[0] + 0.8541 * (xs[-1] - xs[0])]
            sy = [fam(p, yv) for p in pts]
            if len({len(s.delays) for s in sy}) != 1:
                return False
            m = max(1, len(sy[0].delays))
            r0 = arrays_of(sy[0], m)
            arr = [arrays_of(s, m, (r0[1], r0[2])) for s in sy]
            for k in (2, 3):
                u = (pts[k] - pts[0]) / (pts[1] - pts[0])
                for q in range(3):
                    if not _close(arr[k][q], arr[0][q] + u * (arr[1][q] - arr[0][q])):
                        return False
        return True
    except Exception:  # noqa: BLE001 - user code failed somewhere: do not use the shortcut
        return False


# ---------------------------------------------------------------------------------------------
# Rows
# ---------------------------------------------------------------------------------------------
SURROGATE_CHECK_EVERY = 4  # rows built from a verified bilinear surrogate checked on the family


def _check_col(yv, nx):
    """A pseudo-random column of the row at y (the cell at which affinity is re-verified)."""
    return int((yv * 7919.0) % 1.0 * nx) if np.isfinite(yv) else 0


def _interpolate(ends, u):
    """Row arrays of the cells at u in [0, 1] from the arrays of the two row ends."""
    (a0, t0, s0), (a1, t1, s1) = ends
    return (a0[None] + u[:, None, None] * (a1 - a0)[None], t0[None] + u[:, None] * (t1 - t0)[None],
            s0[None] + u[:, None, None, None] * (s1 - s0)[None])


class RowBuilder:
    """Systems of one grid row as stacked arrays, from one family call per cell -- or, when the
    family was verified affine in x (matrices and delays), by interpolation from the row ends,
    re-verified at one check cell of every row.  For a family verified bilinear in (x, y) over the
    window the row ends come from the surrogate, and every ``SURROGATE_CHECK_EVERY``-th row is
    re-verified at its check cell (the boundaries and the regions are verified on the family
    itself), so most rows cost no family call.

    A cell whose family call raises (or returns a system of another size) is marked failed and
    its message kept in ``failures``; its arrays are a neighbour's, so that the batched arithmetic
    stays finite, and its results are discarded.  Interpolated rows call the family only at the
    ends and the check cell: a failure there sends the row to one call per cell."""

    def __init__(self, fam: _Family, xs, affine: bool, n: int, surrogate=None, yr=None):
        self.fam, self.xs, self.affine, self.n = fam, np.asarray(xs, float), affine, n
        self.n_calls = 0
        self.n_affine_rows = 0
        self.last_affine = False
        self.surrogate, self.yr = surrogate, yr
        self.n_rows = 0
        self.failures = []  # (column, y, message) of every failed family call

    def _call(self, col, yv, record=False):
        """The system at cell ``col`` of the row at ``yv``, or None when the family fails there."""
        self.n_calls += 1
        try:
            dde = self.fam(self.xs[col], yv)
            if dde.n != self.n:
                raise ValueError(f"the family changed its state dimension from {self.n} to {dde.n}")
            return dde
        except Exception as exc:  # noqa: BLE001 - user code: the cell is failed, the chart goes on
            if record:
                self.failures.append((int(col), float(yv), f"{type(exc).__name__}: {exc}"))
            return None

    def _verified(self, ends, yv, cols, check=True):
        """The interpolated row when its check cell agrees with the family (or without a check
        cell when ``check`` is False), else None."""
        xs = self.xs[cols]
        u = (xs - self.xs[0]) / (self.xs[-1] - self.xs[0])
        if not check:
            self.n_affine_rows += 1
            return _interpolate(ends, u)
        k = _check_col(yv, len(xs))
        chk = self._call(int(cols[k]), yv)
        m = len(ends[0][1])
        if chk is None or max(1, len(chk.delays)) != m:
            return None
        got = arrays_of(chk, m, (ends[0][1], ends[0][2]))
        want = _interpolate(ends, u[k:k + 1])
        if not all(_close(g, w[0]) for g, w in zip(got, want)):
            return None
        self.n_affine_rows += 1
        return _interpolate(ends, u)

    def _ends_from_surrogate(self, yv):
        v = (yv - self.yr[0]) / (self.yr[1] - self.yr[0])
        A0, taus, As = self.surrogate.stack([0.0, 1.0], [v, v])
        return (A0[0], taus[0], As[0]), (A0[1], taus[1], As[1])

    def _ends_from_family(self, yv):
        lo, hi = self._call(0, yv), self._call(len(self.xs) - 1, yv)
        if lo is None or hi is None or len(lo.delays) != len(hi.delays):
            return None
        e0 = arrays_of(lo, max(1, len(lo.delays)))
        return e0, arrays_of(hi, max(1, len(lo.delays)), (e0[1], e0[2]))

    def build(self, yv, cols=None):
        """(A0 (C, n, n), taus (C, m), As (C, m, n, n), failed (C,) bool) of the row's cells
        ``cols`` (default all)."""
        full = cols is None
        cols = np.arange(len(self.xs)) if full else np.asarray(cols)
        self.last_affine = False
        if self.affine and len(cols) > 3:
            if self.surrogate is not None and full:
                # the surrogate was verified on the family; its rows are re-verified on every
                # SURROGATE_CHECK_EVERY-th row (and the regions and boundaries on the family itself)
                self.n_rows += 1
                got = self._verified(self._ends_from_surrogate(yv), yv, cols,
                                     check=self.n_rows % SURROGATE_CHECK_EVERY == 1)
                if got is not None:
                    self.last_affine = True
                    return got + (np.zeros(len(cols), bool),)
                self.surrogate = None  # the surrogate failed its row check: row ends from the family
            ends = self._ends_from_family(yv)
            if ends is not None:
                got = self._verified(ends, yv, cols)
                if got is not None:
                    self.last_affine = full
                    return got + (np.zeros(len(cols), bool),)
        return self._stack([self._call(int(c), yv, record=True) for c in cols])

    def _stack(self, systems):
        failed = np.array([s is None for s in systems])
        good = np.flatnonzero(~failed)
        m = max([1] + [len(s.delays) for s in systems if s is not None])
        C = len(systems)
        A0 = np.empty((C, self.n, self.n))
        taus = np.zeros((C, m))
        As = np.zeros((C, m, self.n, self.n))
        for c, s in enumerate(systems):
            if s is not None:
                A0[c], taus[c], As[c] = arrays_of(s, m)
        for c in np.flatnonzero(failed):  # a neighbour's arrays (results discarded)
            if good.size:
                g = good[np.argmin(np.abs(good - c))]
                A0[c], taus[c], As[c] = A0[g], taus[g], As[g]
            else:
                A0[c] = -np.eye(self.n)
        return A0, taus, As, failed


def row_T(A0, taus, As):
    """Row arrays transposed to the (n, n, cells) layout of the batched Newton kernels."""
    return (np.ascontiguousarray(np.transpose(A0, (1, 2, 0))), np.ascontiguousarray(taus.T),
            np.ascontiguousarray(np.transpose(As, (1, 2, 3, 0))))
