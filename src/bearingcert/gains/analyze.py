"""Gain certification and design: the a-priori certificate and the paper's conditions (8), (18).

The verdict is the a-priori (invariant-ball) certificate of
:mod:`bearingcert.gains.apriori`: the spec's start is certified when the
sharpened (or the corrected paper) condition is proved at ``r = ||e(0)||``,
Assumption 1 is proved on that ball for every ``t >= 0`` and, for moving
leaders, ``vtilde`` on ``[0, inf)``. The admissible region and the
recommended gains are those that certify the start the same way.

The paper's conditions are reported as published (the audit quotes them).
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

In the paper's conditions, Assumptions 2 (``S(t) <= S_0``) and 4
(``||y_k(t)|| > sigma``) are properties of the trajectory: those sections
hold *given* them, which they do not prove (``sigma: auto`` is an a-priori
value); the a-priori certificate bounds both by ``||e||`` instead."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from bearingcert.dynamics.laws import get_law
from bearingcert.errors import ArgumentError, SolverError, SpecError
from bearingcert.gains.apriori import (
    B_ZERO_REASON,
    apriori_certificate,
    check_condition,
)
from bearingcert.proofs.ball import minimal_gain
from bearingcert.gains.conditions import kappa_threshold
from bearingcert.gains.design import OBJECTIVES, GainDesign, design_gains, rate_at
from bearingcert.gains.report import GainReport, LeaderSpeed, PaperCondition, SpecGains
from bearingcert.proofs.start import ProofReport, prove_start
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.symbolic.cas import certificate_time_budget, search_time_budget
from bearingcert.tolerances import DESIGN_B_MAX_SHRINK
from bearingcert.gains.region import (
    DEFAULT_GAIN_LIMITS,
    admissible_region,
)
from bearingcert.graph import edge_lengths, formation_scale
from bearingcert.types import Objective

__all__ = ["PaperCondition", "LeaderSpeed", "SpecGains", "GainReport", "analyze_gains"]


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
    formation: FormationLike,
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
    proof: ProofReport | None = None,
    transient: bool = True,
    radius: float | None = None,
) -> GainReport:
    """Certify a formation's start and gains a priori, quote the paper's conditions, recommend gains.

    The verdict is the a-priori certificate
    (:func:`bearingcert.gains.apriori.apriori_certificate`, with ``lambda``
    the rigorous lower bound); the admissible region and the recommended
    gains are those that certify the spec's start (sharpened condition at
    ``r = ||e(0)||``; for moving leaders Theorem 2's condition, and ``b``
    small enough for its set to fit in that ball). ``sigma``/``S0``
    overrides only change the paper's sections.

    For the paper's conditions: ``S_0`` comes from the initial positions (or ``spec.S0``; an interval
    gives its upper end, the worst case), ``sigma`` from ``spec.sigma`` (a
    number; an interval gives its lower end; ``auto`` the a-priori minimum
    edge length over the target and the initial configuration), and
    ``lambda`` from the rigorous lower bound of the rigidity analysis when
    one is proved (the float beside it). The same worst-case values are
    used in the rate and the ultimate bound (any valid ``sigma``/``S_0``
    keeps the theorems valid).

    Parameters
    ----------
    formation : Formation or str or path-like
        A loaded formation.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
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
    proof : ProofReport, optional
        The a-priori proof of this formation's start under its simulated law
        (:func:`bearingcert.proofs.start.prove_start`), when the caller has it
        (``certify`` does): it is not proved a second time.
    transient : bool
        Let that proof attempt the validated transient of a start outside every ball
        (docs/theory.md section 16; seconds on a far start). False where only the paper's
        conditions and radii are wanted (topology design's kappas): the verdict then does
        not count a transient the start may have.

    radius : float, optional
        Design gains that certify every start within this distance of the target by the
        sliding-pattern certificate (fixed leaders): the region is ``a b >= kappa_P(radius)
        (1 + margin)``. Default ``||e(0)||`` (the spec's start).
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
    >>> from bearingcert.model import load_formation
    >>> r = analyze_gains(load_formation("paper-case1"), lambda_min=0.1, sigma=3.0)
    >>> r.satisfied, round(r.kappa1, 1)
    (False, 246.6)
    >>> round(r.apriori.sharpened.radius, 3), r.verdict
    (1.203, 'not certified')
    """
    formation = as_formation(formation)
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
        vtilde = LeaderSpeed(vt, vrec, horizon)
    else:
        vt = 0.0
        vtilde = LeaderSpeed(0.0)

    c1 = lam / (2 * n * S0_used) if lam > 0 else 0.0
    c2 = n / (m * sigma_used)
    rate = rate_at(a, b, c1, c2) if lam > 0 else -math.inf
    e0 = float(np.linalg.norm(formation.initial - formation.targets))
    used = (f"sigma = {sigma_used:.6g} ({sigma_src}), S0 = {S0_used:.6g} ({S0_src}), "
            f"m = {m} (all edges), lambda = {lam:.6g}")
    # b = 0 (the plain law): the paper's conditions say nothing (not an error)
    na = "" if b > 0 else f"b = 0: {B_ZERO_REASON}; "
    th1 = PaperCondition(
        theorem=1, satisfied=bool(a * b > k1),
        margin=(a * b / k1) if math.isfinite(k1) else 0.0, kappa=k1, applicable=theorem == 1,
        rigorous=lam_rigorous, rate=rate, e0=e0,
        envelope="||e(t)|| <= e0 exp(-rate t / 2)" if rate > 0 else None,
        method=(f"{na}the paper's condition (8) evaluated with {used}; hypotheses "
                "(Assumptions 1, 2, 4 for all t) not proven"))
    bound_coeff_paper = 2.0 * m * sigma_used * vt / math.sqrt(n)
    th2 = PaperCondition(
        theorem=2, satisfied=bool(a * b > k2),
        margin=(a * b / k2) if math.isfinite(k2) else 0.0, kappa=k2, applicable=theorem == 2,
        rigorous=lam_rigorous and vtilde.rigorous,
        bound_radius=bound_coeff_paper * b, vtilde=vt, vtilde_method=vtilde.method,
        method=(f"{na}the paper's condition (18) evaluated with {used}, vtilde over "
                f"[0, {horizon:g}]; hypotheses (Assumptions 1, 2, 4 and ||v|| <= vtilde "
                "for all t) not proven"))

    # the a-priori proof (the verdict), the paper-style radii, the region and the design
    law = get_law(spec.simulation.law)
    # the rigorous searches of the proof and the paper-style radii together within
    # PROOF_TIME_BUDGET_S (a limit of effort: what runs out is "not proven")
    with search_time_budget(certificate_time_budget()):
        if proof is None:
            proof = prove_start(formation, lam if lam_rigorous else None, law,
                                spec.simulation.regularization, transient=transient)
        apriori = apriori_certificate(formation, lambda_min=lam, lambda_rigorous=lam_rigorous,
                                      lambda_method=lam_method)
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
        f"Verdict: the a-priori certificate (invariant ball, {apriori.law}). {apriori.reason}.",
        ("The admissible region and the recommended gains are those that certify the start a "
         "priori: a above the invariant ball's floor (the proof), and the sharpened condition "
         "at r = ||e(0)|| (the exponential rate while no bearing error is exactly 0)"
         + (" with Theorem 2's set inside that ball." if theorem == 2 else ".")),
        ("theorem1/theorem2 (kappa1, kappa2) are the paper's conditions as published, "
         "evaluated with the sigma and S0 above; their hypotheses (Assumptions 2 and 4 along the "
         "trajectory) are not proven."),
    ]
    if spec.u_max is not None:
        from bearingcert.proofs.sups import sup_norm_all_time

        deg = np.bincount(formation.edges.ravel(), minlength=n)[formation.n_leaders:]
        max_degree = int(deg.max()) if deg.size else 0
        if formation.bound != 0:
            prec = sup_norm_all_time([formation.bound])
            if prec.proven:
                psi_max = prec.value
                notes.append(f"control-effort limit uses psitilde_max = {psi_max:.6g} "
                             f"(sup over [0, inf), {prec.method}) and eps = "
                             f"{spec.simulation.regularization:g}")
            else:
                psi_max, hrec = sup_norm([formation.bound], (0.0, horizon))
                notes.append(f"control-effort limit uses psitilde_max = {psi_max:.6g} over "
                             f"[0, {horizon:g}] only ({hrec.method}; not proven for all t: "
                             f"{prec.reason}) and eps = {spec.simulation.regularization:g}")

    start = apriori.at_start_sharpened
    data = apriori.data
    r0 = apriori.e0_upper
    if radius is not None and not (math.isfinite(radius) and radius > 0):
        raise ArgumentError(f"radius must be a positive number, got {radius!r}")
    pdata = proof.pattern.data if proof.pattern is not None else None
    # the repaired condition (8): the sliding-pattern certificate's kappa_P, when its search ran
    use_pattern = pdata is not None and pdata.attempted and theorem == 1 and lam_rigorous
    if radius is not None and not use_pattern:
        notes.append(f"--radius {radius:g} is not used: the sliding-pattern search did not run "
                     f"({proof.pattern.reason if proof.pattern is not None else 'the law is not covered'})")
    sig0 = data.sigma_lower(r0)
    infeasible = None
    b_max = None
    b_max_src = ""
    if not lam > 0:
        k_region = math.inf
    elif not sig0 > 0:
        k_region = math.inf
        infeasible = (f"the start is too far for the invariant ball: ||e(0)|| = "
                      f"{apriori.e0_norm:.6g} >= min ||y*_k||/c_k = {data.r_sigma:.6g}, so no "
                      f"gains can certify it")
    else:
        at_e0 = check_condition(data, r0, 1.0, 1.0, lam, condition="sharpened",
                                theorem=theorem)
        k_region = at_e0.kappa  # proven upper bound of kappa_S at r = ||e(0)||
        if theorem == 2:
            vrec_all = apriori.vtilde
            if vrec_all is None or not vrec_all.proven:
                k_region = math.inf
                infeasible = ("vtilde on [0, inf) is not proven ("
                              + (vrec_all.reason if vrec_all else "no velocity")
                              + "), so no gains can certify the start")
            elif vrec_all.value > 0:
                # rho(r) = 2 b m_f sigma vtilde / sqrt(n_f) <= r at r = ||e(0)||
                b_max = r0 * math.sqrt(data.n_followers) / (
                    2 * data.m_f * float(sig0) * vrec_all.value) * (1 - DESIGN_B_MAX_SHRINK)
                b_max_src = ("Theorem 2's set must fit in the ball of radius "
                             f"||e(0)|| = {apriori.e0_norm:.4g}")
    r_design = r0
    if use_pattern:
        r_design = float(radius) if radius is not None else r0
        infeasible = None
        if not r_design < pdata.r_sigma:
            k_region = math.inf
            infeasible = (f"the radius {r_design:.6g} is not inside the geometric limit "
                          f"r_sigma = {pdata.r_sigma:.6g} (a collision is possible there), so "
                          "no gains can certify it")
        else:
            k_region = pdata.kappa(r_design)  # proven upper bound of kappa_P
    if use_pattern and math.isfinite(k_region):
        d1, d2 = pdata.rate_coefficients(r_design)
        bound_coeff = 0.0
    elif math.isfinite(k_region):
        Yh = data.Y_upper(r0)
        d1 = float(lam / Yh)
        d2 = data.n_followers / (data.m_f * float(sig0)) * (1.5 if theorem == 2 else 1.0)
        vt_all = apriori.vtilde.value if theorem == 2 else 0.0
        bound_coeff = (2.0 * data.m_f * float(sig0) * vt_all / math.sqrt(data.n_followers)
                       if theorem == 2 else 0.0)
    else:
        d1 = d2 = bound_coeff = 0.0
    # the ball's requirement on a alone (no condition on b): a > a_ball
    a_ball = minimal_gain(formation, lam if lam_rigorous else None,
                          psitilde_sup=proof.psitilde_sup.value if proof.psitilde_sup.proven
                          else None,
                          vtilde=(proof.vtilde.value if proof.vtilde is not None
                                  and proof.vtilde.proven else None)
                          if formation.moving_leaders else 0.0)
    notes.append(f"The invariant-ball proof needs a > {a_ball:.6g} (any b >= 0)"
                 + ("; the region is the sliding-pattern certificate's and does not ask it."
                    if use_pattern else
                    f"; the region asks a >= {a_ball * (1 + margin):.6g} (margin {margin:g})."))
    if not b > 0:
        notes.append(f"The spec's b = 0 (the plain law): the paper's conditions (8)/(18) and "
                     f"the paper-style radii are {B_ZERO_REASON}. The admissible region and "
                     "the recommended gains (b > 0) are those of the law with compensation.")
    if use_pattern:
        notes[1] = ("The admissible region and the recommended gains are those that certify "
                    f"every start within r = {r_design:.6g} by the sliding-pattern certificate "
                    "(the repaired condition (8)): a·b >= kappa_P(r) (1 + margin), rate "
                    "alpha >= c1 a - c2 / b; no floor on a (the pattern proof needs none).")
    floor_a = None
    if not use_pattern and math.isfinite(a_ball) and a_ball > 0:
        floor_a = a_ball * (1 + margin)
        if floor_a > a_lim[1] and infeasible is None:
            infeasible = (f"the invariant ball needs a > {a_ball:.6g}, above the limit "
                          f"a <= {a_lim[1]:g}")
    elif not use_pattern and not math.isfinite(a_ball) and infeasible is None and lam > 0:
        infeasible = "no invariant ball can be proven (see the proof), so no gains certify it"
    region = admissible_region(
        k_region, margin, a_lim, b_lim, u_max=spec.u_max,
        max_degree=max_degree, psitilde_max=psi_max,
        regularization=spec.simulation.regularization, limits_source=lsrc,
        b_max=b_max, b_max_source=b_max_src, infeasible_reason=infeasible, a_floor=floor_a)
    try:
        design = design_gains(region, objective, rate_coeffs=(d1, d2), bound_coeff=bound_coeff,
                              rate_floor=rate_floor, solver_options=solver_options)
    except SolverError as err:
        design = GainDesign(None, None, objective, err.solver, f"inconclusive ({err.status})",
                            settings={"error": str(err)})
    if design.a is not None and design.b is not None and use_pattern:
        kap = pdata.kappa(r_design)
        ok = bool(design.a * design.b > kap)
        design = GainDesign(design.a, design.b, design.objective, design.solver, design.status,
                            design.rate, design.bound_radius, design.pareto,
                            {**design.settings, "quantities": (
                                "sliding-pattern certificate: rate alpha(r) >= c1 a - c2 / b, "
                                "c1 = min_Z mu_Z / Yhat(r), c2 = max_Z n_Z / Sigma(r)"),
                             "at_radius": r_design, "certifies_start": ok and r0 <= r_design,
                             "certifies_radius": ok,
                             "check": (f"a·b = {design.a * design.b:.6g} "
                                       f"{'>' if ok else '<='} kappa_P({r_design:.6g}) = "
                                       f"{kap:.6g}")})
    elif design.a is not None and design.b is not None:
        chk = check_condition(data, start.r, design.a, design.b, lam, condition="sharpened",
                              theorem=theorem,
                              vtilde=apriori.vtilde.value if theorem == 2 else 0.0)
        design = GainDesign(design.a, design.b, design.objective, design.solver, design.status,
                            design.rate, design.bound_radius, design.pareto,
                            {**design.settings, "quantities": (
                                "Theorem 2 (a priori): rate atilde - n_f/(2 b m_f sigma) and set "
                                "radius 2 b m_f sigma vtilde / sqrt(n_f)" if theorem == 2 else
                                "Theorem 1 (a priori): rate a lambda / Y - n_f / (b m_f sigma)"),
                             "at_radius": r0,
                             "certifies_start": chk.holds, "check": chk.reason})
    in_limits = effort_ok = input_bound_u = None
    if limits is not None and (limits.a is not None or limits.b is not None):
        ok = True
        for val, lim in ((a, limits.a), (b, limits.b)):
            if lim is not None and not (lim[0] <= val <= lim[1]):
                ok = False
        in_limits = ok
        if not ok:
            notes.append(f"the spec's gains a = {a:g}, b = {b:g} are outside its gain_limits "
                         f"(a in {list(limits.a) if limits.a else 'any'}, b in "
                         f"{list(limits.b) if limits.b else 'any'}): not certified")
    if region.has_effort_limit:
        bound_u = max_degree * (2 * a + region.effort_coeff * b)
        input_bound_u = bound_u
        effort_ok = bool(bound_u <= spec.u_max)
        if not effort_ok:
            notes.append(f"the a-priori input bound of the regularised law, max_deg (2 a + b "
                         f"psitilde_max^2 / (2 sqrt(eps))) = {bound_u:.6g}, exceeds u_max = "
                         f"{spec.u_max:g}: not certified")
    if theorem == 2:
        notes.append("theorem2's radius and vtilde are over the simulation horizon "
                     f"[0, {horizon:g}] only; the a-priori certificate uses vtilde on [0, inf).")
    if sigma_src.startswith("a priori"):
        notes.append("theorem1/theorem2: sigma is the minimum edge length over the target and "
                     "initial configurations, not a proven bound along the trajectory.")
    return GainReport(
        name=formation.name, n=n, m=m, moving_leaders=formation.moving_leaders, a=a, b=b,
        S0=S0_used, S0_source=S0_src, S0_interval=S0_int, sigma=sigma_used,
        sigma_source=sigma_src, sigma_interval=sigma_int, lambda_min_used=lam,
        lambda_min_float=lam_float, lambda_method=lam_method, lambda_rigorous=lam_rigorous,
        kappa1=k1, kappa2=k2, kappa_range=kappa_range, theorem1=th1, theorem2=th2,
        vtilde=vtilde, region=region, recommended=design, margin=float(margin), notes=notes,
        apriori=apriori,
        spec_gains=SpecGains(in_limits=in_limits, effort_ok=effort_ok, input_bound=input_bound_u),
        proof=proof, pattern_radius=r_design if use_pattern else None, formation_ref=formation)
