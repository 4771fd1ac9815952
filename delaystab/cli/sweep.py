"""``delaystab sweep MODEL --dist NAME=KIND:A:B ... -n N``: Monte Carlo over parameter tolerances
(probability of instability with its 95 % interval, the worst sample, the influential parameters)."""
from __future__ import annotations

import concurrent.futures as cf
import os
import sys

from ..models import HydraulicModel
from ..sweep import sweep as monte_carlo
from .._deps import require
from ._common import (MODEL_HELP, CLIError, Progress, add_command, check_figure_path, check_writable,
                      fmt, model_from_args, model_parameter_names, model_units, one_line,
                      parse_number, save_figure, say, unknown_parameter, use_agg, write_json)

ORDER = 35
MAX_JSON_SAMPLES = 1_000_000     # --samples: the JSON text of a sample is ~150 bytes

_KINDS = {
    # kind: (number of arguments, meaning, builder)
    "uniform": (2, "LO:HI", lambda st, a: st.uniform(a[0], a[1] - a[0])),
    "normal": (2, "MEAN:SD", lambda st, a: st.norm(a[0], a[1])),
    "truncnormal": (4, "MEAN:SD:LO:HI",
                    lambda st, a: st.truncnorm((a[2] - a[0]) / a[1], (a[3] - a[0]) / a[1],
                                               loc=a[0], scale=a[1])),
    "lognormal": (2, "MEDIAN:SIGMA", lambda st, a: st.lognorm(a[1], scale=a[0])),
    "loguniform": (2, "LO:HI", lambda st, a: st.loguniform(a[0], a[1])),
    "triangular": (3, "LO:MODE:HI",
                   lambda st, a: st.triang((a[1] - a[0]) / (a[2] - a[0]), loc=a[0], scale=a[2] - a[0])),
}

EPILOG = """examples:
  delaystab sweep ehs --dist B=normal:1.4e9:1.4e8 --dist tau0=uniform:0.06:0.1 -n 100000
  delaystab sweep ehs --dist B=uniform:6.2e8:7.6e8 --dist tau0=uniform:0.06:0.1 \\
      --dist tauSV=uniform:0.003:0.007 -n 20000 --jobs 2 --checkpoint run.ckpt --json sweep.json
  delaystab sweep ehs-primary --dist tau0=uniform:0.05:0.12 -n 10000 -o sweep.png
  delaystab sweep ehs --preset aileron --form reduced --dist k=normal:17.8:1 -n 5000
  delaystab sweep ehs --dist tau0=uniform:0.06:0.1 -n 100000 --scheduler tcp://10.0.0.5:8786

distributions (values in SI units, may be expressions such as 1.4e9*0.9):
  uniform:LO:HI  normal:MEAN:SD  truncnormal:MEAN:SD:LO:HI  lognormal:MEDIAN:SIGMA
  loguniform:LO:HI  triangular:LO:MODE:HI
the result depends only on the model, the distributions, -n, --seed, --sampling and --chunk-size
(not on --jobs or --scheduler); --checkpoint DIR keeps finished chunks, and the same command
resumes an interrupted run there. exit status 1: some samples were refused by the model or are
uncertified"""


def add_parser(subparsers, common_parents):
    sp = add_command(subparsers, "sweep", "probability of instability over parameter tolerances "
                     "(Monte Carlo, certified per sample)", EPILOG, common_parents)
    sp.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    sp.add_argument("--dist", action="append", default=[], metavar="NAME=KIND:A:B",
                    help="distribution of one parameter (repeatable), e.g. tau0=uniform:0.06:0.1")
    sp.add_argument("-n", type=_count, default=10000, metavar="N",
                    help="samples (default 10000; 1e5 is accepted)")
    sp.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the design (default 0)")
    sp.add_argument("--sampling", default="random", choices=("random", "lhs", "sobol"),
                    help="independent samples, Latin hypercube, or scrambled Sobol points")
    sp.add_argument("--chunk-size", type=int, default=1024, metavar="M",
                    help="samples per chunk (unit of work and of checkpointing; default 1024)")
    sp.add_argument("--form", choices=("full", "reduced"),
                    help="linearisation of a hydraulic model: reduced removes the mean-pressure "
                         "(leakage) mode exactly, so the abscissa is the position loop's")
    sp.add_argument("--jobs", "-j", type=int, metavar="N", help="local worker processes")
    sp.add_argument("--scheduler", metavar="ADDRESS",
                    help="a dask.distributed scheduler address (tcp://host:8786) to run the chunks on")
    sp.add_argument("--checkpoint", metavar="DIR", help="checkpoint directory (resume with the "
                    "same command)")
    sp.add_argument("--json", metavar="FILE", help="write the result as JSON")
    sp.add_argument("--samples", action="store_true", help="include every sample in --json")
    sp.add_argument("-o", "--output", metavar="FIG", help="figure: abscissa histogram and the two "
                    "most influential parameters (.png, .svg, .pdf)")
    return sp


def _count(text: str) -> int:
    """-n: an integer, also written as 1e5 (argparse reports a ValueError as one line)."""
    try:
        return int(text)
    except ValueError:
        v = float(text)             # ValueError for text that is no number at all
        if not v.is_integer():
            raise ValueError(text) from None
        return int(v)


_count.__name__ = "integer"     # argparse: "argument -n: invalid integer value: '2.5'"


def _check_paths(args):
    """-o, --json and --checkpoint: usable, and three different places (one output never
    replaces another, a checkpoint directory never takes a figure's name)."""
    if args.output:
        check_figure_path(args.output)
    if args.json:
        check_writable(args.json, "--json")
    if args.samples and not args.json:
        raise CLIError("--samples needs --json FILE (the samples are written there)")
    if args.samples and args.n > MAX_JSON_SAMPLES:
        raise CLIError(f"--samples: at most {MAX_JSON_SAMPLES} samples in JSON, got -n {args.n} "
                       "(use --checkpoint DIR: its chunk-*.npz files hold every sample)")
    given = [(opt, p) for opt, p in (("-o", args.output), ("--json", args.json),
                                    ("--checkpoint", args.checkpoint)) if p]
    seen = {}
    for opt, p in given:
        real = os.path.realpath(p)
        if real in seen:
            raise CLIError(f"{opt} and {seen[real]} name the same path {p!r}; give two paths")
        seen[real] = opt
    if args.checkpoint and os.path.exists(args.checkpoint) and not os.path.isdir(args.checkpoint):
        raise CLIError(f"--checkpoint: {args.checkpoint!r} is a file; give a directory path")


def parse_dist(text: str, units: dict):
    """``NAME=KIND:A:B`` -> (name, frozen scipy.stats distribution)."""
    import scipy.stats as st

    name, sep, rest = str(text).partition("=")
    name = name.strip()
    usage = (f"--dist: expected NAME=KIND:A:B (e.g. tau0=uniform:0.06:0.1), got "
             f"{one_line(text, 80)!r}")
    if not sep or not name.isidentifier():
        raise CLIError(usage)
    kind, _, args = rest.partition(":")
    kind = kind.strip().lower()
    if kind not in _KINDS:
        raise CLIError(f"--dist {name}: unknown distribution {kind!r}; use one of "
                       + ", ".join(f"{k}:{v[1]}" for k, v in _KINDS.items()))
    nargs, form, build = _KINDS[kind]
    parts = args.split(":") if args else []
    if len(parts) != nargs:
        raise CLIError(f"--dist {name}: {kind} takes {form}, got {one_line(rest, 80)!r}")
    vals = [parse_number(p, f"--dist {name}", units.get(name)) for p in parts]
    bad = ((kind in ("uniform", "loguniform") and not vals[0] < vals[1])
           or (kind in ("normal", "truncnormal", "lognormal") and not vals[1] > 0)
           or (kind == "truncnormal" and not vals[2] < vals[3])
           or (kind == "lognormal" and not vals[0] > 0)
           or (kind == "loguniform" and not vals[0] > 0)
           or (kind == "triangular" and not vals[0] <= vals[1] <= vals[2] and vals[0] < vals[2]))
    if bad:
        raise CLIError(f"--dist {name}: invalid {kind}:{form} = {':'.join(parts)}")
    return name, build(st, vals)


def _executor(args):
    if args.jobs is not None and args.scheduler:
        raise CLIError("give --jobs or --scheduler, not both")
    if args.jobs is not None:
        if not 1 <= args.jobs <= 256:
            raise CLIError(f"--jobs must be in [1, 256], got {args.jobs}")
        return (cf.ProcessPoolExecutor(args.jobs), None) if args.jobs > 1 else (None, None)
    if args.scheduler:
        distributed = require("distributed", "dask[distributed]", "delaystab sweep --scheduler")
        try:
            client = distributed.Client(args.scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise CLIError(f"--scheduler: cannot connect to {args.scheduler!r}: {one_line(exc)}",
                           1) from None
        return client.get_executor(), client
    return None, None


def run(args) -> int:
    if not args.dist:
        raise CLIError("give at least one --dist NAME=KIND:A:B (e.g. --dist tau0=uniform:0.06:0.1)")
    _check_paths(args)
    model = model_from_args(args)
    units = model_units(model)
    known = model_parameter_names(model)
    dists = {}
    for item in args.dist:
        name, dist = parse_dist(item, units)
        if name not in known:
            raise unknown_parameter(name, model, "--dist")
        if name in dists:
            raise CLIError(f"--dist: {name!r} is given twice")
        dists[name] = dist
    executor, client = _executor(args)
    # a bar on a terminal, a line every 10 s in a log
    progress = Progress("sweep", enabled=not args.quiet)
    interrupted = False
    try:
        res = monte_carlo(model, dists, args.n, seed=args.seed, sampling=args.sampling,
                          chunk_size=args.chunk_size, executor=executor,
                          checkpoint=args.checkpoint, progress=progress,
                          fixed={"form": args.form} if args.form else None)
    except (ValueError, TypeError) as exc:
        raise CLIError(f"sweep: {one_line(exc)}") from None
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        progress.close()
        if interrupted and args.checkpoint:
            print(f"delaystab sweep: the finished chunks are kept in {args.checkpoint!r}; the same "
                  "command resumes there", file=sys.stderr)
        if client is not None:
            client.close()          # cancels what is still queued on the scheduler
        elif executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)
    _report(args, model, res)
    if args.json:
        write_json(args.json, res.to_dict(samples=args.samples))
    if args.output:
        use_agg()
        save_figure(res.plot(), args.output)
    written = [p for p in (args.output, args.json) if p]
    say(args, "wrote " + ", ".join(written) if written else
        "(no output file: use -o sweep.png or --json FILE to save the result)")
    incomplete = res.n_valid < res.n or not bool(res.certified[~res.failed].all())
    return 1 if incomplete else 0


def _report(args, model, res):
    lo, hi = res.confidence_interval
    w = res.worst
    mc = res.method_counts
    lines = [f"{model.name}: {res.n} samples ({res.sampling}, seed {res.seed}) in "
             f"{res.settings['elapsed_s']:.1f} s of "
             + ", ".join(f"{k} ~ {_dist_text(v)} in [{fmt(res.box[k][0])}, {fmt(res.box[k][1])}]"
                         for k, v in res.distributions.items()),
             f"P(unstable) = {fmt(res.probability_unstable, '.5g')}  95 % interval "
             f"[{fmt(lo, '.5g')}, {fmt(hi, '.5g')}] (Clopper-Pearson), "
             f"{res.count_unstable} of {res.n_valid} valid samples unstable",
             f"certified: {int(res.certified.sum())}/{res.n}; methods: "
             + ", ".join(f"{k} {v}" for k, v in mc.items() if v)]
    if res.n_uncertified:
        pl, ph = res.probability_bounds
        lines.append(f"UNCERTIFIED: {res.n_uncertified} samples have no proven verdict; the "
                     f"fraction of unstable samples lies in [{fmt(pl, '.5g')}, {fmt(ph, '.5g')}] "
                     "and the interval counts them either way")
    if res.n_valid < res.n:
        lines.append(f"REFUSED by the model: {res.n - res.n_valid} samples (first: "
                     f"{res.errors[0][1] if res.errors else '?'}); the probability is over the "
                     "valid ones")
    if w["index"] is not None:
        lines.append("worst sample: abscissa " + fmt(w["abscissa"], ".6g") + " 1/s at "
                     + ", ".join(f"{k} = {fmt(v, '.6g')}" for k, v in w["parameters"].items()))
    if len(res.names) > 1:
        lines.append("influence on the abscissa (Spearman): "
                     + ", ".join(f"{k} {v:+.3f}" for k, v in res.influence.items()))
    if args.form is None and isinstance(model, HydraulicModel):
        lines.append("abscissa: of every mode, the mean-pressure (leakage) mode included, which "
                     "the rod position does not see; --form reduced gives the position loop's "
                     "(the same verdicts)")
    if res.settings.get("resumed_chunks"):
        lines.append(f"resumed {res.settings['resumed_chunks']} chunks from {args.checkpoint}")
    say(args, *lines)


def _dist_text(d: dict) -> str:
    args = [fmt(a) for a in d["args"]] + [f"{k}={fmt(v)}" for k, v in d["kwds"].items()]
    return f"{d['name']}({', '.join(args)})"
