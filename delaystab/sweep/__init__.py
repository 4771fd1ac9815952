"""Monte Carlo over parameter tolerances: probability of instability and worst cases.

``sweep(model_or_family, {name: scipy.stats frozen distribution}, n)`` samples the parameters,
finds every sample's rightmost characteristic roots in batches (vectorised Newton on the scalar
quasi-polynomial, a certified batch argument-principle count, ``count_roots``/``spectrum`` where
the batch cannot decide) and returns a :class:`SweepResult` with the probability of instability and
its confidence interval.  Chunks run on any ``concurrent.futures.Executor`` (dask included) with
results independent of the executor, and resume from a checkpoint directory.

The modules: ``_sampling`` (distributions, designs, chunk plan), ``_batch`` (the batch kernel),
``_detbatch`` (batched determinant expansion), ``_evaluate`` (one chunk), ``_checkpoint``,
``_sweep`` (the driver), ``result`` (``SweepResult``), ``worst`` (worst-case search and
critical-delay sensitivities).
"""
from ._sweep import sweep
from .result import SweepResult, binomial_interval
from .worst import DelaySensitivity, WorstCase, critical_delay_sensitivity, worst_case

__all__ = ["sweep", "SweepResult", "binomial_interval", "worst_case", "WorstCase",
           "critical_delay_sensitivity", "DelaySensitivity"]
