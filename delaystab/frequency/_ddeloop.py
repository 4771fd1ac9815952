r"""``DDELoop``: the open loop of a plant with internal delays, L(s) = (c^T Delta(s)^-1 b + d) e^{-s tau}.

It implements the private loop interface of ``_loops`` with bounds from a Neumann series on
Delta(s)^-1 (evaluated in floating point, hence ``certified = False``), so that margins, Nyquist,
Bode and Padé run the same code for it as for a ``DelayedLoop``.
"""
from __future__ import annotations

import math

import numpy as np

from .. import _checks
from .._linalg import balance_scaling
from ..systems import LinearDDE, as_dde
from .._json import jsonable
from ._loops import Loop, close_loop, loop_delays, pade_coefficients, pade_order, pade_tf

__all__ = ["DDELoop"]


class DDELoop(Loop):
    r"""Open loop L(s) = (c^T Delta(s)^{-1} b + d) exp(-s tau), Delta(s) = sI - A0 - sum_j Aj e^{-s tau_j}.

    The plant x' = A0 x + sum_j Aj x(t - tau_j) + b u, y = c^T x + d u, with the loop closed by
    u(t) = -y(t - tau) (negative unity feedback).  This is the open loop of a servo whose delay sits
    *inside* the plant (e.g. a delayed valve-spool state), broken at the controller.

    Parameters
    ----------
    A0 : (n, n) array_like
        Undelayed state matrix.
    delays : sequence of (tau_j, Aj)
        Internal delays tau_j >= 0 (s; a zero delay is folded into A0) with (n, n) matrices.
    b, c : length-n vectors
        Input and output vectors.
    d : float, default 0
        Direct feedthrough.
    tau : float or sequence of float, default 0
        Input/output (loop) delay in series, >= 0 (s).
    name : str, optional
        A label carried into results.

    Attributes
    ----------
    plant : LinearDDE
        The open-loop (u = 0) delay equation (A0, delays); its roots are the poles of L.
    n_unstable_poles : int
        P: the *certified* count (``delaystab.certify.count_roots``) of plant roots with Re s > 0;
        plant roots on the imaginary axis (``imaginary_axis_poles``) are not counted (the Nyquist
        contour is indented around them).

    Raises
    ------
    TypeError
        A matrix, vector or delay of the wrong kind.
    ValueError
        Shapes that do not match, NaN/inf entries, a negative delay, or an identically zero loop.

    Notes
    -----
    Same public surface as ``DelayedLoop`` where meaningful; ``margins``, ``nyquist``, ``bode`` and
    ``pade_margins`` run the same algorithms on it.  Its bounds (on |L'| over disks, hence on the
    rates of phase and log-magnitude) are proved from ||Delta(s)^-1|| <= mu / (1 - mu rho K1) with
    mu from a floating-point SVD, not interval arithmetic, so results are marked
    ``certified=False``.  Internally the matrices are diagonally balanced (L is invariant under a
    state similarity), which keeps the norm bounds meaningful for badly scaled (hydraulic) states.
    A loop is immutable (grids and results are cached on it).

    Examples
    --------
    >>> import delaystab as ds
    >>> # x2' = -x2 + u, x1' = x2(t - 0.3), y = 0.8 x1: L = 0.8 e^{-0.3 s} / (s (s + 1))
    >>> L = ds.DDELoop([[0, 0], [0, -1.0]], [(0.3, [[0, 1.0], [0, 0]])], b=[0, 1.0], c=[0.8, 0])
    >>> round(abs(L.frequency_response(1.0)), 6)
    0.565685
    """

    certified = False

    def __init__(self, A0, delays=(), b=None, c=None, d=0.0, tau=0.0, *, name: str | None = None):
        A0 = _checks.real_matrix(A0, "A0")
        n = A0.shape[0]
        if isinstance(delays, dict):
            delays = list(delays.items())
        if isinstance(delays, LinearDDE):
            raise TypeError("pass a LinearDDE plant with DDELoop.from_dde(plant, b, c, ...)")
        try:
            items = list(delays)
        except TypeError as exc:
            raise TypeError("delays must be a sequence of (tau_j, Aj) pairs") from exc
        pairs = []
        for j, item in enumerate(items):
            if isinstance(item, (str, bytes)) or not hasattr(item, "__len__") or len(item) != 2:
                raise TypeError(f"delays[{j}] must be a (tau, A) pair, got {item!r}")
            tj = _checks.nonnegative(item[0], f"delays[{j}] tau")
            Aj = _checks.real_matrix(item[1], f"delays[{j}] matrix", n)
            if tj == 0.0:
                A0 = A0 + Aj
            elif np.any(Aj != 0):
                pairs.append((tj, Aj))
        self.b = _checks.real_vector(b, "b", n)
        self.c = _checks.real_vector(c, "c", n)
        self.d = _checks.real(d, "d")
        if (not np.any(self.c) or not np.any(self.b)) and self.d == 0.0:
            raise ValueError("the loop is identically zero (b or c is zero and d = 0): no margins")
        self.taus = loop_delays(tau)
        self.tau = float(sum(self.taus))
        self.name = name
        self.plant = LinearDDE(A0, pairs, name=name)
        self.A0 = self.plant.A0
        self.delays = self.plant.delays
        self.n = n
        # diagonal balancing (x = T z): L is invariant
        sc = balance_scaling([self.A0] + [A for _, A in self.delays])
        self._T = sc
        tr = lambda A: (A / sc[:, None]) * sc[None, :]  # noqa: E731  T^-1 A T
        self._A0b = tr(self.A0)
        self._Ab = [tr(A) for _, A in self.delays]
        self._tb = np.array([t for t, _ in self.delays], dtype=float)
        self._bb = self.b / sc
        self._cb = self.c * sc
        self._nA = [float(np.linalg.norm(A, 2)) for A in self._Ab]
        self._R = float(np.linalg.norm(self._A0b, 2) + sum(self._nA))
        self._count = None
        self._hints = None
        self._words = None
        for arr in (self.b, self.c):
            arr.setflags(write=False)
        self._frozen = True

    @property
    def _n_states(self) -> int:
        return self.n

    @property
    def internal_delays(self) -> tuple:
        """The plant's delays tau_j (s)."""
        return tuple(float(t) for t in self._tb)

    @classmethod
    def from_dde(cls, plant: LinearDDE, b, c, d=0.0, tau=0.0, *, name=None) -> "DDELoop":
        """The loop of a delay-equation plant with input vector b and output vector c.

        Parameters
        ----------
        plant : LinearDDE, QuasiPolynomial or model
            The open-loop delay equation (coerced by ``delaystab.systems.as_dde``).
        b, c : length-n vectors
            Input and output vectors.
        d : float
            Direct feedthrough.
        tau : float or sequence of float
            Loop delay in series (s).
        name : str, optional
            Defaults to the plant's name.

        Returns
        -------
        DDELoop
        """
        plant = as_dde(plant, "plant")
        return cls(plant.A0, plant.delays, b, c, d, tau, name=name if name is not None else plant.name)

    @classmethod
    def from_delayed_loop(cls, loop) -> "DDELoop":
        """A ``DelayedLoop`` G(s) e^{-s tau} as a DDELoop (G realised in state space, no internal delay).

        Parameters
        ----------
        loop : DelayedLoop

        Returns
        -------
        DDELoop
        """
        A, B, C, D = loop._ss
        if A.shape[0] == 0:
            raise ValueError("G is a static gain: a DDELoop needs at least one state")
        return cls(A, (), B[:, 0], C[0, :], D, loop.taus, name=loop.name)

    # -- structure -------------------------------------------------------------------------------
    @property
    def open_loop_count(self):
        """The ``RootCount`` of the plant roots with Re s > 0 (certified by ``count_roots``)."""
        if self._count is None:
            from ..certify import count_roots
            self._count = count_roots(self.plant, 0.0)
        return self._count

    @property
    def n_unstable_poles(self) -> int:
        """P: certified count of plant roots with Re s > 0."""
        return int(self.open_loop_count)

    @property
    def imaginary_axis_poles(self) -> np.ndarray:
        """Plant roots on the imaginary axis (as found by the certified count)."""
        rc = self.open_loop_count
        if not rc.on_boundary:
            return np.zeros(0, dtype=complex)
        return 1j * np.asarray(rc.boundary_points, dtype=complex).imag

    @property
    def high_frequency_gain(self) -> float:
        """D = L(i inf) without the delay = d."""
        return self.d

    def _scaled(self, k: float) -> "DDELoop":
        return DDELoop(self.A0, self.delays, self.b, k * self.c, k * self.d, self.taus, name=self.name)

    def _delayed(self, tau) -> "DDELoop":
        return DDELoop(self.A0, self.delays, self.b, self.c, self.d, tau, name=self.name)

    def __repr__(self) -> str:
        ds_ = ", ".join(f"{t:g}" for t, _ in self.delays)
        return (f"DDELoop(n={self.n}, internal delays=[{ds_}], tau={self.tau:g}, "
                f"P={self.n_unstable_poles})")

    def _plant(self, s):
        return self._solve(s)[2] + self.d

    # -- evaluation ------------------------------------------------------------------------------
    def _delta(self, s):
        M = np.empty(s.shape + (self.n, self.n), dtype=complex)
        M[...] = -self._A0b
        i = np.arange(self.n)
        M[..., i, i] += s[..., None]
        for t, A in zip(self._tb, self._Ab):
            M -= np.exp(-s * t)[..., None, None] * A
        return M

    def _delta_prime(self, s):
        M = np.broadcast_to(np.eye(self.n, dtype=complex), s.shape + (self.n, self.n)).copy()
        for t, A in zip(self._tb, self._Ab):
            M = M + (t * np.exp(-s * t))[..., None, None] * A
        return M

    def _solve(self, s):
        """(h, g, c^T Delta^-1 b) with h = Delta^-1 b, g = Delta^-T c (balanced coordinates)."""
        s = np.asarray(s, dtype=complex)
        D = self._delta(s)
        shp = s.shape
        with np.errstate(all="ignore"):
            try:
                h = np.linalg.solve(D, np.broadcast_to(self._bb, shp + (self.n,))[..., None])[..., 0]
                g = np.linalg.solve(np.swapaxes(D, -1, -2),
                                    np.broadcast_to(self._cb, shp + (self.n,))[..., None])[..., 0]
            except np.linalg.LinAlgError:  # a singular Delta (a plant root) somewhere in the batch
                h = np.empty(shp + (self.n,), complex)
                g = np.empty(shp + (self.n,), complex)
                for idx in np.ndindex(shp):
                    try:
                        h[idx] = np.linalg.solve(D[idx], self._bb)
                        g[idx] = np.linalg.solve(D[idx].T, self._cb)
                    except np.linalg.LinAlgError:
                        h[idx] = np.inf
                        g[idx] = np.inf
        return h, g, np.sum(h * self._cb, axis=-1)

    def _eval(self, s):
        s = np.asarray(s, dtype=complex)
        with np.errstate(all="ignore"):
            try:
                h = np.linalg.solve(self._delta(s), np.broadcast_to(self._bb, s.shape + (self.n,))[..., None])
                r = h[..., 0] @ self._cb
            except np.linalg.LinAlgError:  # a plant root in the batch: the slow path marks it
                r = self._solve(s)[2]
            return (r + self.d) * np.exp(-self.tau * s)

    def _value_and_derivative(self, s):
        s = np.asarray(s, dtype=complex)
        h, g, r = self._solve(s)
        Dp = self._delta_prime(s)
        with np.errstate(all="ignore"):
            e = np.exp(-self.tau * s)
            L = (r + self.d) * e
            dL = -np.einsum("...i,...ij,...j->...", g, Dp, h) * e - self.tau * L
        return L, dL

    # -- bounds ----------------------------------------------------------------------------------
    def _word_sums(self, p):
        """S_k = sum over words W of length k < p in {A0, Aj} of |c^T W b|, and sum ||W^T c|| at k = p."""
        mats = [self._A0b] + self._Ab
        vecs = [self._bb.astype(float)]
        S = []
        for _ in range(p):
            S.append(float(sum(abs(self._cb @ v) for v in vecs)))
            vecs = [A @ v for v in vecs for A in mats]
        cvecs = [self._cb.astype(float)]
        for _ in range(p):
            cvecs = [A.T @ v for v in cvecs for A in mats]
        return S, float(sum(np.linalg.norm(v) for v in cvecs))

    def tail_bound(self, r):
        """An upper bound of |L(s) - d e^{-s tau}| for every s with Re s >= 0 and |s| >= r > ||M||.

        From Delta(s)^-1 = sum_{k<p} M^k / s^{k+1} + M^p (sI - M)^-1 / s^p, M = A0 + sum Aj e^{-s tau_j}
        with |e^{-s tau_j}| <= 1: the bound is sum_k S_k / r^{k+1} + Sp |b| / (r^p (r - R)), R the
        sum of the (balanced) 2-norms.  Evaluated in floating point.

        Parameters
        ----------
        r : float or array_like
            Radius |s|.

        Returns
        -------
        float or ndarray
            inf where r <= R.
        """
        if self._words is None:
            p = 1
            while (len(self._Ab) + 1) ** (p + 1) <= 512 and p < 4:
                p += 1
            self._words = (p,) + self._word_sums(p)
        p, S, Sp = self._words
        r = np.asarray(r, dtype=float)
        R = self._R
        with np.errstate(all="ignore"):
            val = sum(Sk / r ** (k + 1) for k, Sk in enumerate(S)) \
                + Sp * np.linalg.norm(self._bb) / (r ** p * (r - R))
        return np.where(r > R, val, np.inf)

    def _tail_frequency(self, level: float) -> float:
        if not (level > 0):
            return math.inf
        W = max(1.05 * self._R, 1e-300)
        for _ in range(4000):
            if float(self.tail_bound(W)) < level:
                break
            W *= 1.25
        else:  # pragma: no cover
            return math.inf
        lo = W / 1.25
        if lo > self._R:  # tighten by bisection on the (decreasing) bound
            for _ in range(60):
                mid = 0.5 * (lo + W)
                if float(self.tail_bound(mid)) < level:
                    W = mid
                else:
                    lo = mid
        return float(W)

    def _delta_derivative(self, s, k):
        """d^k/ds^k Delta(s) for k >= 2: -sum (-tau_j)^k e^{-s tau_j} Aj."""
        M = np.zeros(s.shape + (self.n, self.n), dtype=complex)
        for t, A in zip(self._tb, self._Ab):
            M = M - ((-t) ** k * np.exp(-s * t))[..., None, None] * A
        return M

    def _centre(self, m):
        """Quantities at the disk centres: mu >= ||Delta^-1||, h, g, r and r', r'', r''' (exact).

        mu is the Frobenius norm of the inverse (an upper bound of the 2-norm within sqrt(n)),
        which costs one batched inversion instead of an SVD and several solves.  With
        X = Delta^-1, Dk = d^k Delta / ds^k, h = X b, g = X^T c, u1 = X D1 h, u2 = X D2 h:
        r' = -g.D1 h, r'' = 2 g.D1 u1 - g.D2 h,
        r''' = -6 g.D1 X D1 u1 + 3 g.D2 u1 + 3 g.D1 u2 - g.D3 h.
        """
        D = self._delta(m)
        try:
            Di = np.linalg.inv(D)
        except np.linalg.LinAlgError:  # a centre exactly on a plant root: no bound there
            Di = np.empty_like(D)
            for idx in np.ndindex(m.shape):
                try:
                    Di[idx] = np.linalg.inv(D[idx])
                except np.linalg.LinAlgError:
                    Di[idx] = np.inf

        def mv(M, v):
            return np.einsum("...ij,...j->...i", M, v)

        def dot(a, b):
            return np.einsum("...i,...i->...", a, b)

        h = np.einsum("...ij,j->...i", Di, self._bb)
        g = np.einsum("...ji,j->...i", Di, self._cb)
        D1, D2, D3 = self._delta_prime(m), self._delta_derivative(m, 2), self._delta_derivative(m, 3)
        D1h, D2h = mv(D1, h), mv(D2, h)
        u1, u2 = mv(Di, D1h), mv(Di, D2h)
        gD1 = np.einsum("...i,...ij->...j", g, D1)
        return {"mu": np.sqrt(np.sum(np.abs(Di) ** 2, axis=(-2, -1))) * (1 + 1e-12) + 1e-300,
                "r": dot(h, self._cb), "ng": np.linalg.norm(g, axis=-1),
                "nh": np.linalg.norm(h, axis=-1), "gD": np.linalg.norm(gD1, axis=-1),
                "rp": -dot(g, D1h), "rpp": 2 * dot(gD1, u1) - dot(g, mv(D2, h)),
                "rppp": -6 * dot(gD1, mv(Di, mv(D1, u1))) + 3 * dot(g, mv(D2, u1))
                + 3 * dot(gD1, u2) - dot(g, mv(D3, h))}

    def _neumann(self, c, m, rho, tau):
        """max |L'(s)| over |s - m| <= rho from the Neumann series (inf where it fails), for the
        loop delay ``tau`` (0: the plant part P = c^T Delta^-1 b + d alone).

        ||Delta(s) - Delta(m)|| <= rho K1, K1 = 1 + sum tau_j ||Aj|| e^{-(Re m - rho) tau_j}, so
        ||Delta(s)^-1|| <= beta = mu / (1 - mu rho K1) with mu = ||Delta(m)^-1|| (an SVD in floating
        point).  With h = Delta^-1 b and g = Delta^-T c at the centre, |h(s)| <= |h(m)| (1 + beta rho K1)
        (likewise g), so |d/ds c^T Delta^-1 b| = |g^T Delta' h| <= B0 = K1 |g(m)| |h(m)| (1 + beta rho K1)^2
        (or |r'(m)| + rho C, the first-order form), and
        |L'| <= e^{-(Re m - rho) tau} (B0 + tau (|r(m)| + rho B0 + |d|)), r = c^T Delta^-1 b.
        """
        x = np.minimum(m.real - rho, 0.0)
        K1 = 1.0 + sum(t * nA * np.exp(-x * t) for t, nA in zip(self._tb, self._nA))
        K2 = sum(t * t * nA * np.exp(-x * t) for t, nA in zip(self._tb, self._nA)) + 0.0
        den = 1.0 - c["mu"] * rho * K1
        beta = np.where(den > 0, c["mu"] / den, np.inf)
        grow = (1.0 + beta * rho * K1) * (1 + 1e-10)
        ng, nh = c["ng"], c["nh"]
        B0 = K1 * ng * nh * grow ** 2
        C = beta * K1 * ng * K1 * nh * grow + ng * K2 * nh * grow + c["gD"] * beta * K1 * nh
        B0 = np.minimum(B0, np.abs(c["rp"]) * (1 + 1e-10) + rho * C)
        B = np.exp(-x * tau) * (B0 + tau * (np.abs(c["r"]) + rho * B0 + abs(self.d)))
        return np.where(np.isfinite(B), B, np.inf)

    def _taylor(self, m, rho, tau):
        """(B1, B2, L, L1) over the disks |s - m| <= rho: bounds B1 >= |L'|, B2 >= |L''| there,
        and L(m), L'(m) at the centres (vectorised; inf where no bound holds), for the loop delay
        ``tau`` (the loop's own, or 0 for the plant part).

        Taylor forms about the centre with the exact L', L'', L''' there and the remainder from
        Cauchy's estimate max|L''''| <= 3! B_R / (R - rho)^3 on a larger disk of radius R = k rho
        (k = 4 ... 1024), B_R its Neumann bound (``_neumann``):
        |L'(s)| <= |L'| + rho |L''| + rho^2 |L'''| / 2 + B_R / (k - 1)^3,
        |L''(s)| <= |L''| + rho |L'''| + 3 B_R / ((k - 1)^3 rho).
        The loose norm bound B_R (100-1000x for hydraulic plants) only enters the remainders.
        """
        m = np.asarray(m, dtype=complex)
        rho = np.asarray(rho, dtype=float)
        with np.errstate(all="ignore"):
            c = self._centre(m)
            B1 = self._neumann(c, m, rho, tau)
            B2 = np.full(m.shape, np.inf)
            e = np.exp(-tau * m)
            P, P1, P2, P3 = c["r"] + self.d, c["rp"], c["rpp"], c["rppp"]
            L1 = (P1 - tau * P) * e
            a1 = np.abs(L1)
            a2 = np.abs((P2 - 2 * tau * P1 + tau ** 2 * P) * e)
            a3 = np.abs((P3 - 3 * tau * P2 + 3 * tau ** 2 * P1 - tau ** 3 * P) * e)
            for k in (4.0, 16.0, 64.0, 256.0, 1024.0):
                BR = self._neumann(c, m, k * rho, tau)
                ok = np.isfinite(BR)
                q = BR / (k - 1) ** 3
                B1 = np.minimum(B1, np.where(ok, a1 + rho * a2 + 0.5 * rho ** 2 * a3 + q, np.inf))
                B2 = np.minimum(B2, np.where(ok, a2 + rho * a3 + 3 * q / rho, np.inf))
            B1 = np.where(np.isfinite(B1), B1 * (1 + 1e-10), np.inf)
            B2 = np.where(np.isfinite(B2), B2 * (1 + 1e-10), np.inf)
        return B1, B2, P * e, L1

    def _disk_bound(self, m, rho):
        """max |L'(s)| over |s - m| <= rho (vectorised), inf where no bound holds (``_taylor``)."""
        return self._taylor(m, rho, self.tau)[0]

    def _rate_bounds(self, a, b):
        """Bounds of |d log|L(iw)|/dw| and |d arg L(iw)/dw| on [a, b].

        The loop delay adds exactly -tau to the phase rate and nothing to the gain rate, so the
        bounds are those of the plant part P = c^T Delta^-1 b + d: with f(w) = log P(iw): f' = i P'/P and |f''| <= |L''|/|L| + (|L'|/|L|)^2, so each part is at
        most |Re f'(mid)| (resp. |Im f'(mid)|) + (b - a)/2 max|f''|, with |L| >= |L(mid)| - rho B1
        on the interval (``_taylor``), or B1 / |L|_min for either, whichever is smaller.  The
        first-order form keeps a zero slope visible (|L| = 1 touched at w = 0, say), which a bound
        of |L'/L| alone would not.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        m, rho = 0.5j * (a + b), 0.5 * (b - a)
        B1, B2, Lm, L1 = self._taylor(m, rho, 0.0)
        with np.errstate(all="ignore"):
            low = np.abs(Lm) - rho * B1
            f1 = 1j * L1 / Lm
            f2 = np.where(low > 0, B2 / low + (B1 / low) ** 2, np.inf)
            both = np.where(low > 0, B1 / low, np.inf)  # |L'/L| bounds either part too
            gain = np.minimum(both, np.where(low > 0, np.abs(f1.real) + rho * f2, np.inf))
            phase = np.minimum(both, np.where(low > 0, np.abs(f1.imag) + rho * f2, np.inf)) + self.tau
        return np.where(np.isfinite(gain), gain, np.inf), np.where(np.isfinite(phase), phase, np.inf)

    # -- scales ----------------------------------------------------------------------------------
    def _root_hints(self) -> np.ndarray:
        """Eigenvalues of A0 and of A0 + sum Aj: cheap hints of where the plant's roots lie."""
        if self._hints is None:
            S = self._A0b + sum(self._Ab, np.zeros((self.n, self.n)))
            self._hints = np.concatenate([np.linalg.eigvals(self._A0b), np.linalg.eigvals(S)])
        return self._hints

    def _scales(self) -> np.ndarray:
        h = np.abs(self._root_hints())
        s = list(h[h > 1e-12 * max(self._R, 1.0)])
        s += [1.0 / t for t in list(self._tb) + ([self.tau] if self.tau > 0 else [])]
        return np.array(s) if s else np.array([max(self._R, 1.0)])

    def _resonances(self):
        q = self._root_hints()
        q = q[(q.imag != 0)]
        return np.abs(q.imag), np.maximum(np.abs(q.real), 1e-9 * np.abs(q.imag))

    def _axis_poles(self) -> np.ndarray:
        return np.unique(np.round(np.abs(self.imaginary_axis_poles.imag), 12))

    def _singular_points(self) -> np.ndarray:
        return self._axis_poles()

    def _axis_order(self, y: float) -> int:
        return 1  # the count locates axis roots, not their multiplicity

    def _indent_scale(self, y: float) -> float:
        other = np.abs(self._root_hints() - 1j * y)
        other = other[other > 1e-9 * max(y, 1.0)]
        cand = list(other) + ([2 * y] if y > 0 else []) + [1.0 / t for t in self._tb] + \
            ([1.0 / self.tau] if self.tau > 0 else [])
        return min(cand) if cand else 1.0

    def _low_frequency_phase(self) -> float:
        """-k pi/2 (- pi for a negative static gain), k the integrator order read off |L| at w -> 0."""
        w = 1e-6 * float(np.min(self._scales()))
        L1, L2 = self.frequency_response(np.array([w, 0.5 * w]))
        k = int(round(math.log2(abs(L2) / abs(L1)))) if np.isfinite(L1 * L2) and L1 != 0 else 0
        c = L1 * (1j * w) ** k
        return -k * math.pi / 2 - (math.pi if c.real < 0 else 0.0)

    # -- closed loop -----------------------------------------------------------------------------
    def closed_loop_dde(self) -> LinearDDE:
        """x' = A0 x + sum Aj x(t - tau_j) - b c^T x(t - tau) (exact); tau = 0: A0 - b c^T/(1 + d).

        Returns
        -------
        LinearDDE

        Raises
        ------
        ValueError
            The loop is ill-posed (1 + d = 0) or d != 0 with tau > 0 (a neutral equation).
        """
        return close_loop(self.A0, self.delays, self.b, self.c, self.d, self.tau, name=self.name,
                          source="DDELoop")

    # -- Pade ------------------------------------------------------------------------------------
    def pade_response(self, order: int, omega):
        """L with every e^{-s tau} (internal and loop) replaced by control.pade(tau, order), at i omega.

        Parameters
        ----------
        order : int
            Padé order in [1, ``delaystab._checks.MAX_PADE_ORDER``].
        omega : float or array_like
            Frequencies (rad/s).

        Returns
        -------
        complex ndarray
        """
        order = pade_order(order)
        s = 1j * np.asarray(omega, dtype=float)
        P = {}
        for t in list(self._tb) + ([self.tau] if self.tau > 0 else []):
            num, den = pade_coefficients(t, order)
            P[t] = np.polyval(num, s) / np.polyval(den, s)
        M = s[..., None, None] * np.eye(self.n) - self._A0b
        for t, A in zip(self._tb, self._Ab):
            M = M - P[t][..., None, None] * A
        with np.errstate(all="ignore"):
            h = np.linalg.solve(M, np.broadcast_to(self._bb, s.shape + (self.n,))[..., None])[..., 0]
            r = np.sum(h * self._cb, axis=-1) + self.d
        return r * (P[self.tau] if self.tau > 0 else 1.0)

    def pade(self, order: int):
        """The rational loop (every delay through a Padé state-space block) as a control.StateSpace.

        Each delayed channel x_i(t - tau_j) (a nonzero column i of Aj) passes through the
        ``control.pade(tau_j, order)`` block; the loop delay through one more on the output.
        Balanced coordinates (same transfer function).

        Parameters
        ----------
        order : int
            Padé order in [1, ``delaystab._checks.MAX_PADE_ORDER``].

        Returns
        -------
        control.StateSpace
        """
        import control
        order = pade_order(order)
        n = self.n

        def block(t):
            sys = control.tf2ss(pade_tf(t, order))
            return (np.asarray(sys.A, float), np.asarray(sys.B, float)[:, 0],
                    np.asarray(sys.C, float)[0], float(np.asarray(sys.D)[0, 0]))
        cache, blocks = {}, []
        for t, A in zip(self._tb, self._Ab):
            if t not in cache:
                cache[t] = block(t)
            for i in np.flatnonzero(np.any(A != 0, axis=0)):
                blocks.append((int(i), A[:, i], cache[t]))
        N = n + sum(len(bl[2][0]) for bl in blocks)
        Abig = np.zeros((N, N))
        Abig[:n, :n] = self._A0b
        pos = n
        for i, col, (Ap, bp, cp, dp) in blocks:
            q = len(Ap)
            Abig[pos:pos + q, pos:pos + q] = Ap
            Abig[pos:pos + q, i] += bp
            Abig[:n, pos:pos + q] += np.outer(col, cp)
            Abig[:n, i] += col * dp
            pos += q
        Bbig = np.zeros((N, 1))
        Bbig[:n, 0] = self._bb
        Cbig = np.zeros((1, N))
        Cbig[0, :n] = self._cb
        plant = control.ss(Abig, Bbig, Cbig, np.array([[self.d]]))
        if self.tau > 0:
            plant = control.series(plant, control.ss(pade_tf(self.tau, order)))
        return plant

    def _pade_system(self, order: int):
        return self.pade(order)

    def _pade_response(self, order: int, omega):
        return self.pade_response(order, omega)

    def to_dict(self) -> dict:
        """Plain data: matrices, vectors, delays, the open-loop count.

        Returns
        -------
        dict
        """
        return jsonable({"type": "DDELoop", "A0": self.A0, "delays": [[t, A] for t, A in self.delays],
                         "b": self.b, "c": self.c, "d": self.d, "tau": self.tau, "taus": list(self.taus),
                         "n_unstable_poles": self.n_unstable_poles,
                         "imaginary_axis_poles": self.imaginary_axis_poles, "name": self.name,
                         "certified_crossings": False})
