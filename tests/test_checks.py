"""Bad arguments of the core API (issue 14): TypeError/ValueError naming the argument and the
allowed range, refused before any work, nothing printed."""
import time

import numpy as np
import pytest

import delaystab as ds
from delaystab import _checks

SYS = ds.LinearDDE([[0.0]], [(1.0, [[-1.0]])])


@pytest.mark.parametrize("kw, exc, words", [
    (dict(re_min="0"), TypeError, ["re_min"]),
    (dict(max_N=None), TypeError, ["max_N"]),
    (dict(max_N=0), ValueError, ["max_N", "[2, 600]"]),
    (dict(certify="no"), TypeError, ["certify", "True or False"]),
    (dict(n_roots=True), TypeError, ["n_roots"]),
    (dict(n_roots=0), ValueError, ["n_roots", "[1,"]),
    (dict(tol=0.0), ValueError, ["tol"]),
    (dict(N=1), ValueError, ["N", "[2, 600]"]),
    (dict(N=12.5), TypeError, ["N"]),
    (dict(n_roots=3, re_min=0.0), ValueError, ["n_roots", "re_min"]),
    (dict(re_min=float("nan")), ValueError, ["re_min", "finite"]),
    (dict(max_evaluations=0), ValueError, ["max_evaluations"]),
])
def test_spectrum_arguments(kw, exc, words):
    with pytest.raises(exc) as ei:
        ds.spectrum(SYS, **kw)
    for w in words:
        assert w in str(ei.value)


@pytest.mark.parametrize("kw, exc, words", [
    (dict(max_evaluations=-1), ValueError, ["max_evaluations", ">= 1"]),
    (dict(max_evaluations=1.5), TypeError, ["max_evaluations"]),
    (dict(re_min="0"), TypeError, ["re_min"]),
    (dict(re_min=float("inf")), ValueError, ["re_min"]),
    (dict(radius=-1.0), ValueError, ["radius"]),
    (dict(delta=0.0), ValueError, ["delta"]),
    (dict(method="fast"), ValueError, ["method", "'auto'"]),
])
def test_count_roots_arguments(kw, exc, words):
    with pytest.raises(exc) as ei:
        ds.count_roots(SYS, **kw)
    for w in words:
        assert w in str(ei.value)


@pytest.mark.parametrize("build, exc, words", [
    (lambda: ds.LinearDDE([[0.0]], [("1", [[-1.0]])]), TypeError, ["delays[0] tau"]),
    (lambda: ds.LinearDDE([[0.0]], [(True, [[-1.0]])]), TypeError, ["delays[0] tau"]),
    (lambda: ds.LinearDDE([[0.0]], [(-1.0, [[-1.0]])]), ValueError, ["delays[0] tau", "> 0"]),
    (lambda: ds.LinearDDE([[0.0]], [(1e-320, [[-1.0]])]), ValueError, ["delays[0] tau"]),
    (lambda: ds.LinearDDE(np.eye(3), state_names="abc"), TypeError, ["state_names"]),
    (lambda: ds.LinearDDE(np.eye(2), state_names=["x", "x"]), ValueError, ["state_names", "'x'"]),
    (lambda: ds.LinearDDE(np.eye(2), state_names=["x"]), ValueError, ["state_names"]),
    (lambda: ds.LinearDDE([[1.0, 2.0], [3.0]]), ValueError, ["A0"]),
    (lambda: ds.LinearDDE([[None]]), TypeError, ["A0"]),
    (lambda: ds.LinearDDE([[1j]]), TypeError, ["A0", "real"]),
    (lambda: ds.LinearDDE([[np.nan]]), ValueError, ["A0", "NaN"]),
    (lambda: ds.LinearDDE(np.zeros((2, 3))), ValueError, ["A0", "square"]),
    (lambda: ds.LinearDDE(np.eye(2), [(1.0, np.eye(3))]), ValueError, ["delays[0] matrix"]),
    (lambda: ds.LinearDDE("A0"), TypeError, ["A0"]),
    (lambda: ds.LinearDDE(np.eye(_checks.MAX_STATES + 1)), ValueError, ["MAX_STATES"]),
    (lambda: ds.QuasiPolynomial([(None, [1, 0])]), TypeError, ["terms[0] delay"]),
    (lambda: ds.QuasiPolynomial([(-1.0, [1, 0])]), ValueError, ["terms[0] delay"]),
    (lambda: ds.QuasiPolynomial([]), ValueError, ["terms"]),
])
def test_system_construction(build, exc, words):
    with pytest.raises(exc) as ei:
        build()
    for w in words:
        assert w in str(ei.value)


def test_as_dde_names_the_argument():
    from delaystab.systems import as_dde
    with pytest.raises(TypeError, match="plant must be a LinearDDE"):
        as_dde(3.0, "plant")
    with pytest.raises(TypeError, match="system"):
        ds.spectrum("ehs")
    qp = ds.QuasiPolynomial([(0.0, [1.0, 0.0]), (1.0, [2.0])])
    assert as_dde(qp).n == 1 and as_dde(SYS) is SYS


def test_big_requests_refused_quickly_and_cleanly(capfd):
    rng = np.random.default_rng(0)
    ten = ds.LinearDDE(rng.standard_normal((10, 10)), [(1.0, rng.standard_normal((10, 10)))])
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="MAX_COLLOCATION_SIZE"):
        ds.spectrum(ten, N=600)                       # a 6010-wide eigenproblem: refused
    forty = ds.LinearDDE(rng.standard_normal((40, 40)), [(1.0, rng.standard_normal((40, 40)))])
    with pytest.raises(ValueError, match="MAX_EXPANSION_STATES"):
        forty.quasipolynomial()                       # 2^40 subsets: refused, no segfault
    assert time.perf_counter() - t0 < 5.0
    out, _ = capfd.readouterr()
    assert out == ""


def test_collocation_guards():
    from delaystab import collocation
    with pytest.raises(ValueError, match="MAX_COLLOCATION_SIZE"):
        collocation.generator_matrix(ds.LinearDDE(np.eye(30), [(1.0, np.eye(30))]), 100)
    assert collocation.max_degree(5) == min(collocation.N_MAX, _checks.MAX_COLLOCATION_SIZE // 5 - 1)
    with pytest.raises(ValueError, match="overflows"):
        collocation.generator_matrix(ds.LinearDDE([[0.0]], [(1e-306, [[-1.0]])]), 600)


def test_checks_helpers():
    assert _checks.complex_number(1, "c") == 1 + 0j
    with pytest.raises(TypeError, match="c must be a complex number"):
        _checks.complex_number("1", "c")
    with pytest.raises(ValueError, match="finite"):
        _checks.complex_number(complex(1, float("inf")), "c")
    with pytest.raises(TypeError):
        _checks.complex_number(np.ones(2), "c")
