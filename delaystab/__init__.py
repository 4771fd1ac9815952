"""delaystab: stability, margins and simulation of linear time-delay systems and of the hydraulic
servomechanism models of the source paper (MHS/EHS with state, control and measurement delays).

The public names are listed in ``__all__``; DESIGN.md §3 says which are stable.
"""
from .systems import LinearDDE, QuasiPolynomial, NonlinearDDE
from .spectrum import spectrum, Spectrum, rightmost, stable
from .certify import count_roots, count_in_disk, root_bound, RootCount
from .frequency import (DelayedLoop, DDELoop, margins, pade_margins, nyquist, bode, Margins,
                        PadeMargins, NyquistResult, BodeResult)
from .charts import stability_chart, Chart, critical_delay, CriticalDelay
from .simulate import simulate, simulate_batch, SimulationResult
from .design import tune, TuneResult
from .sweep import sweep, SweepResult, worst_case, critical_delay_sensitivity, DelaySensitivity
from . import design, models

__version__ = "0.1.0"

__all__ = ["LinearDDE", "QuasiPolynomial", "NonlinearDDE",
           "spectrum", "Spectrum", "rightmost", "stable",
           "count_roots", "count_in_disk", "root_bound", "RootCount",
           "DelayedLoop", "DDELoop", "margins", "pade_margins", "nyquist", "bode", "Margins",
           "PadeMargins", "NyquistResult", "BodeResult",
           "stability_chart", "Chart", "critical_delay", "CriticalDelay",
           "simulate", "simulate_batch", "SimulationResult",
           "tune", "TuneResult", "sweep", "SweepResult", "worst_case", "critical_delay_sensitivity",
           "DelaySensitivity",
           "design", "models"]
