"""Bearing rigidity of a leader-follower formation: uniqueness (Lemma 1) and rank test.

The public entry point is :func:`analyze_rigidity` (a loaded
:class:`~bearingcert.model.Formation`); :func:`rigidity_from_graph` does the
same for a :class:`networkx.Graph` with positions, and
:func:`analyze_targets` for plain arrays.

The verdict on uniqueness (Lemma 1: the targets are fixed by the leaders
and the bearings iff ``lambda_min(B_ff) > 0``) is a proof either way:

* unique: a proven lower bound ``> 0`` (:mod:`bearingcert.rigidity.verified`:
  exact LDL^T for ``p n_f <= EXACT_MAX``, Rump's verified Cholesky test up to
  ``VERIFIED_MAX``), attempted whenever the float ``lambda_min`` is positive,
  however small; or, for small formations, the exact rank of ``B_ff``
  (:mod:`bearingcert.rigidity.singular`) followed by an exact bound search;
* not unique: a null vector with ``B_ff v = 0`` verified exactly — the exact
  null space over ``QQ`` or the targets' algebraic field (``p n_f <=
  EXACT_NULL_MAX``), or, beyond, structural or rounded float null vectors
  verified in rational arithmetic (rational targets);
* inconclusive: neither proof succeeded. A float ``lambda_min <= null_rtol
  ||B_ff||`` (``||B_ff||`` bounded by the largest absolute row sum) is then
  reported as numerical evidence (``unique_numerical``, free followers and
  suggested edges), never as the verdict."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.errors import NumericalApproximationWarning, SpecError
from bearingcert.rigidity.eigen import (
    NULL_RTOL,
    null_space,
    rigidity_rank,
    schur_rank,
    smallest_eigenpairs,
)
from bearingcert.graph import coincident_edges
from bearingcert.rigidity.laplacian import (
    DENSE_MAX,
    bearing_laplacian,
    follower_block,
    follower_ordering,
    laplacian_row_bound,
)
from bearingcert.rigidity.singular import SingularityProof, prove_singular
from bearingcert.rigidity.suggestions import free_followers, suggest_edges, suggest_leaders
from bearingcert.rigidity.verified import LowerBound, exact_bound_search, lower_bound_lambda_min
from bearingcert.types import FloatArray, IntArray, RobotId

if TYPE_CHECKING:
    from bearingcert.model.loader import FormationLike

__all__ = ['RigidityReport', 'analyze_targets', 'analyze_rigidity', 'rigidity_from_graph']


@dataclass(frozen=True)
class RigidityReport:
    """Bearing-rigidity analysis of a formation.

    Attributes
    ----------
    name : str
        Formation name.
    n, m, dimension : int
        Robots, edges, p.
    leaders, followers : list
        Spec ids.
    lambda_min : float
        Float ``lambda_min(B_ff)``.
    lambda_min_method : str
        How it was computed.
    lambda_min_residual : float
        ``||B_ff v - lambda v||`` of the computed pair (an error estimate).
    lambda_min_lower_bound : float or None
        A proven lower bound, or None.
    bound_method : str
        How the bound was proven, or why there is none.
    unique : bool or None
        Lemma 1 verdict: True (nonsingular, proven), False (singular, proven by an
        exactly verified null vector), None (inconclusive: neither proven).
    unique_numerical : bool
        The float verdict ``lambda_min > null_tolerance`` (not proven).
    null_tolerance : float
        ``NULL_RTOL * ||B_ff||``.
    null_dimension : int
        The nullity of ``B_ff``: exact when ``null_dimension_exact``; otherwise
        the number of float eigenvalues at or below the tolerance (computed
        only when ``B_ff`` is numerically singular).
    null_dimension_exact : bool
        True when ``null_dimension`` was computed in exact arithmetic.
    singularity : SingularityProof or None
        The attempt to decide the null space exactly (None when not attempted).
    infinitesimally_bearing_rigid : bool
        ``rigidity_rank == expected_rank``.
    rigidity_rank, expected_rank : int
        Rank of ``R_B`` and ``p n - p - 1``.
    rank_method : str
        How the rank was computed.
    free_followers : list of dict
        Followers that can move (id, directions): from the exact null space
        when it was computed (``null_dimension_exact``), otherwise from the
        float one (numerical evidence) when ``B_ff`` is numerically singular.
    suggested_edges : list of dict
        Edges (spec ids) whose addition makes ``B_ff`` nonsingular, with the resulting
        ``lambda_min``; empty when ``leader_suggestion`` says no edge can.
    suggestions_complete : bool
        True when the suggested edges suffice.
    leader_suggestion : dict or None
        With fewer than two leaders at distinct targets, ``B_ff`` is singular for
        every graph: why, and which robot(s) to make leaders
        (:func:`~bearingcert.rigidity.suggestions.suggest_leaders`); None otherwise.
    bound : LowerBound or None
        The full record of the rigorous bound attempt.
    """

    name: str
    n: int
    m: int
    dimension: int
    leaders: list[RobotId]
    followers: list[RobotId]
    lambda_min: float
    lambda_min_method: str
    lambda_min_residual: float
    lambda_min_lower_bound: float | None
    bound_method: str
    unique: bool | None
    unique_numerical: bool
    null_tolerance: float
    null_dimension: int
    infinitesimally_bearing_rigid: bool
    rigidity_rank: int
    expected_rank: int
    rank_method: str
    free_followers: list[dict[str, Any]] = field(default_factory=list)
    suggested_edges: list[dict[str, Any]] = field(default_factory=list)
    suggestions_complete: bool = True
    bound: LowerBound | None = None
    null_dimension_exact: bool = False
    singularity: SingularityProof | None = None
    leader_suggestion: dict[str, Any] | None = None

    @property
    def status(self) -> str:
        """``"unique"``, ``"not unique"`` or ``"inconclusive"``."""
        return {True: "unique", False: "not unique", None: "inconclusive"}[self.unique]

    @property
    def exit_code(self) -> int:
        """0 unique, 1 not unique, 3 inconclusive."""
        return {True: 0, False: 1, None: 3}[self.unique]

    @property
    def singularity_method(self) -> str:
        """How singularity was proven, or why it was not."""
        if self.singularity is None:
            return "not attempted"
        return self.singularity.description

    @property
    def method(self) -> str:
        """The proof behind the verdict, in one line (which proof, or why none)."""
        if self.unique is True:
            return f"rigorous lower bound: {self.bound_method}"
        if self.unique is False:
            return f"exact null vector: {self.singularity_method}"
        numerical = ("numerically singular" if not self.unique_numerical
                     else "numerically nonsingular")
        return (f"inconclusive: float lambda_min = {self.lambda_min:.6g} ({numerical}: "
                f"tolerance {self.null_tolerance:.3g}; residual {self.lambda_min_residual:.1e}; "
                f"{self.lambda_min_method}), but no rigorous bound ({self.bound_method}) and "
                f"no exact null vector ({self.singularity_method})")

    @property
    def reason(self) -> str:
        """The verdict with its proof, in one sentence (for summaries)."""
        if self.unique is True:
            return f"lambda_min(B_ff) >= {self.lambda_min_lower_bound:.6g} > 0, proven"
        if self.unique is False:
            dim = (f"nullity {self.null_dimension}" if self.null_dimension_exact
                   else f"nullity >= {self.singularity.dimension}")
            text = f"B_ff is singular ({dim}), proven by exactly verified null vectors"
            if self.leader_suggestion is not None:
                text += f"; {self.leader_suggestion['summary']}"
            return text
        if not self.unique_numerical:
            return (f"numerically singular (lambda_min <= {self.null_tolerance:.3g}) "
                    "but no exactly verified null vector, and no rigorous lower bound")
        return "no rigorous lower bound and no exactly verified null vector"

    def to_dict(self) -> dict[str, Any]:
        """Return the report as JSON-ready data (the keys of ``bearingcert rigidity --json``).

        Returns
        -------
        dict
        """
        return {
            "name": self.name, "n": self.n, "m": self.m, "dimension": self.dimension,
            "leaders": list(self.leaders), "followers": list(self.followers),
            "lambda_min": self.lambda_min,
            "lambda_min_lower_bound": self.lambda_min_lower_bound,
            "method": self.method, "unique": self.unique,
            "infinitesimally_bearing_rigid": self.infinitesimally_bearing_rigid,
            "free_followers": [dict(f) for f in self.free_followers],
            "suggested_edges": [dict(s) for s in self.suggested_edges],
            "status": self.status, "exit_code": self.exit_code,
            "lambda_min_method": self.lambda_min_method,
            "lambda_min_residual": self.lambda_min_residual,
            "bound_method": self.bound_method,
            "bound": None if self.bound is None else self.bound.to_dict(),
            "unique_numerical": self.unique_numerical,
            "null_tolerance": self.null_tolerance, "null_dimension": self.null_dimension,
            "rigidity_rank": self.rigidity_rank, "expected_rank": self.expected_rank,
            "rank_method": self.rank_method,
            "suggestions_complete": self.suggestions_complete,
            "leader_suggestion": (None if self.leader_suggestion is None
                                  else dict(self.leader_suggestion)),
            "null_dimension_exact": self.null_dimension_exact,
            "singularity_method": self.singularity_method,
            "singularity": None if self.singularity is None else self.singularity.to_dict(),
        }

    def __repr__(self) -> str:
        """One line: name, verdict with its proof, sizes."""
        name = self.name if len(self.name) <= 80 else self.name[:77] + "..."
        bound = ("n/a" if self.lambda_min_lower_bound is None
                 else f"{self.lambda_min_lower_bound:.6g}")
        return (f"RigidityReport({name!r}, {self.status}, lambda_min={self.lambda_min:.6g}, "
                f"proven lower bound={bound}, n={self.n}, m={self.m}, "
                f"null_dimension={self.null_dimension})")

    def _repr_html_(self) -> str:
        """A small table for notebooks: the verdict, lambda_min and its bound, the rank."""
        import html

        colour = {"unique": "#1a7f37", "not unique": "#cf222e"}.get(self.status, "#57606a")
        rows = [("lambda_min(B_ff)", f"{self.lambda_min:.6g} (float)"),
                ("proven lower bound", "none" if self.lambda_min_lower_bound is None
                 else f"{self.lambda_min_lower_bound:.6g}"),
                ("reason", self.reason), ("null dimension", str(self.null_dimension)),
                ("bearing rigidity rank", f"{self.rigidity_rank} of {self.expected_rank}")]
        if self.free_followers:
            rows.append(("free followers", ", ".join(str(f.get("id")) for f in
                                                     self.free_followers[:20])))
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in rows)
        return (f"<div class='bearingcert-rigidity'><b>Rigidity of {html.escape(self.name)}: "
                f"<span style='color:{colour}'>{html.escape(self.status.upper())}</span></b>"
                f"<table>{body}</table></div>")


def analyze_targets(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    *,
    ids: Iterable[RobotId] | None = None,
    name: str = "formation",
    targets_exact: Any = None,
    rigorous: bool = True,
    null_rtol: float = NULL_RTOL,
    suggest: bool = True,
    exact_max: int | None = None,
    verified_max: int | None = None,
    verified_sparse_max: int | None = None,
    exact_null_max: int | None = None,
    target_error: Any = None,
) -> RigidityReport:
    """Analyse plain arrays: targets (leaders first), edges, number of leaders.

    The verdict is proven either way or is inconclusive (module docstring):
    a rigorous lower bound is attempted whenever the float ``lambda_min`` is
    positive; when it fails, the null space is decided exactly (small
    formations) or candidate null vectors are verified exactly (larger ones).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Target positions, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as internal (tail, head) indices.
    n_leaders : int
        Number of leaders.
    ids : iterable, optional
        Ids reported for the robots (default ``0 .. n-1``).
    name : str
        Name reported.
    targets_exact : sympy.Matrix or callable, optional
        Exact targets for the proofs; the floats are exact data if omitted. A
        zero-argument callable returning them is called only when a proof
        needs them (large formations beyond the proofs' limits never do).
    rigorous : bool
        Attempt the proofs. Without them the verdict is inconclusive (the
        float evidence is still reported). Warns
        :class:`NumericalApproximationWarning` when the size is beyond the
        verified method.
    null_rtol : float
        Relative tolerance of the *numerical* singularity test (evidence only).
    suggest : bool
        Suggest edges when ``B_ff`` is (numerically) singular, or, with fewer
        than two leaders at distinct targets (which no edge can fix), a leader.
    exact_max, verified_max, verified_sparse_max : int, optional
        Size limits ``p n_f`` of the exact, verified (dense) and verified
        (sparse Cholesky) lower bounds (default
        :data:`~bearingcert.rigidity.verified.EXACT_MAX`,
        :data:`~bearingcert.rigidity.verified.VERIFIED_MAX`,
        :data:`~bearingcert.rigidity.verified.VERIFIED_SPARSE_MAX`).
    exact_null_max : int, optional
        Size limit of the exact null space (default
        :data:`~bearingcert.rigidity.singular.EXACT_NULL_MAX`).
    target_error : ndarray or callable, optional
        A proven bound per robot on the float targets' distance from the exact
        ones (or a zero-argument callable returning it, or None when unknown),
        used by the sparse verified bound instead of enclosing ``targets_exact``.

    Returns
    -------
    RigidityReport

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    >>> r = analyze_targets(x, e, 2)
    >>> r.unique, round(r.lambda_min, 6), r.exit_code
    (True, 0.292893, 0)
    >>> r = analyze_targets(x, e[:4], 2)   # the 4-cycle: follower pair slides up
    >>> r.status, r.null_dimension, r.method.split(":")[0]
    ('not unique', 1, 'exact null vector')
    """
    from bearingcert.rigidity import singular as _singular
    from bearingcert.rigidity import verified as _verified

    exact_max = _verified.EXACT_MAX if exact_max is None else int(exact_max)
    verified_max = _verified.VERIFIED_MAX if verified_max is None else int(verified_max)
    verified_sparse_max = (_verified.VERIFIED_SPARSE_MAX if verified_sparse_max is None
                           else int(verified_sparse_max))
    exact_null_max = _singular.EXACT_NULL_MAX if exact_null_max is None else int(exact_null_max)
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    ids = tuple(range(n)) if ids is None else tuple(ids)
    exact_source = targets_exact

    def exact() -> Any:
        nonlocal exact_source
        if callable(exact_source):
            exact_source = exact_source()
        return exact_source

    B = bearing_laplacian(x, edges, sparse=True)
    Bff = follower_block(B, n_leaders, p)
    N = Bff.shape[0]
    norm = laplacian_row_bound(Bff)
    tol = null_rtol * norm
    ordering = follower_ordering(x, edges, n_leaders) if N > DENSE_MAX else None
    eig = smallest_eigenpairs(Bff, 1, ordering=ordering)
    lam = eig.value
    numerically_singular = not lam > tol
    basis: FloatArray | None = None
    bound: LowerBound | None = None
    proof: SingularityProof | None = None
    if not rigorous:
        bound_method = "not attempted (rigorous=False)"
    else:
        # 1. nonsingular? a rigorous lower bound, however small the float value
        if lam > 0:
            sparse = verified_max < N <= verified_sparse_max
            rho = None
            if sparse:
                rho = target_error() if callable(target_error) else target_error
            # the exact targets are formed only where a proof reads them
            needs_exact = N <= verified_max or (sparse and rho is None)
            fill = (eig.factor.fill_ordering if sparse and eig.factor is not None
                    else ordering)
            bound = lower_bound_lambda_min(x, edges, n_leaders, lam,
                                           targets_exact=exact() if needs_exact else None,
                                           B_ff=Bff, exact_max=exact_max,
                                           verified_max=verified_max,
                                           verified_sparse_max=verified_sparse_max,
                                           ordering=fill, target_error=rho)
            bound_method = bound.description
            if bound.method == "none":
                warnings.warn(
                    f"{name}: no rigorous bound on lambda_min(B_ff) for p n_f = {N}; "
                    f"the float value {lam:.6g} is an estimate (residual {eig.residuals[0]:.1e})",
                    NumericalApproximationWarning, stacklevel=3,
                )
        else:
            bound_method = f"not attempted: float lambda_min = {lam:.3g} is not positive"
        # 2. not proven: decide the null space exactly (small) or verify null vectors
        if bound is None or not bound.proven:
            if numerically_singular:
                basis, _ = null_space(Bff, tol, ordering=ordering)
            if N <= exact_null_max or basis is not None:
                proof = prove_singular(x, edges, n_leaders, targets_exact=exact(),
                                       float_basis=basis, exact_max=exact_null_max, ids=ids)
            if proof is not None and proof.singular is False:
                # the exact rank proved nonsingularity: the exact LDL^T (same size) bounds it
                bound = exact_bound_search(x, edges, n_leaders, norm, lam,
                                           targets_exact=exact())
                bound_method = bound.description
    lower = bound.value if bound is not None and bound.proven else None
    if lower is not None and lower > 0:
        unique: bool | None = True
    elif proof is not None and proof.singular is True:
        unique = False
    else:
        unique = None
    free: list[dict[str, Any]] = []
    suggested: list[dict[str, Any]] = []
    complete = True
    null_dim = 0
    null_exact = False
    if proof is not None and proof.singular is not None and proof.dimension_exact:
        null_dim, null_exact = int(proof.dimension), True
    leaders = suggest_leaders(x, edges, n_leaders, ids) if suggest else None
    if (unique is False or (unique is None and numerically_singular)) and basis is None:
        basis, _ = null_space(Bff, tol, ordering=ordering)
    if unique is False or (unique is None and numerically_singular):
        if unique is False and proof.dimension_exact:
            vecs = proof.vectors
        else:
            vecs = basis
            null_dim = basis.shape[1]
        free = free_followers(vecs, n_leaders, p, ids)
        if leaders is not None:
            complete = False  # no edge can fix it: the report says which robot should lead
        elif suggest and free:
            small = N <= DENSE_MAX
            suggested, complete = suggest_edges(
                x, edges, n_leaders, [f["index"] for f in free], ids, null_rtol,
                max_candidates=40 if small else 8, max_added=12 if small else 3)
    # with B_ff nonsingular, rank B follows from a p n_l x p n_l Schur complement that
    # reuses the factorisation of B_ff (no second factorisation of the whole B)
    schur = (schur_rank(B, n_leaders, p, eig.factor, leader_positions=x[:n_leaders])
             if eig.factor is not None and not numerically_singular else None)
    rank, rank_method = schur if schur is not None else rigidity_rank(x, edges)
    expected = p * n - p - 1
    return RigidityReport(
        name=name, n=n, m=int(edges.shape[0]), dimension=p,
        leaders=list(ids[:n_leaders]), followers=list(ids[n_leaders:]),
        lambda_min=lam, lambda_min_method=eig.method,
        lambda_min_residual=float(eig.residuals[0]),
        lambda_min_lower_bound=lower, bound_method=bound_method, unique=unique,
        unique_numerical=not numerically_singular, null_tolerance=tol, null_dimension=null_dim,
        infinitesimally_bearing_rigid=rank == expected, rigidity_rank=rank,
        expected_rank=expected, rank_method=rank_method, free_followers=free,
        suggested_edges=suggested, suggestions_complete=complete, bound=bound,
        null_dimension_exact=null_exact, singularity=proof, leader_suggestion=leaders,
    )


def analyze_rigidity(formation: FormationLike, *, rigorous: bool = True) -> RigidityReport:
    """Analyse a formation: ``lambda_min(B_ff)``, a rigorous bound, uniqueness, rank test.

    Parameters
    ----------
    formation : Formation or str or path-like
        A loaded formation (:func:`bearingcert.load_formation`), a shipped
        formation's name or a spec file's path (:func:`bearingcert.model.as_formation`).
    rigorous : bool
        Prove a lower bound on ``lambda_min(B_ff)`` (exact or verified
        floating point, by size); without it the verdict can only be
        "not unique" or "inconclusive".

    Returns
    -------
    RigidityReport

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> r = analyze_rigidity(load_formation("paper-case1"))
    >>> r.unique, round(r.lambda_min, 3), r.lambda_min_lower_bound <= r.lambda_min
    (True, 0.102, True)
    """
    from bearingcert.model.loader import as_formation  # the spec layer imports rigidity lazily

    formation = as_formation(formation)
    return analyze_targets(
        formation.targets, formation.edges, formation.n_leaders, ids=formation.ids,
        name=formation.name, targets_exact=lambda: formation.targets_exact, rigorous=rigorous,
        target_error=formation.float_target_error,
    )


def rigidity_from_graph(
    graph,
    positions: Mapping[Any, Any] | FloatArray,
    leaders: Iterable[Any],
    dimension: int | None = None,
    rigorous: bool = True,
) -> RigidityReport:
    """Analyse a :class:`networkx.Graph` with target positions and a set of leaders.

    Parameters
    ----------
    graph : networkx.Graph
        Undirected sensing graph; node labels are the reported ids.
    positions : dict or ndarray
        Node -> coordinates, or an ``(n, p)`` array in ``graph.nodes`` order.
    leaders : iterable
        Leader nodes.
    dimension : int, optional
        p; inferred from the positions when omitted.
    rigorous : bool
        As in :func:`analyze_rigidity`.

    Returns
    -------
    RigidityReport

    Raises
    ------
    SpecError
        For unknown leaders, no follower, wrong coordinates, or an edge whose
        ends share a position.

    Examples
    --------
    >>> import networkx as nx
    >>> G = nx.Graph([("a", "b"), ("b", "c"), ("c", "d"), ("d", "a"), ("a", "c"), ("b", "d")])
    >>> pos = {"a": (0, 0), "b": (1, 0), "c": (1, 1), "d": (0, 1)}
    >>> r = rigidity_from_graph(G, pos, ["a", "b"])
    >>> r.leaders, r.followers, r.unique
    (['a', 'b'], ['c', 'd'], True)
    """
    nodes = list(graph.nodes)
    index = {v: k for k, v in enumerate(nodes)}
    if isinstance(positions, Mapping):
        missing = [v for v in nodes if v not in positions]
        if missing:
            raise SpecError(f"no position for node {missing[0]!r}", field="positions")
        X = np.array([np.asarray(positions[v], dtype=float) for v in nodes])
    else:
        X = np.asarray(positions, dtype=float)
        if X.shape[0] != len(nodes):
            raise SpecError(f"{X.shape[0]} positions for {len(nodes)} nodes", field="positions")
    if X.ndim != 2 or X.shape[1] not in (2, 3) or (dimension is not None and X.shape[1] != dimension):
        raise SpecError(f"positions must be an (n, {dimension or '2 or 3'}) array, got shape {X.shape}",
                        field="positions")
    if not np.all(np.isfinite(X)):
        raise SpecError("positions must be finite", field="positions")
    lead = list(dict.fromkeys(leaders))
    for v in lead:
        if v not in index:
            raise SpecError(f"unknown leader node {v!r}", field="leaders")
    if not lead:
        raise SpecError("no leader", field="leaders")
    lset = set(lead)
    order = lead + [v for v in nodes if v not in lset]
    if len(order) == len(lead):
        raise SpecError("no follower: every node is a leader", field="leaders")
    new = {v: k for k, v in enumerate(order)}
    targets = X[[index[v] for v in order]]
    edges = np.array([(new[u], new[v]) for u, v in graph.edges() if u != v], dtype=np.int64).reshape(-1, 2)
    if edges.size:
        bad = coincident_edges(targets, edges)
        if bad.size:
            u, v = order[edges[bad[0], 0]], order[edges[bad[0], 1]]
            raise SpecError(f"nodes {u!r} and {v!r} share a position: bearing undefined",
                            field="graph.edges")
    name = str(graph.graph.get("name") or "graph")
    return analyze_targets(targets, edges, len(lead), ids=order, name=name, rigorous=rigorous)
