"""Bad input and sizes in delaystab.exact (issue 14): a clear ValueError/TypeError naming the
argument and its range, before any memory is allocated (these used to allocate 7-24 GB)."""
import math
import resource

import pytest

from delaystab import _checks
from delaystab import exact as ex

G_INT = ([1.0], [1.0, 1.0, 0.0])          # 1 / (s (s + 1))


@pytest.fixture
def memory_cap():
    """Address space capped at 1 GiB above the current size for the call: a refused size
    (7 GB and more before) never gets to allocate."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/status") as fh:
        vm = next(int(line.split()[1]) for line in fh if line.startswith("VmSize:")) * 1024
    cap = vm + (1 << 30)
    new = cap if hard == resource.RLIM_INFINITY else min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (new, hard))
    yield
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@pytest.mark.parametrize("call, exc, text", [
    (lambda: ex.lambertw_roots(1, 1, 1, n=10 ** 9), ValueError,
     "n must be an integer in [1, 100000]"),
    (lambda: ex.lambertw_roots(1, 1, 1, branches=range(10 ** 9)), ValueError, "MAX_BRANCHES"),
    (lambda: ex.lambertw_roots_mp(1, 1, 1, n=2, dps=10 ** 7), ValueError, "dps must be"),
    (lambda: ex.lambertw_roots_mp(1, 1, 1, n=2, dps="30"), TypeError, "dps must be an integer"),
    (lambda: ex.primary_critical_delays(1.0, m_max=10 ** 9), ValueError, "m_max must be <= 100000"),
    (lambda: ex.primary_critical_delays(1.0, m_max=-1), ValueError, "m_max must be >= 0"),
    (lambda: ex.primary_critical_delays(1.0, m_max=1.5), TypeError, "m_max"),
    (lambda: ex.scalar_critical_delays(0.0, -1.0, m_max=10 ** 8), ValueError, "m_max"),
    (lambda: ex.hayes_boundary(num=10 ** 9), ValueError, "num must be <= 10000000"),
    (lambda: ex.hayes_crossing_curves(m_max=10 ** 6), ValueError, "m_max"),
    (lambda: ex.hayes_crossing_curves(m_max=50_000, num=400), ValueError, "MAX_SAMPLES"),
    (lambda: ex.hayes_crossing_curves(xi_margin=4.0), ValueError, "xi_margin"),
    (lambda: ex.loop_crossing_delays(G_INT, 1.0, 1e12), ValueError, "tau_max=1e+12"),
    (lambda: ex.loop_crossing_gains(G_INT, 1.0, 10.0, num_grid=10 ** 9), ValueError, "num_grid"),
    (lambda: ex.loop_crossing_gains(G_INT, 1.0, 10.0, num_grid="x"), TypeError, "num_grid"),
    (lambda: ex.loop_crossing_curves(G_INT, [0.1, 1e3], tau_max=1e9), ValueError, "MAX_SAMPLES"),
    (lambda: ex.lambertw_roots(1, 1, 0), ValueError, "tau must be > 0"),
    (lambda: ex.primary_roots(float("nan"), 1.0), ValueError, "k must be finite"),
])
def test_refused_with_the_argument_named(call, exc, text, memory_cap):
    with pytest.raises(exc) as info:
        call()
    assert text in str(info.value)


def test_limits_are_documented_constants():
    assert _checks.MAX_BRANCHES == 100_000 and _checks.MAX_SAMPLES == 10_000_000
    # just inside the limits still works (and is right: tau_m = (pi/2 + 2 pi m) / k)
    t = ex.primary_critical_delays(2.0, m_max=_checks.MAX_BRANCHES)
    assert len(t) == _checks.MAX_BRANCHES + 1
    assert math.isclose(t[-1], (math.pi / 2 + 2 * math.pi * _checks.MAX_BRANCHES) / 2.0,
                        rel_tol=1e-14)
