"""``delaystab sweep``: output, JSON, figure, checkpoint resume, and one-line errors (exit 2).

Truth: Prop. 2 for the probability (the exact value must lie in the printed interval), the API's
result for the same arguments.
"""
from __future__ import annotations

import json
import math

import pytest
import scipy.stats as st

import delaystab as ds
from delaystab.cli.main import main
from delaystab.sweep import sweep

K = ds.models.get("ehs-primary").parameters["k"]


def test_sweep_command_json_figure_and_resume(tmp_path, capsys):
    js, fig, ck = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "ck"
    argv = ["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "-n", "3000",
            "--seed", "3", "--chunk-size", "1000", "--json", str(js), "-o", str(fig),
            "--checkpoint", str(ck)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "P(unstable)" in out and "Clopper-Pearson" in out and "certified: 3000/3000" in out
    d = json.loads(js.read_text())
    p = (0.12 - math.pi / (2 * K)) / 0.07
    lo, hi = d["confidence_interval"]
    assert lo <= p <= hi and d["n"] == 3000 and "samples" not in d
    api = sweep(ds.models.get("ehs-primary"), {"tau0": st.uniform(0.05, 0.07)}, 3000, seed=3,
                chunk_size=1000)
    assert d["probability_unstable"] == api.probability_unstable
    assert fig.stat().st_size > 10_000
    # the same command resumes from the checkpoint without computing anything
    assert main(argv + ["--samples"]) == 0
    out = capsys.readouterr().out
    assert "resumed 3 chunks" in out
    assert len(json.loads(js.read_text())["samples"]["abscissa"]) == 3000


def test_sweep_command_jobs_and_form(capsys):
    assert main(["sweep", "ehs", "--preset", "bare", "--form", "reduced", "--dist",
                 "tau0=uniform:0.06:0.1", "--dist", "B=normal:6.9e8:3e7", "-n", "200",
                 "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    assert "influence on the abscissa" in out and "tau0 +" in out


def test_refused_samples_exit_1(capsys):
    assert main(["sweep", "ehs", "--preset", "bare", "--dist", "B=normal:7e8:4e8", "-n", "200",
                 "--quiet"]) == 1


@pytest.mark.parametrize("args, match", [
    ([], "at least one --dist"),
    (["--dist", "tau0=gauss:1:2"], "unknown distribution 'gauss'"),
    (["--dist", "tau0=uniform:0.1"], "uniform takes LO:HI"),
    (["--dist", "tau0=uniform:0.2:0.1"], "invalid uniform"),
    (["--dist", "tau0=normal:0.1:-1"], "invalid normal"),
    (["--dist", "tau0=uniform:1ms:2ms"], "SI units"),
    (["--dist", "tua0=uniform:0.1:0.2"], "did you mean 'tau0'"),
    (["--dist", "tau0=uniform:0.1:0.2", "--dist", "tau0=uniform:0.1:0.3"], "given twice"),
    (["--dist", "tau0=uniform:0.1:0.2", "-n", "0"], "n must be"),
    (["--dist", "tau0=uniform:0.1:0.2", "--jobs", "0"], "--jobs"),
    (["--dist", "tau0=uniform:0.1:0.2", "--jobs", "2", "--scheduler", "tcp://x:1"], "not both"),
    (["--dist", "tau0=uniform:0.1:0.2", "-o", "x.doc"], "unsupported figure format"),
    (["--dist", "tau0", "-n", "5"], "expected NAME=KIND"),
])
def test_bad_input_is_one_line_exit_2(args, match, capsys):
    assert main(["sweep", "ehs-primary"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err
