"""The checks a certificate is decided on, one builder each (uniqueness, the proof's parts and
routes, the paper's conditions, the trajectory checks) and the figure runs."""

from __future__ import annotations

from dataclasses import replace
from typing import Any


from bearingcert.certificate.checks import (
    FAIL,
    INCONCLUSIVE,
    NOT_APPLICABLE,
    PASS,
    Check,
    fmt,
    status_of,
)
from bearingcert.dynamics.laws import get_law
from bearingcert.errors import (
    IntegrationError,
)
from bearingcert.proofs.start import ProofReport
from bearingcert.simulation.settings import (
    SimulationSettings,
)
from bearingcert.model.formation import Formation

from bearingcert.certificate.model import FIGURE_RUNS_MAX_POINTS, FIGURE_RUNS_REFINE, FigureRuns

__all__ = [
]

# --------------------------------------------------------------------------- checks


def _uniqueness_check(rig: Any, error: BaseException | None) -> Check:
    title = "Uniqueness (Lemma 1): B_ff nonsingular"
    if rig is None:
        return Check("uniqueness", title, INCONCLUSIVE,
                     f"The rigidity analysis did not finish: {error}.", "rigidity analysis",
                     role="proof")
    values = {"lambda_min": rig.lambda_min, "lambda_min_lower_bound": rig.lambda_min_lower_bound,
              "status": rig.status}
    if rig.status == "unique":
        return Check("uniqueness", title, PASS,
                     f"lambda_min(B_ff) >= {fmt(rig.lambda_min_lower_bound)} > 0, proven; float "
                     f"value {fmt(rig.lambda_min)}.", rig.method, "none (rigorous)", values,
                     "proof")
    if rig.status == "not unique":
        return Check("uniqueness", title, FAIL,
                     f"B_ff is singular, proven: {rig.reason}.".replace("..", "."), rig.method,
                     "none (exact)", values, "proof")
    return Check("uniqueness", title, INCONCLUSIVE, f"Uniqueness undecided: {rig.reason}."
                 .replace("..", "."), rig.method, values=values, role="proof")


def _proof_checks(f: Formation, proof: ProofReport) -> list[Check]:
    out = []
    law = get_law(proof.law)
    out.append(Check(
        "law", "The law is covered by the proof", PASS if proof.law_covered else FAIL,
        (f"{law.title}: its b-term is phi xi with phi >= 0, so the compensation-free "
         f"certificate covers it for every eps >= 0 (simulated: eps = {proof.eps:g}).")
        if proof.law_covered else
        f"{law.title}: not covered by the invariant-ball certificate.",
        "structure of the law (declared by its ControlLaw)", role="proof",
        values={"law": proof.law, "eps": proof.eps}))
    ball = proof.ball
    out.append(Check(
        "ball", "Start inside a proven invariant ball", PASS if ball.holds else FAIL,
        ball.reason[0].upper() + ball.reason[1:] + ".", ball.method, "none (exact rational)",
        {k: getattr(ball, k) for k in ("e0_norm", "radius", "r_min", "r", "beta", "sigma", "Y",
                                       "disturbance", "psitilde_sup", "vtilde")}, "proof"))
    ps = proof.psitilde_sup
    out.append(Check("psitilde_sup", "psitilde bounded on [0, inf)", status_of(ps.proven or None),
                     f"sup psitilde(t) over t >= 0 <= {fmt(ps.value)}, proven."
                     if ps.proven else f"No proven bound of psitilde on [0, inf): {ps.reason}",
                     ps.method, role="proof", values={"value": ps.value}))
    if proof.vtilde is not None:
        vt = proof.vtilde
        out.append(Check("leader_speed", "Leader speed bounded on [0, inf)",
                         status_of(vt.proven or None),
                         f"sup ||v(t)|| over t >= 0 <= {fmt(vt.value)}." if vt.proven
                         else f"No proven bound of ||v|| on [0, inf): {vt.reason}",
                         vt.method, role="proof", values={"vtilde": vt.value}))
    if proof.limit is not None:
        lim = proof.limit
        out.append(Check("psitilde_limit", "psitilde(t) -> 0 (fixed leaders converge)",
                         status_of(lim.vanishes),
                         "psitilde(t) -> 0 as t -> inf: the proven bound tends to 0."
                         if lim.vanishes else
                         (f"psitilde(t) tends to {lim.limit}, not 0: the proof gives an ultimate "
                          "bound, not convergence." if lim.vanishes is False else
                          f"psitilde(t) -> 0 is not proven ({lim.method}): the proof gives an "
                          "ultimate bound, not convergence."), lim.method, role="proof",
                         values={"limit": lim.limit}))
    a1 = proof.assumption1
    if a1 is None:
        out.append(Check("assumption1_all_time", "Assumption 1 for all t >= 0 on the ball",
                         INCONCLUSIVE, "Not attempted: no ball radius.", "none", role="proof"))
    else:
        out.append(Check("assumption1_all_time", "Assumption 1 for all t >= 0 on the ball",
                         status_of(a1.holds), a1.reason[0].upper() + a1.reason[1:] + ".",
                         a1.method, "none (interval arithmetic, outward rounding)",
                         {"radius": a1.radius, "holds": a1.holds,
                          "counterexample": a1.counterexample}, "proof"))
    out.append(Check("gain_limits", "Gains inside the spec's gain_limits",
                     PASS if proof.gain_limits_ok else FAIL,
                     proof.gain_limits_reason[0].upper() + proof.gain_limits_reason[1:] + ".",
                     "exact comparison", role="proof"))
    free = {name: tuple(par.range) for name, par in (f.spec.parameters or {}).items()
            if par.range[0] < par.range[1]}
    if free:
        ranges = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in free.items())
        values = {"ranges": {k: list(v) for k, v in free.items()}}
        cls = proof.parameter_class
        if cls is None:
            out.append(Check(
                "parameter_class", "The declared class of dynamics is covered", INCONCLUSIVE,
                f"Not attempted: no ball radius to prove Assumption 1 on for the declared class "
                f"({ranges}).", "none", role="proof", values=values))
        else:
            out.append(Check(
                "parameter_class", "The declared class of dynamics is covered",
                status_of(cls.holds),
                f"Assumption 1 for the declared class ({ranges}), the parameters as interval "
                f"coordinates: {cls.reason}.", cls.method,
                "none (interval arithmetic, outward rounding)",
                {**values, "holds": cls.holds, "counterexample": cls.counterexample}, "proof"))
    inp = proof.inputs
    if inp.u_max is not None:
        out.append(Check("input_bound", "A-priori input bound below u_max", status_of(inp.holds),
                         f"||u_i|| <= {fmt(inp.bound)} a priori (max degree {inp.max_degree}) "
                         f"{'<=' if inp.holds else '>'} u_max = {fmt(inp.u_max)}.",
                         "closed form: max_i deg_i (2 a + b sup psitilde^2 / (2 sqrt(eps)))",
                         role="proof", values=inp.to_dict()))
    return _route_checks(out, proof)


#: Checks only the compensation-free ball needs (the sliding-pattern certificate does not
#: use psitilde's sup or its limit).
_BALL_ONLY = ("ball", "psitilde_sup", "psitilde_limit")


def _route_check(key: str, title: str, cert: Any, holds: bool, rigor: str,
                 fields: tuple[str, ...], unproven: str) -> Check:
    """The check of one certificate route (a proof step when it proves the start)."""
    status = PASS if holds else (FAIL if cert.attempted else NOT_APPLICABLE)
    msg = cert.reason[0].upper() + cert.reason[1:] + "."
    if cert.holds and not holds:
        msg += f" Assumption 1 on {unproven} is not proven."
    shown = cert.to_dict() if hasattr(cert, "persisted") else {}
    return Check(key, title, status, msg, cert.method, rigor,
                 {k: shown[k] if k in shown else getattr(cert, k) for k in fields},
                 "proof" if holds else "evidence")


def _as_evidence(out: list[Check], keys: tuple[str, ...], why: str) -> list[Check]:
    return [replace(c, role="evidence", message=f"{c.message} Not needed: {why}.")
            if c.key in keys else c for c in out]


def _route_checks(out: list[Check], proof: ProofReport) -> list[Check]:
    """Add the sliding-pattern and transient checks; keep as proof steps only the route that proves.

    The verdict requires every proof check to pass: when the pattern certificate (or the
    validated transient) proves the start and the ball does not, the ball's own hypotheses are
    reported as evidence (not needed), never dropped.
    """
    p = proof.pattern
    if p is None:
        return out
    check = _route_check("pattern", "Start inside the sliding-pattern certified ball", p,
                         proof.pattern_holds, "none (verified Cholesky, outward-rounded "
                         "comparisons)", ("kappa0", "kappa_limit", "radius", "r", "rate",
                                          "practical_radius", "practical_rate", "patterns",
                                          "exact_ranks"), "its ball")
    if proof.pattern_holds and not proof.ball_holds:
        out = _as_evidence(out, _BALL_ONLY, "the sliding-pattern certificate proves the start")
    out = out + [check]
    q = proof.prefix
    if q is None:
        return out
    prefix = _route_check("prefix", "Validated transient on [0, T], then the pattern ball", q,
                          proof.prefix_holds, "none (ball arithmetic, python-flint arb)",
                          ("T", "steps", "width_at_T", "stopped_at", "e_T_upper", "min_edge"),
                          "the suffix's ball")
    if proof.prefix_holds and not (proof.ball_holds or proof.pattern_holds):
        # the start is outside both balls: their start checks are evidence, not proof steps
        out = _as_evidence(out, _BALL_ONLY + ("pattern",),
                           "the validated transient reaches the pattern ball")
    return out + [prefix]


def _paper_condition_check(gains: Any, posterior_sigma: float | None, law_paper: bool) -> Check:
    moving = gains.moving_leaders
    eq, kname = ("(18)", "kappa2") if moving else ("(8)", "kappa1")
    kappa = gains.kappa2 if moving else gains.kappa1
    ab = gains.ab
    values = {"ab": ab, kname: kappa, "S0": gains.S0, "sigma": gains.sigma,
              "sigma_source": gains.sigma_source, "lambda_min_used": gains.lambda_min_used}
    text = (f"The paper's condition {eq} with sigma = {fmt(gains.sigma)} "
            f"({gains.sigma_source}) and S0 = {fmt(gains.S0)}: a·b = {fmt(ab)} "
            f"{'>' if ab > kappa else '<='} {kname} = {fmt(kappa)}")
    if posterior_sigma is not None and posterior_sigma > 0:
        post = kappa * gains.sigma / posterior_sigma
        values.update({"sigma_posterior": posterior_sigma, f"{kname}_posterior": post})
        text += (f"; with the sigma the trajectory attains, {fmt(posterior_sigma)}, "
                 f"{kname} = {fmt(post)}")
    text += ". Its hypotheses (Assumptions 2 and 4 for all t) are not proven by it."
    if not law_paper:
        text = "The simulated law is not law (3): the paper's conditions are not about it. " + text
    return Check("paper_condition", f"Paper's condition {eq} (as published)",
                 PASS if ab > kappa and law_paper else FAIL, text,
                 "closed form with the rigorous lambda bound, the spec's S0 and a-priori sigma",
                 "strict inequality", values, "evidence")


def _trajectory_checks(trep: Any) -> list[Check]:
    out = []
    out.append(Check("assumption1", "Assumption 1 along the trajectory (sampled region)",
                     status_of(trep.assumption1_holds),
                     "||psi_i|| <= psitilde(t) on the region the trajectory visits, up to the "
                     "horizon." if trep.assumption1_holds else
                     "||psi_i|| exceeds psitilde(t) on the region the trajectory visits."
                     if trep.assumption1_holds is False else "Undecided on the visited region.",
                     trep.assumption1_method, values={"holds": trep.assumption1_holds}))
    first = trep.assumption2_first_violation
    out.append(Check("assumption2", "Assumption 2 along the trajectory: S(t) <= S0",
                     status_of(trep.assumption2_holds),
                     f"max S(t) = {fmt(trep.max_scale)} <= S0 = {fmt(trep.S0)}."
                     if trep.assumption2_holds else
                     f"S(t) reaches {fmt(trep.max_scale)} > S0 = {fmt(trep.S0)}"
                     + (f" (first at t = {fmt(first)})." if first is not None else "."),
                     trep.assumption2_method, "none (exact comparison of sampled values)",
                     {"S0": trep.S0, "max_scale": trep.max_scale}))
    out.append(Check("assumption4", "Assumption 4 along the trajectory: ||y_k(t)|| > sigma",
                     status_of(trep.assumption4_holds),
                     f"min ||y_k(t)|| = {fmt(trep.min_edge_length)} over the output and the dense "
                     f"check grid (sigma = {fmt(trep.sigma)}, {trep.sigma_source}).",
                     "simulated: output grid and the dense check grid (sampled)",
                     values={"min_edge_length": trep.min_edge_length, "sigma": trep.sigma}))
    return out


def _figure_runs(formation: Formation, settings: SimulationSettings, law: Any) -> FigureRuns:
    """The certified run on a finer grid and the other law from the same start (figures only)."""
    from bearingcert.simulation import Simulator

    points = min((settings.points - 1) * FIGURE_RUNS_REFINE + 1, FIGURE_RUNS_MAX_POINTS)
    fine = {"points": max(points, settings.points), "check_refine": 1}
    other = get_law(law.compared_with)
    dense = run = failure = failure_time = None
    try:
        dense = Simulator(formation, settings, **fine).run()
    except IntegrationError:
        dense = None
    try:
        run = Simulator(formation, settings, law=other.name, **fine).run()
    except IntegrationError as err:
        failure, failure_time, run = err.reason, err.time, err.partial
    return FigureRuns(dense, run, other.name, other.describe(settings.regularization), failure,
                      failure_time)
