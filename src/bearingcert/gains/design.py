"""Recommended gains: small DPP cvxpy problems over the admissible region, solved by Clarabel.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.errors import ArgumentError, SolverError
from bearingcert.gains.region import AdmissibleRegion
from bearingcert.types import Objective

__all__ = ['OBJECTIVES', 'GainDesign', 'design_gains']


#: The design objectives.
OBJECTIVES: tuple[str, ...] = ("max-rate", "min-bound", "min-gain", "pareto")


_SOLVER = "CLARABEL"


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

    With ``rate = c1 a - c2 / b`` and the ultimate-bound radius
    ``bound_coeff * b``. :func:`bearingcert.gains.analyze.analyze_gains`
    passes the a-priori (sharpened) quantities at ``r = ||e(0)||``: ``c1 =
    lambda / Y(r)``, ``c2 = n_f / (m_f sigma(r))`` for fixed leaders; for
    moving leaders Theorem 2's rate ``c2 = 3 n_f / (2 m_f sigma(r))`` and set
    radius ``bound_coeff = 2 m_f sigma(r) vtilde / sqrt(n_f)``:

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
    ArgumentError
        For an unknown ``objective``.
    SolverError
        When Clarabel does not return an optimal status (the design is
        inconclusive; exit code 3).

    Examples
    --------
    >>> from bearingcert.gains.region import admissible_region
    >>> r = admissible_region(10.0, 0.1, (1, 5), (1, 5))
    >>> d = design_gains(r, "max-rate", rate_coeffs=(0.1, 0.5))
    >>> d.status, round(d.a, 4), round(d.b, 4)
    ('optimal', 5.0, 5.0)
    """
    if objective not in OBJECTIVES:
        raise ArgumentError(f"unknown objective {objective!r} (choose from {', '.join(OBJECTIVES)})")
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
        return a, b, rate_at(a, b, c1, c2), bound_coeff * b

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
        r_hi = rate_at(a_hi, b_hi, c1, c2)
        probs.floor.value = rate_floor
        _, b0, _ = probs.solve("min-bound", opts)
        r_lo = rate_at(raise_a(b0), b0, c1, c2)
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
                          "rate": rate_at(pa, pb, c1, c2),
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


def rate_at(a: float, b: float, c1: float, c2: float) -> float:
    """Return ``c1 a - c2 / b`` (the rate with precomputed coefficients).

    Parameters
    ----------
    a, b : float
        Gains.
    c1, c2 : float
        The rate's coefficients (see :func:`design_gains`).

    Returns
    -------
    float
    """
    return c1 * a - c2 / b if b > 0 else -math.inf
