"""Reports of a certificate: content, figures, HTML, PDF and JSON, written atomically.

* :mod:`~bearingcert.reports.plots` — the plotting API (``bearingcert.plot``):
  one function per quantity, each drawing on an Axes and returning it;
* :mod:`~bearingcert.reports.figures` — the report's figure set, drawn with them;
* :mod:`~bearingcert.reports.content` — the report's sections and tables;
* :mod:`~bearingcert.reports.writer` — HTML (jinja2), PDF (PdfPages), JSON, the
  separate figure files and the reports index;
* :mod:`~bearingcert.reports.animation` — ``bearingcert.animate``;
* :mod:`~bearingcert.reports.early` — the early writer ``bearingcert certify`` forks.

The public names below are imported from their modules on first use.
"""

from __future__ import annotations

import importlib

#: The public names and the module of this package that holds each: imported on first
#: use (PEP 562), so that a module of the package (``early.py``: the early writer the
#: command line forks before the report stack is imported) can be imported alone.
_MODULES = {
    "content": ("Section", "Table", "format_value", "source_date"),
    "sections": ("report_sections",),
    "figures": ("FIGURE_WIDTH", "ReportFigure", "report_figures", "standalone"),
    "plots": ("MAX_LABELLED_ROBOTS", "MAX_PLOTTED_ROBOTS", "RC_PARAMS", "figure_svg",
              "plot_text", "plotted_followers", "report_style"),
    "writer": ("FORMATS", "INDEX_NAME", "MANIFEST_NAME", "REPORT_FILES", "atomic_write",
               "certificate_json", "read_manifest", "render_html", "render_index",
               "render_pdf", "report_dirname", "write_manifest", "write_report"),
}
_HOME = {name: module for module, names in _MODULES.items() for name in names}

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


def __getattr__(name: str):
    """Import a public name's module on first use."""
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, the lazily imported ones included."""
    return sorted(set(globals()) | set(_HOME))
