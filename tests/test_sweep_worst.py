"""Worst case over the box and critical-delay sensitivities.

Truth: Prop. 2 (tau_c = pi / (2 k), d tau_c / dk = -pi / (2 k^2), nothing else matters), Lambert W
at the box corner, finite differences of the critical delay itself (recomputed at p +- h), the
physics audit's EHS crossing (83.4595 ms at 17.7239 rad/s, an mpmath findroot).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as st
from scipy.special import lambertw

import delaystab as ds
from delaystab.plotting._result import PlotResult
from delaystab.sweep import critical_delay_sensitivity, sweep, worst_case

PRIMARY = ds.models.get("ehs-primary")
K = PRIMARY.parameters["k"]
EHS = ds.models.get("ehs", preset="bare")


def test_worst_case_primary_is_the_box_corner(close_figures):
    d = {"tau0": st.uniform(0.05, 0.07), "k": st.uniform(16.0, 4.0)}
    r = sweep(PRIMARY, d, 300, seed=2)
    w = worst_case(PRIMARY, r, n_starts=2)
    # the abscissa of s + k e^{-s tau} grows with k and tau: the worst point is (0.12, 20)
    assert w.parameters["tau0"] == pytest.approx(0.12, abs=1e-9)
    assert w.parameters["k"] == pytest.approx(20.0, abs=1e-9)
    exact = np.real(lambertw(-20.0 * 0.12)) / 0.12
    assert w.abscissa == pytest.approx(exact, abs=1e-9)
    assert w.certified and not w.stable and w.abscissa >= r.worst["abscissa"]
    assert w.sample_abscissa == r.worst["abscissa"]
    assert w.to_dict()["spectrum"]["certified"] is True
    assert isinstance(w.plot(), PlotResult)
    with pytest.raises(ValueError, match="bounds"):
        worst_case(PRIMARY, r, bounds={"B": (0, 1)})


def test_sensitivity_primary_closed_form(close_figures):
    r = critical_delay_sensitivity(PRIMARY)
    assert r.value == pytest.approx(math.pi / (2 * K), rel=1e-11)
    assert r.omega == pytest.approx(K, rel=1e-9)          # the crossing is at i k
    assert r.certified and r.direction == 1 and r.method == "closed form"
    assert r.derivatives["k"] == pytest.approx(-math.pi / (2 * K ** 2), rel=1e-7)
    assert r.elasticities["k"] == pytest.approx(-1.0, rel=1e-7)
    # the other parameters enter only through kA (not given): they do not move tau_c
    assert all(abs(v) < 1e-9 for n, v in r.elasticities.items() if n != "k")
    assert isinstance(r.plot(), PlotResult)
    assert r.to_dict()["value"] == r.value


def test_sensitivity_ehs_against_finite_differences():
    r = critical_delay_sensitivity(EHS, names=["tauSV", "k", "B"])
    # the physics audit: crossing at 17.7239 rad/s, tau_c = 83.4595 ms (bare EHS, leakage)
    assert r.value == pytest.approx(0.0834595, abs=1e-7)
    assert r.omega == pytest.approx(17.7239, abs=1e-4)
    p = EHS.parameters
    for name, rel, tol in [("tauSV", 1e-3, 1e-5), ("k", 1e-3, 1e-5), ("B", 3e-3, 1e-4)]:
        h = rel * p[name]
        up = critical_delay_sensitivity(EHS, at={**p, name: p[name] + h}, names=[]).value
        dn = critical_delay_sensitivity(EHS, at={**p, name: p[name] - h}, names=[]).value
        assert r.derivatives[name] == pytest.approx((up - dn) / (2 * h), rel=tol), name


def test_sensitivity_stable_range_and_bad_arguments():
    r = critical_delay_sensitivity(PRIMARY, hi=0.05)
    assert r.value is None and "stable on" in r.message and r.derivatives == {}
    with pytest.raises(ValueError, match="names: 'zz'"):
        critical_delay_sensitivity(PRIMARY, names=["zz"])
    with pytest.raises(ValueError, match="at: give"):
        critical_delay_sensitivity(lambda tau0: ds.LinearDDE([[0.0]], [(tau0, [[-1.0]])]))
    with pytest.raises(ValueError, match="hi"):
        critical_delay_sensitivity(PRIMARY, lo=0.1, hi=0.05)


def _lower_end(model, **at):
    # the lower end of the stable window around the nominal delay, from the closed-form
    # crossing list of charts.critical_delay: the last crossing back into the left half-plane
    cd = ds.critical_delay(model, "tau0", lo=0.0, hi=0.1, fixed={"form": "reduced", **at})
    assert cd.method == "closed form"
    return [c for c in cd.crossings if c["direction"] == -1 and c["tau"] < 0.01][-1]


def test_sensitivity_of_the_lower_window_end_aileron():
    # the loaded aileron is unstable at tau0 = 0 and stable for tau0 in [8.641, 42.55] ms: the
    # walk from 0 finds no critical delay; the lower end is differentiated as a given crossing
    m = ds.models.get("ehs", preset="aileron")
    assert critical_delay_sensitivity(m, names=[], fixed={"form": "reduced"}).value is None
    c = _lower_end(m)
    assert c["tau"] == pytest.approx(8.641e-3, abs=1e-6)
    names = ["k", "tauSV", "m"]
    r = critical_delay_sensitivity(m, names=names, fixed={"form": "reduced"},
                                   crossing=(c["tau"] * (1 + 1e-4), c["omega"] * (1 - 1e-4)))
    assert r.value == pytest.approx(c["tau"], rel=1e-12) and r.omega == pytest.approx(c["omega"])
    assert r.direction == -1 and not r.certified and r.method == "given crossing"
    p = m.parameters
    for name in names:
        h = 1e-3 * p[name]
        fd = (_lower_end(m, **{name: p[name] + h})["tau"]
              - _lower_end(m, **{name: p[name] - h})["tau"]) / (2 * h)
        assert r.derivatives[name] == pytest.approx(fd, rel=1e-5), name
    # the upper end from a walk started at the nominal delay: direction +1, certified
    up = critical_delay_sensitivity(m, names=[], lo=p["tau0"], fixed={"form": "reduced"})
    assert up.value == pytest.approx(42.55e-3, abs=1e-5) and up.direction == 1 and up.certified
    with pytest.raises(ValueError, match="crossing: no crossing"):
        critical_delay_sensitivity(m, names=[], fixed={"form": "reduced"}, crossing=(0.02, 50.0))
