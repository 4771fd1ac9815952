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


def test_outputs_are_never_clobbered_and_paths_checked_first(tmp_path, capsys):
    old = tmp_path / "old.json"
    old.write_text("keep")
    base = ["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "-n", "100"]
    cases = [
        (["--json", str(tmp_path / "x.png"), "-o", str(tmp_path / "x.png")], "the same path"),
        (["--json", str(tmp_path / "a.json"), "--checkpoint", str(old)], "is a file"),
        (["-o", str(tmp_path / "f.png"), "--checkpoint", str(tmp_path / "f.png")], "same path"),
        (["--json", str(old), "--checkpoint", "/proc/no/such"], "cannot create"),
        (["--samples"], "--samples needs --json"),
        (["--samples", "--json", str(old), "-n", "2e6"], "at most 1000000 samples"),
        (["--json", str(old), "--dist", "k=uniform:1:2", "--dist", "tauSV=uniform:0.01:0.02",
          "-n", "4e7"], "n must be <= 33898305"),
    ]
    for extra, match in cases:
        assert main(base + extra) == 2, extra
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, (extra, err)
    assert old.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]   # nothing created
    # a good run replaces the file atomically (no .part file left), -n in e-notation
    assert main(base[:-1] + ["1e2", "--json", str(old), "--quiet"]) == 0
    assert json.loads(old.read_text())["n"] == 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]


def test_progress_is_shown_in_logs(monkeypatch, capsys):
    # stderr is not a terminal under pytest: the command still reports progress (a line per
    # interval; the interval is shortened here from 10 s)
    import delaystab.cli.sweep as cli_sweep
    base = cli_sweep.Progress
    monkeypatch.setattr(cli_sweep, "Progress", lambda label, enabled: base(label, enabled, 0.0))
    assert main(["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "-n", "300",
                 "--chunk-size", "100"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[:2] == [line for line in err[:2] if line.startswith("sweep: ")] and len(err) >= 2
    assert "100/300" in err[0] and "200/300" in err[1]
    assert main(["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "-n", "300",
                 "--chunk-size", "100", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_uncertified_samples_are_reported(capsys):
    # k tau0 >> pi/2: unstable by Prop. 2, but no method proves it in floating point
    assert main(["sweep", "ehs-primary", "--dist", "k=uniform:1e300:2e300", "--set",
                 "tau0=0.05", "-n", "3"]) == 1
    out = capsys.readouterr().out
    assert "UNCERTIFIED: 3 samples" in out and "interval [0, 1]" in out


def test_interrupt_keeps_the_checkpoint_and_says_so(tmp_path, monkeypatch, capsys):
    import delaystab.cli.sweep as cli_sweep
    real = cli_sweep.monte_carlo
    calls = []

    def stop_after_two(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(cli_sweep, "monte_carlo",
                        lambda *a, **kw: real(*a, **{**kw, "progress": stop_after_two}))
    ck = tmp_path / "ck"
    argv = ["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "-n", "400",
            "--chunk-size", "100", "--checkpoint", str(ck)]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "kept in" in err and "the same command resumes" in err
    assert len(list(ck.glob("chunk-*.npz"))) == 2
    monkeypatch.setattr(cli_sweep, "monte_carlo", real)
    assert main(argv) == 0
    assert "resumed 2 chunks" in capsys.readouterr().out
