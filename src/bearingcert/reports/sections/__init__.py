"""The report's sections, one module each, built in the registry's order.

:func:`report_sections` runs every section module's ``build`` in the order of
:data:`~bearingcert.reports.sections.registry.ORDER` and keeps those that apply. Both
renderers (HTML, PDF) walk the same list, so they say the same thing.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import import_module
from typing import TYPE_CHECKING

from bearingcert.reports.content import Section
from bearingcert.reports.sections.registry import ORDER, Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["report_sections", "ORDER", "Context"]


def report_sections(certificate: Certificate, figures: Sequence[str] = ()) -> list[Section]:
    """Build the report's sections, in order.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : sequence of str
        Keys of the figures available (a section lists only those).

    Returns
    -------
    list of Section
    """
    ctx = Context(certificate, set(figures))
    out = []
    for name in ORDER:
        sec = import_module(f"bearingcert.reports.sections.{name}").build(ctx)
        if sec is not None:
            out.append(sec)
    return out
