"""Batched root tracking: Newton on det Delta for many cells at once, the bookkeeping of the tracked
root sets (selection, velocities, lost roots, delay-chain cover, seeds) and the collocated cells.

Layout (n, n, batch) so that every update is a contiguous vector operation; the LU with partial
pivoting of ``_lu_trace`` runs on the whole batch in a few dozen numpy calls.
"""
from __future__ import annotations

import numpy as np

from .. import collocation
from ..systems import LinearDDE
from ._family import arrays_of, row_T
from ._qp import apply_step, give_up_far, newton_qp

_DUP_RTOL = 1e-8  # two polished roots closer than this (relative) are one root
_REAL_SNAP = 1e-12  # |Im| below this (relative) after Newton: a real root


def _delta_batch(A0T, tausT, AsT, c, lam):
    """Delta(lam) and Delta'(lam) for batch entries with cell indices c: (n, n, B) complex."""
    n = A0T.shape[0]
    D = (-A0T[:, :, c]).astype(complex)
    Dp = np.zeros_like(D)
    ii = np.arange(n)
    D[ii, ii, :] += lam
    Dp[ii, ii, :] = 1.0
    for j in range(tausT.shape[0]):
        t = tausT[j, c]
        if not np.any(t):
            continue
        e = np.exp(-lam * t)
        Aj = AsT[j][:, :, c]
        D -= e * Aj
        Dp += (t * e) * Aj
    return D, Dp


def _lu_trace(D, X):
    """tr(D^{-1} X) and det D for (n, n, B) stacks, by LU with partial pivoting (D, X overwritten)."""
    n, _, B = D.shape
    ar = np.arange(B)
    sign = np.ones(B)
    for k in range(n - 1):
        piv = k + np.argmax(np.abs(D[k:, k, :]), axis=0)
        sw = np.flatnonzero(piv != k)
        if sw.size:
            p = piv[sw]
            for M in (D, X):
                tmp = M[k, :, sw].copy()
                M[k, :, sw] = M[p, :, sw]
                M[p, :, sw] = tmp
            sign[sw] = -sign[sw]
        pk = D[k, k, :]
        pk = np.where(pk == 0, 1e-300, pk)
        D[k, k, :] = pk
        l = D[k + 1:, k, :] / pk
        D[k + 1:, k + 1:, :] -= l[:, None, :] * D[k, None, k + 1:, :]
        X[k + 1:, :, :] -= l[:, None, :] * X[k, None, :, :]
    D[n - 1, n - 1, :] = np.where(D[n - 1, n - 1, :] == 0, 1e-300, D[n - 1, n - 1, :])
    for k in range(n - 1, -1, -1):
        if k < n - 1:
            X[k] -= np.einsum("jb,jcb->cb", D[k, k + 1:, :], X[k + 1:, :, :])
        X[k] /= D[k, k, :]
    tr = np.zeros(B, complex)
    det = sign.astype(complex)
    for k in range(n):
        tr += X[k, k, :]
        det *= D[k, k, :]
    del ar
    return tr, det


def newton(A0T, tausT, AsT, cell, lam, tol=1e-11, maxit=16, rmax=np.inf, qp=None, reach=None):
    """Batched Newton on det Delta (matrix path) or on the row's quasi-polynomial ``qp``:
    (roots, converged); ``reach`` per entry as in ``_qp.newton_qp``."""
    if qp is not None:
        # scalar iterations are cheap: allow the linear convergence near a (nearly) double root
        return newton_qp(qp[0], qp[1], cell, lam, tol, max(maxit, 24), rmax, reach=reach,
                         drop_duplicates=reach is not None)
    with np.errstate(all="ignore"):
        return _newton_impl(A0T, tausT, AsT, cell, lam, tol, maxit, rmax, reach)


def _newton_impl(A0T, tausT, AsT, cell, lam, tol, maxit, rmax, reach=None):
    """Newton lam <- lam - 1/tr(Delta^{-1} Delta') for a flat batch (cell[b], lam[b]).

    Returns (lam, converged); the update and stopping rule are ``_qp.apply_step``.
    """
    lam = np.array(lam, dtype=complex)
    start = lam.copy() if reach is not None else None
    conv = np.zeros(lam.shape, bool)
    act = np.flatnonzero(np.isfinite(lam))
    last = np.full(act.size, np.inf)
    for _ in range(maxit):
        if act.size == 0:
            break
        l = lam[act]
        D, Dp = _delta_batch(A0T, tausT, AsT, cell[act], l)
        tr, _ = _lu_trace(D, Dp)
        with np.errstate(all="ignore"):
            keep, a_step = apply_step(lam, conv, act, l, 1.0 / tr, last, tol, rmax)
            if reach is not None:
                keep &= give_up_far(lam, act, start, reach)
        act, last = act[keep], a_step[keep]
    return lam, conv


# A tracked root may move at most this fraction of the spacing 2 pi / tau of a root chain per
# step; a larger displacement may be a jump to another root, so the cell is collocated instead.
_JUMP_FRACTION = 0.2


def jump_limit(tm):
    """Largest accepted displacement of a tracked root per step at largest delay ``tm``."""
    tm = np.asarray(tm, float)
    with np.errstate(divide="ignore"):
        return np.where(tm > 0, _JUMP_FRACTION * 2 * np.pi / np.where(tm > 0, tm, 1.0), np.inf)


def track_newton(A0T, tausT, AsT, cell, start, qp=None):
    """Newton from ``start``; a root that moved by more than the jump limit is not accepted (and
    an iterate that wanders beyond twice the limit is given up early)."""
    tm = np.max(tausT[:, cell], axis=0) if tausT.shape[0] else np.zeros(cell.shape)
    lim = jump_limit(tm)
    lam, ok = newton(A0T, tausT, AsT, cell, start, qp=qp, reach=np.broadcast_to(2.0 * lim, np.shape(start)))
    ok &= np.abs(lam - start) <= lim
    return lam, ok


def residuals(A0T, tausT, AsT, cell, lam, bal=None):
    """|det Delta(lam)| / S (balanced Hadamard scale ``_linalg.hadamard_scale``, batched)."""
    D, Dp = _delta_batch(A0T, tausT, AsT, cell, lam)
    n = A0T.shape[0]
    T = np.abs(A0T[:, :, cell]) + np.eye(n)[:, :, None] * np.abs(lam)
    for j in range(tausT.shape[0]):
        T = T + np.abs(np.exp(-lam * tausT[j, cell])) * np.abs(AsT[j][:, :, cell])
    if bal is not None:
        T = T * (bal[None, :] / bal[:, None])[:, :, None]
    scale = np.prod(np.sqrt(np.sum(T ** 2, axis=1)), axis=0)
    with np.errstate(all="ignore"):  # only det is used; the trace of D^-1 D' may overflow
        _, det = _lu_trace(D, Dp)
    return np.abs(det) / np.where(scale > 0, scale, 1.0)


def select(cell, lam, ok, C, M):
    """Per cell: distinct converged roots (upper half-plane), rightmost first -> (C, M) NaN-padded."""
    lam = np.where(lam.imag < 0, np.conj(lam), lam)
    small = np.abs(lam.imag) <= _REAL_SNAP * (1.0 + np.abs(lam))
    lam = np.where(small, lam.real + 0j, lam)
    keep = ok & np.isfinite(lam)
    cell, lam = cell[keep], lam[keep]
    order = np.lexsort((lam.imag, -lam.real, cell))
    cell, lam = cell[order], lam[order]
    dup = np.zeros(lam.shape, bool)
    for s in range(1, 6):
        if s >= lam.size:
            break
        same = cell[s:] == cell[:-s]
        close = np.abs(lam[s:] - lam[:-s]) <= _DUP_RTOL * (1.0 + np.abs(lam[s:]))
        dup[s:] |= same & close
    cell, lam = cell[~dup], lam[~dup]
    start = np.searchsorted(cell, np.arange(C))
    rank = np.arange(cell.size) - start[cell] if cell.size else np.zeros(0, int)
    out = np.full((C, M), np.nan + 0j)
    m = rank < M
    out[cell[m], rank[m]] = lam[m]
    counts = np.bincount(cell, minlength=C)
    return out, counts


def velocity(new, P, V, lim):
    """Per-step displacement of each root of ``new`` (C, M) from the previous cell's root it
    continues (matched to the predicted positions P + V); 0 for a root without a match."""
    pred = P + np.where(np.isfinite(V), V, 0)
    d = np.abs(new[:, :, None] - pred[:, None, :])
    d = np.where(np.isfinite(d), d, np.inf)
    q = np.argmin(d, axis=2)
    ds = np.sort(d, axis=2)
    dm = ds[..., 0]
    d2 = ds[..., 1] if d.shape[2] > 1 else np.full(dm.shape, np.inf)
    org = np.take_along_axis(P, q, 1)
    # only a predictor: an unambiguous nearest match within a few jump limits is enough
    v = np.where((dm <= 3 * lim[:, None]) & (dm < 0.5 * d2), new - org, 0)
    return np.where(np.isfinite(new), v, np.nan)


_LOST_CUSHION = 1.0  # lost roots within this many jump limits of the leading ones count


def lost_leading(new, pred, lim, lead):
    """Per cell: did the tracking lose one of the leading roots?  A previous root (at its
    predicted position ``pred``) is lost when no new root lies within the jump limit; it counts
    when its real part reaches the real part of the ``lead``-th new root (or fewer than ``lead``
    roots were found).  Roots lost far to the left of the leading ones (fast modes of a delay
    chain, which move by more than the jump limit per step) cannot set the abscissa or the count
    before a check cell collocates again, so they do not force a collocation."""
    C = new.shape[0]
    fin_new = np.isfinite(new)
    nre = np.where(fin_new, new.real, -np.inf)
    srt = -np.sort(-nre, axis=1)
    L = min(lead, new.shape[1])
    thr = srt[:, L - 1] if L >= 1 else np.full(C, -np.inf)
    few = ~np.isfinite(thr)
    D = np.abs(pred[:, :, None] - new[:, None, :])
    D = np.where(np.isfinite(D), D, np.inf)
    q = np.argmin(D, axis=2)  # nearest new root of each previous root
    d = np.take_along_axis(D, q[:, :, None], 2)[:, :, 0]
    back = np.argmin(D, axis=1)  # nearest previous root of each new root
    mutual = np.take_along_axis(back, q, 1) == np.arange(pred.shape[1])[None, :]
    # lost: no new root within the jump limit, or its nearest new root belongs to another one --
    # except a real root whose nearest new root is complex: a real pair that met and left the
    # axis continues as one upper-half-plane root
    nearest = np.take_along_axis(new, q, 1)
    merged = (pred.imag == 0) & np.isfinite(nearest) & (nearest.imag != 0)
    lost = np.isfinite(pred) & ((d > lim[:, None]) | (~mutual & ~merged))
    cushion = _LOST_CUSHION * lim[:, None]
    big = lost & (pred.real >= thr[:, None] - cushion - 1e-9 * (1.0 + np.abs(thr[:, None])))
    return few | big.any(axis=1)


_CHAIN_POWER = 3.0  # Re of a delay-chain root rises at most like (tau_c / tau)^this (see chain_cover)


def chain_cover(cover, cover_tm, tm):
    """Where roots unknown at the last collocation of a cell may be now.

    A collocation lists the cell's M rightmost roots; roots left of the leftmost of them
    (``cover``, at largest delay ``cover_tm``) are unknown.  Tracking cannot follow the roots of a
    delay chain (they move by more than the jump limit per step, and fresh ones enter from
    Re = -inf as the delay grows), so such a root can rise into the tracked set between two check
    cells.  Along a chain sigma tau ~ -log |s| + const, so Re s moves like 1/tau; near the plant's
    roots the roots interact and move faster (observed up to (tau_c/tau)^2.6 on ehs-valve-delay),
    so the cover is moved by (tau_c/tau)^3.  When the delays do not grow the cover stays."""
    with np.errstate(all="ignore"):
        r = np.where((tm > cover_tm) & (cover_tm > 0), cover_tm / np.where(tm > 0, tm, 1.0), 1.0)
        moved = np.where(cover < 0, cover * r ** _CHAIN_POWER, cover)
    return np.where(np.isfinite(cover), moved, -np.inf)


def second_re(roots):
    """Per cell: real part of the second-rightmost tracked root (the rightmost if there is one only,
    +inf if none): an unknown root rising above it may change the cell's leading roots."""
    re = np.where(np.isfinite(roots), roots.real, -np.inf)
    srt = -np.sort(-re, axis=1)
    out = srt[:, 1] if srt.shape[1] > 1 else srt[:, 0]
    out = np.where(np.isfinite(out), out, srt[:, 0])
    return np.where(np.isfinite(out), out, np.inf)


def newton_seeds(roots, cells_of_rows, tau_max, vel=None):
    """Flat Newton seeds from a (C, M) NaN-padded root array, moved by the previous step's
    displacement ``vel`` (a secant predictor, so that the corrector's displacement is second
    order); real roots get a tiny imaginary kick (so a colliding real pair can leave the axis) and
    nearly real pairs spawn two real seeds."""
    R = roots[cells_of_rows]  # (C, K, M)
    if vel is not None:
        R = R + np.where(np.isfinite(vel), vel, 0)[cells_of_rows]
    C = R.shape[0]
    cell = np.broadcast_to(np.arange(C)[:, None, None], R.shape).ravel()
    lam = R.ravel()
    ok = np.isfinite(lam)
    cell, lam = cell[ok], lam[ok]
    real = lam.imag == 0
    lam = np.where(real, lam + 1e-7j * (1.0 + np.abs(lam)), lam)
    w = 1.0 / max(tau_max, 1e-300)
    near = (~real) & (lam.imag < 1e-2 * (np.abs(lam.real) + w))
    if np.any(near):
        d = 2.0 * lam.imag[near] + 1e-3 * (1.0 + np.abs(lam[near]))
        cell = np.concatenate([cell, cell[near], cell[near]])
        lam = np.concatenate([lam, lam[near].real + d, lam[near].real - d]).astype(complex)
    # two real roots of a cell approaching each other may have met and left the axis as a
    # complex pair: seed that pair at their midpoint, half their distance off the axis
    Rr = R.reshape(C, -1)
    isr = np.isfinite(Rr) & (Rr.imag == 0)
    if np.count_nonzero(isr) >= 2:
        re = np.sort(np.where(isr, Rr.real, np.nan), axis=1)  # NaN last
        a_, b_ = re[:, :-1], re[:, 1:]
        gap = b_ - a_
        close = np.isfinite(gap) & (gap > 0) & (gap < 0.25 * (np.abs(a_ + b_) / 2 + w))
        if np.any(close):
            ci, qi = np.nonzero(close)
            mid = 0.5 * (a_[ci, qi] + b_[ci, qi]) + 0.5j * gap[ci, qi]
            cell = np.concatenate([cell, ci])
            lam = np.concatenate([lam, mid]).astype(complex)
    return cell, lam


# ---------------------------------------------------------------------------------------------
# Collocation (Chebyshev, infinitesimal generator) -- used for seeding and checks
# ---------------------------------------------------------------------------------------------

def _generator(A0, taus, As, N):
    """Collocation matrix of the generator (collocation.generator_matrix) for one cell's arrays.

    Padding delays (tau = 0 or a zero matrix, from rows with fewer delays) are dropped.
    """
    live = [(t, A) for t, A in zip(taus, As) if t > 0 and np.any(A)]
    if not live:
        return A0.copy()
    return collocation.generator_matrix(LinearDDE(A0, live), N)


def colloc_cells(A0, taus, As, cells, N, M, extra=0, qp=None):
    """Collocation + Newton polish for the given cells (indices into the row arrays).

    Returns a (len(cells), M + extra) root array and the number of unstable roots among *all*
    polished collocation eigenvalues (for cells whose tracked set saturates)."""
    A0T, tausT, AsT = row_T(A0, taus, As)
    cl, lm = [], []
    for q, c in enumerate(cells):
        ev = np.linalg.eigvals(_generator(A0[c], taus[c], As[c], N))
        ev = ev[np.isfinite(ev) & (ev.imag >= -1e-9 * (1 + np.abs(ev)))]
        ev = ev[np.argsort(-ev.real)][: 2 * (M + extra) + 4]
        cl.append(np.full(ev.size, c))
        lm.append(ev)
    cl = np.concatenate(cl) if cl else np.zeros(0, int)
    lm = np.concatenate(lm) if lm else np.zeros(0, complex)
    lam, ok = newton(A0T, tausT, AsT, cl, lm, qp=qp)
    out, _ = select(cl, lam, ok, A0.shape[0], M + extra)
    return out[np.asarray(cells)]


def derived(roots):
    """abscissa, n_unstable, rightmost root, root nearest the axis (Im > 0) of (C, M) root sets."""
    re = roots.real
    valid = np.isfinite(roots)
    rr = np.where(valid, re, -np.inf)
    k = np.argmax(rr, axis=1)
    C = roots.shape[0]
    right = roots[np.arange(C), k]
    absc = rr[np.arange(C), k]
    absc = np.where(np.isfinite(absc), absc, np.nan)
    mult = np.where(np.abs(roots.imag) > 0, 2, 1)
    nun = np.sum(np.where(valid & (re > 0), mult, 0), axis=1)
    cx = valid & (roots.imag > 0)
    ar = np.where(cx, np.abs(re), np.inf)
    kn = np.argmin(ar, axis=1)
    near = np.where(np.isfinite(ar[np.arange(C), kn]), roots[np.arange(C), kn], np.nan + 0j)
    rl = valid & (roots.imag == 0)
    ar2 = np.where(rl, np.abs(re), np.inf)
    kr = np.argmin(ar2, axis=1)
    nreal = np.where(np.isfinite(ar2[np.arange(C), kr]), roots.real[np.arange(C), kr], np.nan)
    return absc, nun, right, near, nreal


def choose_N(probes, M):
    """Smallest collocation degree whose polished rightmost M roots agree with the next degree's."""
    Ns = (12, 16, 20, 28, 40, 56)
    best = Ns[0]
    for dde in probes:
        m = max(len(dde.delays), 1)
        A0, taus, As = arrays_of(dde, m)
        prev = None
        chosen = Ns[-1]
        for N in Ns:
            r = colloc_cells(A0[None], taus[None], As[None], [0], N, M)[0]
            r = r[np.isfinite(r)]
            if prev is not None and prev.size == r.size and r.size and np.allclose(
                    np.sort_complex(prev), np.sort_complex(r), rtol=1e-8, atol=1e-10):
                chosen = last_N
                break
            prev, last_N = r, N
        best = max(best, chosen)
    return best
