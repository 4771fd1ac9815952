"""``delaystab chart MODEL --x NAME=LO:HI:N --y NAME=LO:HI:N``: the stability chart over two
parameters (spectral abscissa, exact crossing curves, unstable-root counts)."""
from __future__ import annotations

import sys
import time

import numpy as np

from .. import charts as _charts
from .. import models as _models
from .._checks import MAX_GRID_CELLS
from ._common import (MODEL_HELP, PROG, CLIError, Progress, add_command, check_figure_path, check_jobs,
                      check_writable, model_from_args, model_parameter_names, model_units, one_line,
                      parse_range, save_figure, say, unknown_parameter, use_agg, write_with)

ORDER = 30

EPILOG = f"""examples:
  delaystab chart ehs --x k=1:60:120 --y tau0=0.001:0.08:100 -o ehs-chart.png
  delaystab chart ehs-primary --x k=1:100:50 --y tau0=0.001:0.05:50 --json chart.json --npz chart.npz
  delaystab chart ehs-two-delays --x tau0=0.001:0.05:60 --y tau_f=0.001:0.05:60 --jobs 2 -o c.svg

ranges are NAME=LO:HI:N in SI units with LO < HI and N >= 2 grid points (values may be
expressions: pi/2/0.01); at most {MAX_GRID_CELLS} cells in all"""


def add_parser(subparsers, common_parents):
    sp = add_command(subparsers, "chart", "stability chart over two parameters (spectral abscissa, "
                     "boundaries, counts)", EPILOG, common_parents)
    sp.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    sp.add_argument("--x", required=True, metavar="NAME=LO:HI:N", help="horizontal axis, e.g. k=1:60:120")
    sp.add_argument("--y", required=True, metavar="NAME=LO:HI:N",
                    help="vertical axis, e.g. tau0=0.001:0.08:100")
    sp.add_argument("-o", "--output", metavar="FIG", help="chart figure (.png, .svg, .pdf)")
    sp.add_argument("--json", metavar="FILE", help="write the chart as JSON")
    sp.add_argument("--npz", metavar="FILE", help="write the chart arrays as NumPy .npz")
    sp.add_argument("--jobs", "-j", type=int, metavar="N", help="worker processes (default 1)")
    sp.add_argument("--position-loop", action="store_true",
                    help="chart the position loop alone: the hydraulic models' decoupled "
                         "mean-pressure (leakage) mode removed exactly (form='reduced'); the "
                         "crossing curves are the same, the colour shows the position loop")
    return sp


def run(args) -> int:
    check_jobs(args.jobs)
    if args.output:
        check_figure_path(args.output)
    for opt, p in (("--json", args.json), ("--npz", args.npz)):
        if p:
            check_writable(p, opt)
    if args.npz and not args.npz.endswith(".npz"):
        raise CLIError(f"--npz: the file name must end with .npz, got {args.npz!r}")
    model = model_from_args(args)
    units = model_units(model)
    xr = parse_range(args.x, "--x", units)
    yr = parse_range(args.y, "--y", units)
    if xr[3] * yr[3] > MAX_GRID_CELLS:
        raise CLIError(f"--x/--y: {xr[3]} x {yr[3]} = {xr[3] * yr[3]} cells exceed the limit of "
                       f"{MAX_GRID_CELLS}")
    known = model_parameter_names(model)
    for opt, name in (("--x", xr[0]), ("--y", yr[0])):
        if name not in known:
            raise unknown_parameter(name, model, opt)
    if args.position_loop and not isinstance(model, _models.HydraulicModel):
        raise CLIError(f"--position-loop applies to the hydraulic models (their mean-pressure mode); "
                       f"{model.name!r} has none")
    if xr[0] == yr[0]:
        raise CLIError(f"--x and --y must be different parameters, both are {xr[0]!r}")
    progress = Progress("chart", enabled=not args.quiet)
    t0 = time.perf_counter()
    try:
        kw = {"fixed": {"form": "reduced"}} if args.position_loop else {}
        chart = _charts.stability_chart(model, x=xr, y=yr, progress=progress, jobs=args.jobs or 1,
                                        **kw)
    except (ValueError, TypeError) as exc:
        raise CLIError(f"chart: {one_line(exc)}") from None
    finally:
        progress.close()
    elapsed = time.perf_counter() - t0
    if args.json:
        write_with(args.json, chart.save_json, "--json")
    if args.npz:
        write_with(args.npz, chart.save_npz, "--npz")
    if args.output:
        use_agg()
        primary = {xr[0], yr[0]} == {"k", "tau0"}  # the primary boundary k tau0 = pi/2 + 2 pi m
        save_figure(chart.plot(analytic=primary), args.output)
    nu = np.asarray(chart.n_unstable)
    frac = float(np.mean(nu == 0)) if nu.size else float("nan")
    failed = np.asarray(chart.failed)
    say(args, f"{model.name}: {xr[0]} in [{xr[1]:g}, {xr[2]:g}] x {yr[0]} in "
              f"[{yr[1]:g}, {yr[2]:g}], {xr[3]}x{yr[3]} cells in {elapsed:.2f} s",
        f"stable cells: {frac * 100:.1f}%; max unstable roots in the window: "
        f"{int(nu.max()) if nu.size else 0}; boundary curves: {len(chart.boundaries)}"
        + (f"; FAILED cells: {int(failed.sum())}" if failed.any() else ""))
    if isinstance(model, _models.HydraulicModel) and not args.position_loop:
        say(args, "colour: the abscissa of all modes, whose stable part the decoupled mean-pressure "
                  "(leakage) mode caps; --position-loop charts the position loop alone (same "
                  "crossing curves)")
    written = [p for p in (args.output, args.json, args.npz) if p]
    say(args, "wrote " + ", ".join(written) if written else
        "(no output file: use -o chart.png, --json FILE or --npz FILE to save the chart)")
    if failed.any():
        print(f"{PROG} chart: {int(failed.sum())} of {failed.size} cells failed (NaN in the "
              f"outputs); first: {one_line(chart.errors[0]['message'], 200)}", file=sys.stderr)
        return 1
    return 0
