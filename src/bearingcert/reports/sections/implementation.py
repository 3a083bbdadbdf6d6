"""The report section: the law as implemented (sampled-data controller): evidence."""

from __future__ import annotations

from bearingcert.reports.content import Section, _n, Table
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
    imp = getattr(ctx.certificate, "implementation", None)
    if imp is None:
        return None
    return Section("implementation", "The law as implemented (evidence)", (
        imp.statement, imp.note), (Table(("quantity", "continuous law", "implemented"),
                                         tuple((k, _n(a), _n(b)) for k, a, b in imp.rows()),
                                         f"The same start over the same horizon; implemented: "
                                         f"{imp.description}."),))
