"""The past of a run: the given history on t <= 0 and the accepted steps as polynomials.

A delayed argument t - tau is read from here: from the initial history while t - tau <= 0, from
the polynomial of the accepted step containing it afterwards (``Segments``).  The histories know
their own jumps (``discontinuities``), which the breaking-point schedule propagates.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

__all__ = ["ConstantHistory", "CallableHistory", "TabulatedHistory", "PreviousRun", "make_history",
           "Segments"]

_HISTORY_KINDS = "a number, an array of the states, a callable h(t), (t, X) samples or a SimulationResult"


class ConstantHistory:
    """x(t) = x for t <= 0 (an operating point, or a constant perturbation of it)."""

    t_min = -np.inf
    discontinuities = ()

    def __init__(self, x):
        self.x = np.array(x, dtype=float)

    def __call__(self, t):
        return self.x.copy()

    def many(self, t):
        return np.repeat(self.x[:, None], np.size(t), axis=1)

    def derivative(self, t, nu):
        return np.zeros((self.x.size, np.size(t)))


class CallableHistory:
    """x(t) = f(t) for t >= t_min; ``f.discontinuities`` (times <= 0 of its jumps) is kept."""

    def __init__(self, f, n, t_min=-np.inf):
        self.f, self.n, self.t_min = f, n, t_min
        self.discontinuities = tuple(float(d) for d in getattr(f, "discontinuities", ()))

    def __call__(self, t):
        if t < self.t_min * (1 + 1e-12) - 1e-300:
            raise ValueError(f"history is needed at t = {t:.6g}, but it only covers t >= {self.t_min:.6g}"
                             " (a delay is larger than the history)")
        return np.asarray(self.f(t), dtype=float).reshape(self.n)

    def many(self, t):
        t = np.atleast_1d(t)
        return np.stack([self(ti) for ti in t], axis=1) if t.size else np.zeros((self.n, 0))

    def derivative(self, t, nu):
        """Central differences (first derivative only: a callable has no derivative of its own)."""
        if nu != 1:
            raise ValueError("derivatives of order > 1 of a callable history are not available")
        t = np.atleast_1d(t)
        h = 1e-5 * np.maximum(1.0, np.abs(t))
        return (self.many(t + h) - self.many(t - h)) / (2 * h)


class TabulatedHistory(CallableHistory):
    """History from samples (t_i <= 0, X_i): piecewise-cubic (PCHIP) interpolation."""

    def __init__(self, th, Xh, n):
        from scipy.interpolate import PchipInterpolator
        th = np.asarray(th, dtype=float)
        Xh = np.asarray(Xh, dtype=float)
        if th.ndim != 1 or th.size < 2 or np.any(np.diff(th) <= 0):
            raise ValueError("history: tabulated times must be a strictly increasing 1-D array of >= 2 points")
        if Xh.shape != (n, th.size):
            raise ValueError(f"history: tabulated values must have shape ({n}, {th.size}), got {Xh.shape}")
        if not (np.all(np.isfinite(th)) and np.all(np.isfinite(Xh))):
            raise ValueError("history: tabulated values contain NaN or inf")
        if abs(th[-1]) > 1e-12 * max(1.0, abs(th[0])):
            raise ValueError(f"history: tabulated times must end at t = 0, got {th[-1]:.6g}")
        self._p = PchipInterpolator(th, Xh, axis=1, extrapolate=False)
        super().__init__(lambda t: self._p(min(t, 0.0)), n, t_min=float(th[0]))


class PreviousRun(CallableHistory):
    """The dense solution of an earlier run, shifted so that its end is the new t = 0."""

    def __init__(self, result, n):
        if result.x.shape[0] != n:
            raise ValueError(f"history: the previous result has {result.x.shape[0]} states, the system {n}")
        shift = result.t_reached
        super().__init__(lambda t: result.sol(t + shift), n, t_min=result.sol.t_min - shift)


def _is_samples(h) -> bool:
    return (isinstance(h, tuple) and len(h) == 2 and not callable(h[0]) and np.ndim(h[0]) == 1
            and np.ndim(h[1]) == 2)


def make_history(history, n: int, default=None):
    """The history object for ``simulate``'s ``history`` argument (see there for the forms).

    ``default`` (used when ``history`` is None): the system's operating point, a callable or a
    state vector; zeros when that is None too.
    """
    from ._result import SimulationResult   # the result module imports this one
    if history is None:
        history = np.zeros(n) if default is None else default
    if isinstance(history, SimulationResult):
        return PreviousRun(history, n)
    if _is_samples(history):
        return TabulatedHistory(history[0], history[1], n)
    if callable(history):
        try:
            v = np.asarray(history(0.0), dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"history: history(0.0) must return {n} numbers: {exc}") from exc
        if v.size != n:
            raise ValueError(f"history(t) must return {n} values (one per state), got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("history(0.0) contains NaN or inf")
        return CallableHistory(history, n)
    if isinstance(history, (str, bytes, bool, np.bool_)):
        raise TypeError(f"history must be {_HISTORY_KINDS}, got {history!r}")
    try:
        arr = np.asarray(history, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"history must be {_HISTORY_KINDS}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.ndim == 2 and 1 in arr.shape else arr
    if arr.shape != (n,):
        raise ValueError(f"history must have shape ({n},) (one value per state), got shape {np.shape(history)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("history contains NaN or inf")
    return ConstantHistory(arr)


_POWERS = {d: np.arange(float(d)) for d in range(1, 20)}  # exponents 0..d-1 of a d-row segment


class Segments:
    """Accepted steps as polynomials y(t) = sum_k C[k] ((t - t_ref) * inv_h)^k on [t_lo, t_hi].

    Each segment is stored in the basis its solver produces it in (Radau/RK: powers of
    (t - t_old)/h; LSODA: the Nordsieck array about t_new; others: fitted on Chebyshev nodes, see
    ``_steppers``), so that storing a step costs nothing on the hot path.
    """

    def __init__(self, n, history):
        self.n = n
        self.history = history
        self.starts: list = []
        self.ends: list = []
        self.segs: list = []  # (t_ref, inv_h, C) with C shaped (d+1, n)

    def append(self, t_lo, t_hi, t_ref, inv_h, C):
        self.starts.append(t_lo)
        self.ends.append(t_hi)
        self.segs.append((t_ref, inv_h, C))

    def pop(self):
        self.starts.pop()
        self.ends.pop()
        self.segs.pop()

    def pin_end(self, i, value):
        """Move component i of the last segment linearly (0 at its start) so that it ends at
        ``value``: the past stays continuous where a stop puts the state back on its bound."""
        t_ref, inv_h, C = self.segs[-1]
        s_lo, s_hi = (self.starts[-1] - t_ref) * inv_h, (self.ends[-1] - t_ref) * inv_h
        if s_hi == s_lo:
            return
        d = (value - self.last(self.ends[-1])[i]) / (s_hi - s_lo)
        C[0, i] -= d * s_lo
        C[1, i] += d

    def hold(self, i, value):
        """Component i of the last segment is ``value`` all along it (a state held on a stop)."""
        C = self.segs[-1][2]
        C[0, i] = value
        C[1:, i] = 0.0

    def __len__(self):
        return len(self.starts)

    def __call__(self, q):
        """x(q) for a scalar q; beyond the last segment its polynomial is extrapolated (only trial
        evaluations of the initial step-size selection go there)."""
        if q < 0.0 or not self.starts:
            return self.history(q if q < 0.0 else 0.0)
        t_ref, inv_h, C = self.segs[bisect.bisect_right(self.starts, q) - 1]
        # one vectorised power + one small matmul: ~3x faster than a Horner loop over rows
        return ((q - t_ref) * inv_h) ** _POWERS[C.shape[0]] @ C

    def last(self, q):
        """The last segment's polynomial at q (Horner), e.g. to locate an event inside that step."""
        t_ref, inv_h, C = self.segs[-1]
        s = (q - t_ref) * inv_h
        y = C[-1]
        for c in C[-2::-1]:
            y = y * s + c
        return y


def falling_factorials(d: int, nu: int) -> np.ndarray:
    """j (j-1) ... (j-nu+1) for j = 0..d-1: the factors of the nu-th derivative of s^j."""
    return np.array([math.perm(j, nu) if j >= nu else 0 for j in range(d)], dtype=float)
