"""HTML renderer: one self-contained file (inline SVG figures, inline styles, no external URL)."""
from __future__ import annotations

import re
from pathlib import Path

from markupsafe import Markup

from .content import STATUS_LABELS, Report

_TEMPLATES = Path(__file__).with_name("templates")
WIDE_FIGURE_PX = 760  # intrinsic width above which a figure scrolls on a phone instead of shrinking


def inline_svg(svg: str) -> Markup:
    """SVG text prepared for inlining in HTML5: no namespace URLs, plain href, scalable size."""
    s = re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", svg)
    s = s.replace("xlink:href=", "href=")
    # scale with the page: keep the intrinsic size as max-width, height from the viewBox
    m = re.match(r'<svg\b([^>]*)>', s)
    if m:
        attrs = m.group(1)
        w = re.search(r'\bwidth="([\d.]+)pt"', attrs)
        new = re.sub(r'\s(width|height)="[^"]*"', "", attrs)
        px = float(w.group(1)) * 4 / 3 if w else 0.0
        style = f' style="--w:{px:.1f}px;max-width:var(--w);width:100%;height:auto"' if w else ""
        # a multi-panel figure keeps a legible size on a phone and scrolls (see the CSS)
        wide = ' class="wide"' if px > WIDE_FIGURE_PX else ""
        s = f"<svg{new}{style}{wide} role=\"img\">" + s[m.end():]
    return Markup(s)


def _env():
    import jinja2
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(_TEMPLATES)),
                             autoescape=jinja2.select_autoescape(["html", "j2"]),
                             trim_blocks=False, lstrip_blocks=False, undefined=jinja2.StrictUndefined)
    env.filters["inline_svg"] = inline_svg
    return env


def html_string(report: Report) -> str:
    """The report as one self-contained HTML document.

    Parameters
    ----------
    report : Report

    Returns
    -------
    str
        HTML5 with inline SVG figures and inline styles; no external URL.
    """
    from .. import __version__
    return _env().get_template("report.html.j2").render(report=report, version=__version__,
                                                        status_label=STATUS_LABELS)


def render_html(report: Report, path) -> Path:
    """Write the report as one self-contained HTML file (through ``delaystab._io``).

    Parameters
    ----------
    report : Report
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path
    """
    from .._io import atomic_write_text
    path = Path(path)
    atomic_write_text(path, html_string(report))
    return path
