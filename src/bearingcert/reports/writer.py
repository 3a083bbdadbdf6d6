"""Writing a certificate's reports: HTML, PDF and JSON, atomically, with a manifest.

* HTML: one self-contained file rendered from the package's jinja2 template
  with autoescaping; figures inline as SVG; CSS inline; no external resource.
* PDF: matplotlib's PdfPages (pip only): text pages and figure pages with the
  same content as the HTML. Bare Figures rendered by the PDF canvas: no
  matplotlib backend is selected and the user's ``rcParams`` are left alone.
* JSON: ``certificate.json``, the certificate without wall-clock timings.

The same spec and version give byte-identical JSON and HTML: no dates unless
``SOURCE_DATE_EPOCH`` is set, deterministic SVG ids, no timings. Every file is
written to a temporary file in the target directory and renamed into place,
so an interrupted run leaves no half-written report.
"""

from __future__ import annotations

import io
import os
import re
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch

from bearingcert.certificate.certify import CERTIFICATE_SCHEMA_VERSION
from bearingcert.fileio import atomic_write
from bearingcert.jsonutil import dumps
from bearingcert.reports.content import Section, report_sections, source_date
from bearingcert.reports.plots import figure_svg, report_figures, report_style

__all__ = [
    "FORMATS",
    "REPORT_FILES",
    "MANIFEST_NAME",
    "atomic_write",
    "report_dirname",
    "certificate_json",
    "render_html",
    "render_pdf",
    "write_report",
    "write_manifest",
    "read_manifest",
]

#: Report formats and their file names.
REPORT_FILES: dict[str, str] = {"html": "report.html", "pdf": "report.pdf",
                                "json": "certificate.json"}
#: Formats written by default.
FORMATS: tuple[str, ...] = ("html", "pdf", "json")
#: The manifest of a reports directory.
MANIFEST_NAME = "index.json"

_VERDICT_COLOURS = {"certified": ("#dafbe1", "#1a7f37"), "empirical": ("#fff8c5", "#9a6700"),
                    "failed": ("#ffebe9", "#cf222e"), "inconclusive": ("#eaeef2", "#57606a")}


def report_dirname(name: str) -> str:
    """A safe directory name for a spec's reports (letters, digits, ``.``, ``_``, ``-``).

    Parameters
    ----------
    name : str
        The spec's name.

    Returns
    -------
    str

    Examples
    --------
    >>> report_dirname("paper-case1")
    'paper-case1'
    >>> report_dirname("<script>alert(1)</script>")
    'script-alert-1-script'
    """
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")
    return slug[:100] or "formation"


def certificate_json(certificate: Any) -> str:
    """The certificate as deterministic JSON text (no wall-clock timings).

    Parameters
    ----------
    certificate : Certificate
        The certificate.

    Returns
    -------
    str
    """
    return dumps(certificate.to_dict(timings=False)) + "\n"


def _figures(certificate: Any) -> dict[str, tuple[Figure, str]]:
    return report_figures(certificate)


def _numbers(sections: Sequence[Section]) -> dict[str, int]:
    out: dict[str, int] = {}
    for s in sections:
        for key in s.figures:
            out[key] = len(out) + 1
    return out


def render_html(certificate: Any, figures: Mapping[str, tuple[Figure, str]] | None = None) -> str:
    """Render the self-contained HTML report.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : dict, optional
        Figures from :func:`bearingcert.reports.plots.report_figures`
        (computed when omitted).

    Returns
    -------
    str
        The HTML document.
    """
    import jinja2
    from markupsafe import Markup

    figures = _figures(certificate) if figures is None else figures
    sections = report_sections(certificate, tuple(figures))
    template_dir = resources.files("bearingcert.reports") / "templates"
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir)),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    template = env.get_template("report.html.j2")
    svgs = {key: Markup(figure_svg(fig, key)) for key, (fig, _) in figures.items()}
    date = source_date()
    return template.render(
        name=certificate.name,
        description=certificate.spec.get("description", ""),
        verdict=certificate.verdict,
        headline=certificate.headline,
        sections=sections,
        svgs=svgs,
        captions={key: cap for key, (_, cap) in figures.items()},
        figure_numbers=_numbers(sections),
        version=certificate.versions.get("bearingcert", "?"),
        schema_version=CERTIFICATE_SCHEMA_VERSION,
        generated=None if date is None else date.strftime("%Y-%m-%d %H:%M:%S UTC"),
    )


class _TextPages:
    """Lays out text on A4 pages of a PdfPages document."""

    width_in, height_in, margin_in = 8.27, 11.69, 0.7
    styles = {  # font size (pt), line height (pt), family, weight, wrap width (chars)
        "title": (15, 22, "DejaVu Sans", "bold", 60),
        "h2": (12, 19, "DejaVu Sans", "bold", 75),
        "body": (9, 12.5, "DejaVu Sans", "normal", 100),
        "caption": (8, 11, "DejaVu Sans", "normal", 110),
        "mono": (7, 9.5, "DejaVu Sans Mono", "normal", 116),
    }

    def __init__(self, pdf: PdfPages) -> None:
        self.pdf = pdf
        self.fig: Figure | None = None
        self.y = 0.0
        self.pages = 0

    def _page(self) -> Figure:
        if self.fig is None:
            self.fig = Figure(figsize=(self.width_in, self.height_in))
            self.y = self.margin_in * 72
        return self.fig

    def flush(self) -> None:
        if self.fig is not None:
            self.pdf.savefig(self.fig)
            self.pages += 1
            self.fig = None

    def line(self, text: str, style: str = "body") -> None:
        size, height, family, weight, _ = self.styles[style]
        fig = self._page()
        if self.y + height > (self.height_in - self.margin_in) * 72:
            self.flush()
            fig = self._page()
        self.y += height
        fig.text(self.margin_in / self.width_in, 1 - self.y / (self.height_in * 72), text,
                 fontsize=size, family=family, weight=weight, va="baseline", ha="left")

    def paragraph(self, text: str, style: str = "body", indent: str = "") -> None:
        width = self.styles[style][4]
        for ln in textwrap.wrap(text, width=width, initial_indent=indent,
                                subsequent_indent=" " * len(indent) + "  ") or [""]:
            self.line(ln, style)

    def space(self, points: float = 6) -> None:
        self._page()
        self.y += points

    def box(self, word: str, headline: str, verdict: str) -> None:
        fill, edge = _VERDICT_COLOURS.get(verdict, ("#ffffff", "#000000"))
        lines = textwrap.wrap(headline, width=95)
        height = 26 + 12.5 * len(lines) + 8
        fig = self._page()
        if self.y + height + 6 > (self.height_in - self.margin_in) * 72:
            self.flush()
            fig = self._page()
        self.y += 6
        top = 1 - self.y / (self.height_in * 72)
        h = height / (self.height_in * 72)
        x0 = self.margin_in / self.width_in
        fig.patches.append(FancyBboxPatch(
            (x0, top - h), 1 - 2 * x0, h, boxstyle="round,pad=0.004", transform=fig.transFigure,
            facecolor=fill, edgecolor=edge, linewidth=2.0, figure=fig))
        self.y += 6
        self.line("  " + word, "title")
        for ln in lines:
            self.line("  " + ln, "body")
        self.y += 8


def _table_lines(pages: _TextPages, table: Any) -> None:
    if table.caption:
        pages.paragraph(table.caption, "caption")
    if len(table.header) == 2:
        wk = max([len(table.header[0])] + [len(r[0]) for r in table.rows]) if table.rows else 10
        wk = min(wk, 40)
        for key, value in table.rows:
            first = True
            for chunk in textwrap.wrap(str(value), width=max(20, 112 - wk)) or [""]:
                pages.line(f"{(key if first else ''):<{wk}}  {chunk}", "mono")
                first = False
    else:
        for row in table.rows:
            cells = [f"{h}: {v}" for h, v in zip(table.header, row)]
            pages.paragraph(" | ".join(cells), "mono", indent="- ")
    pages.space(5)


def render_pdf(certificate: Any, figures: Mapping[str, tuple[Figure, str]] | None = None) -> bytes:
    """Render the PDF report (text pages and figure pages) with matplotlib's PdfPages.

    Metadata dates come from ``SOURCE_DATE_EPOCH`` when set, else are left out.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : dict, optional
        Figures from :func:`bearingcert.reports.plots.report_figures`.

    Returns
    -------
    bytes
        The PDF file.
    """
    figures = _figures(certificate) if figures is None else figures
    sections = report_sections(certificate, tuple(figures))
    numbers = _numbers(sections)
    date = source_date()
    metadata = {"Title": f"bearingcert report: {certificate.name}",
                "Subject": f"verdict: {certificate.verdict}",
                "Creator": f"bearingcert {certificate.versions.get('bearingcert', '?')}",
                "CreationDate": date, "ModDate": date}
    buf = io.BytesIO()
    with report_style(), PdfPages(buf, metadata=metadata) as pdf:
        pages = _TextPages(pdf)
        pages.line(f"bearingcert report: {certificate.name}", "title")
        if certificate.spec.get("description"):
            pages.paragraph(str(certificate.spec["description"]), "caption")
        if date is not None:
            pages.paragraph(f"Generated {date.strftime('%Y-%m-%d %H:%M:%S UTC')}", "caption")
        pages.space(6)
        for number, sec in enumerate(sections, start=1):
            pages.space(4)
            pages.line(f"{number}. {sec.title}", "h2")
            paras = sec.paragraphs
            if sec.key == "verdict":
                pages.box(certificate.verdict.upper(), certificate.headline, certificate.verdict)
                paras = paras[2:]
            for para in paras:
                pages.paragraph(para)
                pages.space(3)
            for table in sec.tables:
                _table_lines(pages, table)
            for key in sec.figures:
                fig, caption = figures[key]
                pages.paragraph(f"Figure {numbers[key]} ({key}, on its own page): {caption}",
                                "caption")
            if sec.figures:
                pages.flush()
                for key in sec.figures:
                    fig, caption = figures[key]
                    pdf.savefig(fig)
        pages.flush()
    return buf.getvalue()


def write_report(
    certificate: Any,
    out_dir: str | os.PathLike[str],
    formats: Iterable[str] = FORMATS,
) -> dict[str, Path]:
    """Write ``out_dir/<name>/report.html``, ``report.pdf`` and ``certificate.json``.

    Each file is written atomically (:func:`atomic_write`).

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    out_dir : str or path-like
        The reports directory (``./reports`` on the CLI).
    formats : iterable of {'html', 'pdf', 'json'}
        The formats to write.

    Returns
    -------
    dict of str to pathlib.Path
        The files written, by format.

    Raises
    ------
    ValueError
        For an unknown format.
    """
    formats = tuple(formats)
    unknown = [f for f in formats if f not in REPORT_FILES]
    if unknown:
        raise ValueError(f"unknown report format(s) {', '.join(unknown)} "
                         f"(choose from {', '.join(REPORT_FILES)})")
    target = Path(out_dir) / report_dirname(certificate.name)
    figures = _figures(certificate) if ("html" in formats or "pdf" in formats) else {}
    written: dict[str, Path] = {}
    for fmt in FORMATS:
        if fmt not in formats:
            continue
        if fmt == "json":
            data: bytes | str = certificate_json(certificate)
        elif fmt == "html":
            data = render_html(certificate, figures)
        else:
            data = render_pdf(certificate, figures)
        written[fmt] = atomic_write(target / REPORT_FILES[fmt], data)
    return written


def write_manifest(
    out_dir: str | os.PathLike[str], entries: Sequence[Mapping[str, Any]], version: str
) -> Path:
    """Write ``out_dir/index.json``: every report with its spec's sha256 and the version.

    Parameters
    ----------
    out_dir : str or path-like
        The reports directory.
    entries : sequence of dict
        One per report: ``name``, ``spec``, ``sha256``, ``verdict``, ``directory``,
        ``files``.
    version : str
        The bearingcert version that wrote them.

    Returns
    -------
    pathlib.Path
    """
    data = {"generator": "bearingcert certify --all", "bearingcert_version": version,
            "reports": sorted((dict(e) for e in entries), key=lambda e: e["name"])}
    return atomic_write(Path(out_dir) / MANIFEST_NAME, dumps(data) + "\n")


def read_manifest(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Read ``out_dir/index.json``.

    Parameters
    ----------
    out_dir : str or path-like
        The reports directory.

    Returns
    -------
    dict
    """
    import json

    return json.loads((Path(out_dir) / MANIFEST_NAME).read_text(encoding="utf-8"))
