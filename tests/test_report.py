"""Reports of every paper model at reduced resolution: HTML parsed, PDF text extracted."""
from __future__ import annotations

import functools
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from delaystab.report import SECTION_TITLES, build_report, render_html, render_pdf
from delaystab.report.content import Paragraph, Report, Section

models = pytest.importorskip("delaystab.models")
NAMES = list(models.names())


class _Scan(HTMLParser):
    """Collects what the checks need: section ids/titles, figures and their children, URLs."""

    def __init__(self):
        super().__init__()
        self.sections = {}
        self.h2 = []
        self._in_h2 = False
        self.figures = []          # per <figure>: list of child tags
        self._fig = None
        self.urls = []             # every src/href/url() value
        self.tags = set()
        self.text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "section":
            self.sections[a.get("id")] = a.get("class", "")
        if tag == "h2":
            self._in_h2 = True
            self.h2.append("")
        if tag == "figure":
            self._fig = []
            self.figures.append(self._fig)
        elif self._fig is not None and tag in ("svg", "img", "object", "embed", "iframe"):
            self._fig.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "xlink:href", "srcset", "action", "data") and v:
                self.urls.append(v)
            if k == "style" and v:
                self.urls += re.findall(r"url\(([^)]*)\)", v)

    def handle_endtag(self, tag):
        if tag == "h2":
            self._in_h2 = False
        if tag == "figure":
            self._fig = None

    def handle_data(self, data):
        if self._in_h2:
            self.h2[-1] += data
        self.text.append(data)


def _external(u: str) -> bool:
    u = u.strip().strip("'\"").lower()
    return u.startswith(("http:", "https:", "//", "ftp:", "file:", "data:text/html"))


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Every paper model through the CLI's --all path, reduced resolution, HTML and PDF."""
    from delaystab import cli
    out = tmp_path_factory.mktemp("reports")
    code = cli.main(["report", "--all", "-o", str(out), "--resolution", "low", "--quiet", "--jobs", "2",
                     "--json", str(out / "summary.json")])
    return out, code


def test_all_reports_written(reports):
    out, code = reports
    assert code in (0, 1)  # 1 = some analysis reported a failure in its section (checked below)
    for n in NAMES:
        assert (out / f"{n}.html").stat().st_size > 10_000
        assert (out / f"{n}.pdf").stat().st_size > 10_000
    assert not [p for p in out.iterdir() if ".part" in p.name or p.name.startswith(".")]


def test_every_paper_model_is_confirmed_by_simulation(reports):
    """The simulation check confirms every paper model (reproducible verdicts: check_model), the
    command exits 0, and each summary has the step figures of the 1 mm rod step."""
    out, code = reports
    data = json.loads((out / "summary.json").read_text())["models"]
    assert sorted(data) == sorted(NAMES)
    for name, s in data.items():
        assert s["validation"] == "confirmed", (name, s["validation_reason"])
        if name == "ehs-two-delays":   # steady sliding: no step figures, and it says why
            assert s["step"] is None and "sliding" in s["missing"]["step"]
            continue
        if s["stable"] is False:       # no step figures of an unstable loop, and it says why
            assert s["step"] is None and "unstable" in s["missing"]["step"], name
            continue
        st = s["step"]
        assert st["rise_time"] > 0, name
        if st["settling_time"] is None:   # lightly damped: 2 % settling takes ~4/|Re p| > the run
            assert 4.0 / abs(s["position_root"][0]) > st["t_end"], name
            continue
        assert st["settling_time"] > st["rise_time"], name
        # the settled rod sits where the nonlinear equilibrium for this reference puts it (the droop of
        # null leakage, pressure feedback and the aerodynamic spring; zero for the primary models),
        # found by the model's static root-finder, not by integration
        from delaystab import models
        m = models.get(name)
        p = m.resolve()
        droop = 1e-3 - m._x1_from_reference(p, 1e-3 * p["kT"]) if hasattr(m, "_x1_from_reference") else 0.0
        assert abs(st["steady_state_error"] - droop) < 2e-6, (name, st["steady_state_error"], droop)
    assert code == 0


@pytest.mark.parametrize("name", NAMES)
def test_html(reports, name):
    out, _ = reports
    html = (out / f"{name}.html").read_text(encoding="utf-8")
    scan = _Scan()
    scan.feed(html)
    # every section, in order, with its title
    assert list(scan.sections) == list(SECTION_TITLES)
    for title in SECTION_TITLES.values():
        assert any(title in h for h in scan.h2), title
    # figures are inline SVG only, and there are some (equations, spectrum, margins at least)
    assert len(scan.figures) >= 3
    for children in scan.figures:
        assert children and set(children) == {"svg"}, children
    assert "img" not in scan.tags and "script" not in scan.tags and "link" not in scan.tags
    # nothing that a browser would fetch
    assert not [u for u in scan.urls if _external(u)]
    assert not re.search(r"url\(\s*['\"]?https?:", html)
    assert "http://" not in html and "https://" not in html
    # every internal link points at an existing id
    ids = set(re.findall(r'\bid="([^"]+)"', html))
    for u in scan.urls:
        if u.startswith("#"):
            assert u[1:] in ids, u
    # the paper's equation numbers of the model are present
    from delaystab.report.equations import equations_for
    for number, _, _ in equations_for(name):
        if number:
            assert f">{number}<" in html


@functools.lru_cache(maxsize=None)
def _pdf_pages(path: str, mtime_ns: int) -> tuple:
    """The text of every page (extracted once per file version: several tests read each PDF)."""
    pypdf = pytest.importorskip("pypdf")
    return tuple(p.extract_text() or "" for p in pypdf.PdfReader(path).pages)


def _pdf_text(path):
    pages = _pdf_pages(str(path), Path(path).stat().st_mtime_ns)
    return len(pages), "\n".join(pages)


def _norm(s):
    return re.sub(r"\s+", "", s)


@pytest.mark.parametrize("name", NAMES)
def test_pdf(reports, name):
    out, _ = reports
    pages, text = _pdf_text(out / f"{name}.pdf")
    assert 3 <= pages <= 40
    flat = _norm(text)
    for title in SECTION_TITLES.values():
        assert _norm(title) in flat, title
    assert f"page1of{pages}" in flat and f"page{pages}of{pages}" in flat
    # Unicode text is real text
    assert "τ0" in text or "τ" in text
    # the assumptions box is in the PDF too (it was once dropped there): heading and a sentence
    assert "Assumptions" in flat and _norm("Parameters: preset") in flat
    # the numbers of the margins table are in the PDF text
    rep_margins = _margins_cells(out / f"{name}.html")
    assert rep_margins, "no margins table in the HTML"
    for cell in rep_margins:
        assert _norm(cell) in flat, cell


def _margins_cells(html_path):
    """The numeric cells of the first margins table of the HTML report."""
    html = html_path.read_text(encoding="utf-8")
    m = re.search(r'<section id="margins".*?</section>', html, re.S)
    if not m or 'sec-ok' not in m.group(0)[:200]:
        return ["Margins"]  # the section is marked missing/failed: its title is checked instead
    table = re.search(r"<table[^>]*>.*?</table>", m.group(0), re.S)
    cells = re.findall(r'<td class="r"[^>]*>([^<]+)</td>', table.group(0))
    return [c for c in cells if re.search(r"\d", c)]


@pytest.mark.parametrize("name", NAMES)
def test_sections_computed_or_explained(reports, name):
    """Each section is either computed or says in words why not (never silently empty)."""
    out, _ = reports
    html = (out / f"{name}.html").read_text(encoding="utf-8")
    for sid in SECTION_TITLES:
        body = re.search(rf'<section id="{sid}" class="section sec-(\w+)">(.*?)</section>', html, re.S)
        assert body, sid
        status, content = body.group(1), body.group(2)
        if status != "ok":
            assert "Not computed" in content or "failed" in content
        else:
            assert re.search(r"<(p|table|figure|div)", content), sid


def test_failing_sections_are_reported(tmp_path, monkeypatch):
    """A section whose analysis raises is marked failed with the error; the others still build,
    the summary and the conclusion say what is missing, and an error that is a bug propagates."""
    from delaystab.report.context import Context
    from delaystab.report.sections import spectrum as spectrum_section

    def broken(sec, ctx):
        raise RuntimeError("simulated failure of the spectrum")

    def chart_fails(self):
        return self._get("chart", lambda: (_ for _ in ()).throw(ValueError("chart exploded")))
    monkeypatch.setattr(spectrum_section, "build", broken)
    monkeypatch.setattr(Context, "chart", property(chart_fails))
    rep = build_report("ehs-primary", resolution="low")
    assert rep.section("spectrum").status == "failed"
    assert "simulated failure" in rep.section("spectrum").message
    assert rep.section("chart").status == "failed"
    assert "chart exploded" in rep.section("chart").message
    assert rep.section("margins").status == "ok"
    html = tmp_path / "r.html"
    pdf = tmp_path / "r.pdf"
    render_html(rep, html)
    render_pdf(rep, pdf)
    h = html.read_text(encoding="utf-8")
    assert "simulated failure of the spectrum" in h and "chart exploded" in h
    _, text = _pdf_text(pdf)
    assert "simulatedfailure" in _norm(text)
    summary_text = " ".join(b.text for b in rep.section("summary").blocks if hasattr(b, "text"))
    assert "Sections that failed" in summary_text and "Spectrum" in summary_text

    def bug(sec, ctx):
        raise AttributeError("a bug, not an analysis failure")
    monkeypatch.setattr(spectrum_section, "build", bug)
    with pytest.raises(AttributeError):
        build_report("ehs-primary", resolution="low")


def test_report_api_minimal(tmp_path):
    r = Report(title="delaystab report: x", model_name="x")
    s = Section("model", "Model and equations")
    s.add(Paragraph("τ0 = 0.01 s, kτ0 < π/2, λ ∈ ℂ"))
    r.sections.append(s)
    render_html(r, tmp_path / "x.html")
    render_pdf(r, tmp_path / "x.pdf")
    _, text = _pdf_text(tmp_path / "x.pdf")
    assert "λ ∈ ℂ" in text and "kτ0 < π/2" in text


# --------------------------------------------------------------------------------------------
# figures read back: every figure's labels (kept as aria-labels of the SVG text groups) state
# the quantity and its unit
# each required label: parts that must all occur in one label (a tuple part: any of them)
FIGURE_LABELS = {
    "Rightmost characteristic roots": [("Re λ", "1/s"), ("Im λ", "rad/s")],
    "Stability chart": [("spectral abscissa", "1/s"), ("tau_0", "[s]")],
    "Bode diagram": [("|L", "dB"), (("arg", "phase"), ("deg", "°")), ("ω", "rad/s")],
    "Nyquist curve": [("Re L",), ("Im L",)],
    "Free response of the linearisation": [("t", "[s]")],
    "Rod position x1": [("x1", "[m]"), ("t", "[s]")],
}


def _figures(html):
    out = []
    for fig in re.findall(r"<figure[^>]*>(.*?)</figure>", html, re.S):
        cap = re.search(r"<figcaption>(.*?)</figcaption>", fig, re.S)
        out.append((cap.group(1) if cap else "", re.findall(r'aria-label="([^"]*)"', fig)))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_figures_have_labelled_axes_with_units(reports, name):
    out, _ = reports
    figs = _figures((out / f"{name}.html").read_text(encoding="utf-8"))
    seen = set()
    for caption, labels in figs:
        assert labels, f"figure without any text: {caption[:60]}"
        for prefix, required in FIGURE_LABELS.items():
            if caption.startswith(prefix):
                seen.add(prefix)
                for parts in required:
                    alts = [p if isinstance(p, tuple) else (p,) for p in parts]
                    assert any(all(any(a in lab for a in alt) for alt in alts) for lab in labels), \
                        (name, prefix, parts, labels)
        # the caption itself states units or says what is dimensionless
        assert re.search(r"\[|in (1/s|rad/s|s|dB)|units|Re L|\((m|s|1/s|rad/s)\)", caption), caption
    assert {"Rightmost characteristic roots", "Stability chart"} <= seen


@pytest.mark.parametrize("name", NAMES)
def test_pdf_keeps_notes_and_code_blocks_on_one_page(reports, name):
    """A note or code block is never split across two PDF pages."""
    out, _ = reports
    path = out / f"{name}.pdf"
    pages = [_norm(p) for p in _pdf_pages(str(path), path.stat().st_mtime_ns)]
    html = (out / f"{name}.html").read_text(encoding="utf-8")
    import html as _html
    blocks = re.findall(r'<pre class="code">(.*?)</pre>', html, re.S) + \
        re.findall(r'<p class="note">(.*?)</p>', html, re.S)
    assert blocks
    for raw in blocks:
        text = _html.unescape(raw)
        flat = _norm(text)
        head, tail = flat[:16], flat[-16:]
        on = [i for i, p in enumerate(pages) if head in p]
        assert on, head
        assert any(tail in pages[i] for i in on), f"block split across pages: {text[:80]!r}"


def test_phone_width_tables_wrap_or_show_that_they_scroll(reports):
    """Tables with text columns become one card per row on a phone; wide numeric tables carry
    a visible scroll cue (the CSS is in the page: no script, no network)."""
    out, _ = reports
    html = (out / "ehs.html").read_text(encoding="utf-8")
    assert re.search(r'<table class="stack">\s*<caption>Model parameters', html)
    assert "data-label=" in html and "table.stack td::before" in html
    assert 'class="scrollhint"' in html and "background-attachment: local" in html
