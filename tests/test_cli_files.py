"""The CLI and files/signals (issue 14): outputs through links and special files, /dev/stdout,
SIGTERM and Ctrl-C leave no partial files and stop promptly, nothing is created before an
argument error, and files in the working directory do not shadow the built-in models."""
from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from delaystab import cli

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def run(argv, capsys):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _py(code, *args, **kw):
    return subprocess.Popen([sys.executable, "-c", code, *args], env=ENV, cwd=kw.pop("cwd", None),
                            **kw)


def test_json_to_dev_stdout_is_the_json(tmp_path):
    r = subprocess.run([sys.executable, "-m", "delaystab", "roots", "ehs-primary", "-q", "--json",
                        "/dev/stdout"], capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["model"] == "ehs-primary"


def test_dev_stdout_redirected_to_a_file_appends_after_the_text(tmp_path):
    out = tmp_path / "out.txt"
    with open(out, "w") as fh:
        r = subprocess.run([sys.executable, "-m", "delaystab", "roots", "ehs-primary", "--json",
                            "/dev/stdout"], stdout=fh, stderr=subprocess.PIPE, text=True, env=ENV,
                           timeout=120)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    start = text.index("{")
    data, end = json.JSONDecoder().raw_decode(text[start:])
    assert data["model"] == "ehs-primary"                # the JSON is whole ...
    assert "STABLE" in text[:start] + text[start + end:]   # ... and so is the printed text


def test_dev_full_is_an_error_and_stays_a_device(capsys):
    code, _, err = run(["roots", "ehs-primary", "-q", "--json", "/dev/full"], capsys)
    assert code == 1 and "No space left" in err and len(err.strip().splitlines()) == 1
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_symlink_output_writes_its_target(capsys, tmp_path):
    target = tmp_path / "t.json"
    target.write_text("{}")
    link = tmp_path / "l.json"
    link.symlink_to(target)
    code, _, err = run(["roots", "ehs-primary", "-q", "--json", str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and json.loads(target.read_text())["model"] == "ehs-primary"


def test_fifo_without_reader_refused_before_work(capsys, tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    code, _, err = run(["roots", "ehs-primary", "-q", "--json", str(fifo)], capsys)
    assert code == 2 and "no reader" in err and time.monotonic() - t0 < 30
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


@pytest.mark.parametrize("argv", [["report", "nosuch", "-o", "{d}/a/b/c"],
                                  ["report", "ehs", "--jobs", "0", "-o", "{d}/rj"],
                                  ["report", "ehs", "--set", "nope=1", "-o", "{d}/x"],
                                  ["report", "ehs", "--format", "docx", "-o", "{d}/x"]])
def test_no_directory_before_an_argument_error(argv, capsys, tmp_path):
    code, _, err = run([a.replace("{d}", str(tmp_path)) for a in argv], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_files_in_the_working_directory_do_not_shadow_builtin_models(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ehs-primary").write_text("not a model [")
    (tmp_path / "mhs-primary").mkdir()
    for name in ("ehs-primary", "mhs-primary", "EHS-Primary"):
        code, out, err = run(["roots", name, "-q"], capsys)
        assert code == 0, err
    # an argument that looks like a path is a file
    code, _, err = run(["roots", "./ehs-primary"], capsys)
    assert code == 2 and "model file" in err
    code, _, err = run(["roots", "./mhs-primary"], capsys)
    assert code == 2 and "directory" in err


def test_sigterm_while_saving_a_figure_leaves_no_part_file(tmp_path):
    """SIGTERM in the middle of writing the chart image: exit 143, no .part file, no image."""
    code = (
        "import sys, time\n"
        "import matplotlib; matplotlib.use('Agg')\n"
        "import matplotlib.figure as mf\n"
        "def slow(self, fname, *a, **k):\n"
        "    open(fname, 'wb').write(b'half an image')\n"
        "    print('SAVING', flush=True)\n"
        "    time.sleep(60)\n"
        "mf.Figure.savefig = slow\n"
        "from delaystab.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n")
    p = _py(code, "chart", "ehs-primary", "--x", "k=1:60:6", "--y", "tau0=0.005:0.08:6", "-o",
            str(tmp_path / "big.png"), "-q", stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True)
    try:
        line = p.stdout.readline()
        assert line.strip() == "SAVING", p.stderr.read()
        p.send_signal(signal.SIGTERM)
        rc = p.wait(30)
    finally:
        p.kill()
    assert rc == 143
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_during_report_all_stops_promptly_and_writes_nothing_more(tmp_path):
    """SIGINT while the workers of report --all build: exit 130 within seconds, and no worker
    writes afterwards (each report is built in ~1 s here: build_report is replaced by a stub that
    the forked workers inherit, so the test exercises the CLI's pool, not the analyses)."""
    out = tmp_path / "r"
    code = (
        "import signal, sys, time\n"
        # the suite may run with SIGINT ignored (a background job): give the CLI a live Ctrl-C
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import delaystab.report as rep\n"
        "from delaystab.report.content import Paragraph, Report, Section\n"
        "def slow_build(model, overrides=None, resolution='low', **kw):\n"
        "    time.sleep(1.0)\n"
        "    r = Report(title='t', model_name=model.name)\n"
        "    s = Section('model', 'Model'); s.add(Paragraph('x')); r.sections.append(s)\n"
        "    r.summary = {'validation': 'confirmed'}\n"
        "    return r\n"
        "rep.build_report = slow_build\n"
        "from delaystab.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n")
    p = _py(code, "report", "--all", "-o", str(out), "--format", "html", "--jobs", "2",
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out.exists() and any(out.iterdir())):
            time.sleep(0.02)
        assert out.exists(), "no report was written"
        p.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        rc = p.wait(30)
        stopped = time.monotonic() - t0
    finally:
        p.kill()
    assert rc == 130 and stopped < 3.0, (rc, stopped)
    written = sorted(q.name for q in out.iterdir())
    time.sleep(2.5)  # a surviving worker would have finished and written by now
    assert sorted(q.name for q in out.iterdir()) == written
    assert len([n for n in written if n.endswith(".html")]) < 7
    assert not [n for n in written if ".part" in n]
