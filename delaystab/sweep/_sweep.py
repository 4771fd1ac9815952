"""``sweep()``: Monte Carlo over parameter tolerances, in chunks, on any executor."""
from __future__ import annotations

import concurrent.futures as cf
import inspect
import sys
import time
from collections.abc import Mapping

import numpy as np

from .. import _checks
from ._checkpoint import Checkpoint
from ._evaluate import ModelFamily, evaluate_points, reference_roots
from ._sampling import Plan, box, check_distributions, check_plan, describe, reference_points
from .result import SweepResult

__all__ = ["sweep"]

_WINDOW = 64   # chunks in flight on an executor (bounds the parent's memory for any n)


class _Progress:
    """Progress of the sweep: a text bar on stderr or a callback ``progress(done, total)``."""

    def __init__(self, progress, total):
        self.total, self.done = total, 0
        self.cb = progress if callable(progress) and not isinstance(progress, bool) else None
        self.bar = self.cb is None and (progress is True or (
            progress is None and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()))
        self.t0 = time.perf_counter()

    def __call__(self, k):
        self.done += k
        if self.cb is not None:
            self.cb(self.done, self.total)
        elif self.bar:
            w = 30
            f = int(w * self.done / max(self.total, 1))
            sys.stderr.write(f"\rsweep [{'#' * f}{'.' * (w - f)}] {self.done}/{self.total} "
                             f"{time.perf_counter() - self.t0:6.1f} s")
            if self.done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _family(model_or_family):
    """(family callable, model or None)."""
    if isinstance(model_or_family, str):
        from .. import models  # the model registry: a lower layer
        model_or_family = models.get(model_or_family)
    if _checks.is_model(model_or_family):
        return ModelFamily(model_or_family), model_or_family
    if callable(model_or_family):
        return model_or_family, None
    raise TypeError("model_or_family must be a delaystab model, a model name, or a callable "
                    f"family(**parameters) -> LinearDDE; got {type(model_or_family).__name__}")


def _check_names(model, names, fixed):
    if model is None:
        return
    known = set(model.parameters) | set(getattr(model, "aliases", {}) or {})
    for nm in names:
        if nm not in known:
            raise ValueError(f"distributions: unknown parameter {nm!r} of model {model.name!r}; "
                             f"known parameters: {', '.join(sorted(known))}")
    extra = {p for p in inspect.signature(model.linear_dde).parameters if p != "overrides"}
    for nm in fixed:
        if nm not in known and nm not in extra:
            raise ValueError(f"fixed: unknown argument {nm!r} of model {model.name!r}; known: "
                             f"{', '.join(sorted(known | extra))}")


def _fingerprint(model, family, fixed, dists, n, seed, sampling, chunk_size):
    import delaystab
    if model is not None:
        ident = {"model": model.name, "model_parameters": dict(model.parameters)}
    else:
        ident = {"model": f"{getattr(family, '__module__', '?')}."
                          f"{getattr(family, '__qualname__', type(family).__name__)}"}
    return {"format": 1, "version": delaystab.__version__, **ident, "fixed": fixed,
            "distributions": {k: describe(v) for k, v in dists.items()}, "n": n, "seed": seed,
            "sampling": sampling, "chunk_size": chunk_size}


def _units(model, names) -> dict:
    if model is None:
        return {}
    units = dict(model.parameters.units)
    alias_units = getattr(model, "alias_units", None)
    if callable(alias_units):
        units.update(alias_units())
    return {k: str(units[k]) for k in names if units.get(k)}


def _fill(arrays, errors, a, out):
    for k, v in out.items():
        if k == "errors":
            errors.extend((a + int(j), str(msg)) for j, msg in v)
        else:
            arrays[k][a:a + len(v)] = v


def sweep(model_or_family, distributions, n, *, seed=0, executor=None, checkpoint=None,
          progress=None, fixed=None, sampling="random", chunk_size=1024) -> SweepResult:
    r"""Probability of instability over parameter tolerances (Monte Carlo, certified per sample).

    Every sample of the parameters is a point of the family; its characteristic roots are found in
    batches: Newton on the scalar quasi-polynomial det Delta(s) (eqs. (12)/(17) for the primary
    models, the 5 x 5 determinant of the linearised (3) for the EHS) vectorised over the
    samples of a chunk, from the roots of reference spectra, then a certified argument-principle
    count right of a line just below the rightmost root proves that no root was missed;
    ``count_roots`` (ball arithmetic) decides samples with a root on the axis, and
    ``spectrum`` those the batch cannot.

    Parameters
    ----------
    model_or_family : model, str or callable
        A model of ``delaystab.models`` (or its name), or ``family(**parameters) -> LinearDDE``
        (or ``QuasiPolynomial``).
    distributions : dict
        ``{parameter name: frozen scipy.stats distribution}``, e.g.
        ``{"B": scipy.stats.norm(1.4e9, 1.4e8), "tau0": scipy.stats.uniform(0.06, 0.04)}``;
        for a model the names are those of ``model.parameters`` (or its aliases).
    n : int
        Number of samples, 1 .. 1e8, and at most 2 GB of per-sample results
        (``8 d + 35`` bytes per sample for d parameters: 33 million for d = 3).
    seed : int
        Seed of the design: the samples, and so the result, depend only on (seed, n, sampling,
        chunk_size), never on the executor or the number of workers.
    executor : concurrent.futures.Executor, optional
        Runs the chunks (a ``ProcessPoolExecutor``, ``dask.distributed.Client.get_executor()``,
        ...); default: in this process.
    checkpoint : str or os.PathLike, optional
        Directory where each finished chunk is saved atomically; a later call with the same
        arguments and path resumes, computing only the missing chunks.
    progress : bool or callable, optional
        True: a progress bar on stderr (default: when stderr is a terminal); a callable is
        called as ``progress(done_samples, total_samples)`` after every chunk.
    fixed : dict, optional
        Keyword arguments given unchanged to every family call (numbers, or e.g.
        ``{"form": "reduced"}`` for a model).
    sampling : {'random', 'lhs', 'sobol'}
        Independent samples, a Latin hypercube, or scrambled Sobol points (``scipy.stats.qmc``),
        mapped through each distribution's inverse CDF.
    chunk_size : int
        Samples per chunk (the unit of work, of checkpointing and of the random streams).

    Returns
    -------
    SweepResult
        ``.parameters``, ``.abscissa``, ``.n_unstable``, ``.certified`` per sample;
        ``.probability_unstable``, ``.confidence_interval`` (95 %, Clopper-Pearson), ``.worst``.

    Raises
    ------
    TypeError, ValueError
        Bad arguments (the message names the argument and what it must be), a checkpoint of a
        different run, or a family that refuses every reference point.
    KeyboardInterrupt
        On SIGINT the chunks not yet started are cancelled (finished ones stay in the checkpoint).

    Notes
    -----
    Samples the family refuses (``ValueError``, e.g. a negative bulk modulus drawn from a
    normal distribution) are marked ``failed`` and left out of the probability (``.n_valid``);
    any other exception from the family stops the sweep.  A sample with a root on the imaginary
    axis counts as not stable.

    Examples
    --------
    >>> import scipy.stats as st
    >>> import delaystab as ds
    >>> from delaystab.sweep import sweep
    >>> m = ds.models.get("ehs-primary")
    >>> r = sweep(m, {"tau0": st.uniform(0.05, 0.07)}, 2000, seed=1)
    >>> round(r.probability_unstable, 2)     # exact: (0.12 - pi / (2 k)) / 0.07 = 0.4541
    0.45
    >>> bool(r.certified.all())
    True
    """
    t0 = time.perf_counter()
    family, model = _family(model_or_family)
    dists = check_distributions(distributions)
    names = tuple(dists)
    if fixed is None:
        fixed = {}
    elif not isinstance(fixed, Mapping):
        raise TypeError(f"fixed must be a dict of keyword arguments, got {type(fixed).__name__}")
    fixed = dict(fixed)
    clash = sorted(set(fixed) & set(names))
    if clash:
        raise ValueError(f"fixed and distributions both give {', '.join(map(repr, clash))}")
    _check_names(model, names, fixed)
    n, seed, sampling, chunk_size = check_plan(n, seed, sampling, chunk_size, len(names))
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError(f"executor must be a concurrent.futures.Executor (with submit()), got "
                        f"{type(executor).__name__}")
    if progress is not None and not isinstance(progress, bool) and not callable(progress):
        raise TypeError(f"progress must be True, False, None or a callable, got {progress!r}")

    ckpt = None
    if checkpoint is not None:      # before any work: a bad path or another run's fails fast
        ckpt = Checkpoint(checkpoint, _fingerprint(model, family, fixed, dists, n, seed, sampling,
                                                   chunk_size))
    lo, hi = box(dists)
    refs = reference_roots(family, fixed, names, reference_points(dists), lo, hi)
    plan = Plan(n, len(names), seed, sampling, chunk_size)
    arrays = {"abscissa": np.full(n, np.nan), "root": np.full(n, np.nan + 0j),
              "n_unstable": np.full(n, -1, dtype=np.int64), "on_axis": np.zeros(n, bool),
              "certified": np.zeros(n, bool), "method": np.zeros(n, dtype=np.int8)}
    params = np.empty((n, len(names)), order="F")   # columns are the result's arrays (no copy)
    errors: list = []
    bar = _Progress(progress, n)
    todo = []
    resumed = resumed_samples = 0
    for c in range(plan.n_chunks):
        a, b = plan.bounds(c)
        vals = plan.values(c, dists)
        params[a:b] = vals
        out = ckpt.load(c, vals) if ckpt is not None else None
        if out is None:
            todo.append(c)
        else:
            _fill(arrays, errors, a, out)
            resumed += 1
            resumed_samples += b - a
    if resumed:
        bar(resumed_samples)

    def finish(c, out):
        a, b = plan.bounds(c)
        if ckpt is not None:
            ckpt.save(c, params[a:b], out)
        _fill(arrays, errors, a, out)
        bar(b - a)

    def task(c):
        a, b = plan.bounds(c)
        return (family, fixed, names, params[a:b], refs)

    if executor is None:
        for c in todo:
            finish(c, evaluate_points(*task(c)))
    else:
        _run_on(executor, todo, task, finish)
    errors.sort()
    result = SweepResult(
        names=names, parameters={k: params[:, j] for j, k in enumerate(names)},
        errors=errors[:20], distributions={k: describe(v) for k, v in dists.items()},
        box={k: (float(lo[j]), float(hi[j])) for j, k in enumerate(names)}, seed=seed,
        sampling=sampling, model=getattr(model, "name", None), fixed=fixed,
        units=_units(model, names),
        settings={"chunk_size": chunk_size, "n_chunks": plan.n_chunks,
                  "resumed_chunks": resumed, "computed_chunks": len(todo),
                  "executor": None if executor is None else type(executor).__name__,
                  "reference_points": int(len(refs.points)),
                  "checkpoint": None if ckpt is None else str(ckpt.path),
                  "elapsed_s": time.perf_counter() - t0},
        **arrays)
    return result


def _run_on(executor, todo, task, finish):
    """Submit the chunks with at most ``_WINDOW`` in flight; on any exception or SIGINT cancel
    what has not started and re-raise (finished chunks are already saved)."""
    queue = list(todo)[::-1]
    pending: dict = {}
    try:
        while queue or pending:
            while queue and len(pending) < _WINDOW:
                c = queue.pop()
                pending[executor.submit(evaluate_points, *task(c))] = c
            done, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            failed = None
            # every finished chunk is kept (checkpointed) before a failed one in the same batch
            # is raised: a dead worker breaks all pending futures at once
            for f in sorted(done, key=pending.get):
                c = pending.pop(f)
                exc = f.exception() if not f.cancelled() else cf.CancelledError()
                if exc is None:
                    finish(c, f.result())
                elif failed is None:
                    failed = (c, exc)
            if failed is not None:
                c, exc = failed
                if hasattr(exc, "add_note"):
                    exc.add_note(f"delaystab.sweep: raised in chunk {c}")
                raise exc
    except BaseException:
        for f in pending:
            f.cancel()
        raise
