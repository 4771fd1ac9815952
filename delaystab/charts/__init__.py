r"""Stability charts of a two-parameter family of linear delay systems.

``stability_chart(family, x=(name, lo, hi, nx), y=(name, lo, hi, ny))`` computes, on the grid of
cell centres (x_i, y_j):

* the spectral abscissa and the number of unstable roots of every cell (grid fill, ``_grid``:
  Newton tracking of the rightmost roots from cell to cell, batched over a row, on the scalar
  quasi-polynomial of affine rows (``_qp``) or the characteristic matrix (``_tracking``), with
  collocation where tracking cannot be trusted),
* the exact *crossing curves* where a characteristic root lies on the imaginary axis
  (det Delta(i omega; x, y) = 0), each point carrying its crossing frequency omega: in closed form
  for loop-form models on (k, tau0) (``_closed_form``, from :mod:`delaystab.exact`), by
  continuation otherwise (``_boundaries``),
* the *regions* the curves cut the window into (``_regions``), each with the certified number of
  unstable roots of one spectrum at a representative point, cross-checked against the crossing
  directions and against the per-cell counts.

Methods: DESIGN.md section 4, "Charts"; the module docstrings of the pieces say more.
"""
from __future__ import annotations

import time

import numpy as np

from .. import _checks, collocation
from .._linalg import balance_scaling, blas_single, matrix_root_bound, norm_table
from ._boundaries import BOUNDARY_RTOL, EdgeBook, Evaluator, continue_from_seeds, new_stats
from ._closed_form import closed_form_curves
from ._critical import CriticalDelay, critical_delay
from ._family import _Family, axis, grid_size, probe, probe_affine, probe_bilinear
from ._grid import _MAX_ERRORS, GRID_FIELDS, GridSpec, empty_grid
from ._parallel import Progress, run_strips, strips
from ._qp import verify_qp_on_family
from ._regions import build_regions
from ._result import Chart, ChartError, Curve, Region
from ._tracking import choose_N

__all__ = ["stability_chart", "Chart", "Curve", "Region", "ChartError", "critical_delay", "CriticalDelay"]


def stability_chart(family, x, y, *, fixed=None, jobs=1, executor=None, progress=None, n_track=6,
                    N=None, check_every=None, boundaries=True, units=None, chunk_rows=None,
                    affine="auto", max_curve_steps=20000, quasipolynomial=True) -> Chart:
    r"""Stability chart of a two-parameter family of linear delay systems.

    Parameters
    ----------
    family : callable or delaystab model
        ``family(**{x_name: xv, y_name: yv, **fixed}) -> LinearDDE or QuasiPolynomial``, or a model
        from ``delaystab.models`` (its ``linear_dde`` is called; parameter names are the model's).
    x, y : tuple (name, lo, hi, n)
        The two axes: ``n >= 2`` grid points from ``lo`` to ``hi`` (cell centres); at most
        ``delaystab._checks.MAX_GRID_CELLS`` cells in all.  For a model, ``name`` is one of its
        parameters or an alias of one (``model.aliases``, e.g. the controller gain ``"kA"``
        that sets the loop gain k by eq. (10)); an alias and its target cannot both be given.
    fixed : dict, optional
        Values of other parameters of the family, passed through as given (numbers, or options
        such as ``{"form": "reduced"}`` or ``{"branch": "x5<0"}``).
    jobs : int
        Local worker processes for the grid fill (rows are spread over them).
    executor : concurrent.futures.Executor, optional
        Any executor (e.g. ``dask.distributed.Client(...).get_executor()``); overrides ``jobs``.
        Families that plain pickle cannot serialise (lambdas) are sent with cloudpickle.
    progress : None, bool or callable
        ``None``: a text bar on stderr if it is a terminal; ``False``: off; ``True``: on;
        a callable ``progress(done, total)`` is called instead (units: grid rows, plus one for the
        boundaries and one for the regions).
    n_track : int
        Rightmost roots tracked per cell (upper half-plane; conjugates implied).
    N : int, optional
        Collocation degree for the grid (default: the smallest degree whose rightmost roots agree
        with the next one at five probe points).
    check_every : int, optional
        Lattice spacing (rows and columns) of the collocation check cells of the grid fill
        (default 12; 24 when the rows run on the verified quasi-polynomial, whose Newton tracking
        is the same but whose collocation checks dominate the fill time).
    boundaries : bool
        Trace crossing curves and build regions (False: grid fill only).
    units : dict, optional
        Units of parameters {name: unit} (models provide theirs).
    chunk_rows : int, optional
        Rows per task (default: about three tasks per worker).
    affine : 'auto', True or False
        'auto': when the family's matrices and delays are verified affine in x on probe rows, build
        each row from its two end systems (re-verified at one extra cell per row); saves family calls.
    max_curve_steps : int
        Continuation steps per curve direction.
    quasipolynomial : bool
        For affine rows, run the grid's Newton iterations on the scalar quasi-polynomial
        det Delta(s) = sum_k p_k(s) e^{-h_k s} (coefficients interpolated exactly in x, verified
        against the family's characteristic function at random cells and points) instead of on the
        n x n characteristic matrix.  False: always the matrix path.

    Returns
    -------
    Chart

    Raises
    ------
    TypeError, ValueError
        Bad axes, a name that is not a parameter of the family, a family that raises or returns
        something else at a probe point -- before any work starts.
    ChartError
        No cell at all could be computed (a cell whose family call fails is marked in
        ``Chart.failed`` instead, its message in ``Chart.errors``).

    Examples
    --------
    The primary model x'(t) = -k x(t - tau) is stable iff k tau < pi/2 (Proposition 2):

    >>> import delaystab as ds
    >>> ch = ds.stability_chart(lambda k, tau: ds.LinearDDE([[0.0]], [(tau, [[-k]])]),
    ...                         x=("k", 0.2, 3.0, 10), y=("tau", 0.1, 1.5, 10), progress=False)
    >>> [r.count for r in sorted(ch.regions, key=lambda r: r.count)]
    [0, 2]
    >>> c = ch.boundaries[0]
    >>> bool(abs(c.x[0] * c.y[0] - 3.14159265 / 2) < 1e-6)
    True
    """
    t_start = time.perf_counter()
    _check_options(boundaries, units, chunk_rows, max_curve_steps, progress)
    with blas_single():  # the work here is on small matrices; workers limit their own BLAS
        fam, spec, probes, settings, surrogate, qp_note = _setup(family, x, y, fixed, jobs, executor, n_track,
                                                                 N, check_every, affine, quasipolynomial)
        ny = len(spec.ys)
        prog = Progress(progress, ny + (2 if boundaries else 0))
        bounds, chunk = strips(ny, jobs, executor, chunk_rows)
        settings["chunk_rows"] = chunk
        t_setup = time.perf_counter() - t_start
        grid, fill_diag, errors = _fill(spec, bounds, jobs, executor, prog)
        fill_diag.update(qp_note=qp_note, time_setup=t_setup)
        chart = _new_chart(fam, spec, grid, units, settings, fill_diag, errors)
        if grid["failed"].all():
            raise ChartError(f"no cell of the chart could be computed: {errors[0]['message']}", partial=chart,
                             cell=tuple(errors[0]["cell"]), params=errors[0]["params"])
        if boundaries:
            curves, book, bdiag = _trace_boundaries(fam, spec, grid, surrogate, max_curve_steps)
            prog(1)
            t_r = time.perf_counter()
            regions, labels, dist, rdiag = build_regions(fam, book, grid, spec.xs, spec.ys, spec.N, spec.M)
            prog(1)
            chart.boundaries, chart.regions = curves, regions
            chart.region_labels, chart.boundary_distance = labels, dist
            chart.diagnostics.update(bdiag, **rdiag, time_regions=time.perf_counter() - t_r)
            chart.diagnostics.update(_cell_counts(grid))
    chart.diagnostics["time_total"] = time.perf_counter() - t_start
    return chart


def _check_options(boundaries, units, chunk_rows, max_curve_steps, progress):
    _checks.flag(boundaries, "boundaries")
    if units is not None and not isinstance(units, dict):
        raise TypeError(f"units must be a dict {{parameter: unit}}, got {type(units).__name__}")
    if chunk_rows is not None:
        _checks.integer(chunk_rows, "chunk_rows", lo=1)
    _checks.integer(max_curve_steps, "max_curve_steps", lo=1, hi=10_000_000)
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise TypeError(f"progress must be None, True, False or a callable(done, total), got {progress!r}")


def _setup(family, x, y, fixed, jobs, executor, n_track, N, check_every, affine, quasipolynomial):
    """Checked arguments, the family and its probes, and the grid spec (no cell computed yet)."""
    xname, xlo, xhi, nx = axis(x, "x")
    yname, ylo, yhi, ny = axis(y, "y")
    grid_size(nx, ny)
    if fixed is not None and not isinstance(fixed, dict):
        raise TypeError(f"fixed must be a dict of parameter values, got {type(fixed).__name__}")
    jobs = _checks.integer(jobs, "jobs", lo=1, hi=256)
    if executor is not None and not hasattr(executor, "submit"):
        raise TypeError("executor must be a concurrent.futures.Executor (with .submit)")
    n_track = _checks.integer(n_track, "n_track", lo=1, hi=64)
    if N is not None:
        N = _checks.integer(N, "N", lo=collocation.N_MIN, hi=collocation.N_MAX)
    if check_every is not None:
        check_every = _checks.integer(check_every, "check_every", lo=1)
    if affine != "auto":
        affine = _checks.flag(affine, "affine")
    _checks.flag(quasipolynomial, "quasipolynomial")
    fam = _Family(family, xname, yname, fixed)
    fam.validate_names()
    xs, ys = np.linspace(xlo, xhi, nx), np.linspace(ylo, yhi, ny)
    probes = probe(fam, (xlo, xhi), (ylo, yhi))
    M = int(n_track)
    is_affine = bool(affine) if affine != "auto" else probe_affine(fam, xs, ys)
    # a family verified bilinear over the window: row ends and boundary derivatives from the surrogate
    surrogate = probe_bilinear(fam, (xlo, xhi), (ylo, yhi)) if affine is not False else None
    spec = GridSpec(fam, xs, ys, probes[0].n, M, int(N) if N is not None else choose_N(probes, M), 12,
                    is_affine, max(max(p.tau_max for p in probes), 1e-300), balance_scaling(probes[-1].matrices),
                    False, _omega_bound(probes), surrogate if is_affine else None,
                    # the delay-chain guard is off for loop-form models (1 + k G1(s) e^{-s tau0}, the
                    # delay outside the plant), whose charts keep the tracking + check-lattice cost
                    chain_guard=not fam.loop_form)
    qp_note = None
    if is_affine and quasipolynomial:
        spec.qp, qp_note = verify_qp_on_family(spec)
    spec.check_every = check_every if check_every is not None else (24 if spec.qp else 12)
    settings = dict(N=spec.N, n_track=M, check_every=spec.check_every, jobs=int(jobs),
                    executor=type(executor).__name__ if executor is not None else None,
                    affine_rows=bool(is_affine), quasipolynomial=bool(spec.qp),
                    boundary_rtol=BOUNDARY_RTOL, chain_guard=bool(spec.chain_guard))
    if affine is False:
        surrogate = probe_bilinear(fam, (xlo, xhi), (ylo, yhi))
    return fam, spec, probes, settings, surrogate, qp_note


def _omega_bound(probes):
    """|s| <= this for every root with Re s >= 0 of every probe (the one root bound of _linalg)."""
    return max(matrix_root_bound(norm_table(p.matrices), [t for t, _ in p.delays], 0.0)[0] for p in probes)


def _fill(spec, bounds, jobs, executor, prog):
    """The grid fill over the strips: (grid arrays, diagnostics, errors)."""
    ny, nx = len(spec.ys), len(spec.xs)
    grid = empty_grid((ny, nx))
    stats: dict = {}
    errors = []

    def absorb(res):
        j0, j1 = res["j0"], res["j1"]
        for k in GRID_FIELDS:
            if k in res:
                grid[k][j0:j1] = res[k][: j1 - j0]
        for k, v in res["stats"].items():
            stats[k] = max(stats.get(k, 0), v) if k == "max_residual" else stats.get(k, 0) + v
        seen = {e["message"] for e in errors}
        errors.extend(e for e in res["errors"] if e["message"] not in seen)

    t = time.perf_counter()
    run_strips(spec, bounds, jobs, executor, absorb, prog)
    diag = dict(cells=nx * ny, grid_max_residual=float(stats.get("max_residual", 0.0)),  # on the check rows
                tracking_misses=int(stats.get("n_misses", 0)),
                cells_backfilled=int(stats.get("n_backfilled", 0)),
                cells_refilled=int(stats.get("n_refills", 0)),
                cells_saturated=int(stats.get("n_saturated", 0)),
                cells_chain=int(stats.get("n_chain", 0)),
                family_calls_grid=int(stats.get("family_calls", 0)),
                qp_rows=int(stats.get("qp_rows", 0)), qp_expansions=int(stats.get("qp_expansions", 0)),
                qp_rejected=int(stats.get("qp_rejected", 0)),
                affine_rows=int(stats.get("affine_rows", 0)), cells_failed=int(grid["failed"].sum()),
                time_fill=time.perf_counter() - t, time_fill_cpu=float(stats.get("time", 0.0)))
    diag.update(_cell_counts(grid))
    errors.sort(key=lambda e: (e["cell"][1], e["cell"][0]))
    return grid, diag, errors[:_MAX_ERRORS]


def _cell_counts(grid):
    n_col = int(grid["collocated"].sum())
    return dict(cells_collocated=n_col, cells_tracked=int(grid["collocated"].size - n_col))


def _new_chart(fam, spec, grid, units, settings, diag, errors):
    x_unit, y_unit = fam.units_for(units)
    return Chart(x=spec.xs, y=spec.ys, x_name=fam.xname, y_name=fam.yname, abscissa=grid["abscissa"],
                 n_unstable=grid["n_unstable"], x_unit=x_unit, y_unit=y_unit, rightmost=grid["rightmost"],
                 collocated=grid["collocated"], oscillatory=grid["near"], operating_point=fam.nominal(),
                 failed=grid["failed"], errors=errors,
                 fixed=dict(fam.fixed), family=str(fam.label), settings=settings, diagnostics=diag)


def _trace_boundaries(fam, spec, grid, surrogate, max_curve_steps):
    """Crossing curves (closed form where it applies, continuation from grid seeds otherwise) and
    the book of their grid-line crossings."""
    t = time.perf_counter()
    xr, yr = (spec.xs[0], spec.xs[-1]), (spec.ys[0], spec.ys[-1])
    ny, nx = len(spec.ys), len(spec.xs)
    stats = new_stats()
    ev = Evaluator(fam, xr, yr, 1.0 / spec.tau_max, surrogate, spec.bal)
    book = EdgeBook(nx, ny)
    hab = 1.0 / (max(nx, ny) - 1)  # one cell per continuation step (grid crossings are refined exactly)
    wmax = 1.5 * spec.rbound
    curves = closed_form_curves(fam, ev, xr, yr, wmax, hab, book, stats, surrogate)
    closed = curves is not None
    curves = curves or []
    continue_from_seeds(ev, book, curves, grid, hab, max_curve_steps, stats, closed_form=closed,
                        N=spec.N, M=spec.M)
    diag = dict(boundaries=len(curves), boundary_points=int(sum(len(c) for c in curves)),
                boundary_max_residual=max((float(np.max(c.residuals)) for c in curves), default=0.0),
                boundary_kinds=sorted({c.kind for c in curves}),
                **{f"boundary_{k}": v for k, v in stats.items()},
                grid_crossings=int(sum(len(v) for v in book.rec.values())), omega_bound=wmax,
                family_calls_boundaries=ev.n_calls, bilinear_surrogate=surrogate is not None,
                time_boundaries=time.perf_counter() - t)
    if "closed_form_note" in stats:
        diag["closed_form_note"] = stats["closed_form_note"]
    return curves, book, diag
