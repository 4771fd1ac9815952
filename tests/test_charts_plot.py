"""The chart figure: read back from SVG (labels, units, ticks), the primary overlay drawn once and
named, the legend outside the axes, the operating point, a stable palette that is not flat."""
import io
import math
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import delaystab as ds  # noqa: E402
from delaystab.charts import stability_chart  # noqa: E402
from delaystab.plotting._result import PlotResult  # noqa: E402

models = pytest.importorskip("delaystab.models")


@pytest.fixture(scope="module")
def ehs_charts():
    M = models.get("ehs", preset="bare")
    k0, t0 = M.parameters["k"], M.parameters["tau0"]
    ax = dict(x=("k", 0.05 * k0, 4 * k0, 24), y=("tau0", 0.2 * t0, 6 * t0, 18), progress=False)
    return M, stability_chart(M, **ax), stability_chart(M, fixed={"form": "reduced"}, **ax)


def _svg(pr):
    buf = io.StringIO()
    pr.figure.savefig(buf, format="svg")
    return buf.getvalue()


def test_plot_result_and_primary_overlay(ehs_charts, close_figures):
    M, ch, _ = ehs_charts
    pr = ch.plot()
    assert isinstance(pr, PlotResult) and pr.ax is pr.axes[0, 0]
    # the overlay k tau0 = pi/2 + 2 pi m, named, on the closed form itself
    prim = pr.lines["primary"]
    assert prim
    for line in prim:
        k, t = (np.asarray(v, float) for v in line.get_data())
        m = np.round((k * t - math.pi / 2) / (2 * math.pi))
        assert np.allclose(k * t, math.pi / 2 + 2 * math.pi * m, rtol=1e-12)
    assert len(pr.lines["boundaries"]) == len(ch.boundaries)
    # the operating point is the model's own (k, tau0)
    op = pr.lines["operating_point"]
    assert op is not None
    assert np.allclose(np.ravel(op.get_data()), [M.parameters["k"], M.parameters["tau0"]])
    # the legend sits below the axes, so it covers no region count
    pr.figure.canvas.draw()
    leg = pr.lines["legend"].get_window_extent()
    axbox = pr.ax.get_window_extent()
    assert leg.y1 <= axbox.y0
    for t in pr.lines["counts"]:
        assert not t.get_window_extent().overlaps(leg)


def test_svg_labels_units_and_ticks(ehs_charts, close_figures):
    _, ch, _ = ehs_charts
    pr = ch.plot()
    cb = pr.lines["colorbar"]
    ticks = np.asarray(cb.get_ticks())
    assert (ticks < 0).sum() >= 2 and (ticks > 0).sum() >= 2 and np.any(ticks == 0)
    svg = _svg(pr)
    # matplotlib writes text as <!-- ... --> comments before the glyph paths
    text = " ".join(re.findall(r"<!-- (.*?) -->", svg))
    assert "[1/s]" in text and "[s]" in text
    assert "spectral abscissa" in text and "operating point" in text
    assert "crossing curves (exact)" in text


def test_stable_palette_not_flat(ehs_charts, close_figures):
    """The full model's stable abscissa is capped by the leakage mode; the reduced form (the
    position loop) has a graded stable part, drawn in a palette distinct from the unstable one."""
    M, full, red = ehs_charts
    st = full.n_unstable == 0
    # the leakage mode caps the full model: most stable cells share one abscissa
    a = full.abscissa[st]
    assert np.mean(np.isclose(a, np.median(a), rtol=1e-6)) > 0.5
    # the reduced form's stable part spans more than a decade of decay rates ...
    b = red.abscissa[red.n_unstable == 0]
    assert b.min() < 10 * b.max() < 0
    # ... and the plot gives it many colours, none of them an unstable colour
    pr = red.plot()
    mesh = pr.lines["mesh"]
    rgba = mesh.cmap(mesh.norm(np.clip(red.abscissa, mesh.norm.vmin, mesh.norm.vmax)))
    stable_cols = {tuple(np.round(c, 3)) for c in rgba[red.n_unstable == 0]}
    unstable_cols = {tuple(np.round(c, 3)) for c in rgba[red.n_unstable > 0]}
    assert len(stable_cols) >= 20
    assert not (stable_cols & unstable_cols)
    # the damping contours of the rightmost oscillating root are drawn on the full model too
    assert full.plot().lines["damping"] is not None


def test_primary_overlay_absent_outside_window(close_figures):
    ch = stability_chart(lambda k, tau: ds.LinearDDE([[0.0]], [(tau, [[-k]])]), x=("k", 0.1, 0.5, 6),
                         y=("tau", 0.1, 0.5, 6), progress=False)
    assert ch.plot().lines["primary"] == []  # k tau <= 0.25 < pi/2 everywhere
    assert ch.plot(analytic=False).lines["primary"] == []
    assert ch.operating_point is None and ch.plot().lines["operating_point"] is None
