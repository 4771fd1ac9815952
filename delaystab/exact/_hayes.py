"""Hayes' theorem: the stability region of x'(t) = a x(t) + b x(t - tau) (Bellman & Cooke 1963,
Thm. 13.8; see :mod:`delaystab.exact`)."""
from __future__ import annotations

import math

import numpy as np

from .. import _checks
from ._lambert import _EPS, _nonneg_int, _real_scalar

__all__ = [
    "hayes_boundary", "hayes_crossing_curves", "hayes_region", "hayes_stable", "hayes_xi",
]


# ------------------------------------------------------------------------------------------------
# Hayes' theorem
# ------------------------------------------------------------------------------------------------
def _hayes_xi_scalar(p: float) -> float:
    if not math.isfinite(p):
        raise ValueError(f"a*tau must be finite, got {p!r}")
    if p >= 1:
        return float("nan")
    if p == 0:
        return math.pi / 2
    from scipy.optimize import brentq
    # xi cot xi decreases monotonically from 1 (xi -> 0) to -inf (xi -> pi): one root of
    # g(xi) = xi cos xi - p sin xi in (0, pi); g > 0 near 0 (p < 1) and g(pi) = -pi.
    g = lambda x: x * math.cos(x) - p * math.sin(x)
    if 1 - p < 1e-12:
        return math.sqrt(3 * (1 - p))  # xi cot xi = 1 - xi^2/3 + O(xi^4) near p = 1
    return brentq(g, 1e-300, math.pi, xtol=1e-16, rtol=4 * _EPS, maxiter=200)


def hayes_xi(a_tau):
    r"""The root :math:`\xi \in (0, \pi)` of :math:`\xi = p \tan\xi`, :math:`p = a\tau` (Hayes).

    It is the frequency (times tau) at which the stability boundary of Hayes' region is crossed.

    Parameters
    ----------
    a_tau : float or array_like
        p = a tau.

    Returns
    -------
    float or ndarray
        ``nan`` where :math:`p \ge 1` (no stable region), :math:`\pi/2` at :math:`p = 0`.

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import hayes_xi
    >>> bool(abs(hayes_xi(0.0) - math.pi / 2) < 1e-15)
    True
    """
    arr = np.asarray(a_tau, dtype=float)
    out = np.vectorize(_hayes_xi_scalar, otypes=[float])(arr)
    return float(out) if out.ndim == 0 else out


def hayes_stable(a, b, tau):
    r"""Hayes' criterion: are all roots of :math:`s = a + b e^{-s\tau}` in Re s < 0?

    With :math:`p = a\tau`, :math:`q = b\tau` (the form (13) of the paper, :math:`z = s\tau`,
    :math:`p e^z - z e^z + q = 0`): stable iff

    * :math:`p < 1`, and
    * :math:`p < -q < \sqrt{\xi^2 + p^2}`, where :math:`\xi = p\tan\xi`, :math:`0 < \xi < \pi`
      (:math:`\xi = \pi/2` if :math:`p = 0`).

    Parameters
    ----------
    a, b : float or array_like
    tau : float or array_like, > 0
        Broadcast together.

    Returns
    -------
    bool or bool ndarray
        Strict: a root on the imaginary axis (the boundary) counts as not stable.

    Notes
    -----
    For :math:`a = 0`, :math:`b = -k` this is Proposition 2: stable iff :math:`0 < k\tau < \pi/2`.
    """
    a, b, tau = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float),
                                    np.asarray(tau, float))
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(tau))):
        raise ValueError("a, b and tau must be finite")
    if np.any(tau <= 0):
        raise ValueError("tau must be > 0")
    p, q = a * tau, b * tau
    xi = np.where(p < 1, hayes_xi(np.where(p < 1, p, 0.0)), np.nan)
    with np.errstate(invalid="ignore"):
        out = (p < 1) & (p < -q) & (-q < np.sqrt(xi ** 2 + p ** 2))
    out = np.asarray(out, dtype=bool)
    return bool(out) if out.ndim == 0 else out


def hayes_boundary(a_tau_min: float = -10.0, num: int = 400):
    r"""The boundary of Hayes' stability region in the :math:`(a\tau, b\tau)` plane.

    Two pieces meeting at the corner :math:`(1, -1)`:

    * the line :math:`b\tau = -a\tau`, :math:`a\tau \le 1` (a real root at :math:`s = 0`);
    * the curve of a root at :math:`s = i\xi/\tau`, :math:`\xi \in (0, \pi)`:
      :math:`a\tau = \xi\cot\xi`, :math:`b\tau = -\xi/\sin\xi` (i.e.
      :math:`-b\tau = \sqrt{\xi^2 + (a\tau)^2}`, :math:`\xi = a\tau\tan\xi`).

    The stable region lies between them (:math:`a\tau < -b\tau < \sqrt{\xi^2+(a\tau)^2}`).

    Parameters
    ----------
    a_tau_min : float
        Where to stop both pieces on the left (< 1).
    num : int
        Points per piece.

    Returns
    -------
    dict with ``"line"`` : (num, 2) array of (a tau, b tau); ``"curve"`` : (num, 3) array of
    (a tau, b tau, xi) — xi = omega tau is the crossing frequency times the delay.
    """
    a_tau_min = _real_scalar(a_tau_min, "a_tau_min")
    if a_tau_min >= 1:
        raise ValueError(f"a_tau_min must be < 1, got {a_tau_min!r}")
    num = _nonneg_int(num, "num", hi=_checks.MAX_SAMPLES, limit="MAX_SAMPLES")
    if num < 2:
        raise ValueError("num must be >= 2")
    pl = np.linspace(a_tau_min, 1.0, num)
    line = np.column_stack([pl, -pl])
    xi_end = _hayes_xi_scalar(a_tau_min)
    xi = np.linspace(0.0, xi_end, num)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(xi == 0, 1.0, xi * np.cos(xi) / np.where(xi == 0, 1.0, np.sin(xi)))
        q = np.where(xi == 0, -1.0, -xi / np.where(xi == 0, 1.0, np.sin(xi)))
    curve = np.column_stack([p, q, xi])
    return {"line": line, "curve": curve}


def hayes_region(a_tau_min: float = -10.0, num: int = 400):
    """The Hayes stability region by its boundary (the name of the module contract).

    Same as :func:`hayes_boundary`; membership of a point is :func:`hayes_stable`.

    Parameters
    ----------
    a_tau_min : float
        Left end of the p = a tau range.
    num : int
        Number of boundary points.

    Returns
    -------
    As :func:`hayes_boundary`.

    Examples
    --------
    >>> from delaystab.exact import hayes_region
    >>> out = hayes_region(-5.0, 50)
    """
    return hayes_boundary(a_tau_min=a_tau_min, num=num)


def hayes_crossing_curves(m_max: int = 2, num: int = 400, xi_margin: float = 1e-3):
    r"""All D-curves of :math:`s = a + b e^{-s\tau}` in the :math:`(a\tau, b\tau)` plane.

    A root :math:`s = i\xi/\tau` (:math:`\xi > 0`) lies on the axis where
    :math:`a\tau = \xi\cot\xi`, :math:`b\tau = -\xi/\sin\xi`; one branch for each
    :math:`\xi \in (j\pi, (j+1)\pi)`, :math:`j = 0..m_{max}` (plus the line
    :math:`b\tau = -a\tau` of the root :math:`s = 0`).  Crossing a curve adds or removes one
    conjugate pair.

    Parameters
    ----------
    m_max : int
        Largest branch index j.
    num : int
        Points per branch.
    xi_margin : float
        Distance of the sampled xi from the branch ends j pi, (j + 1) pi (the curves go to
        infinity there).

    Returns
    -------
    list of (num, 3) arrays
        (a tau, b tau, xi), branch j at index j.

    Examples
    --------
    >>> from delaystab.exact import hayes_crossing_curves
    >>> [c.shape for c in hayes_crossing_curves(1, 20)]
    [(20, 3), (20, 3)]
    """
    m_max = _nonneg_int(m_max, "m_max")
    num = _nonneg_int(num, "num", hi=_checks.MAX_SAMPLES, limit="MAX_SAMPLES")
    if (m_max + 1) * num > _checks.MAX_SAMPLES:
        raise ValueError(f"(m_max + 1) * num = {(m_max + 1) * num} points; at most "
                         f"{_checks.MAX_SAMPLES} (_checks.MAX_SAMPLES)")
    xi_margin = _checks.real(xi_margin, "xi_margin", lo=0.0, hi=math.pi / 2, hi_open=True)
    out = []
    for j in range(m_max + 1):
        lo = j * np.pi + (xi_margin if j else 0.0)
        xi = np.linspace(lo, (j + 1) * np.pi - xi_margin, num)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.sin(xi)
            p = np.where(xi == 0, 1.0, xi * np.cos(xi) / np.where(xi == 0, 1.0, s))
            q = np.where(xi == 0, -1.0, -xi / np.where(xi == 0, 1.0, s))
        out.append(np.column_stack([p, q, xi]))
    return out


