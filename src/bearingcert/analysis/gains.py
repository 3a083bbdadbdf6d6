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
simulation must check them (``sigma: auto`` is an a-priori value).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.datatypes import FloatArray, Objective
from bearingcert.errors import SolverError, SpecError
from bearingcert.analysis.graph import edge_lengths, formation_scale

__all__ = [
    "DEFAULT_GAIN_LIMITS",
    "OBJECTIVES",
    "kappa_threshold",
    "convergence_rate",
    "envelope",
    "ultimate_bound_radius",
    "AdmissibleRegion",
    "admissible_region",
    "GainDesign",
    "design_gains",
    "GainReport",
    "analyze_gains",
]

#: Gain limits used when a spec gives none (stated in every report).
DEFAULT_GAIN_LIMITS: dict[str, tuple[float, float]] = {"a": (0.01, 100.0), "b": (0.01, 100.0)}
#: The design objectives.
OBJECTIVES: tuple[str, ...] = ("max-rate", "min-bound", "min-gain", "pareto")
_SOLVER = "CLARABEL"


# ---------------------------------------------------------------------------
# closed-form quantities


def kappa_threshold(n: int, m: int, S0: float, sigma: float, lambda_min: float,
                    *, theorem: int = 1) -> float:
    """Return the threshold ``kappa`` of condition (8) (``theorem=1``) or (18) (``theorem=2``).

    Parameters
    ----------
    n : int
        Number of robots.
    m : int
        Number of edges.
    S0 : float
        Bound on the formation scale (Assumption 2).
    sigma : float
        Lower bound on the edge lengths (Assumption 4).
    lambda_min : float
        ``lambda_min(B_ff)`` (or a lower bound of it).
    theorem : {1, 2}
        Theorem 1: ``2 n^2 S0 / (m sigma lambda)``; Theorem 2: twice that.

    Returns
    -------
    float
        ``inf`` when ``lambda_min <= 0`` (Assumption 3 fails: no gains work).

    Examples
    --------
    >>> kappa_threshold(4, 6, 1.0, 1.0, 0.5)
    10.666666666666666
    >>> kappa_threshold(4, 6, 1.0, 1.0, 0.5, theorem=2)
    21.333333333333332
    """
    if theorem not in (1, 2):
        raise ValueError(f"theorem must be 1 or 2, got {theorem}")
    if lambda_min <= 0 or sigma <= 0 or m <= 0:
        return math.inf
    return (2.0 if theorem == 1 else 4.0) * n**2 * S0 / (m * sigma * lambda_min)


def convergence_rate(a, b, n: int, m: int, S0: float, sigma: float, lambda_min: float):
    """Return Theorem 1's rate ``atilde = a lambda / (2 n S0) - n / (b m sigma)``.

    ``dV/dt <= -atilde V`` with ``V = ||e||^2 / 2``; ``atilde > 0`` exactly
    when ``a b > kappa_1``.

    Parameters
    ----------
    a, b : float or ndarray
        The gains (``b = 0`` gives ``-inf``).
    n : int
        Number of robots.
    m : int
        Number of edges.
    S0 : float
        Formation-scale bound.
    sigma : float
        Edge-length lower bound.
    lambda_min : float
        ``lambda_min(B_ff)`` or a lower bound.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> convergence_rate(10.0, 2.0, 4, 6, 1.0, 1.0, 0.5)
    0.2916666666666667
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    with np.errstate(divide="ignore"):
        inv_b = np.where(b > 0, 1.0 / np.where(b > 0, b, 1.0), np.inf)
    out = a * lambda_min / (2 * n * S0) - n / (m * sigma) * inv_b
    return float(out) if out.ndim == 0 else out


def envelope(t, e0: float, rate: float):
    """Return Theorem 1's envelope ``e0 exp(-rate t / 2)``.

    Parameters
    ----------
    t : float or ndarray
        Times.
    e0 : float
        ``||e(0)||``.
    rate : float
        ``atilde``.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> envelope([0.0, 2.0], 3.0, 1.0)
    array([3.        , 1.10363832])
    """
    out = e0 * np.exp(-rate * np.asarray(t, dtype=float) / 2)
    return float(out) if np.ndim(out) == 0 else out


def ultimate_bound_radius(b, n: int, m: int, sigma: float, vtilde: float):
    """Return Theorem 2's radius ``sqrt(4 b^2 m^2 sigma^2 vtilde^2 / n) = 2 b m sigma vtilde / sqrt(n)``.

    Parameters
    ----------
    b : float or ndarray
        The compensation gain.
    n : int
        Number of robots.
    m : int
        Number of edges.
    sigma : float
        Edge-length lower bound.
    vtilde : float
        Bound on the leaders' speed.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> ultimate_bound_radius(1.0, 4, 6, 1.0, 0.5)
    3.0
    """
    out = 2.0 * np.asarray(b, dtype=float) * m * sigma * vtilde / math.sqrt(n)
    return float(out) if np.ndim(out) == 0 else out


# ---------------------------------------------------------------------------
# the admissible region


def _fmt(v: float) -> str:
    if math.isinf(v):
        return "inf"
    return f"{v:.4g}"


@dataclass(frozen=True)
class AdmissibleRegion:
    """The gains ``(a, b)`` that meet a condition with a margin, within limits.

    ``{a_lo <= a <= a_hi, b_lo <= b <= b_hi, a b >= kappa (1 + margin)}``
    and, when ``u_max`` is given, ``max_degree (2 a + effort_coeff b) <=
    u_max`` with ``effort_coeff = psitilde_max^2 / (2 sqrt(eps))`` (the
    largest ``||Psi||`` of the regularised law ``xi psitilde^2 / (||xi||^2
    + eps)``; ``||xi|| <= 2``).

    Attributes
    ----------
    kappa : float
        The threshold of the theorem that applies.
    margin : float
        Relative margin.
    a_limits, b_limits : (float, float)
        Gain limits.
    limits_source : str
        ``"spec"`` or the default used.
    u_max : float or None
        Control-effort limit per follower.
    max_degree : int
        Largest follower degree.
    effort_coeff : float
        ``psitilde_max^2 / (2 sqrt(eps))`` (``inf`` for ``eps = 0``).
    max_product : float
        Largest ``a b`` in the limits (and effort limit); ``-inf`` if none is feasible.
    """

    kappa: float
    margin: float
    a_limits: tuple[float, float]
    b_limits: tuple[float, float]
    limits_source: str = "spec"
    u_max: float | None = None
    max_degree: int = 0
    effort_coeff: float = 0.0
    regularization: float | None = None
    max_product: float = field(default=math.nan)
    _reason: str = field(default="", repr=False)

    @property
    def threshold(self) -> float:
        """``kappa (1 + margin)``."""
        return self.kappa * (1.0 + self.margin)

    @property
    def has_effort_limit(self) -> bool:
        """True when the control-effort constraint applies."""
        return self.u_max is not None and self.max_degree > 0

    @property
    def effort_rhs(self) -> float:
        """``u_max / max_degree`` (``inf`` without an effort limit)."""
        return self.u_max / self.max_degree if self.has_effort_limit else math.inf

    @property
    def empty(self) -> bool:
        """True when no gains meet every constraint."""
        return not (self.max_product >= self.threshold)

    @property
    def reason(self) -> str:
        """One sentence with numbers: why the region is empty, or that it is not."""
        return self._reason

    def contains(self, a, b, rtol: float = 0.0):
        """Test membership of gains (vectorised).

        Parameters
        ----------
        a, b : float or ndarray
            Gains.
        rtol : float
            Relative slack on every constraint (for solver output).

        Returns
        -------
        bool or ndarray of bool

        Examples
        --------
        >>> r = admissible_region(10.0, 0.1, (1, 5), (1, 5))
        >>> bool(r.contains(5, 3)), bool(r.contains(2, 2))
        (True, False)
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        lo, hi = 1 - rtol, 1 + rtol
        ok = ((a >= self.a_limits[0] * lo) & (a <= self.a_limits[1] * hi)
              & (b >= self.b_limits[0] * lo) & (b <= self.b_limits[1] * hi)
              & (a * b >= self.threshold * lo))
        if self.has_effort_limit:
            with np.errstate(invalid="ignore"):
                load = 2 * a + np.where(b > 0, self.effort_coeff * b, 0.0)
            ok &= load <= self.effort_rhs * hi
        return bool(ok) if ok.ndim == 0 else ok

    def boundary(self, num: int = 200) -> dict[str, FloatArray]:
        """Return boundary curves for plotting.

        Parameters
        ----------
        num : int
            Number of points on the hyperbola.

        Returns
        -------
        dict
            ``"hyperbola"``: points of ``a b = kappa (1 + margin)`` inside the
            limits, shape ``(k, 2)`` (empty when it misses the box);
            ``"limits"``: the limit box as a closed polygon ``(5, 2)``;
            ``"effort"``: the segment of ``2 a + c b = u_max / deg`` in the
            box (only with an effort limit).

        Examples
        --------
        >>> r = admissible_region(10.0, 0.0, (1, 5), (1, 5))
        >>> b = r.boundary(3)
        >>> b["hyperbola"].round(4).tolist(), b["limits"].shape
        ([[2.0, 5.0], [3.1623, 3.1623], [5.0, 2.0]], (5, 2))
        """
        (alo, ahi), (blo, bhi) = self.a_limits, self.b_limits
        k = self.threshold
        out: dict[str, FloatArray] = {
            "limits": np.array([[alo, blo], [ahi, blo], [ahi, bhi], [alo, bhi], [alo, blo]]),
        }
        start, stop = max(alo, k / bhi), min(ahi, k / blo)
        if math.isfinite(k) and start <= stop:
            a = np.geomspace(start, stop, num)
            out["hyperbola"] = np.column_stack([a, k / a])
        else:
            out["hyperbola"] = np.empty((0, 2))
        if self.has_effort_limit and math.isfinite(self.effort_coeff) and self.effort_coeff > 0:
            seg = _line_in_box(self.a_limits, self.b_limits, self.effort_coeff, self.effort_rhs)
            out["effort"] = np.array(seg) if seg else np.empty((0, 2))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Return the region as JSON-ready data.

        Returns
        -------
        dict
        """
        return {
            "empty": self.empty, "reason": self.reason, "kappa": self.kappa,
            "margin": self.margin, "threshold": self.threshold,
            "a_limits": list(self.a_limits), "b_limits": list(self.b_limits),
            "limits_source": self.limits_source, "u_max": self.u_max,
            "max_degree": self.max_degree, "effort_coeff": self.effort_coeff,
            "regularization": self.regularization, "max_product": self.max_product,
        }


def _line_in_box(a_lim, b_lim, c: float, rhs: float) -> list[tuple[float, float]]:
    """End points of the segment ``2 a + c b = rhs`` inside the box."""
    (alo, ahi), (blo, bhi) = a_lim, b_lim
    pts = []
    for b in (blo, bhi):
        a = (rhs - c * b) / 2
        if alo <= a <= ahi:
            pts.append((a, b))
    for a in (alo, ahi):
        b = (rhs - 2 * a) / c
        if blo <= b <= bhi:
            pts.append((a, b))
    return sorted(set(pts))


def _max_product(a_lim, b_lim, c: float, rhs: float) -> float:
    """Largest ``a b`` on the box intersected with ``2 a + c b <= rhs`` (``-inf`` if empty)."""
    (alo, ahi), (blo, bhi) = a_lim, b_lim
    if not math.isfinite(rhs):
        return ahi * bhi
    cand = [(a, b) for a in (alo, ahi) for b in (blo, bhi) if 2 * a + c * b <= rhs]
    cand += _line_in_box(a_lim, b_lim, c, rhs)
    if c > 0:  # tangent point of a b on the line: a = rhs / 4, b = rhs / (2 c)
        a, b = rhs / 4, rhs / (2 * c)
        if alo <= a <= ahi and blo <= b <= bhi:
            cand.append((a, b))
    return max((a * b for a, b in cand), default=-math.inf)


def admissible_region(
    kappa: float,
    margin: float,
    a_limits: Sequence[float],
    b_limits: Sequence[float],
    *,
    u_max: float | None = None,
    max_degree: int = 0,
    psitilde_max: float = 0.0,
    regularization: float | None = None,
    limits_source: str = "spec",
) -> AdmissibleRegion:
    """Build the admissible region and explain whether it is empty.

    Parameters
    ----------
    kappa : float
        The threshold (``kappa_1`` or ``kappa_2``).
    margin : float
        Relative margin, ``>= 0`` (``a b >= kappa (1 + margin)``).
    a_limits, b_limits : (float, float)
        Closed positive limits.
    u_max : float, optional
        Control-effort limit per follower.
    max_degree : int
        Largest follower degree (needed with ``u_max``).
    psitilde_max : float
        ``sup_t psitilde(t)`` (``psitilde(0)`` for a decreasing bound).
    regularization : float, optional
        ``eps`` of the simulated law; ``0`` is the paper's exact law, whose
        compensation term is unbounded.
    limits_source : str
        Where the limits came from (stated in the report).

    Returns
    -------
    AdmissibleRegion

    Examples
    --------
    >>> admissible_region(35.0 / 1.1, 0.1, (1, 5), (1, 5)).reason
    'needs a·b >= 35, but a <= 5 and b <= 5 give at most 25'
    """
    if not margin >= 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    a_lim = (float(a_limits[0]), float(a_limits[1]))
    b_lim = (float(b_limits[0]), float(b_limits[1]))
    if not (0 < a_lim[0] <= a_lim[1] and 0 < b_lim[0] <= b_lim[1]):
        raise ValueError(f"gain limits must be positive intervals, got a {a_lim}, b {b_lim}")
    threshold = kappa * (1 + margin)
    has_effort = u_max is not None and max_degree > 0
    coeff = 0.0
    if has_effort and psitilde_max > 0:
        eps = regularization or 0.0
        coeff = math.inf if eps <= 0 else psitilde_max**2 / (2 * math.sqrt(eps))
    rhs = u_max / max_degree if has_effort else math.inf
    fields = dict(kappa=kappa, margin=float(margin), a_limits=a_lim, b_limits=b_lim,
                  limits_source=limits_source, u_max=u_max,
                  max_degree=int(max_degree), effort_coeff=coeff, regularization=regularization)
    need = f"needs a·b >= {_fmt(threshold)}"
    if not math.isfinite(kappa):
        return AdmissibleRegion(**fields, max_product=-math.inf, _reason=(
            "lambda_min(B_ff) <= 0: the target formation is not unique (Assumption 3 "
            "fails), so no gains meet the condition"))
    if has_effort and math.isinf(coeff):
        return AdmissibleRegion(**fields, max_product=-math.inf, _reason=(
            f"u_max = {_fmt(u_max)} with regularization eps = 0: the compensation term "
            f"||Psi|| = psitilde^2/||xi|| is unbounded, so only b = 0 meets the control-effort "
            f"limit, but b >= {_fmt(b_lim[0])} is required"))
    best = _max_product(a_lim, b_lim, coeff, rhs)
    box = f"a <= {_fmt(a_lim[1])} and b <= {_fmt(b_lim[1])}"
    if best == -math.inf:
        reason = (f"the control-effort limit excludes every gain in the limits: "
                  f"{max_degree}·(2·{_fmt(a_lim[0])} + {_fmt(coeff)}·{_fmt(b_lim[0])}) > "
                  f"u_max = {_fmt(u_max)}")
    elif best < threshold:
        if has_effort and best < a_lim[1] * b_lim[1]:
            reason = (f"{need}, but {box} with the control-effort limit "
                      f"{max_degree}·(2a + {_fmt(coeff)}·b) <= {_fmt(u_max)} give at most "
                      f"{_fmt(best)}")
        else:
            reason = f"{need}, but {box} give at most {_fmt(best)}"
    else:
        reason = (f"non-empty: {need} and the limits allow up to {_fmt(best)}")
    return AdmissibleRegion(**fields, max_product=best, _reason=reason)


# ---------------------------------------------------------------------------
# design by convex optimisation


@dataclass(frozen=True)
class GainDesign:
    """Recommended gains from a design objective.

    Attributes
    ----------
    a, b : float or None
        The gains (None when inconclusive or the region is empty).
    objective : str
        The objective.
    solver : str
        ``"CLARABEL"`` (via cvxpy).
    status : str
        ``"optimal"``, ``"region empty"`` or ``"inconclusive (...)"``.
    rate : float or None
        ``atilde`` at the gains.
    bound_radius : float or None
        Theorem 2's radius at the gains.
    pareto : list of dict
        The sweep (``pareto`` only): ``a, b, rate, bound_radius`` per point.
    settings : dict
        Objective details, rate floor, solve times, formulation.
    """

    a: float | None
    b: float | None
    objective: str
    solver: str
    status: str
    rate: float | None = None
    bound_radius: float | None = None
    pareto: list[dict[str, float]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def optimal(self) -> bool:
        """True when the solver returned an optimal solution."""
        return self.status == "optimal"

    def to_dict(self) -> dict[str, Any]:
        """Return the design as JSON-ready data.

        Returns
        -------
        dict
        """
        out = {"a": self.a, "b": self.b, "objective": self.objective, "solver": self.solver,
               "status": self.status, "rate": self.rate, "bound_radius": self.bound_radius,
               "settings": dict(self.settings)}
        if self.objective == "pareto":
            out["pareto"] = list(self.pareto)
        return out


class _Problems:
    """The parameterised cvxpy problems of one design (re-used across a sweep)."""

    def __init__(self, effort: bool) -> None:
        import cvxpy as cp

        self.effort = effort
        self.a = cp.Variable(name="a")
        self.b = cp.Variable(name="b")
        P = cp.Parameter
        self.a_lo, self.a_hi = P(nonneg=True, name="a_lo"), P(nonneg=True, name="a_hi")
        self.b_lo, self.b_hi = P(nonneg=True, name="b_lo"), P(nonneg=True, name="b_hi")
        self.root_k = P(nonneg=True, name="sqrt_threshold")
        self.c1, self.c2 = P(nonneg=True, name="c1"), P(nonneg=True, name="c2")
        self.floor = P(name="rate_floor")
        a, b = self.a, self.b
        cons = [a >= self.a_lo, a <= self.a_hi, b >= self.b_lo, b <= self.b_hi,
                cp.geo_mean(cp.hstack([a, b])) >= self.root_k]
        if effort:
            self.coeff, self.rhs = P(nonneg=True, name="effort_coeff"), P(name="effort_rhs")
            cons.append(2 * a + self.coeff * b <= self.rhs)
        self.rate = self.c1 * a - self.c2 * cp.inv_pos(b)
        self.problems = {
            "max-rate": cp.Problem(cp.Maximize(self.rate), cons),
            "min-bound": cp.Problem(cp.Minimize(b), cons + [self.rate >= self.floor]),
            "min-gain": cp.Problem(cp.Minimize(a + b), cons),
        }
        for name, prob in self.problems.items():
            if not prob.is_dcp(dpp=True):  # pragma: no cover - a formulation bug
                raise RuntimeError(f"{name} problem is not DPP")

    def set(self, region: AdmissibleRegion, c1: float, c2: float, floor: float) -> None:
        self.a_lo.value, self.a_hi.value = region.a_limits
        self.b_lo.value, self.b_hi.value = region.b_limits
        self.root_k.value = math.sqrt(region.threshold)
        self.c1.value, self.c2.value = c1, c2
        self.floor.value = floor
        if region.has_effort_limit:
            self.coeff.value, self.rhs.value = region.effort_coeff, region.effort_rhs

    def solve(self, name: str, solver_options: dict[str, Any]) -> tuple[float, float, float]:
        import cvxpy as cp

        prob = self.problems[name]
        try:
            with warnings.catch_warnings():
                # cvxpy warns on inaccurate statuses; the status is checked right below
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                prob.solve(solver=cp.CLARABEL, **solver_options)
        except cp.error.SolverError as exc:
            raise SolverError(f"solver error ({exc})", _SOLVER) from None
        if prob.status != cp.OPTIMAL:
            raise SolverError(str(prob.status), _SOLVER)
        # interior-point output sits within the solver tolerance of the limits: clip into them
        a = min(max(float(self.a.value), self.a_lo.value), self.a_hi.value)
        b = min(max(float(self.b.value), self.b_lo.value), self.b_hi.value)
        return a, b, float(prob.solver_stats.solve_time or 0.0)


def design_gains(
    region: AdmissibleRegion,
    objective: Objective = "max-rate",
    *,
    rate_coeffs: tuple[float, float],
    bound_coeff: float = 0.0,
    rate_floor: float = 0.0,
    points: int = 11,
    solver_options: dict[str, Any] | None = None,
) -> GainDesign:
    """Choose gains in the admissible region by a convex objective (cvxpy + Clarabel).

    With ``rate = c1 a - c2 / b`` (``c1 = lambda / (2 n S0)``, ``c2 = n /
    (m sigma)``) and the ultimate-bound radius ``bound_coeff * b``:

    * ``max-rate`` — maximise ``rate`` (concave: ``c1 a - c2 inv_pos(b)``);
    * ``min-bound`` — minimise ``b`` (the radius is proportional to ``b``)
      subject to ``rate >= rate_floor``; then ``a`` is raised to its largest
      admissible value at that ``b`` (closed form ``min(a_hi, (u_max/deg -
      c b) / 2)``), which maximises the rate without changing the bound;
    * ``min-gain`` — minimise ``a + b`` (the l1 norm: the cheapest pair
      that meets ``geo_mean(a, b) >= sqrt(kappa (1 + margin))``);
    * ``pareto`` — ``points`` solutions of ``min-bound`` with the rate floor
      swept from the rate of the unconstrained ``min-bound`` solution to the
      ``max-rate`` optimum (one compiled problem, new parameter values);
      the recommended point is the one nearest the utopia point (best rate,
      smallest bound) in coordinates normalised to the sweep's ranges.

    Every problem has the region's constraints (limits, ``geo_mean``, and
    the linear effort limit). A status other than optimal raises.

    Parameters
    ----------
    region : AdmissibleRegion
        The region (an empty one gives ``status="region empty"``).
    objective : {"max-rate", "min-bound", "min-gain", "pareto"}
        The objective.
    rate_coeffs : (float, float)
        ``(c1, c2)``.
    bound_coeff : float
        ``2 m sigma vtilde / sqrt(n)`` (0 for fixed leaders).
    rate_floor : float
        Smallest acceptable rate for ``min-bound``.
    points : int
        Number of points of the ``pareto`` sweep.
    solver_options : dict, optional
        Passed to ``problem.solve`` (e.g. ``{"max_iter": 50}``).

    Returns
    -------
    GainDesign

    Raises
    ------
    SolverError
        When Clarabel does not return an optimal status (the design is
        inconclusive; exit code 3).

    Examples
    --------
    >>> r = admissible_region(10.0, 0.1, (1, 5), (1, 5))
    >>> d = design_gains(r, "max-rate", rate_coeffs=(0.1, 0.5))
    >>> d.status, round(d.a, 4), round(d.b, 4)
    ('optimal', 5.0, 5.0)
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r} (choose from {', '.join(OBJECTIVES)})")
    c1, c2 = (float(v) for v in rate_coeffs)
    settings: dict[str, Any] = {
        "formulation": {
            "max-rate": "maximise c1 a - c2 inv_pos(b)",
            "min-bound": "minimise b s.t. c1 a - c2 inv_pos(b) >= rate_floor; then a = largest "
                         "admissible at that b",
            "min-gain": "minimise a + b",
            "pareto": "min-bound with the rate floor swept to the max-rate optimum",
        }[objective],
        "constraints": "limits, geo_mean(a, b) >= sqrt(kappa (1 + margin))"
                       + (", 2 a + c b <= u_max / deg" if region.has_effort_limit else ""),
        "c1": c1, "c2": c2, "bound_coeff": bound_coeff, "dpp": True,
    }
    if region.empty:
        return GainDesign(None, None, objective, _SOLVER, "region empty", settings=settings)
    opts = dict(solver_options or {})
    # custom solver settings get their own problems: cvxpy may keep a solver's settings
    # with the compiled problem, and they must not leak into later default solves
    # fresh problems per design: a sweep reuses them (DPP), but a problem compiled in an
    # earlier call would give the first solve slightly different data (results would
    # then depend on what ran before in the process; reports must be reproducible)
    probs = _Problems(region.has_effort_limit)
    probs.set(region, c1, c2, rate_floor)

    def finish(a: float, b: float) -> tuple[float, float, float, float]:
        return a, b, _rate_c(a, b, c1, c2), bound_coeff * b

    def raise_a(b: float) -> float:
        a = region.a_limits[1]
        if region.has_effort_limit:
            a = min(a, (region.effort_rhs - region.effort_coeff * b) / 2)
        return a

    if objective == "max-rate":
        a, b, dt = probs.solve("max-rate", opts)
        settings["solve_time"] = dt
    elif objective == "min-gain":
        a, b, dt = probs.solve("min-gain", opts)
        settings["solve_time"] = dt
    elif objective == "min-bound":
        settings["rate_floor"] = rate_floor
        _, b, dt = probs.solve("min-bound", opts)
        a = raise_a(b)
        settings["solve_time"] = dt
    else:
        a_hi, b_hi, _ = probs.solve("max-rate", opts)
        r_hi = _rate_c(a_hi, b_hi, c1, c2)
        probs.floor.value = rate_floor
        _, b0, _ = probs.solve("min-bound", opts)
        r_lo = _rate_c(raise_a(b0), b0, c1, c2)
        sweep = []
        floors = np.linspace(r_lo, r_hi, max(int(points), 2))
        for k, r in enumerate(floors):
            if k == len(floors) - 1:
                # the last floor is the max-rate optimum itself: its solution
                pa, pb = a_hi, b_hi
            else:
                probs.floor.value = float(r)
                _, pb, _ = probs.solve("min-bound", opts)
                pa = raise_a(pb)
            sweep.append({"rate_floor": float(r), "a": pa, "b": pb,
                          "rate": _rate_c(pa, pb, c1, c2),
                          "bound_radius": bound_coeff * pb})
        rates = np.array([p["rate"] for p in sweep])
        bs = np.array([p["b"] for p in sweep])
        span_r = max(rates.max() - rates.min(), 1e-300)
        span_b = max(bs.max() - bs.min(), 1e-300)
        dist = np.hypot((rates.max() - rates) / span_r, (bs - bs.min()) / span_b)
        pick = sweep[int(np.argmin(dist))]
        settings.update({"points": len(sweep), "rate_range": [r_lo, r_hi],
                         "recommended": "nearest to utopia (normalised)"})
        a, b, rate, bound = finish(pick["a"], pick["b"])
        return GainDesign(a, b, objective, _SOLVER, "optimal", rate, bound, sweep, settings)
    a, b, rate, bound = finish(a, b)
    return GainDesign(a, b, objective, _SOLVER, "optimal", rate, bound, settings=settings)


def _rate_c(a: float, b: float, c1: float, c2: float) -> float:
    """Return ``c1 a - c2 / b`` (the rate with precomputed coefficients).

    Parameters
    ----------
    a, b : float
        Gains.
    c1, c2 : float
        ``lambda / (2 n S0)`` and ``n / (m sigma)``.

    Returns
    -------
    float
    """
    return c1 * a - c2 / b if b > 0 else -math.inf


# ---------------------------------------------------------------------------
# the report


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
        from bearingcert.analysis.rigidity import analyze_rigidity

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
        A precomputed :func:`bearingcert.analysis.rigidity.analyze_rigidity` report.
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
    from bearingcert.analysis.intervals import sup_norm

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
    rate = _rate_c(a, b, c1, c2) if lam > 0 else -math.inf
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
