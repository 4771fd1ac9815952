"""Declared physical bounds reached by a run: result.limits / notes, and the plot marks them."""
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
    assert stop["extreme"] == pytest.approx(1.0, abs=1e-6)          # within the contact tolerance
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
    assert np.max(np.abs(res.state("x5"))) <= x5max * (1 + 1e-6)
    hit = [h for h in res.limits if h["state"] == "x5" and h["side"] == "upper"]
    assert len(hit) == 1 and not hit[0]["exceeded"] and hit[0]["bound"] == pytest.approx(x5max)
    assert 0 < hit[0]["t_first"] < 0.01 and hit[0]["time_at_bound"] > 0.05
    assert "spool" in hit[0]["name"]
    assert any(n.startswith("x5 reached its upper bound") for n in res.notes)
    assert "x5" not in res.bounds_violations
    pr = res.plot()
    assert any(ln.get_ydata()[0] == pytest.approx(x5max) for ln in pr.lines["limits"])
