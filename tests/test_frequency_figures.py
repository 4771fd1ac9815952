"""The frequency figures read back: units on every axis, the Nyquist window showing -1 and the
-1/GM crossing (EHS: -0.148), direction arrows, titles that say which delay is exact, Padé curves
in distinguishable colours, Bode ranges from the crossovers (SVG text and the artists)."""
import re

import matplotlib
matplotlib.use("Agg")
import matplotlib.colors as mcolors  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import delaystab as ds  # noqa: E402
from delaystab import models  # noqa: E402
from delaystab.plotting._result import PlotResult  # noqa: E402


@pytest.fixture(scope="module")
def ehs():
    L = models.get("ehs", preset="bare").loop()
    return L, ds.margins(L)


def _svg_text(pr, tmp_path, name):
    import matplotlib.pyplot as plt
    with plt.rc_context({"svg.fonttype": "none"}):
        path = pr.savefig(tmp_path / f"{name}.svg")
    plt.close(pr.figure)
    return re.sub(r"<[^>]+>", " ", path.read_text(encoding="utf-8"))


def test_nyquist_zoom_shows_minus_one_and_the_gain_margin_crossing(ehs, tmp_path, close_figures):
    L, m = ehs
    assert abs(-1 / m.gm - (-0.148)) < 5e-4            # the EHS crossing the reviewers could not read
    pr = ds.nyquist(L).plot(margins=m)
    assert isinstance(pr, PlotResult) and pr.axes.shape == (1, 2)
    az, aw = pr.axes[0]
    x0, x1 = az.get_xlim()
    assert x0 < -1.0 < -0.148 < 0.0 < x1 and x1 - x0 <= 3.0
    y0, y1 = az.get_ylim()
    assert y0 < 0 < y1 and y1 - y0 <= 3.0
    arrows = [c for c in az.get_children() if isinstance(c, matplotlib.text.Annotation)
              and c.arrow_patch is not None]
    assert len(arrows) >= 3                               # the -1/GM label and the crossings' arrows
    assert len(pr.lines["phase_crossings"].get_xdata()) == len(m.phase_crossovers)
    assert aw.get_xlim()[1] >= 10                          # the whole curve, clipped at |L| = 20
    text = _svg_text(pr, tmp_path, "nyq")
    for s in ("Re L(iω) (dimensionless)", "Im L(iω) (dimensionless)", "−1/GM = -0.148",
              "exact loop delay τ = 0.01 s", "N = 0, P = 0, Z = 0 (stable)", "rad/s"):
        assert s in text, s


def test_internal_delay_loop_is_not_titled_with_a_zero_loop_delay(tmp_path, close_figures):
    L = models.get("ehs-valve-delay", preset="bare").loop()
    m = ds.margins(L)
    for pr in (ds.nyquist(L).plot(margins=m), ds.bode(L, margins_=m).plot()):
        text = _svg_text(pr, tmp_path, "dde")
        assert "exact internal delays" in text and "τ = 0 s" not in text


def test_bode_ranges_units_and_distinguishable_pade_colours(ehs, tmp_path, close_figures):
    L, m = ehs
    bd = ds.bode(L, orders=(1, 2, 3, 5, 8), margins_=m)
    assert bd.omega.max() <= 40 * m.wpc and bd.omega.min() >= m.wgc / 200   # not 3e5 rad/s
    pr = bd.plot()
    assert isinstance(pr, PlotResult) and pr.axes.shape == (2, 1)
    am, ap = pr.axes[:, 0]
    assert am.get_ylim()[0] >= -130                        # not -230 dB
    rgb = [mcolors.to_rgb(line.get_color()) for line in pr.lines["pade"].values()]
    assert len(set(rgb)) == 5
    assert not any(r > 0.6 and g > 0.6 and b < 0.4 for r, g, b in rgb)      # no yellow on white
    d = [np.linalg.norm(np.subtract(a, b)) for i, a in enumerate(rgb) for b in rgb[i + 1:]]
    assert min(d) > 0.25
    text = _svg_text(pr, tmp_path, "bode")
    for s in ("|L(iω)| (dB)", "arg L(iω) (deg)", "ω (rad/s)", "Padé 1", "Padé 8",
              "PM margin 74.6° at 17.7 rad/s", "GM margin 6.76"):
        assert s in text, s


def test_unstable_loop_figures_say_crossing_not_margin(tmp_path, close_figures):
    L = ds.DelayedLoop(([1.8], [1.0, 0.0]), 1.0)
    m = ds.margins(L)
    text = _svg_text(ds.bode(L, margins_=m).plot(), tmp_path, "unstable")
    assert "PM crossing" in text and "closed loop unstable" in text and "margin" not in \
        text.replace("PM crossing", "").replace("GM crossing", "")
    text = _svg_text(ds.nyquist(L).plot(), tmp_path, "unstable_nyq")
    assert "Z = 2 (unstable)" in text


def test_result_plots_return_plot_results(close_figures):
    L = ds.DelayedLoop(([25.0], [1.0, 10.0, 10.0, 10.0]), 0.1)
    import matplotlib.pyplot as plt
    for pr in (ds.margins(L).plot(), ds.pade_margins(L, orders=(1, 3)).plot(),
               ds.bode(L).plot(), ds.nyquist(L).plot()):
        assert isinstance(pr, PlotResult) and pr.figure is pr.ax.figure
        plt.close(pr.figure)
    fig, ax = plt.subplots()
    pr = ds.nyquist(L).plot(ax=ax)                         # one Axes: the zoomed panel only
    assert pr.ax is ax and pr.axes.shape == (1, 1)
    plt.close(fig)
