"""Region counts against per-cell truths where roots move fast with the parameters.

The models owner found the region counts of two charts disagreeing with the per-cell counts
(``count_agreement`` 0.71 and 0.75): the seed Newton of a count-changing grid edge started at the
frequency of the root nearest the axis, which was another root than the crossing one, converged
to a crossing outside the edge, and the edge's own curve was never traced, so regions with
different counts merged.  The truths here are computed per cell, independently of the chart:
the certified argument-principle count ``certify.count_roots`` at every cell, and a dense
collocation (degree 60, Breda-Maset-Vermiglio) on sampled cells away from the boundaries.
Tolerance: none -- the counts are integers and must agree at every cell (1.0), near boundaries too.
"""
import numpy as np
import pytest

from delaystab import collocation
from delaystab.certify import count_roots
from delaystab.charts import stability_chart

models = pytest.importorskip("delaystab.models")

REDUCED = {"form": "reduced"}  # the position loop (the decoupled leakage mode removed exactly)


def _truth(model, ch):
    """Per-cell certified unstable counts (every cell)."""
    out = np.empty(ch.n_unstable.shape, int)
    for j, yv in enumerate(ch.y):
        for i, xv in enumerate(ch.x):
            rc = count_roots(model.linear_dde(**{ch.x_name: xv, ch.y_name: yv}, **REDUCED), 0.0)
            assert rc.certified and rc.on_boundary == 0
            out[j, i] = int(rc)
    return out


def _dense_count(dde, N=60):
    ev = collocation.eigenvalues(dde, N)
    return int(np.sum(ev.real > 0))


def _check_against_truth(model, ch, n_dense=6):
    d = ch.diagnostics
    truth = _truth(model, ch)
    region = np.array([r.count for r in ch.regions])[ch.region_labels]
    assert all(r.certified for r in ch.regions)
    assert np.array_equal(region, truth), np.argwhere(region != truth)[:10]
    assert np.array_equal(ch.n_unstable, truth)
    assert d["count_agreement"] == 1.0 and d["disagreements"] == 0
    assert d["region_crossing_inconsistencies"] == 0
    for r in ch.regions:
        assert r.count_from_crossings in (None, r.count)
    # every change of the count between adjacent cells is cut by a traced curve
    lab = ch.region_labels
    assert np.all((truth[:, 1:] == truth[:, :-1]) | (lab[:, 1:] != lab[:, :-1]))
    assert np.all((truth[1:, :] == truth[:-1, :]) | (lab[1:, :] != lab[:-1, :]))
    # dense collocation on sampled cells far from the boundaries (a second, unproven method)
    far = np.argwhere(ch.boundary_distance >= 2)
    rng = np.random.default_rng(11)
    for j, i in far[rng.choice(len(far), size=min(n_dense, len(far)), replace=False)]:
        dde = model.linear_dde(**{ch.x_name: ch.x[i], ch.y_name: ch.y[j]}, **REDUCED)
        assert _dense_count(dde) == truth[j, i] == region[j, i]
    return truth


def test_seal_two_delays_regions_match_cells(blas_single):
    """ehs-two-delays, seal preset, the report's (tau0, tau_f) window at low resolution: the count
    alternates 2, 0, 2, 4 with tau_f (stable only for tau_f ~ 0.5-1.3 ms)."""
    m = models.get("ehs-two-delays", preset="seal")
    ch = stability_chart(m, x=("tau0", 3e-5, 6e-3, 16), y=("tau_f", 3e-5, 6e-3, 12), fixed=REDUCED,
                         progress=False)
    truth = _check_against_truth(m, ch)
    assert list(truth[:, 0]) == [2, 0, 0, 2, 2, 2, 2, 2, 2, 4, 4, 4]
    assert len(ch.boundaries) >= 4
    for c in ch.boundaries:
        assert np.all(c.residuals <= 1e-10)


def test_valve_delay_aileron_regions_match_cells(blas_single):
    """ehs-valve-delay, aileron preset, (k, tau0): the spool delay's crossing curves at
    ~500 rad/s, one per 12.6 ms of tau0, each adding an unstable pair."""
    m = models.get("ehs-valve-delay", preset="aileron")
    ch = stability_chart(m, x=("k", 1.0, 60.0, 16), y=("tau0", 1e-3, 0.05, 12), fixed=REDUCED,
                         progress=False)
    truth = _check_against_truth(m, ch)
    assert truth.max() == 10 and truth.min() == 0
    assert len(ch.boundaries) >= 5
    d = ch.diagnostics
    assert d["boundary_max_residual"] <= 1e-10
