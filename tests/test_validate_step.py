"""step_metrics against closed forms (first- and second-order steps, a delayed type-0 loop) and
against python-control's step_info on the same system."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import delaystab as ds
from delaystab.plotting._result import PlotResult
from delaystab.validate import step_metrics


def test_first_order_lag():
    T = 0.2
    res = ds.simulate(ds.LinearDDE([[-1 / T]]), 8.0, input=[1 / T], rtol=1e-11, atol=1e-13, method="DOP853")
    m = step_metrics(res, reference=1.0)
    assert m.rise_time == pytest.approx(T * math.log(9), rel=1e-7)      # 10 % .. 90 %
    assert m.rise_start == pytest.approx(-T * math.log(0.9), rel=1e-7)
    assert m.settling_time == pytest.approx(T * math.log(50), rel=1e-7)  # 2 % band
    assert m.overshoot == pytest.approx(0.0, abs=1e-12) and m.settled
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-9)
    assert m.final_value == pytest.approx(1.0, abs=1e-9)


def _second_order(zeta, w):
    wd = w * math.sqrt(1 - zeta ** 2)
    return lambda t: 1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * math.sin(wd * t))


def test_underdamped_second_order():
    zeta, w = 0.3, 10.0
    A = [[0.0, 1.0], [-w ** 2, -2 * zeta * w]]
    res = ds.simulate(ds.LinearDDE(A), 8.0, input=[0.0, w ** 2], rtol=1e-11, atol=1e-13, method="DOP853")
    m = step_metrics(res, reference=1.0)
    y = _second_order(zeta, w)
    wd = w * math.sqrt(1 - zeta ** 2)
    assert m.overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), rel=1e-6)
    assert m.peak_time == pytest.approx(math.pi / wd, rel=1e-7)
    t10 = brentq(lambda t: y(t) - 0.1, 0.0, math.pi / wd)
    t90 = brentq(lambda t: y(t) - 0.9, 0.0, math.pi / wd)
    assert m.rise_time == pytest.approx(t90 - t10, rel=1e-7)
    # exact 2 % settling time: the last crossing of |y - 1| = 0.02 (scan the closed form finely)
    tt = np.linspace(0, 8, 800_001)
    out = np.abs(np.array([y(t) for t in tt[::100]]) - 1) > 0.02
    k = np.flatnonzero(out)[-1] * 100
    lvl = 1 + 0.02 * np.sign(y(tt[k]) - 1)
    ts = brentq(lambda t: y(t) - lvl, tt[k], tt[k + 100])
    assert m.settling_time == pytest.approx(ts, rel=1e-6)
    # python-control's step_info on the same system (its own sampling and interpolation)
    control = pytest.importorskip("control")
    info = control.step_info(control.tf([w ** 2], [1, 2 * zeta * w, w ** 2]), T=np.linspace(0, 8, 20001))
    assert m.rise_time == pytest.approx(info["RiseTime"], rel=2e-3)
    assert m.settling_time == pytest.approx(info["SettlingTime"], rel=2e-3)
    assert 100 * m.overshoot == pytest.approx(info["Overshoot"], rel=1e-3)


def test_delayed_type0_loop_has_the_closed_form_steady_state_error():
    # x' = -x - K x(t - tau) + K r: final value K r / (1 + K), error r / (1 + K)
    K, tau, r = 2.0, 0.2, 1.0
    res = ds.simulate(ds.LinearDDE([[-1.0]], [(tau, [[-K]])]), 30.0, input=[K * r], rtol=1e-10, atol=1e-12)
    m = step_metrics(res, reference=r)
    assert m.final_value == pytest.approx(K * r / (1 + K), abs=1e-8)
    assert m.steady_state_error == pytest.approx(r / (1 + K), abs=1e-8)
    # x = K r (1 - e^-t) on [0, tau]: the 10 % level K r/(1+K)/10 at t = -ln(1 - 1/(10 (1 + K))) < tau
    assert m.rise_start == pytest.approx(-math.log(1 - 1 / (10 * (1 + K))), rel=1e-6)


def test_ehs_step_of_one_millimetre(close_figures):
    mdl = ds.models.get("ehs", preset="bare")
    kT = mdl.parameters["kT"]
    res = ds.simulate(mdl, 1.0, input=1e-3 * kT, method="LSODA", rtol=1e-8)
    m = step_metrics(res, "x1", reference=1e-3)
    # the position loop is type 1 (an integrating piston): no steady-state error; the dominant
    # position root -27.13 1/s sets the rise, ln 9 / 27.13 = 81 ms for a first-order response
    assert abs(m.steady_state_error) < 1e-3 * 1e-3
    assert 0.05 < m.rise_time < 0.12 and m.settled
    pr = m.plot(unit="m")
    assert isinstance(pr, PlotResult) and pr.ax.get_ylabel() == "x1 [m]"
    d = m.to_dict()
    assert set(d) >= {"rise_time", "settling_time", "overshoot", "steady_state_error"}


def test_bad_arguments():
    res = ds.simulate(ds.LinearDDE([[-1.0]]), 1.0, input=[1.0])
    with pytest.raises(KeyError):
        step_metrics(res, "nope")
    with pytest.raises(ValueError, match="rise"):
        step_metrics(res, rise=(0.9, 0.1))
    with pytest.raises(ValueError, match="settling_band"):
        step_metrics(res, settling_band=0.0)
    with pytest.raises(ValueError, match="t_step"):
        step_metrics(res, t_step=2.0)
    flat = ds.simulate(ds.LinearDDE([[-1.0]]), 1.0)
    with pytest.raises(ValueError, match="does not move"):
        step_metrics(flat)
