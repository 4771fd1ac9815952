"""``delaystab margins MODEL``: exact gain, phase and delay margins of the open loop against its
Padé approximations, the Nyquist count, and the critical delay and gain read-outs."""
from __future__ import annotations

import sys

from .. import frequency as _frequency
from .._checks import MAX_PADE_ORDER
from ._common import (MODEL_HELP, PROG, CLIError, add_command, check_figure_path, check_writable,
                      model_from_args, one_line, parse_int_list, readouts, save_figure, say,
                      use_agg, write_json)

ORDER = 40

EPILOG = f"""examples:
  delaystab margins ehs                 exact gain/phase/delay margins and Pade orders 1,2,3,5,8
  delaystab margins ehs --pade 1,2,4 -o bode.png --nyquist nyquist.png
  delaystab margins ehs-primary --set k=50 --json margins.json

GM is a ratio, PM in degrees, DM (delay margin) in s: the extra delay in series at the break
point that the closed loop tolerates.  For an unstable closed loop DM = 0 and GM/PM are only the
distances to the nearest crossings.  Pade orders are at most {MAX_PADE_ORDER}."""


def add_parser(subparsers, common_parents):
    sp = add_command(subparsers, "margins", "exact gain, phase and delay margins vs Pade "
                     "approximations", EPILOG, common_parents)
    sp.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    sp.add_argument("--pade", metavar="ORDERS", default="1,2,3,5,8",
                    help="Pade orders to compare (default 1,2,3,5,8)")
    sp.add_argument("--json", metavar="FILE", help="write margins, Pade table and Nyquist as JSON")
    sp.add_argument("-o", "--output", metavar="FIG", help="Bode plot, exact and Pade (.png, .svg, .pdf)")
    sp.add_argument("--nyquist", metavar="FIG", help="Nyquist plot with the exact delay")
    sp.add_argument("--fail-unstable", action="store_true", help="exit 1 if the closed loop is unstable")
    return sp


def run(args) -> int:
    orders = parse_int_list(args.pade, "--pade", hi=MAX_PADE_ORDER)
    if args.output:
        check_figure_path(args.output)
    if args.nyquist:
        check_figure_path(args.nyquist, "--nyquist")
    if args.json:
        check_writable(args.json, "--json")
    model = model_from_args(args)
    try:
        loop = model.loop()
    except NotImplementedError as exc:
        raise CLIError(f"model {model.name!r} has no open loop: {one_line(exc)}") from None
    except (ValueError, TypeError) as exc:
        raise CLIError(f"cannot form the open loop: {one_line(exc)}") from None
    try:
        m = _frequency.margins(loop)
        pm = _frequency.pade_margins(loop, orders=orders)
    except (ValueError, TypeError) as exc:
        raise CLIError(f"margins: {one_line(exc)}") from None
    nyq = None
    if args.json or args.nyquist:
        try:
            nyq = _frequency.nyquist(loop)
        except (ValueError, ArithmeticError, RuntimeError) as exc:  # the tables are still useful
            if args.debug:
                raise
            print(f"{PROG} margins: warning: Nyquist analysis failed: {one_line(exc)}",
                  file=sys.stderr)
    if args.json:
        write_json(args.json, {"model": model.name, "overrides": args.overrides, "margins": m,
                               "pade": pm, "nyquist": nyq})
    if args.output or args.nyquist:
        use_agg()
    if args.output:
        save_figure(_frequency.bode(loop, orders=orders).plot(), args.output)
    if args.nyquist and nyq is not None:
        save_figure(nyq.plot(margins=m), args.nyquist, "--nyquist")
    if not args.quiet:
        tau0 = model.parameters.get("tau0")
        if model.loop_form:
            print(f"{model.name}: open loop L(s) = G(s) exp(-s tau0), tau0 = {tau0:.6g} s")
        else:
            print(f"{model.name}: open loop broken at the controller; the delay tau0 = {tau0:.6g} s "
                  "acts inside the plant (L(iw) is the exact response of the delayed plant)")
        print(m.table())
        print("\nexact delay against Pade approximations of it:")
        print(pm.table())
        for line in readouts(model, m):
            print(line)
    written = [p for p in (args.json, args.output, args.nyquist) if p]
    if written:
        say(args, "wrote " + ", ".join(written))
    if args.fail_unstable and m.stable is False:
        return 1
    return 0
