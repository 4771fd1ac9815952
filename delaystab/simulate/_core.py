"""``simulate``: the method of steps as one short loop over a stepped scipy solver.

The front door checks the arguments and turns the system into a ``Problem``; ``Run.run`` is the
loop: step, store the step's polynomial in the past, look for a switching event in it, accept, and
at a breaking point continue or restart the solver.  Failures are said in words ("the solution
diverged at t = ...") and keep the partial result.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .. import _checks
from ._breaking import Schedule
from ._dense import DenseSolution
from ._events import Events, event_list
from ._history import Segments, make_history
from ._limits import limit_sentence, limits_reached, violations
from ._problem import Problem, problem_of
from ._result import SimulationError, SimulationResult
from ._steppers import IMPLICIT, METHOD_ORDER, METHODS, Stepper
from ._stops import Stops

__all__ = ["simulate", "Settings", "Run", "settings", "state_scale"]

_STEP_ERRORS = (FloatingPointError, ValueError, ZeroDivisionError, OverflowError, np.linalg.LinAlgError)
MAX_BREAKING_ORDER = 50
DIVERGED = 1e100  # |x| / scale beyond which a failing run is said to have diverged
_REDO_ROUNDS = 8  # redos of a step that met a stop early (the last one accepts and projects)


def state_scale(x_scale, y0, n):
    """Per-state magnitude for absolute tolerances: the system's x_scale, else max |x(0)|.

    Positions, velocities and pressures of the hydraulic models differ by ten decades, so one
    scalar atol would be meaningless for some of them.
    """
    if x_scale is not None:
        sc = np.abs(np.asarray(x_scale, dtype=float).reshape(-1))
        if sc.size != n:
            raise ValueError(f"system.x_scale has {sc.size} entries for {n} states")
        return np.where(sc > 0, sc, 1.0)
    m0 = float(np.max(np.abs(y0))) if n else 1.0
    return np.full(n, m0 if m0 > 0 else 1.0)


@dataclass
class Settings:
    """The checked settings of one run (see ``simulate`` for each)."""

    t_end: float
    rtol: float
    atol: np.ndarray
    method: str
    max_step: float
    first_step: float | None
    max_steps: int
    max_time: float | None
    breaking_order: int
    t_eval: np.ndarray | None
    on_failure: str
    check_bounds: bool
    event_atol: object
    max_events: int


def _t_eval(t_eval, t_end):
    if t_eval is None:
        return None
    if isinstance(t_eval, (str, bytes)):
        raise TypeError(f"t_eval must be an array of times, got {t_eval!r}")
    try:
        t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"t_eval must be an array of times, got {t_eval!r}") from None
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval contains NaN or inf")
    if t_eval.size and (t_eval[0] < 0 or t_eval[-1] > t_end * (1 + 1e-12)):
        raise ValueError(f"t_eval must lie within [0, t_end={t_end:g}], got [{t_eval.min():g}, {t_eval.max():g}]")
    if np.any(np.diff(t_eval) < 0):
        raise ValueError("t_eval must be sorted ascending")
    return np.minimum(t_eval, t_end)


def _atol(atol, rtol, scale, n):
    if atol is None:
        return rtol * scale
    if isinstance(atol, (str, bytes, bool, np.bool_)):
        raise TypeError(f"atol must be a non-negative number or {n} of them, got {atol!r}")
    try:
        a = np.asarray(atol, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"atol must be a non-negative number or {n} of them, got {atol!r}") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"atol must be a non-negative number or {n} of them, got {atol!r}")
    return a


def settings(problem: Problem, y0, *, t_end, rtol, atol, method, max_step, first_step, max_steps, max_time,
             breaking_order, t_eval, on_failure, check_bounds, event_atol, max_events) -> Settings:
    """Check every argument of ``simulate`` by name and fill in the defaults."""
    t_end = _checks.positive(t_end, "t_end")
    rtol = _checks.positive(rtol, "rtol")
    method = _checks.choice(method, "method", sorted(METHODS))
    on_failure = _checks.choice(on_failure, "on_failure", ("raise", "return"))
    check_bounds = _checks.flag(check_bounds, "check_bounds")
    max_steps = _checks.integer(max_steps, "max_steps", lo=1)
    max_events = _checks.integer(max_events, "max_events", lo=1)
    if max_time is not None:
        max_time = _checks.positive(max_time, "max_time")
    if first_step is not None:
        first_step = _checks.positive(first_step, "first_step")
    tau_min = min(problem.delays) if problem.delays else np.inf
    max_step = tau_min if max_step is None else min(_checks.positive(max_step, "max_step"), tau_min)
    order = METHOD_ORDER[method] + 1 if breaking_order is None else \
        _checks.integer(breaking_order, "breaking_order", lo=0, hi=MAX_BREAKING_ORDER)
    if np.isfinite(max_step) and t_end / max_step > max_steps:
        # the method of steps needs steps no longer than the smallest delay: refuse at once
        raise ValueError(f"t_end = {t_end:g} s needs at least {t_end / max_step:.3g} steps of at most "
                         f"max_step = {max_step:g} s (the smallest delay bounds the step), more than "
                         f"max_steps = {max_steps}: shorten t_end or raise max_steps")
    scale = state_scale(problem.x_scale, y0, problem.n)
    return Settings(t_end=t_end, rtol=rtol, atol=_atol(atol, rtol, scale, problem.n), method=method,
                    max_step=max_step, first_step=first_step, max_steps=max_steps, max_time=max_time,
                    breaking_order=order, t_eval=_t_eval(t_eval, t_end), on_failure=on_failure,
                    check_bounds=check_bounds, event_atol=event_atol, max_events=max_events)


class _Stop(Exception):
    """The run cannot go on: ``message`` says why, at the last good time ``t``."""

    def __init__(self, message, t):
        super().__init__(message)
        self.message, self.t = message, t


class Run:
    """One integration of a ``Problem`` from a history; ``run()`` is the method-of-steps loop.

    Parameters
    ----------
    problem : Problem
    hist : history object (``_history.make_history``)
    opts : Settings
    events : list of callables
    jumps : list of float
        Times of the jumps of the input and the history (sources of breaking points).
    solver_class, solver_options : optional
        A batch's solver with its own error norm and its extra keywords.
    """

    def __init__(self, problem, hist, opts, events=(), jumps=(), solver_class=None, solver_options=None):
        self.problem, self.hist, self.opts = problem, hist, opts
        self.past = Segments(problem.n, hist)
        fun, jac, self.nfev = problem.make_fun(self.past)
        self.fun = fun
        y0 = hist(0.0)
        self._check_rhs(fun, y0)
        # while the interval ends on a jump of the input, the solver's evaluations at its end see
        # the value just before the jump (a right-continuous step evaluated at the jump by the
        # step landing there makes that step fail, and the next ones shrink towards it)
        clamp = self._clamp = [np.inf]

        def fun_left(t, y):
            return fun(t if t < clamp[0] else clamp[0], y)

        self.stepper = Stepper(opts.method, fun_left, jac, opts.rtol, opts.atol, opts.max_step,
                               solver_class=solver_class, options=solver_options)
        self.events = Events(list(events), y0, opts.atol, opts.rtol, opts.event_atol, opts.max_events)
        self.stops = Stops(problem.bounds or {}, fun_left, self.past, opts.atol)
        self.schedule = Schedule(problem.delays, opts.t_end, opts.breaking_order,
                                 [0.0] + [float(s) for s in jumps])
        self.ts, self.ys = [0.0], [y0.copy()]
        self.t, self.y = 0.0, y0.copy()
        self.h_last = opts.first_step
        self.message = "integration reached t_end"
        self.notes: list = []
        self.success = True

    def _check_rhs(self, fun, y0):
        f0 = np.asarray(fun(0.0, y0), dtype=float)
        n = self.problem.n
        if f0.shape != (n,):
            raise ValueError(f"system: the right-hand side returned shape {f0.shape}, expected ({n},)")
        if not np.all(np.isfinite(f0)):
            raise ValueError("system: the right-hand side is NaN or inf at t = 0 on the history")

    # ---- the loop ------------------------------------------------------------------------------
    def run(self) -> "Run":
        """Integrate to t_end (or a terminal event, or the failure that stops it)."""
        self._started = time.perf_counter()
        # the hot path in locals: the loop's own overhead is a few percent of a small model's run
        step, segment, store, events, stops = self._step, self.stepper.segment, self.past.append, self.events, \
            self.stops
        stored, max_steps, schedule = self.past.starts, self.opts.max_steps, self.schedule
        timed, ts, ys = self.opts.max_time is not None, self.ts, self.ys
        try:
            solver = self.stepper.start(0.0, self.y, self._aim(), self.h_last)
            while solver is not None:
                if timed or len(stored) >= max_steps:
                    self._check_budget()
                step(solver)
                store(*segment(solver))
                if events.active or stops.active:
                    hit = events.crossing(solver.t_old, solver.t, solver.y, self.past.last) \
                        if events.active else None
                    stop = stops.crossing(solver.t_old, ys[-1], solver.t, solver.y, self.past.last) \
                        if stops.active else None
                    if stop is not None and (hit is None or stop[0] <= hit[0]):
                        solver = self._hold(solver, *stop)
                        continue
                    if hit is not None:
                        solver = self._switch(solver, *hit)
                        continue
                # accept (every scipy solver hands out a fresh y per step)
                t = solver.t
                ts.append(t)
                ys.append(solver.y)
                self.t, self.y, self.h_last = t, solver.y, t - solver.t_old
                if t >= schedule.landing or solver.status == "finished":
                    solver = self._next_interval(solver)
        except _Stop as stop:
            self.success, self.message, self.t = False, stop.message, stop.t
        self.stepper.finish()
        return self

    def _step(self, solver):
        """One accepted step of ``solver`` or a _Stop saying why not."""
        try:
            msg = solver.step()
        except _STEP_ERRORS as exc:
            raise _Stop(self._step_failure(exc), self.t) from exc
        if solver.status == "failed":
            growth = self._growth()
            if growth >= DIVERGED:
                raise _Stop(f"the solution diverged at t = {self.t:.6g}: |x| reached {growth:.3g} times its "
                            f"scale ({self.opts.method}: {msg})", self.t)
            raise _Stop(f"{self.opts.method} solver failed at t = {self.t:.6g}: {msg}", self.t)
        chk = solver.y.sum()
        if chk - chk != 0.0:  # NaN or inf somewhere (3x cheaper than isfinite().all())
            raise _Stop(f"the solution diverged at t = {self.t:.6g}: the state became inf or NaN in the "
                        f"step to t = {solver.t:.6g}", self.t)

    def _growth(self) -> float:
        """max |x| / scale at the last accepted step (scale = atol / rtol, the state's magnitude)."""
        scale = self.opts.atol / self.opts.rtol
        with np.errstate(all="ignore"):
            return float(np.max(np.abs(self.y) / np.where(scale > 0, scale, 1.0)))

    def _step_failure(self, exc) -> str:
        """What a numerical error inside a step means: divergence when the state had grown by
        DIVERGED over its scale or the right-hand side overflows there, else a trial state of
        the step that overflowed (the error itself is quoted)."""
        growth = self._growth()
        with np.errstate(all="ignore"):
            f = np.asarray(self.fun(self.t, self.y), dtype=float)
        what = f"{type(exc).__name__}: {exc}"
        if growth >= DIVERGED or not np.all(np.isfinite(f)):
            return (f"the solution diverged at t = {self.t:.6g}: |x| reached {growth:.3g} times its scale "
                    f"and the next step overflowed ({what})")
        return (f"inf or NaN inside the step from t = {self.t:.6g} ({what}): the right-hand side "
                "overflowed or returned NaN on a trial state of the step (an input or state beyond the "
                "floating-point range?)")

    def _check_budget(self):
        o = self.opts
        if len(self.past) >= o.max_steps:
            raise _Stop(f"max_steps = {o.max_steps} exceeded at t = {self.t:.6g}{self._stiff_hint()}", self.t)
        if o.max_time is not None and time.perf_counter() - self._started > o.max_time:
            raise _Stop(f"max_time = {o.max_time:g} s of computing time exceeded at t = {self.t:.6g}"
                        f"{self._stiff_hint()}", self.t)

    def _stiff_hint(self) -> str:
        mean = self.t / max(len(self.past), 1)
        if self.opts.method in IMPLICIT or not mean < 1e-3 * min(self.opts.max_step, self.opts.t_end):
            return f" (mean step {mean:.3g} s)"
        return (f" (mean step {mean:.3g} s, {mean / min(self.opts.max_step, self.opts.t_end):.1e} of the "
                f"largest allowed: the system looks stiff for the explicit {self.opts.method}; "
                "use Radau, BDF or LSODA)")

    def _accept(self, t, y, h):
        self.ts.append(t)
        self.ys.append(y)  # every scipy solver hands out a fresh array per step
        self.t, self.y, self.h_last = t, y, h

    def _aim(self) -> float:
        """The end of the current interval (the rhs sees t one ulp before it when it is a jump)."""
        b = self.schedule.target
        self._clamp[0] = np.nextafter(b, -np.inf) if self.schedule.target_is_jump else np.inf
        return b

    def _next_interval(self, solver):
        """At a breaking point: go on with the same solver, restart it, or stop at t_end."""
        if not self.schedule.advance(self.t) or self.t >= self.opts.t_end:
            return None
        if self.schedule.restart_needed():
            self.t = max(self.t, self.schedule.passed)
            return self.stepper.start(self.t, self.y.copy(), self._aim(), self.stepper.after_jump(self.h_last))
        ts = self.ts
        h_hint = max(ts[-1] - ts[-2], ts[-2] - ts[-3]) if len(ts) > 2 else self.h_last
        return self.stepper.continue_to(solver, self._aim(), h_hint)

    # ---- events --------------------------------------------------------------------------------
    def _switch(self, solver, te, i, sg):
        """A step crossed surface i at te: redo it up to te, then restart on the other side."""
        t_old, t_new = solver.t_old, solver.t
        eps = 1e-13 * max(1.0, abs(te))
        self.events.record(te, i, sg)
        if te - t_old <= eps:
            # the step already started on the new side: nothing was stepped across
            self.events.side[i] = sg
            self._accept(t_new, solver.y, t_new - t_old)
            landed = solver.status == "finished" or solver.t >= self.schedule.landing
            return self._next_interval(solver) if landed else solver
        h = t_new - t_old
        if t_new - te > eps:
            self.past.pop()
            self._redo_to(t_old, te)
        else:
            self._accept(t_new, solver.y.copy(), h)
        self.h_last = h or self.h_last
        self.events.restarted(self.t, self.y, i, sg)
        if self.events.terminal[i]:
            self.message = f"terminated by event {self.events.names[i]!r} at t = {te:.6g}"
            return None
        if not self.events.active:
            self.notes.append(f"event location switched off after {self.opts.max_events} events "
                              "(a chattering switch?)")
            self.message = "integration reached t_end; " + self.notes[-1]
        if not self.schedule.advance(self.t):
            return None
        return self.stepper.start(self.t, self.y, self._aim(), self.h_last)

    def _hold(self, solver, tc, k):
        """A step went beyond the stop k (``_stops``): put the state on the stop where it got
        there and restart the solver from there."""
        i, _, b = self.stops.sides[k]
        t_old, t_new = solver.t_old, solver.t
        if tc - t_old <= 1e-13 * max(1.0, abs(tc)):
            # the step started on the stop: its end beyond is the solver's error while held
            self.past.hold(i, b)
            self._accept(t_new, solver.y.copy(), t_new - t_old)
        elif t_new - tc <= 1e-13 * max(1.0, abs(tc)):
            # the step ended on the stop to within its tolerance
            self.stops.n_contacts += 1
            self._accept(t_new, solver.y.copy(), t_new - t_old)
        else:
            self.stops.n_contacts += 1
            self.past.pop()
            self._redo_to(t_old, tc, stop=k)
            self.h_last = t_new - t_old
        self.y[i] = self.ys[-1][i] = b
        self.past.pin_end(i, b)
        self.events.restarted(self.t, self.y)
        if not self.schedule.advance(self.t):
            return None
        return self.stepper.start(self.t, self.y, self._aim(), self.h_last)

    def _redo_to(self, t_old, te, stop=None):
        """Integrate [t_old, te] again from the last accepted state (the step ends on the surface).

        With ``stop`` (a side of ``self.stops``) a redo step that goes beyond that stop before te
        (the redo's trajectory meets it a little earlier than the step's polynomial did) ends the
        redo at its own contact instead; a few rounds of that shrink the overshoot to nothing.
        """
        for round_ in range(_REDO_ROUNDS):
            h = min(te - t_old, self.h_last or (te - t_old))
            redo = self.stepper.start(t_old, self.ys[-1], te, h)
            check = stop is not None and round_ < _REDO_ROUNDS - 1
            while redo.status == "running":
                self._step(redo)
                self.past.append(*self.stepper.segment(redo))
                if check and self.stops.beyond(stop, redo.y):
                    break
                self.ts.append(redo.t)
                self.ys.append(redo.y.copy())
            else:
                self.t, self.y = te, redo.y.copy()
                return
            t_old, te = redo.t_old, self.stops.locate(self.past.last, stop, redo.t_old, redo.t)
            self.past.pop()
            if te - t_old <= 1e-13 * max(1.0, abs(te)):
                self.t, self.y = t_old, self.ys[-1].copy()
                return

    # ---- the result ----------------------------------------------------------------------------
    def result(self) -> SimulationResult:
        """The run as a ``SimulationResult`` (partial when it failed)."""
        p, o = self.problem, self.opts
        sol = DenseSolution(self.past, self.hist)
        ts, ys = np.asarray(self.ts, dtype=float), np.asarray(self.ys, dtype=float).T
        if o.t_eval is None:
            t_out, x_out = ts, ys
        else:
            t_out = o.t_eval if self.success else o.t_eval[o.t_eval <= self.t * (1 + 1e-14) + 1e-300]
            x_out = sol(t_out) if t_out.size else np.zeros((p.n, 0))
        viol, limits = {}, []
        if o.check_bounds and p.bounds:
            limits = limits_reached(ts, ys, sol, p.bounds, p.state_names, o.atol, p.meta.get("bounds_meaning"))
            viol = violations(limits, ys, p.state_names)
        return SimulationResult(t=t_out, x=np.asarray(x_out, dtype=float), state_names=p.state_names, sol=sol,
                                success=self.success, message=self.message, t_reached=float(self.t),
                                breaking_points=self.schedule.points, events=list(self.events.records),
                                n_steps=len(self.ts) - 1, nfev=self.nfev(), njev=self.stepper.njev,
                                nlu=self.stepper.nlu, n_restarts=self.stepper.n_starts - 1, method=o.method,
                                rtol=o.rtol, atol=o.atol, bounds_violations=viol, limits=limits,
                                notes=self.notes + [limit_sentence(h) for h in limits], system_name=p.name,
                                meta={"breaking_order": o.breaking_order, "max_step": o.max_step})


def integrate(problem: Problem, history, kw: dict, *, events="auto", discontinuities=(),
              solver_class=None, solver_options=None) -> SimulationResult:
    """Check the arguments, run the method of steps, and return or raise as ``on_failure`` says."""
    hist = make_history(history, problem.n, problem.default_history)
    if problem.delays and np.isfinite(getattr(hist, "t_min", -np.inf)) and \
            -max(problem.delays) < hist.t_min * (1 + 1e-12):
        raise ValueError(f"history covers t >= {hist.t_min:.6g} only, but the largest delay is "
                         f"{max(problem.delays):.6g}")
    y0 = hist(0.0)
    opts = settings(problem, y0, **kw)
    jumps = [_checks.real(d, "discontinuities") for d in discontinuities] + problem.discontinuities \
        + list(getattr(hist, "discontinuities", ()))
    run = Run(problem, hist, opts, event_list(events, problem.events), jumps, solver_class,
              solver_options).run()
    res = run.result()
    if not res.success and opts.on_failure == "raise":
        raise SimulationError(f"simulation failed: {res.message}", res.t_reached, res)
    return res


def simulate(system, t_end, history=None, input=None, t_eval=None, rtol=1e-6, atol=None, method="Radau",
             max_step=None, events="auto", *, breaking_order=None, discontinuities: Sequence[float] = (),
             first_step=None, max_steps=100_000, max_time=None, max_events=10_000, event_atol=None,
             parameters=None, on_failure="raise", check_bounds=True) -> SimulationResult:
    r"""Integrate a delay system from a history on t <= 0 to ``t_end`` (method of steps).

    One scipy solver is stepped with ``max_step <= min(delay)``, so that every delayed argument
    t - tau of a stage lies in the already integrated past; each accepted step's polynomial is
    appended to that past (DESIGN.md §4).  The solver lands on the breaking points (jumps of the
    history's derivative propagated through the delays), stops at switching events and restarts
    on the other side.

    Parameters
    ----------
    system : LinearDDE, NonlinearDDE or a model of ``delaystab.models``
        A model is simulated through ``system.nonlinear_system(reference=input, **parameters)``
        (its default history is the model's operating point, e.g. the steady sliding ramp of
        ``ehs-two-delays``).
    t_end : float
        Final time (s, > 0).
    history : float, (n,) array, callable ``h(t) -> (n,)``, ``(t_samples, X)`` or SimulationResult, optional
        The state for t <= 0.  Default: the model's / ``NonlinearDDE``'s operating point
        (``meta['history']`` or ``x0``), zeros for a ``LinearDDE``.  ``(t_samples, X)`` (X shaped
        (n, len(t_samples)), t_samples ending at 0) is interpolated; a previous
        ``SimulationResult`` continues that run.  A callable may carry a ``discontinuities``
        attribute (times <= 0 of its jumps), propagated as breaking points.
    input : callable, array or float, optional
        ``LinearDDE``: ``u(t) -> (n,)`` added to the right-hand side (or a constant (n,) vector).
        Model: the reference ``r`` (a number: a step of that size at t = 0, in the model's input
        units; or a callable ``r(t)``).  An input's ``discontinuities`` attribute (see
        ``step_input``) is propagated.
    t_eval : array_like, optional
        Ascending output times in [0, t_end]; default: t = 0 and every accepted step.
    rtol : float
        Relative tolerance (> 0).
    atol : float or (n,) array, optional
        Default ``rtol * scale`` per state, with ``scale = system.x_scale`` when given, else the
        largest magnitude of the history at t = 0 (1 if that is 0).
    method : {"Radau", "BDF", "LSODA", "RK45", "RK23", "DOP853"}
        Radau/BDF/LSODA handle the stiff pressure states of the hydraulic models.
    max_step : float, optional
        Capped at the smallest delay (the method of steps needs it), default that delay.
    events : "auto", None, or sequence of callables ``g(t, x)``
        "auto": ``system.events``.  The solver stops at each sign change, locates it, and restarts
        on the other side.  A callable's ``direction`` (+1/-1/0) and ``terminal`` attributes are
        honoured as in ``solve_ivp``.
    breaking_order : int, optional
        Derivative levels of the t = 0 jump that are tracked (default: method order + 1; at most 50).
    discontinuities : sequence of float
        Extra times (of jumps in the input or history) propagated as breaking points.
    first_step : float, optional
        Initial step size (default: the solver's own choice).
    max_steps : int
        Budget of accepted steps (default 100000).  A run that needs more than t_end / max_step of
        them is refused before it starts; one that exceeds the budget stops with a message (and
        a hint when an explicit method meets a stiff system).
    max_time : float, optional
        Budget of computing time (s): the run stops with a message beyond it (partial result kept).
    max_events : int
        Event location is switched off after this many events (a chattering switch), with a note.
    event_atol : float or sequence, optional
        Sign changes of an event function whose magnitude stays below this at both step ends are
        numerical noise and ignored.  Default: the state tolerances propagated through the event
        function's gradient at the initial state.
    parameters : dict, optional
        Overrides passed to a model's ``nonlinear_system``.
    on_failure : {"raise", "return"}
        "raise" (default): ``SimulationError`` with ``.result``; "return": the partial result with
        ``success=False``.
    check_bounds : bool
        Report the declared physical bounds of the states (``NonlinearDDE.bounds``) that the run
        reached or left: ``result.limits``, ``result.notes``, ``result.bounds_violations``.
        Whatever it says, a bound that the right-hand side holds (a stop: with the state on it,
        its rate does not point beyond, e.g. the models' spool at +-x5max) is a constraint of
        the run: the contact is located on the step, the step is redone up to it and the run
        restarts with the state exactly on the stop, so the state never passes it.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError, TypeError
        Bad arguments (named in the message), or a run that would need more than ``max_steps``.
    SimulationError
        The solver failed, the solution diverged (said so, with the time), or a budget was
        exceeded; ``.result`` holds the partial result.

    Examples
    --------
    x'(t) = -x(t - 1) with x = 1 on [-1, 0] has the exact solution 1 - t on [0, 1] and
    1 - t + (t - 1)^2 / 2 on [1, 2]:

    >>> import delaystab as ds
    >>> res = ds.simulate(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])]), 2.0, history=1.0, rtol=1e-10)
    >>> round(float(res.sol(1.5)[0]), 8)
    -0.375
    >>> res.breaking_points.tolist()
    [1.0]

    A model with a reference step (volts for the EHS):

    >>> m = ds.models.get("ehs")
    >>> r = ds.simulate(m, 0.05, input=1e-3 * m.parameters["kT"], method="LSODA")
    >>> r.success, r.state_names[0]
    (True, 'x1')
    """
    problem = problem_of(system, input, parameters)
    kw = dict(t_end=t_end, rtol=rtol, atol=atol, method=method, max_step=max_step, first_step=first_step,
              max_steps=max_steps, max_time=max_time, breaking_order=breaking_order, t_eval=t_eval,
              on_failure=on_failure, check_bounds=check_bounds, event_atol=event_atol, max_events=max_events)
    return integrate(problem, history, kw, events=events, discontinuities=discontinuities)
