"""The a-priori figures of a certificate in one typed section (``certificate.json``'s
``apriori``): the ball's radii and rates, what certifies the start, Assumption 1 for all t,
the paper-style radii (conditional), the sliding-pattern and transient certificates."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.proofs.pattern import PatternCertificate
from bearingcert.proofs.start import ProofReport
from bearingcert.model.formation import Formation

if TYPE_CHECKING:
    from bearingcert.proofs.prefix.certificate import PrefixCertificate

__all__ = ["AprioriSummary", "apriori_summary", "apriori_section"]


@dataclass(frozen=True)
class AprioriSummary:
    """The flat a-priori figures of a certificate (``certificate.json``'s ``apriori``).

    Attributes
    ----------
    attempted : bool
        A proof was run (False: every figure is None, ``method`` says "not attempted").
    e0_norm : float or None
        ``||e(0)||``.
    certified_by : str or None
        The certificates that prove the start, in words.
    proof_holds : bool or None
        The proof covers the start.
    radius_ball, r_min, r : float or None
        The geometric limit, the smallest invariant radius, the ball used.
    radius_paper, radius_sharpened : float or None
        The paper-style radii (conditional on no sliding).
    assumption1_all_time : bool or None
        Assumption 1 on the ball for all ``t``.
    assumption1_reason : str
        Its sentence.
    sigma, Y, Sbar, rate : float or None
        The ball's edge bounds, scale bound and decay rate.
    psitilde_sup, vtilde : float or None
        The proven sups.
    method : str
        The ball's method.
    conditional : mapping or None
        The paper-style conditions as data.
    pattern : PatternCertificate or None
        The sliding-pattern certificate; ``pattern_holds`` whether it proves the start.
    prefix : PrefixCertificate or None
        The validated transient; ``prefix_holds`` whether it proves the start.
    """

    attempted: bool
    e0_norm: float | None = None
    certified_by: str | None = None
    proof_holds: bool | None = None
    radius_ball: float | None = None
    r_min: float | None = None
    r: float | None = None
    radius_paper: float | None = None
    radius_sharpened: float | None = None
    assumption1_all_time: bool | None = None
    assumption1_reason: str = "no proof attempted"
    sigma: float | None = None
    Y: float | None = None
    Sbar: float | None = None
    rate: float | None = None
    psitilde_sup: float | None = None
    vtilde: float | None = None
    method: str = "not attempted"
    conditional: Mapping[str, Any] | None = None
    pattern: PatternCertificate | None = None
    pattern_holds: bool = False
    prefix: PrefixCertificate | None = None
    prefix_holds: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The JSON section (its layout fixed by ``schema/certificate.schema.json``).

        Returns
        -------
        dict
        """
        if not self.attempted:
            return {"e0_norm": None, "certified_by": None, "radius_ball": None, "r_min": None,
                    "radius_paper": self.radius_paper,
                    "radius_sharpened": self.radius_sharpened,
                    "assumption1_all_time": None, "assumption1_reason": self.assumption1_reason,
                    "sigma": None, "Y": None, "Sbar": None, "rate": None,
                    "method": self.method, "conditional": self.conditional, "pattern": None,
                    "prefix": None}
        return {
            "e0_norm": self.e0_norm, "certified_by": self.certified_by,
            "proof_holds": self.proof_holds,
            "radius_ball": self.radius_ball, "r_min": self.r_min, "r": self.r,
            "radius_paper": self.radius_paper, "radius_sharpened": self.radius_sharpened,
            "assumption1_all_time": self.assumption1_all_time,
            "assumption1_reason": self.assumption1_reason,
            "sigma": self.sigma, "Y": self.Y, "Sbar": self.Sbar, "rate": self.rate,
            "psitilde_sup": self.psitilde_sup, "vtilde": self.vtilde,
            "method": self.method, "conditional": self.conditional,
            "pattern": _pattern_section(self.pattern, self.pattern_holds),
            "prefix": None if self.prefix is None else {**self.prefix.to_dict(),
                                                        "holds": self.prefix_holds},
        }


def apriori_summary(formation: Formation | None, proof: ProofReport | None,
                    conditional: Any = None) -> AprioriSummary:
    """The flat a-priori figures: radii, what certifies the start, Assumption 1 for all t.

    Parameters
    ----------
    formation : Formation or None
        The formation.
    proof : ProofReport or None
        The a-priori proof.
    conditional : AprioriCertificate or None
        The paper-style conditions (:mod:`bearingcert.gains.apriori`), reported
        as conditional radii.

    Returns
    -------
    AprioriSummary
    """
    paper = conditional.to_dict() if conditional is not None else {}
    radii = {"radius_paper": paper.get("radius_paper"),
             "radius_sharpened": paper.get("radius_sharpened"), "conditional": paper or None}
    if proof is None:
        return AprioriSummary(attempted=False, **radii)
    ball = proof.ball
    a1 = proof.assumption1
    sbar = None
    if formation is not None and ball.r is not None:
        c = formation.targets - formation.targets.mean(axis=0)
        sbar = float(np.linalg.norm(c) / math.sqrt(formation.n) + ball.r / math.sqrt(formation.n))
    return AprioriSummary(
        attempted=True, e0_norm=ball.e0_norm, certified_by=proof.certified_by,
        proof_holds=proof.holds, radius_ball=ball.radius, r_min=ball.r_min, r=ball.r,
        assumption1_all_time=None if a1 is None else a1.holds,
        assumption1_reason="no ball radius to prove it on" if a1 is None else a1.reason,
        sigma=ball.sigma, Y=ball.Y, Sbar=sbar, rate=ball.beta,
        psitilde_sup=proof.psitilde_sup.value,
        vtilde=None if proof.vtilde is None else proof.vtilde.value, method=ball.method,
        pattern=proof.pattern, pattern_holds=proof.pattern_holds, prefix=proof.prefix,
        prefix_holds=proof.prefix_holds, **radii)


def apriori_section(formation: Formation | None, proof: ProofReport | None,
                    conditional: Any = None) -> dict[str, Any]:
    """The flat ``apriori`` section as JSON-ready data (:func:`apriori_summary`).

    Parameters
    ----------
    formation : Formation or None
        The formation.
    proof : ProofReport or None
        The a-priori proof.
    conditional : AprioriCertificate or None
        The paper-style conditions.

    Returns
    -------
    dict
    """
    return apriori_summary(formation, proof, conditional).to_dict()


def _pattern_section(p: PatternCertificate | None, holds: bool) -> dict[str, Any] | None:
    """``apriori.pattern``: the sliding-pattern certificate's figures (None when not run)."""
    if p is None:
        return None
    return {"holds": holds, "attempted": p.attempted, "reason": p.reason,
            "kappa0": p.kappa0, "kappa_limit": p.kappa_limit, "ab": p.ab,
            "radius": p.radius, "r_sigma": p.r_sigma, "r": p.r, "rate": p.rate,
            "radius_rate": p.radius_rate, "radius_practical_radius": p.radius_practical,
            "practical_radius": p.practical_radius, "practical_rate": p.practical_rate,
            "practical_K": p.practical_K, "practical_method": p.practical_method,
            "radius_practical_method": p.radius_practical_method, "eps": p.eps, "patterns": p.patterns,
            "vtilde": p.vtilde, "ultimate_radius": p.ultimate_radius,
            "exact_ranks": p.exact_ranks, "supports_exact": p.supports_exact,
            "mu_verified": p.mu_verified, "worst_pattern": p.worst_pattern,
            "method": p.method}
