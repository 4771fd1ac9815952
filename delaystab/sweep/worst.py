r"""Worst cases over the parameter box and sensitivities of the critical delay.

``worst_case(model_or_family, result)`` climbs the spectral abscissa from the worst samples of a
sweep with a bounded quasi-Newton method (L-BFGS-B in the unit box of the parameters; value and
forward-difference gradient of every iterate computed as one batch of the sweep's evaluator) and
reports the optimum with its certified ``spectrum``.

``critical_delay_sensitivity(model_or_family, at)`` takes the critical delay tau_c and its crossing
frequency from :func:`delaystab.charts.critical_delay` and gives d tau_c / d p for every parameter p:
at the crossing s = i omega of det Delta(s; p, tau) = 0 the two real equations
F(omega, tau; p) = (Re, Im) det Delta(i omega; p, tau) = 0 define omega(p) and tau_c(p), and the
implicit function theorem gives

    [Re F_omega  Re F_tau] [d omega / dp]      [Re F_p]
    [Im F_omega  Im F_tau] [d tau   / dp]  = - [Im F_p],       F_omega = i f'(i omega),

with f' the exact derivative of the characteristic quasi-polynomial and F_tau, F_p central
differences of det Delta through the family (any model: the delay may enter several matrices).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .. import _checks
from .._json import jsonable
from ..charts import critical_delay
from ..spectrum import spectrum
from ._evaluate import evaluate_points, reference_roots
from ._sweep import _family

__all__ = ["worst_case", "WorstCase", "critical_delay_sensitivity", "DelaySensitivity"]


@dataclass
class WorstCase:
    """The largest spectral abscissa found over the parameter box (:func:`worst_case`).

    Parameters
    ----------
    parameters : dict
        ``{name: value}`` at the optimum.
    abscissa : float
        Its spectral abscissa (from ``spectrum``).
    spectrum : Spectrum
        The certified spectrum at the optimum.
    certified : bool
        ``spectrum.certified``.
    box : dict
        ``{name: (lo, hi)}`` searched.
    starts : list of dict
        Per start: ``parameters``, ``abscissa`` (start), ``final`` (abscissa reached),
        ``iterations``, ``success``, ``message``.
    sample_abscissa : float
        The worst sampled abscissa (the best start).

    Examples
    --------
    >>> from scipy.stats import uniform
    >>> from delaystab import models
    >>> from delaystab.sweep import sweep, worst_case
    >>> primary = models.get("ehs-primary")
    >>> r = sweep(primary, {"k": uniform(16, 4), "tau0": uniform(0.05, 0.07)}, 300, seed=2)
    >>> w = worst_case(primary, r, n_starts=1)
    >>> w.box["k"], w.certified, w.stable, w.abscissa >= w.sample_abscissa
    ((16.0, 20.0), True, False, True)
    """

    parameters: dict
    abscissa: float
    spectrum: object
    certified: bool
    box: dict
    starts: list = field(default_factory=list)
    sample_abscissa: float = math.nan

    @property
    def stable(self) -> bool:
        """Whether even the worst case is stable."""
        return bool(self.spectrum.stable)

    def to_dict(self) -> dict:
        """JSON-ready dict (the spectrum through its own ``to_dict``).

        Returns
        -------
        dict
        """
        return jsonable({"parameters": self.parameters, "abscissa": self.abscissa,
                         "stable": self.stable, "certified": self.certified, "box": self.box,
                         "sample_abscissa": self.sample_abscissa, "starts": self.starts,
                         "spectrum": self.spectrum.to_dict()})

    def plot(self, **kwargs):
        """The certified spectrum at the worst case (``Spectrum.plot``).

        Parameters
        ----------
        **kwargs
            Passed to ``Spectrum.plot``.

        Returns
        -------
        PlotResult
        """
        return self.spectrum.plot(**kwargs)


def _box(result, bounds, names):
    box = dict(result.box) if result is not None else {}
    if bounds is not None:
        if not isinstance(bounds, dict):
            raise TypeError(f"bounds must be a dict {{name: (lo, hi)}}, got {type(bounds).__name__}")
        for k, v in bounds.items():
            if k not in names:
                raise ValueError(f"bounds: {k!r} is not a swept parameter ({', '.join(names)})")
            lo = _checks.real(v[0], f"bounds[{k!r}][0]")
            hi = _checks.real(v[1], f"bounds[{k!r}][1]", lo=lo)
            box[k] = (lo, hi)
    lo = np.array([box[k][0] for k in names], float)
    hi = np.array([box[k][1] for k in names], float)
    return lo, hi


def worst_case(model_or_family, result, *, n_starts: int = 3, bounds=None, maxiter: int = 40):
    """Largest spectral abscissa over the parameter box, from the worst samples of a sweep.

    Parameters
    ----------
    model_or_family : model, str or callable
        What was swept (as given to :func:`~delaystab.sweep.sweep`).
    result : SweepResult
        The sweep: its worst samples are the starting points, its box (support of each
        distribution, or its 0.1 %/99.9 % quantiles) the search region, its ``fixed`` arguments
        are reused.
    n_starts : int
        Number of starting points (the worst distinct samples).
    bounds : dict, optional
        ``{name: (lo, hi)}`` replacing the sweep's box for those parameters.
    maxiter : int
        L-BFGS-B iterations per start.

    Returns
    -------
    WorstCase
        The optimum with its certified spectrum; ``starts`` says what each start reached.

    Raises
    ------
    ValueError
        The sweep has no valid sample, or bad bounds.

    Examples
    --------
    >>> import scipy.stats as st
    >>> import delaystab as ds
    >>> from delaystab.sweep import sweep, worst_case
    >>> m = ds.models.get("ehs-primary")
    >>> r = sweep(m, {"tau0": st.uniform(0.05, 0.07)}, 200)
    >>> w = worst_case(m, r)
    >>> round(w.parameters["tau0"], 6)         # the abscissa grows with the delay: the box's end
    0.12
    """
    n_starts = _checks.integer(n_starts, "n_starts", lo=1, hi=50)
    maxiter = _checks.integer(maxiter, "maxiter", lo=1, hi=10_000)
    family, _ = _family(model_or_family)
    names = tuple(result.names)
    lo, hi = _box(result, bounds, names)
    starts = result.worst_samples(n_starts)
    if not starts:
        raise ValueError("the sweep has no valid sample to start from")
    X0 = np.array([[result.parameters[k][i] for k in names] for i in starts])
    X0 = np.clip(X0, lo, hi)
    refs = reference_roots(family, result.fixed, names, X0, lo, hi)
    width = np.where(hi > lo, hi - lo, 1.0)
    d = len(names)
    h = 1e-6
    fixed = result.fixed

    def value_grad(u):
        u = np.clip(u, 0.0, 1.0)
        steps = np.where(u + h <= 1.0, h, -h)
        U = np.vstack([u] + [u + np.eye(d)[j] * steps[j] for j in range(d)])
        out = evaluate_points(family, fixed, names, lo + U * width, refs)
        a = out["abscissa"]
        if not np.isfinite(a[0]):
            return 1e30, np.zeros(d)
        g = np.where(np.isfinite(a[1:]), (a[1:] - a[0]) / steps, 0.0)
        return -float(a[0]), -g

    runs = []
    for x0 in X0:
        u0 = (x0 - lo) / width
        f0 = -value_grad(u0)[0]
        res = minimize(value_grad, u0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                       options={"maxiter": maxiter})
        u = np.clip(res.x, 0.0, 1.0)
        fa = -value_grad(u)[0]
        if fa < f0:  # never report a worse point than the start
            u, fa = u0, f0
        runs.append({"parameters": {k: float(v) for k, v in zip(names, lo + u * width)},
                     "start": {k: float(v) for k, v in zip(names, x0)}, "abscissa": f0,
                     "final": fa, "iterations": int(res.nit), "success": bool(res.success),
                     "message": str(res.message)})
    best = max(runs, key=lambda r: r["final"])
    kw = dict(fixed)
    kw.update(best["parameters"])
    sp = spectrum(family(**kw))
    return WorstCase(parameters=best["parameters"], abscissa=float(sp.abscissa), spectrum=sp,
                     certified=bool(sp.certified),
                     box={k: (float(lo[j]), float(hi[j])) for j, k in enumerate(names)},
                     starts=runs, sample_abscissa=float(result.abscissa[starts[0]]))


@dataclass
class DelaySensitivity:
    """Critical delay at a parameter point and its derivative with respect to each parameter
    (:func:`critical_delay_sensitivity`).

    Parameters
    ----------
    delay : str
        The delay parameter (``"tau0"``).
    value : float or None
        The smallest delay in (lo, hi] at which the loop loses stability (s), from
        :func:`delaystab.charts.critical_delay`; None when it is stable over the whole range (or
        unstable at ``lo``, see ``message``).  With ``crossing=`` given: that crossing's delay.
    omega : float
        Crossing frequency (rad/s; 0 for a real root crossing at s = 0).
    direction : int or None
        sign Re d lambda / d tau at the crossing (+1: into the right half-plane).
    derivatives : dict
        ``{name: d tau_c / d p}`` (s per unit of p).
    elasticities : dict
        ``{name: (p / tau_c) d tau_c / d p}``: the relative change of the critical delay per
        relative change of the parameter.
    parameters : dict
        The point.
    certified : bool
        ``critical_delay``'s certificate: the counts at ``lo`` (0), just below (0) and just above
        the critical delay (> 0) are proven.
    method : str
        How ``critical_delay`` found it (``'closed form'`` or ``'continuation'``), or
        ``'given crossing'``.
    message : str
        Why ``value`` is None, else empty.

    Examples
    --------
    >>> import delaystab as ds
    >>> from delaystab.sweep import critical_delay_sensitivity
    >>> r = critical_delay_sensitivity(ds.models.get("ehs-primary"), names=["k"])
    >>> r.method, r.certified, round(r.omega, 4)       # the pair crosses at s = i k (Prop. 2)
    ('closed form', True, 17.8076)
    """

    delay: str
    value: float | None
    omega: float
    direction: int | None
    derivatives: dict
    elasticities: dict
    parameters: dict
    certified: bool
    method: str = ""
    message: str = ""

    def to_dict(self) -> dict:
        """JSON-ready dict.

        Returns
        -------
        dict
        """
        return jsonable(self.__dict__)

    def plot(self, **kwargs):
        """Bar chart of the elasticities.

        Parameters
        ----------
        **kwargs
            Passed to :func:`delaystab.plotting.sweep.plot_sensitivity`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.sweep import plot_sensitivity
        return plot_sensitivity(self, **kwargs)


def _jacobian(family, fixed, point, delay, tau, omega, rel_step=1e-7):
    """J = [[Re F_omega, Re F_tau], [Im F_omega, Im F_tau]] and F at (omega, tau)."""
    s = 1j * omega
    base = {**point, delay: tau}
    dde = family(**{**fixed, **base})
    F = complex(dde.characteristic_function(s))
    F_w = 1j * complex(dde.characteristic_function_derivative(s))
    ht = rel_step * tau
    F_t = (_char(family, fixed, {**base, delay: tau + ht}, s)
           - _char(family, fixed, {**base, delay: tau - ht}, s)) / (2 * ht)
    return np.array([[F_w.real, F_t.real], [F_w.imag, F_t.imag]]), F


def _char(family, fixed, kw, s):
    return complex(family(**{**fixed, **kw}).characteristic_function(s))


def _polish_crossing(family, fixed, point, delay, tau, omega, rel_step):
    """Newton on (Re, Im) det Delta(i omega; tau) = 0 in (omega, tau) from a given crossing."""
    for _ in range(12):
        J, F = _jacobian(family, fixed, point, delay, tau, omega, rel_step * 0.1)
        d_omega, d_tau = np.linalg.solve(J, -np.array([F.real, F.imag]))
        omega, tau = omega + d_omega, tau + d_tau
        if abs(d_tau) <= 1e-13 * abs(tau) and abs(d_omega) <= 1e-13 * max(abs(omega), 1.0):
            return float(tau), float(omega), True
    return float(tau), float(omega), False


def _derivatives(family, fixed, point, delay, tau, omega, names, rel_step):
    """d tau / d p at a crossing (tau, omega) by the implicit function theorem on (Re, Im)
    det Delta(i omega; tau, p) = 0, and sign Re d lambda / d tau there."""
    base = {**point, delay: tau}
    s = 1j * omega
    J, _ = _jacobian(family, fixed, point, delay, tau, omega, rel_step)
    F_t = complex(J[0, 1], J[1, 1])
    F_s = complex(J[0, 0], J[1, 0]) / 1j            # dF/ds = (dF/d omega) / i on the axis
    direction = int(np.sign((-F_t / F_s).real)) if F_s != 0 else None
    derivs = {}
    for k in names:
        h = rel_step * max(abs(point[k]), 1e-300) if point[k] != 0 else rel_step
        try:
            F_p = (_char(family, fixed, {**base, k: point[k] + h}, s)
                   - _char(family, fixed, {**base, k: point[k] - h}, s)) / (2 * h)
        except ValueError:   # outside the parameter's range on one side: one-sided
            F_p = (_char(family, fixed, {**base, k: point[k] + h}, s)
                   - _char(family, fixed, base, s)) / h
        if omega == 0.0:      # real crossing: one real equation in tau
            derivs[k] = -F_p.real / F_t.real
        else:
            derivs[k] = float(np.linalg.solve(J, -np.array([F_p.real, F_p.imag]))[1])
    return derivs, direction


def critical_delay_sensitivity(model_or_family, at=None, *, delay: str = "tau0", names=None,
                               lo: float = 0.0, hi=None, fixed=None, rel_step: float = 1e-6,
                               crossing=None):
    r"""The critical delay at a parameter point and d tau_c / d p for each parameter p.

    Parameters
    ----------
    model_or_family : model, str or callable
    at : dict, optional
        The parameter point (default: the model's parameters; required for a plain family).
    delay : str
        The delay parameter whose critical value is sought.
    names : sequence of str, optional
        Parameters to differentiate (default: every numeric parameter of ``at`` but ``delay``).
    lo, hi : float
        Delay range scanned for the first loss of stability (default hi: 4 x the point's delay,
        at least 0.1 s).
    fixed : dict, optional
        Non-swept keyword arguments of the family (e.g. ``{"form": "reduced"}``).
    rel_step : float
        Relative step of the central differences of det Delta in each parameter.
    crossing : (float, float), optional
        ``(tau, omega)`` of a crossing to differentiate instead of searching for the first loss
        of stability above ``lo``: e.g. the lower end of a stable window of the delay, where a
        root pair returns to the left half-plane as the delay grows (``direction`` -1).  It is
        polished by Newton on the crossing equations (it must stay within 1 % of the given
        delay); the result is not certified here
        (``certified`` False, ``method`` ``'given crossing'``).

    Returns
    -------
    DelaySensitivity
        ``value`` None (and empty derivatives) when the loop does not lose stability in range.

    Raises
    ------
    ValueError
        Bad arguments, or a family that refuses the point.

    Examples
    --------
    >>> import math, delaystab as ds
    >>> from delaystab.sweep import critical_delay_sensitivity
    >>> r = critical_delay_sensitivity(ds.models.get("ehs-primary"), names=["k"])
    >>> k = ds.models.get("ehs-primary").parameters["k"]
    >>> abs(r.value - math.pi / (2 * k)) < 1e-12, round(r.elasticities["k"], 9)
    (True, -1.0)
    """
    family, model = _family(model_or_family)
    if at is None:
        if model is None:
            raise ValueError("at: give the parameter point of a plain family")
        at = dict(model.parameters)
    if not isinstance(at, dict):
        raise TypeError(f"at must be a dict of parameter values, got {type(at).__name__}")
    fixed = dict(fixed or {})
    point = {k: _checks.real(v, f"at[{k!r}]") for k, v in at.items()
             if k != delay and not isinstance(v, (str, bool))}
    if delay not in at and (model is None or delay not in model.parameters):
        raise ValueError(f"delay: {delay!r} is not a parameter of the point")
    tau_at = float(at.get(delay, model.parameters[delay] if model is not None else 0.0))
    lo = _checks.nonnegative(lo, "lo")
    hi = max(4.0 * tau_at, 0.1) if hi is None else _checks.real(hi, "hi", lo=lo, lo_open=True)
    rel_step = _checks.real(rel_step, "rel_step", lo=1e-12, hi=1e-2)
    names = [k for k in point] if names is None else list(names)
    for k in names:
        if k not in point:
            raise ValueError(f"names: {k!r} is not a numeric parameter of the point "
                             f"({', '.join(point)})")
    if crossing is not None:
        tau_x = _checks.positive(crossing[0], "crossing[0] (tau)")
        omega_x = _checks.nonnegative(crossing[1], "crossing[1] (omega)")
        value, omega, ok = _polish_crossing(family, fixed, point, delay, tau_x, omega_x, rel_step)
        if not (ok and abs(value - tau_x) <= 1e-2 * tau_x and omega >= 0):
            raise ValueError(f"crossing: no crossing of the imaginary axis within 1 % of tau = "
                             f"{tau_x:g}, omega = {omega_x:g} (Newton went to tau = {value:g}, "
                             f"omega = {omega:g})")
        certified, method, message, direction = False, "given crossing", "", None
    else:
        cd = critical_delay(model if model is not None else family, delay, lo=lo, hi=hi,
                            fixed={**point, **fixed}, certify=True)
        value = cd.value
        omega = float(cd.omega) if cd.omega is not None else math.nan
        certified, method, message, direction = (bool(cd.certified), cd.method, cd.message,
                                                 cd.direction)
    derivs, elast = {}, {}
    if value is not None:
        derivs, sign = _derivatives(family, fixed, point, delay, value, omega, names, rel_step)
        direction = sign if direction is None else direction
        elast = {k: d * point[k] / value for k, d in derivs.items()}
    return DelaySensitivity(delay=delay, value=value, omega=omega, direction=direction,
                            derivatives=derivs, elasticities=elast,
                            parameters={**point, delay: tau_at}, certified=certified,
                            method=method, message=message)
