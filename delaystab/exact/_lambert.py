"""Lambert W roots of the scalar equation s = a + b e^{-s tau}, its unstable count and critical
delays (see :mod:`delaystab.exact`)."""
from __future__ import annotations

import math
from numbers import Integral

import numpy as np
from scipy.special import lambertw as _sp_lambertw

from .. import _checks

__all__ = [
    "lambertw_branch_pairs", "lambertw_roots", "lambertw_roots_mp", "scalar_critical_delays",
    "scalar_unstable_count",
]


_INV_E = math.exp(-1.0)
_EPS = np.finfo(float).eps
# |e z + 1| below this is "the branch point": the double root W_0 = W_-1 = -1.  Forming
# z = b tau exp(-a tau) in floating point already carries a relative error of a few eps, and the
# roots near the branch point move like sqrt(e z + 1), so a closer split is not meaningful.
_BRANCH_POINT_TOL = 16 * _EPS
_MAX_DPS = 10_000            # digits of lambertw_roots_mp (beyond, one root takes minutes)


# ------------------------------------------------------------------------------------------------
# input checking
# ------------------------------------------------------------------------------------------------
def _real_scalar(x, name: str, positive: bool = False, allow_complex: bool = False):
    """A real scalar through :mod:`delaystab._checks`; a complex one where ``allow_complex``."""
    if allow_complex:
        z = _checks.complex_number(x, name)
        return z.real if z.imag == 0 else z
    return _checks.positive(x, name) if positive else _checks.real(x, name)


def _branch_list(branches, n):
    if n is not None:
        n = _checks.integer(n, "n", lo=1, hi=_checks.MAX_BRANCHES)
        if branches is not None:
            raise ValueError("give either branches or n, not both")
        h = int(n) // 2 + 3      # a few spare branches: the n rightmost are among them
        return list(range(-h, h))
    if branches is None:
        branches = range(-3, 3)
    if isinstance(branches, Integral) and not isinstance(branches, (bool, np.bool_)):
        branches = [branches]
    out = []
    for k in branches:
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, Integral):
            raise TypeError(f"branches must be integers, got {k!r}")
        out.append(int(k))
        if len(out) > _checks.MAX_BRANCHES:
            raise ValueError(f"branches lists more than {_checks.MAX_BRANCHES} branches "
                             "(_checks.MAX_BRANCHES)")
    if not out:
        raise ValueError("branches is empty")
    if len(set(out)) != len(out):
        raise ValueError("branches contains repeated branch indices")
    return out


# ------------------------------------------------------------------------------------------------
# Lambert W, double precision, with exact conjugate pairing and the branch point handled
# ------------------------------------------------------------------------------------------------
def _w_mp_to_complex(z: float, k: int) -> complex:
    import mpmath as mp
    with mp.workdps(40):
        return complex(mp.lambertw(mp.mpf(z), k))


def _lambertw_real_arg(z: float, k: int) -> complex:
    """W_k(z) for real z, taking z on the upper side (+0j) of the cut, as scipy and mpmath do."""
    if z == 0.0:
        return 0j if k == 0 else complex(-np.inf, 0.0)
    if k in (0, -1) and z < 0 and abs(z + _INV_E) < 1e-3:
        # near the branch point: scipy loses accuracy (and returns NaN at the float nearest -1/e);
        # mpmath evaluates the exact float argument without cancellation.
        import mpmath as mp
        with mp.workdps(40):
            d = mp.e * mp.mpf(z) + 1
            if abs(d) <= _BRANCH_POINT_TOL:
                return complex(-1.0, 0.0)
        w = _w_mp_to_complex(z, k)
    else:
        w = complex(_sp_lambertw(complex(z, 0.0), k))
        if not (math.isfinite(w.real) and math.isfinite(w.imag)):
            w = _w_mp_to_complex(z, k)
    # real branches: W_0 on [-1/e, inf) and W_-1 on [-1/e, 0)
    if (k == 0 and z >= -_INV_E) or (k == -1 and -_INV_E <= z < 0):
        w = complex(w.real, 0.0)
    return w


def lambertw_branch_pairs(z: float, k: int) -> int:
    """The branch index whose value is the complex conjugate of ``W_k(z)`` for real ``z``.

    For z > 0 it is ``-k`` (``W_0`` real); for z < 0 it is ``-1 - k`` (``W_0``, ``W_-1`` the pair,
    both real when -1/e <= z < 0).

    Parameters
    ----------
    z : float
        Real argument of W.
    k : int
        Branch index.

    Returns
    -------
    int

    Examples
    --------
    >>> from delaystab.exact import lambertw_branch_pairs
    >>> lambertw_branch_pairs(-2.0, 0), lambertw_branch_pairs(2.0, 1)
    (-1, -1)
    """
    return -k if z > 0 else -1 - k


def _lambertw_conj_exact(z: float, k: int) -> complex:
    """W_k(z), real z, computed from the upper member of its conjugate pair so pairs are exact."""
    if k in (0, -1) and -_INV_E <= z < 0:
        return _lambertw_real_arg(z, k)          # the two real roots (not a conjugate pair)
    partner = lambertw_branch_pairs(z, k)
    if k >= 0 or partner == k:   # branches k >= 0 have Im W >= 0 on the +0j side of the cut
        return _lambertw_real_arg(z, k)
    w = _lambertw_real_arg(z, partner)
    return complex(w.real, -w.imag if w.imag else 0.0)


def _order(values, branches):
    """Sort by descending real part, then positive imaginary part first, then branch."""
    idx = sorted(range(len(values)),
                 key=lambda i: (-values[i].real, -values[i].imag, branches[i] != 0, branches[i]))
    return idx


def lambertw_roots(a, b, tau, branches=None, *, n=None, return_branches=False, sort=True):
    r"""Characteristic roots of :math:`x' = a x + b x(t-\tau)` from the Lambert W function.

    The roots of :math:`s = a + b e^{-s\tau}` are :math:`s_k = a + W_k(b\tau e^{-a\tau})/\tau`
    (every root is one of these, one per branch).  The primary models of the paper, eq. (12)/(17)
    :math:`\lambda + k e^{-\lambda\tau_0} = 0`, are the case :math:`a = 0, b = -k` (see
    :func:`primary_roots`).

    Parameters
    ----------
    a, b : float (complex allowed)
        Coefficients.  For real coefficients the conjugate pairs are made exact.
    tau : float
        Delay, > 0.
    branches : int or iterable of int, optional
        Lambert W branch indices (default ``range(-3, 3)``: the six rightmost roots for real
        coefficients).
    n : int, optional
        Instead of ``branches``: return the ``n`` rightmost roots (each member of a conjugate pair
        counted, as ``spectrum(n_roots=n)``; an odd n may split a pair, whose member with positive
        imaginary part comes first).
    return_branches : bool
        Also return the branch index of each root.
    sort : bool
        Sort rightmost first (default).  Otherwise the order of ``branches``.

    Returns
    -------
    roots : complex ndarray
    branches : int ndarray, only if ``return_branches``

    Notes
    -----
    With :math:`z = b\tau e^{-a\tau}` real: for :math:`z > 0` the root of ``W_0`` is real and
    ``W_k``, ``W_-k`` are conjugate; for :math:`z < 0` the pairs are ``W_k``, ``W_{-1-k}``.  For
    :math:`-1/e < z < 0` both ``W_0`` and ``W_-1`` are real (two real roots, ``W_0`` the larger);
    at :math:`z = -1/e` they merge into the double root :math:`a - 1/\tau` (``W = -1``), which is
    returned for both branches when :math:`|e z + 1|` is within rounding (``16 eps``) of zero.  For
    ``b = 0`` the only root is ``a`` (branch 0; the other branches go to :math:`-\infty` and are
    dropped).

    The principal branch is the rightmost root for real coefficients (Shinozaki & Mori, Automatica
    42 (2006) 1791).  For complex coefficients this is not true in general, and the roots are just
    sorted.

    Examples
    --------
    >>> r = lambertw_roots(0.0, -1.0, 1.0, n=2)      # x' = -x(t-1): -0.3181 +- 1.3372i
    """
    tau = _real_scalar(tau, "tau", positive=True)
    a = _real_scalar(a, "a", allow_complex=True)
    b = _real_scalar(b, "b", allow_complex=True)
    blist = _branch_list(branches, n)
    real_coeffs = not isinstance(a, complex) and not isinstance(b, complex)
    if b == 0:
        vals, brs = [complex(a)], [0]
        if 0 not in blist:
            vals, brs = [], []
    elif real_coeffs:
        z = b * tau * math.exp(-a * tau)
        if not math.isfinite(z):
            raise ValueError(f"b tau exp(-a tau) overflows for a={a!r}, b={b!r}, tau={tau!r}")
        vals, brs = [], []
        for k in blist:
            w = _lambertw_conj_exact(z, k)
            s = complex(a + w.real / tau, w.imag / tau)
            vals.append(s)
            brs.append(k)
    else:
        z = complex(b) * tau * np.exp(-complex(a) * tau)
        vals = [complex(a) + complex(_sp_lambertw(z, k)) / tau for k in blist]
        brs = list(blist)
    if sort or n is not None:
        idx = _order(vals, brs)
        vals = [vals[i] for i in idx]
        brs = [brs[i] for i in idx]
    if n is not None:
        vals, brs = _truncate_pairs(vals, brs, n, real_coeffs)
    out = np.array(vals, dtype=complex)
    if return_branches:
        return out, np.array(brs, dtype=int)
    return out


def _truncate_pairs(vals, brs, n, real_coeffs):
    # exactly n, as spectrum(n_roots=n): a pair may be split (its upper member comes first)
    return vals[:n], brs[:n]


def lambertw_roots_mp(a, b, tau, branches=None, *, n=None, dps=30, return_branches=False):
    r"""High-precision variant of :func:`lambertw_roots` with ``mpmath``.

    Parameters
    ----------
    a, b, tau : number or str
        Coefficients of x' = a x + b x(t - tau); strings (``"0.1"``) or ``mpmath`` numbers are taken
        at full precision.
    branches : int or sequence of int, optional
        Lambert W branches (see :func:`lambertw_roots`).
    n : int, optional
        The n rightmost roots instead of explicit branches.
    dps : int
        Decimal digits of the working precision (default 30; 5 to 10000).
    return_branches : bool
        Also return the branch of each root.

    Returns
    -------
    roots : list of mpmath.mpc
        Rightmost first.
    branches : list of int
        Only if ``return_branches``.

    Notes
    -----
    ``mpmath.lambertw`` uses the branch convention of Corless et al. (the same as scipy).  At the
    branch point :math:`z = -1/e` (exact only if the inputs make it exact at ``dps`` digits) the
    double root :math:`a - 1/\tau` is returned for branches 0 and -1.

    Examples
    --------
    >>> from delaystab.exact import lambertw_roots_mp
    >>> r = lambertw_roots_mp(0, -1, 1, n=2)          # x' = -x(t - 1)
    >>> abs(complex(r[0]) - (-0.318131505 + 1.337235701j)) < 1e-9
    True
    """
    import mpmath as mp
    dps = _checks.integer(dps, "dps", lo=5, hi=_MAX_DPS)
    blist = _branch_list(branches, n)
    with mp.workdps(dps + 10):
        A, B, T = mp.mpmathify(a), mp.mpmathify(b), mp.mpmathify(tau)
        if isinstance(T, mp.mpc) or T <= 0:
            raise ValueError(f"tau must be real and > 0, got {tau!r}")
        real_coeffs = not isinstance(A, mp.mpc) and not isinstance(B, mp.mpc)
        vals, brs = [], []
        if B == 0:
            if 0 in blist:
                vals, brs = [mp.mpc(A)], [0]
        else:
            z = B * T * mp.exp(-A * T)
            at_branch_point = real_coeffs and abs(mp.e * z + 1) < mp.mpf(10) ** (-(dps + 5))
            for k in blist:
                if at_branch_point and k in (0, -1):
                    w = mp.mpc(-1)
                elif real_coeffs:
                    partner = -k if z > 0 else -1 - k
                    both_real = k in (0, -1) and -1 / mp.e <= z < 0
                    kk = k if (k >= 0 or partner == k or both_real) else partner
                    w = mp.lambertw(z, kk)
                    if kk != k:
                        w = mp.conj(w)
                    if (k == 0 and z >= -1 / mp.e) or (k == -1 and -1 / mp.e <= z < 0):
                        w = mp.mpc(mp.re(w), 0)
                else:
                    w = mp.lambertw(z, k)
                vals.append(mp.mpc(A + w / T))
                brs.append(k)
        idx = sorted(range(len(vals)),
                     key=lambda i: (-vals[i].real, -vals[i].imag, brs[i] != 0, brs[i]))
        vals = [vals[i] for i in idx]
        brs = [brs[i] for i in idx]
        if n is not None:
            vals, brs = vals[:n], brs[:n]
    with mp.workdps(dps):
        vals = [+v for v in vals]
    if return_branches:
        return vals, brs
    return vals


def scalar_unstable_count(a, b, tau) -> int:
    r"""Number of roots of :math:`s = a + b e^{-s\tau}` with :math:`\operatorname{Re} s > 0`.

    Counted from the Lambert W roots, pair by pair outwards from the principal branch (the real
    parts decrease with the branch distance for real coefficients), until a pair lies in the open
    left half-plane.  Roots exactly on the imaginary axis are not counted.

    Parameters
    ----------
    a, b : float
        Coefficients of x' = a x + b x(t - tau).
    tau : float
        Delay > 0.

    Returns
    -------
    int

    Examples
    --------
    >>> from delaystab.exact import scalar_unstable_count
    >>> scalar_unstable_count(0.0, -2.0, 1.0)          # k tau = 2 > pi/2: one pair
    2
    """
    a = _real_scalar(a, "a")
    b = _real_scalar(b, "b")
    tau = _real_scalar(tau, "tau", positive=True)
    if b == 0:
        return int(a > 0)
    z = b * tau * math.exp(-a * tau)
    count = 0
    firsts = [0, -1] if z < 0 else [0]
    for k in firsts:
        if a + _lambertw_real_arg(z, k).real / tau > 0:
            count += 1
    k = 1
    while True:
        w = _lambertw_real_arg(z, k)
        if a + w.real / tau > 0:
            count += 2
            k += 1
            if k > 10_000_000:  # pragma: no cover - cannot happen for finite input
                raise RuntimeError("scalar_unstable_count did not terminate")
        else:
            break
    return count


def scalar_critical_delays(a, b, m_max: int = 0):
    r"""Delays at which :math:`x' = a x + b x(t-\tau)` has a root on the imaginary axis.

    From :math:`i\omega = a + b e^{-i\omega\tau}`: :math:`\omega = \sqrt{b^2 - a^2}`
    (needs :math:`|b| > |a|`) and :math:`\omega\tau = \arccos(-a/b) + 2\pi m`.  Every such crossing
    is destabilising (``|G_1(i omega)| = 1/|i omega - a|`` decreases with omega).

    Parameters
    ----------
    a, b : float
        Coefficients.
    m_max : int
        Largest index m (>= 0).

    Returns
    -------
    taus : ndarray
        ``tau_m`` for ``m = 0..m_max`` (empty if ``|b| <= |a|``: no crossing at any delay; then the
        system is stable for every delay iff ``a + b < 0``).
    omega : float
        The crossing frequency (nan if there is none).

    Notes
    -----
    With ``a + b < 0`` and ``b < -|a|`` the system is stable exactly for ``tau < taus[0]`` —
    the critical delay ``tau_c = arccos(a/|b|)/sqrt(b^2 - a^2)``; for ``a = 0, b = -k`` this is
    Proposition 2, ``k tau_0 < pi/2``.

    Examples
    --------
    >>> import math
    >>> from delaystab.exact import scalar_critical_delays
    >>> taus, w = scalar_critical_delays(0.0, -1.0)
    >>> bool(abs(taus[0] - math.pi / 2) < 1e-15), float(w)
    (True, 1.0)
    """
    a = _real_scalar(a, "a")
    b = _real_scalar(b, "b")
    m_max = _nonneg_int(m_max, "m_max")
    if abs(b) <= abs(a):
        return np.zeros(0), float("nan")
    w = math.sqrt((b - a) * (b + a))
    theta = math.acos(max(-1.0, min(1.0, -a / b)))
    return (theta + 2 * np.pi * np.arange(m_max + 1)) / w, w


def _nonneg_int(m, name, hi=_checks.MAX_BRANCHES, limit="MAX_BRANCHES"):
    """A non-negative int up to ``hi`` (default ``_checks.MAX_BRANCHES``: the size of what is
    listed, so that a huge value is refused instead of exhausting memory)."""
    if isinstance(m, (bool, np.bool_)) or not isinstance(m, Integral):
        raise TypeError(f"{name} must be a non-negative integer, got {m!r}")
    if m < 0:
        raise ValueError(f"{name} must be >= 0, got {m!r}")
    if m > hi:
        raise ValueError(f"{name} must be <= {hi} (_checks.{limit}), got {m!r}")
    return int(m)


