"""Helpers shared by the command modules of ``delaystab.cli``: errors, argument parsing, model
loading, output files, progress and number formatting.

A command module (``delaystab/cli/<command>.py``) uses these and nothing else of the CLI; every
error it raises for bad input is a :class:`CLIError` (one line on stderr, exit status 2).
"""
from __future__ import annotations

import argparse
import difflib
import math
import os
import re
import sys
import time
from pathlib import Path

from .. import models as _models
from ..models.expressions import evaluate
from .._checks import MAX_GRID_CELLS, is_model
from .._io import atomic_target, check_output
from .._json import write_json as _write_json

PROG = "delaystab"


# --------------------------------------------------------------------------------------------
# errors and the parser
class CLIError(Exception):
    """An error the CLI reports in one line; ``code`` is the exit status (2 input, 1 analysis)."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def one_line(msg, limit: int = 400) -> str:
    """``msg`` as one line of at most ``limit`` characters."""
    s = " ".join(str(msg).split())
    return s if len(s) <= limit else s[:limit - 3] + "..."


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse's default prints the usage block first)."""

    def error(self, message):
        where = "" if self.prog == PROG else f"{self.prog}: "
        raise CLIError(f"{where}{message} (see '{self.prog} --help')", 2)


def add_command(subparsers, name: str, help_: str, epilog: str, parents):
    """A subcommand parser with the common options (``parents``) and an examples epilog."""
    return subparsers.add_parser(name, help=help_, description=help_, epilog=epilog,
                                 parents=list(parents),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)


MODEL_HELP = ("a built-in model name (see 'delaystab models'; case does not matter) or a path to a "
              ".toml model file; a built-in name wins over a file of the same name unless the "
              "argument contains a '/' or ends with .toml")


def say(args, *lines) -> None:
    """Print ``lines`` on stdout unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def did_you_mean(word: str, options) -> str:
    """' (did you mean 'x'?)' for the closest of ``options``, or ''."""
    options = [str(o) for o in options]
    low = {o.lower(): o for o in options}
    close = difflib.get_close_matches(str(word).lower(), list(low), n=1, cutoff=0.6)
    if not close:  # a prefix is a good guess too (tau -> tau0, tau_f)
        pre = [o for o in options if o.lower().startswith(str(word).lower())]
        close = [pre[0].lower()] if len(pre) == 1 else []
    return f" (did you mean {low[close[0]]!r}?)" if close else ""


# --------------------------------------------------------------------------------------------
# numbers, --set, ranges
_SI_PREFIX = {"n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "c": 1e-2, "k": 1e3,
              "M": 1e6, "G": 1e9}
_SUFFIX = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-zµμ/^0-9]+)\s*$")
_UNIT_WORDS = {"bar": ("Pa", 1e5), "deg": ("rad", math.pi / 180), "Hz": ("rad/s", 2 * math.pi),
               "l": ("m^3", 1e-3), "L": ("m^3", 1e-3)}


def _unit_hint(text: str, unit: str | None) -> str:
    """A hint for a value with a unit suffix ('10ms'): values are SI numbers."""
    m = _SUFFIX.match(text)
    if not m:
        return ""
    num, suf = float(m.group(1)), m.group(2)
    si = None
    if unit and suf == unit:
        si = num
    elif unit and suf in _UNIT_WORDS and _UNIT_WORDS[suf][0] == unit:
        si = num * _UNIT_WORDS[suf][1]
    elif unit and len(suf) > 1 and suf[0] in _SI_PREFIX and suf[1:] == unit:
        si = num * _SI_PREFIX[suf[0]]
    if si is not None:
        return f"; values are plain numbers in SI units ({unit}): write {si:.6g}"
    return f"; values are plain numbers in SI units{f' ({unit})' if unit else ''}, without a unit suffix"


def _evaluate(text: str, where: str) -> float:
    """The one safe expression evaluator (``models.expressions.evaluate``, as TOML files use)."""
    try:
        return float(evaluate(text, {}, where))
    except RecursionError:  # the evaluator bounds nesting; this is the last line of defence
        raise ValueError(f"{where}: expression nested too deeply") from None


def parse_number(text: str, what: str, unit: str | None = None) -> float:
    """A finite real number or a small arithmetic expression (``5e-3``, ``pi/2``, ``2*pi/0.01``).

    Raises :class:`CLIError` (exit 2) naming ``what``; a value with a unit suffix (``10ms``) gets
    a hint with its SI value when ``unit`` (the parameter's SI unit) is known.
    """
    src = str(text).strip()
    if not src:
        raise CLIError(f"{what}: empty value")
    if len(src) > 2000:
        raise CLIError(f"{what}: value too long ({len(src)} characters)")
    try:
        val = float(src)
    except ValueError:
        try:
            val = _evaluate(src, what)
        except (ValueError, TypeError) as exc:
            hint = _unit_hint(src, unit)
            if hint:
                raise CLIError(f"{what}: {src!r} is not a number{hint}") from None
            raise CLIError(one_line(exc) if str(exc).startswith(what) else f"{what}: {one_line(exc)}") \
                from None
    if not math.isfinite(val):
        raise CLIError(f"{what}: {text!r} is not a finite number")
    return float(val)


def parse_sets(items, units: dict | None = None) -> dict:
    """``--set name=value`` items (repeatable; also ``name=value,name2=value2``) as a dict."""
    out: dict = {}
    for item in items or ():
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            name, sep, value = part.partition("=")
            name = name.strip()
            if not sep or not name.isidentifier():
                raise CLIError(f"--set: expected NAME=VALUE, got {one_line(part, 80)!r}")
            out[name] = parse_number(value, f"--set {name}", (units or {}).get(name))
    return out


def parse_range(text: str, opt: str, units: dict | None = None):
    """``NAME=LO:HI:N`` -> ``(name, lo, hi, n)`` with lo < hi and 2 <= n <= MAX_GRID_CELLS // 2."""
    name, sep, rest = str(text).partition("=")
    name = name.strip()
    usage = f"{opt}: expected NAME=LO:HI:N (e.g. k=1:60:100), got {one_line(text, 80)!r}"
    if not sep or not name.isidentifier():
        raise CLIError(usage)
    parts = rest.split(":")
    if len(parts) != 3:
        raise CLIError(usage)
    unit = (units or {}).get(name)
    lo = parse_number(parts[0], f"{opt} {name} LO", unit)
    hi = parse_number(parts[1], f"{opt} {name} HI", unit)
    nmax = MAX_GRID_CELLS // 2
    try:
        n = int(parts[2].strip())
    except ValueError:
        raise CLIError(f"{opt}: N must be an integer in [2, {nmax}], got {parts[2]!r}") from None
    if not lo < hi:
        raise CLIError(f"{opt}: LO must be smaller than HI, got {name}={parts[0]}:{parts[1]}")
    if not 2 <= n <= nmax:
        raise CLIError(f"{opt}: N must be an integer in [2, {nmax}], got {n}")
    return name, lo, hi, n


def parse_int_list(text: str, opt: str, hi: int | None = None) -> tuple:
    """Comma-separated positive integers (``1,2,3,5,8``), each at most ``hi``."""
    try:
        vals = tuple(int(v) for v in str(text).split(",") if v.strip())
    except ValueError:
        raise CLIError(f"{opt}: expected comma-separated integers (e.g. 1,2,3,5,8), "
                       f"got {one_line(text, 80)!r}") from None
    if not vals or any(v < 1 or (hi is not None and v > hi) for v in vals):
        rng = f"in [1, {hi}]" if hi is not None else "positive"
        raise CLIError(f"{opt}: expected integers {rng} (e.g. 1,2,3,5,8), got {one_line(text, 80)!r}")
    return vals


def check_jobs(jobs) -> None:
    if jobs is not None and jobs < 1:
        raise CLIError(f"--jobs must be an integer >= 1, got {jobs}")


# --------------------------------------------------------------------------------------------
# models
def looks_like_path(spec: str) -> bool:
    """A MODEL argument names a file if it contains a path separator or ends with .toml."""
    return os.sep in spec or (os.altsep or "/") in spec or spec.lower().endswith(".toml")


def builtin_name(spec: str) -> str | None:
    """The built-in model ``spec`` refers to (any case, '_' for '-', aliases), or None."""
    key = spec.strip().lower().replace("_", "-")
    key = _models.aliases().get(key, key)
    return key if key in _models.names() else None


def unknown_model(spec: str) -> CLIError:
    names = _models.names()
    return CLIError(f"unknown model {spec!r}{did_you_mean(spec, names + list(_models.aliases()))}; "
                    f"built-in models: {', '.join(names)} (or give a path to a .toml model file)")


def load_model(spec: str, overrides: dict | None = None, preset: str | None = None):
    """A built-in model name or a path to a .toml model file, with ``preset`` and ``overrides``.

    Built-in names win over files in the working directory unless ``spec`` looks like a path
    (:func:`looks_like_path`).
    """
    name = None if looks_like_path(spec) else builtin_name(spec)
    if name is None and not looks_like_path(spec):
        raise unknown_model(spec)
    try:
        if name is not None:
            model = _models.get(name, preset=preset) if preset else _models.get(name)
        else:
            p = Path(spec)
            if not p.is_file():
                raise CLIError(f"model file {spec!r} does not exist"
                               + (" (it is a directory)" if p.is_dir() else ""))
            model = _models.load(str(p))
            if preset:
                model = _models.get(str(p), preset=preset)
    except CLIError:
        raise
    except (OSError, ValueError, TypeError, KeyError, SyntaxError, RecursionError) as exc:
        what = f"model {name!r}" if name else f"model file {spec!r}"
        raise CLIError(f"{what}: {one_line(exc)}") from None
    if not is_model(model):
        raise CLIError(f"{spec!r} is not a model")
    return apply_overrides(model, overrides) if overrides else model


def model_parameter_names(model) -> list:
    """Names ``--set`` accepts for ``model`` (parameters and their aliases)."""
    return list(model.parameters) + [a for a in getattr(model, "aliases", {}) or {}
                                     if a not in model.parameters]


def model_units(model) -> dict:
    """SI unit of every name ``--set`` accepts."""
    units = dict(model.parameters.units)
    alias_units = getattr(model, "alias_units", None)
    if callable(alias_units):
        units.update(alias_units())
    return units


def unknown_parameter(name: str, model, what: str = "--set") -> CLIError:
    known = model_parameter_names(model)
    return CLIError(f"{what}: unknown parameter {name!r} for model {model.name!r}"
                    f"{did_you_mean(name, known)}; parameters: {', '.join(known)}")


def apply_overrides(model, overrides: dict):
    """``model.with_parameters(**overrides)``; an unknown name gets a 'did you mean'."""
    known = model_parameter_names(model)
    for n in overrides:
        if n not in known:
            raise unknown_parameter(n, model)
    try:
        return model.with_parameters(**overrides)
    except (TypeError, ValueError) as exc:
        raise CLIError(f"--set: {one_line(exc)}") from None


def model_from_args(args):
    """The model of a command: ``args.model`` with ``--preset`` and ``--set`` applied.

    ``--set`` values are parsed once the model is known, so that a unit suffix gets a hint in
    the parameter's unit and an unknown name a 'did you mean'.
    """
    model = load_model(args.model, None, getattr(args, "preset", None))
    ov = parse_sets(getattr(args, "set", None), model_units(model))
    args.overrides = ov
    return apply_overrides(model, ov) if ov else model


def model_label(model) -> str:
    return str(model.name)


def readouts(model, m=None) -> list:
    """Critical delay (the stable window of the model's own delay around its nominal value,
    ``report.delaywindow.delay_window``, certified) and critical
    gain (k GM from the exact margins ``m``, computed here for a model with an open loop when not
    given; stable closed loops only) as lines for the terminal."""
    from ..report.delaywindow import delay_window, window_text
    p, d = model.parameters, model.delay_parameter or "tau0"
    out = []
    if d in p:
        try:
            w = delay_window(model, d)
        except (ValueError, TypeError, ArithmeticError, RuntimeError) as exc:
            out.append(f"critical delay: not found ({one_line(exc, 160)})")
        else:
            cert = ("" if w.value is None else
                    f" ({'certified' if w.certified else 'NOT certified'}, {w.method})")
            out.append(f"critical delay: {window_text(w, d, ascii=True)}{cert}")
    if m is None:
        from ..frequency import margins
        try:
            m = margins(model.loop())
        except (ValueError, TypeError, NotImplementedError, ArithmeticError):
            return out
    if m.stable is not True:
        return out + ["closed loop UNSTABLE (or undecided): GM and PM are distances to the nearest "
                      "crossings, not margins; DM = 0"]
    if "k" in p and math.isfinite(m.gm):
        out.append(f"critical gain: k * GM = {p['k'] * m.gm:.6g} 1/s (nominal {p['k']:.6g} 1/s)")
    return out


# --------------------------------------------------------------------------------------------
# output files
def check_writable(path, opt: str):
    """Refuse a bad output path before any work (see :func:`delaystab._io.check_output`)."""
    try:
        return check_output(path)
    except ValueError as exc:
        raise CLIError(f"{opt}: {one_line(exc)}") from None


_FIG_SUFFIXES = {".png", ".svg", ".pdf", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp"}


def check_figure_path(path, opt: str = "-o"):
    target = check_writable(path, opt)
    suffix = Path(path).suffix.lower()
    if suffix not in _FIG_SUFFIXES:
        raise CLIError(f"{opt}: unsupported figure format {suffix or '(none)'!r}; "
                       "use .png, .svg or .pdf")
    return target


def check_outdir(path, opt: str = "-o") -> Path:
    """An output directory that exists or can be created; nothing is created here."""
    d = Path(path)
    if d.exists():
        if not d.is_dir():
            raise CLIError(f"{opt}: {str(d)!r} exists and is not a directory")
        if not os.access(d, os.W_OK | os.X_OK):
            raise CLIError(f"{opt}: output directory {str(d)!r} is not writable")
        return d
    parent = d.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise CLIError(f"{opt}: cannot create output directory {str(d)!r} "
                       f"({str(parent)!r} is not a writable directory)")
    return d


def make_outdir(d: Path, opt: str = "-o") -> Path:
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"{opt}: cannot create output directory {str(d)!r}: {exc.strerror or exc}") \
            from None
    return d


def _flush_stdout():
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        pass


def write_json(path, obj, opt: str = "--json") -> None:
    """JSON through delaystab._json (one NaN/inf rule), atomically or through a special file."""
    _flush_stdout()
    try:
        _write_json(path, obj)
    except ValueError as exc:
        raise CLIError(f"{opt}: {one_line(exc)}") from None
    except OSError as exc:
        raise CLIError(f"{opt}: cannot write {str(path)!r}: {exc.strerror or exc}", 1) from None


def write_with(path, writer, opt: str) -> None:
    """``writer(tmp_path)`` inside :func:`delaystab._io.atomic_target`, errors as CLIError."""
    _flush_stdout()
    try:
        with atomic_target(path) as tmp:
            writer(tmp)
    except ValueError as exc:
        raise CLIError(f"{opt}: {one_line(exc)}") from None
    except OSError as exc:
        raise CLIError(f"{opt}: cannot write {str(path)!r}: {exc.strerror or exc}", 1) from None


def use_agg() -> None:
    import matplotlib
    matplotlib.use("Agg", force=True)


def save_figure(plot_result, path, opt: str = "-o") -> None:
    """Save what a ``.plot()`` returned to ``path`` (format from the suffix), atomically."""
    import matplotlib.pyplot as plt

    from ..report.figures import figure_of
    fig = figure_of(plot_result)
    fmt = Path(path).suffix.lstrip(".").lower()
    try:
        write_with(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150, bbox_inches="tight"), opt)
    finally:
        plt.close(fig)


def fmt(v, spec=".6g") -> str:
    """A number for the terminal ('-' for None, 'a + bi' for complex)."""
    if v is None:
        return "-"
    if isinstance(v, complex):
        return f"{v.real:{spec}} {'+' if v.imag >= 0 else '-'} {abs(v.imag):{spec}}i"
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return str(v)


# --------------------------------------------------------------------------------------------
# progress bar
class Progress:
    """Progress on stderr: a bar on a terminal, a line every ``every`` seconds otherwise (logs,
    CI); nothing with ``enabled=False`` (--quiet)."""

    def __init__(self, label: str, enabled: bool, every: float = 10.0):
        self.label = label
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.every = every
        self.t0 = time.monotonic()
        self.last = 0.0 if self.tty else self.t0
        self.shown = False

    def __call__(self, done, total=None, *args, **kwargs):
        if not self.enabled:
            return
        done = float(done)
        total = float(total) if total is not None else None
        now = time.monotonic()
        frac = min(max(done / total, 0.0), 1.0) if total else (done if done <= 1 else 0.0)
        tail = f" {int(done)}/{int(total)}" if total else ""
        if not self.tty:
            if now - self.last >= self.every and frac < 1.0:
                self.last = now
                sys.stderr.write(f"{self.label}: {frac * 100:.0f} %{tail} after {now - self.t0:.0f} s\n")
                sys.stderr.flush()
            return
        if total and done < total and now - self.last < 0.1:
            return
        self.last = now
        width = 30
        bar = "#" * int(round(frac * width))
        sys.stderr.write(f"\r{self.label} [{bar:<{width}}] {frac * 100:5.1f}%{tail} "
                         f"{now - self.t0:6.1f}s")
        sys.stderr.flush()
        self.shown = True

    def close(self):
        if self.enabled and self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
