"""The delaystab command line: help, exit statuses, one-line errors, atomic outputs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from delaystab import cli

SUBCOMMANDS = ["models", "roots", "chart", "margins", "simulate", "report"]


def run(argv, capsys):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, expected_code=2):
    assert code == expected_code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert "Traceback" not in err
    assert lines[0].startswith("delaystab")


def _models_available():
    try:
        from delaystab import models
        return bool(models.names())
    except Exception:
        return False


needs_models = pytest.mark.skipif(not _models_available(), reason="delaystab.models not available")


# --------------------------------------------------------------------------------------------
def test_top_level_help(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0
    for sub in SUBCOMMANDS:
        assert sub in out


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_subcommand_help_has_examples(sub, capsys):
    code, out, err = run([sub, "--help"], capsys)
    assert code == 0, err
    assert "examples:" in out
    assert f"delaystab {sub}" in out


def test_no_command_is_usage_error(capsys):
    code, _, err = run([], capsys)
    assert code == 2


def test_unknown_option_is_one_line(capsys):
    code, _, err = run(["roots", "ehs", "--no-such-option"], capsys)
    assert_one_line_error(code, err)


def test_python_m_entry_point():
    r = subprocess.run([sys.executable, "-m", "delaystab", "--version"], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0 and "delaystab" in r.stdout


# --------------------------------------------------------------------------------------------
# parsing helpers
@pytest.mark.parametrize("text", ["k=5:1:10", "k=a:b:c", "k=1:2", "k1:2:3", "k=1:2:1", "k=1:2:x",
                                  "k=1:1:10", "=1:2:3", "k=1:inf:3"])
def test_parse_range_rejects(text):
    with pytest.raises(cli.CLIError) as e:
        cli.parse_range(text, "--x")
    assert e.value.code == 2


def test_parse_range_and_numbers():
    assert cli.parse_range("k=1:60:100", "--x") == ("k", 1.0, 60.0, 100)
    name, lo, hi, n = cli.parse_range("tau0=pi/2/100:2*pi/100:5", "--y")
    assert name == "tau0" and abs(lo - 0.015707963267948967) < 1e-15 and n == 5
    assert cli.parse_sets(["k=20", "tau0=5e-3,kT=1"]) == {"k": 20.0, "tau0": 0.005, "kT": 1.0}
    for bad in (["k"], ["k=abc"], ["1k=2"], ["k=__import__('os')"]):
        with pytest.raises(cli.CLIError):
            cli.parse_sets(bad)


# --------------------------------------------------------------------------------------------
# bad input to every subcommand: one line on stderr, exit status 2
@needs_models
@pytest.mark.parametrize("argv", [
    ["models", "no-such-model"],
    ["roots", "no-such-model"],
    ["chart", "no-such-model", "--x", "k=1:10:5", "--y", "tau0=0.001:0.01:5"],
    ["margins", "no-such-model"],
    ["simulate", "no-such-model", "--t-end", "0.1"],
    ["report", "no-such-model"],
])
def test_unknown_model(argv, capsys, tmp_path):
    if argv[0] == "report":
        argv = argv + ["-o", str(tmp_path)]
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err)
    assert "unknown model" in err
    assert list(tmp_path.iterdir()) == []


@needs_models
@pytest.mark.parametrize("argv", [
    ["roots", "ehs-primary", "--set", "nope=1"],
    ["chart", "ehs-primary", "--set", "nope=1", "--x", "k=1:10:5", "--y", "tau0=0.001:0.01:5"],
    ["chart", "ehs-primary", "--x", "nope=1:10:5", "--y", "tau0=0.001:0.01:5"],
    ["margins", "ehs-primary", "--set", "nope=1"],
    ["simulate", "ehs-primary", "--t-end", "0.1", "--set", "nope=1"],
    ["report", "ehs-primary", "--set", "nope=1"],
])
def test_unknown_parameter(argv, capsys, tmp_path):
    if argv[0] == "report":
        argv = argv + ["-o", str(tmp_path)]
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err)
    assert "nope" in err
    assert list(tmp_path.iterdir()) == []


@needs_models
@pytest.mark.parametrize("x", ["k=5:1:10", "k=a:b:c", "k=1:10", "k=1:10:1", "k=1:10:2.5"])
def test_chart_malformed_ranges(x, capsys):
    code, _, err = run(["chart", "ehs-primary", "--x", x, "--y", "tau0=0.001:0.05:5"], capsys)
    assert_one_line_error(code, err)


@needs_models
@pytest.mark.parametrize("argv", [
    ["roots", "ehs-primary", "--set", "k=abc"],
    ["roots", "ehs-primary", "--n-roots", "0"],
    ["margins", "ehs-primary", "--pade", "1,x"],
    ["margins", "ehs-primary", "--pade", "0"],
    ["simulate", "ehs-primary", "--t-end", "-1"],
    ["report", "ehs-primary", "--format", "docx"],
    ["report"],
    ["report", "ehs", "--all"],
])
def test_other_bad_values(argv, capsys, tmp_path):
    if argv[0] == "report":
        argv = argv + ["-o", str(tmp_path)]
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err)
    assert list(tmp_path.iterdir()) == []


def test_missing_model_file(capsys, tmp_path):
    code, _, err = run(["roots", str(tmp_path / "absent.toml")], capsys)
    assert_one_line_error(code, err)


def test_malformed_model_file(capsys, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("this is [not toml\n")
    code, _, err = run(["roots", str(p)], capsys)
    assert_one_line_error(code, err)


@needs_models
@pytest.mark.parametrize("argv", [
    ["roots", "ehs-primary", "--json", "{bad}/r.json"],
    ["roots", "ehs-primary", "-o", "{bad}/r.png"],
    ["chart", "ehs-primary", "--x", "k=1:10:5", "--y", "tau0=0.001:0.01:5", "-o", "{bad}/c.png"],
    ["chart", "ehs-primary", "--x", "k=1:10:5", "--y", "tau0=0.001:0.01:5", "--npz", "{bad}/c.npz"],
    ["margins", "ehs-primary", "--json", "{bad}/m.json"],
    ["simulate", "ehs-primary", "--t-end", "0.1", "--csv", "{bad}/s.csv"],
    ["report", "ehs-primary", "-o", "{bad}/sub"],
    ["models", "--json", "{bad}/m.json"],
])
def test_unwritable_output(argv, capsys, tmp_path):
    blocker = tmp_path / "file"  # a regular file: nothing can be created below it
    blocker.write_text("x")
    argv = [a.replace("{bad}", str(blocker)) for a in argv]
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@needs_models
def test_figure_suffix_checked(capsys, tmp_path):
    code, _, err = run(["roots", "ehs-primary", "-o", str(tmp_path / "r.txt")], capsys)
    assert_one_line_error(code, err)


@needs_models
def test_no_half_written_output_when_rendering_fails(capsys, tmp_path, monkeypatch):
    """A renderer that fails mid-way leaves neither the report nor a temporary file behind."""
    from delaystab import report as rep_mod

    def boom(*a, **k):
        raise RuntimeError("renderer exploded")
    monkeypatch.setattr(rep_mod, "pdf_bytes", boom)
    monkeypatch.setattr(rep_mod, "build_report", _tiny_report)
    code, _, err = run(["report", "ehs-primary", "-o", str(tmp_path)], capsys)
    assert code == 1 and "renderer exploded" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def _tiny_report(model, overrides=None, resolution="low", **kw):
    from delaystab.report.content import Paragraph, Report, Section
    r = Report(title="t", model_name="ehs-primary")
    s = Section("model", "Model and equations")
    s.add(Paragraph("x"))
    r.sections.append(s)
    return r


# --------------------------------------------------------------------------------------------
# successful runs
@needs_models
def test_models_listing(capsys, tmp_path):
    code, out, _ = run(["models"], capsys)
    assert code == 0
    from delaystab import models
    for n in models.names():
        assert n in out
    code, out, _ = run(["models", "ehs", "--json", str(tmp_path / "m.json")], capsys)
    assert code == 0 and "tau0" in out
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["models"][0]["name"] == "ehs"


@needs_models
def test_roots_json(capsys, tmp_path):
    out_json = tmp_path / "roots.json"
    code, out, err = run(["roots", "ehs-primary", "--set", "k=20", "--set", "tau0=0.05",
                          "--json", str(out_json), "--n-roots", "4"], capsys)
    assert code == 0, err
    assert "STABLE" in out
    d = json.loads(out_json.read_text())
    assert d["model"] == "ehs-primary" and d["overrides"] == {"k": 20.0, "tau0": 0.05}
    assert d["spectrum"]["certified"] is True
    # k tau0 = 2 > pi/2: unstable, and --fail-unstable turns that into exit status 1
    code, out, _ = run(["roots", "ehs-primary", "--set", "k=40", "--set", "tau0=0.05",
                        "--fail-unstable"], capsys)
    assert code == 1 and "UNSTABLE" in out
    assert not [p for p in tmp_path.iterdir() if ".part" in p.name]


@needs_models
def test_margins_json(capsys, tmp_path):
    pytest.importorskip("delaystab.frequency")
    code, out, err = run(["margins", "ehs-primary", "--set", "k=20", "--set", "tau0=0.05",
                          "--pade", "1,3", "--json", str(tmp_path / "m.json")], capsys)
    assert code == 0, err
    assert "exact" in out and "critical gain" in out
    d = json.loads((tmp_path / "m.json").read_text())
    # L = k e^{-s tau}/s: PM = pi/2 - k tau (rad), GM = pi/(2 k tau)
    import math
    assert abs(d["margins"]["pm"] - math.degrees(math.pi / 2 - 1.0)) < 1e-6
    assert abs(d["margins"]["gm"] - math.pi / 2) < 1e-6


@needs_models
def test_simulate_csv(capsys, tmp_path):
    pytest.importorskip("delaystab.simulate")
    csv_path = tmp_path / "s.csv"
    code, out, err = run(["simulate", "ehs-primary", "--t-end", "0.2", "--step", "0.01",
                          "--csv", str(csv_path)], capsys)
    assert code == 0, err
    head = csv_path.read_text().splitlines()[0]
    assert head.startswith("t,")
    assert oct(os.stat(csv_path).st_mode & 0o777) != oct(0o600)


@needs_models
def test_chart_outputs(capsys, tmp_path):
    charts = pytest.importorskip("delaystab.charts")
    if not hasattr(charts, "stability_chart"):
        pytest.skip("charts not complete")
    png, js = tmp_path / "c.png", tmp_path / "c.json"
    code, out, err = run(["chart", "ehs-primary", "--x", "k=1:60:12", "--y", "tau0=0.006:0.08:10",
                          "-o", str(png), "--json", str(js), "--quiet"], capsys)
    assert code == 0, err
    assert png.stat().st_size > 1000 and js.stat().st_size > 100
    assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json", "c.png"]


@needs_models
def test_margins_of_an_unstable_loop_have_no_delay_margin(capsys, tmp_path):
    """ehs with tau0 = 0.1 s is unstable (kτ0 far beyond π/2): DM = 0 and the read-out says the
    gain/phase figures are crossings, not margins (issue 13)."""
    js = tmp_path / "m.json"
    code, out, err = run(["margins", "ehs", "--preset", "bare", "--set", "tau0=0.1", "--json", str(js)], capsys)
    assert code == 0, err
    d = json.loads(js.read_text())
    assert d["margins"]["stable"] is False and d["margins"]["dm"] == 0
    assert "UNSTABLE" in out and "not margins" in out and "critical gain" not in out
    # the spectrum agrees independently: two roots in the right half-plane
    from delaystab import count_roots, models
    assert int(count_roots(models.get("ehs", preset="bare", tau0=0.1).linear_dde(), 0.0)) == 2


# --------------------------------------------------------------------------------------------
# issue 13/14 CLI items
@pytest.mark.parametrize("argv, fragment", [
    (["roots", "esh"], "did you mean 'ehs'"),
    (["roots", "ehs", "--set", "tau=0.01"], "did you mean 'tau0'"),
    (["roots", "ehs", "--set", "tau0=10ms"], "write 0.01"),
    (["roots", "ehs", "--set", "pa=35MPa"], "write 3.5e+07"),
    (["roots", "ehs", "--set", "k=" + "-" * 3000 + "1"], "--set k"),
    (["roots", "ehs", "--set", "k=" + "-" * 1501 + "1"], "'k'"),   # = -1: k must be > 0
    (["roots", "ehs", "--set", "k=" + "(" * 400 + "1" + ")" * 400], "--set k"),
    (["chart", "ehs", "--x", "k=1:2:20000000", "--y", "tau0=0.001:0.2:2"], "N must be"),
    (["chart", "ehs", "--x", "k=1:2:3000", "--y", "tau0=0.001:0.2:3000"], "exceed the limit"),
    (["roots", "ehs", "--preset", "nosuch"], "nosuch"),
    (["margins", "ehs", "--pade", "1000000000"], "--pade"),
])
def test_helpful_one_line_errors(argv, fragment, capsys):
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err)
    assert fragment in err, err


def test_case_insensitive_names_and_presets(capsys, tmp_path):
    js = tmp_path / "r.json"
    code, out, err = run(["roots", "EHS", "--preset", "aileron", "--json", str(js), "-q"], capsys)
    assert code == 0, err
    d = json.loads(js.read_text())
    assert d["model"] == "ehs"
    from delaystab import models
    # the aileron preset is another system than the bare rod: other roots
    bare = models.get("ehs", preset="bare").linear_dde()
    assert abs(d["spectrum"]["roots"][0][0] - float(__import__("delaystab").spectrum(bare).abscissa)) > 1e-3
    code, out, _ = run(["models", "ehs"], capsys)
    assert code == 0 and "presets" in out and "aileron" in out and "bare" in out
    assert "P1" in out and "sources:" in out and "V/m" in out  # units, sources, notes


def test_simulate_default_step_moves_the_rod_by_1_mm(capsys, tmp_path):
    """Without --step the reference step commands 1 mm of rod travel (x = kT x1 for the EHS)."""
    csv = tmp_path / "s.csv"
    code, out, err = run(["simulate", "ehs", "--preset", "bare", "--t-end", "0.4", "--csv", str(csv)], capsys)
    assert code == 0, err
    assert "1 mm of rod travel" in out and " V at t = 0" in out
    import numpy as np
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert abs(data["x1"][-1] - 1e-3) < 2e-5          # the rod has moved 1 mm (± 2 %)
    assert "x1" in out and "m/s" in out and "Pa" in out   # state units in the summary


def test_roots_table_is_the_reports(capsys):
    """roots prints the report's root table: same columns (ASCII), same rows and mode labels."""
    code, out, err = run(["roots", "ehs", "--preset", "bare"], capsys)
    assert code == 0, err
    from delaystab import models, spectrum
    from delaystab.report.tables import root_table
    model = models.get("ehs", preset="bare")
    sp = spectrum(model.linear_dde(), n_roots=12)
    cols, rows = root_table(sp, model.mode_labels(sp.roots), ascii=True)
    lines = out.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("#"))
    assert lines[head].split() == " ".join(cols).split()
    for r, ln in zip(rows, lines[head + 1:]):
        assert ln.split()[:3] == r[:3] and ln.rstrip().endswith(r[-1])
    assert "mean pressure (leakage)" in out and "position loop: dominant root -27.1311" in out


def test_simulate_prints_the_simulators_notes_and_keeps_the_spool_in_its_stroke(capsys, tmp_path):
    """A 5 V step drives the spool to its stop: the run reports it in one line from res.notes
    (the simulator's own sentence), and the CSV shows |x5| <= x5max (issue 12)."""
    import numpy as np
    csv = tmp_path / "s.csv"
    code, out, err = run(["simulate", "ehs", "--preset", "bare", "--t-end", "0.05", "--step", "5",
                          "--csv", str(csv)], capsys)
    assert code == 0, err
    notes = [ln for ln in out.splitlines() if ln.startswith("note: ")]
    assert notes and "x5 reached its upper bound" in notes[0]
    from delaystab import models
    x5max = models.get("ehs", preset="bare").parameters["x5max"]
    data = np.genfromtxt(csv, delimiter=",", names=True)
    # the stop is located by an event to the solver tolerance: 6e-7 relative seen (models: ~7e-6)
    assert np.max(np.abs(data["x5"])) <= x5max * (1 + 1e-5)
