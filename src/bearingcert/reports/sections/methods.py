"""The report section: every method and tolerance, written once (rows elsewhere refer to them)."""

from __future__ import annotations

from bearingcert.reports.content import Section
from bearingcert.reports.sections.registry import Context

__all__ = ["build"]


def build(ctx: Context) -> Section | None:
    """The section, or None when it does not apply.

    Parameters
    ----------
    ctx : Context
        The certificate, the figures available and the methods collected so far.

    Returns
    -------
    Section or None
    """
    return Section("methods", "Methods and tolerances", (), (ctx.methods.table(),))
