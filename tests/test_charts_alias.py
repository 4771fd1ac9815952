"""Alias axes (a model's alternative parameters, e.g. the controller gain kA for the loop gain k
of eq. (10)) and non-numeric fixed values passed through to the family, in stability_chart and
critical_delay.  Truths: Proposition 2 (k tau0 = pi/2 for the primary model), the alias's own
conversion (k linear in kA; tau0 = tau + alpha tauSV of (8)) and per-cell certified counts."""
import math

import numpy as np
import pytest

import delaystab as ds
from delaystab.certify import count_roots
from delaystab.charts import critical_delay, stability_chart

models = pytest.importorskip("delaystab.models")


def test_chart_on_the_controller_gain_alias(blas_single):
    m = models.get("ehs", preset="bare")
    kA0, k0 = m.derived()["kA"], m.parameters["k"]
    c = k0 / kA0  # k = kT kA kSV kV sqrt(1 - |F|/(pa S)) of (10): linear in kA
    ch = stability_chart(m, x=("kA", 0.2 * kA0, 3 * kA0, 10), y=("tau0", 0.01, 0.15, 8),
                         fixed={"form": "reduced"}, progress=False)
    assert ch.x_name == "kA" and ch.x_unit == "A/V" and ch.y_unit == "s"
    assert ch.operating_point == pytest.approx((kA0, m.parameters["tau0"]), rel=1e-12)
    assert ch.fixed == {"form": "reduced"}
    region = np.array([r.count for r in ch.regions])[ch.region_labels]
    for j, yv in enumerate(ch.y):
        for i, xv in enumerate(ch.x):
            rc = count_roots(m.linear_dde(k=c * xv, tau0=yv, form="reduced"), 0.0)
            assert rc.certified
            assert int(rc) == ch.n_unstable[j, i] == region[j, i]
    assert ch.diagnostics["count_agreement"] == 1.0
    # the first curve at the nominal gain is the loop's critical delay 83.4595 ms (closed form)
    cd = critical_delay(m, "tau0", hi=0.5, fixed={"kA": kA0, "form": "reduced"}, certify=True)
    ref = critical_delay(m, "tau0", hi=0.5, fixed={"k": k0})
    assert cd.certified and cd.method == "closed form"
    assert cd.value == pytest.approx(ref.value, rel=1e-12)
    assert cd.value == pytest.approx(0.0834595, abs=1e-7)


def test_critical_delay_on_the_delay_alias():
    m = models.get("ehs-primary")
    k = m.parameters["k"]
    offset = m.parameters["tau0"] - m.derived()["tau"]  # alpha tauSV of (8)
    cd = critical_delay(m, "tau", hi=0.2)
    assert cd.name == "tau" and cd.value is not None
    # Proposition 2: k tau0 = pi/2, tau0 = tau + alpha tauSV
    assert cd.value == pytest.approx(math.pi / (2 * k) - offset, rel=1e-9)
    assert cd.omega == pytest.approx(k, rel=1e-9)


def test_alias_and_its_target_together_refused():
    m = models.get("ehs", preset="bare")
    with pytest.raises(ValueError, match="'kA' determines 'k'"):
        stability_chart(m, x=("kA", 1e-3, 1e-2, 3), y=("tau0", 0.01, 0.1, 3), fixed={"k": 3.0})
    with pytest.raises(ValueError, match="'kA' determines 'k'"):
        stability_chart(m, x=("kA", 1e-3, 1e-2, 3), y=("k", 1.0, 10.0, 3))
    with pytest.raises(ValueError, match="'kA' determines 'k'"):
        critical_delay(m, "tau0", hi=0.5, fixed={"kA": 1e-3, "k": 2.0})


def test_non_numeric_fixed_values_reach_a_plain_family():
    """x' = -g k x(t - tau) with g = 2 for mode="double": stable iff 2 k tau < pi/2."""
    seen = set()

    def fam(k, tau, mode="single"):
        seen.add(mode)
        g = {"single": 1.0, "double": 2.0}[mode]
        return ds.LinearDDE([[0.0]], [(tau, [[-g * k]])])

    ch = stability_chart(fam, x=("k", 0.2, 3.0, 9), y=("tau", 0.1, 1.5, 8), fixed={"mode": "double"},
                         progress=False)
    assert seen == {"double"}
    stable = np.outer(ch.y, ch.x) * 2 < np.pi / 2
    assert np.array_equal(ch.n_unstable == 0, stable)
    P = np.asarray(ch.boundaries[0])
    assert np.allclose(2 * P[:, 0] * P[:, 1], np.pi / 2, rtol=1e-9)
    cd = critical_delay(fam, "tau", hi=3.0, fixed={"k": 1.0, "mode": "double"})
    assert cd.value == pytest.approx(np.pi / 4, rel=1e-12)
