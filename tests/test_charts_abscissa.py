"""Per-cell abscissa of a chart against an independent certified spectrum at every cell.

ehs-valve-delay: the delay tau0 acts inside the plant (x5' = -x5(t - tau0)/tauSV + ...), so as tau0
grows new delay-chain roots rise from Re = -inf, faster than the tracking can follow; one of them
becomes the rightmost pair.  Every cell's abscissa must still be right (not only its count)."""
import numpy as np
import pytest

models = pytest.importorskip("delaystab.models")
from delaystab.charts import stability_chart  # noqa: E402
from delaystab.spectrum import spectrum  # noqa: E402


@pytest.fixture(scope="module")
def valve_truth():
    """The model, the window and per-cell truth: a certified spectrum at every cell."""
    M = models.get("ehs-valve-delay", preset="bare")
    k0, t0 = M.parameters["k"], M.parameters["tau0"]
    x, y = ("k", k0 / 25, 4 * k0, 24), ("tau0", t0 / 100, 6 * t0, 20)
    xs, ys = np.linspace(*x[1:]), np.linspace(*y[1:])
    truth = np.empty((len(ys), len(xs)))
    count = np.empty(truth.shape, int)
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            sp = spectrum(M.linear_dde(k=xv, tau0=yv), n_roots=2)
            assert sp.certified
            truth[j, i] = sp.abscissa
            count[j, i] = sp.n_unstable if sp.abscissa < 0 else spectrum(M.linear_dde(k=xv, tau0=yv)).n_unstable
    return M, x, y, truth, count


@pytest.mark.parametrize("boundaries", [True, False])
def test_valve_delay_abscissa_every_cell(valve_truth, boundaries):
    M, x, y, truth, count = valve_truth
    ch = stability_chart(M, x=x, y=y, progress=False, boundaries=boundaries)
    err = np.abs(ch.abscissa - truth) / np.maximum(1.0, np.abs(truth))
    bad = np.argwhere(~(err <= 1e-8))
    assert bad.size == 0, f"{len(bad)} cells with a wrong abscissa, max rel. error {np.nanmax(err):.3g}; " \
                          f"first (j, i): {bad[:5].tolist()}"
    # without the region cross-check the per-cell counts themselves must be right
    assert np.array_equal(ch.n_unstable, count)
    assert ch.diagnostics["cells_chain"] > 0
