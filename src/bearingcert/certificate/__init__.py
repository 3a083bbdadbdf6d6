"""Certificates and reports: one verdict with its evidence, as HTML, PDF and JSON.

:func:`certify` runs rigidity (issue 2), gains (issue 4), simulation and the
assumption checks (issue 3) on a formation and returns a :class:`Certificate`
with one verdict — ``certified``, ``empirical``, ``failed`` or
``inconclusive`` — and every check's method, tolerance and settings.
:func:`write_report` writes its HTML, PDF and JSON reports atomically.
"""

from __future__ import annotations

from bearingcert.certificate.certify import (
    Certificate,
    CertifySettings,
    Check,
    certify,
    decide_verdict,
    environment_versions,
    regularization_floor,
)
from bearingcert.certificate.reports import (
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
    "Certificate",
    "CertifySettings",
    "Check",
    "certify",
    "decide_verdict",
    "environment_versions",
    "regularization_floor",
    "atomic_write",
    "certificate_json",
    "read_manifest",
    "render_html",
    "render_pdf",
    "report_dirname",
    "write_manifest",
    "write_report",
]
