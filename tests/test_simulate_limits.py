"""Declared physical bounds reached by a run: result.limits / notes, and the plot marks them."""
import functools
import json

import numpy as np
import pytest

import delaystab as ds
from delaystab.plotting._result import PlotResult
from delaystab.simulate import simulate


def _end_stop(enforced: bool):
    """x1' = 1 - x1(t - 0.5)/4 (rises through 1 at t = 1 exactly), x2' = -1; the stroke of x1 ends at 1.

    enforced: the rhs holds x1 at the stop (x1' = 0 there, like a saturation); else x1 runs on.
    x2 is declared >= -0.25 and goes below at t = 0.25 (a bound the model does not hold).
    """
    def rhs(t, x, xd):
        v = 1.0 if t <= 0.5 else 1.0 - 0.0 * xd[0, 0]
        if enforced and x[0] >= 1.0:
            v = 0.0
        return np.array([v, -1.0])
    ev = (lambda t, x: x[0] - 1.0,) if enforced else ()
    return ds.NonlinearDDE(rhs, 2, delays=(0.5,), x0=np.zeros(2), events=ev,
                           bounds={0: (None, 1.0), 1: (-0.25, None)}, state_names=("pos", "p"),
                           meta={"bounds_meaning": {0: "piston stroke", 1: ("cavitation", None)}}, name="stop")


def test_enforced_stop_is_reached_and_a_free_bound_exceeded():
    res = simulate(_end_stop(True), 2.0, rtol=1e-10, atol=1e-12, method="RK45")
    assert res.success
    hits = {(h["state"], h["side"]): h for h in res.limits}
    stop = hits[("pos", "upper")]
    assert stop["t_first"] == pytest.approx(1.0, abs=1e-8)          # exact contact time: x1 = t
    assert not stop["exceeded"] and stop["name"] == "piston stroke"
    assert stop["time_at_bound"] == pytest.approx(1.0, abs=0.05)    # held from t = 1 to 2
    assert stop["extreme"] == 1.0                                    # a stop: the run restarts on it
    cav = hits[("p", "lower")]
    assert cav["exceeded"] and cav["t_first"] == pytest.approx(0.25, abs=1e-6) and cav["name"] == "cavitation"
    assert cav["extreme"] == pytest.approx(-2.0, abs=1e-9)
    # sorted by time, said in words, and the old summary kept
    assert [h["state"] for h in res.limits] == ["p", "pos"]
    assert any(n.startswith("pos reached its upper bound 1 at t = 1") and n.endswith("-- piston stroke")
               for n in res.notes), res.notes
    assert any(n.startswith("p went beyond its lower bound -0.25") and "-- cavitation;" in n and
               "outside its validity" in n for n in res.notes), res.notes
    assert res.bounds_violations == {"p": (pytest.approx(-2.0), pytest.approx(0.0))}
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["limits"][1]["state"] == "pos" and d["notes"] == res.notes


def test_unenforced_stop_is_exceeded_and_check_bounds_false_reports_nothing():
    res = simulate(_end_stop(False), 2.0, rtol=1e-10, atol=1e-12, method="RK45")
    hit = [h for h in res.limits if h["state"] == "pos"][0]
    assert hit["exceeded"] and hit["extreme"] == pytest.approx(2.0, abs=1e-9)
    assert hit["t_first"] == pytest.approx(1.0, abs=1e-6)
    quiet = simulate(_end_stop(False), 2.0, check_bounds=False)
    assert quiet.limits == [] and quiet.bounds_violations == {} and quiet.notes == []


def test_plot_marks_the_bounds_reached(close_figures):
    res = simulate(_end_stop(True), 2.0, rtol=1e-10, atol=1e-12, method="RK45")
    pr = res.plot(units={"pos": "m", "p": "Pa"})
    assert isinstance(pr, PlotResult) and pr.axes.shape == (2, 1)
    assert len(pr.lines["limits"]) == 2 and len(pr.lines["states"]) == 2
    y = [ln.get_ydata()[0] for ln in pr.lines["limits"]]
    assert sorted(y) == [-0.25, 1.0]
    assert pr.axes[0, 0].get_ylabel() == "pos [m]"
    labels = [t.get_text() for t in pr.axes[0, 0].get_legend().get_texts()]
    assert any("at upper bound (piston stroke)" in s for s in labels), labels
    none = res.plot(mark_limits=False)
    assert none.lines["limits"] == []


def test_ehs_five_volt_step_holds_the_spool_at_its_stroke_and_says_so(close_figures):
    # a 5 V command asks for 3.1 mm of spool travel; the spool stops at x5max = 1.25 mm (the
    # models saturate it) and the run says when it got there and for how long
    m = ds.models.get("ehs", preset="bare")
    res = simulate(m, 0.1, input=5.0, method="LSODA")
    x5max = m.parameters["x5max"]
    assert np.max(np.abs(res.state("x5"))) <= x5max
    hit = [h for h in res.limits if h["state"] == "x5" and h["side"] == "upper"]
    assert len(hit) == 1 and not hit[0]["exceeded"] and hit[0]["bound"] == pytest.approx(x5max)
    assert 0 < hit[0]["t_first"] < 0.01 and hit[0]["time_at_bound"] > 0.05
    assert "spool" in hit[0]["name"]
    assert any(n.startswith("x5 reached its upper bound") for n in res.notes)
    assert "x5" not in res.bounds_violations
    pr = res.plot()
    assert any(ln.get_ydata()[0] == pytest.approx(x5max) for ln in pr.lines["limits"])


def _clipped_sine():
    """x' = cos t, saturated at |x| <= 1/2 (rate cut at the stops, like the models' spool)."""
    def rhs(t, x, xd):
        v = np.cos(t)
        if (x[0] >= 0.5 and v > 0) or (x[0] <= -0.5 and v < 0):
            v = 0.0
        return np.array([v])
    return ds.NonlinearDDE(rhs, 1, delays=(1.0,), x0=np.zeros(1), bounds={0: (-0.5, 0.5)}, name="clipped")


def _clipped_sine_truth(t):
    """min(sin t, 1/2) to pi/2; then with period 2 pi: sin t - 1/2 to pi, -1/2 to 3 pi/2,
    sin t + 1/2 to 2 pi, 1/2 to 5 pi/2."""
    t = np.asarray(t, dtype=float)
    tp = np.pi / 2 + (t - np.pi / 2) % (2 * np.pi)
    return np.select([t < np.pi / 2, tp < np.pi, tp < 1.5 * np.pi, tp < 2 * np.pi, True],
                     [np.minimum(np.sin(t), 0.5), np.sin(tp) - 0.5, -0.5, np.sin(tp) + 0.5, 0.5])


@pytest.mark.parametrize("method", ["RK45", "LSODA", "BDF"])
def test_a_held_bound_is_a_constraint_reached_left_and_reached_again(method):
    res = simulate(_clipped_sine(), 7.0, rtol=1e-9, atol=1e-12, method=method)
    tt = np.linspace(0.0, 7.0, 7001)
    assert np.max(np.abs(res.state("x1"))) <= 0.5 and np.max(np.abs(res.sol(tt)[0])) <= 0.5
    assert np.max(np.abs(res.sol(tt)[0] - _clipped_sine_truth(tt))) < 1e-7
    hits = {h["side"]: h for h in res.limits}
    # contact times and trajectory to 1e-7 (measured: 1.6e-8 RK45, 4e-9 BDF, 5e-10 LSODA)
    assert hits["upper"]["t_first"] == pytest.approx(np.pi / 6, abs=1e-7)
    assert hits["upper"]["n_contacts"] == 2 and hits["lower"]["n_contacts"] == 1
    assert hits["lower"]["t_first"] == pytest.approx(np.pi, abs=1e-7)
    assert hits["upper"]["extreme"] == 0.5 and hits["lower"]["extreme"] == -0.5
    assert not any(h["exceeded"] for h in res.limits)


@functools.lru_cache(maxsize=None)
def _five_volt_reference(preset):
    """The 5 V step of the EHS by Radau at rtol 1e-11 (the second integrator of the test below)."""
    res = simulate(ds.models.get("ehs", preset=preset), 0.05, input=5.0, method="Radau", rtol=1e-11)
    return res.sol(0.05)


@pytest.mark.parametrize("preset", ["bare", "aileron"])
@pytest.mark.parametrize("method", ["LSODA", "Radau", "BDF"])
def test_ehs_spool_stop_is_a_constraint_at_every_preset(preset, method):
    # Issue 12: "a 5 V step keeps |x5| <= x5max".  A step used to end beyond the stop by its local
    # error and be held there (aileron LSODA 1.2500083e-3 m, 6.7e-6 relative; BDF 3.6e-5): the
    # contact is now located and the run restarts on the stop, so the bound holds exactly, on the
    # accepted steps and on the dense solution.
    m = ds.models.get("ehs", preset=preset)
    p = m.parameters
    res = simulate(m, 0.05, input=5.0, method=method, rtol=1e-9)
    x5max = p["x5max"]
    assert np.max(np.abs(res.state("x5"))) <= x5max
    assert np.max(np.abs(res.sol(np.linspace(0.0, 0.05, 5001))[4])) <= x5max
    hit = [h for h in res.limits if h["state"] == "x5" and h["side"] == "upper"]
    assert len(hit) == 1 and not hit[0]["exceeded"] and hit[0]["extreme"] == x5max
    # truth: before tau0 the measured x1 is still the history's, so x5 is a first-order lag of the
    # command, x5 = A (1 - exp(-t / tauSV)) with A = kSV kA 5 V, kA = k / (kT kSV kV) by (10) at
    # F = 0 and kV = cd w sqrt(pa / rho) / S by (6): it reaches x5max at t_c = -tauSV ln(1 - x5max / A)
    assert p["F"] == 0 and res.state("x5")[0] == 0.0
    kV = p["cd"] * p["w"] * np.sqrt(p["pa"] / p["rho"]) / p["S"]
    A = 5.0 * p["k"] / (p["kT"] * kV)
    t_c = -p["tauSV"] * np.log1p(-x5max / A)
    assert t_c < p["tau0"]
    assert hit[0]["t_first"] == pytest.approx(t_c, rel=1e-6)
    # held on the stop from the contact on (the command keeps asking for A > x5max) ...
    held = res.t > t_c * (1 + 1e-6)
    on = held & (res.t < hit[0]["t_first"] + hit[0]["time_at_bound"])
    assert on.sum() > 5 and np.all(res.state("x5")[on] == x5max)
    # ... and the rest of the trajectory is that of a second integrator at a tighter tolerance
    ref = _five_volt_reference(preset)
    assert np.max(np.abs(res.sol(0.05)[:2] - ref[:2]) / np.abs(ref[:2])) < 1e-5
