"""Reports of a certificate: content, figures, HTML, PDF and JSON, written atomically.

* :mod:`~bearingcert.reports.plots` — the plotting API (``bearingcert.plot``):
  one function per quantity, each drawing on an Axes and returning it;
* :mod:`~bearingcert.reports.figures` — the report's figure set, drawn with them;
* :mod:`~bearingcert.reports.content` — the report's sections and tables;
* :mod:`~bearingcert.reports.writer` — HTML (jinja2), PDF (PdfPages), JSON, the
  separate figure files and the reports index;
* :mod:`~bearingcert.reports.animation` — ``bearingcert.animate``.
"""

from __future__ import annotations

from bearingcert.reports.content import Section, Table, format_value, source_date
from bearingcert.reports.sections import report_sections
from bearingcert.reports.figures import FIGURE_WIDTH, ReportFigure, report_figures, standalone
from bearingcert.reports.plots import (
    MAX_LABELLED_ROBOTS,
    MAX_PLOTTED_ROBOTS,
    RC_PARAMS,
    figure_svg,
    plot_text,
    plotted_followers,
    report_style,
)
from bearingcert.reports.writer import (
    FORMATS,
    INDEX_NAME,
    MANIFEST_NAME,
    REPORT_FILES,
    atomic_write,
    certificate_json,
    read_manifest,
    render_html,
    render_index,
    render_pdf,
    report_dirname,
    write_manifest,
    write_report,
)

__all__ = [
    "Table",
    "Section",
    "report_sections",
    "format_value",
    "source_date",
    "RC_PARAMS",
    "report_style",
    "MAX_PLOTTED_ROBOTS",
    "MAX_LABELLED_ROBOTS",
    "FIGURE_WIDTH",
    "ReportFigure",
    "report_figures",
    "standalone",
    "figure_svg",
    "plot_text",
    "plotted_followers",
    "FORMATS",
    "REPORT_FILES",
    "MANIFEST_NAME",
    "INDEX_NAME",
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
