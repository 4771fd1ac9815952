"""check_model: one reproducible verdict per model; it confirms what is right and catches what is
not (a missing root, a misplaced one, a wrong linearisation, a run that cannot be integrated)."""
import json

import numpy as np
import pytest
from scipy.special import lambertw

import delaystab as ds
from delaystab.plotting._result import PlotResult
from delaystab.validate import (ModelValidation, check_model, check_spectrum, compare_small_signal,
                                compare_with_spectrum)
from delaystab.validate._small_signal import _FALL, _NOISE, SMALL_SIGNAL_TOL
from delaystab.validate._spectrum import RESIDUAL_TOL, ROOT_TOL


@pytest.mark.parametrize("name", ds.models.names())
def test_every_paper_model_is_confirmed_twice_with_margin(name):
    m = ds.models.get(name, preset="bare")
    # a second, different integration path (the small-signal part is the same code again)
    runs = [check_model(m), check_model(m, rtol=3e-10, small_signal=False)]
    for v in runs:
        assert isinstance(v, ModelValidation) and v.verdict == "confirmed", v.reason
        c = v.spectrum_check
        # margins: the thresholds sit >= 100x above what the runs give, so no machine flips them
        assert max(c.residual, c.tail_residual) <= RESIDUAL_TOL / 100, c.reason
        assert c.refined_index[0] == 0 and c.root_errors[0] <= ROOT_TOL / c.weights[0] / 100, c.reason
        assert c.stable_simulated is True and c.stable_predicted is True
        if v.small_signal is not None:
            assert v.small_signal.max_relative_error[1] <= SMALL_SIGNAL_TOL / 2, v.small_signal.reason
    a, b = runs
    assert a.verdict == b.verdict and b.notes and b.small_signal is None
    np.testing.assert_allclose(a.spectrum_check.refined[0], b.spectrum_check.refined[0], rtol=1e-7)
    d = json.loads(json.dumps(a.to_dict(), allow_nan=False))
    assert d["verdict"] == "confirmed" and d["model"] == name


def _growth_of_peaks(res, state, t_a, t_b):
    """Growth rate of a free oscillation from the peaks of |x| (least squares on log |peak| vs t):
    a measurement of the simulated response that knows nothing of the spectrum."""
    t = np.linspace(t_a, t_b, 20001)
    x = np.abs(res.sol(t)[state])
    k = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    return np.polyfit(t[k], np.log(x[k]), 1)[0]


@pytest.mark.parametrize("name", ds.models.names())
def test_every_paper_model_is_confirmed_at_its_default_preset(name):
    # the defaults of issue 12: the loaded aileron (mhs and ehs-valve-delay unstable at their
    # default delays: a growing oscillation near the load resonance), the seal-friction rod for
    # ehs-two-delays; the truth of the stability is the certified spectrum, computed here
    m = ds.models.get(name)
    assert m.preset == ("seal" if name == "ehs-two-delays" else "aileron")
    sp = ds.spectrum(m.linear_dde())
    assert sp.certified and not sp.marginal
    v = check_model(m)
    assert v.verdict == "confirmed", v.reason
    c = v.spectrum_check
    assert c.stable_predicted is sp.stable and c.stable_simulated is sp.stable
    # margins: the thresholds sit >= 100x above what the runs give
    assert max(c.residual, c.tail_residual) <= RESIDUAL_TOL / 100, c.reason
    assert c.refined_index[0] == 0 and c.root_errors[0] <= ROOT_TOL / c.weights[0] / 100, c.reason
    z0 = complex(sp.roots[0])
    assert abs(complex(c.refined[0]) - z0) <= 1e-7 * abs(z0)
    if v.small_signal is not None:
        # the small-signal differences are physics (second order in the step), known to ~rtol:
        # their margins are the tolerance and the fall (measured: 9.1e-3 .. 3.0e-2, the seal
        # friction's small linear range the largest; falls 8.9 .. 9.7x for a 10x smaller step)
        ss = v.small_signal
        e1, e2 = ss.max_relative_error[-2:]
        assert ss.passed and e2 <= 0.65 * SMALL_SIGNAL_TOL, ss.reason
        assert max(e1, e2) <= _NOISE / 100 or e1 / e2 >= 2 / _FALL, ss.reason   # linear, or second order
        assert ss.residual is None and ss.drift <= 1e-8
    if not sp.stable:
        # a growing oscillation, confirmed as unstable: its growth measured on the peaks of the
        # simulated position agrees with the certified rightmost pair
        assert sp.n_unstable == 2 and z0.real > 1 and abs(z0.imag) > 100
        t_a, t_b = c.t_window
        rate = _growth_of_peaks(c.simulation, 0, 0.5 * (t_a + t_b), t_b)
        assert rate == pytest.approx(z0.real, rel=0.05)
        assert "Spectrum NOT" not in v.reason and v.to_dict()["spectrum_check"]["stable_simulated"] is False


def test_a_sliding_operating_point_with_a_spring_is_not_confirmed_and_says_why():
    # ehs-two-delays on the aileron: steady sliding at v0 against the aerodynamic spring is no
    # solution of the model (the spring force k x1 grows along x1 = v0 t while the pressures are
    # held): check_model says so instead of "drifts"; truth: the residual of the declared
    # trajectory in the force balance is x2' = 0 against (S (x3 - x4) - k x1 - ...)/m, i.e.
    # k_spring v0 t / m (the terms that do not move cancel at t = 0)
    m = ds.models.get("ehs-two-delays", preset="aileron")
    p = m.parameters
    assert p["k_spring"] > 0 and p["v0"] > 0
    v = check_model(m)
    assert v.verdict == "not confirmed" and v.spectrum_check.passed, v.reason
    r = v.small_signal.residual
    assert r["state"] == "x2" and r["scaled_at_0"] < 1e-12
    assert r["value"] == pytest.approx(p["k_spring"] * p["v0"] * r["t"] / p["m"], rel=1e-6)
    assert r["t"] == pytest.approx(v.spectrum_check.t_window[1])
    assert "is not a solution of the nonlinear model" in v.reason and "stationary at t = 0 only" in v.reason
    assert "cannot be confirmed" in v.reason and v.small_signal.steps == ()
    # the same model without the spring (the seal rod) slides steadily: the residual is rounding
    seal = check_model(ds.models.get("ehs-two-delays"), small_signal=True)
    assert seal.small_signal.residual is None and seal.small_signal.drift <= 1e-8


@pytest.mark.parametrize("name", ["ehs-primary", "mhs-primary"])
def test_dominant_root_found_in_the_response_is_the_lambert_w_root(name):
    # x1' = -k x1(t - tau0): rightmost roots W_k(-k tau0)/tau0, the truth without the spectrum
    m = ds.models.get(name)
    for k, tau0 in [(60.0, 0.01), (300.0, 0.01), (50.0, 0.04)]:
        v = check_model(m, k=k, tau0=tau0)
        w = [complex(lambertw(-k * tau0, b)) / tau0 for b in (0, -1)]
        exact = max(w, key=lambda z: z.real)
        z = complex(v.spectrum_check.refined[0])
        assert abs(z.real - exact.real) <= 1e-6 * abs(exact) and abs(abs(z.imag) - abs(exact.imag)) <= 1e-6 * abs(exact)
        assert v.verdict == "confirmed" and v.spectrum_check.stable_simulated == (k * tau0 < np.pi / 2)


def test_unstable_and_marginal_settings_are_confirmed_with_the_right_stability():
    v = check_model(ds.models.get("ehs", preset="bare"), k=1000.0)          # two roots in the right half-plane
    assert v.verdict == "confirmed", v.reason
    assert v.spectrum_check.stable_predicted is False and v.spectrum_check.stable_simulated is False
    z = complex(v.spectrum_check.refined[0])
    assert z.real > 100 and abs(z.imag) > 150
    # k tau0 = 1.57 just below pi/2: the pair at -0.036 +- 157 i (slowly decaying)
    v = check_model(ds.models.get("ehs-primary", preset="bare"), k=157.0, tau0=0.01)
    assert v.verdict == "confirmed", v.reason
    assert -0.04 < complex(v.spectrum_check.refined[0]).real < -0.03


def test_a_missing_or_misplaced_root_is_not_confirmed():
    dde = ds.models.get("ehs").linear_dde()
    roots = ds.spectrum(dde, n_roots=16).roots
    good = check_spectrum(dde, roots)
    assert good.passed
    # drop the dominant (leakage) root: the response cannot be the predicted modes
    r = np.asarray(roots)
    missing = check_spectrum(dde, r[np.abs(r - roots[0]) > 1e-6])
    assert not missing.passed and "NOT the predicted modes" in missing.reason
    # the roots of a system with a 3 % longer delay
    other = ds.spectrum(ds.models.get("ehs").linear_dde(tau0=0.0103), n_roots=16).roots
    wrong = check_spectrum(dde, other)
    assert not wrong.passed
    assert max(wrong.residual, wrong.tail_residual) > 100 * RESIDUAL_TOL or np.max(wrong.root_errors) > 1e-4


class _WrongLinearisation:
    """ehs whose linear_dde has the piston mass 5 % off: its spectrum is consistent with its own
    simulation, but not with the nonlinear model."""

    def __init__(self):
        self._m = ds.models.get("ehs")
        self.name, self.parameters, self.units, self.input_unit = "ehs (wrong m)", self._m.parameters, {}, "V"

    def linear_dde(self, **ov):
        return self._m.linear_dde(**dict(ov, m=1.05 * self._m.parameters["m"]))

    def nonlinear_system(self, reference=0.0, **ov):
        return self._m.nonlinear_system(reference=reference, **ov)

    def reference_input(self, **ov):
        return self._m.reference_input(**ov)


def test_a_wrong_linearisation_is_not_confirmed():
    v = check_model(_WrongLinearisation())
    assert v.spectrum_check.passed and v.verdict == "not confirmed", v.reason
    assert "Linearisation NOT confirmed" in v.reason and "does not fall" in v.reason
    e = v.small_signal.max_relative_error
    assert len(e) == 5 and min(e) > 0.3 * max(e)   # the difference stays: it is not second order


class _Exploding(_WrongLinearisation):
    def linear_dde(self, **ov):
        return self._m.linear_dde(**ov)

    def nonlinear_system(self, reference=0.0, **ov):
        s = self._m.nonlinear_system(reference=reference, **ov)
        f = s.rhs
        s.rhs = lambda t, x, xd: f(t, x, xd) * (np.nan if t > 0.02 else 1.0)
        s.rhs_batch = None
        return s


class _DriftingOperatingPoint(_Exploding):
    """ehs whose declared operating-point trajectory slides at 1 cm/s while the model rests."""

    def nonlinear_system(self, reference=0.0, **ov):
        s = self._m.nonlinear_system(reference=reference, **ov)
        x0 = s.x0.copy()
        s.meta = dict(s.meta, history=lambda t: x0 + np.array([0.01 * t, 0, 0, 0, 0]))
        return s


def test_an_operating_point_the_model_does_not_follow_is_not_confirmed():
    v = check_model(_DriftingOperatingPoint())
    assert v.verdict == "not confirmed" and "not a solution of the nonlinear model" in v.reason
    assert v.small_signal.drift > 1e-3 and v.small_signal.steps == ()


def test_a_small_linear_range_is_found_and_said():
    # friction near a slow sliding velocity: the linearisation holds only for small steps; the
    # check goes down in steps until the difference falls, and says where
    m = ds.models.get("ehs-two-delays", preset="seal")
    v = check_model(m)
    assert v.verdict == "confirmed", v.reason
    ss = v.small_signal
    assert len(ss.steps) >= 3 and ss.max_relative_error[0] > 1.0 and ss.max_relative_error[-1] < SMALL_SIGNAL_TOL
    assert ss.linear_range is not None and ss.linear_range < ss.steps[0] / 50
    assert "linear range is below" in v.reason


def test_a_run_that_cannot_be_integrated_fails_with_its_reason():
    v = check_model(_Exploding())
    assert v.verdict == "failed" and "could not be integrated" in v.reason
    assert v.spectrum_check is not None and v.spectrum_check.passed


def test_moving_operating_point_is_compared_along_its_trajectory():
    # ehs-two-delays slides at v0: x1 = x1_0 + v0 t.  Against the constant x(0) the "difference"
    # was v0 t_end / step = 7.1; along the trajectory x1 agrees to O(step)
    m = ds.models.get("ehs-two-delays", preset="bare")
    kT, v0 = m.parameters["kT"], m.resolve()["v0"]
    step, t_end = 1e-3 * kT, 0.71
    c = compare_small_signal(m, step, t_end, rtol=1e-7, method="LSODA", n_samples=201)
    i1 = list(c.state_names).index("x1")
    assert v0 * t_end / 1e-3 > 5                           # the artefact would have been this big
    assert c.relative_error[i1] < 2e-3
    ramp = c.nonlinear.x[i1] - c.nonlinear.x[i1, 0]
    assert ramp[-1] == pytest.approx(v0 * t_end + c.linear_response[i1, -1], rel=1e-2)


def test_plots_return_plot_results(close_figures):
    v = check_model(ds.models.get("ehs-primary"))
    pr = v.plot()
    assert isinstance(pr, PlotResult) and pr.axes.shape == (1, 3)
    assert "fit" in pr.lines and "small_signal" in pr.lines
    assert pr.axes[0, 1].get_xlabel() == "Re λ [1/s]"
    c = compare_with_spectrum(ds.models.get("ehs").linear_dde())
    assert isinstance(c.plot(), PlotResult)
    ss = v.small_signal.comparisons[0]
    assert isinstance(ss.plot(), PlotResult)


def test_check_model_refuses_bad_arguments():
    with pytest.raises(TypeError, match="model"):
        check_model(ds.LinearDDE([[-1.0]]))
    with pytest.raises(TypeError, match="small_signal"):
        check_model(ds.models.get("ehs-primary"), small_signal="no")
    with pytest.raises((ValueError, TypeError), match="k"):
        check_model(ds.models.get("ehs-primary"), k=-1.0)
    with pytest.raises(ValueError, match="roots"):
        check_spectrum(ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])]), roots=[-1.0])
