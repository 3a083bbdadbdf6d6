"""The report section: the validated transient (an enclosure of [0, T], then the pattern ball)."""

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
    c = ctx.certificate
    if c.trajectory is None or "prefix" not in ctx.have:
        return None
    q = c.proof.prefix
    return Section("prefix", "Validated transient", (
        "A start outside every certified ball is certified by a rigorous enclosure of "
        "the closed loop on [0, T] (ball arithmetic: the boxes contain the exact "
        "trajectory, collisions excluded) that ends inside the pattern-certified ball; "
        "from T on the sliding-pattern certificate holds (docs/theory.md section 16). "
        + q.reason[0].upper() + q.reason[1:] + ".",), figures=("prefix",))
