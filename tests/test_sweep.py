"""ds.sweep: exact probabilities, per-sample agreement with spectrum, argument checks, hard cases.

Truth: Prop. 2 (stable iff k tau0 < pi/2) and Lambert W for the primary model, ``ds.spectrum`` at
the sampled EHS parameters, binomial quantiles for the intervals.
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
import scipy.stats as st
from scipy.special import lambertw

import delaystab as ds
from delaystab.plotting._result import PlotResult
from delaystab.sweep import SweepResult, binomial_interval, sweep

PRIMARY = ds.models.get("ehs-primary")
K = PRIMARY.parameters["k"]


@pytest.fixture(scope="module")
def primary_sweep():
    return sweep(PRIMARY, {"tau0": st.uniform(0.05, 0.07)}, 6000, seed=7, progress=False)


def test_primary_probability_is_exact(primary_sweep):
    r = primary_sweep
    p = (0.12 - math.pi / (2 * K)) / 0.07
    assert abs(p - 0.4541) < 1e-4      # 0.45415 at the model's k = 17.8076
    sigma = math.sqrt(p * (1 - p) / r.n_valid)
    assert abs(r.probability_unstable - p) <= 4 * sigma
    lo, hi = r.confidence_interval
    assert lo <= p <= hi
    # every sample's verdict is Prop. 2's
    tau = r.parameters["tau0"]
    assert np.array_equal(r.unstable, K * tau > math.pi / 2)
    assert np.array_equal(r.n_unstable, 2 * (K * tau > math.pi / 2))
    assert r.certified.all() and r.n_valid == r.n == 6000


def test_primary_abscissa_is_lambert_w(primary_sweep):
    r = primary_sweep
    idx = np.arange(0, r.n, 97)
    tau = r.parameters["tau0"][idx]
    # roots of s + k e^{-s tau}: W_j(-k tau) / tau; the rightmost comes from the principal branch
    exact = np.max([np.real(lambertw(-K * tau, j)) / tau for j in range(-3, 4)], axis=0)
    assert np.max(np.abs(r.abscissa[idx] - exact)) < 1e-10
    w = r.worst
    assert w["abscissa"] == pytest.approx(np.real(lambertw(-K * w["parameters"]["tau0"])) /
                                          w["parameters"]["tau0"], abs=1e-10)
    assert w["parameters"]["tau0"] == pytest.approx(r.parameters["tau0"].max())


EHS = ds.models.get("ehs", preset="bare")
EHS_DISTS = {"B": st.uniform(0.9 * EHS.parameters["B"], 0.2 * EHS.parameters["B"]),
             "tau0": st.uniform(0.06, 0.04), "tauSV": st.uniform(0.003, 0.004)}


@pytest.fixture(scope="module")
def ehs_sweep():
    return sweep(EHS, EHS_DISTS, 400, seed=3, chunk_size=200)


def _tau_c(B, tauSV):
    # the critical loop delay from the exact crossing structure (charts.critical_delay)
    return ds.critical_delay(EHS, "tau0", lo=0.0, hi=0.2, fixed={"B": B, "tauSV": tauSV}).value


def test_ehs_probability_is_the_critical_delay_integral(ehs_sweep):
    # P(unstable) = E[(0.1 - tau_c(B, tauSV)) / 0.04] over B, tauSV uniform (tau0 independent),
    # by 4 x 4 Gauss-Legendre (tau_c is smooth: 4 and 6 points agree to 1e-12); per sample the
    # verdict is tau0 > tau_c(B, tauSV)
    x, w = np.polynomial.legendre.leggauss(4)
    B0 = EHS.parameters["B"]
    p = sum(wb * wt / 4 * (0.1 - min(max(_tau_c(B0 * (1 + 0.1 * xb), 0.005 + 0.002 * xt),
                                         0.06), 0.1)) / 0.04
            for xb, wb in zip(x, w) for xt, wt in zip(x, w))
    assert abs(p - 0.41304) < 1e-5
    r = ehs_sweep
    assert abs(r.probability_unstable - p) <= 4 * math.sqrt(p * (1 - p) / r.n)
    lo, hi = r.confidence_interval
    assert lo <= p <= hi
    for i in range(0, 400, 23):
        tc = _tau_c(float(r.parameters["B"][i]), float(r.parameters["tauSV"][i]))
        assert r.unstable[i] == (r.parameters["tau0"][i] > tc)


def test_ehs_abscissas_equal_spectrum(ehs_sweep):
    m, dists, r = EHS, EHS_DISTS, ehs_sweep
    assert r.certified.all()
    for i in range(0, 400, 37):
        sp = ds.spectrum(m.linear_dde(**{k: float(r.parameters[k][i]) for k in dists}))
        assert abs(sp.abscissa - r.abscissa[i]) <= 1e-8
        assert sp.n_unstable == r.n_unstable[i]
        assert sp.certified


def test_lhs_and_sobol(primary_sweep):
    p = (0.12 - math.pi / (2 * K)) / 0.07
    r = sweep(PRIMARY, {"tau0": st.uniform(0.05, 0.07)}, 1000, sampling="lhs", seed=2)
    # one sample in each of the n strata of the marginal
    u = st.uniform(0.05, 0.07).cdf(r.parameters["tau0"])
    assert np.array_equal(np.sort(np.floor(u * 1000).astype(int)), np.arange(1000))
    assert abs(r.probability_unstable - p) <= 2e-3      # stratified: error <= 1/n-ish
    r2 = sweep(PRIMARY, {"tau0": st.uniform(0.05, 0.07)}, 1024, sampling="sobol", seed=2)
    assert abs(r2.probability_unstable - p) <= 3e-3


def test_reproducible_and_chunk_independent_of_order():
    d = {"tau0": st.uniform(0.05, 0.07), "k": st.norm(17.8, 1.0)}
    a = sweep(PRIMARY, d, 300, seed=11, chunk_size=64)
    b = sweep(PRIMARY, d, 300, seed=11, chunk_size=64)
    c = sweep(PRIMARY, d, 300, seed=12, chunk_size=64)
    assert np.array_equal(a.abscissa, b.abscissa) and np.array_equal(a.parameters["k"],
                                                                      b.parameters["k"])
    assert not np.array_equal(a.parameters["k"], c.parameters["k"])
    exact = a.parameters["k"] * a.parameters["tau0"] > math.pi / 2
    assert np.array_equal(a.unstable, exact)
    assert list(a.influence) == ["tau0", "k"] or list(a.influence) == ["k", "tau0"]


def test_refused_samples_are_failed_not_dropped():
    m = ds.models.get("ehs", preset="bare")
    # a bulk modulus N(7e8, 4e8) is negative in ~4 % of the samples: the model refuses them
    r = sweep(m, {"B": st.norm(7e8, 4e8)}, 300, seed=1)
    neg = r.parameters["B"] <= 0
    assert neg.sum() > 0
    assert np.array_equal(r.failed, neg)
    assert r.n_valid == 300 - neg.sum()
    assert np.all(np.isnan(r.abscissa[neg])) and r.errors and "B" in r.errors[0][1]
    assert r.probability_unstable == r.count_unstable / r.n_valid


def test_root_on_the_axis_is_not_stable():
    tc = math.pi / (2 * K)
    fam = lambda tau0: ds.LinearDDE([[0.0]], [(tau0, [[-K]])])  # noqa: E731
    r = sweep(fam, {"tau0": st.uniform(tc, 1e-300)}, 8)
    assert np.all(r.parameters["tau0"] == tc)
    assert r.on_axis.all() and r.unstable.all() and r.probability_unstable == 1.0
    assert np.all(np.abs(r.abscissa) < 1e-12)
    assert set(r.method_counts) >= {"count_roots"} and r.method_counts["count_roots"] == 8


def test_double_root():
    # s + k e^{-s tau} with k tau = 1/e: a double real root at -1/tau (Lambert W branch point);
    # in floating point it is a pair split by ~sqrt(eps): the count (2) proves both are there
    tau = 0.05
    fam = lambda k: ds.LinearDDE([[0.0]], [(tau, [[-k]])])  # noqa: E731
    r = sweep(fam, {"k": st.uniform(1 / (math.e * tau), 1e-300)}, 4)
    assert np.allclose(r.abscissa, -1 / tau, atol=1e-6)
    assert (~r.unstable).all() and r.certified.all()
    sp = ds.spectrum(fam(float(r.parameters["k"][0])))
    assert r.abscissa[0] == pytest.approx(sp.abscissa, abs=1e-6)


def test_tiny_delays():
    r = sweep(PRIMARY, {"tau0": st.loguniform(1e-9, 1e-6)}, 200, seed=4)
    assert r.certified.all() and not r.unstable.any()
    tau = r.parameters["tau0"]
    exact = np.real(lambertw(-K * tau, 0)) / tau
    assert np.max(np.abs(r.abscissa - exact) / K) < 1e-9


def test_systems_beyond_the_expansion_go_to_spectrum(monkeypatch):
    # systems beyond the expansion's limits (_checks.MAX_EXPANSION_STATES) are not expanded: each
    # sample is a spectrum() call (at spectrum's cost, which for tens of states is its certified
    # count's); the routing is tested here on 3 states with the limit lowered to 2
    from delaystab.sweep import _evaluate as ev   # ds.sweep is the function
    monkeypatch.setattr(ev, "batchable", lambda n, m: n <= 2)
    rng = np.random.default_rng(5)
    A = -3 * np.eye(3) + 0.5 * rng.normal(size=(3, 3))
    E = 0.8 * rng.normal(size=(3, 3))
    fam = lambda g: ds.LinearDDE(A, [(0.5, g * E)])  # noqa: E731
    r = sweep(fam, {"g": st.uniform(0.5, 1.0)}, 3, seed=1)
    assert r.method_counts["spectrum"] == 3
    for i in range(3):
        sp = ds.spectrum(fam(float(r.parameters["g"][i])))
        assert r.abscissa[i] == sp.abscissa and r.n_unstable[i] == sp.n_unstable
        assert r.certified[i] == sp.certified


def test_quasipolynomial_family_and_fixed():
    fam = lambda k, tau0, shift=0.0: ds.QuasiPolynomial(  # noqa: E731
        [(0.0, [1.0, shift]), (tau0, [k])])
    r = sweep(fam, {"tau0": st.uniform(0.05, 0.07)}, 100, fixed={"k": K})
    assert np.array_equal(r.unstable, K * r.parameters["tau0"] > math.pi / 2)
    assert r.fixed == {"k": K}


@pytest.mark.parametrize("kw, exc, match", [
    ({"distributions": {"tau0": 0.08}}, TypeError, r"distributions\['tau0'\]"),
    ({"distributions": {}}, ValueError, "at least one"),
    ({"distributions": {"tauX": st.uniform(0, 1)}}, ValueError, "unknown parameter 'tauX'.*tau0"),
    ({"distributions": {"x": st.multivariate_normal([0, 0])}}, TypeError, "univariate"),
    ({"n": 0}, ValueError, "n must be"),
    ({"n": 2.5}, TypeError, "n must be an integer"),
    ({"seed": -1}, ValueError, "seed"),
    ({"sampling": "halton"}, ValueError, "sampling must be one of"),
    ({"chunk_size": 0}, ValueError, "chunk_size"),
    ({"fixed": {"tau0": 0.1}}, ValueError, "both give 'tau0'"),
    ({"fixed": {"colour": 1}}, ValueError, "fixed: unknown argument 'colour'"),
    ({"fixed": [1]}, TypeError, "fixed must be a dict"),
    ({"executor": object()}, TypeError, "executor must be"),
    ({"progress": "yes"}, TypeError, "progress must be"),
])
def test_bad_arguments(kw, exc, match):
    args = {"model_or_family": PRIMARY, "distributions": {"tau0": st.uniform(0.05, 0.07)}, "n": 10}
    args.update(kw)
    with pytest.raises(exc, match=match):
        sweep(**args)


def test_bad_family():
    with pytest.raises(TypeError, match="model_or_family"):
        sweep(3.0, {"tau0": st.uniform(0.05, 0.07)}, 10)
    with pytest.raises(TypeError, match="must return a LinearDDE"):
        sweep(lambda tau0: 1.0, {"tau0": st.uniform(0.05, 0.07)}, 10)
    with pytest.raises(ValueError, match="unknown model"):
        sweep("no-such-model", {"tau0": st.uniform(0.05, 0.07)}, 10)


def test_binomial_interval_against_binomial_tails():
    for k, n in [(0, 50), (3, 50), (25, 50), (50, 50), (4541, 10000)]:
        lo, hi = binomial_interval(k, n)
        # Clopper-Pearson: each tail has probability alpha/2 at the interval ends
        if k > 0:
            assert st.binom.sf(k - 1, n, lo) == pytest.approx(0.025, rel=1e-6)
        else:
            assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-9)
        if k < n:
            assert st.binom.cdf(k, n, hi) == pytest.approx(0.025, rel=1e-6)
        wl, wh = binomial_interval(k, n, method="wilson")
        z, p = 1.959963984540054, k / n
        # Wilson: the ends solve |p - q| = z sqrt(q (1 - q) / n)
        for q in (wl, wh):
            if 0 < k < n:
                assert abs(p - q) == pytest.approx(z * math.sqrt(q * (1 - q) / n), rel=1e-9)
    with pytest.raises(ValueError, match="level"):
        binomial_interval(1, 2, level=1.5)
    with pytest.raises(ValueError, match="method"):
        binomial_interval(1, 2, method="exact")


def test_outputs(primary_sweep, close_figures, tmp_path, monkeypatch):
    r = primary_sweep
    d = r.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["probability_unstable"] == r.probability_unstable
    assert back["interval_method"] == "clopper-pearson"
    assert len(back["samples"]["abscissa"]) == r.n
    assert "samples" not in r.to_dict(samples=False)
    assert "P(unstable)" in repr(r)
    pr = r.plot()
    assert isinstance(pr, PlotResult) and pr.axes.shape == (1, 2)
    assert {"histogram", "axis", "scatter", "worst"} <= set(pr.lines)
    pr.savefig(tmp_path / "sweep.png")
    # pandas missing: a clear ImportError naming it
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pandas"):
        r.to_dataframe()


def test_to_dataframe(primary_sweep):
    pd = pytest.importorskip("pandas")
    df = primary_sweep.to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == primary_sweep.n
    assert df["unstable"].sum() == primary_sweep.count_unstable
    assert set(df["method"].cat.categories) == set(primary_sweep.methods)


def test_two_parameter_plot(close_figures):
    d = {"tau0": st.uniform(0.05, 0.07), "k": st.uniform(15, 5)}
    r = sweep(PRIMARY, d, 200, seed=1)
    pr = r.plot()
    ax = pr.axes[0, 1]
    assert {ax.get_xlabel(), ax.get_ylabel()} == {"tau0 [s]", "k [1/s]"}
    assert r.units == {"tau0": "s", "k": "1/s"}
    assert isinstance(r, SweepResult)


def test_uncertified_samples_never_narrow_the_interval():
    # k tau0 >= 5e298 >> pi/2: every sample is unstable (Prop. 2); e^{-s tau0} k overflows, so
    # no method proves a verdict: the interval must still contain the truth P = 1, and no
    # sample may be certified stable
    r = sweep(PRIMARY, {"k": st.uniform(1e300, 1e300)}, 4, seed=1, fixed={"tau0": 0.05})
    lo, hi = r.confidence_interval
    assert hi == 1.0 and lo <= r.probability_unstable
    assert (r.unstable | r.uncertified).all()
    pl, ph = r.probability_bounds       # over every verdict of the unproven samples
    assert pl <= r.probability_unstable <= ph == 1.0
    d = r.to_dict(samples=False)
    assert d["n_uncertified"] == r.n_uncertified and d["confidence_interval"][1] == 1.0


def test_result_memory_is_bounded():
    # 8 d + 35 bytes per sample, at most 2 GB: refused before any work
    d3 = {"tau0": st.uniform(0.05, 0.07), "k": st.uniform(15, 5), "tauSV": st.uniform(0.01, 0.01)}
    with pytest.raises(ValueError, match=r"n must be <= 33898305 for 3 parameter"):
        sweep(PRIMARY, d3, 40_000_000)
    r = sweep(PRIMARY, {"tau0": st.uniform(0.05, 0.07)}, 50, seed=1)
    assert r.parameters["tau0"].flags.c_contiguous      # a column of the (n, d) F-order block
