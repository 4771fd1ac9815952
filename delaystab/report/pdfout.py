"""PDF renderer (fpdf2): real searchable text in DejaVu Sans (the TTF matplotlib ships, so τ, π, λ
print and extract as text), vector figures through fpdf2's SVG embedding (a high-dpi PNG for figures
that embed raster images), page numbers, and an outline (bookmarks) with one entry per section."""
from __future__ import annotations

import io
import os
from pathlib import Path

from .content import STATUS_LABELS, Report
from .mathsvg import svg_size_pt

_PT_TO_MM = 25.4 / 72.0

_COLORS = {
    "accent": (31, 78, 121), "muted": (85, 85, 85), "ok": (27, 107, 47), "bad": (164, 22, 26),
    "note": (243, 246, 250), "warn": (255, 244, 229), "miss": (253, 236, 236), "head": (238, 242, 247),
    "rule": (208, 212, 218),
}


def _font_dir() -> str:
    import matplotlib
    return os.path.join(matplotlib.get_data_path(), "fonts", "ttf")


def _make_pdf(report: Report, page_format="A4"):
    import logging

    from fpdf import FPDF
    # fpdf2 logs every unsupported SVG element; matplotlib's SVG is clean after mathsvg.clean_svg
    logging.getLogger("fpdf.svg").setLevel(logging.ERROR)

    class _PDF(FPDF):
        def header(self):
            if self.page_no() == 1:
                return
            self.set_font("DejaVu", "", 8)
            self.set_text_color(*_COLORS["muted"])
            self.cell(0, 5, report.title, align="L")
            self.ln(7)
            self.set_text_color(0, 0, 0)

        def footer(self):
            self.set_y(-12)
            self.set_font("DejaVu", "", 8)
            self.set_text_color(*_COLORS["muted"])
            self.cell(0, 6, f"page {self.page_no()} of {{nb}}", align="C")
            self.set_text_color(0, 0, 0)

    pdf = _PDF(orientation="P", unit="mm", format=page_format)
    pdf.set_margins(16, 14, 16)
    pdf.set_auto_page_break(True, margin=16)
    d = _font_dir()
    pdf.add_font("DejaVu", "", os.path.join(d, "DejaVuSans.ttf"))
    pdf.add_font("DejaVu", "B", os.path.join(d, "DejaVuSans-Bold.ttf"))
    pdf.add_font("DejaVu", "I", os.path.join(d, "DejaVuSans-Oblique.ttf"))
    pdf.add_font("DejaVuMono", "", os.path.join(d, "DejaVuSansMono.ttf"))
    pdf.set_title(report.title)
    pdf.set_author("delaystab")
    pdf.set_subject(report.subtitle or report.model_name)
    pdf.set_creator("delaystab (fpdf2)")
    pdf.alias_nb_pages()
    return pdf


def _text_width(pdf) -> float:
    return pdf.w - pdf.l_margin - pdf.r_margin


def _ensure_space(pdf, h: float):
    if pdf.get_y() + h > pdf.page_break_trigger:
        pdf.add_page()


def _page_height(pdf) -> float:
    return pdf.page_break_trigger - pdf.t_margin - 7  # 7 mm: the running header


def _draw(pdf, b):
    if b.kind == "paragraph":
        _paragraph(pdf, b.text, b.style)
    elif b.kind == "equation":
        _equation(pdf, b)
    elif b.kind == "table":
        _table(pdf, b)
    elif b.kind == "keyvalues":
        _table(pdf, b, kv=True)
    elif b.kind == "figure":
        _figure(pdf, b)
    elif b.kind == "bullets":
        _bullets(pdf, b)


def _bullets(pdf, block):
    """A boxed list (the assumptions): its heading, then one filled paragraph per item."""
    pdf.set_fill_color(*_COLORS["note"])
    if block.caption:
        pdf.set_font("DejaVu", "B", 9)
        pdf.multi_cell(0, 5, block.caption, fill=True, padding=(1.5, 2, 0.5, 2), new_x="LMARGIN",
                       new_y="NEXT")
    pdf.set_font("DejaVu", "", 8.5)
    for item in block.items:
        pdf.multi_cell(0, 4.4, "•  " + " ".join(str(item).split()), fill=True,
                       padding=(0.4, 2, 0.4, 3), new_x="LMARGIN", new_y="NEXT", align="L")
    pdf.set_fill_color(255, 255, 255)
    pdf.ln(2)


class _Measure:
    """Heights of blocks from a dry run on a scratch document with one very tall page (fpdf2's
    offset_rendering deep-copies the whole document per call: ~0.4 s, too slow per block)."""

    def __init__(self, report):
        self.pdf = _make_pdf(report, page_format=(210, 5000))
        self.pdf.add_page()

    def __call__(self, b) -> float:
        if b.kind == "figure":
            return _figure_size(self.pdf, b)[1] + 12
        if b.kind == "equation":  # the SVG lines have known sizes; only the text is drawn
            h = sum(wh[1] + 1.2 for wh in _equation_sizes(self.pdf, b)) + 1.5
            b = type(b)(lines=[], svg=[], number=None, text=b.text) if b.text else None
            if b is None:
                return h
        else:
            h = 0.0
        pdf = self.pdf
        if pdf.get_y() > 4000:
            pdf.add_page()
        y0 = pdf.get_y()
        _draw(pdf, b)
        return h + pdf.get_y() - y0


def _place(pdf, b, height, extra: float = 0.0):
    """Draw block ``b`` without splitting it across pages when it fits on one.

    A block that does not fit in the rest of the page starts a new page, unless it is a long
    table (it splits, with its headings repeated) and most of the page is still free.
    ``extra`` is the height of what must stay on the same page before it (a section heading).
    """
    if b.kind != "figure":  # figures shrink to fit or move themselves (see _figure)
        h = height(b) + extra
        room = pdf.page_break_trigger - pdf.get_y()
        long_table = b.kind == "table" and h > 0.6 * _page_height(pdf)
        if h > room and not (long_table and room > 0.4 * _page_height(pdf)):
            pdf.add_page()
    _draw(pdf, b)


def _paragraph(pdf, text: str, style: str):
    if style == "code":
        pdf.set_font("DejaVuMono", "", 7)
        pdf.set_fill_color(*_COLORS["note"])
        pdf.multi_cell(0, 3.4, text, fill=True, padding=(1.5, 2, 1.5, 2), new_x="LMARGIN",
                       new_y="NEXT", wrapmode="CHAR")
        pdf.set_fill_color(255, 255, 255)
        pdf.ln(1.5)
        return
    fill = {"note": "note", "warning": "warn", "missing": "miss", "failed": "miss"}.get(style)
    pdf.set_font("DejaVu", "B" if style.startswith("verdict") else "", 9.5)
    if style == "verdict-ok":
        pdf.set_text_color(*_COLORS["ok"])
    elif style in ("verdict-bad", "missing", "failed"):
        pdf.set_text_color(*_COLORS["bad"])
    if fill:
        pdf.set_fill_color(*_COLORS[fill])
        pdf.multi_cell(0, 5, text, fill=True, padding=(1.5, 2, 1.5, 2), new_x="LMARGIN", new_y="NEXT",
                       align="L")
    else:
        pdf.multi_cell(0, 5, text, new_x="LMARGIN", new_y="NEXT", align="L")
    pdf.set_text_color(0, 0, 0)
    pdf.set_fill_color(255, 255, 255)
    pdf.ln(1.5)


def _svg_image(pdf, svg: str, png, w: float, x=None):
    """Place an SVG (vector) or its PNG fallback; returns the height used."""
    sw, sh = svg_size_pt(svg)
    h = w * sh / sw if sw else w * 0.7
    # fpdf2 draws SVG paths without an explicit fill (matplotlib's glyphs) in the current fill
    # colour: make it black, or the text of figures vanishes after a tinted paragraph
    pdf.set_fill_color(0, 0, 0)
    pdf.set_draw_color(0, 0, 0)
    pdf.set_text_color(0, 0, 0)
    if png is not None:
        pdf.image(io.BytesIO(png), x=x, w=w, h=h)
        return h
    try:
        pdf.image(io.BytesIO(svg.encode("utf-8")), x=x, w=w, h=h)
    except Exception as exc:  # an SVG construct fpdf2 cannot draw: say so instead of failing
        pdf.set_font("DejaVu", "I", 8)
        pdf.set_text_color(*_COLORS["bad"])
        pdf.multi_cell(0, 4, f"[figure could not be embedded in the PDF: {type(exc).__name__}: {exc}; "
                       "see the HTML report]", new_x="LMARGIN", new_y="NEXT")
        pdf.set_text_color(0, 0, 0)
    return h


def _equation_sizes(pdf, block):
    avail = _text_width(pdf) - (16 if block.number else 0)
    sizes = []
    for svg in block.svg:
        sw, sh = svg_size_pt(svg)
        w = min(sw * _PT_TO_MM * 0.95, avail)
        sizes.append((w, w * sh / sw if sw else 6))
    return sizes


def _equation(pdf, block):
    tw = _text_width(pdf)
    num_w = 16 if block.number else 0
    avail = tw - num_w
    sizes = _equation_sizes(pdf, block)
    y0 = pdf.get_y()
    for svg, (w, h) in zip(block.svg, sizes):
        _svg_image(pdf, svg, None, w, x=pdf.l_margin + 4)
        pdf.set_y(pdf.get_y() + 1.2)
    if block.number:
        y1 = pdf.get_y()
        pdf.set_xy(pdf.l_margin + tw - num_w, (y0 + y1) / 2 - 2.5)
        pdf.set_font("DejaVu", "", 9.5)
        pdf.cell(num_w, 5, block.number, align="R")
        pdf.set_xy(pdf.l_margin, y1)
    if block.text:
        pdf.set_font("DejaVu", "I", 7.5)
        pdf.set_text_color(*_COLORS["muted"])
        pdf.set_x(pdf.l_margin + 4)
        pdf.multi_cell(avail - 4, 3.6, block.text, new_x="LMARGIN", new_y="NEXT")
        pdf.set_text_color(0, 0, 0)
    pdf.ln(1.5)


def _caption(pdf, text: str, above: bool):
    if not text:
        return
    pdf.set_font("DejaVu", "I", 8)
    pdf.set_text_color(*_COLORS["muted"])
    pdf.multi_cell(0, 4, text, new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(0, 0, 0)
    pdf.ln(0.8 if above else 2)


def _fit_widths(pdf, columns, rows, tw, size, min_w=9.0):
    """Column widths (mm) from the text: natural widths if they fit, else the wide columns shrink."""
    pad = 3.0
    n = len(columns) if columns else len(rows[0])
    nat = []
    for j in range(n):
        cells = ([str(columns[j])] if columns else []) + [str(r[j]) for r in rows if j < len(r)]
        pdf.set_font("DejaVu", "B" if columns else "", size)
        # a heading wraps only between words: its longest word must fit
        wh = max(pdf.get_string_width(wd) for wd in (str(columns[j]).split() or [""])) + pad \
            if columns else 0
        wfull = pdf.get_string_width(str(columns[j])) + pad if columns else 0
        pdf.set_font("DejaVu", "", size)
        wc = max((pdf.get_string_width(c) + pad for c in cells[1 if columns else 0:]), default=0)
        # a heading may wrap onto two lines, a data cell should not
        nat.append(max(wc, wh, min(wfull, 28.0) if wc < wfull else 0, min_w))
    total = sum(nat)
    if total <= tw:
        return nat, total
    fair = tw / n
    small = [w for w in nat if w <= fair]
    big_total = sum(w for w in nat if w > fair)
    room = tw - sum(small)
    out = [w if w <= fair else max(min_w, w * room / big_total) for w in nat]
    return out, tw


def _table(pdf, block, kv=False):
    from fpdf.fonts import FontFace
    tw = _text_width(pdf)
    if kv:
        columns, rows = None, [[str(k), str(v)] for k, v in block.items]
        size = 8.5
        align = "LEFT"
    else:
        columns = [str(c) for c in block.columns]
        rows = [[str(c) for c in r] for r in block.rows]
        al = block.align or ["l"] * len(columns)
        align = [{"l": "LEFT", "r": "RIGHT", "c": "CENTER"}.get(a, "LEFT") for a in al]
        size = 8 if len(columns) <= 6 else 7.2
    widths, tw = _fit_widths(pdf, columns, rows, tw, size)
    if kv:  # keys narrow, values take the rest of the text width
        kw_ = min(max(widths[0], 12.0), 0.45 * _text_width(pdf))
        tw = min(_text_width(pdf), max(sum(widths), 0.6 * _text_width(pdf)))
        widths = [kw_, max(tw - kw_, 20.0)]
        tw = sum(widths)
    _caption(pdf, block.caption, above=True)
    pdf.set_font("DejaVu", "", size)
    pdf.set_draw_color(*_COLORS["rule"])
    head = FontFace(emphasis="BOLD", fill_color=_COLORS["head"])
    pdf.set_fill_color(255, 255, 255)
    with pdf.table(col_widths=widths, width=tw, text_align=align,
                   first_row_as_headings=columns is not None, headings_style=head,
                   borders_layout="HORIZONTAL_LINES", line_height=size * 0.5,
                   padding=(0.6, 1.2, 0.6, 1.2), align="LEFT") as table:
        if columns is not None:
            r = table.row()
            for c in columns:
                r.cell(c)
        for row in rows:
            r = table.row()
            for c in row:
                r.cell(c)
    pdf.set_draw_color(0, 0, 0)
    pdf.ln(3)


def _figure_size(pdf, block):
    tw = _text_width(pdf) * max(min(block.width, 1.0), 0.3)
    sw, sh = svg_size_pt(block.svg)
    w = min(tw, sw * _PT_TO_MM * 1.0, 165.0)
    h = w * sh / sw if sw else w * 0.7
    max_h = min(pdf.page_break_trigger - pdf.t_margin - 20, 150.0)
    if h > max_h:
        w, h = w * max_h / h, max_h
    return w, h


def _figure(pdf, block):
    w, h = _figure_size(pdf, block)
    room = pdf.page_break_trigger - pdf.get_y() - 12
    if h > room and room >= max(0.55 * h, 55.0):
        # shrink rather than leave most of a page empty
        w, h = w * room / h, room
    _ensure_space(pdf, h + 10)
    x = pdf.l_margin + (_text_width(pdf) - w) / 2
    y = pdf.get_y()
    _svg_image(pdf, block.svg, block.png, w, x=x)
    pdf.set_y(y + h + 1.5)
    _caption(pdf, block.caption, above=False)


def pdf_bytes(report: Report) -> bytes:
    """The report as a PDF document (A4, searchable DejaVu text, vector figures).

    Parameters
    ----------
    report : Report

    Returns
    -------
    bytes
    """
    from .. import __version__
    pdf = _make_pdf(report)
    pdf.add_page()
    pdf.set_font("DejaVu", "B", 18)
    pdf.set_text_color(*_COLORS["accent"])
    pdf.multi_cell(0, 9, report.title, new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(*_COLORS["muted"])
    pdf.set_font("DejaVu", "", 9.5)
    if report.subtitle:
        pdf.multi_cell(0, 5, report.subtitle, new_x="LMARGIN", new_y="NEXT")
    meta = f"Generated {report.generated} by delaystab {__version__} · resolution: {report.resolution}"
    if report.meta.get("setting"):
        meta += " · " + report.meta["setting"]
    pdf.multi_cell(0, 5, meta, new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(0, 0, 0)
    pdf.set_draw_color(*_COLORS["accent"])
    pdf.set_line_width(0.6)
    pdf.line(pdf.l_margin, pdf.get_y() + 1, pdf.w - pdf.r_margin, pdf.get_y() + 1)
    pdf.set_line_width(0.2)
    pdf.set_draw_color(0, 0, 0)
    pdf.ln(4)
    # contents
    pdf.set_font("DejaVu", "B", 10)
    pdf.cell(0, 6, "Contents", new_x="LMARGIN", new_y="NEXT")
    pdf.set_font("DejaVu", "", 9)
    links = []
    for i, s in enumerate(report.sections, 1):
        link = pdf.add_link()
        links.append(link)
        flag = f"   [{STATUS_LABELS.get(s.status, s.status)}]" if s.status != "ok" else ""
        pdf.cell(0, 5, f"{i}. {s.title}{flag}", link=link, new_x="LMARGIN", new_y="NEXT")
    pdf.ln(3)
    height = _Measure(report)
    for i, (s, link) in enumerate(zip(report.sections, links), 1):
        # the heading stays with the start of its first block
        first = s.blocks[0] if s.status == "ok" and s.blocks else None
        h1 = height(first) if first is not None else 12.0
        # the whole first block when it fits on a page (it would move to the next page anyway),
        # else its start (a long table splits)
        need = 14 + (h1 if h1 <= _page_height(pdf) - 14 else 50.0)
        _ensure_space(pdf, need)
        pdf.set_link(link, y=pdf.get_y(), page=pdf.page_no())
        pdf.start_section(f"{i}. {s.title}", level=0)
        pdf.set_font("DejaVu", "B", 13)
        pdf.set_text_color(*_COLORS["accent"])
        title = f"{i}. {s.title}" + (f"  [{STATUS_LABELS.get(s.status, s.status)}]" if s.status != "ok" else "")
        pdf.multi_cell(0, 7, title, new_x="LMARGIN", new_y="NEXT")
        pdf.set_draw_color(*_COLORS["rule"])
        pdf.line(pdf.l_margin, pdf.get_y(), pdf.w - pdf.r_margin, pdf.get_y())
        pdf.set_draw_color(0, 0, 0)
        pdf.set_text_color(0, 0, 0)
        pdf.ln(2.5)
        if s.status != "ok":
            _paragraph(pdf, s.message, "note" if s.status == "na" else "missing")
        for b in s.blocks:
            _place(pdf, b, height)
        pdf.ln(3)
    return bytes(pdf.output())


def render_pdf(report: Report, path) -> Path:
    """Write the report as PDF (through ``delaystab._io``).

    Parameters
    ----------
    report : Report
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path
    """
    from .._io import atomic_write_bytes
    path = Path(path)
    atomic_write_bytes(path, pdf_bytes(report))
    return path
