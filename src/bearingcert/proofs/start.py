"""The a-priori proof of a formation's start, for all t >= 0: its parts, each proven or not.

The proof is the compensation-free invariant ball (:mod:`bearingcert.proofs.ball`) or the
sliding-pattern certificate (:mod:`bearingcert.proofs.pattern`; fixed leaders, law (3): it
needs nothing of ``psitilde`` but Assumption 1), together with what they need and what the
spec asks for:

* ``psitilde`` bounded on ``[0, inf)`` (a proven sup), and for fixed leaders
  ``psitilde(t) -> 0`` (convergence; an exact symbolic limit);
* moving leaders: ``sup ||v(t)||`` on ``[0, inf)`` proven;
* Assumption 1 on the ball around ``x*_i(t)`` for every follower and every
  ``t >= 0`` (:func:`bearingcert.proofs.alltime.verify_psi_bound_all_time`);
* the spec's gains inside ``gain_limits``;
* with ``u_max``: the a-priori input bound of the simulated (regularised) law,
  ``||u_i|| <= deg_i (2 a + b sup psitilde^2 / (2 sqrt(eps)))``, below it.

Nothing here looks at a simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from bearingcert.dynamics.laws import ControlLaw
from bearingcert.rigidity.verified import target_enclosure
from bearingcert.proofs.ball import BallCertificate, compensation_free_certificate
from bearingcert.proofs.pattern import PatternCertificate, pattern_certificate
from bearingcert.rounding import float_down, float_up, sqrt_up_relative
from bearingcert.proofs.quadrature import leader_displacement_enclosure
from bearingcert.model.formation import Formation, leader_displacement
from bearingcert.proofs.alltime import AllTimeBound, verify_psi_bound_all_time
from bearingcert.proofs.forms import current_proof_budget
from bearingcert.proofs.sups import AllTimeSupNorm, sup_norm_all_time, vanishing_majorant
from bearingcert.symbolic.cas import (certificate_time_budget, search_clock_paused,
                                      search_time_budget)

if TYPE_CHECKING:  # imported where it runs: it imports target_boxes from here
    from bearingcert.proofs.prefix.certificate import PrefixCertificate

__all__ = ["ProofReport", "StartRadius", "LimitCheck", "InputBound", "prove_start", "vanishes_at_infinity",
           "proof_budget_of", "input_bound", "follower_psi_rows",
           "target_boxes"]

#: The ball's radius is kept this far inside the geometric limit when Assumption 1 is
#: proven for the "enters the ball" statement (a start on the limit has sigma = 0).
_INSIDE = 1 - 1e-6


@dataclass(frozen=True)
class StartRadius:
    """The largest proven start radius: every start with ``||e(0)|| < radius`` (``<=`` when
    not ``strict``) is covered by the certificate ``by``, for all ``t >= 0``.

    Attributes
    ----------
    radius : float
        The radius (the exact figure rounded to a float; the start test itself is exact).
    strict : bool
        ``<``: the radius is a certificate's geometric limit (on it an edge may vanish);
        ``<=``: Assumption 1's proven ball.
    by : str
        The certificate, in words.
    practical : float or None
        The regularised law's practical radius when only the sliding-pattern certificate
        reaches ``radius`` with ``eps > 0``: every such start is proven to enter and keep
        ``||e|| <= practical`` (exponentially), not to converge to 0.
    """

    radius: float
    strict: bool
    by: str
    practical: float | None = None

    def within(self) -> str:
        """`` to within ||e|| <= R (the regularised law's practical radius)``, or ``""``.

        Returns
        -------
        str
            What "converge" means for this radius (empty when it means ``e -> 0``).
        """
        return ("" if self.practical is None else
                f" to within ||e|| <= {self.practical:.4g} (the regularised law's practical "
                "radius)")

    def sentence(self, moving: bool = False) -> str:
        """``every start with ||e(0)|| < R is proven to converge (by ...)``.

        Parameters
        ----------
        moving : bool
            Moving leaders: "to stay bounded".

        Returns
        -------
        str
        """
        what = "to stay bounded" if moving else "to converge" + self.within()
        return (f"every start with ||e(0)|| {'<' if self.strict else '<='} {self.radius:.6g} "
                f"is proven {what}, for all t >= 0 ({self.by})")


@dataclass(frozen=True)
class LimitCheck:
    """Whether ``psitilde(t) -> 0`` as ``t -> inf`` (fixed leaders then converge).

    Attributes
    ----------
    vanishes : bool or None
        True proven (a verified majorant ``C (1+t)^-q``), False disproven (a
        tail bounded away from 0, or a nonzero constant), None not proven.
    limit : str
        ``"0"`` when proven; the constant, or ``"not 0 (|psitilde(t)| >= c for
        every t >= T)"``, when disproven; ``"undetermined"`` otherwise.
    method : str
        How it was decided, in words (when not proven: why not).
    """

    vanishes: bool | None
    limit: str
    method: str

    def to_dict(self) -> dict[str, Any]:
        """Return the result as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"vanishes": self.vanishes, "limit": self.limit, "method": self.method}


@dataclass(frozen=True)
class InputBound:
    """The a-priori bound of the simulated law's input, against ``u_max``.

    Attributes
    ----------
    bound : float
        ``max_i deg_i (2 a + b sup psitilde^2 / (2 sqrt(eps)))``, rounded up
        (``inf``: no finite bound, for ``eps = 0`` with ``b > 0``, an unproven
        sup, or a bound beyond the largest float; in JSON ``null`` with
        ``unbounded: true``).
    u_max : float or None
        The spec's limit.
    holds : bool or None
        ``bound <= u_max`` (None without ``u_max``).
    max_degree : int
        The largest follower degree.
    """

    bound: float
    u_max: float | None
    holds: bool | None
    max_degree: int

    def to_dict(self) -> dict[str, Any]:
        """Return the result as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"bound": self.bound, "u_max": self.u_max, "holds": self.holds,
                "max_degree": self.max_degree, "unbounded": not math.isfinite(self.bound),
                "formula": "max_i deg_i (2 a + b sup psitilde^2 / (2 sqrt(eps)))"}


@dataclass(frozen=True)
class ProofReport:
    """Every part of the a-priori proof of one start.

    Attributes
    ----------
    law : str
        The control law proven (registered name).
    law_covered : bool
        The law's b-term is ``phi xi`` with ``phi >= 0`` (the certificate's hypothesis).
    eps : float
        The regularisation of the simulated law (the proof covers every ``eps >= 0``).
    psitilde_sup : AllTimeSupNorm
        ``sup psitilde`` on ``[0, inf)``.
    vtilde : AllTimeSupNorm or None
        ``sup ||v||`` on ``[0, inf)`` (moving leaders).
    limit : LimitCheck or None
        ``psitilde -> 0`` (fixed leaders).
    ball : BallCertificate
        The invariant ball.
    assumption1 : AllTimeBound or None
        Assumption 1 on the ball for all t (None when no ball radius was available),
        for the nominal parameter values.
    parameter_class : AllTimeBound or None
        Assumption 1 on the same ball for every parameter value in the declared
        ranges (None when the spec declares no range wider than a point, or no
        ball radius was available while it does: then ``class_declared``).
    gain_limits_ok : bool
        The spec's gains lie in its ``gain_limits`` (True without limits).
    gain_limits_reason : str
        Which gain is outside, if any.
    inputs : InputBound
        The a-priori input bound against ``u_max``.
    pattern : PatternCertificate or None
        The sliding-pattern certificate (None when the law is not covered by it).
    prefix : PrefixCertificate or None
        The validated transient then the pattern ball (None when not tried: the start is
        inside a certified ball, or the law or the leaders are not covered).
    """

    law: str
    law_covered: bool
    eps: float
    psitilde_sup: AllTimeSupNorm
    vtilde: AllTimeSupNorm | None
    limit: LimitCheck | None
    ball: BallCertificate
    assumption1: AllTimeBound | None
    gain_limits_ok: bool
    gain_limits_reason: str
    inputs: InputBound
    parameter_class: AllTimeBound | None = None
    class_declared: bool = False
    pattern: PatternCertificate | None = None
    prefix: PrefixCertificate | None = None

    def _assumption1_on(self, radius: float | None) -> bool:
        a1 = self.assumption1
        return bool(radius is not None and a1 is not None and a1.holds is True
                    and a1.radius >= radius
                    and (not self.class_declared or (self.parameter_class is not None
                                                     and self.parameter_class.holds is True)))

    @property
    def ball_holds(self) -> bool:
        """The compensation-free ball proves the start (with everything it needs)."""
        return bool(
            self.law_covered and self.ball.holds and self._assumption1_on(self.ball.r)
            and self.psitilde_sup.proven
            and (self.vtilde is None or self.vtilde.proven)
            and (self.limit is None or self.limit.vanishes is True))

    @property
    def pattern_holds(self) -> bool:
        """The sliding-pattern certificate proves the start (with Assumption 1 on its ball)."""
        p = self.pattern
        return bool(p is not None and p.holds and self._assumption1_on(p.r))

    @property
    def prefix_holds(self) -> bool:
        """The validated transient then the pattern ball prove the start (Assumption 1 on it)."""
        p = self.prefix
        return bool(p is not None and p.holds and self._assumption1_on(p.r))

    @property
    def certified_by(self) -> str | None:
        """The certificates that prove the start, in words (None when none does)."""
        if not (self.gain_limits_ok and self.inputs.holds is not False):
            return None
        names = [n for n, ok in (("sliding-pattern certificate", self.pattern_holds),
                                 ("compensation-free invariant ball", self.ball_holds),
                                 ("validated transient on [0, T] then the sliding-pattern "
                                  "certificate", self.prefix_holds)) if ok]
        return " and ".join(names) or None

    @property
    def start_radius(self) -> StartRadius | None:
        """The largest proven start radius (None when no certificate covers any start).

        The compensation-free ball covers every start inside its geometric limit when an
        invariant ball exists (``r_min`` below it); the sliding-pattern certificate every start
        inside its radius when its rate (and, for ``eps > 0``, its practical radius) is proven;
        both need Assumption 1 on the ball (its proven radius caps them) and the gain limits
        and input bound of :attr:`certified_by`.
        """
        a1 = self.assumption1
        if (a1 is None or a1.holds is not True or not self._assumption1_on(0.0)
                or not (self.gain_limits_ok and self.inputs.holds is not False)):
            return None
        found: list[tuple[float, bool, str]] = []
        ball = self.ball
        others = (self.law_covered and self.psitilde_sup.proven
                  and (self.vtilde is None or self.vtilde.proven)
                  and (self.limit is None or self.limit.vanishes is True))
        if others and ball.r_min is not None and ball.r_min < ball.radius:
            found.append((float(ball.radius), True, "compensation-free invariant ball"))
        p = self.pattern
        if p is not None and p.radius_rate is not None and (p.eps == 0
                                                            or p.radius_practical is not None):
            found.append((float(p.radius), True, "sliding-pattern certificate"))
        if not found:
            return None
        radius, strict, _ = max(found, key=lambda c: c[0])
        if a1.radius < radius:
            radius, strict = float(a1.radius), False
        # every certificate that reaches the radius (capped by Assumption 1's ball) is named
        by = " and ".join(name for r, _, name in found if min(r, a1.radius) >= radius)
        practical = (p.radius_practical if by == "sliding-pattern certificate" and p is not None
                     and p.eps > 0 else None)
        return StartRadius(radius, strict, by, practical)

    @property
    def holds(self) -> bool:
        """True when every part is proven and the start is covered (for the whole declared class)."""
        return self.certified_by is not None

    def to_dict(self) -> dict[str, Any]:
        """Return the report as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"holds": self.holds, "law": self.law, "law_covered": self.law_covered,
                "eps": self.eps, "psitilde_sup": self.psitilde_sup.to_dict(),
                "vtilde": None if self.vtilde is None else self.vtilde.to_dict(),
                "limit": None if self.limit is None else self.limit.to_dict(),
                "ball": self.ball.to_dict(),
                "assumption1": None if self.assumption1 is None else self.assumption1.to_dict(),
                "parameter_class": None if self.parameter_class is None
                else self.parameter_class.to_dict(),
                "gain_limits_ok": self.gain_limits_ok,
                "gain_limits_reason": self.gain_limits_reason, "inputs": self.inputs.to_dict(),
                "certified_by": self.certified_by,
                "pattern": None if self.pattern is None else self.pattern.to_dict(),
                "prefix": None if self.prefix is None else self.prefix.to_dict()}


def vanishes_at_infinity(expr: sp.Expr) -> LimitCheck:
    """Prove ``lim_{t -> inf} expr = 0`` with a verified majorant (never sympy's ``limit``).

    ``|expr(t)| <= C (1 + t)^-q`` is proved for all ``t >= 0`` for the first
    ``q`` in :data:`bearingcert.proofs.sups.MAJORANT_EXPONENTS` (1, 1/2,
    1/4, 1/8) for which ``sup_{t >= 0} |expr(t)| (1 + t)^q`` has a finite
    rigorous bound (interval branch and bound on compactified time,
    :func:`bearingcert.proofs.sups.vanishing_majorant`); that proves the
    limit is 0. It is disproved (False) by a tail ``[T, inf)`` on which
    ``|expr| >= c > 0`` is proved, or by a nonzero constant. Otherwise it is
    not proven (``vanishes`` None, the reason in ``method``), never True:
    ``sympy.limit`` returns 0 for ``0.1/(1 + t sin(t)^2)``, which is 0.1 at
    every ``t = k pi``, so no computer-algebra limit is a proof step here.

    Parameters
    ----------
    expr : sympy.Expr
        An expression in ``t``.

    Returns
    -------
    LimitCheck
        ``limit`` is ``"0"`` when proved, the constant or ``"not 0 (...)"``
        when disproved, ``"undetermined"`` otherwise; ``method`` says how
        (and, when not proven, why).

    Examples
    --------
    >>> from bearingcert.symbolic.expressions import TIME as t
    >>> vanishes_at_infinity(1 / (t + 1)).vanishes, vanishes_at_infinity(sp.Integer(1)).vanishes
    (True, False)
    >>> vanishes_at_infinity(1 / (1 + t * sp.sin(t) ** 2)).vanishes is None
    True
    """
    verdict = vanishing_majorant(sp.sympify(expr))
    if verdict.vanishes is None:
        return LimitCheck(None, verdict.limit, f"{verdict.method}: {verdict.reason}")
    return LimitCheck(verdict.vanishes, verdict.limit, verdict.method)


def proof_budget_of(formation: Formation) -> int:
    """The all-time branch and bound's evaluation budget for a formation.

    ``bearingcert certify --proof-budget N`` (the
    :func:`bearingcert.proofs.forms.proof_budget` context), else the spec's
    ``proof.max_evaluations``, else
    :data:`bearingcert.tolerances.PROOF_MAX_EVALUATIONS`.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    int

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.tolerances import PROOF_MAX_EVALUATIONS
    >>> proof_budget_of(load_formation("square")) == PROOF_MAX_EVALUATIONS
    True
    """
    spec = getattr(formation, "spec", None)
    proof = getattr(spec, "proof", None)
    return current_proof_budget(None if proof is None else proof.max_evaluations)




def input_bound(formation: Formation, a: float, b: float, eps: float,
                psitilde_sup: float | None) -> InputBound:
    """The a-priori bound of the regularised law's input (``||xi|| <= 2``, ``s/(s^2+eps) <= 1/(2 sqrt eps)``).

    The bound ``deg_max (2 a + b sup psitilde^2 / (2 sqrt(eps)))`` is computed in
    exact rational arithmetic (the square root rounded up), compared with
    ``u_max`` exactly, and reported as the smallest float above it. A bound
    beyond the largest float, or one that does not exist (``eps = 0`` with
    ``b > 0``, an unproven or infinite sup), is ``inf``: no finite bound, which
    never holds against a ``u_max``. No input, however large or small, makes
    it raise.

    Parameters
    ----------
    formation : Formation
        The formation (degrees and ``u_max``).
    a, b : float
        The gains the law uses.
    eps : float
        The regularisation.
    psitilde_sup : float or None
        A proven bound of ``psitilde`` on ``[0, inf)``.

    Returns
    -------
    InputBound

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> ib = input_bound(load_formation("square"), 20.0, 2.0, 1e-6, 0.1)   # deg 3
    >>> ib.bound, ib.bound >= 150      # the float 0.1 is above 1/10: rounded up
    (150.00000000000003, True)
    >>> input_bound(load_formation("square"), 20.0, 2.0, 1e-6, 1e300).bound
    inf
    """
    deg = np.bincount(formation.edges.ravel(), minlength=formation.n)[formation.n_leaders:]
    dmax = int(deg.max()) if deg.size else 0
    def finite(v: float | None) -> bool:
        return v is not None and math.isfinite(float(v))

    per: Fraction | None  # None: no finite bound
    if b == 0 and finite(a):
        per = 2 * Fraction(float(a))
    elif not all(finite(v) for v in (a, b, eps, psitilde_sup)) or eps <= 0:
        per = None
    else:
        # b psitilde^2 / (2 sqrt(eps)) = sqrt((b psitilde^2 / 2)^2 / eps), rounded up
        half = Fraction(float(b)) * Fraction(float(psitilde_sup)) ** 2 / 2
        per = 2 * Fraction(float(a)) + sqrt_up_relative(half * half / Fraction(float(eps)))
    exact = None if per is None else dmax * per
    bound = math.inf if exact is None else float_up(exact)
    u_max = formation.spec.u_max
    holds = None if u_max is None else bool(
        exact is not None and (math.isinf(float(u_max)) or exact <= Fraction(float(u_max))))
    return InputBound(bound=bound, u_max=u_max, holds=holds, max_degree=dmax)


def _gain_limits(formation: Formation) -> tuple[bool, str]:
    limits = formation.spec.gain_limits
    if limits is None:
        return True, "no gain limits in the spec"
    a, b = formation.gains
    bad = []
    for name, value, box in (("a", a, limits.a), ("b", b, limits.b)):
        if box is not None and not (box[0] <= value <= box[1]):
            bad.append(f"gain {name} = {value:g} is outside gain_limits.{name} = [{box[0]:g}, {box[1]:g}]")
    return (not bad), ("; ".join(bad) if bad else "the gains lie in the spec's gain_limits")


def follower_psi_rows(formation) -> tuple[list[tuple], list[int]]:
    """``psi`` per follower, the shared default kept with the symbol ``i``, and the ids.

    The ids are exact integers (a follower whose id no double holds, ``|i| > 2^53``,
    is not on the default group: its row has the id substituted exactly).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    dyn : list of tuple
        ``psi`` of each follower (sympy expressions).
    ids : list of int
        The id ``i`` of each follower on the shared default (0 elsewhere).
    """
    dyn = [tuple(row) for row in formation.dynamics]
    ids = [0] * formation.n_followers
    groups = formation.dynamics_groups
    if groups.default is not None:
        exact = (groups.default_id_values
                 if len(groups.default_id_values) == groups.default_followers.size
                 else [int(v) for v in groups.default_ids.tolist()])  # exact there (<= 2^53)
        for pos, value in zip(groups.default_followers.tolist(), exact):
            dyn[pos] = tuple(groups.default)
            ids[pos] = int(value)
    return dyn, ids


def target_boxes(formation) -> np.ndarray:
    """Rigorous per-coordinate enclosures ``[lo, hi]`` of the followers' targets.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    ndarray, shape (n_f, d, 2)
        Outward-rounded ``[lo, hi]`` per follower and coordinate.
    """
    mid, rad = target_enclosure(formation.targets_exact, formation.targets.shape)
    nl, p = formation.n_leaders, formation.dimension
    out = np.empty((formation.n_followers, p, 2))
    for k, i in enumerate(range(nl, formation.n)):
        for c in range(p):
            out[k, c, 0] = float_down(mid[i][c] - rad[i])
            out[k, c, 1] = float_up(mid[i][c] + rad[i])
    return out


def prove_start(
    formation: Formation,
    lambda_lower: float | None,
    law: ControlLaw,
    eps: float,
    *,
    transient: bool = True,
) -> ProofReport:
    """Assemble the a-priori proof for the spec's start.

    Parameters
    ----------
    formation : Formation
        The formation.
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)`` (None: none).
    law : ControlLaw
        The law simulated (and to be proven).
    eps : float
        The regularisation of the simulated law.
    transient : bool
        Attempt the validated transient (docs/theory.md section 16) when the start lies
        outside every certified ball. False where only the start-independent parts are
        wanted (a campaign's model proof on a stand-in start): the prefix is then None.

    Returns
    -------
    ProofReport
    """
    # every rigorous search of this certificate together within PROOF_TIME_BUDGET_S
    # (each also within its own PROOF_SEARCH_TIME_S): a limit of effort, never of rigour
    with search_time_budget(certificate_time_budget()):
        return _prove_start(formation, lambda_lower, law, eps, transient)


def _prove_start(formation: Formation, lambda_lower: float | None, law: ControlLaw,
                 eps: float, transient: bool = True) -> ProofReport:
    a, b = law.effective_gains(*formation.gains)
    psup = sup_norm_all_time([formation.bound])
    vt = None
    vtilde_value: float | None = 0.0
    limit = None
    if formation.moving_leaders:
        vt = sup_norm_all_time(list(formation.leader_velocity or ()))
        vtilde_value = vt.value if vt.proven else None
    else:
        limit = vanishes_at_infinity(formation.bound)
    ball = compensation_free_certificate(
        formation, lambda_lower, psitilde_sup=psup.value if psup.proven else None,
        vtilde=vtilde_value, a=a)
    pattern = (pattern_certificate(formation, lambda_lower, a=a, b=b, eps=eps,
                                   vtilde=vtilde_value)
               if law.pattern_certifiable else None)
    prefix = None
    if (transient and pattern is not None and not pattern.holds and not ball.holds
            and pattern.radius > 0
            and not formation.moving_leaders and pattern.kappa0 is not None
            and pattern.kappa0 < pattern.ab):
        # a start outside every certified ball: the validated transient, then the pattern ball
        from bearingcert.proofs.prefix.certificate import prefix_certificate
        with search_clock_paused():  # its own budget: the searches after it keep theirs
            prefix = prefix_certificate(formation, pattern, a=a, b=b, eps=eps)
    a1 = a1_class = None
    # Assumption 1 on the largest ball a certificate can use, just inside the geometric limit
    # (then every start inside it is covered: the largest proven start radius); where it fails
    # there, on the largest ball a certificate of this start uses
    needed = [c.r for c in (ball, pattern, prefix) if c is not None and c.holds
              and c.r is not None]
    largest = ball.radius * _INSIDE if math.isfinite(ball.radius) else None
    radii = sorted({r for r in (largest, max(needed) if needed else None)
                    if r is not None and r > 0}, reverse=True)
    for radius in radii:
        # psi per follower with the ids as exact integers (a float would turn an odd id
        # above 2^53 even), and the targets enclosed rigorously
        dyn, ids = follower_psi_rows(formation)
        centres = target_boxes(formation)
        disp = leader_displacement(formation) if formation.moving_leaders else ()
        # no checked closed form of d(t): validated quadrature encloses it, slab by slab
        enclose = leader_displacement_enclosure(formation) if disp is None else None
        g = formation.dynamics_groups
        on_default = set(g.default_followers.tolist()) if g.default is not None else set()
        a1 = verify_psi_bound_all_time(
            dyn, formation.bound, centres, float(radius), ids=ids,
            labels=list(formation.follower_ids), displacement=disp,
            enclose_displacement=enclose, max_evaluations=proof_budget_of(formation))
        cls = formation.dynamics_class
        if cls is not None:
            # the class the spec declares: the same ball, every parameter value in its range
            cdyn = [cls.default if cls.default is not None and pos in on_default
                    else cls.rows[pos] for pos in range(formation.n_followers)]
            a1_class = verify_psi_bound_all_time(
                cdyn, formation.bound, centres, float(radius), ids=ids,
                labels=list(formation.follower_ids), displacement=disp,
                enclose_displacement=enclose, parameters=cls.ranges,
                max_evaluations=proof_budget_of(formation))
        if a1.holds is True and (a1_class is None or a1_class.holds is True):
            break
    ok, why = _gain_limits(formation)
    inputs = input_bound(formation, a, b, eps, psup.value if psup.proven else None)
    return ProofReport(law=law.name, law_covered=law.certifiable, eps=float(eps),
                       psitilde_sup=psup, vtilde=vt, limit=limit, ball=ball, assumption1=a1,
                       gain_limits_ok=ok, gain_limits_reason=why, inputs=inputs,
                       parameter_class=a1_class,
                       class_declared=formation.dynamics_class is not None, pattern=pattern,
                       prefix=prefix)
