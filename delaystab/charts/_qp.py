"""Scalar quasi-polynomial rows: det Delta(s) = sum_k p_k(s) e^{-h_k s} of every cell of an affine row.

When a row's matrices are affine in x (verified on probe rows and re-verified at one cell of every
row), the coefficients of det Delta are polynomials of degree <= n in x: they are expanded exactly
(Laplace expansion of the balanced matrices, ``_linalg.det_expansion``) at n + 1 Chebyshev points
of x and interpolated to the cells; h_k = i_k . tau comes from the row's delays.  Newton on f is a
Horner evaluation per term, vectorised over the cells (``newton_qp``).
"""
from __future__ import annotations

import math

import numpy as np

from .._linalg import det_expansion
from ._family import RowBuilder, Sys, _close

def _cheb_T(u, deg):
    """Chebyshev polynomials T_0..T_deg at 2u - 1: (len(u), deg + 1)."""
    t = 2.0 * np.asarray(u, float) - 1.0
    T = np.empty((t.size, deg + 1))
    T[:, 0] = 1.0
    if deg >= 1:
        T[:, 1] = t
    for d in range(2, deg + 1):
        T[:, d] = 2.0 * t * T[:, d - 1] - T[:, d - 2]
    return T


class QPRows:
    """Quasi-polynomials of the cells of affine rows.

    A row built by ``RowBuilder`` from its two end systems has matrices affine in
    u = (x - x_0) / (x_last - x_0), so each coefficient of det Delta (a polynomial in s and
    z_j = e^{-s tau_j}) is a polynomial of degree <= n in u: it is expanded exactly (``det_expansion``,
    on the balanced matrices) at n + 1 Chebyshev points of u in [0, 1] and interpolated to every
    cell.  The delays h_k = i . tau of each term come from the row's delay arrays.  Rows with the
    same end matrices (the usual (k, tau0) chart: only the delays depend on y) share one expansion.
    Every new expansion is verified against det Delta of the row's own arrays at random (cell, s)
    pairs; a failure disables the quasi-polynomial for those rows (the matrix path is used)."""

    def __init__(self, xs, n, bal, rbound):
        self.n = n
        self.bal = bal
        self.rbound = max(float(rbound), 1.0)
        xs = np.asarray(xs, float)
        self.u = (xs - xs[0]) / (xs[-1] - xs[0])
        k = np.arange(n + 1)
        self.nodes = 0.5 * (1.0 - np.cos((2 * k + 1) * np.pi / (2 * (n + 1))))
        self.Tinv = np.linalg.inv(_cheb_T(self.nodes, n))
        self.Tc = _cheb_T(self.u, n)
        self.cache: dict = {}
        self.recent: list = []
        self.n_expansions = 0
        self.n_rejected = 0

    def _bal(self, A):
        if self.bal is None:
            return A
        return A * (self.bal[None, :] / self.bal[:, None])

    def _expand(self, A0, As):
        a0, a1 = self._bal(A0[0]), self._bal(A0[-1])
        s0 = np.stack([self._bal(A) for A in As[0]])
        s1 = np.stack([self._bal(A) for A in As[-1]])
        Cs = [det_expansion(a0 + u * (a1 - a0), s0 + u * (s1 - s0)) for u in self.nodes]
        self.n_expansions += 1
        m = As.shape[1]
        C = np.stack(Cs)  # (n+1 nodes, n+1 powers of s, (n+1,)*m)
        C = C.reshape(len(self.nodes), self.n + 1, -1)
        nz = np.flatnonzero(np.any(C != 0, axis=(0, 1)))
        idx = np.array(np.unravel_index(nz, (self.n + 1,) * m)).T.reshape(len(nz), m).astype(float)
        # nodes -> Chebyshev coefficients; powers of s to descending order (np.polyval layout)
        Cc = np.einsum("qp,pdk->qkd", self.Tinv, C[:, :, nz])[:, :, ::-1]
        return idx, np.ascontiguousarray(Cc)

    def row(self, A0, taus, As):
        """(P (nx, K, n+1) descending coefficients, H (nx, K) delays) or None."""
        key = (A0[0].tobytes(), A0[-1].tobytes(), As[0].tobytes(), As[-1].tobytes())
        ent = self.cache.get(key)
        if ent is None:
            # rows whose end matrices agree to rounding (e.g. interpolated in y from corners that
            # do not depend on y) share the expansion
            ends = (A0[0], A0[-1], As[0], As[-1])
            for ends_c, ent_c in self.recent:
                if all(_close(p_, q_, 1e-14) for p_, q_ in zip(ends, ends_c)):
                    ent = ent_c
                    self.cache[key] = ent
                    break
        if ent is None:
            try:
                ent = self._expand(A0, As)
            except ValueError:  # the expansion overflows: the matrix path
                ent = False
            if ent is not False:
                P, H = self._cells(ent, taus)
                if not self._verify(P, H, A0, taus, As):
                    self.n_rejected += 1
                    ent = False
            if len(self.cache) > 256:
                self.cache.clear()
            self.cache[key] = ent
            self.recent = [((A0[0].copy(), A0[-1].copy(), As[0].copy(), As[-1].copy()), ent)] + self.recent[:3]
        if ent is False:
            return None
        return self._cells(ent, taus)

    def _cells(self, ent, taus):
        """Per term k: (nx, d_k + 1) descending coefficients (d_k its own degree in s), and H."""
        idx, Cc = ent
        P = np.einsum("cq,qkd->ckd", self.Tc, Cc)
        H = taus @ idx.T
        nzc = np.any(Cc != 0, axis=0)  # (K, n+1): powers present in term k
        Ps = []
        for k in range(P.shape[1]):
            first = int(np.argmax(nzc[k])) if nzc[k].any() else P.shape[2] - 1
            Ps.append(np.ascontiguousarray(P[:, k, first:]))
        return tuple(Ps), H

    def _verify(self, P, H, A0, taus, As, n_pts=6):
        rng = np.random.default_rng(int(A0.shape[0]) + 7)
        nx = A0.shape[0]
        cells = np.unique(np.concatenate([[0, nx - 1, nx // 2], rng.integers(0, nx, 3)]))
        for c in cells:
            sysc = Sys(self._bal(A0[c]), taus[c], np.stack([self._bal(A) for A in As[c]]))
            for _ in range(n_pts // 2):
                s = random_point(rng, self.rbound, float(np.max(taus[c], initial=0.0)))
                if not qp_agrees([Pk[c] for Pk in P], H[c], s, complex(np.linalg.det(sysc.char(s)))):
                    return False
        return True


def random_point(rng, rbound, tau_max):
    """A random test point in the upper half of the root disk: modulus log-uniform from
    0.1 / tau_max (or rbound / 1000) to rbound, so that every power of s weighs somewhere (a
    uniform sample of the disk only sees the leading powers), and not so far left that the
    exponentials e^{-h s} overflow (Re s >= -30 / tau_max)."""
    r_lo = min(0.1 / tau_max, 0.5 * rbound) if tau_max > 0 else 1e-3 * rbound
    r = math.exp(rng.uniform(math.log(r_lo), math.log(rbound)))
    s = r * complex(math.cos(th := rng.uniform(0.0, math.pi)), math.sin(th))
    re_lo = -30.0 / tau_max if tau_max > 0 else -rbound
    return complex(max(s.real, re_lo), s.imag)


def _qp_value(P, H, s):
    """f(s) and the magnitude of its terms (sum of |coefficient| |s|^d |e^{-h s}|) for one cell;
    P: per term its descending coefficients."""
    e = np.exp(-H * s)
    val = complex(np.sum(np.array([np.polyval(P[k], s) for k in range(len(P))]) * e))
    mag = float(np.sum(np.array([np.polyval(np.abs(P[k]), abs(s)) for k in range(len(P))]) * np.abs(e)))
    return val, mag


def qp_agrees(P, H, s, det, rtol=1e-10):
    val, mag = _qp_value(P, H, s)
    return bool(np.isfinite(val) and abs(val - det) <= rtol * abs(det) + 1e-13 * mag)


def newton_qp(P, H, cell, lam, tol=1e-11, maxit=16, rmax=np.inf, reach=None, drop_duplicates=False):
    """Scalar Newton lam <- lam - f/f' on the cells' quasi-polynomials (Horner, vectorised).

    An entry stops when its step is below ``tol`` (relative), or once the iteration is clearly
    quadratic (step ratio < 0.1) and the error left after the step, |step|^3 / |previous step|^2,
    is below it (``converged``).  With ``reach`` (per entry), an entry that has moved farther
    than that from its start is given up (NaN): a tracker would reject it anyway, and such
    entries (seeds converging to another, distant root) are the slow ones.  With
    ``drop_duplicates``, slow entries (from the 6th iteration on) closing in on a root already
    converged in the same cell are given up too (``_not_duplicates``)."""
    with np.errstate(all="ignore"):
        lam = np.array(lam, dtype=complex)
        start = lam.copy() if reach is not None else None
        conv = np.zeros(lam.shape, bool)
        act = np.flatnonzero(np.isfinite(lam))
        K = len(P)
        # coefficients gathered once per call, (d_k + 1, B) per term; compressed as entries converge
        c0 = cell[act]
        PG = [np.ascontiguousarray(Pk[c0].T) for Pk in P]
        HG = [H[c0, k] for k in range(K)]
        live = [bool(np.any(h)) for h in HG]
        pos = np.arange(act.size)  # position of each active entry in the gathered arrays
        last = np.full(act.size, np.inf)  # |previous step| (inf: none yet)
        for it in range(maxit):
            if act.size == 0:
                break
            if drop_duplicates and it >= 6 and it % 3 == 0 and act.size <= 64:
                stay = _not_duplicates(lam, conv, cell, act, last)
                act, pos, last = act[stay], pos[stay], last[stay]
                if act.size == 0:
                    break
            if pos.size < 0.7 * PG[0].shape[1]:
                PG = [G[:, pos] for G in PG]
                HG = [h[pos] for h in HG]
                pos = np.arange(pos.size)
            l = lam[act]
            f = fp = None
            for k in range(K):
                G = PG[k] if pos.size == PG[k].shape[1] else PG[k][:, pos]
                p, dp = _horner(G, l)
                if live[k]:
                    h = HG[k] if pos.size == HG[k].shape[0] else HG[k][pos]
                    e = np.exp(-h * l)
                    dp -= h * p
                    p *= e
                    dp *= e
                if f is None:
                    f, fp = p, dp
                else:
                    f += p
                    fp += dp
            keep, a_step = apply_step(lam, conv, act, l, f / fp, last, tol, rmax)
            if reach is not None:
                keep &= give_up_far(lam, act, start, reach)
            act = act[keep]
            pos = pos[keep]
            last = a_step[keep]
    return lam, conv


def _not_duplicates(lam, conv, cell, act, last):
    """Mask of the slow active entries that stay: an entry within a few of its own last steps
    of a root already converged in the same cell is converging to that root (a second seed of
    it, e.g. from a neighbour cell); it is given up (NaN) instead of iterating on."""
    done = np.flatnonzero(conv)
    stay = np.ones(act.size, bool)
    if not done.size:
        return stay
    for q, b in enumerate(act):
        same = done[cell[done] == cell[b]]
        if same.size and np.min(np.abs(lam[same] - lam[b])) <= 4.0 * last[q]:
            stay[q] = False
            lam[b] = np.nan
    return stay


def give_up_far(lam, act, start, reach):
    """Entries ``act`` of ``lam`` that moved farther than ``reach`` from ``start`` become NaN;
    returns the mask of those that stay."""
    far = np.abs(lam[act] - start[act]) > reach[act]
    lam[act[far]] = np.nan
    return ~far


def apply_step(lam, conv, act, l, step, last, tol, rmax):
    """One Newton update of the active entries ``act`` (values ``l``) of ``lam``: diverged ones
    (non-finite or beyond ``rmax``) become NaN, converged ones are marked in ``conv``.

    Returns
    -------
    (keep, |step|)
        Which active entries go on, and the step sizes (for the next stopping test)."""
    ln = l - step
    lam[act] = ln
    ok = np.isfinite(ln) & (np.abs(ln) < rmax)
    a_step = np.abs(step)
    done = ok & newton_done(a_step, ln, last, tol)
    conv[act[done]] = True
    lam[act[~ok]] = np.nan
    return ok & ~done, a_step


def newton_done(a_step, ln, last, tol):
    """Newton's stopping rule: the step |a_step| is below ``tol`` relative to the iterate ``ln``,
    or the iteration is clearly quadratic (step ratio < 0.1 against the previous step ``last``,
    inf when there is none) and the error left after the step, |step|^3 / |previous|^2, is."""
    scale = tol * (1.0 + np.abs(ln))
    quad = np.isfinite(last) & (a_step < 0.1 * last) & (a_step ** 3 <= scale * last * last)
    return (a_step <= scale) | quad


def _horner(G, l):
    """p(l) and p'(l) of the polynomials with descending coefficients G (D, B) at l (B,)."""
    p = G[0] + 0j
    if G.shape[0] == 1:
        return p, np.zeros(l.shape, complex)
    dp = p.copy()
    p *= l
    p += G[1]
    for d in range(2, G.shape[0]):
        dp *= l
        dp += p
        p *= l
        p += G[d]
    return p, dp


def verify_qp_on_family(spec, n_cells=4, n_s=3):
    """Build the rows' quasi-polynomials as a worker would and compare them with
    family(x, y).characteristic_function(s) at random cells and points (1e-10 relative)."""
    try:
        rng = np.random.default_rng(12345)
        builder = RowBuilder(spec.fam, spec.xs, True, spec.n)
        qpr = QPRows(spec.xs, spec.n, spec.bal, spec.rbound)
        nx, ny = len(spec.xs), len(spec.ys)
        if nx <= 3:
            return False, "row too short for the affine row construction"
        rows = np.unique(np.concatenate([[0, ny - 1], rng.integers(0, ny, n_cells)]))
        for j in rows:
            A0, taus, As, _ = builder.build(spec.ys[j])
            if not builder.last_affine:
                return False, f"row {j} not affine"
            qp = qpr.row(A0, taus, As)
            if qp is None:
                return False, "quasi-polynomial expansion failed its check against the row arrays"
            for c in rng.integers(0, nx, 2):
                dde = spec.fam(spec.xs[c], spec.ys[j])
                for _ in range(n_s):
                    s = random_point(rng, spec.rbound, dde.tau_max)
                    if not qp_agrees([Pk[c] for Pk in qp[0]], qp[1][c], s, complex(dde.characteristic_function(s))):
                        return False, f"quasi-polynomial disagrees with the family at cell ({int(c)}, {int(j)})"
        return True, None
    except Exception as exc:  # noqa: BLE001 - user code failed at a check cell: the matrix path
        return False, f"quasi-polynomial not used: {type(exc).__name__}: {exc}"


def _qp_eval(P, H, cells, s):
    """f(s) of the cells' quasi-polynomials at points s (C, T) (cell c = cells[row])."""
    f = np.zeros(s.shape, complex)
    for k, Pk in enumerate(P):
        G = Pk[cells]  # (C, d + 1) descending
        p = np.broadcast_to(G[:, :1], s.shape).astype(complex)
        for d in range(1, G.shape[1]):
            p = p * s + G[:, d:d + 1]
        h = H[cells, k][:, None]
        f += p * np.exp(-h * s) if np.any(h) else p
    return f


def count_right(P, H, cells, gamma, R, X, n0=192, levels=5):
    """Roots of the cells' quasi-polynomials with Re s > gamma, by the winding number of f.

    A floating check (not a certificate): the argument of f is followed along the upper half of
    the rectangle [gamma, X] x [-R, R] (the root bounds for Re s >= gamma), from (X, 0) up, left
    and down to (gamma, 0); f is real on the real axis, so the change of argument is pi times the
    count.  Each side starts with ``n0`` points; steps of the argument above pi/4 are bisected, up
    to ``levels`` times.  -1 where the winding is not resolved (a root close to the path, or f
    vanishing on it): the caller collocates those cells instead.

    Returns
    -------
    (C,) int ndarray
    """
    cells = np.asarray(cells)
    out = np.full(cells.size, -1)
    t = np.linspace(0.0, 1.0, n0)
    for q, c in enumerate(cells):
        g, r, x = float(gamma[q]), float(R[q]), float(X[q])
        if not (np.isfinite(r) and np.isfinite(x) and x > g):
            continue
        s = np.concatenate([x + 1j * r * t, x + (g - x) * t[1:] + 1j * r, g + 1j * r * (1 - t[1:])])
        with np.errstate(all="ignore"):
            f = _qp_eval(P, H, np.array([c]), s[None, :])[0]
            for _ in range(levels):
                step = np.angle(f[1:] / f[:-1])
                wide = np.flatnonzero(~(np.abs(step) <= np.pi / 4))
                if not wide.size:
                    break
                mid = 0.5 * (s[wide] + s[wide + 1])
                fm = _qp_eval(P, H, np.array([c]), mid[None, :])[0]
                s = np.insert(s, wide + 1, mid)
                f = np.insert(f, wide + 1, fm)
            step = np.angle(f[1:] / f[:-1])
        if np.all(np.isfinite(step)) and np.max(np.abs(step)) <= np.pi / 4 and np.all(f != 0):
            total = step.sum() / np.pi
            if abs(total - round(total)) < 0.05:
                out[q] = int(round(total))
    return out
