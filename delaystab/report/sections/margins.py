"""Margins: the exact-delay margins of the open loop against its Padé approximations, every
crossover, the Bode diagram and the exact Nyquist count."""
from __future__ import annotations

import math

from ..content import KeyValues, Paragraph, Table
from .._format import fnum, with_unit
from ..figures import figure_block
from ._text import eq

TITLE = "Margins: exact delay vs Padé"
ORDER = 60


def applies(ctx) -> bool:
    return True


def _verdict(stable, agrees=None) -> str:
    txt = "–" if stable is None else ("stable" if stable else "UNSTABLE")
    return txt + (" (disagrees with exact)" if agrees is False else "")


def _row(label, r, stable, agrees=None):
    gm = r.gm
    gdb = 20 * math.log10(gm) if gm is not None and 0 < gm < math.inf else None
    return [label, fnum(gm, 6), fnum(gdb, 4), fnum(r.pm, 6), fnum(r.wgc, 6), fnum(r.wpc, 6),
            fnum(r.dm, 6), _verdict(stable, agrees)]


def _ms(ms):
    if ms is None:
        return "–"
    val, w = ms
    db = f" ({fnum(20 * math.log10(val), 3)} dB)" if 0 < val < math.inf else ""
    return f"{fnum(val, 4)}{db} at ω = {fnum(w, 5)} rad/s"


def _list(values, n=8, sig=5):
    vals = list(values)
    return ", ".join(fnum(v, sig) for v in vals[:n]) + (" …" if len(vals) > n else "") or "none"


def build(sec, ctx):
    loop, m, pade = ctx.loop, ctx.margins, ctx.pade
    rows = [_row("exact" if r.order is None else f"Padé {r.order}", r, r.stable, r.agrees)
            for r in pade.rows]
    tau0 = ctx.params.get("tau0")
    if ctx.model.loop_form:
        sec.add(Paragraph("The open loop broken at the controller, with the exact delay, against "
                          "rational loops in which the delay is replaced by Padé approximants "
                          "(python-control pade and stability_margins):"))
        sec.add(eq([r"L(s) = G(s)\,e^{-s\tau_0}, \qquad L_n(s) = G(s)\,R_n(s), \quad "
                    r"R_n(s) \approx e^{-s\tau_0}\ \mathrm{(Pad\acute{e}\ order}\ n)"], None,
                   f"open loop, loop delay τ0 = {fnum(tau0, 6)} s"))
    else:
        sec.add(Paragraph("The open loop broken at the controller. This model's delay also acts "
                          "inside the plant, so L(iω) is the exact frequency response of the delayed "
                          "plant (not a rational G times e^(−sτ0)); the delay margin DM is the extra "
                          "delay the loop tolerates in series at the break point, not a change of τ0 "
                          "— the critical τ0 is read from the stability chart.", style="note"))
    if m.stable is True:
        cap = ("Gain margin GM (ratio), phase margin PM, gain/phase crossover frequencies, delay "
               "margin DM = PM/ωgc (the smallest over all gain crossovers) and the closed-loop "
               "verdict of each loop.")
    else:
        cap = ("The exact closed loop is " + ("UNSTABLE" if m.stable is False else "undecided")
               + ": GM and PM are the distances to the nearest crossings of a root through the "
               "imaginary axis, not stability margins, and the delay margin is 0 (the loop is "
               "already unstable).")
        sec.add(Paragraph(cap, style="warning"))
    sec.add(Table(["loop", "GM", "GM (dB)", "PM (°)", "ωgc (rad/s)", "ωpc (rad/s)", "DM (s)",
                   "closed loop"], rows, caption=cap, align=["l"] + ["r"] * 6 + ["l"]))
    gc, pc = m.gain_crossovers, m.phase_crossovers
    items = [("gain crossovers ω (rad/s)", _list(gc.omega)),
             ("phase margin at each (°)", _list(gc.pm, sig=4)),
             ("delay margin at each (s)", _list(gc.dm)),
             ("phase crossovers ω (rad/s)", _list(pc.omega)),
             ("gain margin at each", _list(pc.gm, sig=4)),
             ("stability margin min |1 + L(iω)|", f"{fnum(m.sm, 4)} at ω = {fnum(m.wsm, 5)} rad/s"),
             ("closed-loop bandwidth (−3 dB of T = L/(1 + L))",
              with_unit(ctx.optional("bandwidth"), "rad/s")),
             ("peak sensitivity Ms = max |1/(1 + L)|", _ms(ctx.optional("peak_sensitivity"))),
             ("open-loop unstable poles P", str(m.P)),
             ("closed-loop unstable roots Z (exact Nyquist)", str(m.Z)),
             ("closed loop (exact)", _verdict(m.stable))]
    sec.add(KeyValues(items, caption="Every crossing of the exact loop"))
    if m.notes:
        sec.add(Paragraph("Notes: " + "; ".join(str(n) for n in m.notes), style="note"))
    if pade.disagreements:
        sec.add(Paragraph("Padé orders " + ", ".join(str(o) for o in pade.disagreements)
                          + " predict the wrong closed-loop stability.", style="warning"))
    sec.add(figure_block(ctx.bode.plot(), "Bode diagram of the open loop (magnitude in dB, phase "
                         "in degrees, ω in rad/s): exact delay (solid) and Padé approximants; the "
                         "margins are marked."))
    ny, sp = ctx.nyquist, ctx.optional("spectrum")
    sec.add(Paragraph(f"Nyquist with the exact delay: clockwise encirclements of −1 N = {ny.N}, "
                      f"open-loop unstable poles P = {ny.P}, closed-loop unstable roots Z = N + P = "
                      f"{ny.Z}" + (f" (spectrum: {sp.n_unstable})." if sp is not None else ".")))
    sec.add(figure_block(ny.plot(margins=m), "Nyquist curve of the exact-delay loop (Re L, Im L; it "
                         "spirals into the origin); the critical point −1 is marked."))
