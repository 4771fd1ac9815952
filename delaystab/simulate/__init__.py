"""Time integration of delay differential equations (method of steps with a continuous past).

``simulate`` integrates a ``LinearDDE``, a ``NonlinearDDE`` or a model of ``delaystab.models``
from a history on t <= 0 up to ``t_end``; ``simulate_batch`` integrates many runs of one structure
as one stacked system.  The design (DESIGN.md §4, "Simulation"), one module per concept:

* ``_core``: the front door and the loop -- **one solver object, stepped** with
  ``max_step <= min(delay)``, so every delayed argument t - tau of a stage lies in the already
  integrated past (measured 2x (Radau) to 10x (LSODA) faster than restarting ``solve_ivp`` on
  every interval); failures keep the partial result and say what happened ("diverged at t = ...");
* ``_history``: the given history and the accepted steps as polynomial segments, read back by the
  right-hand side; ``_dense``: the vectorised ``DenseSolution`` of a result;
* ``_steppers``: the only code that touches a scipy solver's internals (each step's polynomial, a
  solver continued past a breaking point, a batch's per-run error norm);
* ``_breaking``: **breaking points** -- the jump of x' at t = 0 reappears in the higher derivatives
  at t = sum_j n_j tau_j; the solver lands exactly there;
* ``_events``: **events** for switching surfaces (``NonlinearDDE.events``: the valve x5 = 0, the
  velocity x2 = 0 of a friction law): a crossing is located on the step's polynomial, the step is
  redone up to it and the solver restarts on the other side;
* ``_stops``: **stops** -- a declared bound the right-hand side holds (the spool at +-x5max) is a
  constraint: its contact is located like an event and the run restarts exactly on it;
* ``_limits``: the declared physical bounds a run reached (end stops, cavitation);
* ``_problem``, ``_inputs``: the system, its reference or forcing, as one right-hand side;
* ``_batch``: the stacked sweep; ``_result``: ``SimulationResult`` and ``SimulationError``.
"""
from __future__ import annotations

from ._batch import simulate_batch
from ._breaking import breaking_points
from ._core import simulate
from ._dense import DenseSolution
from ._inputs import step_input
from ._result import SimulationError, SimulationResult

__all__ = ["simulate", "simulate_batch", "SimulationResult", "SimulationError", "DenseSolution",
           "breaking_points", "step_input"]
