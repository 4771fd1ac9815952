r"""Grid fill: the spectral abscissa and unstable count of every cell of a block of rows.

The rows are cut into strips (about two check periods each) that advance together: every strip
starts with a collocated cell and tracks the rightmost roots (upper half-plane, conjugates implied)
along its first row by Newton's method -- all strips' first rows in one batch per column -- then
from row to row: the roots of cells (j-1, i-1), (j-1, i), (j-1, i+1) are polished at cell (j, i) in
one batched Newton iteration over all cells of the current row of every strip (vectorised on the
scalar quasi-polynomial, ``_qp``, or on the characteristic matrix, ``_tracking``), so the cost per
numpy call is spread over several rows.  Collocation (Chebyshev, Breda-Maset-Vermiglio) is used
where tracking cannot be trusted:

* the first cell of a strip and a lattice of check cells every ``check_every`` rows (counted back
  from each strip's last row) and columns (a root found there that the tracking missed is inserted,
  and the cells behind it since the previous check row are recomputed by collocation:
  ``_SlabFill._backfill``);
* cells where tracking lost one of the leading roots (``lost_leading``);
* cells whose every tracked root is unstable (the count needs more roots);
* unless the family is a loop-form model, cells where delay-chain roots unknown at the last
  collocation may have risen into the tracked set (``chain_cover``).
"""
from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

import numpy as np

from .._linalg import blas_single, matrix_root_bound, norm_table
from ._family import RowBuilder, _Family, row_T
from ._qp import QPRows, count_right
from ._tracking import (chain_cover, colloc_cells, derived, jump_limit, lost_leading,
                        newton_seeds, residuals, second_re, select, track_newton, velocity)

# the per-cell arrays of a grid: name -> (dtype, value of a cell not computed)
GRID_FIELDS = {"abscissa": (float, np.nan), "n_unstable": (np.int32, -1), "rightmost": (complex, np.nan),
               "near": (complex, np.nan), "near_real": (float, np.nan), "det0": (float, np.nan),
               "collocated": (bool, False), "failed": (bool, False)}
_MAX_ERRORS = 5  # distinct failure messages kept per strip (and per chart)
# the arrays ``derived`` returns, in its order
_DERIVED = ("abscissa", "n_unstable", "rightmost", "near", "near_real")


def empty_grid(shape) -> dict:
    """Every field of ``GRID_FIELDS`` as an array of ``shape``, all cells not computed."""
    return {k: np.full(shape, fill, dtype) for k, (dtype, fill) in GRID_FIELDS.items()}


@dataclass
class GridSpec:
    """Everything a worker needs to fill rows (picklable)."""

    fam: _Family
    xs: np.ndarray
    ys: np.ndarray
    n: int
    M: int
    N: int
    check_every: int
    affine: bool
    tau_max: float
    bal: np.ndarray | None = None
    qp: bool = False
    rbound: float = 1.0
    surrogate: object = None
    chain_guard: bool = True  # re-collocate where delay-chain roots may have risen (chain_cover)


@dataclass
class _Row:
    """The current row of every strip, concatenated (cell c = s * nx + i): arrays, transposed
    arrays, quasi-polynomial (or None), delays, jump limits, failed and finished cells."""

    A0: np.ndarray
    taus: np.ndarray
    As: np.ndarray
    T: tuple
    qp: tuple | None
    tm: np.ndarray
    lim: np.ndarray
    failed: np.ndarray  # family failed there, or the strip is finished: no results
    done: np.ndarray    # the strip is finished (its cells are not stored)


def strips(j0, j1, K, periods=4):
    """(start rows, lengths) of the strips of rows j0..j1-1: about ``periods`` check periods each
    (more strips batch more rows per numpy call, but each adds a first row and a last check row)."""
    n = j1 - j0
    S = max(1, int(round(n / (periods * K))))
    R = -(-n // S)
    starts = list(range(j0, j1, R))
    return np.array(starts), np.array([min(R, j1 - a) for a in starts])


def _concat_qp(parts):
    """The strips' row quasi-polynomials as one (cells concatenated), or None when a strip has none
    or their term structures differ."""
    if any(p is None for p in parts):
        return None
    shapes = [tuple(Pk.shape[1] for Pk in p[0]) for p in parts]
    if len(set(shapes)) != 1:
        return None
    return (tuple(np.concatenate([p[0][k] for p in parts]) for k in range(len(parts[0][0]))),
            np.concatenate([p[1] for p in parts]))


class _SlabFill:
    """The state of a block of strips: per cell (c = s * nx + i) the tracked roots of the previous
    row and their velocity, the number of distinct roots the last collocation found (``target``),
    and the delay-chain cover (leftmost root of the last collocation and the largest delay then)."""

    def __init__(self, spec: GridSpec, j0: int, j1: int):
        self.spec, self.j0, self.j1 = spec, j0, j1
        nx = len(spec.xs)
        self.nx, self.M, self.K = nx, spec.M, max(1, spec.check_every)
        self.starts, self.lengths = strips(j0, j1, self.K)
        S = len(self.starts)
        self.S, self.C = S, S * nx
        self.out = empty_grid((j1 - j0, nx))
        self.stats = dict(n_colloc=0, n_tracked=0, n_misses=0, n_backfilled=0, n_refills=0, n_saturated=0,
                          max_residual=0.0, family_calls=0, affine_rows=0, qp_rows=0, n_chain=0, strips=S)
        self.builder = RowBuilder(spec.fam, spec.xs, spec.affine, spec.n, spec.surrogate,
                                  (spec.ys[0], spec.ys[-1]))
        self.qprows = QPRows(spec.xs, spec.n, spec.bal, spec.rbound) if spec.qp else None
        self.prev = self.prev_v = None
        self.last_check = np.zeros(S, int)  # per strip, the last check row (relative)
        self.n_checks = np.zeros(S, int)
        self.target = np.full(self.C, self.M)
        self.cover = np.full(self.C, -np.inf)
        self.cover_tm = np.zeros(self.C)
        self._norms: dict = {}  # norm tables of row ends (``_row_norms``)
        self.cell = (0, j0)  # the cell being computed (for error reports)
        self.r_done = 0

    def _j(self, c, r):
        """Grid indices (i, j) of flat cell c in row r of its strip."""
        s, i = divmod(int(c), self.nx)
        return i, int(self.starts[s] + r)

    # -- rows --------------------------------------------------------------------------------
    def _row(self, r) -> _Row:
        """Row r of every strip (a finished strip repeats the first strip's arrays, marked done)."""
        nx, parts, qps = self.nx, [], []
        active = r < self.lengths
        for s in range(self.S):
            self.cell = (0, int(self.starts[s] + min(r, self.lengths[s] - 1)))
            if active[s]:
                A0, taus, As, failed = self.builder.build(self.spec.ys[self.starts[s] + r])
                qp = (self.qprows.row(A0, taus, As) if (self.qprows is not None and self.builder.last_affine)
                      else None)
                self.stats["qp_rows"] += qp is not None
                parts.append((A0, taus, As, failed))
                qps.append(qp)
            else:
                parts.append(None)
                qps.append(None)
        ref = next(q for q, p in enumerate(parts) if p is not None)
        parts = [p if p is not None else (*parts[ref][:3], np.ones(nx, bool)) for p in parts]
        qps = [q if (q is not None or active[s]) else qps[ref] for s, q in enumerate(qps)]
        m = max(p[1].shape[1] for p in parts)
        pad = [p if p[1].shape[1] == m else
               (p[0], np.pad(p[1], ((0, 0), (0, m - p[1].shape[1]))),
                np.pad(p[2], ((0, 0), (0, m - p[2].shape[1]), (0, 0), (0, 0))), p[3]) for p in parts]
        A0, taus, As, failed = (np.concatenate([p[q] for p in pad]) for q in range(4))
        done = np.repeat(~active, nx)
        tm = taus.max(axis=1)
        return _Row(A0, taus, As, row_T(A0, taus, As), _concat_qp(qps), tm, jump_limit(tm), failed | done, done)

    def _colloc(self, row, cells, extra=0):
        return colloc_cells(row.A0, row.taus, row.As, cells, self.spec.N, self.M, extra=extra, qp=row.qp)

    def _recollocate(self, row, cells, roots, colloc):
        """Collocate cells again after tracking could not be trusted there (roots: flat (C, M))."""
        cells = np.asarray(cells)
        if not cells.size:
            return
        roots[cells] = self._colloc(row, cells.tolist())
        colloc[cells] = True
        self.target[cells] = np.minimum(self.M, np.isfinite(roots[cells]).sum(axis=1))
        self.cover[cells], self.cover_tm[cells] = _leftmost(roots[cells]), row.tm[cells]

    def _track(self, row, cell, start):
        return track_newton(*row.T, cell, start, row.qp)

    # -- the first row of every strip: tracked along x, all strips per column ----------------
    def first_row(self, row):
        spec, nx, M, S = self.spec, self.nx, self.M, self.S
        roots = np.full((self.C, M), np.nan + 0j)
        colloc = np.zeros(self.C, bool)
        chk = set(range(0, nx, self.K)) | {nx - 1}
        base = np.arange(S) * nx
        cur = np.full((S, M), np.nan + 0j)
        cur_v = np.zeros((S, M), complex)
        has = np.zeros(S, bool)  # the strip has a previous good cell in this row
        lead = max(2, M // 2)
        for i in range(nx):
            cs = base + i
            self.cell = self._j(cs[0], 0)
            live = ~row.failed[cs]
            if not live.any():
                if i > 0:
                    self.target[cs] = self.target[cs - 1]
                cur_v[:] = 0
                continue
            pred = cur + np.where(np.isfinite(cur_v), cur_v, 0)
            # collocate where no predecessor is known; on the lattice columns of quasi-polynomial
            # rows the tracked roots are confirmed by a count instead (below)
            col = live & (~has | ((i in chk) and row.qp is None))
            cand = np.where(has[:, None], pred, np.nan)
            if col.any():
                extra = np.full((S, M), np.nan + 0j)
                extra[col] = self._colloc(row, cs[col].tolist())
                cand = np.concatenate([cand, extra], axis=1)
                colloc[cs[col]] = True
            loc, lam = newton_seeds(cand, np.arange(S)[:, None], spec.tau_max)
            lam, ok = self._track(row, cs[loc], lam)
            sel, cnt = select(loc, lam, ok, S, M)
            sel[~live] = np.nan
            roots[cs] = sel
            # counts to keep: from this column's collocations, else carried along the row
            self.target[cs[col]] = np.minimum(M, cnt[col])
            self.cover[cs[col]], self.cover_tm[cs[col]] = _leftmost(sel[col]), row.tm[cs[col]]
            rest = live & ~col
            if i > 0 and rest.any():
                cr = cs[rest]
                if spec.chain_guard:
                    # the cover of the previous cell, moved by the delay-chain rate
                    self.cover[cr] = chain_cover(self.cover[cr - 1], self.cover_tm[cr - 1], row.tm[cr])
                    self.cover_tm[cr] = row.tm[cr]
                    rise = cr[self.cover[cr] >= second_re(roots[cr])]
                    self._recollocate(row, rise, roots, colloc)
                    self.stats["n_chain"] += int(rise.size)
                else:
                    self.target[cr] = self.target[cr - 1]
            if i in chk and row.qp is not None and (live & has).any():
                q = cs[live & has & ~colloc[cs]]
                unconf = np.flatnonzero(self._unconfirmed(row, q, roots)[q])
                if unconf.size:
                    colloc[q[unconf]] = True
                    self._merge_collocated(row, q[unconf], roots, set())
            lost = live & ~colloc[cs] & (cnt < self.target[cs]) & has
            if lost.any():
                q = np.flatnonzero(lost)
                q = q[lost_leading(roots[cs[q]], pred[q], row.lim[cs[q]], lead)]
                self._recollocate(row, cs[q], roots, colloc)
                self.stats["n_refills"] += int(q.size)
            v = np.where(has[:, None], velocity(roots[cs], cur, cur_v, row.lim[cs]), 0)
            cur = np.where(live[:, None], roots[cs], cur)
            cur_v = np.where(live[:, None], v, 0)
            has |= live
        self.last_check[:] = 0
        return roots, colloc

    # -- the following rows: tracked from the previous row ------------------------------------
    def _check_rows(self, r):
        """Strips for which row r is a check row: every K rows counted back from the strip's last
        row (the first row is collocated along the lattice anyway)."""
        last = self.lengths - 1
        return (r <= last) & (r > 0) & ((last - r) % self.K == 0) & (r - self.last_check > self.K // 2)

    def next_row(self, row, r):
        spec, nx, M, K, C = self.spec, self.nx, self.M, self.K, self.C
        self.cell = self._j(0, r)
        # candidates: the previous row's roots of the same column, and every few rows (and on check
        # rows) of both neighbours in the same strip too, so roots spread sideways across the row
        chk_s = self._check_rows(r)
        ar = np.arange(C)
        if r % 8 == 0 or chk_s.any():
            i = ar % nx
            nb = np.stack([np.where(i > 0, ar - 1, ar), ar, np.where(i < nx - 1, ar + 1, ar)], axis=1)
        else:
            nb = ar[:, None]
        cell, lam = newton_seeds(self.prev, nb, spec.tau_max, self.prev_v)
        lam, ok = self._track(row, cell, lam)
        roots, cnt = select(cell, lam, ok, C, M)
        roots[row.failed] = np.nan
        colloc = np.zeros(C, bool)
        bad = np.flatnonzero((cnt < self.target) & ~row.failed)
        if bad.size:
            pred = self.prev[bad] + np.where(np.isfinite(self.prev_v[bad]), self.prev_v[bad], 0)
            bad = bad[lost_leading(roots[bad], pred, row.lim[bad], max(2, M // 2))]
        cells = np.zeros(C, bool)
        cells[bad] = True
        if spec.chain_guard:
            # delay-chain roots unknown at the last collocation may have risen into the tracked set
            rise = (chain_cover(self.cover, self.cover_tm, row.tm) >= second_re(roots)) & ~row.failed
            self.stats["n_chain"] += int(rise.sum())
            cells |= rise
        lattice = np.zeros(C, bool)
        for s in np.flatnonzero(chk_s):
            off = (self.n_checks[s] * 5 + 5) % K  # staggered columns
            lattice[s * nx + off:(s + 1) * nx:K] = True
        lattice &= ~row.failed & ~cells
        if lattice.any():
            # on quasi-polynomial rows a winding-number count confirms the tracked roots (no root
            # right of the tracked rightmost ones); only cells it does not confirm are collocated
            cells |= self._unconfirmed(row, np.flatnonzero(lattice), roots)
        cells &= ~row.failed
        if cells.any():
            cl = np.flatnonzero(cells)
            colloc[cl] = True
            self.stats["n_refills"] += int(bad.size)
            missed = self._merge_collocated(row, cl, roots, set(bad.tolist()))
            if missed:
                self.stats["n_misses"] += len(missed)
                self._backfill(missed, r)
        self.last_check[chk_s] = r
        self.n_checks[chk_s] += 1
        return roots, colloc

    def _unconfirmed(self, row, cl, roots):
        """(C,) bool: the check cells ``cl`` whose tracked roots a count does not confirm.

        The count of roots with Re s > gamma (``_qp.count_right``), gamma in the first gap below
        the rightmost tracked roots and at most 0, must equal the tracked roots above gamma (pairs
        counted twice): then no root was missed right of gamma -- neither the abscissa nor the
        unstable count can be wrong.  Without a quasi-polynomial (or a usable gap) every check cell
        is collocated."""
        out = np.zeros(self.C, bool)
        if row.qp is None:
            out[cl] = True
            return out
        gam, want, keep = [], [], []
        for c in cl:
            g = _gap_below(roots[c])
            if g is None:
                out[c] = True
            else:
                gam.append(g[0])
                want.append(g[1])
                keep.append(c)
        if keep:
            keep = np.array(keep)
            R, X = np.empty(len(keep)), np.empty(len(keep))
            tables = {}
            for q, c in enumerate(keep):
                s = c // self.nx
                if s not in tables:
                    tables[s] = self._row_norms(row, s)
                R[q], X[q] = matrix_root_bound(tables[s], row.taus[c], gam[q])
            pad = 0.05 * (np.abs(X) + 1.0) + 0.05 * np.abs(X - np.array(gam))
            got = count_right(row.qp[0], row.qp[1], keep, np.array(gam), 1.05 * R, X + pad)
            out[keep[got != np.array(want)]] = True
            self.stats["cells_counted"] = self.stats.get("cells_counted", 0) + int(np.sum(got == np.array(want)))
        return out

    def _row_norms(self, row, s):
        """A norm table valid for every cell of strip s's (affine) row: the norms and log-norms of
        the two row ends after the chart's balancing similarity, the larger of each (norms and
        log-norms are convex along the row)."""
        c0, c1 = s * self.nx, (s + 1) * self.nx - 1
        # rows of a (k, tau0) chart share their end matrices (only the delays change with y)
        key = (row.A0[c0].tobytes(), row.A0[c1].tobytes(), row.As[c0].tobytes(), row.As[c1].tobytes())
        got = self._norms.get(key)
        if got is None:
            d = self.spec.bal if self.spec.bal is not None else np.ones(self.spec.n)
            sc = d[None, :] / d[:, None]
            ends = [norm_table([row.A0[c] * sc, *(A * sc for A in row.As[c])])[:3] for c in (c0, c1)]
            got = np.maximum(*ends)
            if len(self._norms) > 64:
                self._norms.clear()
            self._norms[key] = got
        return got

    def _merge_collocated(self, row, cl, roots, bad):
        """Merge the collocated roots of cells ``cl`` into ``roots``; the cells where collocation
        found a root right of every tracked one (a miss of the tracking)."""
        col = self._colloc(row, cl.tolist())
        self.target[cl] = np.minimum(self.M, np.isfinite(col).sum(axis=1))
        self.cover[cl], self.cover_tm[cl] = _leftmost(col), row.tm[cl]
        missed = []
        for q, c in enumerate(cl):
            tr = roots[c]
            if c not in bad and np.isfinite(tr).any():
                amax = np.nanmax(tr.real)
                new = col[q][np.isfinite(col[q])]
                d = np.min(np.abs(new[:, None] - tr[None, np.isfinite(tr)]), axis=1) if new.size else new
                if np.any((d > 1e-6 * (1 + np.abs(new))) & (new.real > amax + 1e-9 * (1 + abs(amax)))):
                    missed.append(int(c))
        merged = np.concatenate([col, roots[cl]], axis=1)
        k = np.repeat(np.arange(len(cl)), merged.shape[1])
        flat = merged.ravel()
        fin = np.isfinite(flat)
        sel, _ = select(k[fin], flat[fin], np.ones(int(fin.sum()), bool), len(cl), self.M)
        roots[cl] = sel
        return missed

    def _backfill(self, missed, r):
        """Recompute by collocation the cells around each miss since its strip's previous check row."""
        spec, K = self.spec, self.K
        for c in missed:
            s, i = divmod(c, self.nx)
            lo_c, hi_c = max(0, i - K), min(self.nx, i + K + 1)
            for rr in range(self.last_check[s] + 1, r):
                jj = int(self.starts[s] + rr)
                a0b, tb, ab, failed = self.builder.build(spec.ys[jj], np.arange(lo_c, hi_c))
                colr = colloc_cells(a0b, tb, ab, np.arange(hi_c - lo_c), spec.N, self.M)
                colr[failed] = np.nan
                self._store(jj - self.j0, slice(lo_c, hi_c), derived(colr), failed)
                self.out["collocated"][jj - self.j0, lo_c:hi_c] = ~failed
                self.stats["n_backfilled"] += hi_c - lo_c

    # -- per row: saturated cells, results, residuals, det Delta(0) ----------------------------
    def _finish_row(self, row, r, roots, colloc, sample):
        der = derived(roots)
        # cells whose whole tracked set is unstable: the count needs more roots
        sat = np.flatnonzero(np.all(np.isfinite(roots) & (roots.real > 0), axis=1))
        if sat.size:
            self.stats["n_saturated"] += int(sat.size)
            big = self._colloc(row, sat.tolist(), extra=3 * self.M)
            colloc[sat] = True
            self.cover[sat], self.cover_tm[sat] = _leftmost(big), row.tm[sat]
            for a, b in zip(der, derived(big)):
                a[sat] = b
        rt = der[2]
        fin = np.isfinite(rt)
        if fin.any() and sample:  # sampled: check rows and the last rows
            cidx = np.flatnonzero(fin)
            res = residuals(*row.T, cidx, rt[cidx], self.spec.bal)
            self.stats["max_residual"] = max(self.stats["max_residual"], float(np.max(res)))
        det0 = np.where(row.failed, np.nan, _det0(row))
        nx = self.nx
        for s in np.flatnonzero(r < self.lengths):
            jr = int(self.starts[s] + r - self.j0)
            sl = slice(s * nx, (s + 1) * nx)
            self._store(jr, slice(None), [a[sl] for a in der], row.failed[sl])
            self.out["collocated"][jr] |= colloc[sl]
            self.out["det0"][jr] = det0[sl]
        live = ~row.done
        self.stats["n_colloc"] += int(colloc[live].sum())
        self.stats["n_tracked"] += int(live.sum() - colloc[live].sum())
        self.prev_v = (velocity(roots, self.prev, self.prev_v, row.lim) if self.prev is not None
                       else np.zeros(roots.shape, complex))  # x-steps of a first row do not predict y-steps
        self.prev = roots

    def _store(self, jr, cols, der, failed):
        for k, v in zip(_DERIVED, der):
            self.out[k][jr, cols] = v
        self.out["n_unstable"][jr, cols] = np.where(failed, -1, self.out["n_unstable"][jr, cols])
        self.out["failed"][jr, cols] = failed

    def run(self, on_row=None):
        for r in range(int(self.lengths.max())):
            row = self._row(r)
            if r == 0:
                roots, colloc = self.first_row(row)
                sample = True
            else:
                sample = bool(self._check_rows(r).any()) or bool(np.any(r == self.lengths - 1))
                roots, colloc = self.next_row(row, r)
            self._finish_row(row, r, roots, colloc, sample)
            self.r_done = r + 1
            if on_row is not None:
                on_row(int(np.sum(r < self.lengths)))


def _gap_below(roots):
    """(gamma, count) for a count check of one cell's tracked roots (upper half-plane, NaN-padded):
    gamma halfway in the first gap of the tracked real parts, from the right, that lies at or
    below 0, and the number of tracked roots above it (pairs counted twice); None without one."""
    r = roots[np.isfinite(roots)]
    if r.size < 2:
        return None
    r = r[np.argsort(-r.real)]
    mult = np.where(r.imag != 0, 2, 1)
    for q in range(r.size - 1):
        a, b = r[q].real, r[q + 1].real
        g = 0.5 * (a + b)
        if a - b > 1e-6 * (1.0 + abs(a)) and g <= 0:
            return g, int(mult[:q + 1].sum())
    return None


def _leftmost(roots):
    """Per cell the real part of its leftmost listed root (-inf when none is listed)."""
    re = np.where(np.isfinite(roots), roots.real, np.inf)
    m = re.min(axis=1)
    return np.where(np.isfinite(m), m, -np.inf)


def _det0(row):
    """det Delta(0) / S of every cell: its sign changes are the static boundary (a real root
    through s = 0).  On a quasi-polynomial row det Delta(0) is the sum of the terms' constant
    coefficients."""
    S0 = np.prod(np.linalg.norm(np.abs(row.A0) + np.abs(row.As).sum(axis=1), axis=2), axis=1)
    if row.qp is not None:
        d0 = sum(Pk[:, -1] for Pk in row.qp[0])
    else:
        d0 = np.linalg.det(-row.A0 - row.As.sum(axis=1))
    return d0 / np.maximum(S0, 1e-300)


def _where(exc):
    fs = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{fs.filename.rsplit('/', 1)[-1]}:{fs.lineno}"


def _errors(spec, failures):
    """The first few distinct failure messages, each with the first cell it happened at."""
    out, seen = [], set()
    for i, j, msg in failures:
        if msg not in seen and len(out) < _MAX_ERRORS:
            seen.add(msg)
            out.append(dict(cell=(int(i), int(j)), params=spec.fam.kwargs(spec.xs[i], spec.ys[j]), message=msg))
    return out


def fill_strip(spec: GridSpec, j0: int, j1: int, on_row=None) -> dict:
    """Fill rows j0..j1-1 (single-threaded BLAS), cut into strips that advance together.  Never
    raises: cells whose family call failed are marked ``failed``; any other failure ends the block
    early and marks its unfinished rows failed.

    Returns
    -------
    dict
        ``j0``, ``j1``, every field of ``GRID_FIELDS`` as (j1 - j0, nx) arrays, ``stats`` and
        ``errors`` (the first few distinct messages, each a dict with cell, params, message).
    """
    t0 = time.perf_counter()
    fill = _SlabFill(spec, j0, j1)
    failures = []
    with blas_single():
        try:
            fill.run(on_row)
        except Exception as exc:  # noqa: BLE001 - a failure outside a family call: rows after it failed
            i, j = fill.cell
            failures.append((i, j, f"{type(exc).__name__}: {exc} (the strips' rows from {fill.r_done} on not "
                                   f"computed; at {_where(exc)})"))
            for a, n in zip(fill.starts, fill.lengths):
                fill.out["failed"][a - j0 + fill.r_done:a - j0 + n] = True
    row_of = {float(yv): j for j, yv in enumerate(spec.ys)}
    failures = [(i, row_of[yv], msg) for i, yv, msg in fill.builder.failures] + failures
    stats = fill.stats
    stats["family_calls"] = fill.builder.n_calls
    stats["affine_rows"] = fill.builder.n_affine_rows
    stats["cells_failed"] = int(fill.out["failed"].sum())
    if fill.qprows is not None:
        stats["qp_expansions"] = fill.qprows.n_expansions
        stats["qp_rejected"] = fill.qprows.n_rejected
    stats["time"] = time.perf_counter() - t0
    return dict(fill.out, j0=j0, j1=j1, stats=stats, errors=_errors(spec, failures))
