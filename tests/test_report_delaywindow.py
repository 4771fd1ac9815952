"""The stable window of a model's own delay (``report.delaywindow``): where *this* model loses
stability, also when it is stable only in a window of delays (the loaded aileron: unstable at
tau0 = 0, stable for 8.64 ms < tau0 < 42.55 ms).

Truths computed here: the certified root count (``count_roots``, argument principle) bisected to
1e-7 on both ends of the window, and independently the exact frequency-domain margins of the loop
(upper end = tau0 + DM; lower end = tau0 - |PM|/wgc at the crossover with the negative phase
margin: a phase lead of |PM| there is a delay shorter by |PM|/wgc)."""
from __future__ import annotations

import math

import pytest

import delaystab as ds
from delaystab import cli, models
from delaystab.report.delaywindow import delay_window, window_text


def _count(model, tau0):
    c = ds.count_roots(model.linear_dde(tau0=tau0), 0.0)
    assert c.certified
    return int(c)


def _bisect(model, a, b, tol=1e-7):
    """The delay in (a, b) where the certified count changes, to a relative ``tol``."""
    ca, cb = _count(model, a), _count(model, b)
    assert ca != cb
    while b - a > tol * b:
        c = 0.5 * (a + b)
        if _count(model, c) == ca:
            a = c
        else:
            b = c
    return 0.5 * (a + b)


@pytest.fixture(scope="module")
def aileron():
    m = models.get("ehs", preset="aileron")
    return m, delay_window(m)


def test_aileron_window_both_ends_by_certified_counts(aileron):
    m, w = aileron
    assert w.stable_at_nominal and w.certified and w.lower_known
    assert w.mode == "position loop"
    lo_truth = _bisect(m, 0.005, 0.010)
    hi_truth = _bisect(m, 0.030, 0.050)
    assert w.lower == pytest.approx(lo_truth, rel=1e-6)
    assert w.value == pytest.approx(hi_truth, rel=1e-6)
    assert (_count(m, 0.0), _count(m, 0.5 * (lo_truth + hi_truth)), _count(m, 0.06)) == (2, 0, 2)
    assert w.intervals[0] == pytest.approx((lo_truth, hi_truth), rel=1e-6)


def test_aileron_window_against_the_exact_margins(aileron):
    """Second truth: the frequency domain. DM is the extra delay to the upper end; the crossover
    with PM < 0 gives the lower end (a delay |PM|/wgc shorter puts its root on the axis)."""
    m, w = aileron
    mg = ds.margins(m.loop())
    t0 = m.parameters["tau0"]
    assert mg.stable is True and mg.pm < 0
    assert w.value == pytest.approx(t0 + mg.dm, rel=1e-7)
    assert w.omega == pytest.approx(mg.wdm, rel=1e-7)
    assert w.lower == pytest.approx(t0 + math.radians(mg.pm) / mg.wgc, rel=1e-7)
    assert w.lower_omega == pytest.approx(mg.wgc, rel=1e-7)


def test_window_texts(aileron):
    _, w = aileron
    t = window_text(w, "τ0")
    assert "loses stability when τ0 reaches 42.55 ms (nominal 10 ms)" in t
    assert "position loop" in t and "119.8 rad/s" in t
    assert "unstable also below τ0 = 8.641 ms" in t and "a smaller delay destabilises it" in t
    short = window_text(w, "τ0", short=True)
    assert short.startswith("stable only for τ0 between 8.641 ms and 42.55 ms (nominal 10 ms)")
    assert window_text(w, ascii=True).isascii()


def test_bare_rod_is_stable_from_zero():
    w = delay_window(models.get("ehs", preset="bare"))
    assert w.stable_at_nominal and w.lower is None and w.lower_known and w.certified
    assert 1e3 * w.value == pytest.approx(83.46, abs=0.005)
    assert w.intervals == [(0.0, w.value)]


def test_unstable_nominal_stable_only_below():
    """k = 1000 1/s: unstable at 10 ms, stable only below 0.83 ms (proven counts 0 | 2)."""
    m = models.get("ehs", preset="bare", k=1000.0)
    w = delay_window(m)
    assert w.stable_at_nominal is False and w.certified
    assert (_count(m, w.value * (1 - 1e-6)), _count(m, w.value * (1 + 1e-6))) == (0, 2)
    assert _count(m, 0.01) == 2
    t = window_text(w, "τ0")
    assert t.startswith("UNSTABLE at the nominal 10 ms; stable only for τ0 below 0.8298 ms")


def test_unstable_nominal_window_above():
    """The aileron at tau0 = 5 ms: unstable there, stable only for a larger delay; no critical
    delay (the model does not *lose* stability on the way up from its nominal value)."""
    m = models.get("ehs", preset="aileron", tau0=0.005)
    w = delay_window(m)
    assert w.stable_at_nominal is False and w.value is None
    assert _count(m, 0.005) == 2
    assert "stable only for τ0 in 8.641 ms–42.55 ms" in window_text(w, "τ0")


def test_bad_delay_name_is_named():
    with pytest.raises(ValueError, match="name"):
        delay_window(models.get("ehs", preset="bare"), "nosuch")


def test_cli_roots_prints_the_window(capsys):
    code = cli.main(["roots", "ehs", "--preset", "aileron", "--n-roots", "4"])
    out = capsys.readouterr().out
    assert code == 0
    assert "critical delay: loses stability when tau0 reaches 42.55 ms" in out
    assert "unstable also below tau0 = 8.641 ms" in out
