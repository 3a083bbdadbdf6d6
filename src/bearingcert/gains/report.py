"""The gain analysis's report: :class:`GainReport`, its verdict, and the paper's conditions as quoted.

:func:`bearingcert.gains.analyze.analyze_gains` fills it; the verdict is the
a-priori proof (:attr:`GainReport.verdict`), the paper's conditions (8) and
(18) are evidence (:class:`PaperCondition`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from bearingcert.gains.apriori import AprioriCertificate
from bearingcert.gains.design import GainDesign
from bearingcert.gains.region import AdmissibleRegion
from bearingcert.proofs.start import ProofReport
from bearingcert.proofs.summary import apriori_section

__all__ = ["PaperCondition", "LeaderSpeed", "SpecGains", "GainReport"]


@dataclass(frozen=True)
class PaperCondition:
    """One of the paper's conditions, (8) or (18), as published: evaluated, not proven.

    Attributes
    ----------
    theorem : int
        1 (fixed leaders, condition (8)) or 2 (moving leaders, condition (18)).
    satisfied : bool
        ``a b > kappa``.
    margin : float
        ``a b / kappa``.
    kappa : float
        The threshold.
    applicable : bool
        The theorem that matches the spec's leaders.
    rigorous : bool
        The inputs it uses are proven (``lambda``, and ``vtilde`` for Theorem 2).
    method : str
        With which sigma, S0 and lambda; the hypotheses it does not prove.
    rate, e0 : float or None
        Theorem 1: the rate ``atilde`` and ``||e(0)||`` of its envelope.
    envelope : str or None
        Theorem 1: the envelope, when the rate is positive.
    bound_radius, vtilde : float or None
        Theorem 2: the ultimate-bound radius and the leader speed it uses.
    vtilde_method : str or None
        Theorem 2: how ``vtilde`` was obtained (over the horizon only).
    """

    theorem: int
    satisfied: bool
    margin: float
    kappa: float
    applicable: bool
    rigorous: bool
    method: str
    rate: float | None = None
    e0: float | None = None
    envelope: str | None = None
    bound_radius: float | None = None
    vtilde: float | None = None
    vtilde_method: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the condition as JSON-ready data.

        Returns
        -------
        dict
        """
        head = {"satisfied": self.satisfied, "margin": self.margin, "kappa": self.kappa}
        if self.theorem == 1:
            head.update({"rate": self.rate, "e0": self.e0, "applicable": self.applicable,
                         "envelope": self.envelope})
        else:
            head.update({"bound_radius": self.bound_radius, "vtilde": self.vtilde,
                         "vtilde_method": self.vtilde_method, "applicable": self.applicable})
        return {**head, "rigorous": self.rigorous, "method": self.method}


@dataclass(frozen=True)
class LeaderSpeed:
    """The leaders' speed over the simulation horizon (the paper's ``vtilde``, evidence).

    Attributes
    ----------
    value : float
        ``max ||v(t)||`` over ``[0, horizon]`` (0 for fixed leaders).
    bound : SupNormBound or None
        How it was bounded (None for fixed leaders).
    horizon : float or None
        The window (None for fixed leaders).
    """

    value: float
    bound: Any = None
    horizon: float | None = None

    @property
    def method(self) -> str:
        """How it was obtained."""
        return "fixed leaders (v = 0)" if self.bound is None else self.bound.method

    @property
    def rigorous(self) -> bool:
        """True when ``value`` is a proven bound over the window."""
        return True if self.bound is None else bool(self.bound.rigorous)

    def to_dict(self) -> dict[str, Any]:
        """Return the speed bound as JSON-ready data.

        Returns
        -------
        dict
        """
        if self.bound is None:
            return {"value": 0.0, "sampled": 0.0, "method": self.method, "rigorous": True,
                    "settings": {}}
        return {"value": self.value, **self.bound.to_dict(), "t_range": [0.0, self.horizon]}


@dataclass(frozen=True)
class SpecGains:
    """The spec's own gains against its own limits.

    Attributes
    ----------
    in_limits : bool or None
        Inside ``gain_limits`` (None when the spec sets none).
    effort_ok : bool or None
        The a-priori input bound below ``u_max`` (None without ``u_max``).
    input_bound : float or None
        ``max_deg (2 a + b psitilde_max^2 / (2 sqrt(eps)))`` of the regularised law.
    """

    in_limits: bool | None = None
    effort_ok: bool | None = None
    input_bound: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the check as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"in_limits": self.in_limits, "effort_ok": self.effort_ok,
                "input_bound": self.input_bound}


@dataclass(frozen=True)
class GainReport:
    """Gain certification of a formation's spec gains, region and recommendation.

    Attributes
    ----------
    name : str
        Formation name.
    n, m : int
        Robots and edges.
    moving_leaders : bool
        True when Theorem 2 applies, else Theorem 1.
    a, b : float
        The spec's gains.
    S0 : float
        ``S_0`` used (the upper end of an interval).
    S0_source : str
        Where it came from.
    sigma : float
        ``sigma`` used (the lower end of an interval).
    sigma_source : str
        ``"given"``, ``"interval (worst case)"``, ``"a priori (...)"`` or ``"posterior (...)"``.
    lambda_min_used : float
        The ``lambda`` in ``kappa``.
    lambda_min_float : float or None
        The float ``lambda_min(B_ff)`` beside it.
    lambda_method : str
        Which ``lambda`` and how it was obtained.
    lambda_rigorous : bool
        True when ``lambda_min_used`` is a proved lower bound.
    kappa1, kappa2 : float
        Thresholds of (8) and (18).
    kappa_range : dict
        Best/worst ``kappa`` of the applicable theorem over the S0 and sigma intervals.
    theorem1, theorem2 : PaperCondition
        The paper's conditions (8) and (18) as published.
    vtilde : LeaderSpeed
        The bound on the leaders' speed and how it was obtained.
    region : AdmissibleRegion
        The gains that certify the start a priori (sharpened condition at
        ``r = ||e(0)||``; Theorem 2's for moving leaders).
    recommended : GainDesign
        The design in that region (Theorem 2's rate and set radius for moving leaders).
    notes : list of str
        Caveats.
    apriori : AprioriCertificate or None
        The a-priori (invariant-ball) certificate of the spec's start and gains.
    spec_gains : SpecGains
        The spec's gains against its own limits and ``u_max``.
    proof : ProofReport or None
        The a-priori proof for all t (the compensation-free ball, the sliding patterns).
    pattern_radius : float or None
        The radius the region certifies by the sliding-pattern certificate (``a b >=
        kappa_P(r) (1 + margin)``); None when the region is the invariant ball's.
    """

    name: str
    n: int
    m: int
    moving_leaders: bool
    a: float
    b: float
    S0: float
    S0_source: str
    S0_interval: tuple[float, float] | None
    sigma: float
    sigma_source: str
    sigma_interval: tuple[float, float] | None
    lambda_min_used: float
    lambda_min_float: float | None
    lambda_method: str
    lambda_rigorous: bool
    kappa1: float
    kappa2: float
    kappa_range: dict[str, float]
    theorem1: PaperCondition
    theorem2: PaperCondition
    vtilde: LeaderSpeed
    region: AdmissibleRegion
    recommended: GainDesign
    margin: float
    notes: list[str] = field(default_factory=list)
    apriori: AprioriCertificate | None = None
    spec_gains: SpecGains = field(default_factory=SpecGains)
    proof: ProofReport | None = None
    pattern_radius: float | None = None
    formation_ref: Any = field(default=None, repr=False, compare=False)

    @property
    def ab(self) -> float:
        """The product ``a b`` of the spec's gains."""
        return self.a * self.b

    @property
    def applicable(self) -> int:
        """The theorem that applies: 2 with moving leaders, else 1."""
        return 2 if self.moving_leaders else 1

    @property
    def satisfied(self) -> bool:
        """True when the spec's gains meet the paper's condition of the applicable theorem.

        The paper's condition evaluated with the ``sigma`` and ``S0`` used; its
        hypotheses are not proven (this is not the verdict: see :attr:`verdict`).
        """
        th = self.theorem2 if self.moving_leaders else self.theorem1
        return bool(th.satisfied)

    @property
    def certified(self) -> bool:
        """True when the a-priori certificate covers the spec's start (see :attr:`verdict`)."""
        return self.verdict == "certified"

    @property
    def verdict(self) -> str:
        """``"certified"``, ``"not certified"`` or ``"inconclusive (...)"``: the a-priori proof.

        ``certified``: the compensation-free invariant-ball proof
        (:func:`bearingcert.proofs.start.prove_start`) covers the spec's start —
        proven ``lambda``, the start in an invariant ball, Assumption 1 on it for
        all ``t``, the sups on ``[0, inf)``, gain limits and ``u_max`` — and the
        design did not fail. The paper-style radii (:attr:`apriori`) assume no
        sliding on ``xi = 0`` and do not decide it.
        """
        if not self.lambda_rigorous:
            return "inconclusive (lambda_min is a float, not a proved bound)"
        pr = self.proof
        if pr is None:
            return "inconclusive (no a-priori proof computed)"
        if pr.holds:
            if not self.region.empty and not self.recommended.optimal:
                return f"inconclusive (design: {self.recommended.status})"
            return "certified"
        undecided = [name for name, ok in (
            ("Assumption 1 for all t >= 0", None if pr.assumption1 is None else pr.assumption1.holds),
            ("sup psitilde on [0, inf)", True if pr.psitilde_sup.proven else None),
            ("vtilde on [0, inf)", True if pr.vtilde is None or pr.vtilde.proven else None),
            ("psitilde -> 0", True if pr.limit is None else pr.limit.vanishes)) if ok is None]
        definite = (not pr.ball.holds and pr.ball.beta is None and "not proven" not in pr.ball.reason) \
            or not pr.gain_limits_ok or pr.inputs.holds is False or not pr.law_covered \
            or (pr.assumption1 is not None and pr.assumption1.holds is False) \
            or (pr.limit is not None and pr.limit.vanishes is False)
        if undecided and not definite:
            return f"inconclusive ({undecided[0]} not proven)"
        return "not certified"

    @property
    def exit_code(self) -> int:
        """0 certified, 1 not certified, 3 inconclusive."""
        v = self.verdict
        return 0 if v == "certified" else (1 if v == "not certified" else 3)

    def to_dict(self) -> dict[str, Any]:
        """Return the report as JSON-ready data.

        Returns
        -------
        dict
        """
        return {
            "name": self.name, "n": self.n, "m": self.m,
            "moving_leaders": self.moving_leaders, "applicable_theorem": self.applicable,
            "gains": {"a": self.a, "b": self.b}, "ab": self.ab,
            "S0": self.S0, "S0_source": self.S0_source,
            "S0_interval": list(self.S0_interval) if self.S0_interval else None,
            "sigma": self.sigma, "sigma_source": self.sigma_source,
            "sigma_interval": list(self.sigma_interval) if self.sigma_interval else None,
            "lambda_min_used": self.lambda_min_used, "lambda_min_float": self.lambda_min_float,
            "lambda_method": self.lambda_method, "lambda_rigorous": self.lambda_rigorous,
            "kappa1": self.kappa1, "kappa2": self.kappa2, "kappa_range": dict(self.kappa_range),
            "margin": self.margin,
            "theorem1": self.theorem1.to_dict(), "theorem2": self.theorem2.to_dict(),
            "vtilde": self.vtilde.to_dict(),
            "region": self.region.to_dict(),
            "recommended": self.recommended.to_dict(),
            "verdict": self.verdict, "satisfied": self.satisfied, "certified": self.certified,
            "apriori": apriori_section(self.formation_ref, self.proof, self.apriori),
            "spec_gains": self.spec_gains.to_dict(),
            "notes": list(self.notes),
            "proof": None if self.proof is None else self.proof.to_dict(),
            "pattern_radius": self.pattern_radius,
        }

    def __repr__(self) -> str:
        """One line: name, verdict, gains, the applicable kappa, the recommendation."""
        name = self.name if len(self.name) <= 80 else self.name[:77] + "..."
        kname = "kappa2" if self.moving_leaders else "kappa1"
        kappa = self.kappa2 if self.moving_leaders else self.kappa1
        rec = self.recommended
        recommended = "none" if rec.a is None else f"({rec.a:.4g}, {rec.b:.4g})"
        return (f"GainReport({name!r}, verdict={self.verdict!r}, a={self.a:g}, b={self.b:g}, "
                f"{kname}={kappa:.4g}, recommended={recommended})")

    def _repr_html_(self) -> str:
        """A small table for notebooks: verdict, gains, the paper's kappas, recommendation."""
        import html

        rec = self.recommended
        kname = "kappa2 (18)" if self.moving_leaders else "kappa1 (8)"
        kappa = self.kappa2 if self.moving_leaders else self.kappa1
        rows = [("verdict (the a-priori proof)", self.verdict),
                ("spec gains", f"a = {self.a:g}, b = {self.b:g} (a b = {self.ab:.4g})"),
                (f"paper's {kname}", f"{kappa:.4g} with sigma = {self.sigma:.4g}, "
                                     f"S0 = {self.S0:.4g} (evidence)"),
                ("lambda used", f"{self.lambda_min_used:.6g}"
                                + (" (proven)" if self.lambda_rigorous else " (float)")),
                ("admissible region", self.region.reason),
                ("recommended", "none: " + rec.status if rec.a is None else
                 f"a = {rec.a:.4g}, b = {rec.b:.4g} ({rec.objective})")]
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in rows)
        return (f"<div class='bearingcert-gains'><b>Gains of {html.escape(self.name)}</b>"
                f"<table>{body}</table></div>")
