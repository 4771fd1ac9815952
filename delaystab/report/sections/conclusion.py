"""Conclusion: what the analyses say about this loop, in sentences (from the summary numbers)."""
from __future__ import annotations

import math

from ..content import Paragraph
from .._format import fnum
from ..delaywindow import window_text
from ..summary import summary

TITLE = "Conclusion"
ORDER = 100


def applies(ctx) -> bool:
    return True


def _pade_sentences(ctx) -> list:
    m, pade = ctx.optional("margins"), ctx.optional("pade")
    if m is None or pade is None:
        return []
    rows = [r for r in pade.rows if r.order is not None]
    words = []
    if pade.disagreements:
        words.append("Padé orders " + ", ".join(str(o) for o in pade.disagreements)
                     + " give the wrong closed-loop stability verdict.")
    elif rows:
        words.append("Every Padé order compared gives the exact loop's closed-loop stability "
                     "verdict.")
    if m.stable is True and rows and math.isfinite(m.dm) and m.dm > 0:
        errs = [(r.order, abs(r.dm_rel_error)) for r in rows if math.isfinite(r.dm_rel_error)]
        if errs:
            good = next((o for o, e in errs if e < 1e-3), None)
            words.append(f"The order-{errs[0][0]} Padé loop errs by {fnum(100 * errs[0][1], 2)} % "
                         "in its delay margin" + (f"; from order {good} on the delay margin agrees "
                                                  "with the exact one to better than 0.1 %."
                                                  if good is not None else "."))
    return words


def build(sec, ctx):
    s = summary(ctx)
    p = ctx.params
    k0, t0 = p.get("k"), p.get("tau0")
    op = [f"k = {fnum(k0, 5)} 1/s"] if k0 is not None else []
    op += [f"τ0 = {fnum(t0, 5)} s"] if t0 is not None else []
    at = f" at the operating point ({', '.join(op)})" if op else " at the operating point"
    words = []
    if s["stable"] is None:
        words.append(f"The stability{at} could not be determined: the spectrum was not computed.")
    elif s["stable"]:
        words.append(f"The {ctx.name} loop is stable{at}: its rightmost root is at Re λ = "
                     f"{fnum(s['abscissa'], 5)} 1/s" + (" (certified count)." if s["certified"]
                                                       else " — but the root count is NOT certified."))
    elif s.get("marginal"):
        words.append(f"The {ctx.name} loop is on the stability boundary{at}: a characteristic root "
                     "lies on the imaginary axis (see the summary for which mode it is).")
    else:
        words.append(f"The {ctx.name} loop is NOT stable{at}: {s['n_unstable']} characteristic roots "
                     f"have Re λ > 0 (abscissa {fnum(s['abscissa'], 5)} 1/s). It has no stability "
                     "margins: the gain and phase figures are distances to the nearest crossings.")
        win = ctx.optional("critical")
        if win is not None:
            words.append(f"In its own delay {ctx.delay_name}: {window_text(win)}.")
    m = ctx.optional("margins")
    if s["stable"] and m is not None and m.stable is True:
        gdb = f" ({fnum(20 * math.log10(m.gm), 3)} dB)" if 0 < m.gm < math.inf else ""
        words.append(f"Exact margins: gain margin {fnum(m.gm, 4)}{gdb}, phase margin "
                     f"{fnum(m.pm, 4)}°, delay margin {fnum(m.dm, 4)} s.")
        win = ctx.optional("critical")
        if win is not None:
            d = "τ0" if ctx.delay_name == "tau0" else ctx.delay_name
            words.append(f"Critical delay (at the nominal gain): the loop {window_text(win, d)}.")
        if s["critical_gain"] is not None:
            words.append(f"Critical gain: at the nominal delay the loop gain may grow to "
                         f"k·GM = {fnum(s['critical_gain'], 5)} 1/s.")
    elif ctx.statuses.get("margins") == "na":
        words.append("Gain, phase and delay margins of a broken loop do not apply to this model; "
                     "its stability in gain and delay is read from the stability chart.")
    if k0 is not None and t0 is not None and ctx.model.loop_form:
        words.append(f"For comparison, the primary model of Proposition 2 is stable iff kτ0 < π/2; "
                     f"here kτ0 = {fnum(k0 * t0, 4)} (π/2 = 1.5708), i.e. critical delay "
                     f"{fnum(math.pi / 2 / k0, 5)} s and critical gain "
                     f"{fnum(math.pi / 2 / t0, 5)} 1/s.")
    words += _pade_sentences(ctx)
    from ..build import section_titles
    titles = section_titles()
    bad = [titles.get(sid, sid) for sid, st in ctx.statuses.items() if st in ("missing", "failed")]
    if bad:
        words.append("Not computed in this report: " + ", ".join(bad) + " (see those sections).")
    for w in words:
        sec.add(Paragraph(w))
