"""Stability charts: exact boundaries, region counts, grid classification, API behaviour.

Reduced grids and one shared primary-model chart (module-scoped fixture, reused by the
continuation, jobs, output, plot and dask tests) keep the file well under a minute on two cores.
"""
import json
import math

import numpy as np
import pytest

from delaystab import LinearDDE
from delaystab.charts import Chart, ChartError, stability_chart

PI = math.pi


def primary(k, tau):
    """x' = -k x(t - tau): stable iff k tau < pi/2, a new unstable pair at k tau = pi/2 + 2 pi m."""
    return LinearDDE([[0.0]], [(tau, [[-k]])])


def loop3(k, tau):
    """3-state loop x' = A x - k b c^T x(t - tau) (a lightly damped plant with an integrator)."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, -0.5, 4.0], [0.0, -4.0, -1.0]])
    b = np.array([[0.0], [0.0], [1.0]])
    c = np.array([[1.0, 0.0, 0.0]])
    return LinearDDE(A, [(tau, -k * b @ c)])


def two_delays(tau1, tau2):
    """x' = -x(t - tau1) - 0.6 x(t - tau2): crossing curves in the delay plane."""
    return LinearDDE([[0.0]], [(tau1, [[-1.0]]), (tau2, [[-0.6]])])


def exact_primary_count(kt):
    return 2 * np.sum(np.asarray(kt)[..., None] > PI / 2 + 2 * PI * np.arange(50), axis=-1)


def check_primary(ch, kname="k"):
    """Shared assertions of the primary-model charts."""
    assert ch.boundaries, "no boundary found"
    for c in ch.boundaries:
        P = np.asarray(c)
        assert P.shape[1] == 3
        kt = P[:, 0] * P[:, 1]
        m = np.round((kt - PI / 2) / (2 * PI))
        rel = np.abs(kt - (PI / 2 + 2 * PI * m)) / (PI / 2 + 2 * PI * m)
        assert rel.max() <= 1e-10, rel.max()
        assert np.allclose(P[:, 2], P[:, 0], rtol=1e-9)  # crossing frequency omega = k
        assert c.direction == 1  # roots enter the RHP with increasing k (and tau)
        assert np.all(c.residuals <= 1e-10)
    K, T = np.meshgrid(ch.x, ch.y)
    kt = K * T
    # region counts 0, 2, 4, ... exactly, from certified spectra
    counts = sorted(r.count for r in ch.regions)
    assert counts == list(range(0, 2 * len(counts), 2))
    assert all(r.certified for r in ch.regions)
    assert all(r.count_from_crossings == r.count for r in ch.regions)
    # every cell not within one cell of the boundary classified as k tau < pi/2 says
    dk, dt = ch.x[1] - ch.x[0], ch.y[1] - ch.y[0]
    near = np.abs(kt - PI / 2) <= (T * dk + K * dt) * 1.01
    stable_exact = kt < PI / 2
    assert np.all((ch.n_unstable == 0)[~near] == stable_exact[~near])
    # and the exact count everywhere away from any boundary
    far = np.ones_like(near)
    for m in range(10):
        far &= np.abs(kt - (PI / 2 + 2 * PI * m)) > (T * dk + K * dt) * 1.01
    assert np.array_equal(ch.n_unstable[far], exact_primary_count(kt)[far])
    assert np.array_equal(ch.region_count[far], exact_primary_count(kt)[far])


PRIMARY_AXES = dict(x=("k", 0.1, 10.0, 25), y=("tau", 0.05, 2.0, 21))
PRIMARY_SEEN = []


@pytest.fixture(scope="module")
def primary_chart():
    """One primary-model chart (continuation of the family itself), shared by several tests."""
    PRIMARY_SEEN.clear()
    return stability_chart(primary, progress=lambda d, t: PRIMARY_SEEN.append((d, t)), **PRIMARY_AXES)


def test_primary_own_family_continuation(primary_chart):
    ch = primary_chart
    assert {c.kind for c in ch.boundaries} == {"continuation"}
    check_primary(ch)
    assert ch.diagnostics["count_agreement"] == 1.0
    assert ch.diagnostics["region_crossing_inconsistencies"] == 0


@pytest.mark.parametrize("name", ["ehs-primary", "mhs-primary"])
def test_primary_models_closed_form(name):
    models = pytest.importorskip("delaystab.models")
    M = models.get(name)
    k0, t0 = M.parameters["k"], M.parameters["tau0"]
    ch = stability_chart(M, x=("k", 0.05 * k0, 4 * k0, 21), y=("tau0", 0.05 * t0, 30 * t0, 17),
                         progress=False)
    assert "closed form" in {c.kind for c in ch.boundaries}
    assert ch.diagnostics.get("boundary_closed_form_missed", 0) == 0
    check_primary(ch)
    assert ch.x_unit == "1/s" and ch.y_unit == "s"


def _cell_checks(ch, min_agree=0.999):
    d = ch.diagnostics
    for c in ch.boundaries:
        assert np.all(c.residuals <= 1e-10)
        assert np.all(np.asarray(c)[:, 2] >= 0)
    assert d["boundary_max_residual"] <= 1e-10
    assert d["count_agreement"] >= min_agree
    assert d["max_disagreement_distance"] <= 1.0  # every disagreement next to a boundary
    assert all(r.certified for r in ch.regions)
    assert d["region_crossing_inconsistencies"] == 0


def test_nonaffine_family_uses_matrix_path():
    """x' = -k^2 x(t - tau): not affine in k, so no quasi-polynomial rows; still exact."""
    ch = stability_chart(lambda k, tau: primary(k * k, tau), x=("k", 0.3, 3.0, 16), y=("tau", 0.05, 2.0, 14),
                         progress=False)
    assert not ch.settings["quasipolynomial"] and ch.diagnostics["qp_rows"] == 0
    K, T = np.meshgrid(ch.x, ch.y)
    kt = K * K * T
    dk, dt = ch.x[1] - ch.x[0], ch.y[1] - ch.y[0]
    far = np.ones(kt.shape, bool)
    for m in range(10):
        far &= np.abs(kt - (PI / 2 + 2 * PI * m)) > (2 * K * T * dk + K * K * dt) * 1.01
    assert np.array_equal(ch.n_unstable[far], exact_primary_count(kt)[far])
    assert np.array_equal(ch.region_count[far], exact_primary_count(kt)[far])


def test_three_state_loop_and_certified_cells():
    ch = stability_chart(loop3, x=("k", 0.05, 12.0, 22), y=("tau", 0.02, 1.5, 18), progress=False)
    _cell_checks(ch)
    assert len(ch.regions) >= 2 and min(r.count for r in ch.regions) == 0
    # per-cell certified counts (argument principle) on a sample agree with the region counts
    certify = pytest.importorskip("delaystab.certify")
    rng = np.random.default_rng(0)
    far = np.argwhere(ch.boundary_distance > 1)
    for j, i in far[rng.choice(len(far), 12, replace=False)]:
        cnt = certify.count_roots(loop3(ch.x[i], ch.y[j]), 0.0)
        assert int(cnt) == ch.region_count[j, i] == ch.n_unstable[j, i]


def test_two_delay_plane():
    ch = stability_chart(two_delays, x=("tau1", 0.05, 4.0, 20), y=("tau2", 0.05, 6.0, 20), progress=False)
    _cell_checks(ch)
    assert len(ch.boundaries) >= 2
    # an independent check of the points: |det Delta(i w)| against the exact characteristic function
    for c in ch.boundaries:
        for t1, t2, w in np.asarray(c)[::7]:
            f = 1j * w + np.exp(-1j * w * t1) + 0.6 * np.exp(-1j * w * t2)
            assert abs(f) <= 1e-10 * (abs(w) + 1.6)


def test_bad_input_before_work():
    calls = []

    def fam(k, tau):
        calls.append(1)
        return primary(k, tau)

    with pytest.raises(ValueError, match="lo must be < hi"):
        stability_chart(fam, x=("k", 2.0, 1.0, 10), y=("tau", 0.1, 1, 10))
    with pytest.raises(ValueError, match="number of points must be an integer >= 2"):
        stability_chart(fam, x=("k", 0.0, 1.0, 1), y=("tau", 0.1, 1, 10))
    with pytest.raises(ValueError, match="not a parameter"):
        stability_chart(fam, x=("gain", 0.0, 1.0, 10), y=("tau", 0.1, 1, 10))
    with pytest.raises(TypeError):
        stability_chart(fam, x=("k", 0.0, 1.0, 2.5), y=("tau", 0.1, 1, 10))
    with pytest.raises(ValueError, match="different"):
        stability_chart(fam, x=("k", 0.0, 1.0, 10), y=("k", 0.1, 1, 10))
    assert not calls

    def raises(k, tau):
        raise RuntimeError("boom")

    with pytest.raises(ValueError, match="probe point"):
        stability_chart(raises, x=("k", 0.1, 1.0, 10), y=("tau", 0.1, 1, 10))
    with pytest.raises(TypeError, match="LinearDDE"):
        stability_chart(lambda k, tau: 3.0, x=("k", 0.1, 1.0, 10), y=("tau", 0.1, 1, 10))


def test_model_bad_name():
    models = pytest.importorskip("delaystab.models")
    with pytest.raises(ValueError, match="not a parameter"):
        stability_chart(models.get("ehs"), x=("gain", 1, 2, 5), y=("tau0", 0.01, 0.02, 5))


@pytest.mark.parametrize("affine", [False, "auto"])
def test_failing_cells_do_not_abort(affine):
    """A family that raises in a band of cells: those cells are failed (NaN, -1), every other cell
    is right (k tau = pi/2 + 2 pi m), the boundaries and regions are still computed."""
    def fam(k, tau):
        if tau > 0.7 and 2.5 < k < 3.5:
            raise RuntimeError("model breaks here")
        return primary(k, tau)

    ch = stability_chart(fam, x=("k", 0.1, 4.0, 12), y=("tau", 0.1, 1.0, 10), progress=False,
                         affine=affine, N=16)
    K, T = np.meshgrid(ch.x, ch.y)
    assert np.array_equal(ch.failed, (T > 0.7) & (K > 2.5) & (K < 3.5))
    assert np.all(np.isnan(ch.abscissa[ch.failed])) and np.all(ch.n_unstable[ch.failed] == -1)
    ok = ~ch.failed
    assert np.all(np.isfinite(ch.abscissa[ok]))
    assert np.array_equal(ch.n_unstable[ok], exact_primary_count(K * T)[ok])
    assert len(ch.errors) == 1 and "model breaks here" in ch.errors[0]["message"]
    i, j = ch.errors[0]["cell"]
    assert ch.failed[j, i] and ch.errors[0]["params"] == {"k": ch.x[i], "tau": ch.y[j]}
    assert ch.boundaries and sorted(r.count for r in ch.regions) == [0, 2]
    assert all(r.certified for r in ch.regions)
    d = ch.to_dict()
    assert np.array(d["failed"]).sum() == ch.failed.sum() and d["errors"][0]["message"]


def test_family_failing_everywhere_but_the_probes():
    calls = []

    def fam(k, tau):  # answers the five probe calls, then fails everywhere
        calls.append(1)
        if len(calls) > 5:
            raise RuntimeError("only the probes work")
        return primary(k, tau)

    with pytest.raises(ChartError, match="only the probes work"):
        stability_chart(fam, x=("k", 0.1, 4.0, 5), y=("tau", 0.1, 1.0, 5), progress=False, affine=False)


def test_grid_size_refused_before_any_work():
    calls = []

    def fam(k, tau):
        calls.append(1)
        return primary(k, tau)

    with pytest.raises(ValueError, match=r"x: 20000000 points.*4000000 cells"):
        stability_chart(fam, x=("k", 1, 2, 20000000), y=("tau", 0.1, 1.0, 2))
    with pytest.raises(ValueError, match=r"x, y: a 3000 x 3000 grid has 9000000 cells"):
        stability_chart(fam, x=("k", 1, 2, 3000), y=("tau", 0.1, 1.0, 3000))
    for bad, exc, what in ((("k", "1", 2, 5), TypeError, "x lo"), (("k", 1, float("nan"), 5), ValueError, "x hi"),
                           (("k", 1, 2, True), TypeError, "number of points"),
                           (("k", 1, 2, 1), ValueError, "number of points")):
        with pytest.raises(exc, match=what):
            stability_chart(fam, x=bad, y=("tau", 0.1, 1.0, 5))
    assert not calls


def test_jobs_progress_and_outputs(primary_chart, tmp_path):
    a = primary_chart  # computed serially with a progress callback
    seen = PRIMARY_SEEN
    # the grid fill with two processes (boundaries are computed in the calling process either way)
    b = stability_chart(primary, jobs=2, progress=False, chunk_rows=4, boundaries=False, **PRIMARY_AXES)
    assert seen and seen[-1][0] == seen[-1][1]
    assert b.settings["jobs"] == 2 and b.settings["chunk_rows"] == 4
    assert np.array_equal(a.n_unstable, b.n_unstable)
    fin = np.isfinite(a.abscissa)
    assert np.allclose(a.abscissa[fin], b.abscissa[fin], rtol=1e-9, atol=1e-12)
    ny, nx = a.abscissa.shape
    d = a.to_dict()
    json.dumps(d)  # JSON-able
    assert np.array(d["abscissa"], dtype=float).shape == (ny, nx)
    a.save_json(tmp_path / "c.json")
    a.save_npz(tmp_path / "c.npz")
    c = Chart.load_npz(tmp_path / "c.npz")
    assert np.array_equal(c.n_unstable, a.n_unstable) and len(c.boundaries) == len(a.boundaries)
    assert [r.count for r in c.regions] == [r.count for r in a.regions]


def test_plot_agg(primary_chart, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    ch = primary_chart
    pr = ch.plot(analytic=True)
    assert pr.ax.get_xlabel().startswith("$k$")
    assert len(pr.lines["boundaries"]) == len(ch.boundaries) and pr.lines["primary"]
    pr.savefig(tmp_path / "c.png")


def test_dask_executor(primary_chart):
    distributed = pytest.importorskip("distributed")
    with distributed.Client(n_workers=2, threads_per_worker=1, processes=True,
                            dashboard_address=None) as client:
        a = stability_chart(primary, executor=client.get_executor(), chunk_rows=5, progress=False,
                            boundaries=False, **PRIMARY_AXES)
    b = primary_chart
    assert np.array_equal(a.n_unstable, b.n_unstable)
    fin = np.isfinite(b.abscissa)
    assert np.allclose(a.abscissa[fin], b.abscissa[fin], rtol=1e-9, atol=1e-12)
    assert a.settings["executor"] is not None


@pytest.mark.parametrize("kw, exc, name", [
    (dict(jobs=0), ValueError, "jobs"), (dict(jobs=1.5), TypeError, "jobs"), (dict(n_track="6"), TypeError, "n_track"),
    (dict(N=1), ValueError, "N"), (dict(check_every=0), ValueError, "check_every"),
    (dict(affine="yes"), TypeError, "affine"), (dict(quasipolynomial=None), TypeError, "quasipolynomial"),
    (dict(boundaries="no"), TypeError, "boundaries"), (dict(units=["s"]), TypeError, "units"),
    (dict(chunk_rows=0), ValueError, "chunk_rows"), (dict(max_curve_steps=-1), ValueError, "max_curve_steps"),
    (dict(progress="bar"), TypeError, "progress"), (dict(fixed=[1]), TypeError, "fixed"),
    (dict(executor=object()), TypeError, "executor")])
def test_options_checked_by_name(kw, exc, name):
    with pytest.raises(exc, match=name):
        stability_chart(primary, x=("k", 0.1, 1.0, 4), y=("tau", 0.1, 1.0, 4), **kw)
