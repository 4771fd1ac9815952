"""Rightmost characteristic roots of linear retarded delay systems, with proofs.

``spectrum`` chains four steps: Chebyshev collocation of the infinitesimal generator
(:mod:`delaystab.collocation`) gives approximations; Newton on the characteristic matrix polishes
them; every approximation gets a small box whose certified root count proves a simple root (count
1) or a cluster (count k: a disk, the number of roots in it, the roots separated where the data
allow) (:func:`delaystab.certify.isolate_roots`); and the certified count right of the listing's
abscissa gamma (:func:`delaystab.certify.count_roots`) proves that no root was missed.  The
collocation degree N grows while that count finds more roots than the boxes hold.

Stability (``n_unstable``, ``stable``, ``marginal``) always comes from a certified count at
Re s = 0: from the listing when it is certified down to a gamma < 0, else from
``count_roots(system, 0)`` directly.  A proven box or cluster that straddles the imaginary axis is
*undecided* (``n_undecided``): the system is then marginal, never stable.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import time

import numpy as np

from . import _checks, collocation
from .certify import count_roots, isolate_roots
from .certify._isolate import isolate_and_count
from ._json import jsonable
from ._linalg import balance, blas_single, residual_scale
from .systems import LinearDDE, QuasiPolynomial, as_dde

__all__ = ["spectrum", "Spectrum", "polish", "rightmost", "stable", "balance"]

_EPS = np.finfo(float).eps
_MAX_ROOTS = 100_000      # n_roots beyond this cannot be resolved by any allowed collocation
_MAX_SKIPS = 2            # collocation degrees skipped (not certified) while the listing is short
# the collocation on the delayed directions only from 4 states (below, the full matrix is at most
# 3 (N + 1) wide and cheap; the starts it gives in tight clusters were tested more)
_REDUCED_MIN_STATES = 4


@dataclass
class Spectrum:
    """Rightmost characteristic roots with their proofs (the result of :func:`spectrum`).

    Parameters
    ----------
    roots : complex ndarray
        The roots, rightmost first (descending real part; of a conjugate pair the one with
        positive imaginary part first), each repeated by its multiplicity; the members of an
        unresolved cluster appear as its centre repeated by its count.  Conjugate pairs are
        exact pairs, real roots exactly real.
    residuals : ndarray
        Relative backward error of each root: sigma_min(Delta(lambda)) / (|lambda| + ||A0|| +
        sum ||Aj|| e^{-Re(lambda) tau_j}) in balanced coordinates
        (:func:`delaystab._linalg.residual_scale`).
    error_estimates : ndarray
        Estimated absolute error of each root: the last Newton correction (at least the
        rounding level), the radius for a cluster member.
    N : int
        Collocation degree used (0 for an ODE).
    certified : bool
        Every listed root lies in a proven box (simple root or cluster) and the certified count
        right of ``gamma`` equals the number listed there: the listing is complete.
    gamma : float
        Real part left of which the listing is not claimed complete.
    n_unstable : int
        Roots with Re s > 0, with multiplicity (proven when ``stability_certified``); roots in
        boxes that straddle the axis are not included (see ``n_undecided``).
    on_boundary : complex ndarray
        Roots (or cluster centres) whose proven box straddles the imaginary axis, or which lie
        within rounding of it (uncertified).
    count : RootCount, optional
        The certified count right of ``gamma``.
    multiplicities : int ndarray, optional
        Count of each distinct entry of ``roots`` (a cluster's count for its centre).
    converged : bool ndarray, optional
        Newton converged for each root.
    history : list of dict
        One entry per collocation degree tried.
    elapsed : float
        Wall time, seconds.
    system : LinearDDE, optional
        The analysed system.
    message : str
        Why the result is not certified, notes on clusters and budgets.
    error_bounds : ndarray, optional
        Proven bound of |root - exact root| for each listed root (the radius of its proven box),
        NaN where none is proven.
    clusters : list of Inclusion
        Proven clusters: boxes with more than one root that could not be separated (a multiple
        root or roots closer than the data resolve) -- centre, radius, count, certified.
    n_undecided : int
        Roots in proven boxes that straddle the imaginary axis (with multiplicity): whether
        they are stable cannot be decided; the system is then marginal, not stable.
    stability_certified : bool
        ``n_unstable`` and ``n_undecided`` come from a certified count at Re s = 0.
    count_at_zero : RootCount, optional
        The certified count at Re s = 0 when it was made separately (listing not certified to
        the axis).

    Examples
    --------
    >>> import delaystab as ds
    >>> sp = ds.spectrum(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])]), n_roots=2)   # x' = -x(t-1)
    >>> sp.stable, sp.certified, round(sp.abscissa, 6)
    (True, True, -0.318132)
    """

    roots: np.ndarray
    residuals: np.ndarray
    error_estimates: np.ndarray
    N: int
    certified: bool
    gamma: float
    n_unstable: int
    on_boundary: np.ndarray
    count: object = None
    multiplicities: np.ndarray | None = None
    converged: np.ndarray | None = None
    history: list = field(default_factory=list)
    elapsed: float = 0.0
    system: object = None
    message: str = ""
    error_bounds: np.ndarray | None = None
    clusters: list = field(default_factory=list)
    n_undecided: int = 0
    stability_certified: bool = False
    count_at_zero: object = None

    @property
    def abscissa(self) -> float:
        """Largest real part of the listed roots (-inf when none)."""
        return float(np.max(self.roots.real)) if self.roots.size else -np.inf

    @property
    def stable(self) -> bool:
        """Proven: no root with Re s >= 0 (none unstable, none undecided or on the axis).

        False whenever stability could not be certified (``stability_certified`` False; the
        message says why): "certified" means proven.
        """
        return (self.stability_certified and self.n_unstable == 0 and self.n_undecided == 0
                and self.on_boundary.size == 0)

    @property
    def marginal(self) -> bool:
        """Not stable and not proven unstable: no root is proven in Re s > 0, and ``n_undecided``
        roots lie on the imaginary axis or within the proven band around it (a box or band that
        straddles the axis; their side is not decided, e.g. a root at 0 or a cluster across the
        axis).  Never True together with ``stable``."""
        return (self.stability_certified and self.n_unstable == 0
                and (self.n_undecided > 0 or self.on_boundary.size > 0))

    def __len__(self):
        return len(self.roots)

    def __repr__(self) -> str:
        r = ", ".join(f"{z.real:.6g}{z.imag:+.6g}j" for z in self.roots[:6])
        more = " ..." if len(self.roots) > 6 else ""
        state = ("stable" if self.stable else "marginal" if self.marginal else
                 "unstable" if self.stability_certified else "stability not certified")
        return (f"<Spectrum {state}: abscissa={self.abscissa:.6g}, n_unstable={self.n_unstable}, "
                f"N={self.N}, certified={self.certified}, roots=[{r}{more}]>")

    def to_dict(self) -> dict:
        """Plain JSON-able data (:func:`delaystab._json.jsonable`: NaN -> None, inf -> "inf")."""
        return jsonable({
            "roots": self.roots, "residuals": self.residuals,
            "error_estimates": self.error_estimates, "error_bounds": self.error_bounds,
            "abscissa": self.abscissa, "n_unstable": int(self.n_unstable),
            "n_undecided": int(self.n_undecided), "stable": bool(self.stable),
            "marginal": bool(self.marginal), "on_boundary": self.on_boundary,
            "certified": bool(self.certified),
            "stability_certified": bool(self.stability_certified), "gamma": self.gamma,
            "N": int(self.N), "clusters": self.clusters, "count": self.count,
            "count_at_zero": self.count_at_zero, "elapsed_s": self.elapsed,
            "history": self.history, "message": self.message})

    def plot(self, ax=None, **kw):
        """The roots in the complex plane (:func:`delaystab.plotting.spectrum.plot_spectrum`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into this axes (default: a new figure).
        **kw
            ``title``.

        Returns
        -------
        PlotResult
        """
        from .plotting.spectrum import plot_spectrum
        return plot_spectrum(self, ax=ax, **kw)


# ---------------------------------------------------------------------------------------------
def _residuals(dde: LinearDDE, lam: np.ndarray) -> np.ndarray:
    """sigma_min(Delta(lambda)) / residual_scale: the relative backward error of each root."""
    if lam.size == 0:
        return np.zeros(0)
    with np.errstate(all="ignore"):
        M = dde.characteristic_matrix(lam)
        ok = np.all(np.isfinite(M), axis=(-2, -1))
        M = np.where(ok[..., None, None], M, 0.0)
        smin = np.linalg.svd(M, compute_uv=False)[..., -1]
        return np.where(ok, smin / residual_scale(dde, lam), np.inf)


def _log_derivative(dde: LinearDDE, z: np.ndarray):
    """f'/f = tr(Delta(z)^{-1} Delta'(z)) of f = det Delta at the points z: (values, finite).

    Points where Delta or Delta' is not finite are flagged (never passed to LAPACK, which prints
    on stdout for inf/NaN input; their value is NaN); an exactly singular Delta (a point on a
    root) gives inf.
    """
    with np.errstate(all="ignore"):
        M = dde.characteristic_matrix(z)
        Md = dde.characteristic_matrix_derivative(z)
        fin = np.all(np.isfinite(M), axis=(-2, -1)) & np.all(np.isfinite(Md), axis=(-2, -1))
    tr = np.full(np.shape(z), complex("nan"))
    if np.any(fin):
        M, Md = M[fin], Md[fin]
        try:
            tr[fin] = np.trace(np.linalg.solve(M, Md), axis1=-2, axis2=-1)
        except np.linalg.LinAlgError:
            out = np.empty(M.shape[0], dtype=complex)
            for k in range(M.shape[0]):
                try:
                    out[k] = np.trace(np.linalg.solve(M[k], Md[k]))
                except np.linalg.LinAlgError:
                    out[k] = np.inf
            tr[fin] = out
    return tr, fin


def polish(system, roots, *, maxiter: int = 30, tol: float = 4 * _EPS):
    """Newton's method on det Delta: lambda <- lambda - 1 / tr(Delta(lambda)^{-1} Delta'(lambda)).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        Coerced by :func:`delaystab.systems.as_dde`.
    roots : array_like
        Complex starting values.
    maxiter : int
        Newton steps at most.
    tol : float
        Stop when the relative Newton correction is below ``tol``.

    Returns
    -------
    roots : complex ndarray
        The iterates after the last step.
    steps : ndarray
        Last Newton correction of each root (absolute), at least 2 eps |root|.
    converged : bool ndarray
        The correction reached ``tol`` (or stalled at the rounding level).

    Examples
    --------
    >>> import numpy as np
    >>> from delaystab import LinearDDE
    >>> from delaystab.spectrum import polish
    >>> lam, steps, ok = polish(LinearDDE([[0.0]], [(1.0, [[-1.0]])]), [-0.3 + 1.3j])
    >>> bool(ok[0]), bool(abs(lam[0] - (-0.318131505 + 1.337235701j)) < 1e-9)
    (True, True)
    """
    dde = as_dde(system)
    lam = np.array(roots, dtype=complex).ravel()
    real_start = lam.imag == 0
    steps = np.full(lam.shape, np.inf)
    active = np.isfinite(lam)
    converged = np.zeros(lam.shape, dtype=bool)
    stall = np.zeros(lam.shape, dtype=int)
    for it in range(maxiter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        z = lam[idx]
        tr, fin = _log_derivative(dde, z)
        if not np.all(fin):
            active[idx[~fin]] = False
            idx, z, tr = idx[fin], z[fin], tr[fin]
            if idx.size == 0:
                break
        with np.errstate(divide="ignore", invalid="ignore"):
            # tr = f'/f; tr == 0 is a critical point of det, not a root: kick it off
            kick = 1e-3 * (1.0 + np.abs(z)) * (1 + 1j)
            step = np.where(np.isinf(tr), 0.0, np.where(tr != 0, 1.0 / tr, -kick))
            # damp wild steps (far from a root the Newton map jumps between basins)
            lim = 0.5 * (1.0 + np.abs(z))
            big = np.abs(step) > lim
            step = np.where(big, step * lim / np.where(big, np.abs(step), 1.0), step)
        znew = z - step
        znew = np.where(real_start[idx], znew.real + 0j, znew)
        lam[idx] = znew
        a = np.abs(step)
        done = a <= tol * np.maximum(np.abs(znew), 1e-300) + 1e-300
        # a correction that stops shrinking at the rounding level also ends the iteration
        prev = steps[idx]
        stall[idx] = np.where(a >= 0.5 * prev, stall[idx] + 1, 0)
        steps[idx] = a
        fin = done | ((stall[idx] >= 3) & (a <= 1e-10 * (1 + np.abs(znew))))
        converged[idx[fin]] = True
        active[idx[fin]] = False
        # a start still far from any root after a dozen steps is abandoned (quadratic
        # convergence from a collocation approximation takes a handful)
        if it >= 12:
            lost = ~fin & (a > 1e-6 * (1 + np.abs(znew)))
            active[idx[lost]] = False
        bad = ~np.isfinite(znew)
        active[idx[bad]] = False
    steps = np.maximum(np.where(np.isfinite(steps), steps, np.inf), 2 * _EPS * np.abs(lam))
    return lam, steps, converged


# ---------------------------------------------------------------------------------------------
# candidates: collocation eigenvalues + stiff seeds -> Newton -> upper half-plane approximations
# ---------------------------------------------------------------------------------------------
def _initial_N(dde: LinearDDE, K: int) -> int:
    """Degree guess from the number K of wanted roots.

    Chebyshev interpolation of e^{lambda theta} on [-tau_max, 0] needs N a little above
    |lambda| tau_max / 2, and the K rightmost delay branches are spaced ~2 pi / tau_max apart; the
    stiff ODE-like modes come from seeds (eig A0), so they need not raise N.  A scalar equation,
    or a system whose delays read one direction (a servo's control or valve delay), has its
    delay roots on one chain, up to |Im lambda| ~ pi (K + 2) / tau_max, and collocation resolves
    |lambda| tau_max ~ 1.75 N: N ~ 2 (K + 2) (the reduced collocation keeps this cheap; it is
    used from 4 states).  Otherwise a guess too small shows as a short listing and the next
    degree is tried before any proof; the certified count raises N when a guess misses a root.
    """
    if dde.n == 1 or (dde.n >= _REDUCED_MIN_STATES
                      and collocation.delay_row_space(dde).shape[0] == 1):
        return int(min(max(2 * K + 4, 10), 60))
    return int(min(max(6 + 1.2 * K, 10), 60))


def _short(lam, n_roots) -> bool:
    """True when the approximations cannot place gamma: no root is known beyond the K-th (the
    collocation has not resolved enough of the spectrum; certifying would count far to the left
    of the last approximation and report roots missing)."""
    K = n_roots if n_roots is not None else max(6, _weight_of(lam[lam.real > -1e-9]))
    return _weight_of(lam) <= K


def _weight_of(lam) -> int:
    """Roots that approximations in the closed upper half-plane stand for (conjugates too)."""
    return int(np.sum(np.where(lam.imag != 0, 2, 1)))


def _degree_sequence(N0: int, max_N: int):
    Ns, N = [], min(N0, max_N)
    while N < max_N:
        Ns.append(N)
        N = int(math.ceil(N * 1.6))
    Ns.append(max_N)
    return Ns


def _first_of_clusters(z, rtol):
    """Indices of the first member of each group of values closer than rtol (relative)."""
    if z.size == 0:
        return np.zeros(0, dtype=int)
    close = np.abs(z[:, None] - z[None, :]) <= rtol * (1.0 + np.abs(z[None, :]))
    earlier = np.tril(close, -1).any(axis=1)
    return np.flatnonzero(~earlier)


def _select_candidates(ev, n_roots, re_min, N, tau):
    ev = ev[np.isfinite(ev)]
    # spurious collocation eigenvalues sit at |lambda| tau >~ N; only resolved ones are candidates
    ok = np.abs(ev) * tau <= 1.2 * N + 10
    c = ev[ok] if np.count_nonzero(ok) else ev
    c = c[np.argsort(-c.real)]
    # unresolved modes show as tight clusters of spurious eigenvalues: one start per cluster
    c = c[_first_of_clusters(c, 1e-6)]
    if re_min is not None:
        sel = c[c.real > re_min - 0.25 * (1 + abs(re_min))]
        extra = c[len(sel):len(sel) + 4]
        return np.concatenate([sel, extra])
    K = (n_roots if n_roots is not None else 6)
    n_pos = int(np.count_nonzero(c.real > -1e-6))
    return c[:max(K, n_pos) + 10]


def _ode_seeds(dde):
    """Eigenvalues of A0 and of A0 + sum Aj: starting points for the ODE-like (stiff) modes.

    A fast mode with |lambda| tau_max >> N is invisible to a small collocation but sits near an
    eigenvalue of A0 (the delayed terms perturb it by |Aj e^{-lambda tau_j}|); Newton from there
    finds it without raising N.
    """
    seeds = [np.linalg.eigvals(dde.A0), np.linalg.eigvals(dde.A0 + sum(A for _, A in dde.delays))]
    z = np.concatenate(seeds)
    return z[np.isfinite(z)]


def _approximations(dde, ev, N, n_roots, re_min, seeds):
    """Polished approximations in the closed upper half-plane, with their Newton corrections.

    Newton limits whose backward error is at the rounding level are kept; so are starts that
    stalled near a root (a multiple root or a cluster makes Newton slow): the proven boxes
    decide what they hold.
    """
    cand = _select_candidates(ev, n_roots, re_min, N, dde.tau_max) if N else ev
    if seeds is not None and seeds.size:
        far = np.abs(seeds) * dde.tau_max > 0.3 * N
        cand = np.concatenate([cand, seeds[far]])
    upper = cand[cand.imag >= -1e-12 * np.maximum(1, np.abs(cand))]
    near_real = np.abs(upper.imag) <= 1e-8 * np.maximum(1.0, np.abs(upper))
    start = np.where(near_real, upper.real + 0j, upper)
    lam, steps, conv = polish(dde, start)
    redo = near_real & ~conv          # a near-real start that does not converge: try complex
    if np.any(redo):
        l2, s2, c2 = polish(dde, start[redo] + 1e-6j * np.maximum(1.0, np.abs(start[redo])))
        lam[redo], steps[redo], conv[redo] = l2, s2, c2
    ok = np.isfinite(lam)
    lam, steps, conv = lam[ok], steps[ok], conv[ok]
    lam = np.where(lam.imag < 0, lam.conj(), lam)
    lam = np.where(np.abs(lam.imag) <= 8 * _EPS * np.abs(lam), lam.real + 0j, lam)
    res = _residuals(dde, lam)
    # converged limits, and starts that stalled close to a root (Newton is slow near a multiple
    # root or a cluster): the proven boxes decide what those hold
    keep = (conv & (res <= 1e-10)) | ((res <= 1e-6) & (steps <= 1e-4 * (1 + np.abs(lam))))
    lam, steps, conv = lam[keep], steps[keep], conv[keep]
    # a stalled start next to a converged limit is that root again (the moderate box of the
    # limit, 1e-6 relative, holds any near-double partner; the duplicate would shrink that box
    # and make gamma count the root twice)
    if np.any(conv) and np.any(~conv):
        near = np.abs(lam[~conv][:, None] - lam[conv][None, :]) \
            <= 0.5e-6 * (1 + np.abs(lam[conv]))[None, :]
        drop = np.flatnonzero(~conv)[near.any(axis=1)]
        if drop.size:
            keep = np.ones(lam.size, bool)
            keep[drop] = False
            lam, steps, conv = lam[keep], steps[keep], conv[keep]
    steps = np.where(conv, steps, np.maximum(steps, 1e-8 * (1 + np.abs(lam))))
    # coincident Newton limits are one approximation (the boxes count multiplicities)
    order = np.lexsort((-lam.imag, -lam.real))
    lam, steps, conv = lam[order], steps[order], conv[order]
    idx = _first_of_clusters(lam, 1e-13)
    return lam[idx], steps[idx], conv[idx]


# ---------------------------------------------------------------------------------------------
# the proof of a listing
# ---------------------------------------------------------------------------------------------
@dataclass
class _Listing:
    lam: np.ndarray               # listed roots (with multiplicity, conjugates included)
    err: np.ndarray               # error estimates
    bound: np.ndarray             # proven error bounds (NaN: none)
    conv: np.ndarray
    gamma: float
    certified: bool
    count: object = None
    inclusions: list = field(default_factory=list)
    missing: int = 0
    message: str = ""


def _weight(inc) -> int:
    """Roots an inclusion stands for in the whole plane (an upper box also holds its mirror)."""
    return inc.count if inc.symmetric else 2 * inc.count


def _expand(inclusions, steps_of, centroids=None):
    """The listed roots of inclusions (conjugates mirrored, clusters repeated by their count;
    a cluster listed at its centroid when ``centroids`` holds one for it)."""
    lam, err, bnd = [], [], []
    for inc in inclusions:
        c = inc.center
        e = steps_of(c) if inc.count == 1 or (inc.symmetric and inc.count == 2 and c.imag) \
            else inc.radius
        b = inc.radius if inc.certified else math.nan
        if centroids and id(inc) in centroids:
            c, e = centroids[id(inc)]
            b = e
        if inc.symmetric and c.imag == 0:
            reps, pair = inc.count, [c]
        elif inc.symmetric:
            reps, pair = max(inc.count // 2, 1), [c, c.conjugate()]
        else:
            reps, pair = inc.count, [c, c.conjugate()]
        lam += pair * reps
        err += [e] * (len(pair) * reps)
        bnd += [b] * (len(pair) * reps)
    return np.array(lam, complex), np.array(err, float), np.array(bnd, float)


def _choose_gamma(incs, n_roots):
    """A real part between the K-th rightmost proven box and the next box (K: n_roots or the
    default: every root right of 0 and at least 6), clear of every box."""
    # boxes too wide to place anything (a root proven only in a large region) do not count
    incs = [i for i in incs if i.box[1] - i.box[0] <= 0.1 * (1.0 + abs(i.center))]
    K = n_roots if n_roots is not None else max(6, sum(_weight(i) for i in incs
                                                       if i.box[1] > -1e-9))
    order = sorted(incs, key=lambda i: -i.box[1])
    total = 0
    for k, inc in enumerate(order):
        total += _weight(inc)
        if total >= K:
            left = min(i.box[0] for i in order[:k + 1])
            rest = [i.box[1] for i in order[k + 1:] if i.box[1] < left]
            if not rest:
                return left - max(0.5, 0.5 * abs(left)), K
            right = max(rest)
            if any(i.box[0] < left and i.box[1] > right for i in order[k + 1:]):
                continue
            # close to the K-th root rather than mid-gap: the root bound, and with it the
            # contour, grows like e^{-gamma tau}, and far-left chains of roots are avoided
            return left - min(0.5 * (left - right), 0.1 * (1.0 + abs(left))), K
    left = min((i.box[0] for i in order), default=0.0)
    return left - max(0.5, 0.5 * abs(left)), K


def _certify(target, lam, steps, n_roots, re_min, max_evaluations):
    """Prove the listing: boxes around the approximations and the count right of gamma (one
    floating walk for both), gamma chosen clear of the boxes."""
    steps_of = _steps_lookup(lam, steps)
    if re_min is not None:
        gamma = float(re_min)
    else:
        gamma, _ = _choose_gamma(_provisional(lam, steps), n_roots)
        if n_roots is None and gamma > 0:
            gamma = min(gamma, -1e-3)     # the default listing reaches the axis
    msgs = []
    try:
        incs, cnt = isolate_and_count(target, lam, steps, gamma, max_evaluations=max_evaluations)
    except ValueError as exc:         # gamma so far left that the root bound overflows
        incs = isolate_roots(target, lam, steps, max_evaluations=max_evaluations)
        cnt = None
        msgs.append(f"no count right of {gamma:.6g}: {exc}")
    right = [i for i in incs if i.box[0] > gamma]
    across = [i for i in incs if i.box[0] <= gamma <= i.box[1]]
    short = n_roots is not None and sum(_weight(i) for i in right) < n_roots
    if re_min is None and incs and (across or cnt is None or not cnt.certified or short
                                    or int(cnt) != sum(_weight(i) for i in right)):
        # the proofs found roots the approximations missed (near-double partners) or a box
        # across gamma: place gamma again among the proven boxes and count there
        g2, _ = _choose_gamma(incs, n_roots)
        if n_roots is None and g2 > 0:
            g2 = min(g2, -1e-3)
        if g2 != gamma:
            gamma = g2
            try:
                cnt = count_roots(target, gamma, max_evaluations=max_evaluations)
            except ValueError as exc:
                cnt = None
                msgs.append(f"no count right of {gamma:.6g}: {exc}")
            right = [i for i in incs if i.box[0] > gamma]
            across = [i for i in incs if i.box[0] <= gamma <= i.box[1]]
    listed = sum(_weight(i) for i in right)
    certified = (cnt is not None and cnt.certified and cnt.on_boundary == 0 and not across
                 and all(i.certified for i in right) and int(cnt) == listed)
    missing = 0
    if cnt is not None and cnt.certified:
        missing = int(cnt) + cnt.on_boundary - listed
        if missing > 0:
            msgs.append(f"the certified count right of {gamma:.6g} is {int(cnt)} but only "
                        f"{listed} roots were found there")
        elif missing < 0:
            msgs.append(f"boxes hold {listed} roots right of {gamma:.6g} but the count is "
                        f"{int(cnt)}")
    elif cnt is not None:
        msgs.append(f"count right of {gamma:.6g} not certified: {cnt.message}")
    if across:
        msgs.append(f"{len(across)} box(es) straddle Re s = {gamma:.6g}")
    unc = [i for i in right if not i.certified]
    if unc:
        msgs.append(f"{len(unc)} root box(es) could not be certified")
    keep = right + across
    keep.sort(key=lambda i: (-i.center.real, -i.center.imag))
    cents = _cluster_centroids(target, keep, gamma) if certified else None
    lam_l, err_l, bnd_l = _expand(keep, steps_of, cents)
    order = np.lexsort((-lam_l.imag, -lam_l.real))
    lam_l, err_l, bnd_l = lam_l[order], err_l[order], bnd_l[order]
    if n_roots is not None:
        lam_l, err_l, bnd_l = lam_l[:n_roots], err_l[:n_roots], bnd_l[:n_roots]
    return _Listing(lam_l, err_l, bnd_l, np.ones(lam_l.size, bool), gamma, bool(certified), cnt,
                    incs, missing, "; ".join(msgs))


_CENTROID_POINTS = 32


def _cluster_centroids(target, incs, gamma):
    """{id(inclusion): (centroid, bound)} for the proven clusters of a complete listing.

    The members of a cluster are ill-conditioned (a double root moves like sqrt(eps)) but their
    mean is not: (1/m) (1/2 pi i) oint s f'/f ds over a circle of radius rho around the cluster,
    the trapezoidal rule on 32 points (error ~ (rho/d)^32 for the nearest other root at d >= rho
    / 0.3; the listing is complete right of gamma, so the circle, kept right of gamma and clear of
    every other inclusion, holds the cluster's roots only).  The listed value's bound is the
    cluster radius plus its distance from the proven centre (the centroid lies in the disk: a
    value that does not is discarded, as is one whose winding is not the count)."""
    clusters = [i for i in incs if i.certified and i.count >= 2]
    if not clusters:
        return None
    dde = as_dde(target)
    out = {}
    for inc in clusters:
        c0 = inc.center
        room = c0.real - gamma
        for o in incs:
            if o is not inc:
                room = min(room, abs(o.center - c0) - o.radius,
                           abs(o.center.conjugate() - c0) - o.radius)
        if not inc.symmetric:
            room = min(room, abs(c0.imag))          # the conjugate cluster stays outside
        rho = 0.3 * room
        if not (rho > 4.0 * inc.radius):
            continue
        th = 2 * np.pi * (np.arange(_CENTROID_POINTS) + 0.5) / _CENTROID_POINTS
        u = rho * np.exp(1j * th)
        q, _ = _log_derivative(dde, c0 + u)          # NaN or inf where not usable
        m = inc.count
        wind = np.mean(u * q)
        if not (np.all(np.isfinite(q)) and abs(wind - m) <= 1e-6 * m):
            continue
        c = c0 + np.mean(u * u * q) / m
        if inc.symmetric:
            c = complex(c.real, 0.0)
        d = abs(c - c0)
        if d <= inc.radius:
            out[id(inc)] = (complex(c), float(inc.radius + d))
    return out


class _Box:
    """A provisional box around an approximation (to place gamma before the proofs)."""

    def __init__(self, z, r):
        self.center, self.count = z, 1
        self.symmetric = z.imag - r <= 0
        h = max(abs(z.imag) + r, r)
        self.box = (z.real - r, z.real + r, -h if self.symmetric else z.imag - r,
                    h if self.symmetric else z.imag + r)


def _provisional(lam, steps):
    r = np.maximum(64.0 * steps, 1e-6 * (1.0 + np.abs(lam)))
    return [_Box(complex(z), float(q)) for z, q in zip(lam, r)]


def _steps_lookup(lam, steps):
    def steps_of(c):
        if lam.size == 0:
            return 2 * _EPS * abs(c)
        i = int(np.argmin(np.abs(lam - complex(c.real, abs(c.imag)))))
        return float(max(steps[i], 2 * _EPS * abs(c)))
    return steps_of


def _uncertified(dde, lam, steps, conv, n_roots, re_min):
    """The listing without proofs (``certify=False``): Newton limits right of a gap."""
    full = np.concatenate([lam, lam[lam.imag != 0].conj()])
    e = np.concatenate([steps, steps[lam.imag != 0]])
    cv = np.concatenate([conv, conv[lam.imag != 0]])
    order = np.lexsort((-full.imag, -full.real))
    full, e, cv = full[order], e[order], cv[order]
    if re_min is not None:
        keep = full.real > re_min
        gamma = float(re_min)
    else:
        K = n_roots if n_roots is not None else max(6, int(np.count_nonzero(full.real > -1e-9)))
        gamma = _gamma_between(full.real, min(K, full.size)) if full.size else math.nan
        keep = full.real > gamma
    full, e, cv = full[keep], e[keep], cv[keep]
    if n_roots is not None:
        full, e, cv = full[:n_roots], e[:n_roots], cv[:n_roots]
    return _Listing(full, e, np.full(full.size, math.nan), cv, gamma, False,
                    message="not certified (certify=False)")


def _gamma_between(reals: np.ndarray, K: int) -> float:
    """A real part strictly between the K-th rightmost root and the next distinct real part."""
    r = np.sort(reals)[::-1]
    if K >= len(r):
        last = r[-1]
        return last - max(0.5, 0.5 * abs(last))
    a = r[K - 1]
    below = r[K:][r[K:] < a - 1e-9 * max(1.0, abs(a))]
    if below.size == 0:
        return a - max(0.5, 0.5 * abs(a))
    return 0.5 * (a + below[0])


# ---------------------------------------------------------------------------------------------
def _check_args(n_roots, re_min, tol, N, certify, max_N):
    """The checked arguments of :func:`spectrum` (names and ranges in the messages)."""
    if n_roots is not None:
        n_roots = _checks.integer(n_roots, "n_roots", lo=1, hi=_MAX_ROOTS)
    if re_min is not None:
        re_min = _checks.real(re_min, "re_min")
    if n_roots is not None and re_min is not None:
        raise ValueError("give n_roots or re_min, not both")
    tol = _checks.real(tol, "tol", lo=1e-16, hi=1e-2, hi_open=True)
    if N is not None:
        N = collocation._check_N(N)
    certify = _checks.flag(certify, "certify")
    max_N = collocation._check_N(max_N, "max_N")
    return n_roots, re_min, tol, N, certify, max_N


def spectrum(system, n_roots=None, re_min=None, tol: float = 1e-12, N=None, *, certify: bool = True,
             max_N: int = 400, max_evaluations: int = 20_000) -> Spectrum:
    """Rightmost characteristic roots of a linear retarded delay system, proven.

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        Coerced by :func:`delaystab.systems.as_dde` (a model at its default parameters).
    n_roots : int, optional
        Return the ``n_roots`` rightmost roots (each root of a conjugate pair counted).
    re_min : float, optional
        Return all roots with Re s > re_min.
    tol : float
        Relative accuracy asked of every returned root (Newton is run to the rounding level; a
        root whose estimated error exceeds ``tol`` relative is reported in ``message``).
    N : int, optional
        Fixed collocation degree (default: chosen automatically and grown until certified).
    certify : bool
        Prove the roots and the completeness of the listing (default True).  Stability then
        comes from a certified count at Re s = 0 in any case.
    max_N : int
        Largest degree the automatic choice may reach (also limited by n (N + 1) <=
        ``_checks.MAX_COLLOCATION_SIZE``).
    max_evaluations : int
        Budget of ball evaluations of each certified count (see
        :func:`delaystab.certify.count_roots`; floating evaluations get 50 times it).  Beyond
        it the result is returned uncertified with the reason in ``message``.

    Returns
    -------
    Spectrum

    Raises
    ------
    TypeError
        An argument of the wrong type (``certify`` must be a bool, ``n_roots``/``N``/``max_N``
        integers, ``re_min``/``tol`` real numbers).
    ValueError
        An argument out of range (named in the message), both ``n_roots`` and ``re_min``, or
        a system too large for the collocation size limit.

    Examples
    --------
    >>> import delaystab as ds
    >>> sp = ds.spectrum(ds.LinearDDE([[0.0]], [(1.0, [[-2.0]])]))   # k tau = 2 > pi/2
    >>> sp.n_unstable, sp.certified, sp.stability_certified
    (2, True, True)

    Notes
    -----
    With neither ``n_roots`` nor ``re_min`` the result holds the rightmost six roots and every
    root with Re s >= 0 (all unstable roots are listed when the listing is certified).
    """
    t0 = time.perf_counter()
    n_roots, re_min, tol, N, certify, max_N = _check_args(n_roots, re_min, tol, N, certify, max_N)
    max_evaluations = _checks.integer(max_evaluations, "max_evaluations", lo=1)
    dde0 = as_dde(system)
    dde, _ = balance(dde0)
    # the proofs are about the function given: a quasi-polynomial's own exact coefficients
    # (its companion realisation rounds p / lead, which moves the roots of a cluster)
    target = system if isinstance(system, QuasiPolynomial) else dde
    hist = []
    with blas_single():
        if not dde.delays:
            ev = np.linalg.eigvals(dde.A0)
            Ns = [0]
        else:
            top = min(max_N, collocation.max_degree(dde.n))
            if top < collocation.N_MIN:
                collocation.check_size(dde.n, collocation.N_MIN)
            if N is not None:
                collocation.check_size(dde.n, N)
                Ns = [N]
            else:
                Ns = _degree_sequence(_initial_N(dde, n_roots or 6), top)
            seeds = _ode_seeds(dde)
        for k, Nk in enumerate(Ns):
            if Nk:
                ev = collocation.eigenvalues(dde, Nk, reduced=dde.n >= _REDUCED_MIN_STATES)
                lam, steps, conv = _approximations(dde, ev[np.isfinite(ev)], Nk, n_roots, re_min,
                                                   seeds)
                if re_min is None and k + 1 < len(Ns) and k < _MAX_SKIPS and _short(lam, n_roots):
                    hist.append({"N": int(Nk), "found": _weight_of(lam), "certified": False,
                                 "missing": 0, "skipped": "too few approximations to place gamma"})
                    continue
            else:
                lam, steps, conv = _approximations(dde, ev, 0, n_roots, re_min, None)
            if certify:
                lst = _certify(target, lam, steps, n_roots, re_min, max_evaluations)
            else:
                lst = _uncertified(dde, lam, steps, conv, n_roots, re_min)
            hist.append({"N": int(Nk), "found": int(lst.lam.size), "certified": lst.certified,
                         "missing": int(lst.missing)})
            if not certify or lst.certified or lst.missing <= 0:
                break
        if N is None and certify and not lst.certified and lst.missing > 0 and Ns[-1] == max_N:
            lst.message += (f" (collocation up to N = {Nk}, the limit max_N / "
                            f"_checks.MAX_COLLOCATION_SIZE)")
        return _finish(dde0, dde, target, lst, int(Nk), hist, t0, certify, max_evaluations, tol)


def _finish(dde0, dde, target, lst, N, hist, t0, certify, max_evaluations, tol):
    lam, err = lst.lam, lst.err
    res = _residuals(dde, lam)
    msgs = [lst.message] if lst.message else []
    clusters = [i for i in lst.inclusions if i.is_cluster and i.box[1] > lst.gamma]
    if clusters:
        msgs.append(f"{len(clusters)} cluster(s) of roots not separated: "
                    + ", ".join(f"{c.count} in |s - ({c.center:.6g})| <= {c.radius:.2g}"
                                for c in clusters[:4]))
    count0 = None
    n_unst, n_und, onb = None, 0, np.zeros(0, complex)
    if certify and lst.certified and lst.gamma < 0:
        # every root right of gamma < 0 is in a proven box: decide each box's side of the axis
        right = [i for i in lst.inclusions if i.box[0] > lst.gamma]
        n_unst = sum(_weight(i) for i in right if i.box[0] > 0)
        straddle = [i for i in right if i.box[0] <= 0 <= i.box[1]]
        n_und = sum(_weight(i) for i in straddle)
        onb = _expand(straddle, lambda c: 0.0)[0]
        stab_cert = True
    else:
        stab_cert = False
        try:
            count0 = count_roots(target, 0.0, max_evaluations=max_evaluations)
        except ValueError as exc:
            msgs.append(f"no count at Re s = 0: {exc}")
        if count0 is not None and count0.certified:
            n_unst, n_und = int(count0), int(count0.on_boundary)
            onb = count0.boundary_points
            stab_cert = True
            if certify is False:
                msgs = [m for m in msgs if m != "not certified (certify=False)"]
                msgs.append("roots not certified (certify=False); stability from the "
                            "certified count at Re s = 0")
        else:
            if count0 is not None:
                msgs.append(f"stability not certified: {count0.message}")
            band = np.maximum(64 * _EPS * np.maximum(np.abs(lam), 1.0), 4 * err)
            near = np.abs(lam.real) <= band
            n_unst = int(np.count_nonzero((lam.real > 0) & ~near))
            onb = lam[near]
    bad = err > tol * np.maximum(1.0, np.abs(lam)) * 1e3
    if np.any(bad):
        msgs.append(f"{int(np.sum(bad))} root(s) ill-conditioned (error estimate > "
                    f"{tol * 1e3:.0e} relative)")
    uniq, mult = _multiplicities(lam)
    return Spectrum(roots=lam, residuals=res, error_estimates=err, N=int(N),
                    certified=bool(lst.certified), gamma=float(lst.gamma), n_unstable=int(n_unst),
                    on_boundary=onb, count=lst.count, multiplicities=mult, converged=lst.conv,
                    history=hist, elapsed=time.perf_counter() - t0, system=dde0,
                    message="; ".join(m for m in msgs if m), error_bounds=lst.bound,
                    clusters=clusters, n_undecided=int(n_und), stability_certified=stab_cert,
                    count_at_zero=count0)


def _multiplicities(lam):
    uniq, mult = [], []
    for z in lam:
        if uniq and uniq[-1] == z:
            mult[-1] += 1
        else:
            uniq.append(z)
            mult.append(1)
    return np.array(uniq, complex), np.array(mult, int)


def rightmost(system, k: int = 1, **kw) -> np.ndarray:
    """The k rightmost roots (convenience wrapper of :func:`spectrum`).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        As for :func:`spectrum`.
    k : int
        Number of roots (each of a conjugate pair counted).
    **kw
        Further keywords of :func:`spectrum`.

    Returns
    -------
    complex ndarray
        Rightmost first.

    Examples
    --------
    >>> import delaystab as ds
    >>> z = ds.rightmost(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])]), 2)
    >>> bool(abs(z[0] - (-0.318131505 + 1.337235701j)) < 1e-9)
    True
    """
    k = _checks.integer(k, "k", lo=1, hi=_MAX_ROOTS)
    return spectrum(system, n_roots=k, **kw).roots[:k]


def stable(system, **kw) -> bool:
    """True when every characteristic root has negative real part (certified count at 0).

    Parameters
    ----------
    system : LinearDDE, QuasiPolynomial or model
        As for :func:`spectrum`.
    **kw
        Further keywords of :func:`spectrum`.

    Returns
    -------
    bool
        False as well for a marginal system (a root on, or undecidably close to, the imaginary
        axis) and when stability could not be certified.

    Examples
    --------
    >>> import delaystab as ds
    >>> ds.stable(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])])), ds.stable(ds.LinearDDE([[0.0]], [(1.0, [[-2.0]])]))
    (True, False)
    """
    return bool(spectrum(system, **kw).stable)
