"""validate: fitted growth rates vs the spectrum, small-signal nonlinear vs linear, large signal."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import lambertw

import delaystab as ds
from delaystab.simulate import simulate
from delaystab.validate import (characterize_response, compare_small_signal, compare_with_spectrum,
                                fit_growth_rate)

models = pytest.importorskip("delaystab.models")  # skip only while the models package is absent


def _lambert_abscissa(k, tau):
    """Rightmost root of s + k e^{-s tau} = 0: W_0 or W_{-1} (the pair with the larger real part)."""
    r = [lambertw(-k * tau, b) / tau for b in (0, -1)]
    return max(r, key=lambda z: z.real)


# ---------------------------------------------------------------------------------------------
def test_fit_recovers_known_exponentials():
    # a sum of a slow oscillation and a faster decaying one, through a fake result's dense output
    lam1, lam2 = -0.7 + 3.0j, -2.5 + 11.0j
    sol = lambda t: np.vstack([np.real(2 * np.exp(lam1 * np.asarray(t)) + 5 * np.exp(lam2 * np.asarray(t))),  # noqa: E731
                               np.real(1j * np.exp(lam1 * np.asarray(t)))])
    res = SimpleNamespace(sol=sol, t_reached=10.0, state_names=("a", "b"))
    fit = fit_growth_rate(res, t_window=(1.0, 10.0))
    assert fit.rate == pytest.approx(-0.7, rel=1e-8)
    assert fit.frequency == pytest.approx(3.0, rel=1e-8)
    assert any(abs(z - lam2) < 1e-6 or abs(z - np.conj(lam2)) < 1e-6 for z in fit.modes)


@pytest.mark.parametrize("name", ["ehs-primary", "mhs-primary"])
def test_primary_model_rate_matches_lambert_w_and_spectrum(name):
    m = models.get(name)
    # k tau0 across the Prop. 2 boundary pi/2 (and beyond the second crossing 5 pi/2)
    points = [(20.0, 0.01), (60.0, 0.01), (140.0, 0.01), (150.0, 0.0100), (165.0, 0.01),
              (50.0, 0.04), (30.0, 0.06), (900.0, 0.01)]
    for k, tau0 in points:
        dde = m.linear_dde(k=k, tau0=tau0)
        # the primary models are x1' = -k x1(t - tau0): check that first, then use the exact roots
        assert dde.n == 1 and dde.delays[0][0] == pytest.approx(tau0)
        assert dde.delays[0][1][0, 0] == pytest.approx(-k) and dde.A0[0, 0] == 0
        exact = _lambert_abscissa(k, tau0)
        c = compare_with_spectrum(dde)
        assert c.predicted_abscissa == pytest.approx(exact.real, rel=1e-9, abs=1e-9)
        if abs(exact.real) * tau0 > 1e-3:  # |abscissa| not tiny
            assert c.rate_error <= 0.01, (k, tau0, c.fitted_rate, exact)
            assert abs(c.fitted_rate - exact.real) <= 0.01 * abs(exact.real)
            assert abs(c.fitted_frequency - abs(exact.imag)) <= 0.01 * max(abs(exact), 1e-12)
        if abs(k * tau0 / (math.pi / 2) - 1) > 0.02:
            assert c.stable_fitted == (k * tau0 < math.pi / 2), (k, tau0)
            assert c.agree


@pytest.mark.parametrize("name,points", [
    ("ehs", [(17.8, 0.01), (55.0, 0.02), (75.0, 0.02), (180.0, 0.01)]),
    ("mhs", [(95.0, 0.02), (60.0, 0.01)]),
])
def test_loop_rate_matches_spectral_abscissa(name, points):
    m = models.get(name)
    for k, tau0 in points:
        dde = m.linear_dde(k=k, tau0=tau0)
        sp = ds.spectrum(dde, n_roots=8)
        c = compare_with_spectrum(dde, roots=sp.roots)
        a = sp.abscissa
        if abs(a) * tau0 > 1e-3:
            assert c.rate_error <= 0.01, (name, k, tau0, c.fitted_rate, a)
            w = abs(sp.roots[0].imag)
            assert abs(c.fitted_frequency - w) <= 0.01 * abs(sp.roots[0])
        # distance from the stability boundary along k: the exact gain margin of the loop
        gm = ds.margins(m.loop(k=k, tau0=tau0)).gm
        if abs(1.0 / gm - 1.0) > 0.02:
            assert c.stable_fitted == (gm > 1.0) == sp.stable, (name, k, tau0, gm)


# ---------------------------------------------------------------------------------------------
def test_small_step_agrees_with_linearisation_to_order_of_step():
    m = models.get("ehs-control-delay", preset="bare")
    kT = m.parameters["kT"]
    errs = []
    for step_m in (2e-3, 1e-3):  # piston steps of 2 and 1 mm (reference in volts)
        c = compare_small_signal(m, step_m * kT, 0.2, n_samples=101, method="LSODA")
        errs.append(c.max_relative_error)
        # the difference is second order: relative error of the order of step / stroke
        stroke = m.parameters["V"] / m.parameters["S"]
        assert c.max_relative_error < 5 * step_m / stroke
        assert c.linear_response[0, -1] == pytest.approx(step_m, rel=1e-2)
    assert 1.6 < errs[0] / errs[1] < 2.4  # halving the step halves the relative error


def test_nonlinear_ehs_step_response_settles_with_pressures_in_range():
    m = models.get("ehs-control-delay", preset="bare")
    p = m.parameters
    res = simulate(m, 0.6, input=0.01 * p["kT"], rtol=1e-7)  # 10 mm step, default parameters
    assert res.success
    ch = characterize_response(res, pressure_bounds=(0.0, p["pa"]))
    assert ch.settled and not ch.limit_cycle
    assert ch.final_value == pytest.approx(0.01, rel=1e-3)
    for lo, hi in ch.pressure_range.values():
        assert 0.0 <= lo and hi <= p["pa"]
    assert not ch.cavitation and res.bounds_violations == {}
    # the same run at a tighter tolerance: the integration, not the model, is converged
    tight = simulate(m, 0.6, input=0.01 * p["kT"], rtol=1e-10, t_eval=res.t)
    assert np.max(np.abs(tight.x[0] - res.x[0])) < 1e-6 * 0.01 * 10


def test_characterize_limit_cycle_of_delayed_relay():
    # x' = -sgn(x(t - 1)), history 1: exact triangle wave of amplitude 1 and period 4
    def rhs(t, x, xd):
        return np.array([-1.0 if xd[0, 0] > 0 else 1.0])
    g = lambda t, x: x[0]  # noqa: E731
    sys_ = ds.NonlinearDDE(rhs, 1, delays=(1.0,), events=(g,), x0=np.array([1.0]))
    res = simulate(sys_, 40.0, rtol=1e-10, atol=1e-12, method="RK45", discontinuities=[1.0])
    assert np.max(np.abs(res.sol(np.array([2.0, 4.0, 6.0]))[0] - [-1.0, 1.0, -1.0])) < 1e-8
    ch = characterize_response(res)
    assert ch.limit_cycle and not ch.settled
    assert ch.cycle_amplitude == pytest.approx(1.0, rel=1e-3)
    assert ch.cycle_period == pytest.approx(4.0, rel=1e-3)


def test_characterize_stick_slip_and_saturation_on_synthetic_data():
    t = np.linspace(0, 10, 2001)
    v = np.maximum(np.sin(2 * np.pi * t), 0.0) * 0.1  # moves, stops for half of every second
    x1 = np.cumsum(v) * (t[1] - t[0])
    p3 = np.clip(1.2 * np.sin(t), -0.1, 1.0)  # saturates at 1, dips below 0 (cavitation)
    res = SimpleNamespace(t=t, x=np.vstack([x1, v, p3, 1 - p3]), state_names=("x1", "x2", "x3", "x4"))
    ch = characterize_response(res, pressure_bounds=(0.0, 1.0))
    assert ch.stick_slip and ch.n_sticks >= 4
    assert 0.4 < ch.stick_fraction < 0.6
    assert ch.cavitation and ch.saturated["x3"] > 0.1
    d = ch.to_dict()
    assert d["stick_slip"] is True
