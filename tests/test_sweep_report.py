"""The report section "tolerances" (delaystab/report/sections/tolerances.py).

Truth: Prop. 2 for the primary model (stable iff k tau0 < pi/2, tau_c = pi/(2k)): with the
operating point on the stability limit and the tolerance box k +-10 %, tau0 +-20 % uniform, the
probability of instability is P(x y > 1) for x ~ U(0.9, 1.1), y ~ U(0.8, 1.2):
(0.24 - ln(1.1/0.9)) / 0.08 = 0.49162 (no other parameter moves the verdict).
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.special import lambertw

import delaystab as ds
from delaystab.report.content import KeyValues, Paragraph, Section, Table
from delaystab.report.context import Context
from delaystab.report.sections import tolerances

K = ds.models.get("ehs-primary").parameters["k"]
P_EXACT = (0.24 - math.log(1.1 / 0.9)) / 0.08


def _num(text: str) -> float:
    return float(text.replace("\u2212", "-"))      # fnum writes a typographic minus


def _build(model, resolution):
    sec = Section(id="tolerances", title=tolerances.TITLE)
    ctx = Context(model, resolution)
    assert tolerances.applies(ctx)
    tolerances.build(sec, ctx)
    return sec


def _items(sec):
    return {k: v for b in sec.blocks if isinstance(b, KeyValues) for k, v in b.items}


def _text(sec):
    return " ".join(b.text for b in sec.blocks if isinstance(b, Paragraph))


def test_primary_on_the_limit_low_resolution(close_figures):
    assert abs(P_EXACT - 0.49162) < 1e-5
    sec = _build(ds.models.get("ehs-primary", tau0=math.pi / (2 * K)), "low")
    items = _items(sec)
    p, k, n = re.match(r"(\S+) \((\d+) of (\d+) samples\)", items["P(unstable)"]).groups()
    assert int(n) == tolerances.SAMPLES["low"] and float(p) == pytest.approx(int(k) / int(n),
                                                                             abs=1e-4)
    assert abs(int(k) / int(n) - P_EXACT) <= 4 * math.sqrt(P_EXACT * (1 - P_EXACT) / int(n))
    lo, hi = (float(x) for x in re.findall(r"[\d.]+", items["95 % interval (Clopper–Pearson)"]))
    assert lo <= P_EXACT <= hi
    assert items["certified samples"] == f"{n} of {n}"
    assert "computed at full resolution" in _text(sec)
    assert any(b.kind == "figure" for b in sec.blocks)


def test_primary_full_resolution_sensitivity_and_worst_case(close_figures):
    sec = _build(ds.models.get("ehs-primary"), "full")
    text = _text(sec)
    # stable from 0 up to tau_c = pi / (2 k) (Prop. 2), elasticity of k exactly -1
    tc = _num(re.search(r"loses stability when τ0 reaches (\S+) ms", text).group(1))
    assert tc == pytest.approx(1e3 * math.pi / (2 * K), rel=1e-4)
    assert "unstable also below" not in text
    table = next(b for b in sec.blocks if isinstance(b, Table) and "elasticity" in b.columns[2])
    assert len(table.columns) == 3              # no lower end of the window
    el = {row[0]: row[2] for row in table.rows}
    assert _num(el["k"]) == pytest.approx(-1.0, abs=1e-4)
    assert el["tau0"] == "–"
    # the worst case in the box against the rightmost Lambert W root W_j(-k tau0) / tau0 on a
    # 101 x 101 grid of the box (corners included)
    p = ds.models.get("ehs-primary").parameters
    kk, tt = np.meshgrid(np.linspace(0.9 * p["k"], 1.1 * p["k"], 101),
                         np.linspace(0.8 * p["tau0"], 1.2 * p["tau0"], 101))
    f = np.max([np.real(lambertw(-kk * tt, j)) / tt for j in (-1, 0, 1)], axis=0)
    i = np.unravel_index(np.argmax(f), f.shape)
    m = re.search(r"Worst case.*?abscissa (\S+) 1/s .*? at (.*?)\.$", text)
    assert m and "(certified spectrum, stable)" in text
    assert _num(m.group(1)) == pytest.approx(f.max(), rel=1e-4)
    vals = dict(re.findall(r"(\w+) = ([^,]+)", m.group(2)))
    assert _num(vals["k"]) == pytest.approx(kk[i], rel=1e-4)
    assert _num(vals["tau0"]) == pytest.approx(tt[i], rel=1e-4)


def _lower_end(model, **at):
    cd = ds.critical_delay(model, "tau0", lo=0.0, hi=0.1, fixed={"form": "reduced", **at})
    return [c["tau"] for c in cd.crossings if c["direction"] == -1 and c["tau"] < 0.01][-1]


def test_aileron_window_with_a_lower_end(close_figures, monkeypatch):
    # the loaded aileron is stable only for tau0 in [8.641, 42.55] ms: the tolerance band
    # [8, 12] ms contains the lower end, and the table gives the elasticities of both ends; truth:
    # the closed-form crossing list of charts.critical_delay, differenced in k
    monkeypatch.setitem(tolerances.SAMPLES, "full", 128)     # the window, not the sampling
    m = ds.models.get("ehs", preset="aileron")
    sec = _build(m, "full")
    text = _text(sec)
    assert "unstable also below τ0 = 8.641 ms" in text and "contains the lower end" in text
    table = next(b for b in sec.blocks if isinstance(b, Table) and "elasticity" in b.columns[2])
    assert "lower end" in table.columns[3]
    k, h = m.parameters["k"], 1e-3 * m.parameters["k"]
    fd = (_lower_end(m, k=k + h) - _lower_end(m, k=k - h)) / (2 * h)
    el = {row[0]: row[3] for row in table.rows}
    assert _num(el["k"]) == pytest.approx(fd * k / _lower_end(m), rel=1e-3)
    items = _items(sec)
    assert int(re.match(r"\S+ \((\d+) of", items["P(unstable)"]).group(1)) > 0
