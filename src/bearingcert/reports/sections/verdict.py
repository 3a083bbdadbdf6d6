"""The report section: the verdict with its key figures and every check."""

from __future__ import annotations

from typing import TYPE_CHECKING


from bearingcert.reports.content import (
    Section,
    Table,
    _Methods,
    key_figures,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _verdict(c: Certificate, methods: _Methods) -> Section:
    rows = tuple((ch.title, ch.role, ch.status, ch.message, methods.ref(ch.method, ch.tolerance))
                 for ch in c.checks)
    checks = Table(("check", "role", "status", "finding", "method"), rows,
                   "Every check. Roles: proof (decides certified), corroboration (the simulation "
                   "against the proof), motion (decides empirical or failed without a proof), "
                   "evidence (shown, never decisive). Methods: see the Methods section.",
                   wrap=(0, 3))
    paras = [f"Verdict: {c.verdict.upper()} (exit code {c.exit_code}).", c.headline]
    steps = tuple(getattr(c, "next_steps", ()) or ())
    if steps:
        paras.append("What would make it certified (computed for this spec; nearest first):")
        paras += [f"{k}. {s.text} [{s.method}]" for k, s in enumerate(steps, start=1)]
    said = c.headline.lower()
    after = [f"Also: {r}" for r in c.reasons[1:] if r.rstrip(".").lower() not in said]
    after += [f"Note: {n}" for n in c.notes]
    return Section("verdict", "Verdict", tuple(paras),
                   (Table(("", ""), tuple(key_figures(c)), "Key figures.", wrap=(1,)), checks),
                   after=tuple(after))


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
    return _verdict(ctx.certificate, ctx.methods)
