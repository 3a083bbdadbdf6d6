"""Gain certification and design: conditions (8) and (18) of the paper.

Theorem 1 (fixed leaders) needs ``a b > kappa_1 = 2 n^2 S_0 / (m sigma
lambda)`` and then ``||e(t)|| <= ||e(0)|| exp(-atilde t / 2)`` with
``atilde = a lambda / (2 n S_0) - n / (b m sigma)``; Theorem 2 (moving
leaders) needs ``a b > kappa_2 = 2 kappa_1`` and the error enters the ball
of radius ``sqrt(4 b^2 m^2 sigma^2 vtilde^2 / n)``. ``lambda`` is
``lambda_min(B_ff)`` — its rigorous lower bound when one is proved (which
makes ``kappa`` a rigorous upper threshold), else the float.

The admissible region ``{a, b > 0 : a b >= kappa (1 + margin)}`` with the
gain limits and the control-effort limit is convex (``geo_mean(a, b) >=
sqrt(kappa (1 + margin))``); the design objectives are small cvxpy
problems solved by Clarabel, parameterised (DPP) so a sweep reuses one
compiled problem.

Assumptions 2 (``S(t) <= S_0``) and 4 (``||y_k(t)|| > sigma``) are
properties of the trajectory: the verdicts here hold *given* them, and the
simulation must check them (``sigma: auto`` is an a-priori value)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.errors import SolverError, SpecError
from bearingcert.gains.conditions import kappa_threshold
from bearingcert.gains.design import OBJECTIVES, GainDesign, design_gains, rate_at
from bearingcert.gains.region import (
    DEFAULT_GAIN_LIMITS,
    AdmissibleRegion,
    admissible_region,
)
from bearingcert.rigidity.graph import edge_lengths, formation_scale
from bearingcert.types import Objective

__all__ = ['GainReport', 'analyze_gains']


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
    theorem1, theorem2 : dict
        Verdicts, margins, rate, envelope data, bound radius.
    vtilde : dict
        The bound on the leaders' speed and how it was obtained.
    region : AdmissibleRegion
        The region for the applicable theorem.
    recommended : GainDesign
        The design.
    notes : list of str
        Caveats (assumptions to check along the trajectory).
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
    theorem1: dict[str, Any]
    theorem2: dict[str, Any]
    vtilde: dict[str, Any]
    region: AdmissibleRegion
    recommended: GainDesign
    margin: float
    notes: list[str] = field(default_factory=list)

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
        """True when the spec's gains meet the applicable theorem's condition."""
        th = self.theorem2 if self.moving_leaders else self.theorem1
        return bool(th["satisfied"])

    @property
    def verdict(self) -> str:
        """``"satisfied"``, ``"not satisfied"`` or ``"inconclusive"`` (with the reason)."""
        if not self.satisfied or self.region.empty:
            return "not satisfied"
        if not self.lambda_rigorous:
            return "inconclusive (lambda_min is a float, not a proved bound)"
        if not self.recommended.optimal:
            return f"inconclusive (design: {self.recommended.status})"
        return "satisfied"

    @property
    def exit_code(self) -> int:
        """0 satisfied, 1 not satisfied or region empty, 3 inconclusive."""
        v = self.verdict
        return 0 if v == "satisfied" else (1 if v == "not satisfied" else 3)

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
            "theorem1": dict(self.theorem1), "theorem2": dict(self.theorem2),
            "vtilde": dict(self.vtilde),
            "region": self.region.to_dict(),
            "recommended": self.recommended.to_dict(),
            "verdict": self.verdict, "satisfied": self.satisfied,
            "notes": list(self.notes),
        }


def _interval_or_number(value, name: str, worst: str):
    """(used, interval or None) from a number or [lo, hi]."""
    if isinstance(value, (list, tuple)):
        lo, hi = float(value[0]), float(value[1])
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise SpecError(f"must be a positive interval [lo, hi], got {list(value)}", field=name)
        return (lo if worst == "lo" else hi), (lo, hi)
    v = float(value)
    if not (v > 0 and math.isfinite(v)):
        raise SpecError(f"must be a positive number, got {value}", field=name)
    return v, None


def _lambda_from(formation, rigidity, lambda_min) -> tuple[float, float | None, str, bool]:
    if lambda_min is not None:
        return float(lambda_min), None, "given (caller-supplied value)", True
    if rigidity is None:
        from bearingcert.rigidity import analyze_rigidity

        rigidity = analyze_rigidity(formation, rigorous=True)
    lam = float(rigidity.lambda_min)
    bound = rigidity.lambda_min_lower_bound
    if bound is not None and bound > 0:
        return float(bound), lam, f"rigorous lower bound ({rigidity.bound_method})", True
    if rigidity.unique is False:
        return 0.0, lam, f"not unique (float lambda_min = {lam:.3g}; {rigidity.lambda_min_method})", True
    return lam, lam, (f"float lambda_min, NOT a proved bound ({rigidity.lambda_min_method}; "
                      f"no bound: {rigidity.bound_method})"), False


def _sigma_from(formation, sigma, sigma_source) -> tuple[float, str, tuple | None]:
    if sigma is not None:
        used, interval = _interval_or_number(sigma, "sigma", "lo")
        src = sigma_source or "posterior (caller-supplied value)"
        if interval is not None and sigma_source is None:
            src = "posterior interval (worst case: lower end)"
        return used, src, interval
    spec_sigma = formation.spec.sigma
    if spec_sigma == "auto":
        lengths = np.concatenate([edge_lengths(formation.targets, formation.edges),
                                  edge_lengths(formation.initial, formation.edges)])
        return (float(lengths.min()),
                "a priori (min edge length over target and initial configurations)", None)
    used, interval = _interval_or_number(spec_sigma, "sigma", "lo")
    return used, ("interval (worst case)" if interval else "given"), interval


def _S0_from(formation, S0, S0_source) -> tuple[float, str, tuple | None]:
    if S0 is not None:
        used, interval = _interval_or_number(S0, "S0", "hi")
        return used, S0_source or ("posterior interval (worst case: upper end)" if interval
                                   else "posterior (caller-supplied value)"), interval
    if formation.spec.S0 is not None:
        used, interval = _interval_or_number(formation.spec.S0, "S0", "hi")
        return used, ("interval (worst case)" if interval else "given"), interval
    return float(formation_scale(formation.initial)), "initial positions (S(0))", None


def analyze_gains(
    formation,
    *,
    rigidity=None,
    objective: Objective = "max-rate",
    margin: float = 0.1,
    sigma: float | Sequence[float] | None = None,
    S0: float | Sequence[float] | None = None,
    lambda_min: float | None = None,
    rate_floor: float = 0.0,
    sigma_source: str | None = None,
    S0_source: str | None = None,
    solver_options: dict[str, Any] | None = None,
) -> GainReport:
    """Certify a formation's gains against Theorems 1 and 2 and recommend gains.

    ``S_0`` comes from the initial positions (or ``spec.S0``; an interval
    gives its upper end, the worst case), ``sigma`` from ``spec.sigma`` (a
    number; an interval gives its lower end; ``auto`` the a-priori minimum
    edge length over the target and the initial configuration), and
    ``lambda`` from the rigorous lower bound of the rigidity analysis when
    one is proved (the float beside it). The same worst-case values are
    used in the rate and the ultimate bound (any valid ``sigma``/``S_0``
    keeps the theorems valid).

    Parameters
    ----------
    formation : Formation
        A loaded formation.
    rigidity : RigidityReport, optional
        A precomputed :func:`bearingcert.rigidity.analyze.analyze_rigidity` report.
    objective : {"max-rate", "min-bound", "min-gain", "pareto"}
        The design objective (see :func:`design_gains`).
    margin : float
        Relative margin of the admissible region.
    sigma : float or (float, float), optional
        Override of ``sigma`` (e.g. the trajectory's minimum edge length).
    S0 : float or (float, float), optional
        Override of ``S_0`` (e.g. the trajectory's maximum scale).
    lambda_min : float, optional
        Explicit ``lambda`` (closed forms in tests); skips the rigidity analysis.
    rate_floor : float
        Rate floor of ``min-bound``.
    sigma_source : str, optional
        How an overriding ``sigma`` was obtained (default ``"posterior (...)"``).
    S0_source : str, optional
        How an overriding ``S0`` was obtained.
    solver_options : dict, optional
        Passed to Clarabel through cvxpy.

    Returns
    -------
    GainReport
        A solver failure does not raise: ``recommended.status`` is
        ``"inconclusive (...)"`` and ``exit_code`` is 3.

    Raises
    ------
    SpecError
        For an invalid ``sigma``/``S0`` value or objective.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> r = analyze_gains(load_formation("paper-case1"), lambda_min=0.1, sigma=3.0)
    >>> r.satisfied, round(r.kappa1, 1)
    (False, 246.6)
    """
    if objective not in OBJECTIVES:
        raise SpecError(f"unknown objective {objective!r} (choose from {', '.join(OBJECTIVES)})",
                        field="objective")
    if not (isinstance(margin, (int, float)) and margin >= 0 and math.isfinite(margin)):
        raise SpecError(f"must be a finite number >= 0, got {margin}", field="margin")
    from bearingcert.symbolic.intervals import sup_norm

    spec = formation.spec
    n, m = formation.n, formation.m
    a, b = (float(v) for v in formation.gains)
    S0_used, S0_src, S0_int = _S0_from(formation, S0, S0_source)
    sigma_used, sigma_src, sigma_int = _sigma_from(formation, sigma, sigma_source)
    lam, lam_float, lam_method, lam_rigorous = _lambda_from(formation, rigidity, lambda_min)

    k1 = kappa_threshold(n, m, S0_used, sigma_used, lam, theorem=1)
    k2 = kappa_threshold(n, m, S0_used, sigma_used, lam, theorem=2)
    theorem = 2 if formation.moving_leaders else 1
    s_best = S0_int[0] if S0_int else S0_used
    sig_best = sigma_int[1] if sigma_int else sigma_used
    kappa_range = {"best": kappa_threshold(n, m, s_best, sig_best, lam, theorem=theorem),
                   "worst": k1 if theorem == 1 else k2}

    horizon = float(spec.simulation.horizon)
    if formation.leader_velocity is not None:
        vt, vrec = sup_norm(formation.leader_velocity, (0.0, horizon))
        vtilde = {"value": vt, **vrec.to_dict(), "t_range": [0.0, horizon]}
    else:
        vt = 0.0
        vtilde = {"value": 0.0, "sampled": 0.0, "method": "fixed leaders (v = 0)",
                  "rigorous": True, "settings": {}}

    c1 = lam / (2 * n * S0_used) if lam > 0 else 0.0
    c2 = n / (m * sigma_used)
    rate = rate_at(a, b, c1, c2) if lam > 0 else -math.inf
    e0 = float(np.linalg.norm(formation.initial - formation.targets))
    th1 = {"satisfied": bool(a * b > k1), "margin": (a * b / k1) if math.isfinite(k1) else 0.0,
           "kappa": k1, "rate": rate, "e0": e0, "applicable": theorem == 1,
           "envelope": "||e(t)|| <= e0 exp(-rate t / 2)" if rate > 0 else None,
           "rigorous": lam_rigorous}
    bound_coeff = 2.0 * m * sigma_used * vt / math.sqrt(n)
    th2 = {"satisfied": bool(a * b > k2), "margin": (a * b / k2) if math.isfinite(k2) else 0.0,
           "kappa": k2, "bound_radius": bound_coeff * b, "vtilde": vt,
           "vtilde_method": vtilde["method"], "applicable": theorem == 2,
           "rigorous": lam_rigorous and bool(vtilde.get("rigorous"))}

    limits = spec.gain_limits
    a_lim = tuple(limits.a) if limits is not None and limits.a is not None else DEFAULT_GAIN_LIMITS["a"]
    b_lim = tuple(limits.b) if limits is not None and limits.b is not None else DEFAULT_GAIN_LIMITS["b"]
    if limits is not None and limits.a is not None and limits.b is not None:
        lsrc = "spec"
    else:
        lsrc = (f"default where the spec gives none: a in {list(DEFAULT_GAIN_LIMITS['a'])}, "
                f"b in {list(DEFAULT_GAIN_LIMITS['b'])}")
    max_degree, psi_max = 0, 0.0
    notes = [
        "Assumption 2 (S(t) <= S0) and Assumption 4 (||y_k(t)|| > sigma) are properties of the "
        "trajectory: the verdicts hold given them; a simulation must check them.",
    ]
    if spec.u_max is not None:
        deg = np.bincount(formation.edges.ravel(), minlength=n)[formation.n_leaders:]
        max_degree = int(deg.max()) if deg.size else 0
        if formation.bound != 0:
            psi_max, prec = sup_norm([formation.bound], (0.0, horizon))
            notes.append(f"control-effort limit uses psitilde_max = {psi_max:.6g} "
                         f"(sup over [0, {horizon:g}], {prec.method}) and eps = "
                         f"{spec.simulation.regularization:g}")
    region = admissible_region(
        k1 if theorem == 1 else k2, margin, a_lim, b_lim, u_max=spec.u_max,
        max_degree=max_degree, psitilde_max=psi_max,
        regularization=spec.simulation.regularization, limits_source=lsrc)
    try:
        design = design_gains(region, objective, rate_coeffs=(c1, c2), bound_coeff=bound_coeff,
                              rate_floor=rate_floor, solver_options=solver_options)
    except SolverError as err:
        design = GainDesign(None, None, objective, err.solver, f"inconclusive ({err.status})",
                            settings={"error": str(err)})
    if theorem == 2:
        notes.append("Theorem 2's radius and vtilde are over the simulation horizon "
                     f"[0, {horizon:g}] only.")
    if sigma_src.startswith("a priori"):
        notes.append("sigma is the a-priori minimum edge length: the simulation must confirm "
                     "that no edge gets shorter.")
    return GainReport(
        name=formation.name, n=n, m=m, moving_leaders=formation.moving_leaders, a=a, b=b,
        S0=S0_used, S0_source=S0_src, S0_interval=S0_int, sigma=sigma_used,
        sigma_source=sigma_src, sigma_interval=sigma_int, lambda_min_used=lam,
        lambda_min_float=lam_float, lambda_method=lam_method, lambda_rigorous=lam_rigorous,
        kappa1=k1, kappa2=k2, kappa_range=kappa_range, theorem1=th1, theorem2=th2,
        vtilde=vtilde, region=region, recommended=design, margin=float(margin), notes=notes)
