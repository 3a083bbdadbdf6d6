"""What to do next: the nearest ways to a certificate, computed for this spec.

An empirical, failed or inconclusive verdict ends with :class:`NextStep` items (in the CLI
line, the report's first box and ``certificate.json``'s ``next_steps``). Each is computed,
not generic, and says how (its ``method``):

* ``start`` — the largest proven start radius (:attr:`ProofReport.start_radius`, exact) and,
  from the simulation, when the run is inside it (evidence);
* ``law3`` — where only law (3) itself (``eps -> 0``) is certified on a ball: its radius,
  and when the run enters it;
* ``eps`` — there, the smaller regularisation (``EPS_STEP`` times the spec's) under which the
  same certificate covers the simulated law, when it does (exact);
* ``gains`` — the smallest ``a`` that makes the compensation-free ball invariant
  (:func:`bearingcert.proofs.ball.minimal_gain`, exact rational arithmetic, rounded up),
  against the spec's gain limits (when no start radius is proven at all);
* ``transient`` — a start outside every ball that the run enters later: the validated
  enclosure of ``[0, T]`` it would need, and where it stopped;
* ``edges`` — the single added edges that raise ``lambda_min(B_ff)`` most
  (:func:`bearingcert.rigidity.suggestions.strengthening_edges`, floats: a ranking) with the
  gain threshold ``a`` scales to (it is proportional to ``1 / lambda``), or, for a
  formation that is not unique, the edges that fix it;
* ``leaders`` — fewer than two leaders at distinct targets: what bearing-only formations need,
  why, and which robot to promote (the rigidity analysis's ``leader_suggestion``); otherwise the
  leader set of the same size with the largest ``lambda_min(B_ff)``, by enumeration (floats).

A certified verdict has none.

Examples
--------
>>> s = NextStep("gains", "a > 158.2 (any b) makes the invariant ball exist.",
...              "exact", {"a_min": 158.2})
>>> s.to_dict()["kind"], s.values["a_min"]
('gains', 158.2)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from bearingcert.certificate.checks import Check, fmt
from bearingcert.proofs.ball import minimal_gain
from bearingcert.proofs.pattern import pattern_certificate
from bearingcert.proofs.start import ProofReport
import numpy as np

from bearingcert.rigidity.eigen import leader_set_spectra
from bearingcert.rigidity.laplacian import bearing_laplacian
from bearingcert.rigidity.suggestions import TWO_LEADERS_WHY, strengthening_edges
from bearingcert.tolerances import LEADER_DENSE_MAX, LEADER_ENUMERATION_MAX
from bearingcert.model.formation import Formation
from bearingcert.types import NextStepKind, Verdict

__all__ = ["NextStep", "next_steps", "EPS_STEP", "LEADER_GAIN_RTOL", "NEXT_STEP_FLOPS"]

#: A leader set is suggested when its ``lambda_min(B_ff)`` beats the spec's by this fraction.
LEADER_GAIN_RTOL = 0.05

#: Work allowed to a step that ranks candidates by dense eigenvalues (candidates x d^3, d the
#: order of B_ff): beyond it the step is left out, so certify stays fast on large formations.
NEXT_STEP_FLOPS = 2e9

#: The smaller ``eps`` a ``law3`` step tries (a factor on the spec's): one more pattern
#: certificate, no search.
EPS_STEP = 1e-4


@dataclass(frozen=True)
class NextStep:
    """One computed way towards a certificate.

    Attributes
    ----------
    kind : str
        ``start``, ``law3``, ``eps``, ``gains``, ``transient``, ``edges`` or ``leaders``.
    text : str
        One sentence with the numbers.
    method : str
        How the numbers were found (exact, numerical, simulated).
    values : mapping
        The numbers themselves.
    """

    kind: NextStepKind
    text: str
    method: str
    values: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready.

        Returns
        -------
        dict
        """
        return {"kind": self.kind, "text": self.text, "method": self.method,
                "values": dict(self.values)}


def _with_edge(formation: Formation, edge: tuple[Any, Any]) -> Formation:
    """The formation with one more sensing edge (ids)."""
    from bearingcert.model.loader import formation_from_dict

    spec = formation.spec.model_dump(mode="json", exclude_none=True)
    spec["edges"] = [*spec["edges"], list(edge)]
    return formation_from_dict(spec)


def _leaders(formation: Formation, rigidity: Any) -> list[NextStep]:
    """Fewer than two leaders at distinct targets: the rigidity analysis's suggestion."""
    sug = getattr(rigidity, "leader_suggestion", None)
    if sug is None:
        return []
    add = sug.get("add_leaders") or []
    who = (f"make robot{'s' if len(add) > 1 else ''} {' and '.join(map(str, add))} "
           f"{'a leader' if len(add) == 1 else 'leaders'} (then lambda_min(B_ff) = "
           f"{fmt(sug['lambda_min_after'])})" if add else "add a leader at another target")
    return [NextStep(
        "leaders", f"Leaders: {who}. No sensing edge can fix this formation: "
        f"{TWO_LEADERS_WHY}.",
        "exact (the scaling about the leader is in the null space of B_ff for every graph); "
        "the robot to promote: " + str(sug.get("method", "")),
        {"add_leaders": list(add), "lambda_min_after": sug.get("lambda_min_after"),
         "leaders_needed": sug.get("leaders_needed", 2)})]


def _better_leaders(formation: Formation, base: float | None) -> list[NextStep]:
    """The leader set of the same size with the largest ``lambda_min(B_ff)`` (enumerated)."""
    n, k, p = formation.n, formation.n_leaders, formation.dimension
    if base is None or k < 2 or formation.moving_leaders or p * n > LEADER_DENSE_MAX \
            or math.comb(n, k) > LEADER_ENUMERATION_MAX \
            or math.comb(n, k) * float(p * (n - k)) ** 3 > NEXT_STEP_FLOPS:
        return []
    sets = np.array(list(itertools.combinations(range(n), k)), dtype=np.int64)
    B = np.asarray(bearing_laplacian(formation.targets, formation.edges, sparse=False))
    values = leader_set_spectra(B, sets, p)[:, 0]
    best = int(np.argmax(values))
    if not values[best] > base * (1 + LEADER_GAIN_RTOL):
        return []
    ids = [formation.ids[i] for i in sets[best]]
    return [NextStep(
        "leaders", f"Leaders {', '.join(map(str, ids))} (instead of "
        f"{', '.join(map(str, formation.ids[:k]))}) give lambda_min(B_ff) = {fmt(values[best])}, "
        f"against {fmt(base)} now: the same graph and targets, a larger margin in every "
        "condition that has lambda (bearingcert design --leaders "
        f"{k} {formation.name}).",
        f"numerical: all {len(sets)} leader sets of size {k} enumerated (float eigvalsh)",
        {"leaders": ids, "lambda_min": float(values[best]), "baseline": base})]


def next_steps(verdict: Verdict, formation: Formation, proof: ProofReport | None,
               checks: Sequence[Check], rigidity: Any = None, entry_time: float | None = None,
               law3_entry_time: float | None = None) -> list[NextStep]:
    """The nearest ways to a certificate (module docstring), for a verdict that is not one.

    Parameters
    ----------
    verdict : str
        The verdict.
    formation : Formation
        The formation.
    proof : ProofReport or None
        The a-priori proof (None when it was not run).
    checks : sequence of Check
        The evidence.
    rigidity : RigidityReport, optional
        The uniqueness analysis (its suggested edges when not unique).
    entry_time : float, optional
        When the simulated run enters the certified ball.
    law3_entry_time : float, optional
        When it enters the ball certified for law (3) only.

    Returns
    -------
    list of NextStep
        Empty for ``certified``.
    """
    if verdict == "certified":
        return []
    steps = _leaders(formation, rigidity)
    by_key = {c.key: c for c in checks}
    uniq = by_key.get("uniqueness")
    if uniq is not None and uniq.status == "fail":
        if not steps and rigidity is not None and getattr(rigidity, "suggested_edges", None):
            edges = [tuple(s["edge"]) if isinstance(s, dict) and "edge" in s else s
                     for s in rigidity.suggested_edges]
            steps.append(NextStep(
                "edges", f"Add the sensing edges {', '.join(map(str, edges[:5]))}: they make "
                "the formation unique (the rigidity analysis, numerical null space).",
                "numerical: null space of B_ff after each edge", {"edges": edges[:5]}))
        return steps
    if proof is None:
        return steps
    moving = formation.moving_leaders
    what = "stay bounded" if moving else "converge"
    e0 = proof.ball.e0_norm
    sr = proof.start_radius
    if sr is not None:
        inside = ("" if entry_time is None else
                  f"; the simulated run is inside it from t = {fmt(entry_time)} on (evidence)")
        steps.append(NextStep(
            "start", f"Start closer: {sr.sentence(moving)}; this start has ||e(0)|| = "
            f"{fmt(e0)}{inside}.",
            "exact (the certificate's radius); the entry time is simulated",
            {"radius": sr.radius, "strict": sr.strict, "by": sr.by, "e0": e0,
             "entry_time": entry_time, "practical_radius": sr.practical}))
    p = proof.pattern
    if sr is None and p is not None and p.radius_rate is not None and p.radius > 0:
        inside = ("" if law3_entry_time is None else
                  f"; the simulated run is inside it from t = {fmt(law3_entry_time)} on")
        if e0 is not None and e0 >= p.radius:
            inside += (f"; this start (||e(0)|| = {fmt(e0)}) lies outside it, so no change of "
                       "gains or eps alone certifies it: the transient before it enters is what "
                       "remains to prove")
        steps.append(NextStep(
            "law3", f"Law (3) itself (eps -> 0) is proven to {what} from every start with "
            f"||e(0)|| < {fmt(p.radius)} (sliding-pattern certificate, rate >= "
            f"{fmt(p.radius_rate)}); with eps = {proof.eps:g} no practical radius is proven on "
            f"that ball, so the simulated law is not covered{inside}.",
            "exact (the certificate); the entry time is simulated",
            {"radius": p.radius, "rate": p.radius_rate, "eps": proof.eps,
             "entry_time": law3_entry_time}))
    lam = getattr(rigidity, "lambda_min_lower_bound", None)
    if (sr is None and p is not None and p.radius_rate is not None and p.radius > 0
            and p.eps > 0 and p.radius_practical is None and lam):
        smaller = p.eps * EPS_STEP
        q = pattern_certificate(formation, lam, a=formation.gains[0], b=formation.gains[1],
                                eps=smaller, data=p.data, vtilde=0.0 if proof.vtilde is None
                                else (proof.vtilde.value if proof.vtilde.proven else None))
        if q.radius_practical is not None:
            steps.append(NextStep(
                "eps", f"Regularise less: with eps = {smaller:g} (now {p.eps:g}) the sliding-"
                f"pattern certificate covers the simulated law on the same ball (||e(0)|| < "
                f"{fmt(q.radius)}, practical radius {fmt(q.radius_practical)}).",
                "exact (the sliding-pattern certificate at the smaller eps)",
                {"eps": smaller, "radius": q.radius, "practical_radius": q.radius_practical}))
    psup = proof.psitilde_sup.value if proof.psitilde_sup.proven else None
    vt = 0.0 if proof.vtilde is None else (proof.vtilde.value if proof.vtilde.proven else None)
    a_min = minimal_gain(formation, lam, psitilde_sup=psup, vtilde=vt) if lam else math.inf
    a, b = formation.gains
    ball = proof.ball
    if math.isfinite(a_min) and sr is None and not proof.ball_holds and a <= a_min:
        lim = formation.spec.gain_limits
        a_hi = None if lim is None or getattr(lim, "a", None) is None else float(lim.a[1])
        outside = ("" if a_hi is None or a_min < a_hi else
                   f" (the spec's gain limits allow a <= {fmt(a_hi)})")
        far = ("" if not (e0 >= ball.radius) else
               f"; this start (||e(0)|| = {fmt(e0)}) is beyond that limit whatever the gains")
        steps.append(NextStep(
            "gains", f"Raise a above {fmt(a_min)} (any b; now a = {fmt(a)}){outside}: the "
            "compensation-free ball is then invariant and proves every start with ||e(0)|| < "
            f"{fmt(ball.radius)} to {what}{far}.",
            "exact: a > 2 d Y(r_sigma) / (lambda r_sigma), rational arithmetic, rounded up",
            {"a_min": a_min, "a": a, "b": b, "r_sigma": ball.radius}))
    q = proof.prefix
    if q is not None and q.attempted and not proof.prefix_holds:
        stop = q.stopped_at
        steps.append(NextStep(
            "transient", "A validated enclosure of the transient [0, "
            f"{fmt(q.T)}] would certify this start (the run then lies in the pattern ball); "
            + (f"today's enclosure stops at t = {fmt(stop)}" if stop is not None else
               f"today's enclosure: {q.reason}")
            + " (docs/theory.md section 16).",
            "validated integration (research, issue 20)",
            # the persisted figures (4 digits): the float centre's last digits are not
            # reproducible across processes
            {k: v for k, v in q.to_dict().items() if k in ("T", "stopped_at")}))
    steps += _better_leaders(formation, getattr(rigidity, "lambda_min", None))
    pairs = formation.n * (formation.n - 1) / 2
    if (not steps or (lam and not moving)) \
            and pairs * float(formation.dimension * formation.n_followers) ** 3 <= NEXT_STEP_FLOPS:
        best = strengthening_edges(formation.targets, formation.edges, formation.n_leaders,
                                   formation.ids, top=1)
        base = getattr(rigidity, "lambda_min", None)
        if best and base and best[0]["lambda_min"] > base:
            e = best[0]
            a_new = (minimal_gain(_with_edge(formation, e["edge"]), e["lambda_min"],
                                  psitilde_sup=psup, vtilde=vt) if math.isfinite(a_min)
                     else math.inf)
            scaled = (f"; the ball's gain threshold becomes a > {fmt(a_new)} (from the float "
                      "lambda)" if math.isfinite(a_new) else "")
            steps.append(NextStep(
                "edges", f"Add the sensing edge {e['edge']}: lambda_min(B_ff) rises from "
                f"{fmt(base)} to {fmt(e['lambda_min'])}{scaled} (float eigenvalues: a ranking).",
                "numerical: dense eigenvalues of B_ff with each added edge",
                {"edge": list(e["edge"]), "lambda_min": e["lambda_min"], "baseline": base,
                 "a_min": a_new if math.isfinite(a_new) else None}))
    return steps
