"""The claims of a spec checked against its start ``x(0)``, and the campaign section against the rest.

Each claim is decided exactly (rational arithmetic on the numbers as
written, irrational expressions enclosed outward), so a spec is refused only
when the claim is definitely false.
"""

from __future__ import annotations

import math
from fractions import Fraction

from bearingcert.errors import SpecError
from bearingcert.model.formation.values import _enclosure, _square
from bearingcert.model.spec import FormationSpec, campaign_fields

__all__ = ["check_campaign", "check_initial_claims"]


def _claimed(value: float | list[float], end: int) -> tuple[Fraction, str]:
    """The value a certificate uses from a number or an interval, exactly as written."""
    if isinstance(value, list):
        return Fraction(repr(float(value[end]))), f"[{value[0]:g}, {value[1]:g}]"
    return Fraction(repr(float(value))), f"{value:g}"


def check_initial_claims(spec: FormationSpec) -> None:
    """Refuse a spec whose initial state contradicts what it claims.

    Three claims are checked against ``x(0)``, each decided exactly (rational
    arithmetic on the numbers as written; irrational expressions enclosed by
    outward-rounded interval arithmetic), so a spec is refused only when the
    claim is *definitely* false:

    * every leader starts at its target (``robots[k].initial``): a fixed
      leader never moves, and moving leaders carry their targets with them
      (``x*_i(0)`` is the target), so a leader off its target has an error
      ``e_i != 0`` for ever;
    * ``S0`` is not below ``S(0) = ||x(0) - 1 (x) xbar(0)|| / sqrt(n)``
      (Assumption 2, ``S(t) <= S0``, at ``t = 0``). For an interval
      ``[lo, hi]`` the value checked is the upper end ``hi``: the interval
      says that ``S0`` is known only to lie in it, and the gain analysis and
      the certificate use its worst case ``hi``; a lower end below ``S(0)`` is
      therefore not a false claim;
    * ``sigma`` is not above the shortest initial edge ``min_k ||y_k(0)||``
      over all edges (Assumption 4, ``||y_k(t)|| > sigma``, at ``t = 0``). For
      an interval the value checked is its lower end, the worst case used.
      Equality is accepted: the proofs need only ``||y_k|| >= sigma``.

    No tolerance is applied in either direction: the comparisons are exact,
    so a claim equal to ``S(0)`` (or to the edge length) passes and one that
    is false by any amount is refused.

    Parameters
    ----------
    spec : FormationSpec
        A spec whose ids and edges have been checked.

    Raises
    ------
    SpecError
        With the field (``robots[k].initial``, ``S0`` or ``sigma``), the
        reason and the numbers.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> spec = load_formation("square").spec
    >>> check_initial_claims(spec)
    >>> check_initial_claims(spec.model_copy(update={"S0": 0.5}))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bearingcert.errors.SpecError: S0: S0 = 0.5 is below S(0) = 0.929382, ...
    """
    p = spec.dimension
    moving = spec.leaders.velocity is not None
    index = {str(r.id): k for k, r in enumerate(spec.robots)}
    boxes: list[list[tuple[Fraction, Fraction]]] = []
    # the enclosures of every robot are needed only for the S0 and sigma claims
    everyone = spec.S0 is not None or (spec.sigma != "auto" and bool(spec.edges))
    for k, robot in enumerate(spec.robots):
        if not everyone and robot.role != "leader":
            continue
        target = [_enclosure(v) for v in robot.target]
        if robot.initial is None:
            boxes.append(target)
            continue
        start = [_enclosure(v) for v in robot.initial]
        if robot.role == "leader":
            for a in range(p):
                (ilo, ihi), (tlo, thi) = start[a], target[a]
                if ihi < tlo or thi < ilo:  # disjoint enclosures: definitely different
                    if moving:
                        kind, why = "moving", ("the targets move with the leaders (x*_i(0) is "
                                               "the target and dx*_i/dt = v = dx_i/dt), so its "
                                               "error x_i - x*_i never changes")
                    else:
                        kind, why = "fixed", "it never moves, so its error x_i - x*_i never vanishes"
                    raise SpecError(
                        f"a {kind} leader must start at its target: robot {robot.id!r} has "
                        f"initial {list(robot.initial)} but target {list(robot.target)} "
                        f"(coordinate {a + 1} differs); {why}. Omit 'initial' for leaders.",
                        field=f"robots[{k}].initial")
        boxes.append(start)
    n = len(boxes)
    if spec.S0 is not None:
        claim, text = _claimed(spec.S0, 1)
        # n S(0)^2 = sum_i ||x_i - xbar||^2, enclosed: mean, centred coordinates, squares
        q_lo = Fraction(0)
        q_hi = Fraction(0)
        for a in range(p):
            mlo = sum(b[a][0] for b in boxes) / n
            mhi = sum(b[a][1] for b in boxes) / n
            for b in boxes:
                lo, hi = _square((b[a][0] - mhi, b[a][1] - mlo))
                q_lo += lo
                q_hi += hi
        # no slack: q_lo is a rigorous lower bound on n S(0)^2 and the claim is exact,
        # so the refusal means S0 < S(0) for certain; S0 = S(0) passes
        if claim * claim * n < q_lo:
            s0 = math.sqrt(float((q_lo + q_hi) / 2) / n)
            which = ("" if not isinstance(spec.S0, list) else
                     f" (its upper end {float(claim):g}, the worst case a certificate uses)")
            raise SpecError(
                f"S0 = {text}{which} is below S(0) = {s0:.6g}, the scale "
                "||x(0) - 1 (x) xbar(0)|| / sqrt(n) of the initial positions: Assumption 2 "
                "(S(t) <= S0 for all t) is false at t = 0. Omit S0 to use S(0), or give a "
                "value at least S(0).", field="S0")
    if spec.sigma != "auto" and spec.edges:
        claim, text = _claimed(spec.sigma, 0)
        worst = None
        for e, (u, v) in enumerate(spec.edges):
            bu, bv = boxes[index[str(u)]], boxes[index[str(v)]]
            hi = sum(_square((bv[a][0] - bu[a][1], bv[a][1] - bu[a][0]))[1] for a in range(p))
            if worst is None or hi < worst[0]:
                worst = (hi, e)
        hi, e = worst
        # no slack: hi bounds ||y_k(0)||^2 from above, so the refusal means
        # ||y_k(0)|| < sigma for certain; equality passes (the proofs need only >=)
        if hi < claim * claim:
            u, v = spec.edges[e]
            which = ("" if not isinstance(spec.sigma, list) else
                     f" (its lower end {float(claim):g}, the worst case a certificate uses)")
            raise SpecError(
                f"sigma = {text}{which} is above the initial length {math.sqrt(float(hi)):.6g} "
                f"of edge {u!r}-{v!r} (edges[{e}]): Assumption 4 (||y_k(t)|| > sigma for every "
                "edge and all t) is false at t = 0. Use 'auto' or a value at most the "
                "shortest initial edge.", field="sigma")


def check_campaign(spec: FormationSpec) -> None:
    """Refuse a ``campaign`` section that contradicts the rest of the spec.

    Each key an axis declares may carry its check against the rest of the spec
    (:attr:`~bearingcert.model.spec.CampaignField.check`): speed factors other than 1 need
    moving leaders (they scale ``v(t)``), and sampling the dynamics parameters needs
    declared ``parameters``.

    Parameters
    ----------
    spec : FormationSpec
        A validated spec.

    Raises
    ------
    SpecError
        Naming the key (``campaign.speed_factors``, ``campaign.parameter_sampling`` ...).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.model.spec import CampaignSpec
    >>> spec = load_formation("square").spec
    >>> check_campaign(spec.model_copy(update={"campaign": CampaignSpec(speed_factors=[2.0])}))
    Traceback (most recent call last):
    ...
    bearingcert.errors.SpecError: campaign.speed_factors: speed factors scale the leaders' ...
    """
    camp = spec.campaign
    if camp is None:
        return
    for field in campaign_fields():
        if field.check is None or not hasattr(camp, field.name):  # options built before it
            continue
        problem = field.check(spec, getattr(camp, field.name))
        if problem is not None:
            raise SpecError(problem, field=f"campaign.{field.name}")
