"""Charts of the paper's hydraulic loop models (reduced grids): exact boundaries on the family
itself, region counts against per-cell counts, both branches of the switching model."""
import numpy as np
import pytest

models = pytest.importorskip("delaystab.models")
from delaystab.charts import stability_chart  # noqa: E402


def _checks(ch):
    d = ch.diagnostics
    assert ch.boundaries, "no crossing curve in the window"
    for c in ch.boundaries:
        assert np.all(c.residuals <= 1e-10)
        assert c.direction in (-1, 0, 1)
    assert d["boundary_max_residual"] <= 1e-10
    assert d["count_agreement"] >= 0.999
    assert d["max_disagreement_distance"] <= 1.0
    assert d["region_crossing_inconsistencies"] == 0
    assert all(r.certified for r in ch.regions)
    assert 0 in [r.count for r in ch.regions]
    for r in ch.regions:
        assert r.count_from_crossings in (None, r.count)


def _kt(name, **fixed):
    M = models.get(name, preset="bare")
    k0, t0 = M.parameters["k"], M.parameters["tau0"]
    return stability_chart(M, x=("k", 0.05 * k0, 4 * k0, 20), y=("tau0", 0.2 * t0, 6 * t0, 16),
                           fixed=fixed or None, progress=False)


def test_ehs_loop_k_tau0():
    ch = _kt("ehs")
    _checks(ch)
    assert ch.boundaries[0].kind == "closed form"
    # the grid ran Newton on the verified quasi-polynomial; the matrix path gives the same chart
    assert ch.settings["quasipolynomial"] and ch.diagnostics["qp_rows"] == len(ch.y)
    assert ch.diagnostics["qp_rejected"] == 0
    assert ch.diagnostics["boundary_closed_form_source"].startswith("quasi-polynomial")
    M = models.get("ehs", preset="bare")
    k0, t0 = M.parameters["k"], M.parameters["tau0"]
    mat = stability_chart(M, x=("k", 0.05 * k0, 4 * k0, 20), y=("tau0", 0.2 * t0, 6 * t0, 16), progress=False,
                          quasipolynomial=False, boundaries=False, check_every=ch.settings["check_every"])
    assert not mat.settings["quasipolynomial"] and mat.diagnostics["qp_rows"] == 0
    assert np.array_equal(mat.n_unstable, ch.n_unstable)
    fin = np.isfinite(ch.abscissa)
    assert fin.all() and np.isfinite(mat.abscissa).all()
    assert np.max(np.abs(mat.abscissa - ch.abscissa) / np.maximum(1.0, np.abs(mat.abscissa))) <= 1e-9
    # the 5-state loop's first boundary lies near (below) the primary model's k tau0 = pi/2
    P = np.asarray(ch.boundaries[0])
    assert np.all(P[:, 0] * P[:, 1] < np.pi / 2 * 1.5)


@pytest.mark.parametrize("branch", ["x5>=0", "x5<0"])
def test_ehs_control_delay_branches(branch):
    ch = _kt("ehs-control-delay", branch=branch)
    _checks(ch)
    assert ch.fixed == {"branch": branch}


def test_ehs_valve_delay():
    _checks(_kt("ehs-valve-delay"))


def test_ehs_two_delays_delay_plane():
    M = models.get("ehs-two-delays", preset="bare")
    t0, tf = M.parameters["tau0"], M.parameters["tau_f"]
    ch = stability_chart(M, x=("tau0", 0.2 * t0, 12 * t0, 18), y=("tau_f", 0.2 * tf, 6 * tf, 15),
                         fixed={"k": 2.0 * M.parameters["k"]}, progress=False)
    _checks(ch)
    assert {c.kind for c in ch.boundaries} == {"continuation"}
