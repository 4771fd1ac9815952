"""DDELoop: open loops whose plant has internal delays (ehs-valve-delay, ehs-two-delays)."""
import json
import math

import control
import numpy as np
import pytest

import delaystab as ds
from delaystab import models
from delaystab.frequency import DDELoop, DelayedLoop, bode, margins, nyquist, pade_margins
from delaystab.spectrum import spectrum

DDE_MODELS = ["ehs-valve-delay", "ehs-two-delays"]
KEYS = ("gm", "pm", "wpc", "wgc", "dm", "wdm", "sm")


def _rel(a, b):
    if math.isinf(a) and math.isinf(b):
        return 0.0
    return abs(a - b) / max(abs(b), 1e-300)


# -- (1) two independent code paths agree ---------------------------------------------------------
@pytest.mark.parametrize("G,tau", [
    (control.tf([25.0], [1.0, 10.0, 10.0, 10.0]), 0.1),
    (control.tf([2.0, 1.0], [1.0, 3.0, 2.0, 0.0]), 0.25),   # integrator: indented contour
    (control.tf([3.0], [1.0, -0.5]), 0.2),                  # open-loop unstable, P = 1
])
def test_output_delay_matches_delayed_loop(G, tau):
    dl = DelayedLoop(G, tau)
    L = DDELoop.from_delayed_loop(dl)
    assert L.n_unstable_poles == dl.n_unstable_poles
    m1, m2 = margins(dl), margins(L)
    for k in KEYS:
        assert _rel(getattr(m2, k), getattr(m1, k)) <= 1e-10, k
    assert (m2.N, m2.P, m2.Z, m2.stable) == (m1.N, m1.P, m1.Z, m1.stable)
    np.testing.assert_allclose(m2.gain_crossovers.omega, m1.gain_crossovers.omega, rtol=1e-10)
    n = min(len(m1.phase_crossovers), len(m2.phase_crossovers))
    assert n >= 1
    np.testing.assert_allclose(m2.phase_crossovers.omega[:n], m1.phase_crossovers.omega[:n], rtol=1e-10)
    assert m2.certified is False and m1.certified is True
    assert any("NOT certified" in s for s in m2.notes)
    w = np.geomspace(1e-2, 1e2, 50)
    np.testing.assert_allclose(L.frequency_response(w), dl.frequency_response(w), rtol=1e-12)
    np.testing.assert_allclose(L.phase(w), dl.phase(w), atol=1e-10)


def test_internal_delay_cascade_matches_delayed_loop():
    """x2' = -x2 + u, x1' = x2(t - tau), y = k x1: L = k e^{-s tau}/(s (s + 1)) with the delay inside."""
    k, tau = 0.8, 0.3
    L = DDELoop([[0, 0], [0, -1.0]], [(tau, [[0, 1.0], [0, 0]])], [0, 1.0], [k, 0])
    dl = DelayedLoop(control.tf([k], [1, 1, 0]), tau)
    m1, m2 = margins(dl), margins(L)
    for key in KEYS:
        assert _rel(getattr(m2, key), getattr(m1, key)) <= 1e-10, key
    assert m2.Z == m1.Z == 0
    w = np.geomspace(1e-2, 1e2, 400)
    np.testing.assert_allclose(bode(L, omega=w, with_margins=False).phase,
                               bode(dl, omega=w, with_margins=False).phase, atol=1e-8)


# -- (2) the hydraulic models with the delay in the spool equation --------------------------------
@pytest.fixture(scope="module", params=DDE_MODELS)
def model(request):
    return models.get(request.param, preset="bare")


def test_model_loop_is_ddeloop_and_closes_exactly(model):
    L = model.loop()
    assert isinstance(L, DDELoop) and not model.loop_form
    dde = model.linear_dde()
    cl = L.closed_loop_dde()
    assert np.array_equal(cl.taus, dde.taus)
    scale = max(np.abs(A).max() for A in dde.matrices)
    for A, B in zip(cl.matrices, dde.matrices):
        assert np.max(np.abs(A - B)) <= 1e-14 * scale
    r1 = spectrum(cl, n_roots=8).roots
    r2 = spectrum(dde, n_roots=8).roots
    assert np.max(np.abs(r1 - r2) / np.abs(r2)) <= 1e-10
    # the loop gain enters through kA: L is linear in k
    k0 = model.parameters["k"]
    w = np.array([3.0, 40.0, 700.0])
    np.testing.assert_allclose(model.loop(k=2.5 * k0).frequency_response(w),
                               2.5 * L.frequency_response(w), rtol=1e-10)
    assert json.dumps(L.to_dict())


def test_gain_margin_puts_a_root_on_the_axis(model):
    m = margins(model.loop())
    assert m.stable is True and m.Z == 0 and m.P == 0
    assert np.isfinite(m.gm) and m.gm > 1
    k0 = model.parameters["k"]
    roots = spectrum(model.linear_dde(k=k0 * m.gm), n_roots=4).roots
    j = int(np.argmin(np.abs(roots - 1j * m.wpc)))
    assert abs(roots[j] - 1j * m.wpc) <= 1e-8 * m.wpc
    # and the delay margin: extra loop delay dm at the break point puts a root at i wdm
    L = model.loop().with_delay(m.dm)
    r = spectrum(L.closed_loop_dde(), n_roots=4).roots
    j = int(np.argmin(np.abs(r - 1j * m.wdm)))
    assert abs(r[j] - 1j * m.wdm) <= 1e-8 * m.wdm


@pytest.mark.parametrize("ref,factor", [("k0", 0.2), ("k0", 1.0), ("gm", 0.8), ("gm", 1.6), ("gm", 3.0)])
def test_nyquist_Z_equals_certified_count(model, ref, factor):
    """k = factor * k0, or factor * k0 * gm (beyond the gain margin: unstable)."""
    k0 = model.parameters["k"]
    gm = margins(model.loop()).gm
    k = k0 * factor * (gm if ref == "gm" else 1.0)
    ny = nyquist(model.loop(k=k))
    dde = model.linear_dde(k=k)
    assert abs(spectrum(dde, n_roots=2).abscissa) > 1e-3   # away from the boundary
    cnt = ds.count_roots(dde)
    assert cnt.certified
    assert not ny.on_boundary
    assert ny.Z == int(cnt)
    assert ny.stable == (int(cnt) == 0)
    assert ny.certified is False and ny.notes


def test_bode_and_pade_margins_for_dde_model(model):
    L = model.loop()
    b = bode(L, orders=(1, 3))
    ph = L.phase(b.omega)                                  # continuous phase (rad)
    np.testing.assert_allclose(np.radians(b.phase), ph, atol=1e-9)
    w = np.linspace(b.omega[0], b.omega[-1], 20001)
    assert np.all(np.abs(np.diff(L.phase(w))) < 0.5)
    assert set(b.pade) == {1, 3}
    pm = pade_margins(L, orders=(1, 2, 3))
    errs = [pm.row(n).gm_rel_error for n in (1, 2, 3)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-4   # control.stability_margins on the 11-state Pade loop limits this
    assert pm.exact_stable and pm.exact_stable_spectrum
    assert json.dumps(pm.to_dict())


# -- (3) bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize("args,kw,exc,msg", [
    (([[1.0, 2.0]], (), [1.0], [1.0]), {}, ValueError, "square"),
    ((np.eye(2), (), [1.0, 0.0, 0.0], [1.0, 0.0]), {}, ValueError, "b must have 2 entries"),
    ((np.eye(2), (), [1.0, 0.0], [1.0]), {}, ValueError, "c must have 2 entries"),
    ((np.eye(2), [(0.1, np.eye(3))], [1.0, 0.0], [1.0, 0.0]), {}, ValueError, "must have one size"),
    ((np.eye(2), [(-0.1, np.eye(2))], [1.0, 0.0], [1.0, 0.0]), {}, ValueError, ">= 0"),
    ((np.eye(2), (), [1.0, 0.0], [1.0, 0.0]), {"tau": -0.1}, ValueError, "tau must be >= 0"),
    ((np.eye(2), (), [1.0, 0.0], [1.0, 0.0]), {"tau": "x"}, TypeError, "tau"),
    ((np.eye(2), [0.1], [1.0, 0.0], [1.0, 0.0]), {}, TypeError, "pair"),
    ((np.eye(2), (), None, [1.0, 0.0]), {}, TypeError, "b must be a real vector"),
    ((np.eye(2), (), [1.0, np.nan], [1.0, 0.0]), {}, ValueError, "NaN"),
    (([[1j, 0], [0, 1]], (), [1.0, 0.0], [1.0, 0.0]), {}, TypeError, "real"),
    ((np.eye(2), (), [0.0, 0.0], [1.0, 0.0]), {}, ValueError, "identically zero"),
    (("A", (), [1.0], [1.0]), {}, TypeError, "A0"),
])
def test_bad_input(args, kw, exc, msg):
    with pytest.raises(exc, match=msg):
        DDELoop(*args, **kw)


def test_neutral_closed_loop_refused():
    L = DDELoop(-np.eye(1), (), [1.0], [1.0], d=0.5, tau=0.1)
    with pytest.raises(ValueError, match="neutral"):
        L.closed_loop_dde()
    with pytest.raises(ValueError, match="neutral"):
        nyquist(DDELoop(-np.eye(1), (), [1.0], [1.0], d=1.5, tau=0.1))


def test_open_loop_rational_still_refused():
    with pytest.raises(NotImplementedError, match="not of loop form"):
        models.get("ehs-valve-delay").open_loop_rational()
