"""Writing a certificate's reports: HTML, PDF, JSON and the figures, atomically, with an index.

* HTML: one self-contained file rendered from the package's jinja2 template
  with autoescaping; figures inline as SVG; CSS inline; no external resource;
  long detail in ``<details>``.
* PDF: matplotlib's PdfPages (pip only), A4 pages laid out here: text,
  real tables and figures flow together (a figure and its caption always
  share a page, a heading is never the last thing on a page), page numbers
  in the footer, long detail in an appendix. Page text uses the PDF core
  font Helvetica (no embedding, fast); text it cannot encode and the
  figures use DejaVu Sans. Bare Figures rendered by the PDF canvas: no
  matplotlib backend is selected and the user's ``rcParams`` are left alone.
* JSON: ``certificate.json``, the certificate without wall-clock timings and without
  the dependencies' versions; those are in ``versions.json`` (:data:`VERSIONS_FILE`),
  which every write also writes and the reports folder's ``.gitignore`` ignores.
* ``figures/<key>.svg`` and ``figures/<key>.pdf``: every figure on its own.
* ``index.json`` and ``index.html`` of a reports directory
  (:func:`write_manifest`): every report with its verdict and links.

Each figure is drawn once, in its box on a PDF page, with fixed margins (no
layout engine runs), and rendered once per format: the SVG is that page
cropped to the box; ``figures/<key>.pdf`` is written by the same draw calls
as the report's page (:class:`_Copying`), not by a second rendering. With
``write_report(..., parallel=True)`` (the command line) the HTML and its SVGs
are rendered in a forked process while this one renders the PDF (Linux). The same spec and version give byte-identical files: no dates
unless ``SOURCE_DATE_EPOCH`` is set, deterministic SVG ids, no timings.
Every file is written to a temporary file in the target directory and
renamed into place, so an interrupted run leaves no half-written report.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any


from bearingcert.certificate.model import CERTIFICATE_SCHEMA_VERSION
from bearingcert.fileio import atomic_write
from bearingcert.processes import fork_child, wait_child
from bearingcert.types import REPORT_FORMATS
from bearingcert.jsonutil import dumps
from bearingcert.reports.content import source_date
from bearingcert.reports.sections import report_sections
from bearingcert.reports.figures import ReportFigure, report_figures
from bearingcert.reports.plots import report_style

from bearingcert.reports.common import _numbers, _plans
from bearingcert.reports.pdf import _crop_svg, _layout, _quiet_fonts, _save_pdf, render_pdf

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = [
    "FORMATS",
    "REPORT_FILES",
    "MANIFEST_NAME",
    "INDEX_NAME",
    "FIGURES_DIR",
    "VERSIONS_FILE",
    "atomic_write",
    "report_dirname",
    "certificate_json",
    "render_html",
    "render_pdf",
    "render_index",
    "write_report",
    "write_manifest",
    "read_manifest",
]

#: Report formats and their file names.
_FILE_NAMES = {"html": "report.html", "pdf": "report.pdf", "json": "certificate.json"}
REPORT_FILES: dict[str, str] = {fmt: _FILE_NAMES[fmt] for fmt in REPORT_FORMATS}
#: Formats written by default.
FORMATS: tuple[str, ...] = ("html", "pdf", "json")
#: The manifest of a reports directory.
MANIFEST_NAME = "index.json"
#: The human index of a reports directory.
INDEX_NAME = "index.html"
#: Subdirectory of a report holding its figures as separate files.
FIGURES_DIR = "figures"
#: The versions of Python and the dependencies, beside the report (not in it).
VERSIONS_FILE = "versions.json"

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


def certificate_json(certificate: Certificate) -> str:
    """The certificate as deterministic JSON text (no wall-clock timings, no dependency versions).

    Parameters
    ----------
    certificate : Certificate
        The certificate.

    Returns
    -------
    str
    """
    return dumps(certificate.to_dict(timings=False, versions=False)) + "\n"


# --------------------------------------------------------------------------- HTML


def _jinja_env():
    import jinja2

    template_dir = resources.files("bearingcert.reports") / "templates"
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir)),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


def render_html(certificate: Certificate, figures: Sequence[ReportFigure] | None = None,
                svgs: Mapping[str, str] | None = None) -> str:
    """Render the self-contained HTML report.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : sequence of ReportFigure, optional
        The figure plans (:func:`bearingcert.reports.figures.report_figures`;
        computed when omitted).
    svgs : dict of str to str, optional
        The figures already rendered to SVG, by key (rendered when omitted).

    Returns
    -------
    str
        The HTML document.
    """
    from markupsafe import Markup

    plans = _plans(certificate, figures)
    by_key = {p.key: p for p in plans}
    if svgs is None:
        with report_style(), _quiet_fonts():
            pages = _layout(certificate, plans)
        svgs = {p.key: _crop_svg(pages.placed[p.key], p.key) for p in plans}
    sections = report_sections(certificate, tuple(by_key))
    date = source_date()
    return _jinja_env().get_template("report.html.j2").render(
        name=certificate.name,
        description=certificate.spec.description or "",
        verdict=certificate.verdict,
        headline=certificate.headline,
        sections=sections,
        svgs={k: Markup(v) for k, v in svgs.items()},
        captions={k: p.caption for k, p in by_key.items()},
        titles={k: p.title for k, p in by_key.items()},
        figure_numbers=_numbers(sections),
        figure_files={k: f"{FIGURES_DIR}/{k}" for k in by_key},
        version=certificate.versions.get("bearingcert", "?"),
        schema_version=CERTIFICATE_SCHEMA_VERSION,
        generated=None if date is None else date.strftime("%Y-%m-%d %H:%M:%S UTC"),
    )


# --------------------------------------------------------------------------- figure files


def _svg_file(svg: str) -> str:
    return '<?xml version="1.0" encoding="utf-8" standalone="no"?>\n' + svg + "\n"


# --------------------------------------------------------------------------- writing


def write_report(
    certificate: Any,
    out_dir: str | os.PathLike[str],
    formats: Iterable[str] = FORMATS,
    *,
    figure_files: bool = True,
    parallel: bool = False,
) -> dict[str, Path]:
    """Write ``out_dir/<name>/report.html``, ``report.pdf``, ``certificate.json`` and the figures.

    With ``html``, every figure is also written as ``figures/<key>.svg``;
    with ``pdf``, as ``figures/<key>.pdf``; always ``versions.json`` (the
    dependencies' versions, which the report files leave out). Each file is
    written atomically (:func:`atomic_write`).

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    out_dir : str or path-like
        The reports directory (``./reports`` on the CLI).
    formats : iterable of {'html', 'pdf', 'json'}
        The formats to write.
    figure_files : bool
        Also write the figures as separate files.
    parallel : bool
        On Linux, render the HTML (and its SVG figures) in a forked process
        while this one renders the PDF, once the pages are laid out: the same
        files in less wall time on two cores (the command line does this). When the child fails, the HTML is
        written here.

    Returns
    -------
    dict of str to pathlib.Path
        The report files written, by format (the figure files are not listed).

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
    drawn = "html" in formats or "pdf" in formats
    plans = report_figures(certificate) if drawn else []
    with report_style(), _quiet_fonts():
        # every figure drawn once, in its place on a PDF page; the SVGs are that drawing,
        # cropped, and the figure PDFs are written by the page's own draw calls
        pages = _layout(certificate, plans) if drawn else None

    def write(fmt: str) -> Path:
        if fmt == "json":
            data: bytes | str = certificate_json(certificate)
        elif fmt == "html":
            svgs = {p.key: _crop_svg(pages.placed[p.key], p.key) for p in plans}
            data = render_html(certificate, plans, svgs)
            if figure_files:
                for key, svg in svgs.items():
                    atomic_write(target / FIGURES_DIR / f"{key}.svg", _svg_file(svg))
        else:
            titles = {p.key: f"{certificate.name}: {p.title}" for p in plans}
            with report_style(), _quiet_fonts():
                data, files = _save_pdf(certificate, pages, titles if figure_files else None)
            for key, pdf_file in files.items():
                atomic_write(target / FIGURES_DIR / f"{key}.pdf", pdf_file)
        return atomic_write(target / REPORT_FILES[fmt], data)

    todo = [f for f in FORMATS if f in formats]
    # the versions of Python and the dependencies: beside the report, not in it (the
    # reports folder's .gitignore leaves this file out, so a dependency bump alone
    # changes no tracked file)
    atomic_write(target / VERSIONS_FILE,
                 dumps({"name": certificate.name, "versions": dict(certificate.versions)}) + "\n")
    child = fork_child(lambda: write("html")) if parallel and {"html", "pdf"} <= set(todo) \
        else None
    written: dict[str, Path] = {}
    try:
        for fmt in todo:
            if not (fmt == "html" and child is not None):
                written[fmt] = write(fmt)
    finally:
        code = wait_child(child) if child is not None else None
    if code is not None:
        written["html"] = target / REPORT_FILES["html"] if code == 0 else write("html")
    return {fmt: written[fmt] for fmt in todo}


def write_manifest(
    out_dir: str | os.PathLike[str], entries: Sequence[Mapping[str, Any]], version: str
) -> Path:
    """Write ``out_dir/index.json`` and ``out_dir/index.html``: every report and its verdict.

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
        ``index.json``.
    """
    data = {"generator": "bearingcert certify --all", "bearingcert_version": version,
            "reports": sorted((dict(e) for e in entries), key=lambda e: e["name"])}
    path = atomic_write(Path(out_dir) / MANIFEST_NAME, dumps(data) + "\n")
    atomic_write(Path(out_dir) / INDEX_NAME, render_index(out_dir, data))
    return path


def render_index(out_dir: str | os.PathLike[str], manifest: Mapping[str, Any]) -> str:
    """The reports directory's ``index.html``: each formation, its verdict badge, its files.

    Parameters
    ----------
    out_dir : str or path-like
        The reports directory (each report's ``certificate.json`` is read for
        its headline and size).
    manifest : dict
        The manifest (``index.json``'s content).

    Returns
    -------
    str
    """
    rows = []
    for e in manifest.get("reports", []):
        folder = Path(out_dir) / e["directory"]
        cert: dict[str, Any] = {}
        try:
            cert = json.loads((folder / REPORT_FILES["json"]).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            cert = {}
        spec = cert.get("spec") or {}
        rows.append({
            "name": e["name"], "directory": e["directory"], "spec": e.get("spec", ""),
            "verdict": e.get("verdict", "?"),
            "headline": (cert.get("reasons") or [""])[0],
            "description": spec.get("description", ""),
            "size": f"n = {spec.get('n', '?')}, m = {spec.get('m', '?')}, "
                    f"p = {spec.get('dimension', '?')}",
            "files": [(name, f"{e['directory']}/{name}") for name in e.get("files", [])],
        })
    date = source_date()
    return _jinja_env().get_template("index.html.j2").render(
        rows=rows, version=manifest.get("bearingcert_version", "?"),
        generated=None if date is None else date.strftime("%Y-%m-%d %H:%M:%S UTC"))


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
    return json.loads((Path(out_dir) / MANIFEST_NAME).read_text(encoding="utf-8"))

