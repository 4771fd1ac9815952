r"""The critical delay: the smallest delay at which a system first loses stability.

``critical_delay(family, name, lo=, hi=)`` walks the delay ``name`` up from ``lo``: the count of
unstable roots changes only where a root crosses the imaginary axis, det Delta(i omega; tau) = 0.

* **Closed form.**  When the delay enters the family only as the delay of its delayed terms (the
  matrices do not depend on it) and no other delay is present, det Delta(s) = p0(s) + p1(s) e^{-s tau}
  exactly (read off the family's quasi-polynomial at three delays and checked equal there).  That
  is the delayed loop 1 + G1(s) e^{-s tau} = 0 with G1 = p1/p0, so
  ``delaystab.exact.loop_crossing_delays`` gives every crossing (omega > 0 with |G1(i omega)| = 1,
  tau_m = (arg(-G1(i omega)) + 2 pi m)/omega) with its direction sign Re dlambda/dtau, and
  ``exact.loop_unstable_count`` the count at ``lo``.  This covers the loop gain form of eqs. (10),
  (18) (1 + k G1 e^{-s tau0}) and the valve-state delay of (22).
* **Continuation** otherwise: the rightmost roots on a grid of 64 delays (collocation and Newton
  polish), the first sign change of the spectral abscissa bracketed (bisection), and the crossing
  solved exactly by Newton on det Delta(i omega; tau) / S = 0 in (tau, omega) (on det Delta(0) in
  tau for a real root).  An unstable interval shorter than one sampling step can be missed.

With ``certify=True`` the counts just below and just above the critical delay (and at ``lo``) are
proven by ``certify.count_roots``: 0, 0 and > 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _checks, exact
from .._json import jsonable
from .._linalg import balance_scaling, blas_single, hadamard_scale
from ..certify import count_roots
from ._family import _close, _Family, arrays_of
from ._tracking import colloc_cells, choose_N

__all__ = ["critical_delay", "CriticalDelay"]

_SAMPLES = 64       # delays sampled by the continuation
_EPS_CERT = 1e-7    # relative offset of the certified counts on both sides of the critical delay


@dataclass
class CriticalDelay:
    """The delay at which a system first loses stability.

    Parameters
    ----------
    value : float or None
        The critical delay (s): the smallest delay in (lo, hi] at which a root crosses into the
        right half-plane while the system is stable below it; None if the system stays stable on
        (lo, hi] or is unstable already at ``lo``.
    omega : float or None
        The crossing frequency (rad/s): the root i omega on the axis at ``value``.
    direction : int or None
        sign Re dlambda/dtau at the crossing (+1: the pair moves into the right half-plane).
    certified : bool
        The counts at ``lo`` (0), just below ``value`` (0) and just above it (> 0) are proven by the
        argument principle (``certify.count_roots``); False when not asked for (``certify=False``)
        or not provable, with the reason in ``message``.
    name : str
        The delay parameter.
    lo, hi : float
        The delay range searched.
    method : str
        ``'closed form'`` (:mod:`delaystab.exact`) or ``'continuation'``.
    stable_at_lo : bool or None
        The system is stable at ``lo``.
    n_unstable_at_lo : int or None
        Its number of unstable roots at ``lo``.
    crossings : list of dict
        Every crossing found in (lo, hi] in order of delay: ``{"tau", "omega", "direction"}``.
    message : str
        Notes (why uncertified, why no value).

    Examples
    --------
    The primary model x'(t) = -k x(t - tau) loses stability at k tau = pi/2 (Proposition 2):

    >>> import delaystab as ds
    >>> from delaystab.charts import critical_delay
    >>> cd = critical_delay(lambda k, tau: ds.LinearDDE([[0.0]], [(tau, [[-k]])]), "tau",
    ...                     hi=5.0, fixed={"k": 2.0})
    >>> round(cd.value, 12), round(cd.omega, 12), cd.direction, cd.method
    (0.785398163397, 2.0, 1, 'closed form')
    """

    value: float | None
    omega: float | None
    direction: int | None
    certified: bool
    name: str
    lo: float
    hi: float
    method: str
    stable_at_lo: bool | None
    n_unstable_at_lo: int | None = None
    crossings: list = field(default_factory=list)
    message: str = ""

    def to_dict(self) -> dict:
        """A JSON-able dict (:func:`delaystab._json.jsonable`).

        Returns
        -------
        dict
        """
        return jsonable(self.__dict__)


def critical_delay(family, name="tau0", *, lo=0.0, hi=None, fixed=None, certify=False) -> CriticalDelay:
    r"""The delay at which the system first loses stability, from its exact crossing structure.

    Parameters
    ----------
    family : callable or delaystab model
        ``family(**{name: tau, **fixed}) -> LinearDDE``, or a model of ``delaystab.models`` (its
        ``linear_dde`` is called).
    name : str
        The delay parameter (a model's own loop delay is ``"tau0"``; an alias of a model's
        parameter works too, e.g. ``"tau"`` of the primary models, tau0 = tau + alpha tauSV of (8)).
    lo : float
        Lower end of the delay range (>= 0), where the search starts.
    hi : float, optional
        Upper end (> lo).  Default for a model: 10 times its own value of ``name``.
    fixed : dict, optional
        Other parameters of the family, passed through as given (e.g. ``{"k": 20.0}``,
        ``{"form": "reduced"}``).
    certify : bool
        Prove the counts at ``lo`` and on both sides of the critical delay with the argument
        principle (about 0.1 s more); without it a closed-form result takes a few milliseconds.

    Returns
    -------
    CriticalDelay
        ``.value`` (s, None when no crossing destabilises the system in (lo, hi]), ``.omega``,
        ``.direction``, ``.certified``, the crossings found and the method.

    Raises
    ------
    TypeError, ValueError
        A bad argument (named), a name that is not a parameter of the family, or a family that
        raises at ``hi`` or does not return a linear delay system.

    Examples
    --------
    >>> import delaystab as ds
    >>> from delaystab.charts import critical_delay
    >>> cd = critical_delay(ds.models.get("ehs-primary"), hi=0.2)
    >>> k = ds.models.get("ehs-primary").parameters["k"]
    >>> bool(abs(cd.value * k - 3.141592653589793 / 2) < 1e-12)
    True
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"name must be the name of the delay parameter, got {name!r}")
    if fixed is not None and not isinstance(fixed, dict):
        raise TypeError(f"fixed must be a dict of parameter values, got {type(fixed).__name__}")
    fam = _Family(family, name, None, fixed)
    fam.validate_names()
    lo = _checks.nonnegative(lo, "lo")
    if hi is None:
        nominal = fam.nominal()
        if nominal is None or not nominal[0] > 0:
            raise ValueError(f"hi is required (the family has no nominal value of {name!r} to scale)")
        hi = 10.0 * nominal[0]
    hi = _checks.real(hi, "hi", lo=lo, lo_open=True)
    certify = _checks.flag(certify, "certify")
    try:
        fam(hi)
    except Exception as exc:  # noqa: BLE001 - user code: say where
        raise ValueError(f"the family {fam.label} raised at {name} = hi = {hi:g}: "
                         f"{type(exc).__name__}: {exc}") from exc
    with blas_single():
        G1 = _delay_loop(fam, lo, hi)
        res = _closed_form(fam, G1, lo, hi) if G1 is not None else _continuation(fam, lo, hi)
        if certify:
            _certify(fam, res)
        elif res.value is not None:
            res.message = (res.message + " " if res.message else "") + "not certified (certify=False)"
    return res


# ---------------------------------------------------------------------------------------------
# Closed form: det Delta = p0(s) + p1(s) e^{-s tau}
# ---------------------------------------------------------------------------------------------
def _delay_loop(fam, lo, hi):
    """G1 = (p1, p0) when det Delta(s; tau) = p0(s) + p1(s) e^{-s tau} on [lo, hi], else None.

    Checked on the family at three delays: one delayed term, at the delay tau itself, with the
    same matrices at all three; p0, p1 then come from one exact expansion of det Delta."""
    systems = [fam(lo + f * (hi - lo)) for f in (0.31, 0.67, 1.0)]
    for t, d in zip((lo + f * (hi - lo) for f in (0.31, 0.67, 1.0)), systems):
        if len(d.delays) != 1 or not _close(d.delays[0][0], t, 1e-14):
            return None
    ref = systems[0]
    if not all(_close(d.A0, ref.A0, 1e-14) and _close(d.delays[0][1], ref.delays[0][1], 1e-14) for d in systems[1:]):
        return None
    try:
        q = ref.quasipolynomial()
    except ValueError:  # too many states to expand det Delta
        return None
    t = ref.delays[0][0]
    terms = {float(h): np.trim_zeros(np.asarray(c, float), "f") for h, c in q.terms}
    if set(terms) != {0.0, float(t)}:
        return None
    p1, p0 = terms[float(t)], terms[0.0]
    if not len(p1) or len(p1) >= len(p0):  # no delayed term, or not retarded
        return None
    return p1, p0


def _closed_form(fam, G1, lo, hi):
    n_lo = exact.loop_unstable_count(G1, 1.0, lo)
    cross = [c for c in exact.loop_crossing_delays(G1, 1.0, hi) if c.tau > lo]
    return _first(fam.xname, lo, hi, "closed form", n_lo,
                  [(c.tau, c.omega, c.direction) for c in cross])


def _first(name, lo, hi, method, n_lo, crossings):
    """The result from the count at lo and the crossings (tau, omega, direction) in order."""
    crossings = sorted(crossings)
    out = CriticalDelay(None, None, None, False, name, lo, hi, method, n_lo == 0, n_lo,
                        [dict(tau=float(t), omega=float(w), direction=int(d)) for t, w, d in crossings])
    if n_lo != 0:
        out.message = f"unstable already at {name} = {lo:g} ({n_lo} roots in the right half-plane)"
        return out
    n = 0
    for t, w, d in crossings:
        n += 2 * d
        if n > 0:
            out.value, out.omega, out.direction = float(t), float(w), int(d)
            return out
    out.message = f"stable on ({lo:g}, {hi:g}]: no destabilising crossing"
    return out


# ---------------------------------------------------------------------------------------------
# Continuation: sampled rightmost roots, the crossing solved in (tau, omega)
# ---------------------------------------------------------------------------------------------
def _rightmost(dde, N, M=4):
    A0, taus, As = arrays_of(dde, max(1, len(dde.delays)))
    roots = colloc_cells(A0[None], taus[None], As[None], [0], N, M, extra=2 * M)[0]
    roots = roots[np.isfinite(roots)]
    return roots[np.argsort(-roots.real)]


def _G(fam, t, w, bal):
    try:
        dde = fam(t)
    except Exception:  # noqa: BLE001 - user code: a Newton step left the family's domain
        return complex(np.nan, np.nan)
    s = 1j * w
    return complex(np.linalg.det(dde.characteristic_matrix(s))) / hadamard_scale(dde, s, bal)


def _crossing(fam, t0, w0, bal, scale_t, scale_w):
    """Newton on Re, Im det Delta(i omega; tau) / S = 0 in (tau, omega); None without convergence."""
    z = np.array([t0, w0], float)
    for _ in range(30):
        g = _G(fam, z[0], z[1], bal)
        ht, hw = 1e-7 * scale_t, 1e-7 * scale_w
        gt = (_G(fam, z[0] + ht, z[1], bal) - _G(fam, z[0] - ht, z[1], bal)) / (2 * ht)
        gw = (_G(fam, z[0], z[1] + hw, bal) - _G(fam, z[0], z[1] - hw, bal)) / (2 * hw)
        J = np.array([[gt.real, gw.real], [gt.imag, gw.imag]])
        try:
            dz = np.linalg.solve(J, [-g.real, -g.imag])
        except np.linalg.LinAlgError:
            return None
        z += dz
        if not np.all(np.isfinite(z)):
            return None
        if abs(dz[0]) <= 1e-14 * abs(z[0]) and abs(dz[1]) <= 1e-13 * abs(z[1]):
            return z if abs(_G(fam, z[0], z[1], bal)) <= 1e-10 else None
    return None


def _static_crossing(fam, a, b, bal):
    """(tau, 0) with det Delta(0; tau) = 0 in [a, b] (brentq), or None without a sign change."""
    from scipy.optimize import brentq
    fa, fb = _G(fam, a, 0.0, bal).real, _G(fam, b, 0.0, bal).real
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
        return None
    return np.array([brentq(lambda t: _G(fam, t, 0.0, bal).real, a, b, xtol=1e-15 * b, rtol=1e-15), 0.0])


def _continuation(fam, lo, hi):
    t0 = lo if lo > 0 else hi / _SAMPLES
    taus = np.linspace(t0, hi, _SAMPLES + (1 if lo > 0 else 0))
    probes = [fam(t) for t in (taus[0], taus[len(taus) // 2], taus[-1])]
    N = choose_N(probes, 4)
    bal = balance_scaling(probes[-1].matrices)
    prev = None
    crossings = []
    n_lo = None
    for t in taus:
        r = _rightmost(fam(t), N)
        nu = int(np.sum(np.where(np.abs(r.imag) > 0, 2, 1)[r.real > 0]))
        if n_lo is None:
            n_lo = nu
        if prev is not None and prev[1] <= 0 < r[0].real:
            # bisect the bracket on the sign of the abscissa, then solve the crossing exactly
            a, b, rb = prev[0], t, r
            for _ in range(12):
                c = 0.5 * (a + b)
                rc = _rightmost(fam(c), N)
                if rc[0].real > 0:
                    b, rb = c, rc
                else:
                    a = c
            if rb[0].imag == 0:  # a real root through s = 0: det Delta(0; tau) changes sign
                z = _static_crossing(fam, a, b, bal)
            else:
                z = _crossing(fam, 0.5 * (a + b), abs(rb[0].imag), bal, hi, max(abs(rb[0]), 1.0))
            if z is not None:
                crossings.append((float(z[0]), float(abs(z[1])), 1))
            break
        prev = (t, float(r[0].real))
    out = _first(fam.xname, lo, hi, "continuation", n_lo, crossings)
    if n_lo == 0 and not crossings and prev is not None and prev[0] < hi:
        out.message = "the crossing could not be solved on det Delta(i omega; tau) = 0"
    return out


# ---------------------------------------------------------------------------------------------
# Certificate
# ---------------------------------------------------------------------------------------------
def _certify(fam, res):
    """Prove the counts at lo (0, when lo > 0), just below the critical delay (0) and just above
    it (> 0).  Between lo and the value, that no crossing was missed rests on the crossing
    enumeration (polynomial roots for the closed form), which is not a proof."""
    if res.value is None:
        res.message = (res.message + "; " if res.message else "") + "no critical delay to certify"
        return
    try:
        counts = [count_roots(fam(t), 0.0) for t in
                  ([res.lo] if res.lo > 0 else []) + [res.value * (1 - _EPS_CERT), res.value * (1 + _EPS_CERT)]]
    except ValueError as exc:  # a size limit of the certificate
        res.message = f"not certified: {exc}"
        return
    ok = all(c.certified and c.on_boundary == 0 for c in counts)
    consistent = all(int(c) == 0 for c in counts[:-1]) and int(counts[-1]) > 0
    res.certified = bool(ok and consistent)
    if not ok:
        res.message = "a count could not be certified: " + "; ".join(c.message for c in counts if not c.certified)
    elif not consistent:
        res.message = f"certified counts {[int(c) for c in counts]} disagree with the crossing structure"
    else:
        res.message = (f"proven: 0 unstable roots at {res.name} = value (1 - {_EPS_CERT:g}), "
                       f"{int(counts[-1])} at value (1 + {_EPS_CERT:g})")
