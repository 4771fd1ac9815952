"""Stops: declared state bounds that the system's right-hand side holds (a constraint of the run).

A bound ``b`` of state ``i`` (``NonlinearDDE.bounds``) is a *stop* where the right-hand side, with
``x_i = b``, does not drive ``x_i`` beyond it: the spool of the servovalve models at +-x5max (its
rate is cut there).  A solver only sees the cut after it has stepped over the stop, so without
help a step ends beyond it by up to the step's local error and the run is then held there (the
5 V step of the aileron EHS: 1.2500083e-3 m against x5max = 1.25e-3 m, 6.7e-6 relative; LSODA
5.6e-8 on the bare rod, BDF 3.6e-5 on the aileron).  Stops therefore enter the run as switching
events do: the contact is located on the step's polynomial, the step is redone up to it, and the
run restarts with ``x_i = b`` exactly (the located state differs from ``b`` by the location's
rounding and the redo's local error only); a step that starts on the stop and ends beyond it
(the solver's error while held) is accepted with ``x_i`` put back on ``b`` and the solver
restarted.  A bound the right-hand side pushes through (cavitation below 0 Pa, the soft contact
force of the piston's end stop) is no stop: it is only reported (``_limits``).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

__all__ = ["Stops"]

_EPS = np.finfo(float).eps


class Stops:
    """The finite sides of a system's declared bounds, checked after every step.

    Parameters
    ----------
    bounds : dict
        {state index: (lo, hi)}, None or inf for an open side.
    fun : callable ``fun(t, y)``
        The run's right-hand side (with the past of the run behind it), to tell a stop from a
        bound the system does not hold.
    past : Segments
        The run's past: a step that starts and ends on a stop is stored as constant there (a
        refitted polynomial would wander by rounding, 2e-15 relative for BDF).
    """

    def __init__(self, bounds, fun, past, atol):
        self.fun, self.past = fun, past
        self.sides = [(int(i), sgn, float(b)) for i, (lo, hi) in sorted((int(k), v) for k, v in bounds.items())
                      for sgn, b in ((-1.0, lo), (1.0, hi)) if b is not None and np.isfinite(b)]
        self.index = np.array([s[0] for s in self.sides], dtype=int)
        self.sgn = np.array([s[1] for s in self.sides])
        self.level = np.array([s[2] for s in self.sides])
        self.tol = np.asarray(atol, dtype=float)[self.index] if self.sides else np.zeros(0)
        # the hot path: per state, the levels within atol of a stop (no stop: +-inf), compared
        # in plain Python for a few sides (2 us a step instead of 7 us for the numpy ufuncs)
        n = len(atol)
        self.near_hi, self.near_lo = np.full(n, np.inf), np.full(n, -np.inf)
        for (i, sgn, b), tol in zip(self.sides, self.tol):
            if sgn > 0:
                self.near_hi[i] = b - tol
            else:
                self.near_lo[i] = b + tol
        self._few = [(i, float(t)) for i, t in enumerate(self.near_hi) if t < np.inf], \
            [(i, float(t)) for i, t in enumerate(self.near_lo) if t > -np.inf]
        if len(self.sides) > 16:
            self._few = None
        self.active = bool(self.sides)
        self.n_contacts = 0

    def _near(self, y) -> bool:
        """y is within atol of a stop or beyond one."""
        if self._few is None:
            return bool((y > self.near_hi).any() or (y < self.near_lo).any())
        hi, lo = self._few
        for i, t in hi:
            if y[i] > t:
                return True
        for i, t in lo:
            if y[i] < t:
                return True
        return False

    def crossing(self, t_old, y_old, t_new, y_new, poly):
        """The first stop the step [t_old, t_new] reached, as (t_c, k) with k the side
        (``sides[k] = (state index, -1 | +1, bound)``), or None.

        ``t_c`` is where the step's polynomial meets the stop when the step ended beyond it;
        ``t_old`` when the step started on the stop (the solver's error while held); ``t_new``
        when the step ended short of it by less than the state's atol, still driven towards it
        (a solver cannot step onto the jump of the rate there: LSODA at rtol 1e-11 hovered
        1.9e-15 m below the spool stop in steps of 1.8e-14 s until max_steps).  A side the
        right-hand side does not hold is passed over (reported afterwards, ``_limits``).
        """
        if not self._near(y_new):
            return None
        gap = self.sgn * (y_new[self.index] - self.level)  # > 0 beyond the bound
        near = gap > -self.tol
        gap_old = self.sgn * (y_old[self.index] - self.level)
        hit = None
        for k in np.flatnonzero(near):
            i, sgn, b = self.sides[k]
            if gap_old[k] > 0:
                continue                   # already beyond: a bound the system does not hold
            if gap_old[k] == 0 and gap[k] <= 0:
                if gap[k] == 0:            # on the stop all along: stored as constant there
                    self.past.hold(i, b)
                continue                   # (or leaving it)
            if gap[k] > 0:
                tc = self.locate(poly, k, t_old, t_new)
                held = self._holds(tc, poly(tc), k)
            elif gap[k] < 0:
                tc = t_new
                held = sgn * float(np.asarray(self.fun(t_new, y_new))[i]) > 0 and self._holds(t_new, y_new, k)
            else:
                continue                   # ended on it exactly: the right-hand side holds it from here
            if held and (hit is None or tc < hit[0]):
                hit = (tc, int(k))
        return hit

    def beyond(self, k, y) -> bool:
        """State y is beyond the stop k."""
        i, sgn, b = self.sides[k]
        return bool(sgn * (y[i] - b) > 0)

    def locate(self, poly, k, t_old, t_new):
        """Where the step's polynomial reaches the stop k (t_old if it starts there)."""
        i, _, b = self.sides[k]

        def g(t):
            return float(poly(t)[i]) - b
        ga = g(t_old)
        if ga == 0:
            return t_old  # on the stop at the step start
        if g(t_new) * ga > 0:
            return t_new  # the polynomial misses it (rounding): the step's end is the contact
        return brentq(g, t_old, t_new, xtol=4 * _EPS * max(1.0, abs(t_new)), rtol=4 * _EPS)

    def _holds(self, t, y, k) -> bool:
        i, sgn, b = self.sides[k]
        y = np.array(y, dtype=float)
        y[i] = b
        return bool(sgn * float(np.asarray(self.fun(t, y))[i]) <= 0)
