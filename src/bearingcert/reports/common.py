"""What the HTML and the PDF report share: verdict and status colours, figure numbers, plans."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING


from bearingcert.reports.content import Section
from bearingcert.reports.figures import ReportFigure, report_figures


if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__: list[str] = []

_VERDICT_COLOURS = {"certified": ("#dafbe1", "#1a7f37"), "empirical": ("#fff8c5", "#9a6700"),
                    "failed": ("#ffebe9", "#cf222e"), "inconclusive": ("#eaeef2", "#57606a")}
_STATUS_COLOURS = {"pass": "#1a7f37", "fail": "#cf222e", "inconclusive": "#57606a",
                   "not-applicable": "#57606a"}


def _numbers(sections: Sequence[Section]) -> dict[str, int]:
    out: dict[str, int] = {}
    for s in sections:
        for key in s.figures:
            out[key] = len(out) + 1
    return out


def _plans(certificate: Certificate, plans: Sequence[ReportFigure] | None) -> list[ReportFigure]:
    return list(report_figures(certificate) if plans is None else plans)
