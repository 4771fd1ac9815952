"""The stable window of a model's own delay around its nominal value: at which delay *this*
model loses stability, and whether a smaller delay destabilises it too.

``charts.critical_delay`` walks the delay up from a start ``lo``; a loaded servo (the aileron
preset) is unstable at tau0 = 0, stable only in a window of delays and unstable again beyond it,
so a walk from 0 finds no "first loss of stability".  :func:`delay_window` starts the certified
walk at the nominal delay instead and reads the window's lower end, and every stable interval
in the range, off the exact crossing list of a walk from 0 (closed form: every crossing; the
continuation finds only the first destabilising one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .._json import jsonable

__all__ = ["delay_window", "DelayWindow", "window_text"]


@dataclass
class DelayWindow:
    """The stable range of a model's own delay around its nominal value.

    Parameters
    ----------
    name : str
        The delay parameter (``model.delay_parameter``, e.g. ``"tau0"``).
    nominal : float
        Its value at the operating point (s).
    hi : float
        Upper end of the range searched (s); the search starts at 0.
    stable_at_nominal : bool or None
        The count of unstable roots at the nominal delay is 0 (from the crossing structure; the
        report's certified verdict is the spectrum's).
    value : float or None
        The critical delay (s).  Stable at the nominal delay: the delay above it at which the
        model first loses stability (None: stable up to ``hi``).  Unstable there: the upper end of
        the nearest stable interval below it (None: no stable interval below the nominal delay).
    omega : float or None
        The crossing frequency at ``value`` (rad/s).
    mode : str or None
        What the root on the axis at ``value`` is (``model.mode_labels``: "position loop", ...).
    lower : float or None
        Stable at the nominal delay: the lower end of its stable interval (s) when it is above 0 —
        a *smaller* delay destabilises the model below it; None when stable down to 0 or not
        known (``lower_known``).
    lower_omega : float or None
        The crossing frequency at ``lower`` (rad/s).
    lower_known : bool
        The crossing list below the nominal delay is complete (closed form, or a continuation
        that is stable from 0 up to the nominal delay).
    intervals : list of (float, float)
        Every stable interval of the delay in [0, hi] known from the crossing list.
    certified : bool
        The counts on both sides of ``value`` are proven (``certify.count_roots``).
    method : str
        ``"closed form"`` or ``"continuation"`` (``charts.critical_delay``).
    message : str
        Why a value is missing or uncertified.
    """

    name: str
    nominal: float
    hi: float
    stable_at_nominal: bool | None
    value: float | None = None
    omega: float | None = None
    mode: str | None = None
    lower: float | None = None
    lower_omega: float | None = None
    lower_known: bool = False
    intervals: list = field(default_factory=list)
    certified: bool = False
    method: str = ""
    message: str = ""

    def to_dict(self) -> dict:
        """A JSON-able dict (:func:`delaystab._json.jsonable`).

        Returns
        -------
        dict
        """
        return jsonable(self.__dict__)


def _intervals(n0, crossings, hi):
    """Stable intervals [a, b] of the delay from the count ``n0`` at 0 and the crossings
    (``{"tau", "omega", "direction"}``, a pair per crossing at omega > 0, one root at omega = 0)."""
    out, n, start = [], n0, 0.0 if n0 == 0 else None
    for c in crossings:
        n += (2 if c["omega"] > 0 else 1) * c["direction"]
        if n == 0 and start is None:
            start = c["tau"]
        elif n != 0 and start is not None:
            out.append((float(start), float(c["tau"])))
            start = None
    if start is not None:
        out.append((float(start), float(hi)))
    return out


def _crossing_at(crossings, tau):
    for c in crossings:
        if math.isclose(c["tau"], tau, rel_tol=1e-12, abs_tol=0.0):
            return c["omega"]
    return None


def _from_nominal(out, model, walk, closed, fixed, certify):
    """The window when the model is not stable from 0 past its nominal delay: unstable at 0
    (a loaded surface), or a stable stretch from 0 that ends below the nominal delay."""
    from ..charts import critical_delay
    name, nominal, hi, intervals = out.name, out.nominal, out.hi, out.intervals
    inside = [iv for iv in intervals if iv[0] <= nominal < iv[1]]
    if closed:
        out.stable_at_nominal, out.lower_known = bool(inside), True
    else:  # a continuation unstable at 0, or stable from 0 only up to below the nominal delay
        out.stable_at_nominal = bool(critical_delay(model, name, lo=nominal, hi=hi,
                                                    fixed=fixed).stable_at_lo)
    if out.stable_at_nominal:
        up = critical_delay(model, name, lo=nominal, hi=hi, fixed=fixed, certify=certify)
        out.value, out.omega, out.certified, out.message = (up.value, up.omega,
                                                            bool(up.certified), up.message)
        if inside and inside[0][0] > 0:
            out.lower = inside[0][0]
            out.lower_omega = _crossing_at(walk.crossings, out.lower)
        return
    below = [iv for iv in intervals if iv[1] <= nominal]
    if below:  # the nearest stable interval below: where the model lost stability
        a, b = below[-1]
        c = walk if a == 0 else critical_delay(model, name, lo=0.5 * (a + b), hi=hi, fixed=fixed,
                                               certify=certify)
        out.value, out.omega, out.certified, out.message = c.value, c.omega, bool(c.certified), c.message
        if a > 0:
            out.lower, out.lower_omega = a, _crossing_at(walk.crossings, a)
    elif intervals:
        out.message = (f"unstable at the nominal {name} = {nominal:g} s; stable only for {name} in "
                       + ", ".join(f"[{a:g}, {b:g}]" for a, b in intervals) + " s")
    elif closed:
        out.message = f"unstable for every {name} in [0, {hi:g}] s"
    else:
        out.message = walk.message or f"no stable {name} found below the nominal value"


def delay_window(model, name=None, *, hi=None, fixed=None, certify=True) -> DelayWindow:
    """The stable window of ``model``'s own delay around its nominal value.

    Parameters
    ----------
    model : delaystab model
        A model of ``delaystab.models`` (its ``linear_dde`` gives the family).
    name : str, optional
        The delay parameter; default ``model.delay_parameter`` (``"tau0"``).
    hi : float, optional
        Upper end of the range searched (s); default 10 times the nominal delay.
    fixed : dict, optional
        Other arguments of ``model.linear_dde`` (e.g. ``{"branch": -1}``).
    certify : bool
        Prove the counts on both sides of the critical delay (``charts.critical_delay``).

    Returns
    -------
    DelayWindow

    Raises
    ------
    ValueError, TypeError
        The model has no such delay parameter, its nominal value is not > 0, or
        ``charts.critical_delay`` refuses the range.

    Examples
    --------
    The bare rod of 0.1.0 is stable from 0 up to tau0 = 83.46 ms (Section 3 of the paper's EHS
    loop, eq. (3)); the loaded aileron only in a window of delays above 8.64 ms:

    >>> from delaystab import models
    >>> from delaystab.report.delaywindow import delay_window
    >>> w = delay_window(models.get("ehs", preset="bare"))
    >>> round(1e3 * w.value, 2), w.lower, w.mode, w.certified
    (83.46, None, 'position loop', True)
    >>> w = delay_window(models.get("ehs", preset="aileron"))
    >>> round(1e3 * w.lower, 2), round(1e3 * w.value, 2)
    (8.64, 42.55)
    """
    from ..charts import critical_delay
    name = name or getattr(model, "delay_parameter", None) or "tau0"
    params = model.parameters
    if name not in params:
        raise ValueError(f"name: {name!r} is not a parameter of the model {model.name!r}")
    nominal = float(params[name])
    if not nominal > 0:
        raise ValueError(f"{name}: the nominal delay must be > 0 for a delay window, got {nominal:g}")
    hi = 10.0 * nominal if hi is None else float(hi)
    walk = critical_delay(model, name, lo=0.0, hi=hi, fixed=fixed, certify=certify)
    closed = walk.method == "closed form"
    if closed:
        intervals = _intervals(walk.n_unstable_at_lo, walk.crossings, hi)
    else:  # the continuation stops at the first destabilising crossing
        intervals = [(0.0, walk.value if walk.value is not None else hi)] if walk.stable_at_lo else []
    out = DelayWindow(name, nominal, hi, None, intervals=intervals, method=walk.method)
    if walk.stable_at_lo and (walk.value is None or walk.value > nominal):
        # stable from 0 past the nominal delay: the walk from 0 is the answer (and certified)
        out.stable_at_nominal, out.lower_known = True, True
        out.value, out.omega, out.certified = walk.value, walk.omega, bool(walk.certified)
        out.message = walk.message
    else:
        _from_nominal(out, model, walk, closed, fixed, certify)
    if out.value is not None and out.omega is not None:
        ov = dict(fixed or {})
        ov[name] = out.value
        try:
            out.mode = str(model.mode_labels([complex(0.0, out.omega)], **ov)[0])
        except (AttributeError, NotImplementedError, ValueError, TypeError):
            out.mode = None
    return out


def window_text(w: DelayWindow, symbol: str | None = None, ascii: bool = False,
                short: bool = False) -> str:
    """What the window says, as a sentence fragment for the report and the terminal.

    Parameters
    ----------
    w : DelayWindow
    symbol : str, optional
        How to write the delay (default ``w.name``, e.g. ``"τ0"`` in the report).
    ascii : bool
        ASCII only (the terminal): ``-`` for the minus sign and the range dash.
    short : bool
        One clause for a headline (a stable model: where its window ends and which mode).

    Returns
    -------
    str
        E.g. ``"loses stability when τ0 reaches 42.55 ms (nominal 10 ms): a root pair of the
        position loop crosses the axis at ω = 119.8 rad/s (19.07 Hz); unstable also below
        τ0 = 8.641 ms (a smaller delay destabilises it)"``.

    Examples
    --------
    >>> from delaystab import models
    >>> from delaystab.report.delaywindow import delay_window, window_text
    >>> window_text(delay_window(models.get("ehs", preset="bare")), "tau0", ascii=True)[:40]
    'loses stability when tau0 reaches 83.46 '
    """
    from ._format import fnum
    d = symbol or w.name
    dash, om = ("-", "w") if ascii else ("–", "ω")

    def ms(v):
        return f"{fnum(1e3 * v, 4, ascii)} ms"

    def span(a, b):
        if a == 0:
            return f"below {ms(b)}"
        return f"in {ms(a)}{dash}{ms(b)}" if not ascii else f"in [{ms(a)}, {ms(b)}]"

    nominal = f"nominal {ms(w.nominal)}"
    mode = f"the {w.mode}" if w.mode else "the loop"
    if short and w.stable_at_nominal and w.value is not None:
        if w.lower is not None:
            return (f"stable only for {d} between {ms(w.lower)} and {ms(w.value)} ({nominal}): "
                    f"{mode} loses stability outside that window")
        return f"{mode} loses stability when {d} reaches {ms(w.value)} ({nominal})"
    if w.stable_at_nominal:
        if w.value is None:
            text = f"stable for every {d} from the {nominal} up to {ms(w.hi)} (the range searched)"
        else:
            text = f"loses stability when {d} reaches {ms(w.value)} ({nominal})"
            if w.omega is not None:
                what = f"a root pair of the {w.mode}" if w.mode and w.omega > 0 else (
                    f"a root of the {w.mode}" if w.mode else "a root")
                text += (f": {what} crosses the imaginary axis at {om} = {fnum(w.omega, 4, ascii)} "
                         f"rad/s ({fnum(w.omega / (2 * math.pi), 4, ascii)} Hz)")
        if w.lower is not None:
            text += (f"; unstable also below {d} = {ms(w.lower)} (stable only for {d} "
                     f"{span(w.lower, w.value if w.value is not None else w.hi)}: a smaller delay "
                     "destabilises it)")
        elif not w.lower_known:
            text += f"; below the nominal {d} not analysed (continuation)"
        return text
    if w.intervals:
        return (f"UNSTABLE at the {nominal}; stable only for {d} "
                + " and ".join(span(a, b) for a, b in w.intervals)
                + (f" (searched 0{dash}{ms(w.hi)})" if w.method == "closed form" else ""))
    if w.method == "closed form":
        return f"UNSTABLE for every {d} from 0 to {ms(w.hi)} (the range searched)"
    return f"UNSTABLE at the {nominal}; no stable {d} found ({w.message})"
