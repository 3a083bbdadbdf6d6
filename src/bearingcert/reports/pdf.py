"""The PDF report: a page typesetter on matplotlib (core fonts, wrapped text, tables) and the
figures copied onto its pages; kept against reportlab (docs/architecture.md, benchmarks/)."""

from __future__ import annotations

import io
import logging
from collections.abc import Iterable, Mapping, Sequence
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
from matplotlib.backends.backend_pdf import Name, Op, PdfFile, PdfPages, RendererPdf
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.patches import FancyBboxPatch, Rectangle

from bearingcert.reports.content import Table, source_date
from bearingcert.reports.sections import report_sections
from bearingcert.reports.figures import FIGURE_WIDTH, ReportFigure
from bearingcert.reports.plots import report_style

from bearingcert.reports.common import _STATUS_COLOURS, _VERDICT_COLOURS, _numbers, _plans

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["render_pdf"]

# --------------------------------------------------------------------------- PDF text


@lru_cache(maxsize=4)
def _afm_widths(name: str) -> dict[str, float]:
    """Glyph widths (1/1000 em) of a PDF core font, by character."""
    path = Path(matplotlib.get_data_path()) / "fonts" / "pdfcorefonts" / f"{name}.afm"
    by_code: dict[int, float] = {}
    by_name: dict[str, float] = {}
    for line in path.read_text(encoding="latin-1").splitlines():
        if not line.startswith("C "):
            continue
        parts = dict(p.strip().split(" ", 1) for p in line.split(";") if p.strip().count(" "))
        width = float(parts.get("WX", "556"))
        code = int(parts.get("C", "-1"))
        if code >= 0:
            by_code[code] = width
        by_name[parts.get("N", "").strip()] = width
    out = {chr(c): w for c, w in by_code.items() if 32 <= c < 127}
    out["'"] = by_name.get("quotesingle", 191)
    out["`"] = by_name.get("grave", 333)
    for ch, glyph in (("·", "periodcentered"), ("—", "emdash"), ("–", "endash"),
                      ("…", "ellipsis"), ("°", "degree"), ("×", "multiply"), ("é", "eacute"),
                      ("ü", "udieresis"), ("ö", "odieresis"), ("ä", "adieresis")):
        if glyph in by_name:
            out[ch] = by_name[glyph]
    return out


def _encodable(text: str) -> bool:
    try:
        text.encode("cp1252")
    except UnicodeEncodeError:
        return False
    return True


def _width(text: str, size: float, bold: bool = False) -> float:
    """Width of ``text`` in points at ``size`` (Helvetica metrics; DejaVu is ~15 % wider)."""
    widths = _afm_widths("Helvetica-Bold" if bold else "Helvetica")
    w = sum(widths.get(ch, 600.0) for ch in text) * size / 1000.0
    return w if _encodable(text) else 1.15 * w


def _wrap(text: str, width_pt: float, size: float, bold: bool = False) -> list[str]:
    """Greedy word wrap to ``width_pt`` points (words longer than a line are split).

    A line's width is kept as it grows, word by word (the glyph widths are
    whole numbers, so the sums are exact: the same widths as :func:`_width`).
    """
    widths = _afm_widths("Helvetica-Bold" if bold else "Helvetica")
    space = widths.get(" ", 600.0)

    def fits(total: float, encodable: bool) -> bool:
        w = total * size / 1000.0
        return (w if encodable else 1.15 * w) <= width_pt

    out: list[str] = []
    width_pt += 0.01  # a text of exactly the width fits (float rounding)
    for para in str(text).split("\n"):
        line, line_total, line_enc = "", 0.0, True
        for word in para.split(" "):
            total = sum(widths.get(ch, 600.0) for ch in word)
            enc = _encodable(word)
            trial = (total, enc) if not line else (line_total + space + total, line_enc and enc)
            if fits(*trial):
                line = word if not line else f"{line} {word}"
                line_total, line_enc = trial
                continue
            if line:
                out.append(line)
            if not fits(total, enc):
                while _width(word, size, bold) > width_pt and len(word) > 1:
                    k = len(word)
                    while k > 1 and _width(word[:k], size, bold) > width_pt:
                        k -= 1
                    out.append(word[:k])
                    word = word[k:]
                total, enc = sum(widths.get(ch, 600.0) for ch in word), _encodable(word)
            line, line_total, line_enc = word, total, enc
        out.append(line)
    return out or [""]


class _TextBlock(Artist):
    """A page's text, drawn straight through the renderer (no Text layout per line).

    Lines are placed by the page layout (:class:`_Pages`, with Helvetica's
    metrics), so no text extent is computed at draw time. Text the PDF core
    fonts can encode is drawn with Helvetica (not embedded); other text with
    DejaVu Sans (embedded).
    """

    def __init__(self, height_in: float) -> None:
        super().__init__()
        self.height_in = height_in
        self.items: list[tuple[float, float, str, float, bool, str, str]] = []

    def add(self, x_in: float, y_in: float, s: str, size: float, bold: bool, colour: str,
            ha: str) -> None:
        self.items.append((x_in, y_in, s, size, bold, colour, ha))

    def draw(self, renderer: Any) -> None:  # noqa: D102 - see Artist.draw
        if not self.get_visible():
            return
        rc = matplotlib.rcParams
        old = rc["pdf.use14corefonts"]
        dpi = 72.0  # the PDF canvas draws in points
        try:
            for x, y, s, size, bold, colour, ha in self.items:
                core = _encodable(s)
                dict.__setitem__(rc, "pdf.use14corefonts", core)
                prop = _font(core, bold, size)
                xp = x * dpi
                if ha == "right":
                    xp -= _width(s, size, bold)
                gc = renderer.new_gc()
                gc.set_foreground(colour)
                renderer.draw_text(gc, xp, (self.height_in - y) * dpi, s, prop, 0.0)
                gc.restore()
        finally:
            dict.__setitem__(rc, "pdf.use14corefonts", old)


@lru_cache(maxsize=64)
def _font(core: bool, bold: bool, size: float) -> FontProperties:
    return FontProperties(family="Helvetica" if core else "DejaVu Sans",
                          weight="bold" if bold else "medium", size=size)


@contextmanager
def _quiet_fonts():
    """matplotlib logs a font fallback when it looks up a core font's weight: not news."""
    logger = logging.getLogger("matplotlib.font_manager")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _column_widths(natural: Sequence[float], wrap: set[int], total: float) -> list[float]:
    """Column widths: the others keep their natural width, the wrapping ones share the rest.

    A wrapping column gets at least ``min(natural, 90 pt)``; when even that does not fit,
    every column is scaled to its share of the natural total.
    """
    ncol = len(natural)
    if sum(natural) <= total:
        return list(natural)
    fixed = [k for k in range(ncol) if k not in wrap]
    widths = [0.0] * ncol
    for k in fixed:
        widths[k] = min(natural[k], 0.4 * total)
    rest = total - sum(widths)
    floors = {k: min(natural[k], 90.0) for k in wrap}
    if not wrap or sum(floors.values()) > rest:
        scale = total / sum(natural)
        return [w * scale for w in natural]
    extra = rest - sum(floors.values())
    want = sum(natural[k] - floors[k] for k in wrap) or 1.0
    for k in wrap:
        widths[k] = floors[k] + extra * (natural[k] - floors[k]) / want
    return widths


class _Pages:
    """Flows text, tables and figures onto A4 pages of a PdfPages document."""

    W, H = 8.27, 11.69
    LEFT, RIGHT, TOP, BOTTOM = 0.7, 0.7, 0.6, 0.75
    sizes = {"title": 15.0, "h2": 12.5, "h3": 10.0, "body": 9.0, "caption": 8.0, "table": 7.4,
             "small": 7.0}

    def __init__(self, name: str, verdict: str) -> None:
        self.name = name
        self.verdict = verdict
        self.pages: list[Figure] = []
        self.blocks: list[_TextBlock] = []
        self.pending: list[tuple[str, str]] = []
        #: Each figure drawn: its page, its box (inches) and the artists it added.
        self.placed: dict[str, tuple[Figure, tuple[float, float, float, float], list[Any]]] = {}
        self.y = 0.0  # inches from the top of the current page
        self.text_width = (self.W - self.LEFT - self.RIGHT) * 72

    # page and text primitives -------------------------------------------------------
    @property
    def page(self) -> Figure:
        if not self.pages:
            self.new_page()
        return self.pages[-1]

    def new_page(self) -> None:
        page = Figure(figsize=(self.W, self.H))
        block = _TextBlock(self.H)
        page.add_artist(block)
        block.set_zorder(10)
        self.pages.append(page)
        self.blocks.append(block)
        self.y = self.TOP

    def room(self) -> float:
        """Inches left on the current page."""
        if not self.pages:
            self.new_page()
        return self.H - self.BOTTOM - self.y

    def ensure(self, inches: float) -> None:
        if self.room() < inches and self.y > self.TOP + 1e-9:
            self.new_page()

    def text(self, x_in: float, y_in: float, s: str, size: float, *, bold: bool = False,
             colour: str = "#1b1f23", ha: str = "left") -> None:
        """Text with its baseline at ``y_in`` inches from the top."""
        self.page  # noqa: B018 - make sure a page exists
        self.blocks[-1].add(x_in, y_in, s, size, bold, colour, ha)

    def lines(self, text: str, style: str = "body", *, bold: bool = False, colour: str = "#1b1f23",
              indent: float = 0.0) -> None:
        size = self.sizes[style]
        height = size * 1.32 / 72
        wrapped = _wrap(text, self.text_width - indent * 72, size, bold)
        self.place(min(len(wrapped), 3) * height)
        for ln in wrapped:
            self.ensure(height)
            self.y += height
            self.text(self.LEFT + indent, self.y - 0.25 * size / 72, ln, size, bold=bold,
                      colour=colour)

    def space(self, inches: float) -> None:
        if self.y > self.TOP + 1e-9:
            self.y += inches

    def heading(self, text: str, style: str = "h2") -> None:
        """A heading, kept with what follows it (drawn when the next block is placed)."""
        self.pending.append((text, style))

    def place(self, needed: float) -> None:
        """Before a block of ``needed`` inches: the pending headings, on the block's page."""
        if not self.pending:
            return
        pending, self.pending = self.pending, []
        heights = sum(self.sizes[st] * 1.32 / 72 * len(_wrap(tx, self.text_width, self.sizes[st],
                                                                True)) + 0.27
                      for tx, st in pending)
        self.ensure(heights + needed)
        for text, style in pending:
            self._draw_heading(text, style)

    def _draw_heading(self, text: str, style: str) -> None:
        self.space(0.12)
        self.lines(text, style, bold=True)
        if style == "h2":
            y = 1 - (self.y + 0.04) / self.H
            self.page.add_artist(Rectangle((self.LEFT / self.W, y), self.text_width / 72 / self.W,
                                           0.6 / 72 / self.H, transform=self.page.transFigure,
                                           color="#d0d7de", lw=0))
        self.y += 0.1

    def box(self, word: str, headline: str, verdict: str) -> None:
        fill, edge = _VERDICT_COLOURS.get(verdict, ("#ffffff", "#000000"))
        size = self.sizes["body"]
        wrapped = _wrap(headline, self.text_width - 24, size)
        height = (26 + 13 * len(wrapped) + 10) / 72
        self.place(height + 0.1)
        self.ensure(height + 0.1)
        top = self.y + 0.05
        self.page.patches.append(FancyBboxPatch(
            (self.LEFT / self.W, 1 - (top + height) / self.H), self.text_width / 72 / self.W,
            height / self.H, boxstyle="round,pad=0.004", transform=self.page.transFigure,
            facecolor=fill, edgecolor=edge, linewidth=2.0, figure=self.page))
        self.text(self.LEFT + 0.15, top + 0.3, word, self.sizes["title"], bold=True, colour=edge)
        y = top + 0.3
        for ln in wrapped:
            y += 13 / 72
            self.text(self.LEFT + 0.15, y, ln, size)
        self.y = top + height + 0.12

    # tables -----------------------------------------------------------------------
    def table(self, table: Table) -> None:
        size = self.sizes["table"]
        pad = 3.0
        total = self.text_width
        ncol = len(table.header)
        cells = [list(table.header)] + [list(r) for r in table.rows]
        natural = [max(_width(str(row[k]), size, bold=i == 0) for i, row in enumerate(cells)) + 2 * pad
                   for k in range(ncol)]
        widths = _column_widths(natural, set(table.wrapping), total)
        line_h = size * 1.28 / 72
        status_col = table.header.index("status") if "status" in table.header else None
        show_header = any(h for h in table.header)

        def wrapped(row: Sequence[str], bold: bool) -> list[list[str]]:
            return [_wrap(str(cell), widths[k] - 2 * pad, size, bold) for k, cell in enumerate(row)]

        def draw_row(row: Sequence[str], parts: list[list[str]], header: bool) -> None:
            height = max(len(p) for p in parts) * line_h + 2 * pad / 72
            top = self.y
            if header:
                self.page.add_artist(Rectangle(
                    (self.LEFT / self.W, 1 - (top + height) / self.H), total / 72 / self.W,
                    height / self.H, transform=self.page.transFigure, color="#f6f8fa", lw=0))
            x = self.LEFT
            for k, lines_ in enumerate(parts):
                colour, bold = "#1b1f23", header
                if not header and k == status_col:
                    colour = _STATUS_COLOURS.get(str(row[k]), colour)
                    bold = True
                y = top + pad / 72
                for ln in lines_:
                    y += line_h
                    self.text(x + pad / 72, y - 0.28 * size / 72, ln, size, bold=bold,
                              colour=colour)
                x += widths[k] / 72
            self.y = top + height
            self.page.add_artist(Rectangle(
                (self.LEFT / self.W, 1 - self.y / self.H), total / 72 / self.W, 0.5 / 72 / self.H,
                transform=self.page.transFigure, color="#d0d7de", lw=0))

        head_parts = wrapped(table.header, True) if show_header else None
        head_h = (max(len(p) for p in head_parts) * line_h + 2 * pad / 72) if head_parts else 0
        body_h = sum(max(len(p) for p in wrapped(row, False)) * line_h + 2 * pad / 72
                     for row in table.rows)
        cap_total = (len(_wrap(table.caption, total, self.sizes["caption"]))
                     * self.sizes["caption"] * 1.32 / 72 + 0.03) if table.caption else 0.0
        whole = cap_total + head_h + body_h
        first_h = (max(len(p) for p in wrapped(table.rows[0], False)) * line_h + 2 * pad / 72
                   if table.rows else 0.0)
        short = whole <= 0.4 * (self.H - self.TOP - self.BOTTOM)
        self.place(whole + 0.05 if short else cap_total + head_h + first_h)
        if short:
            self.ensure(whole + 0.05)  # a short table is not split across pages
        if table.caption:
            cap_h = len(_wrap(table.caption, total, self.sizes["caption"])) * \
                self.sizes["caption"] * 1.32 / 72
            first = wrapped(table.rows[0], False) if table.rows else [[""]]
            self.ensure(cap_h + head_h + max(len(p) for p in first) * line_h + 0.2)
            self.lines(table.caption, "caption", colour="#57606a")
            self.y += 0.03
        if head_parts:
            self.ensure(head_h + line_h * 2)
            draw_row(table.header, head_parts, True)
        for row in table.rows:
            parts = wrapped(row, False)
            height = max(len(p) for p in parts) * line_h + 2 * pad / 72
            if self.room() < height:
                self.new_page()
                if head_parts:
                    draw_row(table.header, head_parts, True)
            draw_row(row, parts, False)
        self.y += 0.12

    # figures ------------------------------------------------------------------------
    def figure(self, plan: ReportFigure, number: int) -> None:
        caption = f"Figure {number}. {plan.caption}"
        cap_lines = _wrap(caption, self.text_width, self.sizes["caption"])
        cap_h = len(cap_lines) * self.sizes["caption"] * 1.32 / 72
        self.place(plan.height + cap_h + 0.15)
        self.ensure(plan.height + cap_h + 0.15)
        box = (self.LEFT + (self.text_width / 72 - FIGURE_WIDTH) / 2,
               self.H - self.y - plan.height, FIGURE_WIDTH, plan.height)
        page = self.page
        before = set(map(id, [*page.axes, *page.texts]))
        plan.draw(page, box)
        self.placed[plan.key] = (page, box, [a for a in [*page.axes, *page.texts]
                                             if id(a) not in before])
        self.y += plan.height + 0.04
        self.lines(caption, "caption", colour="#57606a")
        self.y += 0.14

    def finish(self, pdf: PdfPages, core: bool,
               files: Mapping[str, str] | None = None) -> dict[str, bytes]:
        """Save the pages (footers added); with ``files``, each figure's own PDF file too.

        ``files`` maps figure keys to the titles of their files. A figure's file
        is drawn by the same draw calls as its page (:class:`_Copying`), so a
        figure is rendered once for both.
        """
        n = len(self.pages)
        y = self.H - 0.42
        size = self.sizes["small"]
        out: dict[str, bytes] = {}
        for k, (page, block) in enumerate(zip(self.pages, self.blocks), start=1):
            block.add(self.LEFT, y, f"bearingcert report: {self.name}", size, False, "#57606a",
                      "left")
            block.add(self.W - self.RIGHT, y, f"page {k} of {n}", size, False, "#57606a",
                      "right")
            on_page = {key: (artists, _FigureFile(page, box, files[key]))
                       for key, (fig, box, artists) in self.placed.items()
                       if fig is page and files is not None and key in files}
            with _core_fonts(core):
                with _copying(page, on_page.values()):
                    pdf.savefig(page)
                # inside _core_fonts: the fonts are written at the end, as the page's are
                out.update({key: file.close() for key, (_, file) in on_page.items()})
        return out


@contextmanager
def _core_fonts(core: bool):
    """The figures' text in the PDF core fonts when ``core`` (every label encodable)."""
    rc = matplotlib.rcParams
    old = rc["pdf.use14corefonts"]
    dict.__setitem__(rc, "pdf.use14corefonts", bool(core))
    try:
        yield
    finally:
        dict.__setitem__(rc, "pdf.use14corefonts", old)


#: The renderer methods that put marks on a page.
_MARKS = frozenset({"draw_path", "draw_markers", "draw_path_collection", "draw_quad_mesh",
                    "draw_gouraud_triangles", "draw_image", "draw_text", "draw_tex"})


class _Copying:
    """A page's renderer that also sends every mark to other renderers (figures' own files).

    Everything else (text metrics, graphics contexts, the canvas size) is the
    page renderer's, so a figure's file holds exactly the marks of its page:
    the layout and the drawing run once.
    """

    def __init__(self, renderer: Any, copies: Sequence[Any]) -> None:
        object.__setattr__(self, "_renderer", renderer)
        object.__setattr__(self, "_copies", tuple(copies))

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._renderer, name)
        if name not in _MARKS:
            return attr
        copies = [getattr(c, name) for c in self._copies]

        def mark(*args: Any, **kwargs: Any) -> Any:
            for copy in copies:
                copy(*args, **kwargs)
            return attr(*args, **kwargs)

        return mark

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._renderer, name, value)


@lru_cache(maxsize=8)
def _afm_font_name(filename: str) -> str:
    """The ``FontName`` of an AFM file (read once per process)."""
    with open(filename, encoding="latin-1") as fh:
        for line in fh:
            if line.startswith("FontName "):
                return line.split(" ", 1)[1].strip()
            if line.startswith("StartCharMetrics"):
                break
    raise ValueError(f"{filename}: no FontName in the AFM header")


class _PdfFile(PdfFile):
    """matplotlib's PDF file, naming a core font without parsing its AFM file again.

    (matplotlib reads the whole metrics file, kerning pairs included, for the
    font's name in every PDF file.)
    """

    def _write_afm_font(self, filename: str) -> Any:
        fontdict = {"Type": Name("Font"), "Subtype": Name("Type1"),
                    "BaseFont": Name(_afm_font_name(str(filename))),
                    "Encoding": Name("WinAnsiEncoding")}
        obj = self.reserveObject("font dictionary")
        self.writeObject(obj, fontdict)
        return obj


class _FigureFile:
    """One figure's own PDF file, filled by its page's draw calls (see :class:`_Copying`).

    The file's page is the figure's box; the page's coordinates are moved onto
    it by the content stream's first matrix, so the marks are the page's own.
    """

    def __init__(self, page: Figure, box: tuple[float, float, float, float], title: str) -> None:
        x, y, w, h = box
        self.page_size = tuple(page.get_size_inches())
        self.buf = io.BytesIO()
        date = source_date()
        self.file = _PdfFile(self.buf, metadata={"Title": title, "Creator": "bearingcert",
                                                 "CreationDate": date, "ModDate": date})
        self.file.newPage(w, h)
        self.file.output(1, 0, 0, 1, -72 * x, -72 * y, Op.concat_matrix)
        # the renderer culls paths and markers to the file's size in the page's coordinates:
        # the page's size, as on the page itself
        self.file.width, self.file.height = self.page_size
        self.renderer: Any = None

    def renderer_for(self, page_renderer: Any) -> Any:
        """This file's renderer (made on the first mark, with the page's image resolution)."""
        if self.renderer is None:
            W, H = self.page_size
            self.renderer = RendererPdf(self.file, page_renderer.image_dpi, H, W)
        return self.renderer

    def close(self) -> bytes:
        """Finish the file and return its bytes."""
        if self.renderer is not None:
            self.renderer.finalize()
        self.file.finalize()
        self.file.close()
        return self.buf.getvalue()


@contextmanager
def _copying(page: Figure, figures: Iterable[tuple[Sequence[Artist], _FigureFile]]):
    """While ``page`` is saved, each figure's artists also draw into the figure's own file.

    The page's background goes to every file (their white ground); the rest of
    the page (text, tables, other figures) to none.
    """
    figures = list(figures)
    if not figures:
        yield
        return
    teed: list[Artist] = []
    tees: dict[tuple[int, int], tuple[Any, _Copying]] = {}

    def tee(artist: Artist, files: Sequence[_FigureFile]) -> None:
        draw = type(artist).draw

        def copying_draw(renderer: Any) -> Any:
            key = (id(renderer), id(files))
            if key not in tees:
                tees[key] = (renderer, _Copying(renderer, [f.renderer_for(renderer)
                                                           for f in files]))
            return draw(artist, tees[key][1])

        artist.draw = copying_draw  # type: ignore[method-assign]
        teed.append(artist)

    every = [file for _, file in figures]
    tee(page.patch, every)
    for artists, file in figures:
        for artist in artists:
            tee(artist, [file])
    try:
        yield
    finally:
        for artist in teed:
            del artist.draw


def _core_fonts_for(certificate: Certificate) -> bool:
    """The figures' text can use the PDF core fonts: every spec-supplied label is encodable."""
    f = certificate.formation
    texts = [certificate.name, *(str(i) for i in getattr(f, "ids", ()))]
    return all(_encodable(t) for t in texts)


def render_pdf(certificate: Certificate, figures: Sequence[ReportFigure] | None = None) -> bytes:
    """Render the PDF report with matplotlib's PdfPages.

    Metadata dates come from ``SOURCE_DATE_EPOCH`` when set, else are left out.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : sequence of ReportFigure, optional
        The figure plans (computed when omitted).

    Returns
    -------
    bytes
        The PDF file.
    """
    plans = _plans(certificate, figures)
    with report_style(), _quiet_fonts():
        return _save_pdf(certificate, _layout(certificate, plans))[0]


def _save_pdf(certificate: Certificate, pages: _Pages,
              files: Mapping[str, str] | None = None) -> tuple[bytes, dict[str, bytes]]:
    """The laid-out pages as a PDF file, and the figures' own files (inside :func:`report_style`).

    ``files`` maps figure keys to the titles of their own PDF files (none when omitted).
    """
    date = source_date()
    metadata = {"Title": f"bearingcert report: {certificate.name}",
                "Subject": f"verdict: {certificate.verdict}",
                "Creator": f"bearingcert {certificate.versions.get('bearingcert', '?')}",
                "CreationDate": date, "ModDate": date}
    buf = io.BytesIO()
    with _quiet_fonts(), PdfPages(buf, metadata=metadata) as pdf:
        figure_files = pages.finish(pdf, _core_fonts_for(certificate), files)
    return buf.getvalue(), figure_files


def _layout(certificate: Certificate, plans: Sequence[ReportFigure]) -> _Pages:
    """Lay out the PDF's pages, the figures drawn in place (inside :func:`report_style`)."""
    by_key = {p.key: p for p in plans}
    sections = report_sections(certificate, tuple(by_key))
    numbers = _numbers(sections)
    date = source_date()
    appendix: list[tuple[str, Table]] = []
    pages = _Pages(certificate.name, certificate.verdict)
    pages.lines(f"bearingcert report: {certificate.name}", "title", bold=True)
    if certificate.spec.description:
        pages.lines(str(certificate.spec.description), "caption", colour="#57606a")
    if date is not None:
        pages.lines(f"Generated {date.strftime('%Y-%m-%d %H:%M:%S UTC')}", "caption",
                    colour="#57606a")
    pages.space(0.05)
    for number, sec in enumerate(sections, start=1):
        pages.heading(f"{number}. {sec.title}")
        paras = sec.paragraphs
        if sec.key == "verdict":
            pages.box(certificate.verdict.upper(), certificate.headline, certificate.verdict)
            paras = paras[2:]
        for para in paras:
            pages.lines(para)
            pages.space(0.06)
        for key in sec.figures:
            pages.figure(by_key[key], numbers[key])
        for table in sec.tables:
            if table.collapsed:
                appendix.append((sec.title, table))
                pages.lines(f"({table.caption or 'Details'} — in the appendix, "
                            f"A.{len(appendix)}.)", "caption", colour="#57606a")
                pages.space(0.06)
            else:
                pages.table(table)
        for para in sec.after:
            pages.lines(para)
            pages.space(0.05)
    if appendix:
        pages.heading("Appendix: details")
        for k, (title, table) in enumerate(appendix, start=1):
            pages.heading(f"A.{k} {title}", "h3")
            pages.table(table)
    return pages


@contextmanager
def _alone(page: Figure, keep: Sequence[Any]):
    """Only ``keep`` visible on the page (the other figures, the text, the rules hidden)."""
    kept = set(map(id, keep))
    hidden = [a for a in [*page.axes, *page.texts, *page.patches, *page.artists, *page.lines]
              if id(a) not in kept and a.get_visible()]
    for a in hidden:
        a.set_visible(False)
    try:
        yield
    finally:
        for a in hidden:
            a.set_visible(True)


def _crop_svg(placed: tuple[Figure, tuple[float, float, float, float], list[Any]],
              key: str) -> str:
    """One figure of a page as SVG: the page rendered with only its artists, cropped to its box."""
    from matplotlib.backends.backend_svg import FigureCanvasSVG
    from matplotlib.transforms import Bbox

    page, box, keep = placed
    buf = io.StringIO()
    with _alone(page, keep), report_style({"svg.hashsalt": f"bearingcert-{key}"}):
        FigureCanvasSVG(page).print_figure(buf, format="svg", bbox_inches=Bbox.from_bounds(*box),
                                           metadata={"Date": None})
    text = buf.getvalue()
    return text[text.find("<svg"):].strip()
