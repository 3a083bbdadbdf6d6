"""Sensing-topology design: choose edges that maximise ``lambda_min(B_ff)``.

Each candidate pair ``k = (i, j)`` contributes a constant PSD matrix
``B_ff^(k)`` (its projection ``P_k = I - z_k z_k^T`` placed on the follower
blocks of i and j), and ``B_ff = sum_k w_k B_ff^(k)`` is linear in edge
weights ``w``. Choosing at most ``budget`` edges to maximise the smallest
eigenvalue is a combinatorial problem; its convex relaxation

    maximise t  s.t.  sum_k w_k B_ff^(k) - t I  PSD,  sum_k w_k <= budget,  0 <= w <= 1

is a small SDP (cvxpy + Clarabel) whose optimum ``t*`` is an upper bound on
every choice's ``lambda_min``. The weights are rounded (largest first) and
improved by single swaps; the result reports the relaxation's bound, so the
gap to optimality is visible. Leader–leader pairs do not enter ``B_ff`` and
are never candidates; the spec's existing leader–leader edges are kept.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.errors import SolverError, SpecError
from bearingcert.rigidity.laplacian import edge_contributions
from bearingcert.model.formation import Formation
from bearingcert.model.loader import FormationLike, as_formation, formation_from_dict
from bearingcert.types import FloatArray, IntArray, RobotId

__all__ = [
    "TopologyDesign",
    "candidate_pairs",
    "edge_contributions",
    "design_topology",
    "exhaustive_topology",
]

#: Largest follower-block dimension ``p n_f`` for the SDP relaxation.
SDP_MAX_DIMENSION = 300
#: An eigenvalue below this times the largest eigenvalue of all candidates' sum is "0"
#: for the rounding's repair (a numerical threshold; uniqueness is proven separately).
SINGULAR_RTOL = 1e-9


def candidate_pairs(positions: FloatArray, n_leaders: int, radius: float | None = None) -> IntArray:
    """Return the pairs ``(i, j)``, ``i < j``, with a follower, closer than ``radius``.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Target positions, leaders first.
    n_leaders : int
        Number of leaders.
    radius : float, optional
        Sensing range; all pairs when None.

    Returns
    -------
    ndarray, shape (N, 2)

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.]])
    >>> candidate_pairs(x, 2).tolist()
    [[0, 2], [1, 2]]
    >>> candidate_pairs(x, 2, radius=1.2).tolist()
    [[1, 2]]
    """
    x = np.asarray(positions, dtype=float)
    n = x.shape[0]
    i, j = np.triu_indices(n, k=1)
    keep = j >= n_leaders  # at least one follower (j > i)
    if radius is not None:
        keep &= np.linalg.norm(x[j] - x[i], axis=1) < radius
    return np.stack([i[keep], j[keep]], axis=1).astype(np.int64)


def _lambda_min(M: FloatArray) -> float:
    return float(np.linalg.eigvalsh(M)[0])


@dataclass(frozen=True)
class TopologyDesign:
    """A designed sensing topology.

    Attributes
    ----------
    edges : list of (id, id)
        The chosen edges, by spec id (existing leader–leader edges included).
    lambda_min : float
        ``lambda_min(B_ff)`` of the chosen graph (dense ``eigvalsh``).
    relaxation_bound : float
        The SDP optimum ``t*``: no choice of ``budget`` edges does better.
    budget : int
        The number of follower-incident edges allowed.
    candidates : int
        Number of candidate pairs.
    baseline_lambda_min : float
        ``lambda_min(B_ff)`` of the spec's own graph.
    baseline_m, m : int
        Edge counts of the spec's graph and of the design.
    kappa1, baseline_kappa1 : float
        Condition (8)'s threshold for the design and for the spec (a-priori sigma).
    kappa2, baseline_kappa2 : float
        Condition (18)'s threshold (moving leaders), likewise.
    moving_leaders : bool
        The leaders move: condition (18) and ``kappa2`` apply, not (8).
    status : str
        Uniqueness of the designed graph (Lemma 1), proven either way:
        ``unique``, ``not unique`` or ``inconclusive``.
    status_reason : str
        The proof, in one sentence.
    method : str
        How the design was found.
    settings : dict
        Solver, radius, swaps.
    formation : Formation
        The spec with the designed edges.
    """

    edges: list[tuple[RobotId, RobotId]]
    lambda_min: float
    relaxation_bound: float
    budget: int
    candidates: int
    baseline_lambda_min: float
    baseline_m: int
    m: int
    kappa1: float
    baseline_kappa1: float
    method: str
    settings: dict[str, Any] = field(default_factory=dict)
    formation: Formation | None = field(default=None, repr=False, compare=False)
    kappa2: float = math.nan
    baseline_kappa2: float = math.nan
    moving_leaders: bool = False
    status: str = "inconclusive"
    status_reason: str = "not analysed"

    @property
    def unique(self) -> bool | None:
        """True proven unique, False proven singular, None undecided."""
        return {"unique": True, "not unique": False}.get(self.status)

    @property
    def kappa_name(self) -> str:
        """``kappa2`` for moving leaders (condition (18)), else ``kappa1`` (condition (8))."""
        return "kappa2" if self.moving_leaders else "kappa1"

    @property
    def kappa(self) -> float:
        """The applicable threshold of the design."""
        return self.kappa2 if self.moving_leaders else self.kappa1

    @property
    def baseline_kappa(self) -> float:
        """The applicable threshold of the spec's own graph."""
        return self.baseline_kappa2 if self.moving_leaders else self.baseline_kappa1

    def to_dict(self) -> dict[str, Any]:
        """Return the design as JSON-ready data.

        Returns
        -------
        dict
        """
        return {
            "edges": [list(e) for e in self.edges], "m": self.m, "budget": self.budget,
            "candidates": self.candidates, "lambda_min": self.lambda_min,
            "relaxation_bound": self.relaxation_bound,
            "optimality_gap": self.relaxation_bound - self.lambda_min,
            "baseline_lambda_min": self.baseline_lambda_min, "baseline_m": self.baseline_m,
            "kappa1": self.kappa1, "baseline_kappa1": self.baseline_kappa1,
            "kappa2": self.kappa2, "baseline_kappa2": self.baseline_kappa2,
            "moving_leaders": self.moving_leaders, "kappa_applicable": self.kappa_name,
            "status": self.status, "status_reason": self.status_reason,
            "method": self.method, "settings": self.settings,
        }


def _relaxation(contrib: FloatArray, budget: int) -> tuple[FloatArray, float, str]:
    import cvxpy as cp

    N, d, _ = contrib.shape
    w = cp.Variable(N)
    t = cp.Variable()
    flat = contrib.reshape(N, d * d)
    M = cp.reshape(flat.T @ w, (d, d), order="C")
    constraints = [(M + M.T) / 2 - t * np.eye(d) >> 0, cp.sum(w) <= budget, w >= 0, w <= 1]
    problem = cp.Problem(cp.Maximize(t), constraints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's reshape-order notices are not ours to act on
        problem.solve(solver=cp.CLARABEL)
    if problem.status != cp.OPTIMAL:
        raise SolverError(str(problem.status), "CLARABEL")
    return np.clip(np.asarray(w.value).ravel(), 0.0, 1.0), float(t.value), str(problem.status)


def _score(eigs: FloatArray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """``(nullity, the smallest eigenvalue above the null ones)`` of each spectrum (ascending).

    The swap search minimises the nullity first, so a singular rounding is repaired
    before ``lambda_min`` is improved; for a nonsingular graph it is ``(0, lambda_min)``.
    """
    eigs = np.atleast_2d(eigs)
    null = np.sum(eigs <= tol, axis=-1)
    nxt = np.take_along_axis(eigs, np.minimum(null, eigs.shape[-1] - 1)[:, None], axis=-1)[:, 0]
    return null, nxt


def _round_and_swap(contrib: FloatArray, weights: FloatArray, budget: int,
                    max_swaps: int) -> tuple[FloatArray, float, int]:
    N = contrib.shape[0]
    chosen = np.zeros(N, dtype=bool)
    chosen[np.argsort(-weights, kind="stable")[:budget]] = True
    M = contrib[chosen].sum(axis=0)
    # numerically singular: below this (relative to the largest possible spectrum) is "0"
    tol = SINGULAR_RTOL * max(float(np.linalg.eigvalsh(contrib.sum(axis=0))[-1]), 1.0)
    eigs = np.linalg.eigvalsh(M)
    nulls, values = _score(eigs, tol)
    null, best = int(nulls[0]), float(values[0])
    swaps = 0
    improved = True
    while improved and swaps < max_swaps:
        improved = False
        for out_k in np.flatnonzero(chosen):
            base = M - contrib[out_k]
            outside = np.flatnonzero(~chosen)
            if outside.size == 0:
                break
            nulls, values = _score(np.linalg.eigvalsh(base[None] + contrib[outside]), tol)
            order = np.lexsort((-values, nulls))  # fewest null directions, then largest value
            k = int(order[0])
            if nulls[k] < null or (nulls[k] == null and values[k] > best * (1 + 1e-9) + 1e-14):
                chosen[out_k], chosen[outside[k]] = False, True
                M, null, best = base + contrib[outside[k]], int(nulls[k]), float(values[k])
                swaps += 1
                improved = True
                break
    return chosen, _lambda_min(M), swaps


def _formation_with_edges(formation: Formation, edges: list[tuple[RobotId, RobotId]],
                          suffix: str) -> Formation:
    data = formation.spec.model_dump(mode="json", exclude_none=True)
    data["edges"] = [list(e) for e in edges]
    data["name"] = f"{formation.name}{suffix}"
    return formation_from_dict(data, source=f"{formation.source} (designed)")


def _kappas(formation: Formation, lam: float) -> tuple[float, float]:
    from bearingcert.gains import analyze_gains

    if not lam > 0:
        return math.inf, math.inf
    # the paper's kappas need no transient of the spec's start (docs/theory.md 16)
    report = analyze_gains(formation, lambda_min=lam, objective="min-gain", transient=False)
    return float(report.kappa1), float(report.kappa2)


def _uniqueness(formation: Formation) -> tuple[str, str]:
    from bearingcert.rigidity import analyze_rigidity

    report = analyze_rigidity(formation, rigorous=True)
    return report.status, report.reason


def design_topology(
    formation: FormationLike,
    budget: int,
    *,
    radius: float | None = None,
    max_swaps: int = 200,
    suffix: str = "-designed",
) -> TopologyDesign:
    """Choose ``budget`` follower-incident edges that maximise ``lambda_min(B_ff)``.

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation whose targets are kept (its edges are replaced).
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
    budget : int
        Number of edges with at least one follower to choose.
    radius : float, optional
        Sensing range: only pairs closer than this are candidates.
    max_swaps : int
        Limit of improving single swaps after rounding.
    suffix : str
        Appended to the name of the designed formation.

    Returns
    -------
    TopologyDesign

    Raises
    ------
    SpecError
        If the budget exceeds the candidates or the formation is too large
        for the dense SDP relaxation.
    SolverError
        If Clarabel does not solve the relaxation to optimality.

    Examples
    --------
    >>> from bearingcert import load_formation
    >>> d = design_topology(load_formation("paper-case1"), 13, radius=6.5)
    >>> round(d.lambda_min, 3), d.lambda_min <= d.relaxation_bound + 1e-6
    (0.191, True)
    """
    formation = as_formation(formation)
    x, nl, p = formation.targets, formation.n_leaders, formation.dimension
    d = p * formation.n_followers
    if d > SDP_MAX_DIMENSION:
        raise SpecError(f"the SDP relaxation is dense: p*n_f = {d} exceeds {SDP_MAX_DIMENSION}",
                        field="robots", file=formation.source)
    pairs = candidate_pairs(x, nl, radius)
    if not 1 <= budget <= len(pairs):
        raise SpecError(f"budget {budget} must be between 1 and the {len(pairs)} candidate pairs",
                        field="budget", file=formation.source)
    contrib = edge_contributions(x, pairs, nl)
    weights, bound, status = _relaxation(contrib, budget)
    chosen, lam, swaps = _round_and_swap(contrib, weights, budget, max_swaps)
    ids = formation.ids
    keep = [(ids[u], ids[v]) for u, v in formation.edges if u < nl and v < nl]
    edges = keep + [(ids[u], ids[v]) for u, v in pairs[chosen]]
    designed = _formation_with_edges(formation, edges, suffix)
    base = edge_contributions(x, formation.edges, nl).sum(axis=0)
    base_lam = _lambda_min(base)
    k1, k2 = _kappas(designed, lam)
    b1, b2 = _kappas(formation, base_lam)
    status, why = _uniqueness(designed)
    return TopologyDesign(
        edges=edges, lambda_min=lam, relaxation_bound=bound, budget=budget,
        candidates=len(pairs), baseline_lambda_min=base_lam, baseline_m=formation.m,
        m=designed.m, kappa1=k1, baseline_kappa1=b1, kappa2=k2, baseline_kappa2=b2,
        moving_leaders=formation.moving_leaders, status=status, status_reason=why,
        method="SDP relaxation (cvxpy + Clarabel), rounded largest-weight-first, then single "
               "swaps (fewest null directions of B_ff first, then the largest lambda_min: a "
               "singular rounding is repaired); lambda_min by dense eigvalsh, uniqueness "
               "proven by the rigidity analysis",
        settings={"solver": "CLARABEL", "status": status, "radius": radius, "swaps": swaps,
                  "max_swaps": max_swaps},
        formation=designed,
    )


def exhaustive_topology(formation: Formation, budget: int, *, radius: float | None = None,
                        limit: int = 2_000_000) -> tuple[float, list[tuple[RobotId, RobotId]]]:
    """Return the best ``lambda_min(B_ff)`` over all choices of ``budget`` candidates.

    A brute-force reference for :func:`design_topology` on small formations.

    Parameters
    ----------
    formation : Formation
        The formation.
    budget : int
        Number of follower-incident edges.
    radius : float, optional
        Sensing range.
    limit : int
        Refuse when there are more combinations than this.

    Returns
    -------
    best : float
    edges : list of (id, id)
        The follower-incident edges of an optimal choice.

    Examples
    --------
    >>> from bearingcert import load_formation
    >>> best, _ = exhaustive_topology(load_formation("paper-case2"), 10)
    >>> round(best, 4)
    0.134
    """
    x, nl = formation.targets, formation.n_leaders
    pairs = candidate_pairs(x, nl, radius)
    total = math.comb(len(pairs), budget)
    if total > limit:
        raise SpecError(f"{total} combinations exceed the limit {limit}", field="budget",
                        file=formation.source)
    contrib = edge_contributions(x, pairs, nl)
    best, best_combo = -math.inf, ()
    combos = itertools.combinations(range(len(pairs)), budget)
    while True:
        chunk = np.array(list(itertools.islice(combos, 20_000)), dtype=np.int64)
        if chunk.size == 0:
            break
        values = np.linalg.eigvalsh(contrib[chunk].sum(axis=1))[:, 0]
        k = int(np.argmax(values))
        if values[k] > best:
            best, best_combo = float(values[k]), tuple(chunk[k])
    ids = formation.ids
    return best, [(ids[pairs[k][0]], ids[pairs[k][1]]) for k in best_combo]
