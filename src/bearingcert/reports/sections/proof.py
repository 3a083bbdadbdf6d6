"""The report section: the a-priori proof: which certificate proves the start, and its parts."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any


from bearingcert.reports.content import (
    Section,
    Table,
    _Methods,
    _kv,
    _n,
    _point,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _a1_counterexample_rows(a1: Any) -> list[tuple[str, ...]]:
    cx = getattr(a1, "counterexample", None) if a1 is not None else None
    if not cx:
        return []
    return [(str(cx.get("robot")), _n(cx.get("t")), _point(cx.get("x", ())),
             _n(cx.get("psi_norm")), _n(cx.get("psitilde")))]


def _proof(c: Certificate, methods: _Methods) -> Section:
    proof = c.proof
    ap = c.apriori()
    rows = tuple((ch.title, ch.status, ch.message, methods.ref(ch.method, ch.tolerance))
                 for ch in c.checks if ch.role == "proof" and ch.key != "uniqueness")
    paras = []
    if proof is not None and proof.holds:
        paras.append(f"Proven for all t >= 0 by the compensation-free invariant ball (docs/theory.md "
                     f"9b): ||e(0)|| = {_n(ap.e0_norm)} <= r = {_n(ap.r)} < the geometric "
                     f"limit {_n(ap.radius_ball)}; ||e(t)|| <= exp(-beta t) ||e(0)|| + "
                     f"sqrt(n_f) int exp(-beta (t - s)) (psitilde(s) + vtilde) ds with beta = "
                     f"{_n(ap.rate)}. It needs no condition on b and covers the regularised "
                     "law that is simulated.")
    else:
        paras.append("No proof covers this start; the parts are listed below with the first one "
                     "that fails.")
    if c.entry_time is not None:
        sr = proof.start_radius if proof is not None else None
        paras.append(f"The simulated state enters the certified ball at t = {_n(c.entry_time)}: "
                     f"from then on convergence{'' if sr is None else sr.within()} is proven, "
                     "if the simulation is accurate.")
    tables = [Table(("part of the proof", "status", "finding", "method"), rows,
                    "The a-priori proof, for all t >= 0 (nothing here looks at the simulation).",
                    wrap=(0, 2))]
    nums = [("||e(0)||", ap.e0_norm),
            ("Geometric limit r_sigma = min ||y*_k|| / c_k", ap.radius_ball),
            ("Smallest invariant radius r_min", ap.r_min),
            ("Ball radius used r", ap.r),
            ("Decay rate beta = a lambda / (2 Y(r))", ap.rate),
            ("sigma(r) (edge lengths stay above)", ap.sigma),
            ("Y(r) (edge lengths stay below)", ap.Y),
            ("Sbar(r) (scale stays below)", ap.Sbar),
            ("sup psitilde over t >= 0", ap.psitilde_sup),
            ("sup ||v|| over t >= 0 (vtilde)", ap.vtilde)]
    tables.append(_kv([(k, "n/a" if v is None else _n(v)) for k, v in nums],
                      "The ball's figures (n/a: no invariant ball)."))
    a1 = None if proof is None else proof.assumption1
    cx = _a1_counterexample_rows(a1)
    if cx:
        tables.append(Table(("robot", "t", "x", "||psi_i||", "psitilde(t)"), tuple(cx),
                            "Assumption 1 refuted on the ball: a point where ||psi_i|| exceeds "
                            "psitilde (interval arithmetic, rigorous)."))
    g = c.gains
    apc = getattr(g, "apriori", None) if g is not None else None
    if apc is not None:
        rows2 = []
        for rad in (apc.paper, apc.sharpened):
            rows2.append((rad.condition, _n(rad.radius), "yes" if rad.verified else "no",
                          getattr(rad, "reason", "") or ""))
        tables.append(Table(("condition", "radius r*", "verified", "note"), tuple(rows2),
                            "The paper-style radii (Theorem "
                            f"{apc.theorem}): conditional on no bearing error being exactly 0, "
                            "which law (3) violates by sliding, so NOT guaranteed and not used "
                            "as the proof.", wrap=(3,)))
    return Section("proof", "The proof for all t >= 0", tuple(paras), tuple(tables))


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
    return _proof(ctx.certificate, ctx.methods)
