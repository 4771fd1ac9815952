"""Margins of the paper's models at their default presets (aileron; seal for ehs-two-delays) and of
the loaded EHS with velocity feedback, against truths computed here: the certified root count of
the model's own linear_dde, a dense evaluation of L(i w) from the model's matrices (gain and phase
crossovers by brentq), and the model re-linearised at tau0 + DM (a root on the imaginary axis)."""
import functools

import numpy as np
import pytest
from scipy.optimize import brentq

import delaystab as ds
from delaystab import models
from delaystab.systems import LinearDDE

UNSTABLE_AT_DEFAULT = {"mhs", "ehs-valve-delay"}


def dense_response(model, **ov):
    """L(i w) from the model's matrices: C (iwI - A)^-1 B e^{-iw tau0}, or for a plant with internal
    delays c^T (iwI - A0 - sum Aj e^{-iw tau_j})^-1 b_u (no code of delaystab.frequency)."""
    if model.loop_form:
        G = model.open_loop_rational(**ov)
        A, B, C = (np.asarray(X, float) for X in (G.A, G.B, G.C))
        tau, delays = model.resolve(**ov)["tau0"], ()
    else:
        A, delays, B, C = model.open_loop_dde(**ov)
        B, C, tau = B[:, None], C[None, :], 0.0
    n = A.shape[0]

    def L(w):
        w = np.asarray(w, float)[..., None, None]
        M = 1j * w * np.eye(n) - A - sum(Aj * np.exp(-1j * w * t) for t, Aj in delays)
        v = (C @ np.linalg.solve(M, np.broadcast_to(B, M.shape[:-1] + (1,))))[..., 0, 0]
        return v * np.exp(-1j * w[..., 0, 0] * tau)
    return L


def crossings(L, f, lo=1e-2, hi=2e4, n=20000):
    w = np.geomspace(lo, hi, n)
    v = f(L(w))
    i = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
    return [brentq(lambda x: f(L(x)), w[j], w[j + 1], xtol=1e-13, rtol=1e-14) for j in i]


def dense_delay_margin(L):
    """min over gain crossovers of (arg L + pi mod 2 pi)/w, and its frequency."""
    out = [((np.angle(L(w)) + np.pi) % (2 * np.pi) / w, w) for w in crossings(L, lambda z: abs(z) - 1.0)]
    return min(out)


def axis_root_error(dde, w):
    roots = ds.spectrum(dde, n_roots=6).roots
    return float(np.min(np.abs(roots - 1j * w))) / w


def delayed_closed_loop(model, extra, **ov):
    """The closed loop with the loop delay increased by ``extra``: the model's tau0 for loop-form
    models; for a plant with internal delays, the controller u = -y moved to u(t) = -y(t - extra)."""
    if model.loop_form:
        return model.linear_dde(tau0=model.resolve(**ov)["tau0"] + extra, **ov)
    A0, delays, bu, c = model.open_loop_dde(**ov)
    return LinearDDE(A0, list(delays) + [(extra, -np.outer(bu, c))])


@functools.lru_cache(maxsize=None)
def at_default(name):
    m = models.get(name)
    return m, ds.margins(m)


@pytest.mark.parametrize("name", models.names())
def test_verdict_equals_certified_count_at_the_default_preset(name):
    model, mg = at_default(name)
    cnt = ds.count_roots(model.linear_dde())
    assert cnt.certified
    assert mg.stable == (int(cnt) == 0) == (model.name not in UNSTABLE_AT_DEFAULT)
    assert mg.Z == int(cnt)
    if not mg.stable:
        assert mg.dm == 0.0


@pytest.mark.parametrize("name", [n for n in models.names() if n not in UNSTABLE_AT_DEFAULT])
def test_delay_margin_puts_a_root_on_the_axis_at_the_default_preset(name):
    model, mg = at_default(name)
    assert mg.stable
    dm, wdm = dense_delay_margin(dense_response(model))
    assert abs(mg.dm - dm) <= 1e-9 * dm and abs(mg.wdm - wdm) <= 1e-9 * wdm
    assert axis_root_error(delayed_closed_loop(model, mg.dm), mg.wdm) <= 1e-8
    if model.name == "ehs":   # the aileron EHS: the resonance crossover sets the margin
        assert round(mg.dm, 5) == 0.03255 and round(mg.wdm, 1) == 119.8


def test_loaded_ehs_with_velocity_feedback_factors_and_has_right_margins():
    """Was 'could not factor the state-space G' (a spurious zero at -6.9e18 from QZ)."""
    ov = dict(preset="aileron", kA=0.00382, kv=1.1e-4)
    model = models.get("ehs-control-delay", **ov)
    mg = ds.margins(model)
    cnt = ds.count_roots(model.linear_dde())
    assert cnt.certified and int(cnt) == 0 and mg.stable and mg.Z == 0
    L = dense_response(model)
    dm, wdm = dense_delay_margin(L)
    assert abs(mg.dm - dm) <= 1e-9 * dm and abs(mg.wdm - wdm) <= 1e-9 * wdm
    assert axis_root_error(delayed_closed_loop(model, mg.dm), mg.wdm) <= 1e-8
    # gain margin: the phase crossover with the smallest 1/|L|; kA * gm puts a root at i wpc
    wpc = [w for w in crossings(L, lambda z: z.imag, hi=3e3) if L(w).real < 0]
    gm, w_gm = min((1.0 / abs(L(w)), w) for w in wpc)
    assert abs(mg.gm - gm) <= 1e-9 * gm and abs(mg.wpc - w_gm) <= 1e-9 * w_gm
    # kA (an alias of the loop gain k = kA kT-scaled) scales the whole controller C0, kv included
    higher = models.get("ehs-control-delay", preset="aileron", kA=0.00382 * mg.gm, kv=1.1e-4)
    np.testing.assert_allclose(dense_response(higher)([5.0, 50.0]), mg.gm * L([5.0, 50.0]), rtol=1e-12)
    assert axis_root_error(higher.linear_dde(), mg.wpc) <= 1e-8


def test_stiff_loop_factors_and_has_right_margins():
    """The aileron MHS with the mass 1e-6 of its own (as primary_equivalent's tau_pn uses): poles
    from -0.135 to -2.25e6 1/s; unbalanced, G beyond the fastest pole lost 6 digits and the
    factoring failed.  Truth: dense L(iw) from the model's matrices, count_roots of its linear_dde."""
    base = models.get("mhs")
    model = models.get("mhs", m=base.resolve()["m"] * 1e-6)
    assert np.max(np.abs(model.open_loop_rational().poles())) > 1e6
    mg = ds.margins(model)
    cnt = ds.count_roots(model.linear_dde())
    assert cnt.certified and mg.Z == int(cnt) and mg.stable == (int(cnt) == 0)
    L = dense_response(model)
    w_gc = crossings(L, lambda z: abs(z) - 1.0)
    np.testing.assert_allclose(mg.gain_crossovers.omega, w_gc, rtol=1e-9)


@pytest.mark.parametrize("exponents", [(0, 0, 0, 0), (-3, -1, 1, 3), (0, 4, 8, 12), (-12, -4, 4, 12)])
def test_badly_scaled_realisation_has_the_transfer_function_margins(exponents):
    """A dense realisation (rotated companion form) under diagonal similarities up to 1e24 apart:
    QZ returns spurious finite zeros (1.9e8, -5e12, ...) that must not enter the factored form.
    Truth: the margins of the transfer function itself."""
    import control
    num, den = [300.0, 3000.0], [1.0, 14.0, 420.0, 900.0, 100.0]
    A, B, C, D = (np.asarray(X, float) for X in control.ssdata(control.tf2ss(num, den)))
    Q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((4, 4)))
    T = np.diag(10.0 ** np.array(exponents, float))
    Ti = np.diag(1.0 / np.diag(T))
    bad = control.ss(Ti @ Q.T @ A @ Q @ T, Ti @ Q.T @ B, C @ Q @ T, D)
    a = ds.margins(ds.DelayedLoop(bad, 0.01))
    b = ds.margins(ds.DelayedLoop((num, den), 0.01))
    assert a.stable == b.stable and np.isfinite(b.dm)
    for x, y in ((a.gm, b.gm), (a.wpc, b.wpc), (a.pm, b.pm), (a.dm, b.dm), (a.wgc, b.wgc)):
        assert abs(x - y) <= 1e-8 * abs(y)
