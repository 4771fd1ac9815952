"""The sweep's batch kernel: batched det expansion, Newton and the certified batch count.

Truth: ``_linalg.det_expansion`` (bitwise), ``ds.count_roots`` (ball arithmetic), Lambert W closed
forms, eigenvalues of ODEs.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import lambertw

import delaystab as ds
from delaystab._linalg import det_expansion
from delaystab.sweep._batch import QPBatch, batchable
from delaystab.sweep._detbatch import det_expansion_batch


@pytest.mark.parametrize("n, m", [(1, 1), (3, 2), (5, 1), (4, 0), (2, 3)])
def test_det_expansion_batch_is_bitwise_det_expansion(rng, n, m):
    B = 6
    A0 = rng.normal(size=(n, n, B)) * 10.0 ** rng.integers(-3, 4, size=(n, n, B))
    As = rng.normal(size=(m, n, n, B))
    A0[0, -1, 2] = 0.0          # a structural zero in one sample only
    if m:
        As[0, 0, 0, 3] = 0.0
    C, R = det_expansion_batch(A0, As)
    for b in range(B):
        c, r = det_expansion(A0[..., b], As[..., b], bound=True)
        assert np.array_equal(c, C[..., b]) and np.array_equal(r, R[..., b])


def _random_systems(rng, n, m, count):
    out = []
    for _ in range(count):
        A0 = rng.normal(size=(n, n))
        delays = [(float(rng.uniform(0.1, 2.0)), rng.normal(size=(n, n))) for _ in range(m)]
        out.append(ds.LinearDDE(A0, delays))
    return out


@pytest.mark.parametrize("n, m", [(1, 1), (2, 2), (3, 1), (4, 2)])
def test_count_right_equals_ball_count(rng, n, m):
    systems = _random_systems(rng, n, m, 12)
    qb = QPBatch.from_systems(systems)
    for gamma in (0.0, -0.6, 0.4):
        cnt, steps = qb.count_right(np.full(len(systems), gamma))
        truth = np.array([int(ds.count_roots(s, re_min=gamma)) for s in systems])
        assert np.all(cnt >= 0), "a line clear of roots must be decided"
        assert np.array_equal(cnt, truth)
        assert steps.max() < 2000


def test_count_right_on_a_root_is_undecided_never_wrong():
    # x' = -x - 2 x(t - 1): a line through the rightmost root's real part
    dde = ds.LinearDDE([[-1.0]], [(1.0, [[-2.0]])])
    r = ds.spectrum(dde).roots[0].real
    qb = QPBatch.from_systems([dde] * 4)
    cnt, _ = qb.count_right(np.array([r, r + 1e-9, r - 1e-6, r - 1e-12]))
    truth = [None, int(ds.count_roots(dde, re_min=r + 1e-9)),
             int(ds.count_roots(dde, re_min=r - 1e-6)), None]
    assert cnt[0] == -1
    for c, t in zip(cnt[1:3], truth[1:3]):
        assert c == -1 or c == t
    assert cnt[3] in (-1, 2)


def test_count_right_ode_and_quasipolynomial(rng):
    odes = [ds.LinearDDE(rng.normal(size=(4, 4))) for _ in range(6)]
    cnt, _ = QPBatch.from_systems(odes).count_right(np.zeros(6))
    assert list(cnt) == [int(np.sum(np.linalg.eigvals(s.A0).real > 0)) for s in odes]
    # s + k e^{-s tau}: unstable pair iff k tau > pi/2, a second pair beyond 5 pi/2 (Prop. 2)
    k = 17.8
    taus = np.array([0.05, 0.08, 0.0883, 0.0882, 0.12, 0.45])
    qps = [ds.QuasiPolynomial([(0.0, [1.0, 0.0]), (t, [k])]) for t in taus]
    cnt, _ = QPBatch.from_quasipolynomials(qps).count_right(np.zeros(len(taus)))
    truth = 2 * ((k * taus > np.pi / 2).astype(int) + (k * taus > 5 * np.pi / 2))
    assert np.array_equal(cnt, truth)


def test_newton_converges_to_lambert_w_roots():
    k, taus = 17.8, np.linspace(0.02, 0.2, 7)
    qps = [ds.QuasiPolynomial([(0.0, [1.0, 0.0]), (t, [k])]) for t in taus]
    qb = QPBatch.from_quasipolynomials(qps)
    exact = np.array([lambertw(-k * t, 0) / t for t in taus])
    lam, ok = qb.newton(exact * (1 + 0.05 + 0.03j), np.arange(len(taus)))
    assert ok.all()
    assert np.max(np.abs(lam - exact) / np.abs(exact)) < 1e-13


def test_batch_limits():
    from delaystab._checks import MAX_EXPANSION_STATES
    assert batchable(5, 1) and batchable(1, 8)
    assert not batchable(MAX_EXPANSION_STATES + 1, 1) and not batchable(60, 1)
    assert not batchable(8, 6)        # 9^7 coefficients per tensor, C(8, 4) tensors


def test_not_retarded_refused():
    with pytest.raises(ValueError, match="retarded"):
        QPBatch(np.array([[[1.0], [0.0]], [[1.0], [0.0]]]), np.zeros((2, 2, 1)),
                np.array([[0.0], [1.0]]))
