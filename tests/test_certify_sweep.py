"""No wrong certified answer on random hard systems (issue 11).

Families with truths computed here (Lambert W at 40 digits, mpmath eigenvalues):
near-double roots (decoupled loops with gains k (1 -+ eps), eps = 1e-4 .. 1e-12), exact double
and higher roots (repeated loops, multiplicity up to 6; Jordan blocks), roots on the axis
(k tau = pi/2, a = -b: a root at 0), delay-free systems, long delays (tau |b| up to 1e3), and
generic scalar loops.  A certified answer must be right:

* listing certified: every true root right of gamma lies within the proven bound of a listed
  root, and the multiplicities add up;
* stability certified: n_unstable <= true count of Re s > 0 <= n_unstable + n_undecided, and
  ``stable`` only when no true root has Re s >= 0;
* count_roots certified: count <= true count right of re_min <= count + on_boundary.

A proven cluster (``Spectrum.clusters``) must hold exactly its count of true roots.

70 systems (10 of each family) always; DELAYSTAB_SWEEP=1050 (or any number) for the full sweep
(about 0.3 s per system on a loaded machine; run for the 0.2 release: 1050 systems, 0 wrong).
"""
import math
import os

import mpmath as mp
import numpy as np
import pytest

import delaystab as ds

N_SYSTEMS = int(os.environ.get("DELAYSTAB_SWEEP", "70"))
mp.mp.dps = 40


def scalar_roots(a, b, tau, re_min):
    """All roots of s = a + b e^{-s tau} with Re s > re_min (Lambert W branches outwards; their
    real parts decrease with the branch distance)."""
    a, b, tau = mp.mpf(a), mp.mpf(b), mp.mpf(tau)
    if b == 0:
        return [a]
    z = b * tau * mp.exp(-a * tau)
    out = []
    for k in range(0, 100000):
        vals = [a + mp.lambertw(z, kk) / tau for kk in (k, -k - 1)]
        if max(float(mp.re(v)) for v in vals) < re_min - 1e-6 and k > 1:
            break
        out += vals
    # W_0 and W_-1 coincide at the branch point; Lambert's branches are otherwise distinct
    return out


def family(rng, kind):
    """(system, truth roots as mpc with multiplicity, description)."""
    if kind == "near-double":
        eps = 10.0 ** -rng.integers(4, 13)
        k = rng.uniform(0.5, 3.0)
        tau = rng.uniform(0.3, 2.0)
        k1, k2 = k * (1 - eps), k * (1 + eps)
        sys = ds.LinearDDE(np.zeros((2, 2)), [(tau, np.diag([-k1, -k2]))])
        return sys, [(0.0, -k1, tau), (0.0, -k2, tau)], f"near-double eps={eps:g} k={k:.3g}"
    if kind == "repeated":
        m = int(rng.integers(2, 7))
        k = rng.uniform(0.5, 4.0)
        a = rng.uniform(-1.0, 0.5)
        return (ds.LinearDDE(a * np.eye(m), [(1.0, -k * np.eye(m))]),
                [(a, -k, 1.0)] * m, f"{m}-fold a={a:.3g} k={k:.3g}")
    if kind == "axis":
        k = rng.uniform(0.5, 3.0)
        if rng.random() < 0.5:
            tau = (math.pi / 2) / k                    # a pair within rounding of +- i k
            return ds.LinearDDE([[0.0]], [(tau, [[-k]])]), [(0.0, -k, tau)], f"k tau=pi/2 k={k:.3g}"
        a = rng.uniform(-2.0, 2.0)                     # s = a - a e^{-s}: a root at 0 exactly
        return ds.LinearDDE([[a]], [(1.0, [[-a]])]), [(a, -a, 1.0)], f"root at 0, a={a:.3g}"
    if kind == "branch-point":
        tau = rng.uniform(0.5, 2.0)
        a = rng.uniform(-1.0, 1.0)
        b = -math.exp(a * tau - 1.0) / tau             # b tau e^{-a tau} = -1/e: double root
        return ds.LinearDDE([[a]], [(tau, [[b]])]), [(a, b, tau)], "branch point"
    if kind == "long-delay":
        tau = 10.0 ** rng.uniform(1, 3)
        b = -rng.uniform(0.2, 1.0)
        a = rng.uniform(-0.5, 0.3) * abs(b)
        return ds.LinearDDE([[a]], [(tau, [[b]])]), [(a, b, tau)], f"long delay tau={tau:.3g}"
    if kind == "ode":
        n = int(rng.integers(1, 6))
        A = rng.standard_normal((n, n))
        if rng.random() < 0.3:                         # a Jordan block: an exact double root
            A = np.zeros((n, n)) + np.diag(np.full(n, -0.5)) + np.diag(np.ones(n - 1), 1) \
                if n > 1 else A
        return ds.LinearDDE(A), ("eig", A), f"ode n={n}"
    a, b, tau = rng.uniform(-3, 1), rng.uniform(-4, 4), rng.uniform(0.1, 3.0)
    return ds.LinearDDE([[a]], [(tau, [[b]])]), [(a, b, tau)], "scalar"


def truth_roots(spec, re_min):
    if isinstance(spec, tuple) and spec[0] == "eig":
        ev = mp.eig(mp.matrix(spec[1].tolist()), left=False, right=False)
        return list(ev[0] if isinstance(ev, tuple) else ev)   # (1x1: mpmath returns a tuple)
    out = []
    for a, b, tau in spec:
        out += scalar_roots(a, b, tau, re_min)
    return out


KINDS = ["near-double", "repeated", "axis", "branch-point", "long-delay", "ode", "scalar"]


def check_one(seed):
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    sys, spec, what = family(rng, kind)
    sp = ds.spectrum(sys)
    # the truth is needed right of gamma (a certified listing) and right of 0 (stability)
    gmin = min(sp.gamma if (sp.certified and math.isfinite(sp.gamma)) else 0.0, 0.0) - 1e-9
    roots = truth_roots(spec, gmin)
    re = np.array([float(mp.re(r)) for r in roots])
    where = f"seed {seed} ({what}): {sp!r} {sp.message}"
    if sp.certified:
        right = [r for r in roots if float(mp.re(r)) > sp.gamma]
        assert len(right) == len(sp.roots[sp.roots.real > sp.gamma]), where
        for t in right:
            d = np.abs(sp.roots - complex(t))
            assert np.any(d <= sp.error_bounds), (where, complex(t))
    for cl in sp.clusters:
        if not cl.certified:
            continue
        # a proven cluster holds exactly its count of true roots (the symmetric box of a real
        # cluster its conjugates too); members lie in the box
        x0, x1, y0, y1 = cl.box
        inside = sum(1 for r in roots if x0 <= float(mp.re(r)) <= x1 and (
            y0 <= float(mp.im(r)) <= y1 or (cl.symmetric and y0 <= -float(mp.im(r)) <= y1)))
        if cl.box[0] > gmin:
            assert inside == cl.count, (where, cl, inside)
    if sp.stability_certified:
        n_true = int(np.count_nonzero(re > 0))
        assert sp.n_unstable <= n_true <= sp.n_unstable + sp.n_undecided, (where, n_true)
        if sp.stable:
            assert np.all(re < 0), where
    c = ds.count_roots(sys, 0.0)
    if c.certified:
        n_true = int(np.count_nonzero(re > 0))
        n_band = int(np.count_nonzero(np.abs(re) <= c.delta)) if c.on_boundary else 0
        assert int(c) <= n_true <= int(c) + c.on_boundary, (where, repr(c), n_true, n_band)
    return kind, sp.certified, sp.stability_certified


def test_sweep_no_wrong_certified_answer():
    stats = {}
    for seed in range(N_SYSTEMS):
        kind, cert, stab = check_one(seed)
        s = stats.setdefault(kind, [0, 0, 0])
        s[0] += 1
        s[1] += cert
        s[2] += stab
    # the certificate must also be useful: most answers certified
    total = sum(s[0] for s in stats.values())
    certified = sum(s[2] for s in stats.values())
    assert certified >= 0.9 * total, stats
