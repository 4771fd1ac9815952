"""Tolerances: probability of instability over assumed parameter tolerances (Monte Carlo with a
certified verdict per sample), the worst case in the tolerance box and the sensitivity of the
critical delay (``delaystab.sweep``)."""
from __future__ import annotations

import inspect
import math

import scipy.stats as st

from ...sweep import critical_delay_sensitivity, sweep, worst_case
from ..content import KeyValues, Paragraph, Table
from .._format import fnum
from ..context import NotApplicable
from ..delaywindow import delay_window, window_text
from ..figures import figure_block

TITLE = "Tolerances: probability of instability"
ORDER = 80

# assumed tolerances (uniform, relative half-width) of the parameters a model has
TOLERANCES = (
    ("B", 0.10, "bulk modulus (oil temperature, entrained air)"),
    ("tauSV", 0.20, "servovalve time constant"),
    ("m", 0.10, "moving mass"),
    ("k", 0.10, "loop gain (valve flow gain, amplifier, transducer)"),
    ("tau0", 0.20, "loop delay (sampling, computation, transmission)"),
    ("tau_f", 0.20, "friction delay"),
)
SAMPLES = {"low": 256, "full": 1024}   # full: P = 0 reads "at most 0.0036" (95 %)


def applies(ctx) -> bool:
    return True


def _dists(ctx):
    p = ctx.params
    out, rows = {}, []
    for name, rel, why in TOLERANCES:
        v = p.get(name)
        if v is None or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            continue
        out[name] = st.uniform(v * (1 - rel), 2 * rel * v)
        unit = ctx.model.parameters.units.get(name, "")
        rows.append([name, fnum(v, 5), f"± {rel * 100:.0f} % uniform",
                     f"[{fnum(v * (1 - rel), 5)}, {fnum(v * (1 + rel), 5)}]", unit, why])
    return out, rows


def build(sec, ctx):
    dists, rows = _dists(ctx)
    if not dists:
        raise NotApplicable("the model has none of the parameters with assumed tolerances ("
                            + ", ".join(n for n, _, _ in TOLERANCES) + ")")
    n = SAMPLES[ctx.resolution]
    fixed = _position_loop(ctx)
    res = sweep(ctx.model, dists, n, seed=0, sampling="lhs", progress=False, fixed=fixed)
    sec.add(Paragraph(
        f"The parameters below are varied independently and uniformly over assumed tolerance "
        f"bands around the operating point (Latin hypercube, {n} samples, seed 0). Every sample's "
        "rightmost characteristic roots are found by Newton's method on its characteristic "
        "quasi-polynomial and proven complete by a certified argument-principle count, so each "
        "verdict is exact; the uncertainty of the probability is the sampling's alone. The "
        "tolerances are assumptions of this report, not measured spreads: rerun "
        "'delaystab sweep' with your own distributions."
        + (" The abscissa is that of the position loop: the mean-pressure (leakage) mode at "
           "−2 B Kc0 / V, which the rod position does not see and which is stable for every "
           "sample, is removed exactly (form='reduced')." if fixed else ""), style="note"))
    sec.add(Table(["parameter", "nominal", "tolerance", "range", "unit", "what varies"], rows,
                  caption="Assumed tolerances.", align=["l", "r", "l", "l", "l", "l"]))
    lo, hi = res.confidence_interval
    w = res.worst
    items = [("P(unstable)", f"{fnum(res.probability_unstable, 4)} ({res.count_unstable} of "
                             f"{res.n_valid} samples)"),
             ("95 % interval (Clopper–Pearson)", f"[{fnum(lo, 4)}, {fnum(hi, 4)}]"),
             ("certified samples", f"{int(res.certified.sum())} of {res.n}"),
             ("worst sample: abscissa", f"{fnum(w['abscissa'], 5)} 1/s"),
             ("worst sample: parameters",
              ", ".join(f"{k} = {fnum(v, 5)}" for k, v in w["parameters"].items()))]
    if res.n_uncertified:
        pl, ph = res.probability_bounds
        items.append(("uncertified samples", f"{res.n_uncertified}: no proven verdict; the "
                      f"fraction of unstable samples lies in [{fnum(pl, 4)}, {fnum(ph, 4)}] and "
                      "the interval counts them either way"))
    if res.n_valid < res.n:
        items.append(("refused by the model", f"{res.n - res.n_valid} samples"))
    sec.add(KeyValues(items, caption="Monte Carlo result."))
    verdict = ("No sampled combination is unstable" if res.count_unstable == 0 else
               f"{res.count_unstable} sampled combinations are unstable")
    sec.add(Paragraph(f"{verdict}: the probability of instability over these tolerances is at "
                      f"most {fnum(hi, 3)} with 95 % confidence."
                      + (" With every sample stable, the largest abscissa marks the slowest "
                         "decay, not the nearest approach to instability: the distance to the "
                         "stability limit is the critical delay and its sensitivities below."
                         if res.count_unstable == 0 else ""),
                      style="verdict-ok" if res.count_unstable == 0 else "verdict-bad"))
    titles, sens_rows = _sensitivities(ctx, res, dists, sec)
    sec.add(Table(["parameter", "influence on the abscissa (Spearman)"] + titles, sens_rows,
                  caption="Rank correlation of each parameter with the spectral abscissa over the "
                          "samples, and (p/τ) dτ/dp of the stable window's ends at the operating "
                          "point (implicit function theorem on the crossing equations; '–' where "
                          "not computed).",
                  align=["l", "r"] + ["r"] * len(titles)))
    sec.add(figure_block(res.plot(max_points=1500, rasterized=False),
                         "Left: histogram of the spectral abscissa in 1/s of the samples, stable "
                         "blue, unstable red. Right: the two parameters with the largest rank "
                         "correlation with the abscissa (SI units, as in the tolerance table), "
                         "each sample coloured by its verdict; star = worst sample."))


def _position_loop(ctx) -> dict:
    """``{"form": "reduced"}`` where the model can remove its leakage mode exactly, else {}."""
    if "form" not in inspect.signature(ctx.model.linear_dde).parameters:
        return {}
    try:
        ctx.model.linear_dde(form="reduced")
    except ValueError:  # the reduction is not exact for this model (it says why)
        return {}
    return {"form": "reduced"}


def _sensitivities(ctx, res, dists, sec):
    """The stable window of tau0 at the operating point, the elasticities of its ends, the
    worst case in the box (full resolution); the table rows."""
    ends = {}
    if ctx.resolution == "full" and "tau0" in dists:
        names = [k for k in dists if k != "tau0"]
        win = delay_window(ctx.model, "tau0", fixed=res.fixed)
        if win.stable_at_nominal and win.value is not None:
            # the upper end: the first loss of stability above the nominal delay (certified)
            ends["upper"] = critical_delay_sensitivity(ctx.model, names=names, fixed=res.fixed,
                                                       lo=win.nominal)
        if win.stable_at_nominal and win.lower is not None and win.lower_omega is not None:
            # the lower end: where a root pair returns to the left half-plane as tau0 grows
            ends["lower"] = critical_delay_sensitivity(ctx.model, names=names, fixed=res.fixed,
                                                       crossing=(win.lower, win.lower_omega))
        lo_t, hi_t = res.box["tau0"]
        inside = [f"{label} end {fnum(1e3 * v, 4)} ms" for label, v in
                  (("the lower", win.lower), ("the upper", win.value))
                  if v is not None and win.stable_at_nominal and lo_t < v < hi_t]
        sec.add(Paragraph(
            "Stable window of τ0 at the operating point: " + window_text(win, "τ0") + "."
            + (f" The tolerance band of τ0 [{fnum(1e3 * lo_t, 4)}, {fnum(1e3 * hi_t, 4)}] ms "
               f"contains {' and '.join(inside)}: the window's ends move with the other "
               "parameters, and the samples whose τ0 falls outside their own window are the "
               "unstable ones."
               if inside else "")
            + (" The elasticities (p/τ) dτ/dp of the window's ends are in the table below."
               if ends else "")))
        wc = worst_case(ctx.model, res, n_starts=2)
        sec.add(Paragraph(f"Worst case in the tolerance box (L-BFGS-B from the worst samples): "
                          f"abscissa {fnum(wc.abscissa, 5)} 1/s "
                          f"({'certified' if wc.certified else 'uncertified'} spectrum, "
                          f"{'stable' if wc.stable else 'UNSTABLE'}) at "
                          + ", ".join(f"{k} = {fnum(v, 5)}" for k, v in wc.parameters.items())
                          + "."))
    elif ctx.resolution != "full":
        sec.add(Paragraph("The stable window of τ0, the sensitivities of its ends and the "
                          "worst-case search are computed at full resolution.", style="note"))
    infl = res.influence
    cols = [("upper", "elasticity of the critical τ0 (upper end)"),
            ("lower", "elasticity of the lower end of the τ0 window")]
    cols = [(key, title) for key, title in cols if key in ends] or cols[:1]
    rows = [[k, fnum(infl.get(k, 0.0), 3)]
            + [fnum(ends[key].elasticities[k], 4) if key in ends and k in ends[key].elasticities
               else "–" for key, _ in cols] for k in dists]
    return [title for _, title in cols], rows
