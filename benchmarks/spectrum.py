"""Benchmark: the certified default spectrum against the uncertified peers, on published cases.

    python benchmarks/spectrum.py [--repeat R] [--quick] [--n-roots K] [--cases a,b,...]

Every contender is timed in this run with BLAS limited to one thread (threadpoolctl), best of R
calls after a warm-up:

* ``delaystab.spectrum(sys, n_roots=K)`` -- the default call: automatic N, Newton polish, every
  root proven in a box or disk and the listing proven complete by a certified count, stability
  from a certified count at 0; and ``certify=False`` (collocation + polish only);
* ``qpmr`` (QPmR v2 mapping on the quasi-polynomial), given the search region from the truth;
* ``tdcpy`` (spectral discretisation + Newton, Wu & Michiels heuristic), given the half-plane
  Re s >= r from the truth.
Both peers are GPL: benchmark only, never a dependency of delaystab.

Truth: Newton in mpmath at 40 digits on the characteristic function (det Delta from the matrices
or the quasi-polynomial itself), started from the eigenvalues of a large collocation (N = 100) and
eig(A0), independent of the code under test.  The accuracy of a contender is the worst relative
error over the K true rightmost roots, each matched to the nearest root returned (inf if none).

Cases (published examples, written here from their papers):
random 5-state systems with 1 and 3 delays (fixed seeds); the paper's EHS control-delay,
EHS valve-delay, EHS two-delay and MHS models; Verheyden, Jarlebring & Michiels (2008) Sec. 6.1
(the TDS-CONTROL manual's Example 2.1, 4 states); Vyhlidal & Zitek (2009) Example 1 (s + e^{-s})
and their 9-delay degree-8 retarded benchmark; x' = -x - 2 x(t - 1); the primary model (12) at
k tau0 = 1.2; a Hayes-region scalar case; and a 5-state plant with 7 delays under static
feedback (the heat-exchanger example of the TDS-CONTROL manual, Ex. 3.1).

Summary: per case the best peer's time over the default's (>1: faster than every peer), their
geometric mean, and whether every error is <= 1e-13.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
import warnings

import mpmath as mp
import numpy as np

import delaystab as ds
from delaystab import collocation
from delaystab._linalg import balance

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None


# ------------------------------------------------------------------------------------------------
def random_system(n, m, seed):
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / math.sqrt(n) - 0.5 * np.eye(n)
    taus = np.sort(rng.uniform(0.2, 1.5, m))
    delays = [(float(t), rng.standard_normal((n, n)) * 0.7 / math.sqrt(n)) for t in taus]
    return ds.LinearDDE(A0, delays)


def verheyden2008():
    A0 = np.array([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -10, -4], [0, 0, 4, -10.0]])
    A1 = np.array([[3, 3, 3, 3], [0, -1.5, 0, 0], [0, 0, 3, -5], [0, 5, 5, 5.0]])
    return ds.LinearDDE(A0, [(1.0, A1)])


def vyhlidal_zitek_large():
    """h(s) = sum_k p_k(s) e^{-h_k s}, 9 delays, degree 8 (Vyhlidal & Zitek 2009, Sec. 5)."""
    delays = [24.99, 23.35, 19.9, 18.52, 13.32, 10.33, 8.52, 4.61, 0.0]
    asc = [[51.7], [1.5, -0.1, 0.04, 0.03], [0, 0, 0, 0.5], [0, 25.2, 0, -0.9, 0.2, 0.15],
           [7.2, -1.4, 0, 0, 0.1, 0, 0.8], [0, 19.3, 2.1, 0, -8.7], [0, 6.7, 0, 0, 0, -1.1, 0, 1],
           [29.1], [0, -1.8, 0.001, 0, 0, -12.8, 0, 1.7, 0.2]]
    return ds.QuasiPolynomial([(h, list(reversed(p))) for h, p in zip(delays, asc)])


def heat_exchanger_feedback():
    """A 5-state plant with six state delays and an input delay, closed by static feedback."""
    Th, Ta, Td, Tc = 14, 3, 3, 25
    Kb, Ka, Kd, Kc, Ku = 0.24, 1, 0.94, 0.81, 0.39
    nh, tb, te, td, tc, nc, tu = 6.5, 40, 13, 18, 2.8, 9.2, 13.2
    A0 = np.zeros((5, 5))
    A0[1, 0], A0[1, 1] = Ka / Ta, (-Ka - 1) / Ta
    A0[2, 2], A0[4, 3] = -1 / Td, -1
    delays = []
    for tau, (i, j, v) in [(nh, (0, 0, -1 / Th)), (tb, (0, 1, Kb / Th)), (te, (1, 3, 1 / Ta)),
                           (td, (2, 1, Kd / Td)), (tc, (3, 2, Kc / Tc)), (nc, (3, 3, -1 / Tc))]:
        A = np.zeros((5, 5))
        A[i, j] = v
        delays.append((tau, A))
    K = np.array([[-0.1659, -0.2968, -0.3612, -0.3629, 0.0168]])
    B = np.zeros((5, 1))
    B[0, 0] = Ku / Th
    delays.append((tu, B @ K))
    return ds.LinearDDE(A0, delays)


def cases():
    out = [("5 states, 1 delay (random)", random_system(5, 1, 11)),
           ("5 states, 3 delays (random)", random_system(5, 3, 12)),
           ("Verheyden 2008 Sec. 6.1 (4 states)", verheyden2008()),
           ("Vyhlidal-Zitek Ex. 1: s + e^-s", ds.QuasiPolynomial([(0.0, [1.0, 0.0]), (1.0, [1.0])])),
           ("Vyhlidal-Zitek 9 delays, degree 8", vyhlidal_zitek_large()),
           ("x' = -x - 2x(t-1)", ds.LinearDDE([[-1.0]], [(1.0, [[-2.0]])])),
           ("primary (12), k tau0 = 1.2", ds.LinearDDE([[0.0]], [(1.2, [[-1.0]])])),
           ("Hayes a tau = -1, b tau = -3, tau = 0.5", ds.LinearDDE([[-2.0]], [(0.5, [[-6.0]])])),
           ("heat exchanger, 7 delays, feedback", heat_exchanger_feedback())]
    for name in ("ehs-control-delay", "ehs-valve-delay", "ehs-two-delays", "mhs"):
        out.append((f"model {name}", ds.models.get(name).linear_dde()))
    return out


# ------------------------------------------------------------------------------------------------
def mp_function(system):
    """The characteristic function in mpmath (det from the matrices, or the quasi-polynomial)."""
    if isinstance(system, ds.QuasiPolynomial):
        terms = [(mp.mpf(h), [mp.mpf(c) for c in p]) for h, p in system.terms]
        return lambda s: sum(mp.polyval(p, s) * mp.exp(-h * s) for h, p in terms)
    A0 = mp.matrix(system.A0.tolist())
    D = [(mp.mpf(t), mp.matrix(A.tolist())) for t, A in system.delays]
    n = system.n

    def f(s):
        M = s * mp.eye(n) - A0
        for t, A in D:
            M -= mp.exp(-s * t) * A
        return mp.det(M)
    return f


def mp_truth(system, k, dps=40):
    """The k rightmost roots by 40-digit Newton from a large collocation and eig(A0)."""
    dde = system.to_dde() if isinstance(system, ds.QuasiPolynomial) else system
    dde, _ = balance(dde)
    ev = collocation.eigenvalues(dde, min(100, collocation.max_degree(dde.n)))
    ev = np.concatenate([ev[np.isfinite(ev)], np.linalg.eigvals(dde.A0),
                         np.linalg.eigvals(dde.A0 + sum(A for _, A in dde.delays))])
    ev = ev[np.argsort(-ev.real)]
    roots = []
    with mp.workdps(dps):
        f = mp_function(system)
        for s0 in ev[:4 * k + 8]:
            try:
                z = complex(mp.findroot(f, mp.mpc(s0), tol=mp.mpf(10) ** (-dps + 8), maxsteps=80))
            except (ValueError, ZeroDivisionError, TypeError):   # (mpmath's det on a zero pivot)
                continue
            if not (math.isfinite(z.real) and math.isfinite(z.imag)):
                continue
            if abs(z - s0) < 1e-2 * max(1, abs(s0)) and all(abs(z - r) > 1e-9 * abs(z) for r in roots):
                roots.append(z)
    roots.sort(key=lambda z: (-z.real, -z.imag))
    return np.array(roots[:k])


def accuracy(found, truth):
    found = np.asarray(found, dtype=complex).ravel()
    if found.size == 0:
        return math.inf
    return max(float(np.min(np.abs(found - t)) / max(abs(t), 1e-300)) for t in truth)


def timed(fn, repeat):
    """Best (minimum) wall time of `repeat` calls after one warm-up call, and the last result."""
    res = fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), res


def contenders(system, truth, k):
    out = {"delaystab certified (default)": lambda: ds.spectrum(system, n_roots=k).roots,
           "delaystab certify=False": lambda: ds.spectrum(system, n_roots=k, certify=False).roots}
    re_lo, re_hi = float(np.min(truth.real)), float(np.max(truth.real))
    im_hi = float(np.max(np.abs(truth.imag)))
    pad = 0.1 * max(1.0, abs(re_lo), im_hi)
    region = (re_lo - pad, re_hi + pad, -(im_hi + pad), im_hi + pad)
    try:
        qp = system if isinstance(system, ds.QuasiPolynomial) else system.quasipolynomial()
    except ValueError as exc:        # det Delta's expansion beyond the size limits
        qp = None
        out["qpmr"] = f"not run: no quasi-polynomial ({str(exc)[:60]}...)"
    try:
        if qp is None:
            raise LookupError
        import qpmr
        deg = qp.degree
        coefs = np.zeros((len(qp.delays), deg + 1))
        for i, p in enumerate(qp.coefficients):
            asc = np.asarray(p)[::-1]
            coefs[i, :len(asc)] = asc
        delays = np.asarray(qp.delays, dtype=float)
        out["qpmr (region from truth)"] = lambda: qpmr.qpmr(coefs, delays, region=region)[0]
    except LookupError:
        pass
    except ImportError:
        out["qpmr"] = "not installed (pip install qpmr)"
    try:
        import tdcpy
        dde = system.to_dde() if isinstance(system, ds.QuasiPolynomial) else system
        A3 = np.stack([dde.A0] + [A for _, A in dde.delays], axis=2)
        h = np.array([0.0] + [t for t, _ in dde.delays])
        rd = tdcpy.RDDE(A3, h)
        out["tdcpy (Re >= r from truth)"] = lambda: tdcpy.roots(rd, r=re_lo - pad)[0]
    except ImportError:
        out["tdcpy"] = "not installed (pip install tdcpy)"
    return out


def scaling(repeat):
    """count_roots(sys, 0) on random n-state systems (one delay): time against n."""
    print("== count_roots scaling: A0 = randn(n, n) - 3 I, A1 = 0.5 randn(n, n), tau = 1, "
          "re_min = 0")
    times = {}
    for n in (8, 16, 30, 60):
        rng = np.random.default_rng(1)
        sysn = ds.LinearDDE(rng.standard_normal((n, n)) - 3 * np.eye(n),
                            [(1.0, 0.5 * rng.standard_normal((n, n)))])
        t, c = timed(lambda: ds.count_roots(sysn, 0.0), repeat if n <= 30 else 1)
        times[n] = t
        print(f"   n = {n:3d}: {t * 1e3:9.1f} ms  count {int(c):3d}  certified {c.certified}  "
              f"({c.n_float} float, {c.n_evaluations} ball segment evaluations)")
    print(f"   n = 30 / n = 8 time: {times[30] / times[8]:.1f}x (goal <= 20x)\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one timing repeat")
    ap.add_argument("--n-roots", type=int, default=12)
    ap.add_argument("--cases", default="", help="comma-separated substrings of case names")
    ap.add_argument("--no-scaling", action="store_true", help="skip the n = 8 .. 60 counts")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else args.repeat
    k = args.n_roots
    ctx = threadpool_limits(limits=1, user_api="blas") if threadpool_limits else None
    warnings.simplefilter("ignore")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, delaystab {ds.__version__}; "
          f"BLAS threads limited to 1; best of {repeat} runs after a warm-up; {k} rightmost roots\n")
    summary = []
    try:
        if not args.no_scaling:
            scaling(repeat)
        for name, system in cases():
            if args.cases and not any(c.strip() in name for c in args.cases.split(",")):
                continue
            truth = mp_truth(system, k)
            print(f"== {name}: {len(truth)} true rightmost roots, abscissa {truth[0].real:.6g}")
            rows = []
            for cname, fn in contenders(system, truth, k).items():
                if isinstance(fn, str):
                    rows.append((cname, None, None, fn))
                    continue
                try:
                    t, r = timed(fn, repeat)
                    rows.append((cname, t, accuracy(r, truth), ""))
                except Exception as exc:      # a peer failing is a result, not a crash
                    rows.append((cname, None, None, f"failed: {type(exc).__name__}: {exc}"[:100]))
            sp = ds.spectrum(system, n_roots=k)
            print(f"   delaystab: certified={sp.certified}, stability certified="
                  f"{sp.stability_certified}, n_unstable={sp.n_unstable}, N={sp.N}")
            default = rows[0]
            for cname, t, err, note in rows:
                if t is None:
                    print(f"   {cname:32s} {'-':>10s} {'-':>10s}  {note}")
                    continue
                print(f"   {cname:32s} {t * 1e3:8.2f}ms {err:10.2e}  x{t / default[1]:6.2f} "
                      "of the default's time")
            peers = [r for r in rows[2:] if r[1] is not None and r[2] <= 1e-6]
            best = min(peers, key=lambda r: r[1]) if peers else None
            summary.append((name, default, best))
            print()
    finally:
        if ctx is not None:
            ctx.__exit__(None, None, None)
    print("== summary: best peer time / certified default time (goal >= 2, never < 1), "
          "errors <= 1e-13")
    ratios = []
    for name, d, best in summary:
        if best is None:
            print(f"   {name:42s} no peer reached 1e-6 (default err {d[2]:.1e})")
            continue
        ratio = best[1] / d[1]
        ratios.append(ratio)
        print(f"   {name:42s} {ratio:6.2f}x vs {best[0].split(' ')[0]:6s}, err {d[2]:.1e}"
              + ("" if d[2] <= 1e-13 else "  (1e-13 NOT reached)"))
    if ratios:
        g = math.exp(sum(math.log(r) for r in ratios) / len(ratios))
        print(f"   geometric mean {g:.2f}x, slowest case {min(ratios):.2f}x over {len(ratios)} cases")


if __name__ == "__main__":
    main()
