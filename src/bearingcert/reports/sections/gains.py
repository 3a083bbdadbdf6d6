"""The report section: the gains (the paper's conditions, the admissible region, the design)."""

from __future__ import annotations

from typing import TYPE_CHECKING


from bearingcert.reports.content import (
    Section,
    Table,
    _Methods,
    _kv,
    _n,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _gains(c: Certificate, methods: _Methods, have: set[str]) -> Section:
    g = c.gains
    chk = c.check("paper_condition")
    paras = [chk.message] if chk is not None else []
    tables: list[Table] = []
    if g is not None:
        d = g.to_dict()
        rows = []
        for label, th, applies in (("Theorem 1, condition (8)", d["theorem1"], not g.moving_leaders),
                                   ("Theorem 2, condition (18)", d["theorem2"], g.moving_leaders)):
            rows.append((label, _n(th.get("kappa")), _n(g.ab), _n(th.get("margin"), 3),
                         "met" if th.get("satisfied") else "NOT met", "yes" if applies else "no"))
        tables.append(Table(("condition", "kappa", "a·b", "a·b / kappa", "condition", "applies"),
                            tuple(rows), f"The paper's conditions as published, with sigma = "
                            f"{_n(g.sigma)} ({g.sigma_source}), S0 = {_n(g.S0)} ({g.S0_source}) "
                            f"and lambda = {_n(g.lambda_min_used)} "
                            f"({methods.ref(g.lambda_method)}): evidence, their hypotheses are "
                            "not proven.", wrap=()))
        rec = g.recommended
        region = g.region
        rec_rows = [("Admissible region", region.reason),
                    ("Objective", f"{rec.objective} ({rec.solver}, {rec.status})"),
                    ("Recommended a, b", "none" if rec.a is None else
                     f"a = {_n(rec.a)}, b = {_n(rec.b)}"),
                    ("Rate, bound radius", "n/a" if rec.a is None else
                     f"{_n(rec.rate)}, {_n(rec.bound_radius)}")]
        tables.append(_kv(rec_rows, "Gain design in the region the proof certifies "
                                    f"(margin {g.margin:g})."))
        front = getattr(rec, "pareto", None) or []
        if front:
            tables.append(Table(("rate floor", "a", "b", "rate", "bound radius"), tuple(
                (_n(p.get("rate_floor")), _n(p.get("a")), _n(p.get("b")), _n(p.get("rate")),
                 _n(p.get("bound_radius"))) for p in front), "The Pareto sweep.",
                collapsed=True))
    return Section("gains", "Gains", tuple(paras), tuple(tables),
                   tuple(k for k in ("gains",) if k in have))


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
    return _gains(ctx.certificate, ctx.methods, ctx.have)
