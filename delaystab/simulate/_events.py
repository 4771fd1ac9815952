"""Switching events g(t, x) = 0: sign tracking along a run and location of a crossing in a step.

After every accepted step the signs of the event functions at the step's end are compared with
the side the run is on.  A sign change is located on the step's polynomial (``brentq`` to a few
ulps); the core loop then redoes the step only up to the crossing and restarts the solver on the
other side, so that a non-smooth right-hand side is never stepped across (as ``solve_ivp`` does
with its events, but restarting instead of stopping).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import brentq

from .. import _checks

__all__ = ["Events", "event_list"]

_EPS = np.finfo(float).eps


def event_list(events, system_events) -> list:
    """The event functions for ``simulate``'s ``events`` argument ("auto", None/False or callables)."""
    if isinstance(events, str):
        _checks.choice(events, "events", ("auto",))
        return list(system_events)
    if events is None or events is False:
        return []
    out = [events] if callable(events) else events
    try:
        out = list(out)
    except TypeError:
        raise TypeError(f"events must be 'auto', None, or a sequence of callables g(t, x), got {events!r}") \
            from None
    if not all(callable(g) for g in out):
        raise TypeError("events must be 'auto', None, or a sequence of callables g(t, x)")
    return out


def _noise_tolerance(g, y0, atol, rtol) -> float:
    """|g| below which a sign change is numerical noise: atol propagated through g's gradient."""
    if hasattr(g, "atol"):
        return float(g.atol)
    g0 = float(g(0.0, y0))
    tol = 0.0
    for i in range(y0.size):
        dx = 1e-6 * max(abs(y0[i]), atol[i] / rtol, 1e-300)
        yp = y0.copy()
        yp[i] += dx
        tol += abs(float(g(0.0, yp)) - g0) / dx * atol[i]
    return tol


class Events:
    """The event functions of a run, the side of each surface the run is on, and the records.

    Parameters
    ----------
    funcs : list of callables ``g(t, x) -> float``
        Their ``direction`` (+1/-1/0), ``terminal`` and ``name`` attributes are honoured.
    y0 : (n,) array
        The state at t = 0.
    atol, rtol : the run's tolerances (for the noise level of each g).
    event_atol : float or sequence, optional
        Explicit noise levels instead.
    max_events : int
        Location is switched off after this many events (a chattering switch).
    """

    def __init__(self, funcs: list[Callable], y0, atol, rtol, event_atol=None, max_events: int = 10_000):
        self.funcs = funcs
        self.direction = [float(getattr(g, "direction", 0.0)) for g in funcs]
        self.terminal = [bool(getattr(g, "terminal", False)) for g in funcs]
        self.names = [getattr(g, "name", None) or getattr(g, "__name__", f"event{i}") for i, g in enumerate(funcs)]
        if event_atol is None:
            self.tol = [_noise_tolerance(g, y0, atol, rtol) for g in funcs]
        else:
            tol = np.asarray(event_atol, dtype=float)
            if tol.ndim > 1 or (tol.ndim == 1 and tol.size != len(funcs)) or not np.all(np.isfinite(tol)) \
                    or np.any(tol < 0):
                raise ValueError(f"event_atol must be a non-negative number or {len(funcs)} of them, "
                                 f"got {event_atol!r}")
            self.tol = np.broadcast_to(tol, (len(funcs),)).tolist()
        self.g_prev = [float(g(0.0, y0)) for g in funcs]
        self.side = [np.sign(v) for v in self.g_prev]
        self.max_events = max_events
        self.records: list = []
        self.active = bool(funcs)

    def crossing(self, t_old, t_new, y_new, poly):
        """The first crossing in the step [t_old, t_new] as (t_e, index, new sign), or None.

        ``poly(t)`` is the step's polynomial.  Sign changes that are noise (|g| at both ends below
        the tolerance), the first sign of a surface started on, or in an ignored direction only
        move the side the run is on.
        """
        hit = None
        for i, g in enumerate(self.funcs):
            gn = float(g(t_new, y_new))
            go, self.g_prev[i] = self.g_prev[i], gn
            sg = np.sign(gn)
            if sg == 0 or sg == self.side[i]:
                continue
            if self.side[i] == 0 or max(abs(gn), abs(go)) <= self.tol[i] or \
                    (self.direction[i] != 0 and self.direction[i] * sg < 0):
                self.side[i] = sg
                continue
            te = self._locate(g, poly, t_old, t_new, sg)
            if hit is None or te < hit[0]:
                hit = (te, i, sg)
        return hit

    @staticmethod
    def _locate(g, poly, t_old, t_new, sg):
        def gz(t):
            return float(g(t, poly(t)))
        ga = gz(t_old)
        if ga == 0 or np.sign(ga) == sg:
            return t_old  # already across at the step start
        return brentq(gz, t_old, t_new, xtol=4 * _EPS * max(1.0, abs(t_new)), rtol=4 * _EPS)

    def record(self, te, i, sg):
        self.records.append({"t": float(te), "index": int(i), "name": self.names[i], "direction": int(sg)})

    def restarted(self, t, y, i=None, sg=None):
        """The run restarts at (t, y) on the new side ``sg`` of surface i (None: no surface was
        crossed, e.g. a restart on a stop); the others re-read."""
        for j, g in enumerate(self.funcs):
            self.g_prev[j] = float(g(t, y))
            if j != i and np.sign(self.g_prev[j]) != 0 and abs(self.g_prev[j]) > self.tol[j]:
                self.side[j] = np.sign(self.g_prev[j])
        if i is not None:
            self.side[i] = sg  # the switched side, even if g(te) rounds to the old one
        if len(self.records) >= self.max_events:
            self.active = False
