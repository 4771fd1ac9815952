"""Clusters are listed at their centroid, which is well-conditioned even where the members are not.

Truth: Lambert W at 40 digits (x' = -k x(t - tau): roots W_k(-k tau) / tau) and, for a matrix
system, mpmath Newton from offset starts.
"""
import math

import mpmath as mp
import numpy as np
import pytest

import delaystab as ds

mp.mp.dps = 40


@pytest.mark.parametrize("N", [None, 10, 14, 18, 22])
def test_double_root_at_k_one_over_e_listed_at_its_centroid(N):
    # x' = -k x(t - 1) at k = fl(1/e): the double root s = -1 splits by ~1e-8 (rounding of k);
    # before, the listed value moved by 2e-9 .. 9e-9 with the collocation degree
    k = 1 / math.e
    sp = ds.spectrum(ds.LinearDDE([[0.0]], [(1.0, [[-k]])]), N=N)
    assert sp.certified
    pair = [complex(mp.lambertw(-mp.mpf(k), b)) for b in (0, -1)]
    centroid = 0.5 * (pair[0] + pair[1])
    top = sp.roots[:2]
    if sp.clusters:
        assert np.all(np.abs(top - centroid) <= 1e-12)
    for t in pair:                              # the bound covers each member
        d = np.abs(top - t)
        assert np.min(d) <= sp.error_bounds[int(np.argmin(d))]
    assert abs(sp.abscissa - max(t.real for t in pair)) <= max(sp.error_bounds[:2])


def test_two_identical_loops_give_exact_double_roots_at_the_centroid():
    # diag(-2, -2): every root of s + 2 e^{-s} = 0 twice (an exact double root of det Delta)
    sp = ds.spectrum(ds.LinearDDE(np.zeros((2, 2)), [(1.0, np.diag([-2.0, -2.0]))]), n_roots=8)
    assert sp.certified
    truth = [complex(mp.lambertw(mp.mpf(-2), b)) for b in (0, -1, 1, -2)]
    for t in truth:
        d = np.abs(sp.roots - t)
        assert np.sum(d <= 1e-12 * abs(t)) == 2, (t, sp.roots)
