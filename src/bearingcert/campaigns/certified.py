"""Which campaign starts a proof covers, and what it promises them.

The proof is the one ``certify`` decides (:func:`bearingcert.certificate.proof.prove_start`):
the compensation-free invariant ball (:mod:`bearingcert.proofs.ball`), with
Assumption 1 on the ball for all ``t >= 0``, ``sup psitilde`` (and, for
moving leaders, ``sup ||v||``) on ``[0, inf)`` proven, a law of the ball's
form and, for fixed leaders, ``psitilde -> 0`` (convergence). Its parts split
in two:

* start-independent, per *model* (a parameter point and a speed factor:
  they change ``psi`` and ``v``): :func:`prove_model` runs ``prove_start`` on
  the formation moved beyond the geometric limit, so Assumption 1 is proven
  on the largest ball the certificate can use (radius just inside
  ``r_sigma``) and every start inside it is covered by that one proof;
* per *level* (a model at one gain point): :func:`level_certificate` decides
  the ball at ``e(0) = 0`` (it exists or not; the smallest invariant radius),
  and :func:`start_certified` decides a start: exactly the
  ``compensation_free_certificate(..., x0=x0).holds`` test (with its ball
  inside the one where Assumption 1 is proven), from floats when ``||e(0)||``
  is farther than :data:`~bearingcert.tolerances.CAMPAIGN_CERTIFIED_RTOL`
  from the limit and by the exact rational certificate otherwise.

Gain limits and ``u_max`` are not part of a campaign's "certified": they are
the spec's design constraints, not hypotheses of the convergence proof, and a
gain sweep leaves them on purpose. The paper-style radii (corrected paper and
sharpened, :mod:`bearingcert.gains.apriori`) are recorded beside it,
labelled *conditional*: they hold only on time intervals without sliding
(``docs/theory.md``, section 9 a).

Examples
--------
>>> from bearingcert.model import load_formation
>>> from bearingcert.dynamics.laws import get_law
>>> from bearingcert.rigidity import analyze_rigidity
>>> f = load_formation("square")
>>> lam = analyze_rigidity(f).lambda_min_lower_bound
>>> model = prove_model(f, lam, get_law("compensated"), 1e-6)
>>> cert = level_certificate(f, lam, get_law("compensated"), model)
>>> cert.holds, round(cert.radius, 6), round(cert.limit, 6)
(True, 0.707107, 0.707106)
>>> near, far = f.targets.copy(), f.targets.copy()
>>> near[2, 0] += 0.5; far[2, 0] += 0.8
>>> start_certified(cert, f, near), start_certified(cert, f, far)
(True, False)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bearingcert.proofs.start import prove_start
from bearingcert.dynamics.laws import ControlLaw
from bearingcert.gains.apriori import BallEdgeData, ball_edge_data, certified_radius, kappa_apriori
from bearingcert.proofs.ball import (
    ball_envelope,
    compensation_free_certificate,
    follower_edges,
    start_error_bounds,
)
from bearingcert.proofs.pattern import PatternData, pattern_certificate
from bearingcert.model.formation import Formation
from bearingcert.tolerances import CAMPAIGN_CERTIFIED_RTOL
from bearingcert.types import FloatArray

__all__ = [
    "ModelProof",
    "LevelCertificate",
    "prove_model",
    "level_certificate",
    "start_certified",
    "proven_envelope",
    "conditional_radii",
    "ball_gain_threshold",
    "paper_kappa",
    "R_MIN_MARGIN",
]

#: The ball a start uses has radius ``max(||e(0)||, r_min (1 + R_MIN_MARGIN))``
#: (the margin of :func:`bearingcert.proofs.ball.compensation_free_certificate`).
R_MIN_MARGIN = 1e-6


@dataclass(frozen=True)
class ModelProof:
    """The start-independent parts of the proof for one model (parameter point, speed factor).

    Attributes
    ----------
    law : str
        The control law (registered name).
    law_covered : bool
        Its b-term has the ball's form ``phi xi``, ``phi >= 0``.
    psitilde_sup : float or None
        Proven ``sup psitilde`` on ``[0, inf)`` (None: not proven).
    vtilde : float or None
        Proven ``sup ||v||`` on ``[0, inf)``; 0 for fixed leaders; None: not proven.
    converges : bool
        Fixed leaders and ``psitilde -> 0`` proven: certified starts converge.
    assumption1 : bool or None
        Assumption 1 for all ``t >= 0`` on the ball of radius ``assumption1_radius``.
    assumption1_radius : float
        That radius (0 when it was not checked).
    holds : bool
        Every start-independent part of the compensation-free ball is proven.
    reason : str
        What fails, or what holds.
    pattern_ok : bool
        The start-independent parts of the sliding-pattern certificate are proven: a law it
        covers, fixed leaders and Assumption 1 on the ball (it needs nothing of psitilde).
    eps : float
        The regularisation of the simulated law.
    """

    law: str
    law_covered: bool
    psitilde_sup: float | None
    vtilde: float | None
    converges: bool
    assumption1: bool | None
    assumption1_radius: float
    holds: bool
    reason: str
    pattern_ok: bool = False
    eps: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Return the parts as JSON-ready data.

        Returns
        -------
        dict
        """
        return dataclasses.asdict(self)


def _far(formation: Formation) -> Formation:
    """The formation with its followers beyond the ball's geometric limit."""
    lengths = np.linalg.norm(formation.targets[formation.edges[:, 1]]
                             - formation.targets[formation.edges[:, 0]], axis=1)
    shift = 2.0 * float(lengths.max() if lengths.size else 1.0) + 1.0
    far = formation.targets.copy()
    far[formation.n_leaders:, 0] += shift
    return dataclasses.replace(formation, initial=far)


def prove_model(formation: Formation, lambda_lower: float | None, law: ControlLaw,
                eps: float) -> ModelProof:
    """Prove the start-independent parts once, on the largest ball the certificate can use.

    Parameters
    ----------
    formation : Formation
        The formation of the model (its parameters and leader velocity).
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)``.
    law : ControlLaw
        The simulated law.
    eps : float
        Its regularisation.

    Returns
    -------
    ModelProof
    """
    # the stand-in start is beyond every ball on purpose: no transient of it is wanted
    proof = prove_start(_far(formation), lambda_lower, law, eps, transient=False)
    psup = proof.psitilde_sup.value if proof.psitilde_sup.proven else None
    if proof.vtilde is None:
        vt: float | None = 0.0
    else:
        vt = proof.vtilde.value if proof.vtilde.proven else None
    converges = proof.limit is not None and proof.limit.vanishes is True
    a1 = proof.assumption1
    problems = []
    if not law.certifiable:
        problems.append(f"the law {law.name!r} is not of the ball's form (a xi + phi xi, phi >= 0)")
    if psup is None:
        problems.append("sup psitilde on [0, inf) is not proven")
    if vt is None:
        problems.append("sup ||v|| on [0, inf) is not proven")
    if proof.limit is not None and proof.limit.vanishes is not True and proof.limit.vanishes is not False:
        problems.append("psitilde -> 0 is undecided")
    if proof.limit is not None and proof.limit.vanishes is False:
        problems.append(f"psitilde does not tend to 0 (limit {proof.limit.limit}): fixed leaders "
                        "are not proven to converge")
    if a1 is None:
        problems.append("Assumption 1 was not checked (no ball radius)")
    elif a1.holds is not True:
        problems.append(f"Assumption 1 for all t is {'refuted' if a1.holds is False else 'not proven'}"
                        f" on the ball of radius {a1.radius:.6g}: {a1.reason}")
    holds = not problems
    reason = ("; ".join(problems) if problems else
              f"law covered, sup psitilde = {psup:.6g}"
              + ("" if proof.vtilde is None else f", vtilde = {vt:.6g}")
              + (", psitilde -> 0" if converges else "")
              + f", Assumption 1 for all t on the ball of radius {a1.radius:.6g}")
    pattern_ok = bool(law.pattern_certifiable and not formation.moving_leaders
                      and a1 is not None and a1.holds is True)
    return ModelProof(law=law.name, law_covered=law.certifiable, psitilde_sup=psup, vtilde=vt,
                      converges=converges, assumption1=None if a1 is None else a1.holds,
                      assumption1_radius=0.0 if a1 is None else float(a1.radius), holds=holds,
                      reason=reason, pattern_ok=pattern_ok, eps=float(eps))


@dataclass(frozen=True)
class LevelCertificate:
    """The certificate of one level (a model at one gain point), as plain numbers.

    Attributes
    ----------
    holds : bool
        An invariant ball exists and every start-independent part is proven:
        starts with ``||e(0)||`` below ``limit`` are certified.
    reason : str
        One sentence.
    a : float
        The gain ``a`` the law uses.
    lambda_lower : float or None
        The proven lower bound of ``lambda_min(B_ff)``.
    psitilde_sup, vtilde : float or None
        The proven sups (see :class:`ModelProof`).
    radius : float
        The geometric limit ``r_sigma`` (proven lower bound; nan without follower edges).
    r_min : float or None
        The smallest invariant radius (None: no invariant ball).
    limit : float
        The largest certified ``||e(0)||`` (exclusive): ``min(radius,
        assumption1_radius)`` when ``holds``, else 0.
    assumption1_radius : float
        The ball on which Assumption 1 is proven.
    converges : bool
        Certified starts converge (fixed leaders, ``psitilde -> 0``).
    radius_paper, radius_sharpened : float
        The paper-style certified radii at this gain point (conditional on no
        sliding; 0 when not certified).
    lengths, c : tuple of float
        ``||y*_k||`` and ``c_k`` of the edges with a follower (the envelope's ``Y(r)``).
    n_f : int
        Number of followers.
    ball_limit : float
        The compensation-free ball's own limit (``limit`` is the larger of the two routes').
    pattern_limit : float
        The sliding-pattern certificate's: every ``||e(0)||`` below it is certified for the
        simulated law (0 when it does not hold).
    pattern_rate : float or None
        Its proven rate on that whole ball.
    pattern_practical : float or None
        The regularised law's practical radius ``R`` on that ball (None for ``eps = 0``).
    """

    holds: bool
    reason: str
    a: float
    lambda_lower: float | None
    psitilde_sup: float | None
    vtilde: float | None
    radius: float
    r_min: float | None
    limit: float
    assumption1_radius: float
    converges: bool
    radius_paper: float
    radius_sharpened: float
    lengths: tuple[float, ...]
    c: tuple[float, ...]
    n_f: int
    ball_limit: float = 0.0
    pattern_limit: float = 0.0
    pattern_rate: float | None = None
    pattern_practical: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the certificate as plain data (what a batch ships to a worker).

        Returns
        -------
        dict
        """
        out = dataclasses.asdict(self)
        out["lengths"], out["c"] = list(self.lengths), list(self.c)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LevelCertificate:
        """Rebuild a certificate from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            The plain data.

        Returns
        -------
        LevelCertificate
        """
        return cls(**{**data, "lengths": tuple(data["lengths"]), "c": tuple(data["c"])})


def conditional_radii(data: BallEdgeData, a: float, b: float, lambda_lower: float | None,
                      theorem: int, vtilde: float | None) -> tuple[float, float]:
    """The paper-style certified radii (corrected paper, sharpened) at one gain point.

    They are proofs only on time intervals without sliding (conditional);
    campaigns draw them beside the compensation-free ball.

    Parameters
    ----------
    data : BallEdgeData
        The formation's invariant-ball data (:func:`bearingcert.gains.apriori.ball_edge_data`).
    a, b : float
        The gains the law uses.
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)``.
    theorem : {1, 2}
        Fixed (1) or moving (2) leaders.
    vtilde : float or None
        Theorem 2: the proven ``sup ||v||``.

    Returns
    -------
    tuple of float
        ``(radius_paper, radius_sharpened)``; 0 when not certified.
    """
    if lambda_lower is None or not lambda_lower > 0 or not (a > 0 and b > 0):
        return 0.0, 0.0
    if theorem == 2 and (vtilde is None or not math.isfinite(vtilde)):
        return 0.0, 0.0
    out = []
    for cond in ("paper", "sharpened"):
        rad = certified_radius(data, a, b, lambda_lower, condition=cond, theorem=theorem,
                               vtilde=float(vtilde or 0.0))
        out.append(float(rad.radius) if rad.verified else 0.0)
    return out[0], out[1]


def level_certificate(formation: Formation, lambda_lower: float | None, law: ControlLaw,
                      model: ModelProof, data: BallEdgeData | None = None,
                      patterns: PatternData | None = None) -> LevelCertificate:
    """Decide the ball of one level (``e(0) = 0``) and collect what a worker needs.

    Parameters
    ----------
    formation : Formation
        The formation at this level (its gains).
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)``.
    law : ControlLaw
        The simulated law.
    model : ModelProof
        The start-independent parts (:func:`prove_model`).
    data : BallEdgeData, optional
        The invariant-ball data, for the paper-style radii (computed when omitted).
    patterns : PatternData, optional
        The formation's sliding patterns (:func:`bearingcert.proofs.pattern.pattern_data`;
        they do not depend on the gains), searched when omitted.

    Returns
    -------
    LevelCertificate
    """
    a, b = (float(v) for v in law.effective_gains(*formation.gains))
    ball = compensation_free_certificate(
        formation, lambda_lower, psitilde_sup=model.psitilde_sup, vtilde=model.vtilde, a=a,
        x0=formation.targets)
    index, both = follower_edges(formation)
    y = formation.targets[formation.edges[index, 1]] - formation.targets[formation.edges[index, 0]]
    lengths = tuple(float(v) for v in np.linalg.norm(y, axis=1))
    c = tuple(math.sqrt(2.0) if bb else 1.0 for bb in both.tolist())
    if data is None:
        data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                              targets_exact=formation.targets_exact)
    theorem = 2 if formation.moving_leaders else 1
    paper, sharp = conditional_radii(data, a, b, lambda_lower, theorem, model.vtilde)
    holds = bool(ball.holds and model.holds)
    limit = 0.0
    if holds:
        rmin_ball = (ball.r_min or 0.0) * (1 + R_MIN_MARGIN) * (1 + CAMPAIGN_CERTIFIED_RTOL)
        if rmin_ball <= model.assumption1_radius:
            limit = min(float(ball.radius), model.assumption1_radius)
        else:
            holds = False
    if holds:
        reason = (f"every ||e(0)|| < {limit:.6g} is certified: invariant ball from r_min = "
                  f"{ball.r_min:.4g} up to the geometric limit {ball.radius:.6g}; {model.reason}")
    elif not model.holds:
        reason = f"no start is certified: {model.reason}"
    elif not ball.holds:
        reason = f"no start is certified: {ball.reason}"
    else:
        reason = (f"no start is certified: Assumption 1 is proven only up to radius "
                  f"{model.assumption1_radius:.6g}, below the smallest invariant ball")
    ball_limit = limit
    p_limit, p_rate, p_R = 0.0, None, None
    if model.pattern_ok:
        pc = pattern_certificate(formation, lambda_lower, a=a, b=b, eps=model.eps,
                                 data=patterns, x0=formation.targets)
        if pc.radius_rate is not None and (model.eps == 0 or pc.radius_practical is not None):
            p_limit = min(float(pc.radius), model.assumption1_radius)
            p_rate, p_R = pc.radius_rate, pc.radius_practical
    if p_limit > limit:
        reason = (f"every ||e(0)|| < {p_limit:.6g} is certified by the sliding-pattern "
                  f"certificate (rate {p_rate:.4g}"
                  + (f", practical radius {p_R:.4g}" if p_R is not None else "") + ")"
                  + (f"; the compensation-free ball up to {limit:.6g}" if holds else
                     f"; the compensation-free ball: {reason}"))
        holds, limit = True, p_limit
    return LevelCertificate(
        holds=holds, reason=reason, a=a, lambda_lower=lambda_lower,
        psitilde_sup=model.psitilde_sup, vtilde=model.vtilde, radius=float(ball.radius),
        r_min=ball.r_min, limit=limit, assumption1_radius=model.assumption1_radius,
        converges=model.converges or p_limit > 0, radius_paper=paper, radius_sharpened=sharp,
        lengths=lengths, c=c, n_f=formation.n_followers, ball_limit=ball_limit,
        pattern_limit=p_limit, pattern_rate=p_rate, pattern_practical=p_R)


def start_certified(cert: LevelCertificate, formation: Formation, x0: FloatArray,
                    e0: float | None = None) -> bool:
    """Whether the proof covers a start: ``compensation_free_certificate(..., x0=x0).holds``.

    Decided from floats when ``||e(0)||`` is farther than
    :data:`~bearingcert.tolerances.CAMPAIGN_CERTIFIED_RTOL` (relative) from
    the level's limit, and by the exact rational certificate (with its ball
    inside the one where Assumption 1 is proven) otherwise.

    Parameters
    ----------
    cert : LevelCertificate
        The level's certificate.
    formation : Formation
        The level's formation (for the exact test).
    x0 : ndarray, shape (n, p)
        All robots' initial positions (leaders at their targets).
    e0 : float, optional
        ``||x0 - x*||``; computed when omitted.

    Returns
    -------
    bool
    """
    if not cert.holds:
        return False
    x0 = np.asarray(x0, dtype=float)
    if e0 is None:
        e0 = float(np.linalg.norm(x0 - formation.targets))
    if e0 * (1 + CAMPAIGN_CERTIFIED_RTOL) < cert.limit:
        return True
    if e0 * (1 - CAMPAIGN_CERTIFIED_RTOL) >= cert.limit:
        return False
    if cert.pattern_limit >= cert.limit > 0:
        # the sliding-pattern ball: every start whose proven ||e(0)|| is below its limit
        _, hi, problem = start_error_bounds(formation, x0)
        if problem is None and hi is not None and hi < cert.pattern_limit:
            return True
    if not cert.ball_limit > 0:
        return False
    ball = compensation_free_certificate(
        formation, cert.lambda_lower, psitilde_sup=cert.psitilde_sup, vtilde=cert.vtilde,
        a=cert.a, x0=x0)
    return bool(ball.holds and ball.r is not None and ball.r <= cert.assumption1_radius)


def _Y(cert: LevelCertificate, r: float) -> float:
    return max(length + c * r for length, c in zip(cert.lengths, cert.c))


def proven_envelope(cert: LevelCertificate, t: FloatArray, e0: float,
                    psitilde: FloatArray) -> FloatArray:
    """The proof's bound of ``||e(t)||`` for a certified start, on a grid (floats; corroboration).

    ``exp(-beta t) e0 + int_0^t exp(-beta (t - s)) sqrt(n_f) (psitilde(s) + vtilde) ds``
    with ``beta = a lambda / (2 Y(r))`` on the start's ball ``r = max(e0, r_min)``
    (:func:`bearingcert.proofs.ball.ball_envelope`) inside the compensation-free ball's
    limit, ``max(R, e0 exp(-alpha t / 2))`` inside the sliding-pattern certificate's, the
    smaller where both hold (nan where neither does).

    Parameters
    ----------
    cert : LevelCertificate
        The level's certificate (``holds``).
    t : ndarray, shape (T,)
        Times from 0.
    e0 : float
        ``||e(0)||``.
    psitilde : ndarray, shape (T,)
        ``psitilde(t)`` on the grid.

    Returns
    -------
    ndarray, shape (T,)
    """
    t = np.asarray(t, dtype=float)
    bounds = []
    if cert.ball_limit > 0 and e0 < cert.ball_limit * (1 + CAMPAIGN_CERTIFIED_RTOL):
        r = max(float(e0), (cert.r_min or 0.0) * (1 + R_MIN_MARGIN))
        beta = cert.a * float(cert.lambda_lower or 0.0) / (2.0 * _Y(cert, r))
        dist = math.sqrt(cert.n_f) * (np.abs(np.asarray(psitilde, dtype=float))
                                      + (cert.vtilde or 0.0))
        bounds.append(ball_envelope(t, float(e0), beta, dist))
    if cert.pattern_limit > 0 and cert.pattern_rate is not None \
            and e0 < cert.pattern_limit * (1 + CAMPAIGN_CERTIFIED_RTOL):
        bounds.append(np.maximum(cert.pattern_practical or 0.0,
                                 float(e0) * np.exp(-cert.pattern_rate * t / 2)))
    if not bounds:
        return np.full_like(t, np.nan)
    # every route that covers the start is proven: the run must stay under each of them
    return np.minimum.reduce(bounds)


def ball_gain_threshold(cert: LevelCertificate, r: float) -> float:
    """The smallest ``a`` for which the compensation-free proof certifies starts with ``||e(0)|| = r``.

    A start is certified when some ball of radius ``rho`` in ``[r, r_top)``
    is invariant, ``sqrt(n_f) (sup psitilde + vtilde) < a lambda rho / (2 Y(rho))``,
    with ``r_top`` the geometric limit (or the ball where Assumption 1 is
    proven, if smaller). ``lambda rho / (2 Y(rho))`` increases with ``rho``, so
    the threshold is the one at ``r_top``: the same for every ``r < r_top``
    (floats; for the gain-plane figure).

    Parameters
    ----------
    cert : LevelCertificate
        Any level's certificate of the model (the data do not depend on the gains).
    r : float
        The radius of the starts.

    Returns
    -------
    float
        ``inf`` when ``r`` is not below ``r_top`` or the sups are not proven.

    Examples
    --------
    >>> c = LevelCertificate(True, "", 20.0, 0.5, 0.1, 0.0, 1.0, 0.1, 1.0, 2.0, True, 0, 0,
    ...                      (1.0,), (1.0,), 1)
    >>> ball_gain_threshold(c, 0.2) == ball_gain_threshold(c, 0.9), ball_gain_threshold(c, 1.0)
    (True, inf)
    """
    top = min(cert.radius, cert.assumption1_radius or cert.radius)
    if not (0 < r < top) or cert.psitilde_sup is None or cert.vtilde is None:
        return math.inf
    lam = float(cert.lambda_lower or 0.0)
    if not lam > 0:
        return math.inf
    dist = math.sqrt(cert.n_f) * (cert.psitilde_sup + cert.vtilde)
    return 2.0 * _Y(cert, top) * dist / (lam * top)


def paper_kappa(data: BallEdgeData, r: float, lambda_lower: float | None, condition: str,
                theorem: int) -> float:
    """``kappa(r)`` of a paper-style condition: the certified region is ``a b > kappa(r)``.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    r : float
        The radius.
    lambda_lower : float or None
        A lower bound of ``lambda_min(B_ff)``.
    condition : {'paper', 'sharpened'}
        Which condition.
    theorem : {1, 2}
        Fixed or moving leaders.

    Returns
    -------
    float
    """
    if lambda_lower is None or not lambda_lower > 0:
        return math.inf
    return kappa_apriori(data, r, lambda_lower, condition=condition, theorem=theorem)
