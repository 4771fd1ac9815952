"""Benchmark: delaystab.simulate against jitcdde on the nonlinear EHS step response.

The electrohydraulic servo of the paper's eq. (3) (x4 equation with 1 - sgn(x5), the flow-conserving
reading of DESIGN §1) with the control computed from a measurement delayed by tau = 5 ms,
u = kA (x - kT x1(t - tau)), a 10 mm position step, 0.5 s, rtol 1e-6.  Both integrators are run in
this process, at equal accuracy measured against a tight reference run; printed:

* a single run: delaystab time vs jitcdde end to end (symbolic set-up + C compile + run) and
  vs jitcdde's run alone;
* a sweep of 100 runs over the amplifier gain kA (+-20 %), jitcdde reusing one compiled module
  through its control parameters: per-run times;
* the same sweep as one batch with ``simulate_batch`` (one stacked system, one solver loop), per
  run = total / 100: through the model path (the default: the model's vectorised
  ``rhs_batch_function`` with per-run gains), with the model's scalar rhs called run by run in a
  loop (``rhs_batch=False``), and with the vectorised transcription ``ehs_rhs_batch``; accuracy of
  the batch and of jitcdde against tight references of 3 members.

Run it outside the repository directory if jitcdde's build trips over the project's
pyproject.toml (setuptools reads the current directory's): ``cd /tmp && python .../simulate.py``.

The model is ``delaystab.models.get("ehs-control-delay")`` when that model exists (its
``nonlinear_system``), otherwise the transcription below; jitcdde always integrates the
transcription (checked against the model's right-hand side when both exist).

jitcdde is installed only for this benchmark (``pip install jitcdde``); it is not a dependency.

Usage: ``python benchmarks/simulate.py [--quick] [--method Radau]``
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import delaystab as ds  # noqa: E402
from delaystab.simulate import simulate, simulate_batch  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
T_END = 0.5
TAU = 5e-3
STEP = 0.01  # m, piston position step
N_SAMPLES = 501


# ---------------------------------------------------------------------------------------------
# the model: own transcription of eq. (3) with the delayed control
# ---------------------------------------------------------------------------------------------
def load_params():
    for p in (os.path.join(HERE, "..", "delaystab", "models", "hydraulic_params.json"),
              "/work/shared/data/hydraulic_params.json"):
        if os.path.exists(p):
            with open(p) as fh:
                raw = json.load(fh)["parameters"]
            break
    v = {k: d["value"] for k, d in raw.items() if isinstance(d.get("value"), (int, float))}
    return v


def ehs_parameters(**ov):
    v = load_params()
    p = dict(m=v["m"], f=v["f"], k_spring=v["k_spring"], S=v["S"], V=v["V"], B=v["B"], rho=v["rho"],
             cd=v["cd"], w=v["w"], pa=v["pa"], kSV=v["kSV"], tauSV=v["tauSV"], kT=v["kT"], kA=v["kA"],
             sigma_r=v["sigma_r"], mu=v["mu"], tau=TAU)
    p.update(ov)
    return p


def state_scale(p, step=STEP):
    """Typical magnitudes: step, kV x5max (kV = cd w sqrt(pa/rho)/S, eq. (6)), pa, pa, x5max."""
    kV = p["cd"] * p["w"] * math.sqrt(p["pa"] / p["rho"]) / p["S"]
    return np.array([max(step, 1e-3), kV * 1.25e-3, p["pa"], p["pa"], 1.25e-3])


def ehs_transcription(step=STEP, **ov):
    """NonlinearDDE of eq. (3) + delayed control, plain-float right-hand side.

    Orifice flows (DESIGN conventions): x5 >= 0: Q3 = C x5 sqrt(2 (pa - x3)), Q4 = -C x5 sqrt(2 x4);
    x5 < 0: Q3 = C x5 sqrt(2 x3), Q4 = -C x5 sqrt(2 (pa - x4)), C = cd w / sqrt(rho) -- written with
    the paper's sgn(.) sqrt|.| so that a pressure outside [0, pa] reverses the flow instead of
    producing NaN.
    """
    p = ehs_parameters(**ov)
    m, f, ks, S, V, B = p["m"], p["f"], p["k_spring"], p["S"], p["V"], p["B"]
    C = p["cd"] * p["w"] / np.sqrt(p["rho"])
    pa, kSV, tSV, kT, kA = p["pa"], p["kSV"], p["tauSV"], p["kT"], p["kA"]
    x_ref = kT * step  # the reference voltage of a piston step of `step` metres
    tau = p["tau"]
    g = math.pi * p["w"] * p["sigma_r"] ** 2 / (32.0 * p["mu"])  # null leakage Kc0 (sigma_r = 0: none)
    sq = math.sqrt

    def rhs(t, x, xd):
        x1, x2, x3, x4, x5 = x.tolist()
        x1d = xd[0, 0]
        # the paper's C |x5| sgn(D) sqrt|D|, D3 = pa (1 + sgn x5) - 2 x3, D4 = pa (1 - sgn x5) - 2 x4
        if x5 >= 0.0:
            d3, d4 = 2.0 * (pa - x3), -2.0 * x4
        else:
            d3, d4 = -2.0 * x3, 2.0 * (pa - x4)
        a5 = C * abs(x5)
        q3 = a5 * (sq(d3) if d3 >= 0.0 else -sq(-d3)) + g * (pa - 2.0 * x3)  # + null leakage
        q4 = a5 * (sq(d4) if d4 >= 0.0 else -sq(-d4)) + g * (pa - 2.0 * x4)
        # the control is computed from the measurements delayed by tau, reference included
        u = kA * ((x_ref if t >= tau else 0.0) - kT * x1d)
        return np.array([x2,
                         (S * (x3 - x4) - f * x2 - ks * x1) / m,
                         B / (V + S * x1) * (q3 - S * x2),
                         B / (V - S * x1) * (q4 + S * x2),
                         (kSV * u - x5) / tSV])

    ev = lambda t, x: x[4]  # noqa: E731
    ev.name = "x5 = 0"
    x0 = np.array([0.0, 0.0, pa / 2, pa / 2, 0.0])
    scale = state_scale(p, step)
    return ds.NonlinearDDE(rhs, 5, delays=(p["tau"],), x0=x0, x_scale=scale, events=(ev,),
                           state_names=("x1", "x2", "x3", "x4", "x5"), name="ehs-control-delay (transcription)",
                           bounds={2: (0.0, pa), 3: (0.0, pa)},
                           meta={"discontinuities": (tau,)}), p  # the delayed reference step


def ehs_rhs_batch(kAs, step=STEP, **ov):
    """The transcription's right-hand side vectorised over a batch of runs with gains ``kAs``.

    ``rhs_batch(t, X, XD)`` for ``simulate_batch``: X (B, 5), XD (1, B, 5) -> (B, 5); the same
    arithmetic as ``ehs_transcription``'s rhs, one numpy operation per term for all runs.
    """
    p = ehs_parameters(**ov)
    m, f, ks, S, V, B = p["m"], p["f"], p["k_spring"], p["S"], p["V"], p["B"]
    C = p["cd"] * p["w"] / np.sqrt(p["rho"])
    pa, kSV, tSV, kT = p["pa"], p["kSV"], p["tauSV"], p["kT"]
    kA = np.asarray(kAs, dtype=float)
    x_ref = kT * step
    tau = p["tau"]
    g = math.pi * p["w"] * p["sigma_r"] ** 2 / (32.0 * p["mu"])

    def rhs_batch(t, X, XD):
        x1, x2, x3, x4, x5 = X.T
        pos = x5 >= 0.0
        d3 = np.where(pos, 2.0 * (pa - x3), -2.0 * x3)
        d4 = np.where(pos, -2.0 * x4, 2.0 * (pa - x4))
        a5 = C * np.abs(x5)
        q3 = a5 * np.sign(d3) * np.sqrt(np.abs(d3)) + g * (pa - 2.0 * x3)
        q4 = a5 * np.sign(d4) * np.sqrt(np.abs(d4)) + g * (pa - 2.0 * x4)
        u = kA * ((x_ref if t >= tau else 0.0) - kT * XD[0, :, 0])
        out = np.empty_like(X)
        out[:, 0] = x2
        out[:, 1] = (S * (x3 - x4) - f * x2 - ks * x1) / m
        out[:, 2] = B / (V + S * x1) * (q3 - S * x2)
        out[:, 3] = B / (V - S * x1) * (q4 + S * x2)
        out[:, 4] = (kSV * u - x5) / tSV
        return out

    return rhs_batch


def model_system(step=STEP, **ov):
    """The models package's EHS control-delay model, when it exists."""
    try:
        from delaystab import models
        mdl = models.get("ehs-control-delay", preset="bare")  # the transcription and jitcdde use the bare-rod data of hydraulic_params.json
    except Exception:  # noqa: BLE001 - absent or incomplete models package
        return None
    try:
        kT = mdl.parameters["kT"]
        from delaystab.simulate import step_input
        # the paper's control law u = kA (x - kT x1(t - tau)): no pressure or velocity feedback
        # (the model's defaults may carry some, kp/kv; the transcription and jitcdde have none)
        fb = {k: 0.0 for k in ("kp", "kv") if k in mdl.parameters}
        return mdl, dict(tau0=TAU, **fb, **ov), step_input(kT * step)
    except Exception as exc:  # noqa: BLE001
        print(f"(models: ehs-control-delay unusable for the benchmark: {exc}; using the transcription)")
        return None


# ---------------------------------------------------------------------------------------------
# jitcdde
# ---------------------------------------------------------------------------------------------
def jitcdde_build(p, step=STEP):
    """jitcdde in the scaled states z = x / scale (jitcdde has one scalar atol)."""
    import symengine as se
    from jitcdde import jitcdde, t, y

    scale = state_scale(p, step)
    kA_s, xref_s = se.Symbol("kA"), se.Symbol("xref")
    m, f, ks, S, V, B = p["m"], p["f"], p["k_spring"], p["S"], p["V"], p["B"]
    C = p["cd"] * p["w"] / np.sqrt(p["rho"])
    pa, kSV, tSV, kT = p["pa"], p["kSV"], p["tauSV"], p["kT"]
    x = [scale[i] * y(i) for i in range(5)]
    x1d = scale[0] * y(0, t - p["tau"])
    x5 = x[4]
    pos = (x5 + se.Abs(x5)) / 2  # x5 for x5 >= 0, else 0
    neg = (x5 - se.Abs(x5)) / 2
    # inside [0, pa] this equals the sgn form of the transcription exactly
    g = float(np.pi * p["w"] * p["sigma_r"] ** 2 / (32.0 * p["mu"]))
    q3 = C * (pos * se.sqrt(2 * (pa - x[2])) + neg * se.sqrt(2 * x[2])) + g * (pa - 2 * x[2])
    q4 = -C * (pos * se.sqrt(2 * x[3]) + neg * se.sqrt(2 * (pa - x[3]))) + g * (pa - 2 * x[3])
    # integrated from t = tau on: before, u = kA (r - kT x1)(t - tau) = 0 and the servo rests
    u = kA_s * (xref_s - kT * x1d)
    f_sym = [x[1] / scale[0],
             (S * (x[2] - x[3]) - f * x[1] - ks * x[0]) / m / scale[1],
             B / (V + S * x[0]) * (q3 - S * x[1]) / scale[2],
             B / (V - S * x[0]) * (q4 + S * x[1]) / scale[3],
             (kSV * u - x[4]) / tSV / scale[4]]
    dde = jitcdde(f_sym, control_pars=[kA_s, xref_s], max_delay=p["tau"], verbose=False)
    return dde, scale


def jitcdde_run(dde, scale, p, rtol, kA=None, step=STEP, times=None):
    z0 = np.array([0.0, 0.0, p["pa"] / 2, p["pa"] / 2, 0.0]) / scale
    dde.set_integration_parameters(rtol=rtol, atol=rtol, max_step=p["tau"], first_step=1e-4)
    dde.purge_past()
    # the state rests at x0 until the delayed step reaches the valve at t = tau
    dde.constant_past(z0, time=p["tau"])
    dde.set_parameters(p["kA"] if kA is None else kA, p["kT"] * step)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # jitcdde's documented treatment of the initial derivative jump: steps on t = tau
        dde.step_on_discontinuities(propagations=1)
        out = np.empty((5, times.size))
        out[:, times <= p["tau"]] = z0[:, None]
        early = (times <= dde.t) & (times > p["tau"])
        if np.any(early):  # samples inside the first step(s): jitcdde's Hermite past, still stored
            past = dde.get_state()
            for j in np.flatnonzero(early):
                out[:, j] = past.get_state(times[j])
        for j in np.flatnonzero(times > dde.t):
            out[:, j] = dde.integrate(times[j])
    return out * scale[:, None]


# ---------------------------------------------------------------------------------------------
def err(x, ref, scale):
    return float(np.max(np.abs(x - ref) / scale[:, None]))


def best_time(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20-run sweep instead of 100")
    ap.add_argument("--method", default="Radau")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--no-jitcdde", action="store_true")
    a = ap.parse_args(argv)
    n_sweep = 20 if a.quick else 100
    times = np.linspace(0.0, T_END, N_SAMPLES)

    sys_tr, p = ehs_transcription()
    msys = model_system()
    if msys is not None:
        mdl, mov, mref = msys
        sys_m = mdl.nonlinear_system(reference=mref, **mov)
        run_sys = mdl
        run_kw = dict(input=mref, parameters=mov)
    else:
        sys_m = None
        run_sys, run_kw = sys_tr, {}
    sys_ = sys_m if sys_m is not None else sys_tr
    which = "delaystab.models ehs-control-delay" if sys_m is not None else "own transcription of eq. (3)"
    scale = sys_tr.x_scale
    print(f"EHS step response ({which}): tau = {TAU * 1e3:g} ms control delay, {STEP * 1e3:g} mm step, "
          f"t_end = {T_END} s, rtol = {a.rtol:g}; accuracy = max_i,t |x_i - ref_i| / scale_i")
    if sys_m is not None:
        x = sys_tr.x0 + 1e-3 * scale * np.array([1.0, -0.7, 0.3, -0.2, 0.5])
        xd = (sys_tr.x0 + 1e-3 * scale * np.array([0.9, 0.4, -0.6, 0.8, -0.3]))[None, :]  # every state
        d1, d2 = sys_tr.rhs(0.1, x, xd), sys_m.rhs(0.1, x, xd)
        print(f"  model rhs vs transcription rhs: max rel diff {np.max(np.abs(d1 - d2) / (np.abs(d1) + 1e-300)):.2e}")

    # tight references (two methods must agree)
    t0 = time.perf_counter()
    ref = simulate(run_sys, T_END, rtol=1e-11, method="Radau", t_eval=times, **run_kw)
    ref2 = simulate(run_sys, T_END, rtol=1e-11, method="DOP853", t_eval=times, **run_kw)
    print(f"  reference: Radau rtol 1e-11 vs DOP853 rtol 1e-11 differ by {err(ref.x, ref2.x, scale):.1e} "
          f"({time.perf_counter() - t0:.1f} s); x1(T) = {ref.x[0, -1] * 1e3:.4f} mm, "
          f"pressures in [{ref.x[2:4].min() / p['pa']:.3f}, {ref.x[2:4].max() / p['pa']:.3f}] pa")

    rows = {}
    for meth in dict.fromkeys([a.method, "Radau", "LSODA", "BDF"]):
        for ev in ("auto", None):
            fn = lambda: simulate(run_sys, T_END, rtol=a.rtol, method=meth, t_eval=times, events=ev,  # noqa: E731
                                  **run_kw)
            tm, r = best_time(fn, 3)
            e = err(r.x, ref.x, scale)
            rows[(meth, ev)] = (tm, e, r)
            print(f"  delaystab {meth:6s} events={'on ' if ev else 'off'}: {tm * 1e3:8.1f} ms  error {e:.2e}  "
                  f"steps {r.n_steps}  nfev {r.nfev}  events {len(r.events)}")
    best = min(rows.items(), key=lambda kv: kv[1][0])
    (bm, bev), (t_ds, e_ds, _) = best
    print(f"  fastest delaystab setting: {bm}, events {'on' if bev else 'off'}: {t_ds * 1e3:.1f} ms, error {e_ds:.2e}")

    # the sweep as one batch (simulate_batch): accuracy against tight references of 3 sweep members
    kAs = p["kA"] * np.linspace(0.8, 1.2, n_sweep)
    idx = sorted({0, n_sweep // 2, n_sweep - 1})
    t0 = time.perf_counter()
    refs_sw = {}
    for i in idx:
        if msys is None:
            refs_sw[i] = simulate(ehs_transcription(kA=kAs[i])[0], T_END, rtol=1e-11, method="Radau", t_eval=times)
        else:
            refs_sw[i] = simulate(mdl, T_END, rtol=1e-11, method="Radau", t_eval=times, input=mref,
                                  parameters=dict(mov, kA=kAs[i]))
    print(f"\n  sweep references (Radau rtol 1e-11) at kA/kA0 = "
          f"{', '.join('%.3f' % (kAs[i] / p['kA']) for i in idx)}: {time.perf_counter() - t0:.1f} s")

    LABEL = {"loop": "model rhs loop", "model": "model path    ", "transcription": "transcription "}

    def run_batch(meth, kind, rtol):
        """kind: 'model' (simulate_batch's default on a model: its vectorised rhs), 'loop' (the
        runs' scalar rhs called one by one, rhs_batch=False), 'transcription' (ehs_rhs_batch)."""
        kw = dict(rtol=rtol, method=meth, t_eval=times)
        if kind == "transcription":
            kw["rhs_batch"] = ehs_rhs_batch(kAs)
        elif kind == "loop":
            kw["rhs_batch"] = False
        if msys is None:
            return simulate_batch([ehs_transcription(kA=k)[0] for k in kAs], T_END, **kw)
        return simulate_batch(mdl, T_END, parameters=[dict(mov, kA=k) for k in kAs], input=mref, **kw)

    def batch_rows(target=None):
        """Each batch setting at the loosest rtol (from --rtol down) whose error <= target."""
        rows_b = {}
        settings = [("loop", "LSODA")] + [(k, mt) for k in ("model", "transcription")
                                          for mt in ("LSODA", "BDF", "Radau")]
        for kind, meth in settings:
            if kind != "transcription" and msys is None:
                continue
            for rtol_b in [a.rtol * f for f in (1, 0.3, 0.1, 0.03, 0.01)]:
                tm, rs = best_time(lambda: run_batch(meth, kind, rtol_b), 2)
                e = max(err(rs[i].x, refs_sw[i].x, scale) for i in idx)
                if target is None or e <= target:
                    break
            rows_b[(meth, kind)] = (tm / n_sweep, e, rtol_b)
            print(f"  simulate_batch {meth:6s} {LABEL[kind]} rtol {rtol_b:.0e}: "
                  f"{tm * 1e3:8.1f} ms for {n_sweep} runs = {tm / n_sweep * 1e3:6.2f} ms per run  "
                  f"error {e:.2e}  shared steps {rs[0].n_steps}  stacked nfev {rs[0].nfev}  "
                  f"[rhs: {rs[0].meta['rhs_batch']}]")
        return rows_b

    if a.no_jitcdde:
        batch_rows()
        return
    try:
        import jitcdde  # noqa: F401
    except ImportError:
        print("jitcdde not installed (pip install jitcdde): no comparison")
        return

    # jitcdde: build + compile (timed), then find the loosest rtol that is as accurate as delaystab
    try:
        t0 = time.perf_counter()
        dde, jscale = jitcdde_build(p)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dde.compile_C(simplify=False, do_cse=False, verbose=False)
        t_compile = time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001
        print(f"RESULT: jitcdde failed to build/compile: {type(exc).__name__}: {exc}")
        return
    print(f"  jitcdde set-up + compile: {t_compile:.2f} s")
    chosen = None
    t_first = None
    for rtol_j in (1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9):
        try:
            t0 = time.perf_counter()
            xj = jitcdde_run(dde, jscale, p, rtol_j, times=times)
            tj = time.perf_counter() - t0
        except Exception as exc:  # noqa: BLE001
            print(f"  jitcdde rtol {rtol_j:g}: failed ({type(exc).__name__}: {exc})")
            continue
        ej = err(xj, ref.x, scale)
        if t_first is None:
            t_first = tj  # the first run after compiling also pays jitcdde's lazy initialisation
        print(f"  jitcdde rtol=atol={rtol_j:g} (scaled states): {tj * 1e3:8.1f} ms  error {ej:.2e}")
        if tj > 120:
            print("RESULT: jitcdde crawls (> 2 min per run)")
            return
        if ej <= e_ds:
            chosen = rtol_j
            break
    if chosen is None:
        print("RESULT: jitcdde never reached delaystab's accuracy in the tolerance scan")
        return
    t_j, _ = best_time(lambda: jitcdde_run(dde, jscale, p, chosen, times=times), 3)
    t_e2e = t_compile + max(t_first, t_j)
    print(f"\nSINGLE RUN at equal accuracy (jitcdde rtol {chosen:g}):")
    print(f"  delaystab {t_ds * 1e3:.1f} ms; jitcdde run {t_j * 1e3:.1f} ms, end to end "
          f"(set-up + compile + first run) {t_e2e * 1e3:.0f} ms")
    print(f"  ratio delaystab / jitcdde(end to end, compile included) = {t_ds / t_e2e:.3f}  "
          f"(target < 1)")
    print(f"  ratio delaystab / jitcdde(run only, compile excluded)   = {t_ds / t_j:.2f}")

    # sweep over kA (kAs above)
    # interleaved, so that the three see the same machine load
    t_ds_sweep = t_tr_sweep = t_j_sweep = 0.0
    for kA in kAs:
        t0 = time.perf_counter()
        if msys is None:
            simulate(ehs_transcription(kA=kA)[0], T_END, rtol=a.rtol, method=bm, t_eval=times, events=bev)
        else:
            simulate(mdl, T_END, rtol=a.rtol, method=bm, t_eval=times, events=bev, input=mref,
                     parameters=dict(mov, kA=kA))
        t1 = time.perf_counter()
        simulate(ehs_transcription(kA=kA)[0], T_END, rtol=a.rtol, method=bm, t_eval=times, events=bev)
        t2 = time.perf_counter()
        jitcdde_run(dde, jscale, p, chosen, kA=kA, times=times)
        t3 = time.perf_counter()
        t_ds_sweep += (t1 - t0) / n_sweep
        t_tr_sweep += (t2 - t1) / n_sweep
        t_j_sweep += (t3 - t2) / n_sweep
    print(f"\nSWEEP of {n_sweep} runs (kA +-20 %), one compiled jitcdde module:")
    print(f"  per run: delaystab {t_ds_sweep * 1e3:.1f} ms, jitcdde {t_j_sweep * 1e3:.1f} ms "
          f"(+ {t_compile / n_sweep * 1e3:.1f} ms amortised compile)")
    print(f"  ratio delaystab / jitcdde(compiled per run) = {t_ds_sweep / t_j_sweep:.2f}  (target <= 2)")
    print(f"  (same equations with the benchmark's plain-float rhs instead of the model's: "
          f"{t_tr_sweep * 1e3:.1f} ms per run, ratio {t_tr_sweep / t_j_sweep:.2f})")
    print(f"  ratio delaystab / jitcdde(per run incl. amortised compile) = "
          f"{t_ds_sweep / (t_j_sweep + t_compile / n_sweep):.2f}")
    e_j = max(err(jitcdde_run(dde, jscale, p, chosen, kA=kAs[i], times=times), refs_sw[i].x, scale) for i in idx)
    print(f"\nSWEEP as one batch (simulate_batch, one stacked system of {n_sweep} x 5 states), per run = "
          f"total / {n_sweep}, at equal accuracy: error on the 3 sweep references <= jitcdde's there "
          f"(rtol {chosen:g}): {e_j:.2e}")
    rows_b = batch_rows(target=e_j)
    for (meth, kind), (tpr, e, rtol_b) in rows_b.items():
        acc = "equal accuracy" if e <= e_j else f"NOT equal: {e / e_j:.1f}x jitcdde's error"
        print(f"  simulate_batch {meth:6s} {LABEL[kind]} (rtol {rtol_b:.0e}): "
              f"{tpr * 1e3:6.2f} ms per run, ratio vs jitcdde(compiled per run) = {tpr / t_j_sweep:.2f}  "
              f"(target <= 2); {acc}")

if __name__ == "__main__":
    main()
