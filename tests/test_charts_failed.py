"""Chart.failed and Chart.errors (issue 14): a family that fails in part of the window -- at a probe
point too -- keeps every finished cell right, marks the failed ones (NaN abscissa, count -1) and
reports the first distinct messages with their cell and parameters; a chart is refused, naming
the reason, only when the family works nowhere.  Truth: k tau = pi/2 + 2 pi m (Proposition 2)."""
import json
import math

import numpy as np
import pytest

from delaystab import LinearDDE
from delaystab.charts import ChartError, stability_chart


def primary(k, tau):
    return LinearDDE([[0.0]], [(tau, [[-k]])])


def exact_count(kt):
    return 2 * np.sum(np.asarray(kt)[..., None] > math.pi / 2 + 2 * math.pi * np.arange(50), axis=-1)


def test_family_failing_at_probe_corners():
    """Fails in the top-right corner of the window (two of the five probe points: a corner and
    the centre would be needed by the old probe) and on a second band with another message."""
    def fam(k, tau):
        if k > 2.6 and tau > 0.8:
            raise FloatingPointError("corner breaks")
        if 0.3 < tau < 0.35:
            raise ArithmeticError(f"band at tau={tau:.3f}")
        return primary(k, tau)

    ch = stability_chart(fam, x=("k", 0.2, 3.0, 15), y=("tau", 0.1, 1.0, 13), progress=False)
    K, T = np.meshgrid(ch.x, ch.y)
    want = ((K > 2.6) & (T > 0.8)) | ((T > 0.3) & (T < 0.35))
    assert want.any() and np.array_equal(ch.failed, want)
    assert ch.failed.shape == ch.abscissa.shape == (13, 15) and ch.failed.dtype == bool
    assert np.all(np.isnan(ch.abscissa[want])) and np.all(ch.n_unstable[want] == -1)
    ok = ~want
    assert np.all(np.isfinite(ch.abscissa[ok]))
    assert np.array_equal(ch.n_unstable[ok], exact_count(K * T)[ok])
    # the first few distinct messages, each with its cell and parameters
    msgs = [e["message"] for e in ch.errors]
    assert 2 <= len(msgs) <= 5 and len(set(msgs)) == len(msgs)
    assert any("corner breaks" in m for m in msgs) and any("band at tau" in m for m in msgs)
    for e in ch.errors:
        i, j = e["cell"]
        assert ch.failed[j, i] and e["params"] == {"k": ch.x[i], "tau": ch.y[j]}
    assert ch.diagnostics["cells_failed"] == int(want.sum())
    # boundaries and regions still there, counts certified on working cells
    assert ch.boundaries and sorted(r.count for r in ch.regions)[0] == 0
    assert all(r.certified for r in ch.regions)
    d = json.loads(json.dumps(ch.to_dict()))
    assert np.array(d["failed"]).sum() == want.sum() and d["errors"][0]["message"]


def test_family_failing_at_every_probe_point_is_refused_by_name():
    def fam(k, tau):
        if tau > 0.05:  # the whole window
            raise RuntimeError("no model above 50 ms")
        return primary(k, tau)

    with pytest.raises(ValueError, match=r"raised at every probe point.*no model above 50 ms"):
        stability_chart(fam, x=("k", 0.2, 3.0, 5), y=("tau", 0.1, 1.0, 5), progress=False)


def test_family_failing_at_all_five_probes_but_inside():
    """The corners and the centre fail, the interior lattice works: the chart is computed."""
    def fam(k, tau):
        edge = k < 0.25 or k > 2.95 or tau < 0.12 or tau > 0.98 or (abs(k - 1.6) < 0.05 and abs(tau - 0.55) < 0.03)
        if edge:
            raise RuntimeError("edge")
        return primary(k, tau)

    ch = stability_chart(fam, x=("k", 0.2, 3.0, 8), y=("tau", 0.1, 1.0, 7), progress=False)
    assert ch.failed[0].all() and ch.failed[-1].all() and ch.failed[:, 0].all() and ch.failed[:, -1].all()
    ok = ~ch.failed
    K, T = np.meshgrid(ch.x, ch.y)
    assert ok.any() and np.array_equal(ch.n_unstable[ok], exact_count(K * T)[ok])


def test_no_cell_computable_raises_chart_error_with_partial():
    calls = []

    def fam(k, tau):
        calls.append(1)
        if len(calls) > 5:
            raise RuntimeError("only the probes work")
        return primary(k, tau)

    with pytest.raises(ChartError, match="only the probes work") as ei:
        stability_chart(fam, x=("k", 0.1, 4.0, 5), y=("tau", 0.1, 1.0, 5), progress=False, affine=False)
    part = ei.value.partial
    assert part is not None and part.failed.all() and np.all(np.isnan(part.abscissa))


def test_newton_near_a_failing_family_prints_nothing(capfd):
    """A crossing-curve Newton whose evaluations meet a failing family gives up quietly (LAPACK's
    least squares prints 'On entry to DLASCL ...' on stdout for NaN input)."""
    from delaystab.charts._boundaries import Evaluator, newton_fixed
    from delaystab.charts._family import _Family

    def fam(k, tau):
        if k > 1.5:
            raise RuntimeError("no model here")
        return primary(k, tau)

    ev = Evaluator(_Family(fam, "k", "tau", None), (1.0, 2.0), (0.5, 1.5), 1.0)
    # z = (a, b, omega / ws): a = 0.5 is k = 1.5 (the central difference reaches the failing side)
    assert newton_fixed(ev, np.array([0.5 + 1e-8, 0.5, 1.5]), [0, 2]) is None
    assert newton_fixed(ev, np.array([0.9, 0.5, 1.5]), [0, 2]) is None
    out, _ = capfd.readouterr()
    assert "DLASCL" not in out and out == ""
    # the crossing k tau = pi/2 on the working side is still found
    z = newton_fixed(ev, np.array([0.3, math.pi / 2 / 1.3 - 0.5, 1.3]), [1, 2])
    assert z is not None and abs((1.0 + z[0]) * (0.5 + z[1]) - math.pi / 2) <= 1e-12
