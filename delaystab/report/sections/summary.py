"""Summary: one screen built around the position loop — verdict, dominant pole and damping,
critical delay of this model's own delay, margins, closed-loop figures, assumptions, the leakage
mode named as such, and what Proposition 2 gets wrong (the numbers of ``report --json``)."""
from __future__ import annotations

import math

from ..content import Bullets, KeyValues, Paragraph, Table
from .._format import fnum
from ..delaywindow import window_text
from ..summary import summary

TITLE = "Summary"
ORDER = 0
DEFERRED = True  # built after the other sections: it reports what they found


def applies(ctx) -> bool:
    return True


def delay_text(v, sig=5) -> str:
    """A delay in s with its value in ms (``0.08346 s (83.46 ms)``)."""
    if v is None:
        return "–"
    return f"{fnum(v, sig)} s ({fnum(1e3 * v, 4)} ms)"


def root_text(z, sig=5) -> str:
    """A root in 1/s: real, or a pair a ± bi with its frequency in Hz; with its damping ζ."""
    z = complex(z)
    zeta = -z.real / abs(z) if abs(z) > 0 else float("nan")
    if abs(z.imag) > 1e-12 * max(abs(z), 1.0):
        return (f"{fnum(z.real, sig)} ± {fnum(abs(z.imag), sig)}i 1/s (f = "
                f"{fnum(abs(z.imag) / (2 * math.pi), 4)} Hz, damping ζ = {fnum(zeta, 3)})")
    return f"{fnum(z.real, sig)} 1/s (real: damping ζ = 1, time constant {fnum(-1e3 / z.real, 4)} ms)" \
        if z.real < 0 else f"{fnum(z.real, sig)} 1/s (real, unstable)"


_DELAY_SYMBOL = {"tau0": "τ0", "tau_f": "τf", "tau": "τ"}


def delay_symbol(name: str) -> str:
    return _DELAY_SYMBOL.get(name, name)


def _warnings(sec, ctx, s):
    if s["validation"] != "confirmed":
        sec.add(Paragraph(f"Simulation check {s['validation'].upper()}: {s['validation_reason']}. "
                          "The numbers below are not confirmed by simulation.", style="verdict-bad"))
    from ..build import section_titles
    titles = section_titles()
    failed = [titles.get(sid, sid) for sid, st in ctx.statuses.items() if st == "failed"]
    if failed:
        sec.add(Paragraph("Sections that failed: " + ", ".join(failed) + " (see those sections).",
                          style="verdict-bad"))


def _verdict(sec, ctx, s):
    name, d = ctx.name, delay_symbol(ctx.delay_name)
    if s["stable"] is None:
        sec.add(Paragraph("The stability at the operating point could not be determined: "
                          + s["missing"].get("stable", "the spectrum was not computed") + ".",
                          style="verdict-bad"))
        return
    if s.get("marginal"):
        labels = ctx.optional("labels") or []
        on = [i for i, z in enumerate(ctx.spectrum.roots) if abs(z.real) <= 1e-9 * max(abs(z), 1.0)]
        what = f" — the {labels[on[0]]} mode" if on and on[0] < len(labels) else ""
        pos = ctx.optional("position_root")
        words = (f"The {name} loop is on the stability boundary at the operating point: a root lies "
                 f"on the imaginary axis (at {fnum(ctx.spectrum.roots[on[0]], 5) if on else '?'} 1/s"
                 f"{what}), so it is neither stable nor unstable.")
        if pos is not None and pos.real < 0 and what and "position" not in what:
            words += (f" The position loop itself is stable (dominant pole {fnum(pos, 5)} 1/s): the "
                      "root on the axis is a mode the rod position does not see.")
        sec.add(Paragraph(words, style="verdict-bad"))
        return
    if not s["stable"]:
        sp = ctx.spectrum
        sec.add(Paragraph(f"The {name} loop is UNSTABLE at the operating point: {s['n_unstable']} "
                          f"characteristic roots have Re λ > 0 (the rightmost at "
                          f"{fnum(sp.roots[0], 5)} 1/s). It has no stability margins: the gain and "
                          "phase figures below are the distances to the nearest crossings."
                          + _unstable_window(ctx, d), style="verdict-bad"))
        return
    cert = " (certified root count)" if s["certified"] else " (the root count is NOT certified)"
    words = f"The {name} loop is stable at the operating point{cert}"
    win = ctx.optional("critical")
    if win is not None and (win.value is not None or win.lower is not None):
        words += "; " + window_text(win, d, short=True)
    sec.add(Paragraph(words + ".", style="verdict-ok"))


def _items(ctx, s) -> list:
    d, p = delay_symbol(ctx.delay_name), ctx.params
    items = []
    pos = ctx.optional("position_root")
    if pos is not None:
        items.append(("dominant pole of the position loop" if pos.real < 0 else
                      "rightmost root of the position loop", root_text(pos)))
    win = ctx.optional("critical")
    if win is not None:
        cert = ("" if win.value is None else
                " (certified)" if win.certified else " (NOT certified)")
        items.append((f"critical delay {d} (this model's delay)", window_text(win, d) + cert))
    m = ctx.optional("margins")
    if m is not None:
        gdb = f" ({fnum(20 * math.log10(m.gm), 3)} dB)" if 0 < m.gm < math.inf else ""
        if m.stable is True:
            items.append(("gain / phase / delay margin" if ctx.model.loop_form else
                          "margins at the controller (DM: extra delay in series there, not τ0)",
                          f"GM {fnum(m.gm, 4)}{gdb}, PM {fnum(m.pm, 4)}°, DM {delay_text(m.dm, 4)}"
                          + _negative_pm(m)))
        else:
            items.append(("nearest crossings (not margins: the loop is unstable)",
                          f"in gain ×{fnum(m.gm, 4)}{gdb}, in phase {fnum(m.pm, 4)}°; "
                          "delay margin 0 s"))
    if s["critical_gain"] is not None:
        items.append(("critical loop gain k·GM",
                      f"{fnum(s['critical_gain'], 5)} 1/s (nominal {fnum(p.get('k'), 5)} 1/s)"))
    if s["bandwidth"] is not None:
        items.append(("closed-loop bandwidth (−3 dB)",
                      f"{fnum(s['bandwidth'], 4)} rad/s ({fnum(s['bandwidth'] / (2 * math.pi), 3)} Hz)"))
    if s["peak_sensitivity"] is not None:
        ms = s["peak_sensitivity"]
        items.append(("peak sensitivity Ms", f"{fnum(ms, 4)} ({fnum(20 * math.log10(ms), 3)} dB)"
                      + (f" at ω = {fnum(s['peak_sensitivity_omega'], 4)} rad/s"
                         if s.get("peak_sensitivity_omega") else "")))
    st = s.get("step")
    label = ("step response (rod, 1 mm)" if ctx.paper_model else
             f"step response ({fnum(ctx.small_step, 3)} {ctx.model.input_unit})".replace(" )", ")"))
    if st:
        items.append((label, _step_text(st)))
    elif s["missing"].get("step"):
        items.append((label, s["missing"]["step"]))
    items.append(("spectral abscissa (rightmost root of all modes)",
                  f"{fnum(s['abscissa'], 6)} 1/s" + (f" — {s['abscissa_mode']}"
                                                     if s.get("abscissa_mode") else "")
                  if s["abscissa"] is not None else "–"))
    items.append(("simulation check", s["validation"]))
    return items


def _negative_pm(m) -> str:
    """What a negative phase margin of a stable closed loop means (the Nyquist curve passes −1 on
    the far side at that crossover: a phase lead, i.e. a shorter delay, destabilises)."""
    if not (m.pm < 0 and math.isfinite(m.wgc) and m.wgc > 0):
        return ""
    return (f" — a negative PM of a stable loop: at ω = {fnum(m.wgc, 4)} rad/s a phase lead of "
            f"{fnum(-m.pm, 3)}°, i.e. a loop delay {fnum(-1e3 * math.radians(m.pm) / m.wgc, 3)} ms "
            "shorter, destabilises it")


def _unstable_window(ctx, d) -> str:
    win = ctx.optional("critical")
    return "" if win is None else " In its own delay it is " + window_text(win, d).replace(
        "UNSTABLE at the nominal", "unstable at the nominal") + "."


def _step_text(st) -> str:
    def t(v):
        return "–" if v is None else f"{fnum(1e3 * v, 4)} ms"
    settle = (t(st["settling_time"]) if st.get("settling_time") is not None else
              f"not settled within the {fnum(st['t_end'], 3)} s run" if st.get("t_end") else "–")
    return (f"rise time {t(st.get('rise_time'))}, settling time (2 %) {settle}, "
            f"overshoot {fnum(100 * st['overshoot'], 3) + ' %' if st.get('overshoot') is not None else '–'}"
            + (f", steady-state error {_length(st['steady_state_error'])}"
               if st.get("steady_state_error") is not None else ""))


def _length(v) -> str:
    """A length in m, in µm or mm where that reads better (a 1 mm step's error: µm)."""
    a = abs(v)
    if 0 < a < 1e-3:
        return f"{fnum(1e6 * v, 3)} µm"
    return f"{fnum(1e3 * v, 4)} mm" if 0 < a < 1 else f"{fnum(v, 3)} m"


def _branch_table(sec, s):
    br = s.get("branches")
    if not br:
        return
    vals = list(br.values())
    same = all(abs(complex(*v["position_root"]) - complex(*vals[0]["position_root"]))
               <= 1e-9 * abs(complex(*vals[0]["position_root"])) for v in vals)
    if same:
        sec.add(Paragraph("Both valve branches (x5 ≥ 0, eq. (19); x5 < 0, eq. (20)) give the same "
                          "linearisation at this operating point (no load): the numbers hold for "
                          "either direction of motion.", style="note"))
        return
    def root(v):
        z = complex(*v["position_root"])
        return fnum(z if z.imag else z.real, 5)
    rows = [[b, root(v), fnum(v["position_damping"], 3),
             "stable" if v["stable"] else "UNSTABLE",
             delay_text(v["critical_delay"]) if v["critical_delay"] is not None else "–"]
            for b, v in br.items()]
    sec.add(Table(["valve branch", "position pole (1/s)", "damping ζ", "at the operating point",
                   "critical delay"], rows, caption="Each valve branch of (21) at its own operating "
                  "point (under load the two directions of motion differ).",
                  align=["l", "r", "r", "l", "r"]))


def _other_modes(sec, ctx, s):
    labels = ctx.optional("labels")
    pos = ctx.optional("position_root")
    if not labels or pos is None or labels[0] == "position loop" or s["abscissa"] is None:
        return
    sec.add(Paragraph(f"The spectral abscissa {fnum(s['abscissa'], 5)} 1/s is the "
                      f"{labels[0]} mode, not the position loop's: the rod position x1 does not see "
                      "it, so it sets no limit on the position response"
                      + (" (the stability chart shows the position loop alone)."
                         if ctx.chart_position_loop else "."), style="note"))


def _equivalent(ctx) -> str:
    """The primary model equivalent to this loop at its gain crossover (``primary_equivalent``)."""
    fn = getattr(ctx.model, "primary_equivalent", None)
    if fn is None:
        return ""
    try:
        e = fn()
    except (ValueError, ArithmeticError):
        return ""
    if e.get("n_crossovers", 1) > 1:
        return (f" The loop has {e['n_crossovers']} gain crossovers (|L(iω)| > 1 again near its "
                "resonance): no primary model (7) is equivalent to it, and Prop. 2 does not "
                "describe where it loses stability.")
    alpha = e.get("alpha")
    return (f" The exact split (primary_equivalent()): the primary model with k = ωc = {fnum(e['k'], 5)} "
            f"1/s and τ0 = τ0 + τ + τe = {fnum(1e3 * e['tau0_primary'], 4)} ms (hydromechanical lag "
            f"τ = {fnum(1e3 * e['tau'], 3)} ms of (5)"
            + (f", valve lag τe = {fnum(alpha, 4)} τSV" if alpha is not None else "")
            + "): with one gain crossover it has this loop's critical delay.")


def _prop2(sec, ctx, s):
    """What Proposition 2 (kτ0 < π/2 of the primary model) says against this loop's exact limit."""
    from ...exact import primary_critical_delays
    from ...models import PrimaryModel
    p, d = ctx.params, ctx.delay_name
    dde = ctx.optional("dde")
    prim = (getattr(dde, "meta", None) or {}).get("primary") or {}
    if prim.get("applies") is False and prim.get("reason"):
        sec.add(Paragraph("Proposition 2 (kτ0 < π/2) does not apply to this model: "
                          f"{prim['reason']}.", style="note"))
        return
    if not ctx.model.loop_form or "k" not in p or d != "tau0" or "tau0" not in p:
        return
    k = p["k"]
    t_prop = float(primary_critical_delays(k)[0])
    if s["critical_delay"] is None:
        if s["stable"] is False and k * p["tau0"] < math.pi / 2:
            sec.add(Paragraph(f"What Proposition 2 gets wrong: kτ0 = {fnum(k * p['tau0'], 4)} < π/2 "
                              "predicts a stable loop at the nominal delay, but this loop is "
                              "unstable there (see the critical delay above).", style="note"))
        return
    tc = s["critical_delay"]
    if isinstance(ctx.model, PrimaryModel):
        sec.add(Paragraph(f"This is the primary model of Proposition 2: kτ0 < π/2 is exact here "
                          f"(critical delay π/(2k) = {delay_text(t_prop)}).", style="note"))
        return
    over = t_prop - tc
    text = (f"What Proposition 2 gets wrong: with this loop's gain k = {fnum(k, 5)} 1/s, kτ0 < π/2 "
            f"puts the critical delay at π/(2k) = {fnum(1e3 * t_prop, 4)} ms, but the loop loses "
            f"stability at τ0 = {fnum(1e3 * tc, 4)} ms: ")
    win = ctx.optional("critical")
    w = s.get("critical_delay_omega")
    pos = ctx.optional("position_root")
    if w and not 0.5 < w / k < 2.0:
        # not the primary model's crossing near omega = k: a resonance of the loop decides
        text += (f"the root pair crosses at {fnum(w, 4)} rad/s, far from the primary model's "
                 f"ω ≈ k = {fnum(k, 4)} rad/s")
        if pos is not None and pos.imag:
            text += (f" — the lightly damped mode of the position loop ({fnum(abs(pos.imag), 4)} "
                     f"rad/s, ζ = {fnum(-pos.real / abs(pos), 2)}), which the first-order primary "
                     "model does not have")
        text += "."
        if win is not None and win.lower is not None:
            text += (f" Proposition 2 also cannot say that the loop is unstable for τ0 below "
                     f"{fnum(1e3 * win.lower, 4)} ms: a smaller delay destabilises this loop.")
    elif over > 0:
        text += (f"Prop. 2 is not conservative here — it allows {fnum(1e3 * over, 3)} ms "
                 f"({fnum(100 * over / tc, 3)} %) more delay than the loop tolerates, because the "
                 "servovalve and hydromechanical lags add to the loop delay.")
        if "tauSV" in p and p["tauSV"] > 0:
            alpha = (t_prop - tc) / p["tauSV"]
            text += (f" Lumping the whole gap into the servovalve lag τe = ατSV of (6) would "
                     f"need α ≈ {fnum(alpha, 3)} (τSV = {fnum(1e3 * p['tauSV'], 3)} ms).")
    else:
        text += f"Prop. 2 is conservative here by {fnum(-1e3 * over, 3)} ms."
    text += _equivalent(ctx)
    sec.add(Paragraph(text, style="note"))


def build(sec, ctx):
    s = summary(ctx)
    _warnings(sec, ctx, s)
    _verdict(sec, ctx, s)
    sec.add(KeyValues(_items(ctx, s), caption="The position loop at the operating point"))
    _branch_table(sec, s)
    if s["assumptions"]:
        sec.add(Bullets(list(s["assumptions"]), caption="Assumptions"))
    if ctx.notes:
        sec.add(Bullets(list(ctx.notes), caption="Notes from the model and the analyses"))
    _other_modes(sec, ctx, s)
    _prop2(sec, ctx, s)
