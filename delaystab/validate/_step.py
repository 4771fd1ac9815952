"""What a step response does: rise, settling, overshoot, steady-state error; and large-signal traits.

``step_metrics`` is the one definition of the step figures (the report's summary and
``characterize_response`` use it).  Conventions (python-control's ``step_info``, MATLAB's
``stepinfo``): the move is final - initial value; the rise time runs from the first crossing of
10 % to the first crossing of 90 % of the move; the settling time is the last time the output is
outside a band of 2 % of the move around the final value; the overshoot is the peak beyond the
final value relative to the move; the steady-state error is reference - final value.  Crossing
times are located on the dense solution (not at samples).

The final value is the given one (``final_value=``, e.g. the DC gain of the linearisation), else
that of the run: the centre of its last oscillation when the run has settled (the sample at the
end is off by the tail's amplitude), the output at the end otherwise.  A run too short to settle -- a lightly damped loop such as
the aileron EHS (zeta = 0.012: the 2 % band takes ~3 s) -- has no settling time (None) and says
so in ``notes``; its end value is then no steady state, so the rise and overshoot measured
against it are not the settled response's, and the note says that too.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .. import _checks
from .._json import jsonable
from ._pencil import state_index

__all__ = ["StepMetrics", "step_metrics", "ResponseCharacter", "characterize_response"]


@dataclass
class StepMetrics:
    """Step-response figures of one output.

    Parameters
    ----------
    output : str
        The state measured.
    initial_value, final_value : float
        The output at the step, and the final value: the given one, else the centre of the settled
        tail's last oscillation (its end value if it does not oscillate), else the output at the
        end of the run.
    reference : float or None
        The commanded final value, when given.
    rise_time : float or None
        From the first crossing of ``rise_levels[0]`` to that of ``rise_levels[1]`` of the move (s);
        None if the output never gets there.
    rise_start : float or None
        The first of those crossings (s).
    rise_levels : (float, float)
        The fractions of the move (default 10 % and 90 %).
    settling_time : float or None
        The last time the output is outside the band, measured from the step (s); None when it has
        not settled by the end of the run.
    settling_band : float
        Half-width of the band, as a fraction of the move (default 0.02).
    settled : bool
        The output stays in the band over the last quarter of the run.
    overshoot : float
        (peak - final value) / move, 0 if the output never goes beyond the final value.
    peak, peak_time : float
        The extreme value in the direction of the move, and when (s).
    steady_state_error : float
        reference - final value (NaN without a reference).
    t_step : float
        Time of the step (s).
    t, y : ndarray
        The resampled response (for ``plot``).
    notes : list of str
        What the figures cannot say: a run that has not settled (and, without a given final value,
        that the figures are measured against the value at the end of the run).
    """

    output: str
    initial_value: float
    final_value: float
    reference: float | None
    rise_time: float | None
    rise_start: float | None
    rise_levels: tuple
    settling_time: float | None
    settling_band: float
    settled: bool
    overshoot: float
    peak: float
    peak_time: float
    steady_state_error: float
    t_step: float = 0.0
    t: np.ndarray | None = field(default=None, repr=False)
    y: np.ndarray | None = field(default=None, repr=False)
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """Plain JSON-able data (``delaystab._json`` rules), without the time series.

        Returns
        -------
        dict
        """
        return jsonable({k: v for k, v in self.__dict__.items() if k not in ("t", "y")})

    def plot(self, ax=None, *, unit=None):
        """The response with the rise, the settling band, the final value and the reference marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        unit : str, optional
            Unit of the output.

        Returns
        -------
        delaystab.plotting._result.PlotResult
        """
        from ..plotting.simulation import plot_step_metrics
        return plot_step_metrics(self, ax=ax, unit=unit)


def _evaluator(result, i):
    sol = getattr(result, "sol", None)
    if callable(sol):
        return lambda t: float(sol(t)[i])
    t, x = np.asarray(result.t, dtype=float), np.asarray(result.x)[i]
    return lambda q: float(np.interp(q, t, x))


def _first_crossing(f, tt, yy, level, sign):
    """First time sign * (y - level) >= 0, located between samples; None if never."""
    above = sign * (yy - level) >= 0
    k = int(np.argmax(above)) if np.any(above) else -1
    if k < 0:
        return None
    if k == 0:
        return float(tt[0])
    return brentq(lambda q: f(q) - level, tt[k - 1], tt[k], xtol=1e-13 * max(1.0, abs(tt[k])))


def _tail_centre(y):
    """Midpoint of the last local maximum and minimum of a settled tail (its end value if it does
    not oscillate): within (1 - decay per half period) / 2 of the tail's amplitude of the final value."""
    inner = y[1:-1]
    mx = np.flatnonzero((inner > y[:-2]) & (inner >= y[2:]))
    mn = np.flatnonzero((inner < y[:-2]) & (inner <= y[2:]))
    if not (mx.size and mn.size):
        return float(y[-1])
    return 0.5 * float(inner[mx[-1]] + inner[mn[-1]])


def step_metrics(result, output=0, *, reference=None, final_value=None, t_step=0.0, rise=(0.1, 0.9),
                 settling_band=0.02, n_samples=4001) -> StepMetrics:
    """Rise time, settling time, overshoot and steady-state error of a simulated step response.

    Parameters
    ----------
    result : SimulationResult
        Or any object with ``t``, ``x``, ``state_names`` (and a dense ``sol`` for exact crossings).
    output : int or str
        The state measured (default the first: the piston position of the hydraulic models).
    reference : float, optional
        The commanded final value of the output (e.g. r / kT for the EHS); gives the steady-state
        error.
    final_value : float, optional
        The output's final value when it is known (the DC gain of the linearisation, the
        equilibrium for this reference): the move, the rise levels, the overshoot and the
        settling band refer to it.  Default: from the run (right only for a run long enough to
        settle; ``notes`` says when it is not).
    t_step : float
        Time of the step (s); times are measured from it.
    rise : (float, float)
        Fractions of the move between which the rise time is measured.
    settling_band : float
        Half-width of the settling band, as a fraction of the move.
    n_samples : int
        Resampling of the dense solution on [t_step, t_end] (crossings are then located exactly).

    Returns
    -------
    StepMetrics

    Raises
    ------
    ValueError, TypeError, KeyError
        Bad arguments, an unknown output, or a response that does not move.

    Examples
    --------
    A first-order lag x' = (1 - x)/T: rise time T ln 9, 2 % settling time T ln 50, no overshoot:

    >>> import math, delaystab as ds
    >>> from delaystab.validate import step_metrics
    >>> T = 0.2
    >>> res = ds.simulate(ds.LinearDDE([[-1 / T]]), 8.0, input=[1 / T], rtol=1e-10)
    >>> m = step_metrics(res, reference=1.0)
    >>> round(m.rise_time / (T * math.log(9)), 6), round(m.settling_time / (T * math.log(50)), 6)
    (1.0, 1.0)
    >>> m.overshoot < 1e-12, abs(m.steady_state_error) < 1e-9
    (True, True)
    """
    i = state_index(result, output)
    t_step = _checks.real(t_step, "t_step")
    settling_band = _checks.real(settling_band, "settling_band", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    lo, hi = (_checks.real(v, "rise", lo=0.0, hi=1.0) for v in rise)
    if not lo < hi:
        raise ValueError(f"rise must be two fractions lo < hi of the move, got {rise!r}")
    n_samples = _checks.integer(n_samples, "n_samples", lo=3)
    if reference is not None:
        reference = _checks.real(reference, "reference")
    if final_value is not None:
        final_value = _checks.real(final_value, "final_value")
    t = np.asarray(result.t, dtype=float)
    if not (t.size and t[0] <= t_step < t[-1]):
        raise ValueError(f"t_step must lie within the run [{t[0] if t.size else 0:g}, "
                         f"{t[-1] if t.size else 0:g}), got {t_step!r}")
    f = _evaluator(result, i)
    tt = np.linspace(t_step, t[-1], n_samples)
    sol = getattr(result, "sol", None)
    yy = sol(tt)[i] if callable(sol) else np.interp(tt, t, np.asarray(result.x)[i])
    y0 = float(yy[0])
    yf = float(yy[-1]) if final_value is None else final_value
    move = yf - y0
    if move == 0 or not np.isfinite(move):
        raise ValueError(f"the output {result.state_names[i]!r} does not move (or is not finite): no step figures")
    band = settling_band * abs(move)
    outside = np.abs(yy - yf) > band
    tail = int(0.75 * tt.size)
    settled = not np.any(outside[tail:])
    if settled and final_value is None:
        # a settled tail that still oscillates: its centre, not the sample at the end (which sits
        # up to the tail's amplitude off: a whole period of settling time at zeta = 0.012)
        yf = _tail_centre(yy[tail:])
        move = yf - y0
        band = settling_band * abs(move)
        outside = np.abs(yy - yf) > band
        settled = not np.any(outside[tail:])
    sgn = np.sign(move)
    t_lo = _first_crossing(f, tt, yy, y0 + lo * move, sgn)
    t_hi = _first_crossing(f, tt, yy, y0 + hi * move, sgn)
    rise_time = None if t_lo is None or t_hi is None else t_hi - t_lo
    notes = []
    if not settled:
        settling_time = None
        dev = float(np.max(np.abs(yy[tail:] - yf)) / abs(move))
        note = (f"not settled by the end of the run (t = {tt[-1] - t_step:.4g} s after the step): over its last "
                f"quarter the output is up to {dev:.3g} of the move from the final value, outside the "
                f"{settling_band:.3g} band, so there is no settling time")
        if final_value is None:
            note += ("; the final value is the output at the end of the run, not a steady state, so the rise "
                     "time and the overshoot are measured against it and are not the settled response's "
                     "(pass final_value= when it is known, or run longer)")
        notes.append(note)
    elif not np.any(outside):
        settling_time = 0.0
    else:
        k = int(np.flatnonzero(outside)[-1])   # last sample outside; the band is crossed after it
        level = yf + band * np.sign(yy[k] - yf)
        settling_time = brentq(lambda q: f(q) - level, tt[k], tt[k + 1], xtol=1e-13 * max(1.0, tt[k])) - t_step
    kp = int(np.argmax(sgn * yy))
    peak, t_peak = float(yy[kp]), float(tt[kp])
    if callable(sol) and 0 < kp < tt.size - 1:   # the extremum itself: where the derivative vanishes
        d = lambda q: float(sol(q, nu=1)[i])  # noqa: E731
        if d(tt[kp - 1]) * d(tt[kp + 1]) < 0:
            t_peak = brentq(d, tt[kp - 1], tt[kp + 1], xtol=1e-13 * max(1.0, abs(tt[kp])))
            peak = f(t_peak)
    overshoot = max(float(sgn * (peak - yf) / abs(move)), 0.0)
    return StepMetrics(output=result.state_names[i], initial_value=y0, final_value=yf, reference=reference,
                       rise_time=rise_time, rise_start=None if t_lo is None else t_lo - t_step,
                       rise_levels=(lo, hi), settling_time=settling_time, settling_band=settling_band,
                       settled=bool(settled), overshoot=overshoot, peak=peak, peak_time=t_peak - t_step,
                       steady_state_error=(reference - yf) if reference is not None else float("nan"),
                       t_step=t_step, t=tt, y=yy, notes=notes)


# ---------------------------------------------------------------------------------------------
# large-signal behaviour
# ---------------------------------------------------------------------------------------------
@dataclass
class ResponseCharacter:
    """Plain-data summary of a (nonlinear) simulated response.

    Parameters
    ----------
    output : str
        The state summarised (default the first, the piston position).
    initial_value, final_value : float
        The output at the start and the end.
    settled : bool
        The output stays within ``settle_band`` of its final value over the last quarter and the
        state no longer oscillates (no limit cycle).
    settling_time : float or None
        Last time the output was outside the band (``step_metrics``).
    overshoot : float
        Relative overshoot beyond the final value (0 if none).
    limit_cycle : bool
        A sustained oscillation in the tail.
    cycle_amplitude, cycle_period : float or None
        Half peak-to-peak and the mean distance of the maxima in the tail when a sustained
        oscillation is detected.
    stick_slip : bool
        The velocity state repeatedly sticks (|v| below ``v_tol`` for a while) and slips again.
    stick_fraction : float
        Fraction of the tail spent stuck.
    n_sticks : int
        Number of stick phases in the tail.
    pressure_range : dict
        {state name: (min, max)} of the pressure states.
    saturated : dict
        {state name: fraction of time within 0.5 % of a bound of ``pressure_bounds``}.
    cavitation : bool
        A pressure went below the lower bound (the model does not represent cavitation: a pressure
        below 0 means the result is outside its validity).
    bounds_violations : dict
        Copied from the simulation result.
    """

    output: str
    initial_value: float
    final_value: float
    settled: bool
    settling_time: float | None
    overshoot: float
    limit_cycle: bool
    cycle_amplitude: float | None
    cycle_period: float | None
    stick_slip: bool
    stick_fraction: float
    n_sticks: int
    pressure_range: dict
    saturated: dict
    cavitation: bool
    bounds_violations: dict

    def to_dict(self) -> dict:
        """Plain JSON-able data (``delaystab._json`` rules).

        Returns
        -------
        dict
        """
        return jsonable(dict(self.__dict__))


def _runs(mask):
    """Start/stop indices of the runs of True in a boolean array."""
    m = np.concatenate([[False], mask, [False]]).astype(int)
    d = np.diff(m)
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _limit_cycle(tt, y, band, tail):
    """(amplitude, period) of a sustained oscillation in the tail, or None."""
    k0 = int((1 - tail) * tt.size)
    yt, tt_t = y[k0:], tt[k0:]
    ym = yt - yt.mean()
    amp = 0.5 * (yt.max() - yt.min())
    peaks = np.flatnonzero((ym[1:-1] > ym[:-2]) & (ym[1:-1] >= ym[2:]) & (ym[1:-1] > 0.5 * amp))
    if amp > band * 0.5 and peaks.size >= 3:
        hts = ym[1:-1][peaks]
        if hts[-1] > 0.8 * hts[0]:  # sustained: the last peaks do not decay
            return float(amp), float(np.mean(np.diff(tt_t[1:-1][peaks])))
    return None


def _stick_slip(v, tail, v_tol):
    """(stick_slip, stuck fraction of the tail, number of stick phases) of a velocity trace."""
    k0 = int((1 - tail) * v.size)
    vt = v[k0:]
    vmax = float(np.max(np.abs(v))) if v.size else 0.0
    tol = (1e-3 * vmax) if v_tol is None else float(v_tol)
    stuck = np.abs(vt) <= tol
    starts, stops = _runs(stuck)
    # a stick phase is a run of several samples, followed by motion again
    n_st = len([(a, b) for a, b in zip(starts, stops) if b - a >= 3 and b < vt.size])
    frac = float(stuck.mean()) if vt.size else 0.0
    return bool(n_st >= 2 and np.any(np.abs(vt) > 10 * tol) and vmax > 0), frac, n_st


def characterize_response(result, output=0, *, velocity=None, pressures=None, pressure_bounds=None,
                          settle_band=0.02, v_tol=None, tail=0.5, n_samples=4001) -> ResponseCharacter:
    """Summarise settling, limit cycles, stick-slip and pressure saturation of a response.

    Parameters
    ----------
    result : SimulationResult
        Or any object with ``t``, ``x``, ``state_names`` and optionally ``sol``.
    output : int or str
        The controlled state (default the first).
    velocity : int or str, optional
        Velocity state for stick-slip (default "x2" when present).
    pressures : sequence of int or str, optional
        Pressure states (default "x3", "x4" when present).
    pressure_bounds : (lo, hi), optional
        Physical range, e.g. (0, pa); default from ``result.meta['pressure_bounds']`` or none.
    settle_band : float
        Relative band around the final value (relative to the size of the move, or to the final
        value when nothing moved).
    v_tol : float, optional
        Velocity below which the piston counts as stuck (default 1e-3 of the peak velocity).
    tail : float
        Fraction of the run (at the end) in which limit cycles and stick-slip are looked for.
    n_samples : int
        Uniform resampling of the dense solution.

    Returns
    -------
    ResponseCharacter

    Examples
    --------
    x' = -sgn(x(t - 1)) from x = 1: the triangle wave of amplitude 1 and period 4:

    >>> import numpy as np, delaystab as ds
    >>> from delaystab.validate import characterize_response
    >>> relay = ds.NonlinearDDE(lambda t, x, xd: -np.sign(xd[0]), 1, delays=(1.0,), x0=[1.0],
    ...                         events=(lambda t, x: x[0],))
    >>> ch = characterize_response(ds.simulate(relay, 40.0, method="RK45", discontinuities=[1.0]))
    >>> ch.limit_cycle, round(ch.cycle_period, 2), round(ch.cycle_amplitude, 2)
    (True, 4.0, 1.0)
    """
    names = list(result.state_names)
    t = np.asarray(result.t, dtype=float)
    if callable(getattr(result, "sol", None)) and t.size:
        tt = np.linspace(t[0], t[-1], int(n_samples))
        X = result.sol(tt)
    else:
        tt, X = t, np.asarray(result.x)
    io = state_index(result, output)
    y = X[io]
    y0, yf = float(y[0]), float(y[-1])
    move = abs(yf - y0)
    if move > 0:
        sm = step_metrics(result, io, t_step=float(t[0]), settling_band=settle_band, n_samples=n_samples)
        settling_time, overshoot, band = sm.settling_time, sm.overshoot, settle_band * move
        outside_tail = not sm.settled
    else:  # nothing moved: the band is relative to the final value
        band = settle_band * max(abs(yf), 1e-300)
        outside = np.abs(y - yf) > band
        settling_time = float(tt[np.flatnonzero(outside)[-1]]) if np.any(outside) else None
        overshoot, outside_tail = 0.0, bool(np.any(outside[int(0.75 * tt.size):]))
    cycle = _limit_cycle(tt, y, band, tail)
    iv = state_index(result, velocity) if velocity is not None else (names.index("x2") if "x2" in names else None)
    stick, frac, n_st = _stick_slip(X[iv], tail, v_tol) if iv is not None else (False, 0.0, 0)
    ip = [state_index(result, s) for s in pressures] if pressures is not None else \
        [names.index(s) for s in ("x3", "x4") if s in names]
    pb = pressure_bounds if pressure_bounds is not None else (getattr(result, "meta", {}) or {}).get("pressure_bounds")
    prange, sat, cav = {}, {}, False
    for i in ip:
        p = X[i]
        prange[names[i]] = (float(p.min()), float(p.max()))
        if pb is not None:
            lo, hi = pb
            w = 0.005 * (hi - lo)
            sat[names[i]] = float(np.mean((p <= lo + w) | (p >= hi - w)))
            cav = cav or bool(p.min() < lo)
    return ResponseCharacter(output=names[io], initial_value=y0, final_value=yf,
                             settled=bool(cycle is None and not outside_tail), settling_time=settling_time,
                             overshoot=overshoot, limit_cycle=cycle is not None,
                             cycle_amplitude=None if cycle is None else cycle[0],
                             cycle_period=None if cycle is None else cycle[1], stick_slip=stick,
                             stick_fraction=frac, n_sticks=n_st, pressure_range=prange, saturated=sat,
                             cavitation=cav, bounds_violations=dict(getattr(result, "bounds_violations", {}) or {}))
