"""The paper-style a-priori certificate of one formation (conditional radii: evidence beside the proofs)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

from bearingcert.errors import SpecError
from bearingcert.rounding import float_up
from bearingcert.types import APRIORI_CONDITIONS, FloatArray

from bearingcert.gains.apriori.edges import (
    B_ZERO_REASON,
    BallEdgeData,
    _fmt,
    ball_edge_data,
)
from bearingcert.gains.apriori.radii import (
    CertifiedRadius,
    ConditionAtRadius,
    certified_radius,
    check_condition,
    minimal_ball_radius,
)

__all__ = [
    "APRIORI_METHOD",
    "LAW_COVERED",
    "AprioriCertificate",
    "apriori_certificate",
]

#: How the a-priori certificate is decided (quoted in reports).
APRIORI_METHOD = (
    "invariant ball (docs/theory.md sections 6-7): "
    "Assumptions 2 and 4 bounded by ||e|| <= r (sigma(r), Y(r), Sbar(r) on E_f); kappa(r) < a b "
    "proved in exact rational arithmetic on proven enclosures (exact targets, rational bounds of "
    "the square roots, the rigorous lower bound of lambda_min(B_ff)); r* by float bisection, "
    "then verified; Assumption 1 and vtilde proved for all t >= 0 on compactified time")
#: The law the a-priori certificate covers.
LAW_COVERED = ("law (3) exactly (eps = 0), on time intervals with no xi_k = 0 on E_f "
               "(docs/theory.md 9a); the simulated law is the regularised one")


# per-formation caches of the all-time proofs (analyze_gains runs twice under certify)
_A1_CACHE: WeakKeyDictionary = WeakKeyDictionary()
_VT_CACHE: WeakKeyDictionary = WeakKeyDictionary()


# --------------------------------------------------------------------------- the certificate


@dataclass(frozen=True)
class AprioriCertificate:
    """The a-priori (invariant-ball) certificate of a formation's start and gains.

    Attributes
    ----------
    name : str
        Formation name.
    theorem : int
        1 (fixed leaders) or 2 (moving leaders).
    a, b : float
        The gains.
    lambda_min : float
        The ``lambda`` used (a proven lower bound when ``lambda_rigorous``).
    lambda_rigorous : bool
        True when ``lambda_min`` is proven.
    lambda_method : str
        Where ``lambda`` came from.
    data : BallEdgeData
        ``E_f``, ``m_f``, ``n_f``, target lengths, ``S*``.
    e0_norm : float
        ``||x(0) - x*(0)||`` over the followers (leaders have ``e = 0``).
    e0_upper : float
        A proven upper bound of it (the exact targets enclosed).
    leaders_at_targets : bool
        True when every leader starts at its target (``e_l = 0``).
    paper, sharpened : CertifiedRadius
        The certified radii.
    at_start_paper, at_start_sharpened : ConditionAtRadius
        The conditions at the radius the start needs (``||e(0)||``; for
        moving leaders at least the smallest ball that holds the set).
    certified_by : str or None
        ``"sharpened"`` (preferred) or ``"paper"`` when that condition is
        proved at the start's radius (with a proven ``lambda`` and, for moving
        leaders, a proven ``vtilde``); None otherwise.
    assumption1 : AllTimeBound or None
        Assumption 1 for all ``t >= 0`` on a ball of radius ``>= `` the
        start's (``assumption1.radius``; the largest certified radius when that
        is larger and the proof there succeeds).
    assumption1_certified_ball : AllTimeBound or None
        Assumption 1 on a ball containing the largest certified ball (None
        when not checked).
    vtilde : AllTimeSupNorm or None
        ``sup ||v||`` on ``[0, inf)`` (None for fixed leaders).
    reason : str
        One sentence: why certified or not.
    method : str
        How (:data:`APRIORI_METHOD`).
    law : str
        The law covered (:data:`LAW_COVERED`).
    """

    name: str
    theorem: int
    a: float
    b: float
    lambda_min: float
    lambda_rigorous: bool
    lambda_method: str
    data: BallEdgeData
    e0_norm: float
    e0_upper: float
    leaders_at_targets: bool
    paper: CertifiedRadius
    sharpened: CertifiedRadius
    at_start_paper: ConditionAtRadius
    at_start_sharpened: ConditionAtRadius
    certified_by: str | None
    assumption1: Any
    assumption1_certified_ball: Any
    vtilde: Any
    reason: str
    method: str = APRIORI_METHOD
    law: str = LAW_COVERED

    @property
    def at_start(self) -> ConditionAtRadius:
        """The condition that certifies the start (sharpened when none does)."""
        return self.at_start_paper if self.certified_by == "paper" else self.at_start_sharpened

    @property
    def assumption1_all_time(self) -> bool | None:
        """Assumption 1 on the start's ball for all ``t >= 0``: True, False or None."""
        return None if self.assumption1 is None else self.assumption1.holds

    @property
    def certified(self) -> bool:
        """True when a proof covers the start: a condition and Assumption 1 for all t."""
        return self.certified_by is not None and self.assumption1_all_time is True

    def envelope(self, t) -> FloatArray:
        """Return the proven bound of ``||e(t)||`` for the start (law (3); see ``law``).

        Fixed leaders: ``e0 exp(-rate t / 2)``; moving leaders:
        ``sqrt(e0^2 exp(-rate t) + (2 c / rate)(1 - exp(-rate t)))`` with ``c =
        b m_f sigma vtilde^2``. Only meaningful when ``certified_by`` is set.

        Parameters
        ----------
        t : float or ndarray
            Times ``>= 0``.

        Returns
        -------
        ndarray
        """
        t = np.asarray(t, dtype=float)
        at = self.at_start
        rate = at.rate
        if not (rate > 0):
            return np.full(t.shape, math.nan)
        if self.theorem == 1:
            return self.e0_upper * np.exp(-rate * t / 2)
        decay = np.exp(-rate * t)
        c = at.offset or 0.0
        return np.sqrt(self.e0_upper * self.e0_upper * decay + (2 * c / rate) * (1 - decay))

    def envelope_dict(self) -> dict[str, Any] | None:
        """Return the envelope's parameters (None when no condition certifies the start).

        Returns
        -------
        dict or None
        """
        if self.certified_by is None:
            return None
        at = self.at_start
        if self.theorem == 1:
            return {"formula": "||e(t)|| <= e0 exp(-rate t / 2)", "e0": self.e0_upper,
                    "rate": at.rate}
        c = at.offset or 0.0
        return {"formula": "||e(t)||^2 <= e0^2 exp(-rate t) + (2 c / rate) (1 - exp(-rate t))",
                "e0": self.e0_upper, "rate": at.rate, "c": c,
                "ultimate_radius": math.sqrt(2 * c / at.rate) if at.rate > 0 else math.inf,
                "set_radius": at.set_radius}

    def to_dict(self) -> dict[str, Any]:
        """Return the certificate as JSON-ready data.

        Returns
        -------
        dict
            At least ``e0_norm``, ``radius_paper``, ``radius_sharpened``,
            ``certified_by``, ``assumption1_all_time``, ``assumption1_reason``,
            ``sigma``, ``Y``, ``Sbar``, ``rate``, ``method``.
        """
        at = self.at_start
        a1 = self.assumption1
        a1b = self.assumption1_certified_ball
        vt = self.vtilde
        return {
            "theorem": self.theorem, "law": self.law, "method": self.method,
            "certified": self.certified, "certified_by": self.certified_by,
            "reason": self.reason,
            "e0_norm": self.e0_norm, "e0_upper": self.e0_upper,
            "leaders_at_targets": self.leaders_at_targets,
            "radius_paper": self.paper.radius, "radius_sharpened": self.sharpened.radius,
            "radius_used": at.r,
            "sigma": at.sigma, "Y": at.Y, "Sbar": at.Sbar, "rate": at.rate,
            "kappa": at.kappa, "ab": at.ab,
            "set_radius": at.set_radius,
            "envelope": self.envelope_dict(),
            "assumption1_all_time": self.assumption1_all_time,
            "assumption1_reason": None if a1 is None else a1.reason,
            "assumption1_radius": None if a1 is None else a1.radius,
            "assumption1": None if a1 is None else a1.to_dict(),
            "assumption1_certified_ball": None if a1b is None else a1b.to_dict(),
            "vtilde": None if vt is None else vt.value,
            "vtilde_proven": None if vt is None else vt.proven,
            "vtilde_reason": None if vt is None else vt.reason,
            "vtilde_record": None if vt is None else vt.to_dict(),
            "lambda_min": self.lambda_min, "lambda_rigorous": self.lambda_rigorous,
            "lambda_method": self.lambda_method,
            "n": self.data.n, "n_f": self.data.n_followers, "m": self.data.m,
            "m_f": self.data.m_f, "S_star": self.data.S_star, "r_sigma": self.data.r_sigma,
            "conditions": {
                "paper": {**self.paper.to_dict(), "at_start": self.at_start_paper.to_dict()},
                "sharpened": {**self.sharpened.to_dict(),
                              "at_start": self.at_start_sharpened.to_dict()},
            },
        }


def _assumption1(formation, radius: float):
    from bearingcert.proofs.start import follower_psi_rows, proof_budget_of, target_boxes
    from bearingcert.proofs.quadrature import leader_displacement_enclosure
    from bearingcert.model.formation import leader_displacement
    from bearingcert.proofs.alltime import verify_psi_bound_all_time

    cache = _A1_CACHE.setdefault(formation, {})
    if radius in cache:
        return cache[radius]
    dyn, ids = follower_psi_rows(formation)
    disp = leader_displacement(formation) if formation.moving_leaders else ()
    enclose = leader_displacement_enclosure(formation) if disp is None else None
    res = verify_psi_bound_all_time(dyn, formation.bound, target_boxes(formation), radius,
                                    ids=ids, labels=list(formation.follower_ids),
                                    displacement=disp, enclose_displacement=enclose,
                                    max_evaluations=proof_budget_of(formation))
    cache[radius] = res
    return res


def _vtilde(formation):
    from bearingcert.proofs.sups import sup_norm_all_time

    if formation not in _VT_CACHE:
        _VT_CACHE[formation] = sup_norm_all_time(formation.leader_velocity)
    return _VT_CACHE[formation]


def _e0_bounds(formation) -> tuple[float, float, str | None]:
    """``||e(0)||`` over the followers (nearest float), a proven upper bound, and why not.

    The bound is taken from rigorous enclosures of the exact start and targets
    (:func:`bearingcert.proofs.ball.start_error_bounds`); when the start cannot be
    used by a proof, the float value stands in for the bound and the reason is
    returned (a blocker of the certificate).
    """
    from bearingcert.proofs.ball import start_error_bounds

    nl = formation.n_leaders
    x0 = formation.initial
    e0 = float(np.linalg.norm(x0[nl:] - formation.targets[nl:]))
    _, hi, problem = start_error_bounds(formation)
    if hi is None:
        return e0, e0, problem
    return e0, float_up(hi), None


def _leaders_at_targets(formation) -> bool:
    nl = formation.n_leaders
    return bool(np.array_equal(formation.initial[:nl], formation.targets[:nl]))


def apriori_certificate(
    formation,
    *,
    lambda_min: float,
    lambda_rigorous: bool = True,
    lambda_method: str = "given",
    assumption1: bool = True,
) -> AprioriCertificate:
    """Decide the a-priori certificate of a formation's start with the spec's gains.

    The certified radii of both conditions (verified), the conditions at the
    radius the start needs (``r = ||e(0)||``, an upper bound of it; for moving
    leaders ``max(||e(0)||, r_v)`` with ``r_v`` the smallest ball holding
    Theorem 2's set), Assumption 1 on that ball for every ``t >= 0`` and, for
    moving leaders, ``vtilde`` on ``[0, inf)``. ``certified_by`` prefers the
    sharpened condition.

    Parameters
    ----------
    formation : Formation
        A loaded formation.
    lambda_min : float
        ``lambda_min(B_ff)``: its rigorous lower bound for a proof.
    lambda_rigorous : bool
        Whether ``lambda_min`` is proven (else nothing is certified).
    lambda_method : str
        Where ``lambda_min`` came from (stated in the report).
    assumption1 : bool
        Prove Assumption 1 for all t (default); False skips it (``None``).

    Returns
    -------
    AprioriCertificate

    Raises
    ------
    SpecError
        If the spec's gains are not finite with ``a > 0`` and ``b >= 0``. With
        ``b = 0`` (the plain law) the paper-style conditions are reported as not
        applicable (:data:`B_ZERO_REASON`), never proven.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> c = apriori_certificate(load_formation("square"), lambda_min=1 - 2 ** -0.5)
    >>> c.certified_by, round(c.sharpened.radius, 4), round(c.paper.radius, 4)
    ('sharpened', 0.6571, 0.3637)
    >>> c.assumption1_all_time, c.certified
    (True, True)
    """
    a, b = (float(v) for v in formation.gains)
    if not (a > 0 and b >= 0 and math.isfinite(a) and math.isfinite(b)):
        raise SpecError(f"the a-priori certificate needs finite gains a > 0 and b >= 0, got "
                        f"a = {a}, b = {b}", field="gains")
    lam = float(lambda_min)
    theorem = 2 if formation.moving_leaders else 1
    data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                          targets_exact=formation.targets_exact)
    e0, e0_hi, start_problem = _e0_bounds(formation)
    at_targets = _leaders_at_targets(formation)
    vt_rec = _vtilde(formation) if theorem == 2 else None
    vt = 0.0 if vt_rec is None else (vt_rec.value if vt_rec.proven else math.inf)

    radii, at_start = {}, {}
    for cond in APRIORI_CONDITIONS:
        radii[cond] = certified_radius(data, a, b, lam, condition=cond, theorem=theorem,
                                       vtilde=vt)
        r_use = e0_hi
        if theorem == 2 and math.isfinite(vt):
            rmin = minimal_ball_radius(data, b, vt, condition=cond)
            r_use = max(e0_hi, rmin if rmin is not None else data.r_sigma)
        at_start[cond] = check_condition(data, r_use, a, b, lam, condition=cond,
                                         theorem=theorem, vtilde=vt)

    blockers = []
    if not b > 0:
        blockers.append("b = 0 (the plain law): the paper-style conditions are "
                        + B_ZERO_REASON)
    if not lam > 0:
        blockers.append("lambda_min(B_ff) <= 0: the target formation is not unique "
                        "(Assumption 3 fails)")
    elif not lambda_rigorous:
        blockers.append(f"lambda_min(B_ff) = {_fmt(lam, 6)} is not a proven bound "
                        f"({lambda_method})")
    if not at_targets:
        blockers.append("a leader does not start at its target (e_l(0) != 0)")
    if start_problem is not None:
        blockers.append(f"||e(0)|| is not proven: {start_problem}")
    if theorem == 2 and not math.isfinite(vt):
        blockers.append("vtilde on [0, inf) is not proven: " + (vt_rec.reason if vt_rec
                                                                 else "no velocity"))
    certified_by = None
    if not blockers:
        for cond in ("sharpened", "paper"):
            if at_start[cond].holds:
                certified_by = cond
                break

    a1 = a1_ball = None
    if assumption1:
        r_start = (at_start[certified_by] if certified_by else at_start["sharpened"]).r
        r_ball = max(radii["paper"].radius, radii["sharpened"].radius)
        r_check = max(r_start, r_ball)
        first = _assumption1(formation, r_check)
        if first.holds is True or r_check == r_start:
            a1 = first
        else:
            a1 = _assumption1(formation, r_start)
        # the certified ball's check: ``first`` when it was run there, or when it proved a
        # larger ball
        a1_ball = first if (r_ball >= r_start or first.holds is True) else None

    sh, pa = radii["sharpened"], radii["paper"]
    radii_txt = (f"r* = {_fmt(sh.radius, 6)} (sharpened), {_fmt(pa.radius, 6)} "
                 f"(corrected paper)")
    if certified_by:
        at = at_start[certified_by]
        label = "sharpened" if certified_by == "sharpened" else "corrected paper"
        reason = (f"certified a priori by the {label} condition: ||e(0)|| = {_fmt(e0, 6)}, "
                  f"{radii_txt}; at r = {_fmt(at.r, 6)} a·b = {_fmt(at.ab)} > kappa = "
                  f"{_fmt(at.kappa)}, rate {_fmt(at.rate)}")
        if a1 is not None and a1.holds is not True:
            reason += (f"; but Assumption 1 for all t is "
                       f"{'refuted' if a1.holds is False else 'not proved'}: {a1.reason}")
    elif blockers:
        reason = "not certified a priori: " + "; ".join(blockers) + f" ({radii_txt})"
    elif e0_hi >= data.r_sigma:
        reason = (f"the start is too far for the invariant ball: ||e(0)|| = {_fmt(e0, 6)} >= "
                  f"min ||y*_k||/c_k = {_fmt(data.r_sigma, 6)} ({radii_txt})")
    else:
        reason = (f"not certified a priori: ||e(0)|| = {_fmt(e0, 6)} is outside the certified "
                  f"balls, {radii_txt}; {at_start['sharpened'].reason}")
    return AprioriCertificate(
        name=formation.name, theorem=theorem, a=a, b=b, lambda_min=lam,
        lambda_rigorous=bool(lambda_rigorous), lambda_method=lambda_method, data=data,
        e0_norm=e0, e0_upper=e0_hi, leaders_at_targets=at_targets, paper=pa, sharpened=sh,
        at_start_paper=at_start["paper"], at_start_sharpened=at_start["sharpened"],
        certified_by=certified_by, assumption1=a1, assumption1_certified_ball=a1_ball,
        vtilde=vt_rec, reason=reason)
