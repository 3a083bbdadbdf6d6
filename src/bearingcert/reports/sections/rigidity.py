"""The report section: uniqueness of the target formation (Lemma 1)."""

from __future__ import annotations

from typing import TYPE_CHECKING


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


def _rigidity(c: Certificate, methods: _Methods, have: set[str]) -> Section:
    rig = c.rigidity
    chk = c.check("uniqueness")
    paras = [chk.message] if chk is not None else []
    tables: list[Table] = []
    if rig is not None:
        rows = [("Verdict", f"{rig.status.upper()} ({methods.ref(rig.method, chk.tolerance if chk else '')})"),
                ("lambda_min(B_ff), float", f"{_n(rig.lambda_min, 6)} (residual "
                                            f"{_n(rig.lambda_min_residual, 2)}; "
                                            f"{methods.ref(rig.lambda_min_method)})"),
                ("lambda_min(B_ff), proven lower bound",
                 _n(rig.lambda_min_lower_bound, 6) if rig.lambda_min_lower_bound is not None
                 else "none"),
                ("Nullity of B_ff", f"{rig.null_dimension}"
                                    + (" (exact)" if rig.null_dimension_exact else "")),
                ("Bearing rigidity rank", f"{rig.rigidity_rank} of {rig.expected_rank} "
                                          f"({'infinitesimally bearing rigid' if rig.infinitesimally_bearing_rigid else 'not infinitesimally bearing rigid'}; "
                                          f"{methods.ref(rig.rank_method)})")]
        lead = rig.leader_suggestion
        if lead is not None:
            rows.append(("Leaders", f"{lead['summary']}. Why: {lead['reason']}"))
        tables.append(_kv(rows, "Lemma 1: the leaders and the bearings fix the target formation "
                                "iff B_ff is nonsingular (Assumption 3)."))
        if rig.free_followers:
            tables.append(Table(("follower", "free directions"), tuple(
                (str(ff.get("id")), "; ".join(_point(d) for d in ff.get("directions", [])))
                for ff in rig.free_followers), "Followers the bearings do not fix (null space "
                "of B_ff, per robot).", wrap=(1,)))
        if rig.suggested_edges:
            tables.append(Table(("add edge", "length", "lambda_min after", "nullity after"), tuple(
                (f"{s_['edge'][0]}-{s_['edge'][1]}", _n(s_.get("length")),
                 _n(s_.get("lambda_min")), str(s_.get("null_dimension", "")))
                for s_ in rig.suggested_edges), "Candidate edges, one added at a time."
                + ("" if rig.suggestions_complete else " They do not suffice on their own.")))
    return Section("rigidity", "Uniqueness and topology (Lemma 1)", tuple(paras), tuple(tables),
                   tuple(k for k in ("topology",) if k in have))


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
    return _rigidity(ctx.certificate, ctx.methods, ctx.have)
