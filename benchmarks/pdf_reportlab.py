"""The certificate and campaign PDFs on reportlab's platypus: the alternative measured by
``benchmarks/pdf_layout.py`` against the package's own typesetter (``reports/pdf.py``).

Not part of the package (reportlab and svglib are not its dependencies). The same content in
the same order as ``reports/pdf.py`` lays out: title, headings kept with the first lines of
what follows, paragraphs, tables with wrapping columns (the package's own column widths) and
a repeated header, the verdict box, figures (each drawn once, rendered to SVG by matplotlib
and converted by svglib, so they stay vector graphics) with their captions, the appendix and
"page k of n" footers. What it leaves out, and the package has: text outside the PDF core
fonts' encoding (drawn with DejaVu Sans there), ``SOURCE_DATE_EPOCH`` (reportlab's
``invariant`` writes a fixed date of 2000-01-01), and the HTML's SVGs cropped from the
placed figures (here the SVGs of :func:`figure_files` are standalone renders, which differ
byte-wise from the crops: other clip-path ids).
"""

from __future__ import annotations

import io
import textwrap
from pathlib import Path
from xml.sax.saxutils import escape

import matplotlib
from matplotlib.backends.backend_pdf import FigureCanvasPdf
from reportlab import rl_config
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle
from reportlab.lib.units import inch
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen import canvas as rl_canvas
from reportlab.platypus import (BaseDocTemplate, CondPageBreak, Frame, HRFlowable,
                                NextPageTemplate, PageBreak, PageTemplate, Paragraph,
                                SimpleDocTemplate, Spacer, Table as RLTable, TableStyle)
from svglib.svglib import svg2rlg

from bearingcert.campaigns.report import _context, _pdf_lines, campaign_figures
from bearingcert.reports.common import _STATUS_COLOURS, _VERDICT_COLOURS, _numbers, _plans
from bearingcert.reports.content import source_date
from bearingcert.reports.figures import standalone
from bearingcert.reports.pdf import _column_widths
from bearingcert.reports.plots import figure_svg, report_style
from bearingcert.reports.sections import report_sections

__all__ = ["render_pdf", "render_campaign_pdf", "figure_files"]

rl_config.invariant = 1
_FONTS = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
for _name, _file in (("DejaVuSans", "DejaVuSans.ttf"), ("DejaVuSans-Bold", "DejaVuSans-Bold.ttf"),
                     ("DejaVuSans-Oblique", "DejaVuSans-Oblique.ttf")):
    pdfmetrics.registerFont(TTFont(_name, str(_FONTS / _file)))


def _style(size, bold=False, colour="#1b1f23", **kw):
    return ParagraphStyle(f"s{size}{bold}{colour}", fontName="Helvetica-Bold" if bold else "Helvetica",
                          fontSize=size, leading=size * 1.32, textColor=colour, **kw)


TITLE, H2, H3 = _style(15, True), _style(12.5, True, spaceBefore=9), _style(10, True, spaceBefore=9)
BODY, CAPTION = _style(9, spaceAfter=4), _style(8, colour="#57606a", spaceAfter=4)
CELL, HEAD = _style(7.4), _style(7.4, True)
W, H = A4
LEFT, RIGHT, TOP, BOTTOM = 0.7 * inch, 0.7 * inch, 0.6 * inch, 0.75 * inch
TEXT_WIDTH = W - LEFT - RIGHT


def _p(text, style):
    return Paragraph(escape(str(text)).replace("\n", "<br/>"), style)


def _heading(text, style=H2):
    out = [_p(text, style)]
    if style is H2:
        out.append(HRFlowable(width="100%", thickness=0.6, color=colors.HexColor("#d0d7de"),
                              spaceBefore=1, spaceAfter=6))
    return out


def _kept(story, pending, block, need):
    """``block`` after the ``pending`` headings, which start a page when ``need`` points of
    the block do not fit below them."""
    heads = sum(f.wrap(TEXT_WIDTH, H)[1] + f.getSpaceBefore() + f.getSpaceAfter() for f in pending)
    story += [CondPageBreak(heads + need), *pending, *block]
    pending.clear()


def _h(f):
    return f.wrap(TEXT_WIDTH, H)[1] + f.getSpaceBefore() + f.getSpaceAfter()


def _table(table):
    """The table's flowables and the height that must fit below its heading."""
    cells = [list(table.header)] + [list(r) for r in table.rows]
    natural = [max(pdfmetrics.stringWidth(str(r[k]), "Helvetica-Bold" if i == 0 else "Helvetica",
                                          7.4) for i, r in enumerate(cells)) + 6.5
               for k in range(len(table.header))]
    widths = _column_widths(natural, set(table.wrapping), TEXT_WIDTH)
    show_header = any(table.header)
    status = table.header.index("status") if "status" in table.header else None
    data = [[_p(c, HEAD) for c in table.header]] if show_header else []
    for row in table.rows:
        data.append([_p(c, _style(7.4, True, _STATUS_COLOURS.get(str(c), "#1b1f23")))
                     if k == status else _p(c, CELL) for k, c in enumerate(row)])
    style = [("LINEBELOW", (0, 0), (-1, -1), 0.5, colors.HexColor("#d0d7de")),
             ("VALIGN", (0, 0), (-1, -1), "TOP"), ("LEFTPADDING", (0, 0), (-1, -1), 3),
             ("RIGHTPADDING", (0, 0), (-1, -1), 3), ("TOPPADDING", (0, 0), (-1, -1), 2),
             ("BOTTOMPADDING", (0, 0), (-1, -1), 3)]
    if show_header:
        style.append(("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#f6f8fa")))
    t = RLTable(data, colWidths=widths, repeatRows=1 if show_header else 0, hAlign="LEFT",
                style=TableStyle(style))
    cap = [_p(table.caption, CAPTION)] if table.caption else []
    whole = _h(t) + sum(map(_h, cap))
    if whole <= 0.4 * (H - TOP - BOTTOM):
        return [CondPageBreak(whole), *cap, t, Spacer(1, 9)], whole  # a short table: one page
    first = sum(map(_h, cap)) + sum(t._rowHeights[:2])
    return [CondPageBreak(first), *cap, t, Spacer(1, 9)], first


def _box(word, headline, verdict):
    fill, edge = _VERDICT_COLOURS.get(verdict, ("#ffffff", "#000000"))
    t = RLTable([[[_p(word, _style(15, True, edge)), Spacer(1, 4), _p(headline, BODY)]]],
                colWidths=[TEXT_WIDTH], style=TableStyle([
                    ("BACKGROUND", (0, 0), (-1, -1), colors.HexColor(fill)),
                    ("BOX", (0, 0), (-1, -1), 2, colors.HexColor(edge)),
                    ("ROUNDEDCORNERS", [3, 3, 3, 3]), ("LEFTPADDING", (0, 0), (-1, -1), 10),
                    ("TOPPADDING", (0, 0), (-1, -1), 8)]))
    return [t, Spacer(1, 9)], _h(t)


def _figure(plan, number):
    with report_style():
        svg = figure_svg(standalone(plan), plan.key)
    drawing = svg2rlg(io.BytesIO(svg.encode()))
    drawing.hAlign = "CENTER"
    caption = _p(f"Figure {number}. {plan.caption}", CAPTION)
    need = drawing.height + _h(caption)
    return [CondPageBreak(need), drawing, caption, Spacer(1, 6)], need


def _paragraph(text):
    p = _p(text, BODY)
    return [p], min(_h(p), 3 * BODY.leading)


class _NumberedCanvas(rl_canvas.Canvas):
    """Footer 'page k of n': pages kept until the end (n known)."""

    def __init__(self, *a, name="", **kw):
        super().__init__(*a, **kw)
        self._pages, self._name = [], name

    def showPage(self):
        self._pages.append(dict(self.__dict__))
        self._startPage()

    def save(self):
        for k, state in enumerate(self._pages, start=1):
            self.__dict__.update(state)
            self.setFont("Helvetica", 7)
            self.setFillColor(colors.HexColor("#57606a"))
            self.drawString(LEFT, 0.42 * inch, f"bearingcert report: {self._name}")
            self.drawRightString(W - RIGHT, 0.42 * inch, f"page {k} of {len(self._pages)}")
            super().showPage()
        super().save()


def render_pdf(certificate, figures=None):
    """The certificate's PDF (``reports.render_pdf``'s signature)."""
    plans = _plans(certificate, figures)
    by_key = {p.key: p for p in plans}
    sections = report_sections(certificate, tuple(by_key))
    numbers = _numbers(sections)
    date = source_date()
    story = [_p(f"bearingcert report: {certificate.name}", TITLE)]
    if certificate.spec.description:
        story.append(_p(certificate.spec.description, CAPTION))
    if date is not None:
        story.append(_p(f"Generated {date.strftime('%Y-%m-%d %H:%M:%S UTC')}", CAPTION))
    appendix, pending = [], []

    def add(block):
        _kept(story, pending, *block)

    for number, sec in enumerate(sections, start=1):
        pending += _heading(f"{number}. {sec.title}")
        paras = sec.paragraphs
        if sec.key == "verdict":
            add(_box(certificate.verdict.upper(), certificate.headline, certificate.verdict))
            paras = paras[2:]
        for para in paras:
            add(_paragraph(para))
        for key in sec.figures:
            add(_figure(by_key[key], numbers[key]))
        for table in sec.tables:
            if table.collapsed:
                appendix.append((sec.title, table))
                add(_paragraph(f"({table.caption or 'Details'} — in the appendix, "
                               f"A.{len(appendix)}.)"))
            else:
                add(_table(table))
        for para in sec.after:
            add(_paragraph(para))
    if appendix:
        pending += _heading("Appendix: details")
        for k, (title, table) in enumerate(appendix, start=1):
            pending += _heading(f"A.{k} {title}", H3)
            add(_table(table))
    buf = io.BytesIO()
    doc = SimpleDocTemplate(buf, pagesize=A4, leftMargin=LEFT, rightMargin=RIGHT, topMargin=TOP,
                            bottomMargin=BOTTOM, title=f"bearingcert report: {certificate.name}",
                            subject=f"verdict: {certificate.verdict}",
                            creator=f"bearingcert {certificate.versions.get('bearingcert', '?')}")
    doc.build(story, canvasmaker=lambda *a, **kw: _NumberedCanvas(*a, name=certificate.name, **kw))
    return buf.getvalue()


def figure_files(certificate, figures=None):
    """``figures/<key>.svg`` and ``.pdf`` text and bytes: each figure drawn once, on its own."""
    svgs, pdfs = {}, {}
    with report_style():
        for plan in _plans(certificate, figures):
            fig = standalone(plan)
            svgs[plan.key] = figure_svg(fig, plan.key)
            buf = io.BytesIO()
            FigureCanvasPdf(fig).print_figure(buf, format="pdf", metadata={"CreationDate": None})
            pdfs[plan.key] = buf.getvalue()
    return svgs, pdfs


def render_campaign_pdf(result, figures=None):
    """``campaign.pdf`` (``campaigns.report.render_campaign_pdf``'s signature)."""
    figures = campaign_figures(result) if figures is None else figures
    ctx = _context(result)
    styles = {"title": _style(14, True), "h2": _style(11, True, spaceBefore=6), "body": _style(9),
              "alert": _style(9, True, "#cf222e"),
              "mono": ParagraphStyle("mono", fontName="Courier", fontSize=7, leading=9.5)}
    story = [_p(text, styles[style]) if text else Spacer(1, 12)
             for text, style in _pdf_lines(result, ctx)]
    templates = [PageTemplate("text", [Frame(LEFT, 50, TEXT_WIDTH, H - 100)], pagesize=A4)]
    for key, (fig, caption) in figures.items():
        w, h = (72 * v for v in fig.get_size_inches())
        templates.append(PageTemplate(key, [Frame(0, 0, w, h, 0, 0, 0, 0)], pagesize=(w, h)))
        fig.text(0.01, 0.005, textwrap.shorten(caption, 160), fontsize=6, color="#57606a")
        with report_style():
            story += [NextPageTemplate(key), PageBreak(),
                      svg2rlg(io.BytesIO(figure_svg(fig, key).encode()))]
    buf = io.BytesIO()
    BaseDocTemplate(buf, pagesize=A4, pageTemplates=templates,
                    title=f"bearingcert campaign: {ctx['name']}").build(story)
    return buf.getvalue()
