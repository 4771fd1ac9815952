"""Stability chart: spectral abscissa and unstable-root counts over (k, τ0) (or the two delays),
the exact crossing curves, the primary model's boundary kτ0 = π/2 and the operating point."""
from __future__ import annotations

import math

import numpy as np

from ..content import KeyValues, Paragraph
from .._format import fnum
from ..context import crossing_above
from ..figures import figure_block, figure_of
from ..mathsvg import figure_png

TITLE = "Stability chart"
ORDER = 50

_UNITS = {"k": "1/s", "tau0": "s", "tau_f": "s"}


def applies(ctx) -> bool:
    return True


def _has_primary(plot, x, y) -> bool:
    """Whether the plot shows the primary boundary kτ0 = π/2 (+ 2πm) inside the window."""
    from ...plotting._result import PlotResult
    if isinstance(plot, PlotResult):
        return bool(plot.lines.get("primary"))
    # until the chart plot returns PlotResult.lines: the first curve τ0 = (π/2)/k enters the
    # window iff its lowest point, at the right edge, lies below the top
    return (x[0], y[0]) == ("k", "tau0") and (math.pi / 2) / x[2] <= y[2]


def _caption(x, y, primary, position_loop):
    what = ("colour = spectral abscissa of the position loop in 1/s (the decoupled mean-pressure "
            "mode removed exactly: it would cap the colour at its own constant rate)"
            if position_loop else "colour = spectral abscissa in 1/s")
    if (x[0], y[0]) == ("k", "tau0"):
        prim = ("dashed = the primary model's boundary kτ0 = π/2 (+ 2πm) of Proposition 2"
                if primary else "the primary model's boundary kτ0 = π/2 of Proposition 2 lies "
                "outside this window (above it)")
        return (f"Stability chart in (k [1/s], τ0 [s]): {what} (blue stable, red unstable), "
                "numbers = unstable roots per region, solid = exact crossing curves of this model, "
                f"{prim}, circle = the operating point.")
    return (f"Stability chart in ({x[0]} [s], {y[0]} [s]): {what}, solid = exact crossing "
            "curves, numbers = unstable roots per region, circle = the operating point.")


def build(sec, ctx):
    x, y, op = ctx.chart_window
    chart = ctx.chart
    nu = np.asarray(chart.n_unstable)
    ab = np.asarray(chart.abscissa, dtype=float)
    xl = f"{x[0]} ∈ [{fnum(x[1], 4)}, {fnum(x[2], 4)}] {_UNITS.get(x[0], '')}".rstrip()
    yl = f"{y[0]} ∈ [{fnum(y[1], 4)}, {fnum(y[2], 4)}] {_UNITS.get(y[0], '')}".rstrip()
    sec.add(Paragraph(f"Spectral abscissa and number of unstable roots over {xl} × {yl} on a "
                      f"{x[3]} × {y[3]} grid, with the exact stability-crossing curves (where a "
                      "root is on the imaginary axis) drawn over it."))
    plot = chart.plot(analytic=(x[0], y[0]) == ("k", "tau0"))
    fig = figure_of(plot)  # the chart plot marks the operating point (chart.operating_point)
    ctx.attachments["chart.png"] = figure_png(fig, dpi=120)
    block = sec.add(figure_block(fig, _caption(x, y, _has_primary(plot, x, y),
                                               ctx.chart_position_loop)))
    ctx.attachments["chart.svg"] = '<?xml version="1.0" encoding="utf-8"?>\n' + block.svg + "\n"
    fin = ab[np.isfinite(ab)]
    items = [("window", f"{xl}, {yl}"), ("grid", f"{x[3]} × {y[3]} = {x[3] * y[3]} cells"),
             ("stable cells", f"{float(np.mean(nu == 0)) * 100:.1f} %" if nu.size else "–"),
             ("largest unstable-root count", str(int(nu.max())) if nu.size else "–"),
             ("abscissa range", f"{fnum(fin.min(), 4)} … {fnum(fin.max(), 4)} 1/s" if fin.size
              else "–"),
             ("crossing curves", str(len(chart.boundaries))),
             ("regions", str(len(chart.regions)))]
    if np.any(chart.failed):
        items.append(("FAILED cells", f"{int(np.sum(chart.failed))} of {chart.failed.size} (shown "
                      "blank); first errors: " + "; ".join(e["message"] for e in chart.errors[:3])))
    crit = crossing_above(chart, op)
    if crit is not None:
        unit = " s" if y[0].startswith("tau") else ""
        items.append((f"first crossing curve above the operating point (at {x[0]} = "
                      f"{fnum(op[0], 5)} {_UNITS.get(x[0], '')})".replace(" )", ")"),
                      f"{y[0]} = {fnum(crit[0], 5)}{unit}, ω = {fnum(crit[1], 5)} rad/s"))
    win = ctx.optional("critical")
    if (crit is not None and win is not None and win.stable_at_nominal and win.value is not None
            and y[0] == ctx.delay_name):
        items.append(("critical delay from the exact crossing structure (charts.critical_delay)",
                      f"{fnum(win.value, 6)} s: the chart's curve agrees to "
                      f"{fnum(abs(crit[0] - win.value) / win.value, 2)} (relative)"))
    sec.add(KeyValues(items, caption="Chart summary"))
