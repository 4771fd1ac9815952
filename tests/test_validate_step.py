"""step_metrics against closed forms (first- and second-order steps, a delayed type-0 loop) and
against python-control's step_info on the same system."""
import json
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


def _aileron_pair():
    """The rightmost (position-loop) pair of the aileron EHS from the certified spectrum: zeta, wn."""
    sp = ds.spectrum(ds.models.get("ehs").linear_dde())
    assert sp.certified and sp.stable
    z = complex(sp.roots[0])
    return -z.real / abs(z), abs(z)


def test_lightly_damped_second_order_with_the_aileron_damping(close_figures):
    # the damping of the aileron EHS's load resonance (zeta = 0.0120, wn = 104.08 rad/s): the
    # figures against the closed form of x'' + 2 zeta wn x' + wn^2 x = wn^2 (unit step)
    zeta, w = _aileron_pair()
    assert 0.005 < zeta < 0.02 and 100 < w < 110
    A = [[0.0, 1.0], [-w ** 2, -2 * zeta * w]]
    y = _second_order(zeta, w)
    wd = w * math.sqrt(1 - zeta ** 2)
    # 2 % settling: the envelope exp(-zeta wn t)/sqrt(1 - zeta^2) reaches 0.02 at t_env (3.13 s);
    # the exact time is the last crossing of |y - 1| = 0.02, within a half period before t_env
    t_env = math.log(1 / (0.02 * math.sqrt(1 - zeta ** 2))) / (zeta * w)
    tt = np.linspace(t_env - 2 * math.pi / wd, t_env, 20001)
    out = np.abs(np.array([y(t) for t in tt]) - 1) > 0.02
    k = np.flatnonzero(out)[-1]
    ts = brentq(lambda t: y(t) - (1 + 0.02 * np.sign(y(tt[k]) - 1)), tt[k], tt[k + 1])
    assert t_env - math.pi / wd < ts <= t_env
    t10 = brentq(lambda t: y(t) - 0.1, 0.0, math.pi / wd)
    t90 = brentq(lambda t: y(t) - 0.9, 0.0, math.pi / wd)
    overshoot = math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))       # 0.963
    long = ds.simulate(ds.LinearDDE(A), 1.4 * t_env, input=[0.0, w ** 2], rtol=1e-10, atol=1e-12,
                       method="DOP853")
    exact = step_metrics(long, reference=1.0, final_value=1.0)
    assert exact.settled and not exact.notes
    assert exact.settling_time == pytest.approx(ts, rel=1e-6)
    assert exact.rise_time == pytest.approx(t90 - t10, rel=1e-6)
    assert exact.overshoot == pytest.approx(overshoot, rel=1e-6)
    assert exact.peak_time == pytest.approx(math.pi / wd, rel=1e-7)
    # from the run alone: the final value is the centre of the settled tail's last oscillation
    # (the sample at the end is 9.3e-4 of the move off, which moved the settling time by a whole
    # period, 3.171 s instead of 3.112 s); the centre is off by (1 - decay per half period)/2 of
    # the tail's amplitude (measured 8e-5), which moves the band crossing by 4.5e-5 relative
    m = step_metrics(long, reference=1.0)
    assert m.settled and not m.notes
    assert m.final_value == pytest.approx(1.0, abs=2e-4) and abs(long.x[0, -1] - 1.0) > 5e-4
    assert m.settling_time == pytest.approx(ts, rel=2e-4)
    assert m.rise_time == pytest.approx(t90 - t10, rel=1e-4) and m.overshoot == pytest.approx(overshoot, rel=1e-3)
    # a run too short to settle (1 s: still +-30 % of the move): no settling time, and it says why;
    # the final value is then the value at the end of the run, and the figures against it say so
    short = ds.simulate(ds.LinearDDE(A), 1.0, input=[0.0, w ** 2], rtol=1e-10, atol=1e-12, method="DOP853")
    s = step_metrics(short, reference=1.0)
    assert s.settling_time is None and not s.settled
    assert len(s.notes) == 1 and "not settled by the end of the run" in s.notes[0] and "final_value=" in s.notes[0]
    assert s.final_value == pytest.approx(y(1.0), abs=1e-8)
    # with the final value given (here the closed form's 1), the short run's rise and overshoot
    # are the settled response's, and the settling time is still None (not in the band by t = 1 s)
    g = step_metrics(short, reference=1.0, final_value=1.0)
    assert g.settling_time is None and g.final_value == 1.0
    assert g.rise_time == pytest.approx(t90 - t10, rel=1e-6) and g.overshoot == pytest.approx(overshoot, rel=1e-6)
    assert g.steady_state_error == 0.0 and "not settled" in g.notes[0] and "final_value=" not in g.notes[0]
    assert json.loads(json.dumps(s.to_dict(), allow_nan=False))["notes"] == s.notes
    assert "not settled" in s.plot().ax.get_title() and "not settled" not in exact.plot().ax.get_title()


def test_aileron_ehs_step_figures_from_a_short_run_with_its_dc_gain():
    # the linearised aileron EHS (zeta 0.012) stepped by 1 mm: its final value is the DC gain of
    # the delay system, x = -(A0 + sum Aj)^-1 sum b r (linear algebra, no integration); a 0.5 s run
    # does not settle, and with that final value its rise and overshoot are those of a 6 s run
    m = ds.models.get("ehs")
    dde = m.linear_dde()
    r = 1e-3 * m.parameters["kT"]
    forcing = [(float(d), np.asarray(b, dtype=float)) for d, b in m.reference_input()]
    A = dde.A0 + sum(Aj for _, Aj in dde.delays)
    x_dc = float(np.linalg.solve(A, -sum(b for _, b in forcing) * r)[0])

    def u(t):
        return sum((b * r for d, b in forcing if t >= d), np.zeros(dde.n))
    u.discontinuities = tuple(sorted({d for d, _ in forcing}))
    runs = {T: ds.simulate(dde, T, history=np.zeros(dde.n), input=u, rtol=1e-9, method="LSODA") for T in (0.5, 6.0)}
    short, long = (step_metrics(runs[T], reference=1e-3) for T in (0.5, 6.0))
    # the settled 6 s run's own final value (its tail's centre) is the DC gain (measured 2.2e-6)
    assert long.settled and long.final_value == pytest.approx(x_dc, rel=2e-5)
    assert short.settling_time is None and short.notes and "not settled" in short.notes[0]
    known = [step_metrics(runs[T], reference=1e-3, final_value=x_dc) for T in (0.5, 6.0)]
    assert known[0].rise_time == pytest.approx(known[1].rise_time, rel=1e-6)
    assert known[0].overshoot == pytest.approx(known[1].overshoot, rel=1e-6)
    assert known[1].settling_time == pytest.approx(long.settling_time, rel=1e-4)     # 1.8585 s
    assert long.rise_time == pytest.approx(known[1].rise_time, rel=1e-5)
    assert long.overshoot == pytest.approx(known[1].overshoot, rel=2e-4)             # 0.1490
    # without the final value, the short run's figures are against its end value (0.884 mm, not
    # 0.992): rise 27.1 ms instead of 75.9, overshoot 29 % instead of 14.9 % -- hence the note
    assert abs(short.overshoot - known[0].overshoot) > 0.05 and "final_value=" in short.notes[0]
