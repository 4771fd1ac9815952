"""``delaystab simulate MODEL --t-end T``: the time response to a reference step (nonlinear model,
or its linearisation with ``--linear``)."""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from ..simulate import simulate as _simulate_run
from ..report.units import state_units
from ._common import (MODEL_HELP, PROG, CLIError, add_command, check_figure_path, check_writable,
                      model_from_args, one_line, save_figure, say, use_agg, write_json, write_with)

ORDER = 50
DEFAULT_ROD_STEP = 1e-3  # m: the default step moves the rod by 1 mm

EPILOG = """examples:
  delaystab simulate ehs --t-end 0.5 -o response.png     1 mm rod step (the default step)
  delaystab simulate ehs --t-end 0.2 --step 0.05 --csv response.csv
  delaystab simulate ehs --t-end 0.3 --linear --set tau0=0.03 -o linear.png

--step R is the reference step at t = 0 in the model's input unit: volts for the EHS models
(the transducer's x = kT x1, so R = kT * 1 mm moves the rod by 1 mm), metres of input
displacement for the MHS models.  Without --step the step moves the rod by 1 mm."""


def add_parser(subparsers, common_parents):
    sp = add_command(subparsers, "simulate", "time response to a reference step (nonlinear, or "
                     "linearised with --linear)", EPILOG, common_parents)
    sp.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    sp.add_argument("--t-end", type=float, required=True, metavar="T", help="final time (s)")
    sp.add_argument("--step", type=float, metavar="R",
                    help="reference step at t = 0 in the model's input unit (V for EHS, m for "
                         "MHS; default: the step that moves the rod 1 mm)")
    sp.add_argument("--linear", action="store_true", help="simulate the linearised delay system")
    sp.add_argument("--method", metavar="M", help="integrator (Radau, BDF, LSODA, RK45, ...)")
    sp.add_argument("--rtol", type=float, metavar="R", help="relative tolerance")
    sp.add_argument("-o", "--output", metavar="FIG", help="response plot (.png, .svg, .pdf)")
    sp.add_argument("--csv", metavar="FILE", help="write t and the states as CSV (SI units)")
    sp.add_argument("--json", metavar="FILE", help="write the result as JSON")
    return sp


def default_step(model) -> float:
    """The reference step that moves the rod by 1 mm at steady state (x = kT x1 for the EHS)."""
    return DEFAULT_ROD_STEP * float(model.parameters.get("kT", 1.0))


def _linear_step_input(model, size: float):
    """u(t) of the linearised loop for a reference step of ``size`` at t = 0 (model.reference_input)."""
    terms = [(float(d), np.asarray(b, dtype=float)) for d, b in model.reference_input()]

    def u(t):
        return sum((b * size for d, b in terms if t >= d), np.zeros_like(terms[0][1]))
    u.discontinuities = sorted({d for d, _ in terms})
    return u


def run(args) -> int:
    if not (math.isfinite(args.t_end) and args.t_end > 0):
        raise CLIError(f"--t-end must be a positive number of seconds, got {args.t_end!r}")
    if args.step is not None and not math.isfinite(args.step):
        raise CLIError(f"--step must be a finite number, got {args.step!r}")
    if args.rtol is not None and not (math.isfinite(args.rtol) and 0 < args.rtol < 1):
        raise CLIError(f"--rtol must be in (0, 1), got {args.rtol!r}")
    if args.output:
        check_figure_path(args.output)
    for opt, p in (("--csv", args.csv), ("--json", args.json)):
        if p:
            check_writable(p, opt)
    model = model_from_args(args)
    step = default_step(model) if args.step is None else args.step
    kw = {"on_failure": "return"}  # a run that stops early is written and reported (exit 1)
    if args.rtol is not None:
        kw["rtol"] = args.rtol
    if args.method:
        kw["method"] = args.method
    system = model
    try:
        if args.linear:
            system = model.linear_dde()
            kw["input"] = _linear_step_input(model, step)
        else:
            kw["input"] = step
    except (ValueError, TypeError, NotImplementedError) as exc:
        raise CLIError(f"cannot set up the {'linearised ' if args.linear else ''}model: "
                       f"{one_line(exc)}") from None
    note = not args.quiet and sys.stderr.isatty()
    if note:
        sys.stderr.write(f"simulating {model.name} to t = {args.t_end:g} s ...")
        sys.stderr.flush()
    t0 = time.perf_counter()
    try:
        res = _simulate_run(system, args.t_end, **kw)
    except (ValueError, TypeError) as exc:
        raise CLIError(f"simulate: {one_line(exc)}") from None
    finally:
        if note:
            sys.stderr.write("\n")
    elapsed = time.perf_counter() - t0
    if args.csv:
        write_with(args.csv, res.to_csv, "--csv")
    if args.json:
        write_json(args.json, {"model": model.name, "overrides": args.overrides,
                               "step": step, "step_unit": model.input_unit, "linear": args.linear,
                               "result": res})
    if args.output:
        use_agg()
        save_figure(res.plot(), args.output)
    if not args.quiet:
        _print_summary(args, model, res, step, elapsed)
    if not res.success:
        print(f"{PROG} simulate: the simulation did not reach t_end: {one_line(res.message)}",
              file=sys.stderr)
        return 1
    return 0


def _print_summary(args, model, res, step, elapsed):
    x = np.asarray(res.x)
    names = list(res.state_names)
    units = state_units(model, names)
    rod = step / float(model.parameters.get("kT", 1.0))
    what = (f"reference step {step:.6g} {model.input_unit} at t = 0"
            + (f" (= {rod * 1e3:.4g} mm of rod travel at kT = {model.parameters['kT']:.6g} V/m)"
               if "kT" in model.parameters else ""))
    print(f"{model.name}{' (linearised: deviations from the operating point)' if args.linear else ''}: "
          f"{what}; t in [0, {res.t_reached:.6g}] s, {len(res.t)} samples, {elapsed:.2f} s wall time"
          + ("" if res.success else f" (FAILED: {one_line(res.message)})"))
    print(f"{'state':>8}  {'unit':>5}  {'x(0)':>13}  {'x(t_end)':>13}  {'min':>13}  {'max':>13}")
    for i, n in enumerate(names[: x.shape[0]]):
        xi = x[i]
        print(f"{n:>8}  {units[i]:>5}  {xi[0]:>13.6g}  {xi[-1]:>13.6g}  {xi.min():>13.6g}  "
              f"{xi.max():>13.6g}")
    for note in res.notes:  # stroke limits reached, cavitation, ... (the simulator's sentences)
        print(f"note: {one_line(note, 300)}")
    for name, (lo, hi) in (res.bounds_violations or {}).items():
        print(f"warning: {name} left its physical range (reached {lo:.4g} ... {hi:.4g}): the model "
              "does not describe this (saturation/cavitation); use a smaller --step")
    written = [p for p in (args.output, args.csv, args.json) if p]
    if written:
        say(args, "wrote " + ", ".join(written))
