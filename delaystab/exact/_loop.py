"""Crossing curves of a delayed loop 1 + k G1(s) exp(-s tau) = 0 (see :mod:`delaystab.exact`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _checks
from ._lambert import _EPS, _real_scalar

__all__ = [
    "Crossing", "CrossingCurve", "loop_crossing_curves", "loop_crossing_delays",
    "loop_crossing_frequencies", "loop_crossing_gains", "loop_static_gain",
    "loop_unstable_count",
]


# ------------------------------------------------------------------------------------------------
# crossing curves of a delayed loop 1 + k G1(s) exp(-s tau) = 0
# ------------------------------------------------------------------------------------------------
def _as_rational(G1):
    """(num, den) in descending powers from (num, den), a python-control SISO system or scipy lti."""
    if isinstance(G1, tuple) and len(G1) == 2:
        num, den = G1
    elif hasattr(G1, "num") and hasattr(G1, "den") and not callable(getattr(G1, "num")):
        num, den = G1.num, G1.den
        while isinstance(num, (list, tuple)) or (isinstance(num, np.ndarray) and num.dtype == object):
            num = num[0]
        while isinstance(den, (list, tuple)) or (isinstance(den, np.ndarray) and den.dtype == object):
            den = den[0]
    else:
        try:
            import control
        except ImportError:  # pragma: no cover
            control = None
        if control is not None and isinstance(G1, control.LTI):
            n_, d_ = control.tfdata(G1)
            num, den = n_[0][0], d_[0][0]
        else:
            raise TypeError("G1 must be a rational transfer function: a (num, den) pair of coefficient "
                            "sequences in descending powers of s, a python-control SISO system, or a "
                            "scipy.signal.lti")
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if num.ndim != 1 or den.ndim != 1:
        raise ValueError("G1 must be SISO with 1-D numerator and denominator coefficients")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ValueError("G1 has NaN or inf coefficients")
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    # clean tiny leading round-off from state-space conversions
    if num.size:
        num = num[np.argmax(np.abs(num) > 1e-13 * np.max(np.abs(num))):]
    if den.size == 0:
        raise ValueError("G1 has a zero denominator")
    if num.size == 0:
        raise ValueError("G1 is identically zero: the loop has no crossings")
    return num, den


def _G_and_logder(num, den, s):
    s = np.asarray(s, dtype=complex)
    N, D = np.polyval(num, s), np.polyval(den, s)
    dN, dD = np.polyval(np.polyder(num), s), np.polyval(np.polyder(den), s)
    return N / D, dN / N - dD / D


def loop_static_gain(G1):
    r"""The gain :math:`k = -1/G_1(0)` at which :math:`1 + k G_1(0) = 0` (a real root at s = 0 for
    every delay).

    Parameters
    ----------
    G1 : transfer function or (num, den)
        Rational loop factor.

    Returns
    -------
    float
        ``nan`` if :math:`G_1(0)` is 0 or infinite.

    Examples
    --------
    >>> from delaystab.exact import loop_static_gain
    >>> loop_static_gain(([1.0], [1.0, 1.0]))
    -1.0
    """
    num, den = _as_rational(G1)
    g0n, g0d = num[-1], den[-1]
    if g0n == 0 or g0d == 0:
        return float("nan")
    return float(-g0d / g0n)


def loop_crossing_frequencies(G1, k):
    r"""All :math:`\omega > 0` with :math:`|k\,G_1(i\omega)| = 1` (rational :math:`G_1 = N/D`).

    These are the positive real roots of the even polynomial
    :math:`k^2 |N(i\omega)|^2 - |D(i\omega)|^2` (exact up to polynomial root finding, refined by
    Newton on the polynomial).  Only at these frequencies can a root of
    :math:`1 + k G_1(s) e^{-s\tau} = 0` lie on the imaginary axis, for any delay.

    Parameters
    ----------
    G1 : transfer function or (num, den)
        Rational loop factor (``control.TransferFunction``, ``StateSpace`` or coefficient pair in
        descending powers).
    k : float
        Gain.

    Returns
    -------
    ndarray
        Ascending.

    Examples
    --------
    >>> from delaystab.exact import loop_crossing_frequencies
    >>> loop_crossing_frequencies(([1.0], [1.0, 0.0]), 2.0)        # |2 / (i w)| = 1
    array([2.])
    """
    num, den = _as_rational(G1)
    k = _real_scalar(k, "k")
    if k == 0:
        return np.zeros(0)

    def sq_mag(p):
        # |p(i w)|^2 as a polynomial in w (descending): p(i w) p(-i w)
        pw = np.array([c * (1j) ** (len(p) - 1 - i) for i, c in enumerate(p)])
        pwc = np.conj(pw)
        return np.real(np.polymul(pw, pwc))
    P = np.polysub(k * k * sq_mag(num), sq_mag(den))
    P = np.trim_zeros(P, "f")
    if P.size <= 1:
        return np.zeros(0)
    r = np.roots(P)
    dP = np.polyder(P)
    scale = max(1.0, np.max(np.abs(r))) if r.size else 1.0
    ws = []
    for z in r:
        if abs(z.imag) > 1e-6 * max(1.0, abs(z)) or z.real <= 0:
            continue
        w = z.real
        for _ in range(3):  # Newton refinement on the real polynomial
            d = np.polyval(dP, w)
            if d == 0:
                break
            w = w - np.polyval(P, w) / d
        if w > 0:
            ws.append(w)
    ws = np.array(sorted(ws))
    if ws.size:
        keep = np.concatenate([[True], np.diff(ws) > 1e-10 * scale])
        ws = ws[keep]
    # discard spurious near-real roots: require |k G1(i w)| = 1 to rounding
    G, _ = _G_and_logder(num, den, 1j * ws)
    ok = np.abs(np.abs(k * G) - 1) < 1e-6
    return ws[ok]


@dataclass
class Crossing:
    """One imaginary-axis root of 1 + k G1(s) e^{-s tau} = 0: s = ±i omega at delay tau (gain k).

    Parameters
    ----------
    omega : float
        Crossing frequency, rad/s.
    tau : float
        Delay, s.
    k : float
        Gain.
    m : int
        The 2 pi m index.
    direction : int
        sign Re dλ/dτ (+1: the pair moves into the right half-plane as τ grows).
    direction_k : int
        sign Re dλ/dk at fixed τ.

    Examples
    --------
    >>> from delaystab.exact import loop_crossing_delays
    >>> c = loop_crossing_delays(([1.0], [1.0, 0.0]), 1.0, tau_max=2.0)[0]   # k/s: tau = pi/2
    >>> round(c.tau, 6), c.direction
    (1.570796, 1)
    """

    omega: float
    tau: float
    k: float
    m: int
    direction: int
    direction_k: int

    def to_dict(self) -> dict:
        return {"omega": self.omega, "tau": self.tau, "k": self.k, "m": self.m,
                "direction": self.direction, "direction_k": self.direction_k}


def _directions(num, den, w, tau, k):
    _, ld = _G_and_logder(num, den, 1j * np.asarray(w, float))
    d_tau = np.sign(np.imag(ld)).astype(int)
    # d lambda / d k = (1/k) / (tau - G1'/G1)
    d_k = (np.sign(k) * np.sign(np.real(np.asarray(tau, float) - ld))).astype(int)
    return d_tau, d_k


def loop_crossing_delays(G1, k, tau_max: float, *, include_zero: bool = False):
    r"""Every delay :math:`0 < \tau \le \tau_{max}` at which :math:`1 + k G_1(s) e^{-s\tau} = 0` has a
    root on the imaginary axis, with the crossing direction.

    For each crossing frequency :math:`\omega` of :func:`loop_crossing_frequencies`,
    :math:`\tau_m = (\phi + 2\pi m)/\omega` with :math:`\phi = \arg(-k G_1(i\omega)) \in [0, 2\pi)`,
    and :math:`\operatorname{sign}\operatorname{Re}\,d\lambda/d\tau =
    \operatorname{sign}\operatorname{Im}(G_1'(i\omega)/G_1(i\omega))`, the same for every m.

    Parameters
    ----------
    G1 : transfer function or (num, den)
        Rational loop factor.
    k : float
        Gain.
    tau_max : float
        Largest delay, > 0.
    include_zero : bool
        Also report a crossing at tau = 0 (a root on the axis of the undelayed loop).

    Returns
    -------
    list of :class:`Crossing`
        Sorted by tau.

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import loop_crossing_delays
    >>> [round(c.tau / math.pi, 6) for c in loop_crossing_delays(([1.0], [1.0, 0.0]), 1.0, 8.0)]
    [0.5, 2.5]
    """
    num, den = _as_rational(G1)
    k = _real_scalar(k, "k")
    tau_max = _real_scalar(tau_max, "tau_max", positive=True)
    ws = loop_crossing_frequencies((num, den), k)
    # m = 0, 1, .. per crossing frequency up to tau_max: refuse a list too long to hold
    n_cross = float(np.sum(tau_max * np.asarray(ws, float) / (2 * np.pi) + 1.0))
    if n_cross > _checks.MAX_BRANCHES:
        raise ValueError(f"tau_max={tau_max:g} gives about {n_cross:.3g} crossings; at most "
                         f"{_checks.MAX_BRANCHES} are listed (_checks.MAX_BRANCHES): lower tau_max")
    out = []
    for w in ws:
        G, _ = _G_and_logder(num, den, 1j * w)
        phi = float(np.mod(np.angle(-k * G), 2 * np.pi))
        m = 0
        while True:
            t = (phi + 2 * np.pi * m) / w
            if t > tau_max:
                break
            if t > 0 or (include_zero and t == 0):
                dt, dk = _directions(num, den, [w], [t], k)
                out.append(Crossing(float(w), float(t), float(k), m, int(dt[0]), int(dk[0])))
            m += 1
    out.sort(key=lambda c: (c.tau, c.omega))
    return out


def loop_crossing_gains(G1, tau, omega_max: float, *, num_grid: int = 4000):
    r"""Gains :math:`k > 0` at which :math:`1 + k G_1(s) e^{-s\tau} = 0` has a root :math:`i\omega`,
    :math:`0 < \omega \le \omega_{max}`, at a fixed delay τ (the cut of the crossing curves at that τ).

    Solves :math:`\omega\tau - \arg(-G_1(i\omega)) \in 2\pi\mathbb{Z}` for ω (bracketing on a grid
    of the continuous phase, then Brent) and returns :math:`k = 1/|G_1(i\omega)|`.

    Parameters
    ----------
    G1 : transfer function or (num, den)
        Rational loop factor.
    tau : float
        Delay > 0.
    omega_max : float
        Largest frequency searched, rad/s.
    num_grid : int
        Points of the bracketing grid.

    Returns
    -------
    list of :class:`Crossing`
        Sorted by k.

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import loop_crossing_gains
    >>> c = loop_crossing_gains(([1.0], [1.0, 0.0]), 1.0, 10.0)[0]    # k/s with tau = 1
    >>> abs(c.k - math.pi / 2) < 1e-9
    True
    """
    from scipy.optimize import brentq
    num, den = _as_rational(G1)
    tau = _real_scalar(tau, "tau")
    if tau < 0:
        raise ValueError("tau must be >= 0")
    omega_max = _real_scalar(omega_max, "omega_max", positive=True)
    num_grid = _checks.integer(num_grid, "num_grid", lo=2, hi=_checks.MAX_SAMPLES)
    w = np.linspace(0, omega_max, num_grid + 1)[1:]
    G, _ = _G_and_logder(num, den, 1j * w)
    ph = np.unwrap(np.angle(-G))
    h = w * tau - ph  # zero mod 2 pi at crossings
    out = []
    lo_m, hi_m = int(np.floor(h.min() / (2 * np.pi))), int(np.ceil(h.max() / (2 * np.pi)))

    def hfun(x, m):
        g = np.polyval(num, 1j * x) / np.polyval(den, 1j * x)
        # continuous phase near the grid: adjust by the grid's unwrapped branch
        i = min(max(int(np.searchsorted(w, x)), 0), len(w) - 1)
        a = np.angle(-g)
        a = a + 2 * np.pi * np.round((ph[i] - a) / (2 * np.pi))
        return x * tau - a - 2 * np.pi * m
    for m in range(lo_m, hi_m + 1):
        f = h - 2 * np.pi * m
        idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)
        for i in idx:
            if f[i] == 0:
                x = w[i]
            else:
                try:
                    x = brentq(hfun, w[i], w[i + 1], args=(m,), xtol=1e-15, rtol=4 * _EPS)
                except ValueError:
                    continue
            g = np.polyval(num, 1j * x) / np.polyval(den, 1j * x)
            kk = 1 / abs(g)
            dt, dk = _directions(num, den, [x], [tau], kk)
            out.append(Crossing(float(x), float(tau), float(kk), m, int(dt[0]), int(dk[0])))
    out.sort(key=lambda c: c.k)
    # remove duplicates found at shared grid points
    ded = []
    for c in out:
        if not ded or abs(c.omega - ded[-1].omega) > 1e-12 * max(1, c.omega) or c.k != ded[-1].k:
            ded.append(c)
    return ded


@dataclass
class CrossingCurve:
    r"""One D-curve (stability crossing curve) of :math:`1 + k G_1(s) e^{-s\tau} = 0` in the
    :math:`(k, \tau)` plane, parametrised by the crossing frequency.

    Parameters
    ----------
    k, tau, omega : ndarray
        :math:`k(\omega) = \pm 1/|G_1(i\omega)|`,
        :math:`\tau_m(\omega) = (\phi(\omega) + 2\pi m)/\omega`, φ the continuous phase of
        :math:`-\operatorname{sign}(k) G_1(i\omega)`.
    m : int
        The 2 pi m index.
    direction_tau : int ndarray
        sign Re dλ/dτ at each point (+1: crossing the curve towards larger τ adds a pair of
        right-half-plane roots).
    direction_k : int ndarray
        sign Re dλ/dk at each point.
    meta : dict
        Provenance (G1, gain sign).

    Examples
    --------
    >>> import numpy as np
    >>> from delaystab.exact import loop_crossing_curves
    >>> c = loop_crossing_curves(([1.0], [1.0, 1.0, 0.0]), np.linspace(0.1, 5, 50), tau_max=10)
    >>> [cv.m for cv in c][:3]
    [0, 1, 2]
    """

    k: np.ndarray
    tau: np.ndarray
    omega: np.ndarray
    m: int
    direction_tau: np.ndarray
    direction_k: np.ndarray
    meta: dict = field(default_factory=dict)

    def as_array(self) -> np.ndarray:
        """(n, 3) array of (k, tau, omega), the layout of ``Chart.boundaries``."""
        return np.column_stack([self.k, self.tau, self.omega])

    def to_dict(self) -> dict:
        return {"k": self.k.tolist(), "tau": self.tau.tolist(), "omega": self.omega.tolist(),
                "m": self.m, "direction_tau": self.direction_tau.tolist(),
                "direction_k": self.direction_k.tolist()}


def loop_crossing_curves(G1, omega, *, tau_max: float, gain_sign: int = 1, k_max: float | None = None):
    r"""The crossing curves of :math:`1 + k G_1(s) e^{-s\tau} = 0` in the :math:`(k, \tau)` plane.

    For each frequency :math:`\omega` of the grid, a root :math:`s = i\omega` exists iff

    .. math:: k = \sigma/|G_1(i\omega)|, \qquad
              \tau = \tau_m(\omega) = \frac{\arg(-\sigma G_1(i\omega)) + 2\pi m}{\omega},

    :math:`\sigma = \operatorname{sign} k` (``gain_sign``).  The argument is the continuous
    (unwrapped) phase along the grid, so each curve is continuous in ω; all m with some point in
    :math:`0 < \tau \le \tau_{max}` are returned.  For the primary models
    (:math:`G_1 = 1/s`) the curves are the hyperbolas :math:`k\tau = \pi/2 + 2\pi m`.

    Parameters
    ----------
    G1 : (num, den) or python-control SISO system
        Loop transfer function without the gain k and the delay.
    omega : array_like
        Increasing grid of positive frequencies (rad/s), fine enough to unwrap the phase.
    tau_max : float
        Largest delay of interest.
    gain_sign : {+1, -1}
    k_max : float, optional
        Drop points with |k| > k_max (set to nan).

    Returns
    -------
    list of :class:`CrossingCurve`; points outside ``0 < tau <= tau_max`` (or beyond k_max) are nan.
    """
    num, den = _as_rational(G1)
    omega = np.asarray(omega, dtype=float)
    if omega.ndim != 1 or omega.size < 2 or np.any(omega <= 0) or np.any(np.diff(omega) <= 0):
        raise ValueError("omega must be an increasing 1-D grid of positive frequencies")
    tau_max = _real_scalar(tau_max, "tau_max", positive=True)
    if gain_sign not in (1, -1):
        raise ValueError("gain_sign must be +1 or -1")
    G, ld = _G_and_logder(num, den, 1j * omega)
    k = gain_sign / np.abs(G)
    phi = np.unwrap(np.angle(-gain_sign * G))
    # bring the phase of the first point into [0, 2 pi) so that m = 0 is the first non-negative curve
    phi = phi - 2 * np.pi * np.floor(phi[0] / (2 * np.pi))
    m_lo = int(np.floor(np.min(-phi) / (2 * np.pi)))
    m_hi = int(np.ceil(np.max((omega * tau_max - phi) / (2 * np.pi))))
    if (m_hi - m_lo + 1) * omega.size > _checks.MAX_SAMPLES:
        raise ValueError(f"tau_max={tau_max:g} over this omega grid gives {m_hi - m_lo + 1} "
                         f"curves of {omega.size} points; at most {_checks.MAX_SAMPLES} points "
                         "(_checks.MAX_SAMPLES): lower tau_max or use a coarser grid")
    curves = []
    for m in range(m_lo, m_hi + 1):
        tau = (phi + 2 * np.pi * m) / omega
        ok = (tau > 0) & (tau <= tau_max)
        if k_max is not None:
            ok &= np.abs(k) <= k_max
        if not np.any(ok):
            continue
        dt = np.sign(np.imag(ld)).astype(int)
        dk = (gain_sign * np.sign(np.real(tau - ld))).astype(int)
        curves.append(CrossingCurve(np.where(ok, k, np.nan), np.where(ok, tau, np.nan),
                                    omega.copy(), m, dt, dk))
    return curves


def loop_unstable_count(G1, k, tau) -> int:
    r"""Right-half-plane roots of :math:`1 + k G_1(s) e^{-s\tau} = 0` in closed form (G1 strictly proper).

    Start from the undelayed closed loop (the roots of :math:`D(s) + k N(s)` with Re > 0: for a
    strictly proper :math:`G_1 = N/D` the extra roots that a small delay creates come from
    :math:`\operatorname{Re} s = -\infty`) and add :math:`2\,\mathrm{direction}` for every crossing
    delay :math:`\tau_c < \tau` (:func:`loop_crossing_delays`).  Roots on the axis are not counted.

    Parameters
    ----------
    G1 : transfer function or (num, den)
        Strictly proper rational loop factor.
    k : float
        Gain.
    tau : float
        Delay >= 0.

    Returns
    -------
    int

    Examples
    --------
    >>> from delaystab.exact import loop_unstable_count
    >>> loop_unstable_count(([1.0], [1.0, 0.0]), 1.0, 2.0)           # tau > pi/2
    2
    """
    num, den = _as_rational(G1)
    k = _real_scalar(k, "k")
    tau = _real_scalar(tau, "tau")
    if tau < 0:
        raise ValueError("tau must be >= 0")
    if len(num) >= len(den):
        raise ValueError("loop_unstable_count needs a strictly proper G1 (a retarded closed loop)")
    cl = np.polyadd(den, k * num)
    r = np.roots(cl)
    n0 = int(np.sum(r.real > 1e-12 * max(1.0, np.max(np.abs(r)) if r.size else 1.0)))
    if tau == 0:
        return n0
    n = n0
    for c in loop_crossing_delays((num, den), k, tau):
        if c.tau < tau:
            n += 2 * c.direction
    return n
