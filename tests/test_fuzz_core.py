"""Property-based fuzzing of the core API (issue 14): LinearDDE / QuasiPolynomial construction,
spectrum and count_roots with arbitrary arguments raise nothing but ValueError/TypeError, each
call finishes within a deadline, and the whole run stays under a memory limit (a subprocess with
RLIMIT_AS).  More examples with DELAYSTAB_FUZZ_EXAMPLES=N."""
import os
import subprocess
import sys
import textwrap

import pytest

EXAMPLES = int(os.environ.get("DELAYSTAB_FUZZ_EXAMPLES", "40"))
MEMORY = 3 * 1024 ** 3          # bytes of address space for the fuzzing process

SCRIPT = textwrap.dedent(r'''
    import math, resource, sys, time, warnings
    import numpy as np
    from hypothesis import HealthCheck, given, settings, strategies as st
    import delaystab as ds

    warnings.simplefilter("ignore")
    EXAMPLES = int(sys.argv[1])
    CALL_SECONDS = 60.0

    finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
    scalar = st.one_of(st.floats(width=64), st.integers(-10**6, 10**6), st.just(1e300),
                       st.just(-1e-300), st.just(5e-324), st.booleans(), st.none(),
                       st.text(max_size=3), st.complex_numbers(max_magnitude=10))
    moderate = st.floats(-20, 20, allow_nan=False, width=64)

    def matrices(n):
        return st.one_of(
            st.lists(st.lists(moderate, min_size=n, max_size=n), min_size=n, max_size=n),
            st.lists(st.lists(st.one_of(moderate, scalar), min_size=1, max_size=n + 1),
                     min_size=1, max_size=n + 1),
            scalar)

    @st.composite
    def systems(draw):
        n = draw(st.integers(1, 3))
        A0 = draw(matrices(n))
        k = draw(st.integers(0, 2))
        delays = [(draw(st.one_of(st.floats(1e-3, 20, width=64), scalar)), draw(matrices(n)))
                  for _ in range(k)]
        names = draw(st.one_of(st.none(), st.text(max_size=3),
                               st.lists(st.text(max_size=2), max_size=4)))
        return A0, delays, names

    spectrum_kw = st.fixed_dictionaries({}, optional={
        "n_roots": st.one_of(st.integers(-2, 12), scalar),
        "re_min": st.one_of(st.floats(-3, 3, width=64), scalar),
        "tol": st.one_of(st.floats(1e-14, 1e-3, width=64), scalar),
        "N": st.one_of(st.integers(0, 40), scalar),
        "certify": st.one_of(st.booleans(), scalar),
        "max_N": st.one_of(st.integers(0, 60), scalar),
    })
    count_kw = st.fixed_dictionaries({}, optional={
        "re_min": st.one_of(st.floats(-2, 2, width=64), scalar),
        "radius": st.one_of(st.floats(1e-3, 100, width=64), scalar),
        "delta": st.one_of(st.floats(1e-9, 1e-2, width=64), scalar),
        "max_evaluations": st.one_of(st.integers(-5, 5000), scalar),
        "method": st.one_of(st.sampled_from(["auto", "ball", "x"]), scalar),
    })

    def timed(fn, *a, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        except (ValueError, TypeError):
            return None
        finally:
            dt = time.perf_counter() - t0
            assert dt < CALL_SECONDS, f"{fn.__name__}{a, kw} took {dt:.1f} s"

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(systems(), spectrum_kw, count_kw, st.lists(st.tuples(scalar, scalar), max_size=3))
    def run(system, skw, ckw, qterms):
        A0, delays, names = system
        sys_ = timed(ds.LinearDDE, A0, delays, state_names=names)
        qp = timed(ds.QuasiPolynomial, qterms)
        if qp is not None:
            timed(ds.count_roots, qp, **ckw)
        if sys_ is None:
            return
        sp = timed(ds.spectrum, sys_, **skw)
        if sp is not None:
            assert isinstance(sp.n_unstable, int) and sp.to_dict()
        c = timed(ds.count_roots, sys_, **ckw)
        if c is not None:
            assert int(c) >= 0

    run()
    print("ok")
''')


def test_fuzz_core_api_in_a_memory_limit():
    code = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (%d, %d))\n" % (MEMORY, MEMORY)
            + SCRIPT)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", code, str(EXAMPLES)], capture_output=True, text=True,
                       timeout=60 * max(5, EXAMPLES // 4), env=env)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout[-3000:] + r.stderr[-3000:]
    # LAPACK never printed on stdout (it does for illegal arguments and NaN input)
    assert r.stdout.strip() == "ok", r.stdout[-2000:]
