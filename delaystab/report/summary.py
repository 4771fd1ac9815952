"""The summary numbers of a report (``delaystab report MODEL --json FILE`` writes them; the summary
section shows the same dict).  Every number comes from an analysis of the context; a number that
could not be computed is None, with the reason in ``missing``.
"""
from __future__ import annotations

import math

from .context import NotApplicable
from .delaywindow import window_text

__all__ = ["summary", "SUMMARY_KEYS"]

SUMMARY_KEYS = ("model", "preset", "position_root", "position_damping", "abscissa",
                "critical_delay", "critical_gain", "gm", "pm_deg", "dm", "stable", "validation",
                "assumptions", "step", "bandwidth", "peak_sensitivity")
# and: overrides, n_unstable, marginal (a root on the imaginary axis), certified, abscissa_mode (what the rightmost root is),
# critical_delay_parameter/_omega/_mode/_certified/_method, stable_delay_lower (the stable
# window's lower end above 0: a smaller delay destabilises), stable_delay_intervals (every stable
# interval of the delay in stable_delay_searched), validation_reason, peak_sensitivity_omega,
# branches (per valve branch of a hydraulic model), missing (key -> why it is None)


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def summary(ctx) -> dict:
    """The summary dict of the report of ``ctx.model`` (keys :data:`SUMMARY_KEYS`, plus
    ``missing``: key -> why it is None)."""
    out = {k: None for k in SUMMARY_KEYS}
    missing = {}
    out["model"] = ctx.name
    out["preset"] = getattr(ctx.model, "preset", None)
    out["overrides"] = dict(ctx.overrides)
    sp = ctx.optional("spectrum")
    if sp is not None:
        out["abscissa"] = float(sp.abscissa)
        out["stable"] = bool(sp.stable)
        out["n_unstable"] = int(sp.n_unstable)
        out["marginal"] = bool(sp.marginal)
        out["certified"] = bool(sp.certified)
    else:
        missing["stable"] = f"spectrum: {ctx.error('spectrum')}"
    m = ctx.optional("margins")
    if m is not None:
        out["gm"], out["pm_deg"], out["dm"] = _finite(m.gm), _finite(m.pm), _finite(m.dm)
        if m.gm == math.inf:
            out["gm"] = "inf"
        if m.dm == math.inf:
            out["dm"] = "inf"
        if m.stable is True and "k" in ctx.params and math.isfinite(m.gm):
            out["critical_gain"] = float(ctx.params["k"] * m.gm)
    else:
        err = ctx.error("margins") or ctx.error("loop")
        missing["gm"] = f"margins: {err}" if err else "margins were not computed"
    bw = ctx.optional("bandwidth")
    out["bandwidth"] = _finite(bw) if bw is not None else None
    ms = ctx.optional("peak_sensitivity")
    if ms is not None:
        out["peak_sensitivity"] = _finite(ms[0])
        out["peak_sensitivity_omega"] = _finite(ms[1])
    pos = ctx.optional("position_root")
    if pos is not None:
        out["position_root"] = [pos.real, pos.imag]
        out["position_damping"] = float(-pos.real / abs(pos)) if abs(pos) > 0 else None
    else:
        missing["position_root"] = f"position root: {ctx.error('position_root')}"
    labels = ctx.optional("labels")
    if sp is not None and labels:
        out["abscissa_mode"] = labels[0]
    out["assumptions"] = ctx.optional("assumptions")
    out["critical_delay_parameter"] = ctx.delay_name
    win = ctx.optional("critical")
    if win is not None:
        out["critical_delay"] = win.value
        out["critical_delay_omega"] = win.omega
        out["critical_delay_mode"] = win.mode
        out["critical_delay_certified"] = bool(win.value is not None and win.certified)
        out["critical_delay_method"] = (
            f"{win.method}; the counts 0 below and > 0 above it are "
            + ("certified" if win.certified else f"NOT certified ({win.message})")
            if win.value is not None else f"{win.method}: {win.message}")
        out["stable_delay_lower"] = win.lower
        out["stable_delay_intervals"] = [list(iv) for iv in win.intervals]
        out["stable_delay_searched"] = [0.0, win.hi]
        if win.value is None:
            missing["critical_delay"] = window_text(win, ascii=True)
    else:
        missing["critical_delay"] = f"critical delay: {ctx.error('critical')}"
    br = ctx.optional("branches")
    if br is not None:
        out["branches"] = {("x5>=0" if b > 0 else "x5<0"): {
            "position_root": [v["position_root"].real, v["position_root"].imag],
            "position_damping": (float(-v["position_root"].real / abs(v["position_root"]))
                                 if abs(v["position_root"]) > 0 else None),
            "abscissa": v["abscissa"], "stable": v["stable"],
            "critical_delay": v["critical_delay"],
            "stable_delay_lower": v["stable_delay_lower"]} for b, v in br.items()}
    v = ctx.optional("validation")
    if v is not None:
        out["validation"], out["validation_reason"] = v.verdict, v.reason
    else:
        out["validation"] = "failed"
        out["validation_reason"] = f"the simulation check could not run: {ctx.error('validation')}"
    st = ctx.optional("step")
    if st is not None and out["stable"] is False:
        # the run is evidence (the simulation section shows it), but rise, settling and
        # overshoot of a loop that is unstable at its operating point describe no design
        missing["step"] = ("not defined: the loop is unstable at the operating point (the run is "
                           "shown in the time-simulation section)")
    elif st is not None:
        sm = st[1]
        out["step"] = {"rise_time": sm.rise_time, "settling_time": sm.settling_time,
                       "overshoot": _finite(sm.overshoot),
                       "steady_state_error": _finite(sm.steady_state_error),
                       "size": {"reference": ctx.small_step, "unit": ctx.model.input_unit,
                                "rod_travel_m": sm.reference},
                       "t_end": float(st[0].t[-1])}
    elif ctx.error("step") is not None:  # failed or not applicable: say why
        err = ctx.error("step")
        missing["step"] = (f"not applicable: {err}" if isinstance(err, NotApplicable)
                           else f"failed: {err}")
    out["missing"] = {k: v for k, v in missing.items() if out.get(k) is None}
    return out
