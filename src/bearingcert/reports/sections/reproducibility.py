"""The report section: what reproduces the report (bearingcert's version, hashes).

The dependencies' versions are not in the report (a bump of one would change every
shipped report): they are in ``versions.json`` beside it
(:data:`bearingcert.reports.writer.VERSIONS_FILE`, written by ``write_report``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING


from bearingcert.reports.content import (
    Section,
    Table,
    _kv,
    source_date,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _reproducibility(c: Certificate) -> Section:
    s = c.spec
    date = source_date()
    paras = [f"Spec sha256: {s.sha256} (source: {s.source}).",
             f"Reproduce: bearingcert certify {s.source}"
             + ("" if c.settings.objective == "max-rate" else "")]
    if date is not None:
        paras.append(f"Generated (SOURCE_DATE_EPOCH): {date.strftime('%Y-%m-%d %H:%M:%S UTC')}.")
    paras.append("The versions of Python and of the numerical packages this report was "
                 "computed with are in versions.json beside it, not in the report: a "
                 "dependency update alone does not change the report.")
    own = (("bearingcert", str(c.versions.get("bearingcert", "?"))),)
    tables = [Table(("package", "version"), own, "Version (the others: versions.json)."),
              _kv([("Gain-design objective", c.settings.objective),
                   ("Gain-design margin", c.settings.margin)], "Certification settings.")]
    return Section("reproducibility", "Reproducibility", tuple(paras), tuple(tables))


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
    return _reproducibility(ctx.certificate)
