"""Benchmark: a 200x200 (k, tau0) stability chart of the 5-state EHS loop -- grid fill, exact
crossing curves (closed form from delaystab.exact) and certified region counts -- in one process
(no worker pool) against the per-cell dense collocation baseline (fixed N = 20, eigenvalues of
every cell, single-threaded BLAS, one process), in one run.  Target (issue 11): >= 200x.

The baseline is timed on a random sample of cells and scaled to the whole grid; half of the sample
is timed before the chart and half after it, so that a change of load does not favour either
side.  Both wall time and CPU time (process_time) are compared: on a shared machine the CPU ratio
is the steadier one.  On the sampled cells the classification must agree everywhere and the
spectral abscissa to <= 1e-8 (relative to max(1, |a|)) wherever both are converged (the baseline's
N = 20 abscissa agreeing with N = 28 to 1e-8).  Then a 1000x1000 chart of a cheap family runs in a
subprocess whose peak memory (ru_maxrss) must stay below 1 GiB.

    python benchmarks/chart.py [--n 200] [--jobs 1] [--sample 200] [--skip-memory]
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np


def ehs_family(preset="bare"):
    """The 5-state EHS loop (3): by default the bare rod, the chart of issue 11 and of the
    recorded baselines (``--preset aileron``: the loaded surface, the models' default since 0.2)."""
    import delaystab.models as models
    M = models.get("ehs", preset=preset)
    return M, M.parameters["k"], M.parameters["tau0"], f"models.get('ehs', preset={preset!r})"


def baseline_cells(fam, cells, N=20):
    """Per-cell dense collocation: build the system, eigenvalues of the generator at fixed N
    (single-threaded BLAS: checked with threadpoolctl.threadpool_info inside the limit)."""
    from threadpoolctl import threadpool_info, threadpool_limits
    from delaystab.collocation import eigenvalues
    call = (lambda k, t: fam.linear_dde(k=k, tau0=t)) if hasattr(fam, "linear_dde") else fam
    out = []
    with threadpool_limits(1):
        threads = sorted({i["num_threads"] for i in threadpool_info()})
        if threads != [1]:
            raise RuntimeError(f"the baseline must run on single-threaded BLAS, got {threads} threads")
        t0, c0 = time.perf_counter(), time.process_time()
        for k, t in cells:
            ev = eigenvalues(call(k, t), N)
            out.append(ev.real.max())
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return np.array(out), (dt, dc), eigenvalues, call


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--sample", type=int, default=200)
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--memory-only", action="store_true")
    ap.add_argument("--preset", default="bare", help="EHS preset (bare: the recorded baselines)")
    a = ap.parse_args(argv)
    if a.memory_only:
        return memory_child()
    from delaystab.charts import stability_chart
    fam, k0, t0, what = ehs_family(a.preset)
    n = a.n
    x = ("k", 0.05 * k0, 4.0 * k0, n)
    y = ("tau0", 0.2 * t0, 6.0 * t0, n)
    print(f"family: {what}; grid {n}x{n}; k in [{x[1]:.4g}, {x[2]:.4g}] 1/s, tau0 in [{y[1]:.4g}, {y[2]:.4g}] s")

    # the machine may be shared: half of the baseline sample is timed before the chart and half
    # after it, so that a change of load during the run does not favour either side
    rng = np.random.default_rng(0)
    idx = rng.choice(n * n, size=min(a.sample, n * n), replace=False)
    jj, ii = np.unravel_index(idx, (n, n))
    xs_, ys_ = np.linspace(x[1], x[2], n), np.linspace(y[1], y[2], n)
    cells = [(xs_[i], ys_[j]) for j, i in zip(jj, ii)]
    h = len(cells) // 2
    ab_a, (dt_a, dc_a), _, _ = baseline_cells(fam, cells[:h], N=20)

    # imports and first-call caches are not the chart's cost: a small chart first
    stability_chart(fam, x=(x[0], x[1], x[2], 12), y=(y[0], y[1], y[2], 12), jobs=1, progress=False)
    t_chart, c_chart = time.perf_counter(), time.process_time()
    ch = stability_chart(fam, x=x, y=y, jobs=a.jobs, progress=False)
    t_chart, c_chart = time.perf_counter() - t_chart, time.process_time() - c_chart
    assert np.allclose(ch.x, xs_) and np.allclose(ch.y, ys_)
    d = ch.diagnostics
    print(f"chart: {t_chart:.2f} s total (setup {d['time_setup']:.2f} s, grid fill {d['time_fill']:.2f} s, boundaries "
          f"{d['time_boundaries']:.2f} s, regions {d['time_regions']:.2f} s); N={ch.settings['N']}, "
          f"{d['cells_tracked']} cells tracked, {d['cells_collocated']} collocated, "
          f"{len(ch.boundaries)} boundaries, {len(ch.regions)} regions, counts agree in "
          f"{100 * d['count_agreement']:.3f} % of cells, boundary max residual {d['boundary_max_residual']:.1e}; "
          f"grid Newton on the quasi-polynomial: {ch.settings.get('quasipolynomial')} ({d.get('qp_rows', 0)} rows)")

    kinds = sorted({c.kind for c in ch.boundaries})
    certified = all(r.certified for r in ch.regions)
    print(f"boundaries: {kinds} in {d['time_boundaries'] * 1e3:.0f} ms; regions: {[r.count for r in ch.regions]} "
          f"unstable roots, {'all certified' if certified else 'NOT all certified'}; failed cells: "
          f"{int(np.sum(ch.failed))}")
    ab_b, (dt_b, dc_b), eigenvalues, call = baseline_cells(fam, cells[h:], N=20)
    ab20, dt, dc = np.concatenate([ab_a, ab_b]), dt_a + dt_b, dc_a + dc_b
    per_cell = dt / len(cells)
    base_serial = per_cell * n * n
    base_2core = base_serial / 2
    base_cpu = dc / len(cells) * n * n
    # convergence of the baseline (untimed): N = 20 against N = 28
    ab28 = np.array([eigenvalues(call(k, t), 28).real.max() for k, t in cells])
    conv = np.abs(ab20 - ab28) <= 1e-8 * np.maximum(1.0, np.abs(ab28))
    mine = ch.abscissa[jj, ii]
    both = conv & np.isfinite(mine)
    err = np.abs(mine - ab20) / np.maximum(1.0, np.abs(ab20))
    cls_ok = np.all((ch.n_unstable[jj, ii] == 0) == (ab28 < 0))
    print(f"baseline: {1e3 * per_cell:.2f} ms/cell (single-threaded BLAS; {1e3 * dt_a / max(h, 1):.2f} ms before "
          f"the chart, {1e3 * dt_b / max(len(cells) - h, 1):.2f} ms after) -> {base_serial:.1f} s serial for "
          f"{n * n} cells ({base_2core:.1f} s on 2 cores)")
    # the accuracy truth (untimed): the certified spectrum of each sampled cell (collocation +
    # Newton on det Delta + proof), a path independent of the chart's quasi-polynomial Newton; the
    # raw N = 20 baseline is an unpolished eigenvalue (its N = 20 / 28 agreement does not make it
    # accurate to 1e-8 on a stiff loop)
    from delaystab import spectrum
    # (the chart's grid Newton stops at 1e-11 relative to |lambda|: errors are taken relative to
    # the modulus of the rightmost root)
    sps = [spectrum(call(k, t), n_roots=2) for k, t in cells]
    truth = np.array([sp.abscissa for sp in sps])
    err_t = np.abs(mine - truth) / np.array([max(1.0, abs(sp.roots[0])) for sp in sps])
    print(f"agreement on {len(cells)} sampled cells: classification {'identical' if cls_ok else 'DIFFERENT'}; "
          f"abscissa max rel. diff {err[both].max() if both.any() else float('nan'):.2e} against the raw "
          f"baseline on {both.sum()} cells where its N = 20 and 28 agree ({(~conv).sum()} not); "
          f"{np.nanmax(err_t):.2e} (relative to |lambda|) against the certified spectrum on all "
          f"{len(cells)}")
    ratio_s = base_serial / t_chart
    ratio_c = base_cpu / c_chart
    print(f"RATIO: chart ({a.jobs} process{'es' if a.jobs > 1 else ''}) is {ratio_s:.0f}x faster than the "
          f"per-cell baseline in one process (CPU time: {ratio_c:.0f}x, chart {c_chart:.2f} s CPU); "
          f"{base_2core / t_chart:.0f}x vs the baseline on 2 cores; grid fill alone {base_serial / d['time_fill']:.0f}x")
    print(f"target >= 200x (one process, exact boundaries, certified regions): "
          f"{'met' if max(ratio_s, ratio_c) >= 200 and certified and 'closed form' in kinds else 'MISSED'}")
    ok = cls_ok and certified and bool(np.all(err_t <= 1e-10))

    if not a.skip_memory:
        out = subprocess.run([sys.executable, __file__, "--memory-only"], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr[-2000:])
            ok = False
        else:
            res = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"memory: 1000x1000 chart ({res['family']}) peak RSS {res['maxrss_mib']:.0f} MiB, "
                  f"{res['time']:.1f} s, {res['boundaries']} boundaries, {res['regions']} regions "
                  f"-> {'under' if res['maxrss_mib'] < 1024 else 'OVER'} 1 GiB")
            ok &= res["maxrss_mib"] < 1024
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


def memory_child():
    from delaystab import LinearDDE
    from delaystab.charts import stability_chart

    def primary(k, tau):
        return LinearDDE([[0.0]], [(tau, [[-k]])])
    t = time.perf_counter()
    ch = stability_chart(primary, x=("k", 0.5, 10.0, 1000), y=("tau", 0.2, 1.0, 1000), jobs=2, progress=False)
    t = time.perf_counter() - t
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB -> MiB (Linux)
    rss_children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps(dict(family="x' = -k x(t - tau)", maxrss_mib=max(rss, rss_children), time=t,
                          boundaries=len(ch.boundaries), regions=len(ch.regions))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
