"""Closed-loop bandwidth and peak sensitivity with the exact delay, each verified two ways: closed
forms on k e^{-s tau}/s (mpmath, 30 digits) and a dense evaluation of T = L/(1 + L) and
S = 1/(1 + L) refined by scalar root finding / minimisation."""
import math

import mpmath as mp
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from delaystab import models
from delaystab.frequency import (DDELoop, DelayedLoop, closed_loop_bandwidth, margins,
                                 peak_sensitivity)

PLANT3 = ([25.0], [1.0, 10.0, 10.0, 10.0])


def _integrator_truth(k, tau):
    """For L = k e^{-s tau}/s with a = k tau, x = w tau:
    |T|^2 = a^2 / (x^2 + a^2 - 2 a x sin x): the -3 dB point solves x^2 - 2 a x sin x - a^2 = 0;
    |1 + L|^2 = 1 + a^2/x^2 - 2 (a/x) sin x, minimal where x sin x - x^2 cos x - a = 0."""
    mp.mp.dps = 30
    a = mp.mpf(k) * mp.mpf(tau)
    af = float(a)
    xs = np.linspace(1e-4, 20.0, 200_001)                       # locate in floats, solve in mpmath
    hv = xs ** 2 - 2 * af * xs * np.sin(xs) - af ** 2
    i = int(np.flatnonzero((hv[:-1] < 0) & (hv[1:] >= 0))[0])
    h = lambda x: x ** 2 - 2 * a * x * mp.sin(x) - a ** 2  # noqa: E731
    xb = mp.findroot(h, (mp.mpf(xs[i]), mp.mpf(xs[i + 1])), solver="anderson")
    q = lambda x: 1 + a ** 2 / x ** 2 - 2 * (a / x) * mp.sin(x)  # noqa: E731
    j = int(np.argmin(1 + af ** 2 / xs ** 2 - 2 * (af / xs) * np.sin(xs)))
    xm = mp.findroot(lambda x: x * mp.sin(x) - x ** 2 * mp.cos(x) - a, mp.mpf(xs[j]))
    return float(xb / tau), float(1 / mp.sqrt(q(xm))), float(xm / tau)


@pytest.mark.parametrize("k,tau", [(2.0, 0.3), (1.0, 1.0), (5.0, 0.2), (1.0, 0.1), (17.8, 0.015)])
def test_integrator_closed_forms(k, tau):
    wb, Ms, wm = _integrator_truth(k, tau)
    loop = DelayedLoop(([k], [1.0, 0.0]), tau)
    assert abs(closed_loop_bandwidth(loop) - wb) <= 1e-10 * wb
    ms, w = peak_sensitivity(loop)
    assert abs(ms - Ms) <= 1e-11 * Ms
    assert abs(w - wm) <= 1e-6 * wm  # the argument of a smooth minimum: to sqrt(eps)


def _dense_truth(loop, lo, hi, n=200_001):
    """Bandwidth and Ms from a dense log grid, refined by brentq / bounded minimisation."""
    w = np.geomspace(lo, hi, n)
    L = loop.frequency_response(w)
    T = np.abs(L / (1 + L))
    L0 = complex(loop.frequency_response(lo * 1e-6))            # the DC limit of T
    lev = abs(L0 / (1 + L0)) / math.sqrt(2)
    i = int(np.flatnonzero(T < lev)[0])
    f = lambda x: abs(complex(loop.frequency_response(x)) / (1 + complex(loop.frequency_response(x)))) - lev  # noqa: E731
    wb = brentq(f, w[i - 1], w[i], xtol=1e-15, rtol=1e-15)
    d = np.abs(1 + L)
    j = int(np.argmin(d))
    res = minimize_scalar(lambda x: abs(1 + complex(loop.frequency_response(x))),
                          bounds=(w[j - 1], w[j + 1]), method="bounded", options={"xatol": 1e-13 * w[j]})
    return wb, 1 / res.fun, res.x


@pytest.mark.parametrize("tau", [0.0, 0.1])
def test_rational_loop_against_dense_evaluation(tau):
    loop = DelayedLoop(PLANT3, tau)
    wb, Ms, wm = _dense_truth(loop, 1e-3, 1e2)
    for L in (loop, DDELoop.from_delayed_loop(loop)):
        assert abs(closed_loop_bandwidth(L) - wb) <= 1e-10 * wb
        ms, w = peak_sensitivity(L)
        assert abs(ms - Ms) <= 1e-10 * Ms and abs(w - wm) <= 1e-5 * wm


def test_internal_delay_model_against_dense_evaluation():
    loop = models.get("ehs-valve-delay", preset="bare").loop()
    wb, Ms, wm = _dense_truth(loop, 1e-2, 1e3, n=100_001)
    assert abs(closed_loop_bandwidth(loop) - wb) <= 1e-9 * wb
    ms, w = peak_sensitivity(loop)
    assert abs(ms - Ms) <= 1e-9 * Ms and abs(w - wm) <= 1e-5 * wm
    assert abs(1 / ms - margins(loop).sm) <= 1e-12


def test_limits_and_unstable_loops():
    # T = 1/(s + 2) for L = 1/(s + 1): -3 dB at w = 2; |S| = |s + 1|/|s + 2| -> 1 as w -> inf
    L = DelayedLoop(([1.0], [1.0, 1.0]))
    assert abs(closed_loop_bandwidth(L) - 2.0) <= 1e-12
    assert peak_sensitivity(L) == (1.0, math.inf)
    # biproper without delay: T(inf) = D/(1 + D) = 2/3 > (1/3)/sqrt 2: |T| never drops that low
    assert closed_loop_bandwidth(DelayedLoop(([2.0, 1.0], [1.0, 3.0]))) == math.inf
    # unstable (k tau = 1.8): no bandwidth, Ms infinite
    bad = DelayedLoop(([1.8], [1.0, 0.0]), 1.0)
    assert math.isnan(closed_loop_bandwidth(bad))
    ms, w = peak_sensitivity(bad)
    assert ms == math.inf and math.isnan(w)
    # marginal (k tau = pi/2): Ms infinite at the axis root 2i
    ms, w = peak_sensitivity(DelayedLoop(([2.0], [1.0, 0.0]), math.pi / 4))
    assert ms == math.inf and abs(w - 2.0) <= 1e-9
