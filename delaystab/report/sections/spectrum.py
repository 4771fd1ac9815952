"""Spectrum: the rightmost characteristic roots, the certified count and the root plot."""
from __future__ import annotations

from ..content import KeyValues, Paragraph, Table
from .._format import fnum
from ..figures import figure_block
from ..tables import root_table

TITLE = "Spectrum"
ORDER = 40

_COUNT_METHOD = {"ball": "argument principle in ball arithmetic",
                 "bound": "the proven root bound excludes every root", "exact": "trivial system"}


def applies(ctx) -> bool:
    return True


def build(sec, ctx):
    sp = ctx.spectrum
    verdict = ("stable: every characteristic root has Re λ < 0" if sp.stable else
               "on the stability boundary (a root within rounding of the imaginary axis)"
               if sp.marginal else f"UNSTABLE: {sp.n_unstable} roots with Re λ > 0")
    sec.add(Paragraph(f"At the operating point the linearised loop is {verdict}.",
                      style="verdict-ok" if sp.stable else "verdict-bad"))
    count = sp.count
    how = f" ({_COUNT_METHOD.get(count.method, count.method)})" if count is not None else ""
    cert = (f"certified: an independent count of the roots{how} agrees with the listed roots "
            f"right of Re λ = {fnum(sp.gamma, 4)} 1/s" if sp.certified else
            "NOT certified: the independent root count did not confirm the listed roots")
    sec.add(Paragraph("Certificate: " + cert + ".", style="note" if sp.certified else "warning"))
    cols, rows = root_table(sp, ctx.optional("labels"))
    sec.add(Table(cols, rows, caption=f"The {len(sp.roots)} rightmost characteristic roots, one row "
                  "per real root or conjugate pair (Newton-polished; residual = relative backward "
                  "error; ζ = −Re λ/|λ|, f = |Im λ|/2π; mode = which motion the root belongs to).",
                  align=["r"] * (len(cols) - 1) + ["l" if cols[-1] == "mode" else "r"]))
    items = [("spectral abscissa", f"{fnum(sp.abscissa, 8)} 1/s"),
             ("roots with Re λ > 0", str(int(sp.n_unstable))),
             ("certified", "yes" if sp.certified else "NO"),
             ("collocation degree N", str(sp.N))]
    if count is not None:
        items += [("count method", _COUNT_METHOD.get(count.method, str(count.method))),
                  ("count contour half-height", f"{fnum(count.radius, 6)} rad/s"),
                  ("det Δ evaluations", str(count.n_evaluations))]
    if sp.message:
        items.append(("diagnostics", str(sp.message)))
    sec.add(KeyValues(items, caption="Spectrum diagnostics"))
    fig, zoomed = _root_figure(sp, ctx.optional("labels"))
    sec.add(figure_block(fig, "Rightmost characteristic roots in the complex plane (Re λ in "
                         "1/s, Im λ in rad/s); the shaded band is the region in which the listing "
                         "is certified complete" + (", right: the rightmost roots enlarged, each "
                                                    "named by its mode." if zoomed else ".")))


def _root_figure(sp, labels):
    """The root plot, and beside it the three rightmost roots (pairs counted once) enlarged with
    their mode names: the far roots set the full plot's scale and crowd the dominant ones at 0."""
    import matplotlib.pyplot as plt
    import numpy as np
    roots = np.asarray(sp.roots)
    upper = [i for i, z in enumerate(roots) if z.imag >= 0]
    near = upper[:3]
    if len(upper) <= 3 or not near:
        return sp.plot(), False
    zs = roots[near]
    span_re = max(abs(zs.real).max(), 1e-12)
    crowded = abs(roots[upper[3]].real) > 3 * span_re
    if not crowded:
        return sp.plot(), False
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 4.0), constrained_layout=True)
    sp.plot(ax=a1)
    sp.plot(ax=a2, title="rightmost roots enlarged")
    leg = a2.get_legend()
    if leg is not None:
        leg.remove()
    xr = (-1.35 * span_re, 0.35 * span_re)
    ym = max(abs(zs.imag).max() * 1.45, 0.5 * span_re)
    a2.set_xlim(*xr)
    a2.set_ylim(-ym, ym)
    for k, i in enumerate(near):  # labels of neighbouring real roots alternate above / below
        z = roots[i]
        name = labels[i] if labels and i < len(labels) else ""
        text = f"{z.real:.4g}" + (f" ± {abs(z.imag):.4g}i" if z.imag else "") + (f"\n{name}" if name else "")
        below = k % 2 == 1 and not z.imag
        a2.annotate(text, (z.real, z.imag), textcoords="offset points",
                    xytext=(0, -10 if below else 8), ha="center",
                    va="top" if below else "bottom", fontsize=7.5)
    return fig, True
