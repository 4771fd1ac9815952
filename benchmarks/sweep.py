"""Benchmark: ``ds.sweep`` of the 5-state EHS over tolerances against a per-sample ``ds.spectrum``
loop, in one run.

The sweep: ``models.get("ehs", preset="bare")`` (``--preset aileron`` or ``seal`` for the others)
with B uniform +-10 % around its nominal value, tau0 ~ U(60, 100) ms (the bare rod's critical delay
83.46 ms lies inside), tauSV ~ U(3, 7) ms; N samples (default 100 000), in a
subprocess whose time and peak memory (ru_maxrss) are reported.  The baseline: ``ds.spectrum`` (the
certified default) of a random subset of the same samples, one call per sample, single-threaded
BLAS, in this process.  On that subset the sweep's abscissas must equal the spectrum's to 1e-8
and the unstable counts exactly; the speed ratio is per sample.

    python benchmarks/sweep.py [--n 100000] [--baseline 100] [--jobs 1] [--preset bare] [--quick]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

CHILD = r"""
import json, resource, sys, time
import concurrent.futures as cf
import scipy.stats as st
import delaystab as ds
from delaystab.sweep import sweep
n, jobs, seed, preset = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[5]
m = ds.models.get("ehs", preset=preset)
B = m.parameters["B"]
dists = {"B": st.uniform(0.9 * B, 0.2 * B), "tau0": st.uniform(0.06, 0.04),
         "tauSV": st.uniform(0.003, 0.004)}
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
ex = cf.ProcessPoolExecutor(jobs) if jobs > 1 else None
r = sweep(m, dists, n, seed=seed, executor=ex, progress=False)
dt = time.perf_counter() - t0
if ex is not None:
    ex.shutdown()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
np = __import__("numpy")
idx = np.random.default_rng(seed + 1).choice(n, size=min(n, int(sys.argv[4])), replace=False)
from delaystab._json import jsonable
print(json.dumps(jsonable({"seconds": dt, "maxrss_kib": rss, "maxrss_before_kib": rss0,
                  "children_maxrss_kib": kids, "p": r.probability_unstable,
                  "ci": list(r.confidence_interval), "certified": int(r.certified.sum()),
                  "methods": r.method_counts, "worst": r.worst,
                  "subset": {"index": idx.tolist(),
                             "params": {k: r.parameters[k][idx].tolist() for k in r.names},
                             "abscissa": r.abscissa[idx].tolist(),
                             "n_unstable": r.n_unstable[idx].tolist()}})))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--baseline", type=int, default=100, help="samples timed with ds.spectrum")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="bare", help="preset of the EHS (default bare: the "
                    "issue's numbers; aileron, seal)")
    ap.add_argument("--quick", action="store_true", help="n = 10 000, 40 baseline samples")
    a = ap.parse_args()
    if a.quick:
        a.n, a.baseline = 10_000, 40
    print(f"sweep of the EHS (preset {a.preset}): n = {a.n}, jobs = {a.jobs}; baseline: "
          f"ds.spectrum on {a.baseline} of the samples", flush=True)
    out = subprocess.run([sys.executable, "-c", CHILD, str(a.n), str(a.jobs), str(a.seed),
                          str(a.baseline), a.preset], capture_output=True, text=True)
    if out.returncode:
        sys.exit(f"the sweep subprocess failed:\n{out.stderr}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    per = res["seconds"] / a.n
    print(f"sweep: {res['seconds']:.1f} s = {per * 1e3:.3f} ms/sample; peak RSS "
          f"{res['maxrss_kib'] / 1024:.0f} MiB (after imports {res['maxrss_before_kib'] / 1024:.0f} "
          f"MiB" + (f", workers {res['children_maxrss_kib'] / 1024:.0f} MiB" if a.jobs > 1 else "")
          + ")")
    print(f"P(unstable) = {res['p']:.5f}, 95 % CI [{res['ci'][0]:.5f}, {res['ci'][1]:.5f}] "
          f"(Clopper-Pearson); certified {res['certified']}/{a.n}; methods {res['methods']}")

    import delaystab as ds
    from delaystab._linalg import blas_single
    m = ds.models.get("ehs", preset=a.preset)
    sub = res["subset"]
    names = list(sub["params"])
    pts = [{k: sub["params"][k][i] for k in names} for i in range(len(sub["index"]))]
    with blas_single():
        ds.spectrum(m.linear_dde(**pts[0]))     # warm-up (imports, caches)
        t0 = time.perf_counter()
        sps = [ds.spectrum(m.linear_dde(**p)) for p in pts]
        base = (time.perf_counter() - t0) / len(pts)
    da = max(abs(sp.abscissa - a_) for sp, a_ in zip(sps, sub["abscissa"]))
    cnt = all(sp.n_unstable == c for sp, c in zip(sps, sub["n_unstable"]))
    cert = sum(sp.certified for sp in sps)
    ratio = base / per
    print(f"ds.spectrum loop: {base * 1e3:.2f} ms/sample (certified {cert}/{len(sps)})")
    print(f"on the subset: max |abscissa difference| = {da:.2e} (must be <= 1e-8); unstable "
          f"counts {'equal' if cnt else 'DIFFER'}")
    print(f"speed-up per sample: {ratio:.1f}x (target >= 20x) -> "
          f"{'PASS' if ratio >= 20 and da <= 1e-8 and cnt else 'FAIL'}")
    print(f"projected ds.spectrum loop for n = {a.n}: {base * a.n / 60:.1f} min vs sweep "
          f"{res['seconds'] / 60:.1f} min")
    p = exact_probability(m)
    se = (p * (1 - p) / a.n) ** 0.5
    print(f"P(unstable) from the critical delay, E[(0.1 - tau_c(B, tauSV)) / 0.04] by 6 x 6 "
          f"Gauss-Legendre: {p:.5f}; the sweep is {(res['p'] - p) / se:+.2f} sigma off, its "
          f"interval {'covers' if res['ci'][0] <= p <= res['ci'][1] else 'MISSES'} it")


def exact_probability(m, ng=6):
    """P(tau0 > tau_c(B, tauSV)) for the benchmark's distributions (tau0 independent of B and
    tauSV, tau_c from ds.critical_delay), by Gauss-Legendre over the (B, tauSV) box."""
    import delaystab as ds
    x, w = np.polynomial.legendre.leggauss(ng)
    B0, p = m.parameters["B"], 0.0
    for xb, wb in zip(x, w):
        for xt, wt in zip(x, w):
            cd = ds.critical_delay(m, "tau0", lo=0.0, hi=0.2,
                                   fixed={"B": B0 * (1 + 0.1 * xb), "tauSV": 0.005 + 0.002 * xt})
            tc = np.inf if cd.value is None else cd.value
            p += wb * wt / 4 * (0.1 - min(max(tc, 0.06), 0.1)) / 0.04
    return p


if __name__ == "__main__":
    main()
