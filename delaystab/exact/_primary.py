"""The primary models (7), (14): lambda + k exp(-lambda tau0) = 0 (eqs. (12), (17)) and
Proposition 2 (see :mod:`delaystab.exact`)."""
from __future__ import annotations

import numpy as np

from ._lambert import _nonneg_int, _real_scalar, lambertw_roots, lambertw_roots_mp

__all__ = [
    "mp_numeric", "primary_critical_delays", "primary_critical_gains",
    "primary_critical_products", "primary_roots", "primary_stable", "primary_unstable_count",
]


# ------------------------------------------------------------------------------------------------
# the primary models (7), (14): lambda + k exp(-lambda tau0) = 0  (eqs. (12), (17))
# ------------------------------------------------------------------------------------------------
def primary_roots(k, tau0, n: int = 6, *, mp_dps: int | None = None):
    r"""Rightmost roots of the primary models' characteristic equation (12)/(17).

    :math:`\lambda + k e^{-\lambda\tau_0} = 0`, i.e. :math:`\lambda = W_m(-k\tau_0)/\tau_0`.

    Parameters
    ----------
    k : float
        Equivalent loop gain of eq. (10)/(18), 1/s.
    tau0 : float
        Equivalent delay of eq. (8), s; > 0.
    n : int
        Number of rightmost roots.
    mp_dps : int, optional
        Use ``mpmath`` at this precision (returns a list of mpc).

    Returns
    -------
    complex ndarray or list of mpmath.mpc
        Rightmost first.

    Examples
    --------
    >>> from delaystab.exact import primary_roots
    >>> z = primary_roots(1.0, 1.0, 2)                  # k tau0 = 1 < pi/2: stable
    >>> bool(z[0].real < 0)
    True
    """
    if mp_dps is not None:
        return lambertw_roots_mp(0, -mp_numeric(k), tau0, n=n, dps=mp_dps)
    return lambertw_roots(0.0, -_real_scalar(k, "k"), tau0, n=n)


def mp_numeric(x):
    """Negate-friendly conversion (strings stay exact through mpmath)."""
    import mpmath as mp
    return mp.mpmathify(x)


def _k_tau0(k, tau0):
    k = np.asarray(k, dtype=float)
    tau0 = np.asarray(tau0, dtype=float)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(tau0))):
        raise ValueError("k and tau0 must be finite")
    if np.any(tau0 < 0):
        raise ValueError("tau0 must be >= 0 (tau0 = 0 is the undelayed loop)")
    return np.broadcast_arrays(k, tau0)


def primary_stable(k, tau0):
    r"""Proposition 2: the primary model (7)/(14) is asymptotically stable iff :math:`0 < k\tau_0 < \pi/2`.

    The paper states the sufficient direction for :math:`k > 0`; by Hayes' theorem with
    :math:`p = 0`, :math:`q = -k\tau_0` the condition :math:`0 < k\tau_0 < \pi/2` is also
    necessary (for :math:`k \le 0` there is a root :math:`\lambda \ge 0`).  At :math:`\tau_0 = 0`
    (no delay) the loop :math:`\lambda = -k` is stable iff :math:`k > 0`.

    Parameters
    ----------
    k : float or array_like
        Loop gain of eq. (10)/(18), 1/s.
    tau0 : float or array_like
        Delay of eq. (8), s, >= 0.

    Returns
    -------
    bool or bool ndarray
        Broadcast over the inputs.

    Examples
    --------
    >>> from delaystab.exact import primary_stable
    >>> bool(primary_stable(1.0, 1.5)), bool(primary_stable(1.0, 1.6))
    (True, False)
    """
    k, tau0 = _k_tau0(k, tau0)
    kt = k * tau0
    out = np.where(tau0 > 0, (kt > 0) & (kt < np.pi / 2), k > 0)
    return bool(out) if out.ndim == 0 else out


def primary_critical_products(m_max: int = 0):
    r"""The values :math:`k\tau_0 = \pi/2 + 2\pi m`, :math:`m = 0..m_{max}`, where a conjugate pair
    of the primary model (12) crosses the imaginary axis (at :math:`\lambda = \pm i k`).

    From :math:`\lambda = i\omega`: :math:`k\cos\omega\tau_0 = 0`, :math:`\omega = k\sin\omega\tau_0`,
    so :math:`\omega = k` and :math:`\omega\tau_0 = \pi/2 + 2\pi m` for :math:`k > 0`.  Each crossing
    is destabilising: the unstable count becomes :math:`2(m+1)` just above the m-th product.

    Parameters
    ----------
    m_max : int
        Largest index m (>= 0).

    Returns
    -------
    ndarray, shape (m_max + 1,)

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import primary_critical_products
    >>> bool(abs(primary_critical_products(0)[0] - math.pi / 2) < 1e-15)
    True
    """
    m_max = _nonneg_int(m_max, "m_max")
    return np.pi / 2 + 2 * np.pi * np.arange(m_max + 1)


def primary_critical_gains(tau0, m_max: int = 0):
    r"""Gains :math:`k_m = (\pi/2 + 2\pi m)/\tau_0` at which (12) has roots :math:`\pm i k_m`.

    Parameters
    ----------
    tau0 : float
        Delay > 0, s.
    m_max : int
        Largest index m (>= 0).

    Returns
    -------
    ndarray, shape (m_max + 1,)

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import primary_critical_gains
    >>> bool(abs(primary_critical_gains(0.01)[0] - 50 * math.pi) < 1e-9)
    True
    """
    tau0 = _real_scalar(tau0, "tau0", positive=True)
    return primary_critical_products(m_max) / tau0


def primary_critical_delays(k, m_max: int = 0):
    r"""Delays :math:`\tau_{0,m} = (\pi/2 + 2\pi m)/k` (k > 0) at which (12) has roots :math:`\pm i k`.

    Parameters
    ----------
    k : float
        Loop gain > 0, 1/s.
    m_max : int
        Largest index m (>= 0).

    Returns
    -------
    ndarray, shape (m_max + 1,)

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import primary_critical_delays
    >>> bool(abs(primary_critical_delays(math.pi)[0] - 0.5) < 1e-15)
    True
    """
    k = _real_scalar(k, "k", positive=True)
    return primary_critical_products(m_max) / k


def primary_unstable_count(k, tau0):
    r"""Number of roots of (12)/(17) in Re λ > 0, in closed form.

    * :math:`k\tau_0 > 0`: two per crossed product,
      :math:`2\,\#\{m \ge 0 : \pi/2 + 2\pi m < k\tau_0\}`;
    * :math:`k\tau_0 = 0`: none (for k = 0 the root λ = 0 is on the axis; for τ0 = 0, λ = -k);
    * :math:`k\tau_0 < 0` (positive feedback): one real root λ > 0 plus a pair for each
      :math:`3\pi/2 + 2\pi m < |k\tau_0|` (there :math:`W_m(|k\tau_0|)` crosses at
      :math:`\omega\tau_0 = 3\pi/2 + 2\pi m`).

    At exactly a critical product the pair on the axis is not counted.

    Parameters
    ----------
    k : float or array_like
        Loop gain, 1/s.
    tau0 : float or array_like
        Delay >= 0, s.

    Returns
    -------
    int or int ndarray
        Broadcast over the inputs.

    Examples
    --------
    >>> from delaystab.exact import primary_unstable_count
    >>> int(primary_unstable_count(1.0, 8.0))           # 8 > pi/2 + 2 pi: two pairs
    4
    """
    k, tau0 = _k_tau0(k, tau0)
    kt = k * tau0
    pos = np.where(kt > np.pi / 2, 2 * (np.floor((kt - np.pi / 2) / (2 * np.pi)).astype(int) + 1), 0)
    # exactly on a product: not counted
    on = (kt > 0) & np.isclose(np.mod(kt - np.pi / 2, 2 * np.pi), 0.0, atol=0.0, rtol=0.0)
    pos = np.where(on & (kt > np.pi / 2), pos - 2, pos)
    akt = -kt
    neg = np.where(akt > 1.5 * np.pi,
                   1 + 2 * (np.floor((akt - 1.5 * np.pi) / (2 * np.pi)).astype(int) + 1), 1)
    onn = (akt > 0) & (np.mod(akt - 1.5 * np.pi, 2 * np.pi) == 0.0)
    neg = np.where(onn & (akt > 1.5 * np.pi), neg - 2, neg)
    out = np.where(tau0 == 0, (k < 0).astype(int), np.where(kt > 0, pos, np.where(kt < 0, neg, 0)))
    out = np.asarray(out, dtype=int)
    return int(out) if out.ndim == 0 else out


