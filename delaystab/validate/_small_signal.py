"""Nonlinear model against its linearisation: a small reference step, both responses compared.

The nonlinear run starts on the model's operating point, which may move (steady sliding at v0 in
``ehs-two-delays``: x1 = x1_0 + v0 t); its deviation is taken from that reference trajectory
(``NonlinearDDE.meta['history']``, valid for all t), not from the constant x(0), so that the
comparison measures the linearisation and not the ramp (the artefact "relative difference 7.1" =
v0 t_end / step).  The difference of the two responses is second order in the step, so a correct
linearisation shows a relative difference that falls in proportion to the step.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _checks
from .._json import jsonable
from ..simulate import SimulationResult, simulate, step_input

__all__ = ["SmallSignalComparison", "compare_small_signal", "SmallSignalCheck", "check_small_signal",
           "reference_trajectory", "operating_point_residual"]

SMALL_SIGNAL_TOL = 0.05   # relative difference at the smaller step
_FALL = 0.3               # 10x smaller step: the difference must fall at least ~3x (10x if quadratic)
_NOISE = 1e-3             # below this the difference is integration noise, whatever its trend
_DRIFT = 1e-6             # the operating point left alone moves by less than this (relative)


def reference_trajectory(system):
    """t -> the operating-point trajectory of a ``NonlinearDDE`` (its ``meta['history']`` when
    callable: a moving operating point; else the constant ``x0``)."""
    h = (system.meta or {}).get("history")
    if callable(h):
        return lambda t: np.asarray(h(t), dtype=float)
    x0 = np.asarray(system.x0, dtype=float)
    return lambda t: x0


def _forcing(model, ov, step, n):
    """u(t) = sum_j b_j r(t - d_j) of ``model.reference_input`` for a step r of size ``step``."""
    forcing = [(float(d), np.asarray(b, dtype=float)) for d, b in model.reference_input(**ov)]

    def u(t):
        out = np.zeros(n)
        for d, b in forcing:
            if t - d >= 0.0:
                out = out + b * step
        return out

    u.discontinuities = tuple(sorted({d for d, _ in forcing}))
    return u


@dataclass
class SmallSignalComparison:
    """Nonlinear response to a small reference step against the linearised model.

    Parameters
    ----------
    step : float
        Reference step (the model's input units).
    t : ndarray
        Sample times (s).
    nonlinear_deviation : (n, m) ndarray
        Nonlinear state minus the operating-point trajectory.
    linear_response : (n, m) ndarray
        The linearisation's response to the same step.
    max_error : (n,) ndarray
        max_t |deviation - linear| per state.
    relative_error : (n,) ndarray
        max_error / max_t |linear| per state (nan where the linear response is 0).
    max_relative_error : float
        Over the states the response moves (|linear| > 1e-9 of its largest scaled state).
    state_names : tuple of str
        The states.
    nonlinear, linear : SimulationResult
        The two runs.
    units : dict, optional
        {state name: unit} for plots.
    """

    step: float
    t: np.ndarray
    nonlinear_deviation: np.ndarray
    linear_response: np.ndarray
    max_error: np.ndarray
    relative_error: np.ndarray
    max_relative_error: float
    state_names: tuple
    nonlinear: SimulationResult = field(repr=False)
    linear: SimulationResult = field(repr=False)
    units: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """Plain JSON-able data (``delaystab._json`` rules), without the runs themselves.

        Returns
        -------
        dict
        """
        return jsonable({"step": self.step, "state_names": list(self.state_names), "max_error": self.max_error,
                         "relative_error": self.relative_error, "max_relative_error": self.max_relative_error})

    def plot(self, states=None):
        """Nonlinear deviation against the linearised response, one panel per state.

        Parameters
        ----------
        states : sequence of str or int, optional

        Returns
        -------
        delaystab.plotting._result.PlotResult
        """
        from ..plotting.simulation import plot_small_signal
        return plot_small_signal(self, states=states)


def compare_small_signal(model, step, t_end, *, parameters=None, n_samples=501, rtol=1e-9, method="Radau",
                         atol_scale=1e-3) -> SmallSignalComparison:
    """Step the reference of ``model`` by ``step`` and compare with its linearisation.

    The nonlinear run is ``simulate(model, t_end, input=step_input(step))`` from the operating
    point; the linear one integrates ``model.linear_dde()`` from zero with the forcing
    sum_j b_j r(t - d_j) of ``model.reference_input()``.  The nonlinear deviation is taken from
    the operating-point trajectory (``reference_trajectory``).  Their difference is second order in
    the step, so ``relative_error`` shrinks in proportion to ``step``.

    Parameters
    ----------
    model : a model of ``delaystab.models``
        Any model with ``nonlinear_system`` and ``reference_input``.
    step : float
        Reference step (the model's input units), nonzero.
    t_end : float
        Length of both runs (s).
    parameters : dict, optional
        Overrides of the model's parameters.
    n_samples : int
        Output samples on [0, t_end].
    rtol, method : float, str
        Integration settings of both runs.
    atol_scale : float
        Absolute tolerances: ``rtol * atol_scale * x_scale * |step|`` for the linear run (its
        response is proportional to the step), ``rtol * atol_scale`` times each state's largest
        linear deviation for the nonlinear one, at least 1e3 ulps of the operating point (a
        pressure of 1e7 Pa is not known to 1e-11 Pa).

    Returns
    -------
    SmallSignalComparison

    Raises
    ------
    ValueError, TypeError
        A zero or non-finite step, t_end <= 0, or not a model.
    SimulationError
        A run failed.

    Examples
    --------
    >>> import delaystab as ds
    >>> from delaystab.validate import compare_small_signal
    >>> m = ds.models.get("ehs-primary")                 # linear: the two agree to the tolerances
    >>> compare_small_signal(m, 1e-3, 0.2, n_samples=51).max_relative_error < 1e-6
    True
    """
    if not _checks.is_model(model):
        raise TypeError(f"model must be a model of delaystab.models, got {type(model).__name__}")
    step = _checks.real(step, "step")
    if step == 0:
        raise ValueError("step must be nonzero")
    t_end = _checks.positive(t_end, "t_end")
    n_samples = _checks.integer(n_samples, "n_samples", lo=2)
    atol_scale = _checks.positive(atol_scale, "atol_scale")
    ov = dict(parameters or {})
    r = step_input(step)
    dde = model.linear_dde(**ov)
    nl_sys = model.nonlinear_system(reference=r, **ov)
    xs = np.asarray(nl_sys.x_scale if nl_sys.x_scale is not None else np.ones(dde.n), dtype=float)
    ref = reference_trajectory(nl_sys)
    tt = np.linspace(0.0, t_end, n_samples)
    x_ref = np.stack([ref(t) for t in tt], axis=1)
    # the linear response is homogeneous in the step: tolerances in proportion to it
    lin = simulate(dde, t_end, history=np.zeros(dde.n), input=_forcing(model, ov, step, dde.n), rtol=rtol,
                   atol=rtol * xs * abs(step) * atol_scale, method=method, t_eval=tt)
    # the nonlinear one: a fraction of each state's deviation, not below the rounding noise of the
    # operating point (1e3 ulps: a pressure of 1e7 Pa is not known to 1e-11 Pa)
    mag = np.max(np.abs(lin.x), axis=1)
    dev_scale = np.where(mag > 0, mag, xs * abs(step))
    floor = 1e3 * np.finfo(float).eps * np.max(np.abs(x_ref), axis=1)
    atol = np.maximum(rtol * atol_scale * dev_scale, floor)
    nl = simulate(model, t_end, input=r, parameters=ov, rtol=rtol, atol=atol, method=method, t_eval=tt)
    dev = nl.x - x_ref
    err = np.max(np.abs(dev - lin.x), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        relerr = np.where(mag > 0, err / mag, np.nan)
    moving = mag / xs > 1e-9 * np.max(mag / xs)
    units = dict(getattr(model, "units", {}) or {})
    return SmallSignalComparison(step=step, t=tt, nonlinear_deviation=dev, linear_response=lin.x, max_error=err,
                                 relative_error=relerr, max_relative_error=float(np.nanmax(relerr[moving])),
                                 state_names=tuple(nl.state_names), nonlinear=nl, linear=lin,
                                 units={s: units[s] for s in nl.state_names if s in units})


@dataclass
class SmallSignalCheck:
    """Nonlinear model against its linearisation at decreasing steps.

    Parameters
    ----------
    passed : bool
        The operating point is a solution of the nonlinear model (it does not drift without an
        input), and at some step the difference is below ``SMALL_SIGNAL_TOL`` (0.05) having fallen
        from the 10 times larger step (by at least 3x; 10x if second order), or is integration noise.
    reason : str
        One sentence with the numbers.
    steps : tuple of float
        The reference steps tried (the model's input units), each 10 times smaller than the one
        before; the first moves the most-moved state by a tenth of its scale (``x_scale``).
    max_relative_error : tuple of float
        The largest relative difference over the moving states at each step.
    drift : float
        How far (relative to ``x_scale``) the nonlinear model leaves its operating-point trajectory
        without any input.
    linear_range : float or None
        The largest step tried at which the linearisation holds (None if at none).
    comparisons : list of SmallSignalComparison
        One per step.
    residual : dict or None
        When the declared operating point is not a solution of the model: where and by how much
        (``operating_point_residual``); ``drift`` is then its scaled value, and nothing was run.
    """

    passed: bool
    reason: str
    steps: tuple
    max_relative_error: tuple
    drift: float = 0.0
    linear_range: float | None = None
    comparisons: list = field(default_factory=list, repr=False)
    residual: dict | None = None

    def to_dict(self) -> dict:
        """Plain JSON-able data (``delaystab._json`` rules).

        Returns
        -------
        dict
        """
        return jsonable({"passed": self.passed, "reason": self.reason, "steps": self.steps,
                         "max_relative_error": self.max_relative_error, "drift": self.drift,
                         "linear_range": self.linear_range, "residual": self.residual,
                         "per_state": [c.to_dict() for c in self.comparisons]})


def operating_point_residual(system, t_end, n=51) -> dict:
    """How far the declared operating-point trajectory is from being a solution of the system.

    On h(t) (``reference_trajectory``) the residual r(t) = h'(t) - rhs(t, h(t), h(t - tau_j)) is
    evaluated at ``n`` times in [0, t_end] (h' by central differences); it is scaled by each
    state's ``x_scale`` over the window (|r| t_end / x_scale: the drift it would cause).

    Parameters
    ----------
    system : NonlinearDDE
        A model's ``nonlinear_system(reference=0.0)``.
    t_end : float
        Length of the window (s).
    n : int
        Evaluation times.

    Returns
    -------
    dict
        {"scaled": largest scaled residual, "state": its state, "index", "t": where, "value": the
        residual there (state units per s), "scaled_at_0": the largest scaled residual at t = 0}.
    """
    ref = reference_trajectory(system)
    xs = np.asarray(system.x_scale if system.x_scale is not None else np.ones(system.n), dtype=float)
    delays = tuple(system.delays)
    dt = 1e-6 * t_end
    best = {"scaled": 0.0, "state": system.state_names[0], "index": 0, "t": 0.0, "value": 0.0, "scaled_at_0": 0.0}
    for t in np.linspace(0.0, t_end, n):
        xd = np.array([ref(t - d) for d in delays]).reshape(len(delays), system.n)
        r = (ref(t + dt) - ref(t - dt)) / (2 * dt) - np.asarray(system.rhs(t, ref(t), xd), dtype=float)
        sc = np.abs(r) * t_end / xs
        k = int(np.argmax(sc))
        if t == 0.0:
            best["scaled_at_0"] = float(sc[k])
        if sc[k] > best["scaled"]:
            best.update(scaled=float(sc[k]), state=system.state_names[k], index=k, t=float(t), value=float(r[k]))
    return best


def _not_a_solution(res, system, t_end) -> str:
    """The sentence of a declared operating point the model does not follow (``operating_point_residual``)."""
    name = res["state"]
    what = (system.meta or {}).get("operating_point")
    s = (f"the declared operating point{f' ({what})' if what else ''} is not a solution of the nonlinear model: "
         f"on it the model's {name}' differs from the trajectory's by {res['value']:.3g} ({name} units per s) "
         f"at t = {res['t']:.3g} s ({res['scaled']:.2e} of the scale of {name} over {t_end:.3g} s)")
    if res["scaled_at_0"] <= 1e-3 * res["scaled"]:
        s += (" -- it vanishes at t = 0 and grows along the trajectory, so the operating point is stationary at "
              "t = 0 only (a force growing along it, e.g. a spring while the piston slides at constant velocity)")
    return (s + "; a time-invariant linearisation describes no solution of the model there, so it cannot be "
            "confirmed by simulation")


def _drift(model, ov, t_end, rtol, method, xs):
    """max_t |x - x_ref| / x_scale of the nonlinear model left alone on its operating point."""
    nl_sys = model.nonlinear_system(reference=0.0, **ov)
    ref = reference_trajectory(nl_sys)
    tt = np.linspace(0.0, t_end, 51)
    res = simulate(model, t_end, input=0.0, parameters=ov, rtol=rtol, method=method, t_eval=tt)
    dev = np.abs(res.x - np.stack([ref(t) for t in tt], axis=1)) / xs[:, None]
    k = int(np.argmax(dev.max(axis=1)))
    return float(dev.max()), res.state_names[k]


def check_small_signal(model, t_end, *, parameters=None, amplitude=0.1, rtol=1e-8, method="LSODA",
                       n_samples=301, max_tries=5) -> SmallSignalCheck:
    """Compare the nonlinear model with its linearisation at a small step and smaller ones.

    First the declared operating-point trajectory is put into the model's right-hand side
    (``operating_point_residual``): if it is not a solution (a residual that would move a state by
    more than 1e-6 of its scale over the window), the reason says which state, by how much and
    when, and nothing is run.  Then the model is left alone on its operating point: if it drifts
    (by more than 1e-6 of a state's scale), the operating point is not a solution of the
    nonlinear model and nothing else is compared.  Then the steps s, s/10, s/100, ... are tried until the difference falls
    with the step into the tolerance: a correct linearisation has a difference of second order
    in the step; the step where that starts bounds the linear range (friction near a slow
    sliding velocity has a small one).

    Parameters
    ----------
    model : a model of ``delaystab.models``
    t_end : float
        Length of the runs (s).
    parameters : dict, optional
        Overrides of the model's parameters.
    amplitude : float
        The first step moves the most-moved state by this fraction of its scale (``x_scale``),
        measured on the linearisation's response.
    rtol, method : float, str
        Integration settings.
    n_samples : int
        Output samples of each run.
    max_tries : int
        Steps tried at most (each 10 times smaller).

    Returns
    -------
    SmallSignalCheck

    Raises
    ------
    SimulationError
        A run failed.
    """
    ov = dict(parameters or {})
    amplitude = _checks.real(amplitude, "amplitude", lo=0.0, hi=1.0, lo_open=True)
    max_tries = _checks.integer(max_tries, "max_tries", lo=2, hi=12)
    dde = model.linear_dde(**ov)
    nl0 = model.nonlinear_system(reference=0.0, **ov)
    xs = np.asarray(nl0.x_scale if nl0.x_scale is not None else np.ones(dde.n), dtype=float)
    resid = operating_point_residual(nl0, t_end)
    if resid["scaled"] > _DRIFT:
        return SmallSignalCheck(False, _not_a_solution(resid, nl0, t_end),
                                (), (), drift=resid["scaled"], residual=resid)
    drift, worst = _drift(model, ov, t_end, rtol, method, xs)
    if drift > _DRIFT:
        return SmallSignalCheck(False, f"without any input the nonlinear model leaves its operating point by "
                                f"{drift:.2e} of the scale of {worst} within {t_end:.3g} s: the operating point "
                                "is not a solution of the nonlinear model (not an equilibrium, or a trajectory "
                                "that the model does not follow)", (), (), drift=drift)
    unit = simulate(dde, t_end, history=np.zeros(dde.n), input=_forcing(model, ov, 1.0, dde.n), rtol=rtol,
                    atol=rtol * xs, method=method, t_eval=np.linspace(0.0, t_end, n_samples))
    gain = float(np.max(np.abs(unit.x) / xs[:, None]))
    if not gain > 0:
        return SmallSignalCheck(True, "the reference does not move the linearised model: nothing to compare",
                                (), (), drift=drift)
    unit_txt = f" {u}" if (u := str(getattr(model, "input_unit", "") or "")) else ""
    steps, errs, comps = [], [], []
    for k in range(max_tries):
        s_k = amplitude / gain / 10 ** k
        c = compare_small_signal(model, s_k, t_end, parameters=ov, n_samples=n_samples, rtol=rtol, method=method)
        steps.append(s_k)
        errs.append(c.max_relative_error)
        comps.append(c)
        if k == 0:
            continue
        e1, e2 = errs[-2], errs[-1]
        if e1 <= _NOISE and e2 <= _NOISE:
            return SmallSignalCheck(True, f"the nonlinear model differs from its linearisation by {e1:.2e} "
                                    f"(relative) at a step of {steps[0]:.3g}{unit_txt} and by {e2:.2e} at "
                                    f"{s_k:.3g}{unit_txt}: within the integration error (the model is linear "
                                    "in this range)", tuple(steps), tuple(errs), drift, steps[-2], comps)
        if e2 <= SMALL_SIGNAL_TOL and e2 <= _FALL * e1:
            said = (f"the nonlinear model differs from its linearisation by {e2:.2e} (relative) at a step of "
                    f"{s_k:.3g}{unit_txt}, {e1 / e2:.3g} times less than at {steps[-2]:.3g}{unit_txt} (second "
                    "order in the step, as for a correct linearisation)")
            if k > 1:
                said += (f"; at {steps[0]:.3g}{unit_txt} the difference is {errs[0]:.2e}: the linear range is "
                         f"below about {steps[-2]:.3g}{unit_txt}")
            return SmallSignalCheck(True, said, tuple(steps), tuple(errs), drift, s_k if e1 > SMALL_SIGNAL_TOL
                                    else steps[-2], comps)
    return SmallSignalCheck(False, f"the difference between the nonlinear model and its linearisation does not fall "
                            f"with the step (" + ", ".join(f"{e:.2e} at {s:.3g}{unit_txt}" for s, e in zip(steps, errs))
                            + "): the linearisation is not the model's", tuple(steps), tuple(errs), drift, None, comps)
