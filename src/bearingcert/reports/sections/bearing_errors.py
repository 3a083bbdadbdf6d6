"""The report section: the bearing errors the law acts on."""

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
    if ctx.certificate.trajectory is None or "bearing_errors" not in ctx.have:
        return None
    return Section("bearing-errors", "Bearing errors", (
        "The bearing errors xi_k = z_k - z*_k the law acts on. Near xi_k = 0 the "
        "compensation term b psitilde^2 xi / (||xi||^2 + eps) is large and switches sign "
        "with xi: the error chatters at about sqrt(eps) (sliding), where the "
        "compensation is lost (docs/theory.md 9a); the proof does not rely on it.",),
        figures=("bearing_errors",))
