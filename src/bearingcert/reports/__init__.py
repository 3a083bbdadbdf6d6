"""Reports of a certificate: content, figures, HTML, PDF and JSON, written atomically."""

from __future__ import annotations

from bearingcert.reports.content import (
    Section,
    Table,
    format_value,
    report_sections,
    source_date,
)
from bearingcert.reports.plots import (
    MAX_LABELLED_ROBOTS,
    MAX_PLOTTED_ROBOTS,
    RC_PARAMS,
    figure_assumptions,
    figure_errors,
    figure_gain_region,
    figure_svg,
    figure_topology,
    figure_trajectories,
    plot_text,
    plotted_followers,
    report_figures,
)
from bearingcert.reports.writer import (
    FORMATS,
    MANIFEST_NAME,
    REPORT_FILES,
    atomic_write,
    certificate_json,
    read_manifest,
    render_html,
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
    "MAX_PLOTTED_ROBOTS",
    "MAX_LABELLED_ROBOTS",
    "figure_topology",
    "figure_gain_region",
    "figure_trajectories",
    "figure_errors",
    "figure_assumptions",
    "report_figures",
    "figure_svg",
    "plot_text",
    "plotted_followers",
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
