"""Bearing rigidity of a leader-follower formation: uniqueness (Lemma 1) and rank test.

The public entry point is :func:`analyze_rigidity` (a loaded
:class:`~bearingcert.spec.Formation`); :func:`rigidity_from_graph` does the
same for a :class:`networkx.Graph` with positions, and
:func:`analyze_targets` for plain arrays.

The verdict on uniqueness (Lemma 1: the targets are fixed by the leaders
and the bearings iff ``lambda_min(B_ff) > 0``):

* a proven lower bound ``> 0`` (:mod:`bearingcert.analysis.verified`) -> unique;
* a float ``lambda_min <= null_rtol * ||B_ff||`` (with ``||B_ff||`` bounded by
  the largest absolute row sum) -> not unique (numerical, tolerance stated),
  with the free followers and suggested edges;
* anything else -> inconclusive.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from bearingcert.analysis.laplacian import (
    DENSE_MAX,
    bearing_laplacian,
    bearing_rigidity_matrix,
    follower_block,
    follower_ordering,
    laplacian_row_bound,
    nested_dissection_order,
)
from bearingcert.analysis.verified import LowerBound, lower_bound_lambda_min
from bearingcert.datatypes import FloatArray, IntArray, RobotId
from bearingcert.errors import NumericalApproximationWarning, SpecError

__all__ = [
    "NULL_RTOL",
    "RANK_SVD_MAX",
    "EigenResult",
    "RigidityReport",
    "smallest_eigenpairs",
    "lambda_min",
    "null_space",
    "rigidity_rank",
    "free_followers",
    "suggest_edges",
    "analyze_targets",
    "analyze_rigidity",
    "rigidity_from_graph",
]

#: ``lambda_min(B_ff) <= NULL_RTOL * ||B_ff||`` counts as singular (not unique).
NULL_RTOL = 1e-11
#: Largest ``p n`` for which the rank of ``R_B`` is computed by a dense SVD.
RANK_SVD_MAX = 600
_SHIFT_RTOL = 1e-9  # shift-invert uses sigma = -_SHIFT_RTOL * ||A||
_MAX_NULL = 64


@dataclass(frozen=True)
class EigenResult:
    """The smallest eigenpairs of a symmetric PSD matrix and how they were computed.

    Attributes
    ----------
    values : ndarray, shape (k,)
        Ascending eigenvalues.
    vectors : ndarray, shape (N, k)
        Orthonormal eigenvectors.
    method : str
        E.g. ``"dense eigh (LAPACK)"`` or ``"sparse shift-invert eigsh ..."``.
    residuals : ndarray, shape (k,)
        ``||A v - lambda v||`` per pair: some eigenvalue of ``A`` lies within it
        (an error estimate for the smallest one, not a bound on it).
    """

    values: FloatArray
    vectors: FloatArray
    method: str
    residuals: FloatArray

    @property
    def value(self) -> float:
        """The smallest eigenvalue."""
        return float(self.values[0])


def _splu_inverse(A: sps.spmatrix) -> spla.LinearOperator:
    lu = spla.splu(sps.csc_matrix(A), permc_spec="MMD_AT_PLUS_A",
                   options={"SymmetricMode": True}, diag_pivot_thresh=0.0)
    return spla.LinearOperator(A.shape, matvec=lu.solve, dtype=float)


def smallest_eigenpairs(
    A: FloatArray | sps.spmatrix,
    k: int = 1,
    *,
    dense_max: int = DENSE_MAX,
    ordering: IntArray | None = None,
) -> EigenResult:
    """Compute the ``k`` smallest eigenpairs of a symmetric PSD matrix.

    Dense LAPACK ``eigh`` when ``N <= dense_max`` (or when ``A`` is dense);
    otherwise ARPACK ``eigsh`` in shift-invert mode about
    ``sigma = -1e-9 ||A||`` (a negative shift keeps ``A - sigma I``
    nonsingular even when ``A`` is singular), with a sparse LU
    (SuperLU, minimum-degree ordering on ``A + A^T``).

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix, shape (N, N)
        Symmetric positive semidefinite.
    k : int
        Number of pairs (clipped to ``N``).
    dense_max : int
        Size limit of the dense method for sparse input.
    ordering : ndarray, optional
        A symmetric permutation applied before the sparse factorisation
        (e.g. :func:`~bearingcert.analysis.laplacian.follower_ordering`).

    Returns
    -------
    EigenResult

    Examples
    --------
    >>> r = smallest_eigenpairs(np.diag([3.0, 1.0, 2.0]))
    >>> float(r.value), r.method.split(" (")[0]
    (1.0, 'dense eigh')
    """
    N = A.shape[0]
    k = max(1, min(k, N))
    dense = not sps.issparse(A) or N <= dense_max
    if dense:
        M = A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)
        vals, vecs = sla.eigh(M, subset_by_index=[0, k - 1])
        method = f"dense eigh (LAPACK syevr), N = {N}"
    else:
        A = sps.csr_matrix(A)
        if k >= N - 1:
            return smallest_eigenpairs(A.toarray(), k)
        Ap = A if ordering is None else A[ordering][:, ordering].tocsr()
        sigma = -_SHIFT_RTOL * laplacian_row_bound(A)
        shifted = (Ap - sigma * sps.identity(N, format="csr")).tocsc()
        OPinv = _splu_inverse(shifted)
        ncv = min(N - 1, max(2 * k + 2, 8))
        # a fixed, seeded start vector makes the result reproducible run to run
        v0 = np.random.default_rng(0).standard_normal(N)
        vals, vp = spla.eigsh(Ap, k=k, sigma=sigma, which="LM", OPinv=OPinv, tol=0, ncv=ncv,
                              v0=v0)
        if ordering is None:
            vecs = vp
        else:
            vecs = np.empty_like(vp)
            vecs[ordering] = vp
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        pre = "nested-dissection pre-ordering, " if ordering is not None else ""
        method = (f"sparse shift-invert eigsh (ARPACK, ncv = {ncv}, tol = machine precision, "
                  "seeded start vector, "
                  f"sigma = {sigma:.3g}, SuperLU with "
                  f"{pre}MMD ordering), N = {N}, nnz = {A.nnz}")
    res = np.linalg.norm(A @ vecs - vecs * vals[None, :], axis=0)
    return EigenResult(np.asarray(vals, dtype=float), np.asarray(vecs), method, res)


def lambda_min(
    A: FloatArray | sps.spmatrix, *, dense_max: int = DENSE_MAX, ordering: IntArray | None = None
) -> tuple[float, str]:
    """Return ``lambda_min`` of a symmetric PSD matrix and the method used.

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix
        Symmetric positive semidefinite, e.g. ``B_ff``.
    dense_max : int
        Dense ``eigh`` up to this size, sparse shift-invert beyond.
    ordering : ndarray, optional
        Symmetric pre-ordering for the sparse factorisation.

    Returns
    -------
    value : float
    method : str

    Examples
    --------
    >>> lambda_min(np.array([[2.0, -1.0], [-1.0, 2.0]]))[0]
    1.0
    """
    r = smallest_eigenpairs(A, 1, dense_max=dense_max, ordering=ordering)
    return r.value, r.method


def null_space(
    A: FloatArray | sps.spmatrix,
    tol: float,
    *,
    dense_max: int = DENSE_MAX,
    ordering: IntArray | None = None,
) -> tuple[FloatArray, str]:
    """Eigenvectors of ``A`` with eigenvalue ``<= tol`` (a numerical null space).

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix
        Symmetric positive semidefinite.
    tol : float
        Eigenvalue threshold.
    dense_max : int
        Dense up to this size.
    ordering : ndarray, optional
        Symmetric pre-ordering for the sparse factorisation.

    Returns
    -------
    basis : ndarray, shape (N, d)
        Orthonormal basis (``d`` may be 0); at most 64 columns for sparse input.
    method : str

    Examples
    --------
    >>> V, _ = null_space(np.diag([0.0, 1.0]), 1e-9)
    >>> V.ravel().tolist()
    [1.0, 0.0]
    """
    N = A.shape[0]
    if not sps.issparse(A) or N <= dense_max:
        M = A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)
        vals, vecs = np.linalg.eigh(M)
        return vecs[:, vals <= tol], f"dense eigh, eigenvalues <= {tol:.3g}"
    k = 8
    while True:
        r = smallest_eigenpairs(A, k, dense_max=dense_max, ordering=ordering)
        d = int(np.sum(r.values <= tol))
        if d < k or k >= min(_MAX_NULL, N - 2):
            note = "" if d < k else f" (truncated at {k})"
            return r.vectors[:, :d], f"{r.method}, eigenvalues <= {tol:.3g}{note}"
        k = min(2 * k, _MAX_NULL, N - 2)


def rigidity_rank(positions: FloatArray, edges: IntArray, *, svd_max: int = RANK_SVD_MAX) -> tuple[int, str]:
    """Numerical rank of the bearing rigidity matrix ``R_B``.

    Dense SVD of ``R_B`` for ``p n <= svd_max`` (numpy's ``matrix_rank``
    tolerance ``s_max max(rows, cols) eps``). Beyond, ``rank R_B = rank B`` (the
    bearing Laplacian, ``B = H~^T blkdiag(P_k) H~`` while ``R_B = diag(1/||y_k||)
    blkdiag(P_k) H~``): the ``p + 2`` smallest eigenvalues of ``B`` by shift-invert,
    counting those ``<= NULL_RTOL ||B||`` as zero; if all ``p + 2`` are zero the
    returned rank ``p n - p - 2`` is an upper bound.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges.
    svd_max : int
        Size limit of the dense SVD.

    Returns
    -------
    rank : int
    method : str

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> rigidity_rank(x, np.array([[0, 1], [1, 2], [2, 0]]))[0]
    3
    """
    x = np.asarray(positions, dtype=float)
    n, p = x.shape
    if p * n <= svd_max:
        R = bearing_rigidity_matrix(x, edges)
        if R.shape[0] == 0:
            return 0, "no edges"
        s = np.linalg.svd(R.toarray(), compute_uv=False)
        tol = float(s.max()) * max(R.shape) * np.finfo(float).eps
        return int(np.sum(s > tol)), f"dense SVD of R_B, tolerance {tol:.2e}"
    # rank R_B = rank B (R_B = diag(1/||y_k||) blkdiag(P_k) H~ and B = H~^T blkdiag(P_k) H~):
    # the unweighted B is better scaled than R_B^T R_B when edge lengths vary
    L = bearing_laplacian(x, edges, sparse=True)
    tol = NULL_RTOL * laplacian_row_bound(L)
    k = p + 2
    nodes = nested_dissection_order(x, edges)
    r = smallest_eigenpairs(L, k, ordering=(nodes[:, None] * p + np.arange(p)).ravel())
    zeros = int(np.sum(r.values <= tol))
    note = " (upper bound: all computed eigenvalues are zero)" if zeros == k else ""
    return p * n - zeros, (f"{k} smallest eigenvalues of B (rank B = rank R_B; {r.method}), "
                           f"zero if <= {tol:.2e}{note}")


def free_followers(
    basis: FloatArray, n_leaders: int, p: int, ids: tuple[RobotId, ...], *, tol: float = 1e-6
) -> list[dict[str, Any]]:
    """Map a null space of ``B_ff`` to the followers that can move and their directions.

    Parameters
    ----------
    basis : ndarray, shape (p n_f, d)
        Orthonormal null-space basis.
    n_leaders : int
        Number of leaders.
    p : int
        Dimension.
    ids : tuple
        Spec ids of all robots, leaders first.
    tol : float
        A follower is free when its block of the basis has a singular value above ``tol``.

    Returns
    -------
    list of dict
        ``{"id", "index", "directions", "dof"}`` per free follower; directions are
        orthonormal p-vectors spanning its possible motions.

    Examples
    --------
    >>> V = np.array([[0.0], [0.0], [1.0], [0.0]])
    >>> free_followers(V, 1, 2, ("a", "b", "c"))[0]["id"]
    'c'
    """
    d = basis.shape[1]
    if d == 0:
        return []
    nf = basis.shape[0] // p
    blocks = basis.reshape(nf, p, d)
    out = []
    for f in np.flatnonzero(np.linalg.norm(blocks, axis=(1, 2)) > tol):
        U, s, _ = np.linalg.svd(blocks[f], full_matrices=False)
        keep = s > tol
        dirs = U[:, keep].T
        dirs = dirs * np.where(dirs[np.arange(len(dirs)), np.argmax(np.abs(dirs), axis=1)] < 0, -1, 1)[:, None]
        out.append({"id": ids[n_leaders + f], "index": int(n_leaders + f),
                    "dof": int(keep.sum()), "directions": np.round(dirs, 12).tolist()})
    return out


def suggest_edges(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    free: Iterable[int],
    ids: tuple[RobotId, ...],
    tol_rel: float = NULL_RTOL,
    *,
    neighbours: int = 4,
    max_candidates: int = 40,
    max_added: int = 12,
) -> tuple[list[dict[str, Any]], bool]:
    """Greedily add short non-edges at free followers until ``B_ff`` is nonsingular.

    Candidates are each free follower's ``neighbours`` nearest robots (by target
    distance) not already adjacent, shortest first (at most ``max_candidates``).
    Each step adds the candidate that most reduces the null-space dimension of
    ``B_ff``, ties broken by the largest smallest nonzero eigenvalue.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Targets, leaders first.
    edges : ndarray, shape (m, 2)
        Current edges.
    n_leaders : int
        Number of leaders.
    free : iterable of int
        Internal indices of the free followers.
    ids : tuple
        Spec ids, leaders first.
    tol_rel : float
        Singular when ``lambda_min <= tol_rel * ||B_ff||``.
    neighbours : int
        Nearest robots considered per free follower.
    max_candidates : int
        Candidate limit.
    max_added : int
        Greedy step limit.

    Returns
    -------
    suggested : list of dict
        ``{"edge": [id_i, id_j], "length", "lambda_min", "null_dimension"}`` in the
        order added; ``lambda_min`` and the remaining null-space dimension are
        those of ``B_ff`` with this and all earlier suggestions.
    complete : bool
        True when the suggestions make ``B_ff`` nonsingular.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.]])
    >>> s, ok = suggest_edges(x, np.array([[0, 1], [1, 2]]), 2, [2], (1, 2, 3))
    >>> s[0]["edge"], ok
    ([1, 3], True)
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    free = sorted(set(int(i) for i in free))
    if not free:
        return [], True
    existing = {(min(a, b), max(a, b)) for a, b in np.asarray(edges).reshape(-1, 2).tolist()}
    tree = cKDTree(x)
    kq = min(n, neighbours + 1 + max((sum(1 for e in existing if i in e) for i in free), default=0))
    dist, nbr = tree.query(x[free], k=kq)
    cands: dict[tuple[int, int], float] = {}
    for row, i in enumerate(free):
        count = 0
        for dj, j in zip(np.atleast_1d(dist[row]), np.atleast_1d(nbr[row])):
            j = int(j)
            pair = (min(i, j), max(i, j))
            if j == i or pair in existing or dj <= 0:
                continue
            cands[pair] = float(dj)
            count += 1
            if count >= neighbours:
                break
    order = sorted(cands, key=lambda e: (cands[e], e))[:max_candidates]
    current = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    B = bearing_laplacian(x, current, sparse=True)

    def score(extra: np.ndarray, k: int) -> tuple[int, float, float]:
        """(nullity, smallest nonzero eigenvalue, lambda_min) of B_ff with ``extra`` edges."""
        Bff = follower_block(B + bearing_laplacian(x, extra, sparse=True), n_leaders, p)
        tol = tol_rel * laplacian_row_bound(Bff)
        vals = smallest_eigenpairs(Bff, k + 1).values
        nullity = int(np.sum(vals <= tol))
        nonzero = vals[vals > tol]
        return nullity, float(nonzero[0]) if nonzero.size else 0.0, float(vals[0])

    chosen: list[dict[str, Any]] = []
    added = np.empty((0, 2), dtype=np.int64)
    nullity = score(added, min(_MAX_NULL, p * (n - n_leaders) - 1))[0]
    for _ in range(max_added):
        best = None
        for e in order:
            trial = np.vstack([added, np.array([e])])
            sc = score(trial, nullity)
            key = (-sc[0], sc[1])
            if best is None or key > best[0]:
                best = (key, e, sc)
        if best is None:
            break
        _, e, (nullity, _, lam) = best
        order.remove(e)
        added = np.vstack([added, np.array([e])])
        chosen.append({"edge": [ids[e[0]], ids[e[1]]], "length": cands[e], "lambda_min": lam,
                       "null_dimension": nullity})
        if nullity == 0:
            return chosen, True
        if not order:
            break
    return chosen, False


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
        Lemma 1 verdict: True (proven), False (numerically singular), None (inconclusive).
    unique_numerical : bool
        The float verdict ``lambda_min > null_tolerance`` (not proven).
    null_tolerance : float
        ``NULL_RTOL * ||B_ff||``.
    null_dimension : int
        Number of eigenvalues of ``B_ff`` at or below the tolerance (computed only when singular).
    infinitesimally_bearing_rigid : bool
        ``rigidity_rank == expected_rank``.
    rigidity_rank, expected_rank : int
        Rank of ``R_B`` and ``p n - p - 1``.
    rank_method : str
        How the rank was computed.
    free_followers : list of dict
        Followers that can move (id, directions), when not unique.
    suggested_edges : list of dict
        Edges (spec ids) whose addition makes ``B_ff`` nonsingular, with the resulting ``lambda_min``.
    suggestions_complete : bool
        True when the suggested edges suffice.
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

    @property
    def status(self) -> str:
        """``"unique"``, ``"not unique"`` or ``"inconclusive"``."""
        return {True: "unique", False: "not unique", None: "inconclusive"}[self.unique]

    @property
    def exit_code(self) -> int:
        """0 unique, 1 not unique, 3 inconclusive."""
        return {True: 0, False: 1, None: 3}[self.unique]

    @property
    def method(self) -> str:
        """The method behind the verdict, in one line."""
        if self.unique is True:
            return f"rigorous lower bound: {self.bound_method}"
        if self.unique is False:
            return (f"numerical: lambda_min = {self.lambda_min:.3g} <= tolerance "
                    f"{self.null_tolerance:.3g} ({NULL_RTOL:g} x max row sum of B_ff); "
                    f"{self.lambda_min_method}")
        return (f"inconclusive: float lambda_min = {self.lambda_min:.6g} "
                f"(residual {self.lambda_min_residual:.1e}; {self.lambda_min_method}) "
                f"but no rigorous bound ({self.bound_method})")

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
        }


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
) -> RigidityReport:
    """Analyse plain arrays: targets (leaders first), edges, number of leaders.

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
    targets_exact : sympy.Matrix, optional
        Exact targets for the rigorous bound; the floats are exact data if omitted.
    rigorous : bool
        Attempt a rigorous lower bound (warns :class:`NumericalApproximationWarning`
        when the size is beyond the verified method).
    null_rtol : float
        Relative singularity tolerance.
    suggest : bool
        Suggest edges when ``B_ff`` is singular.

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
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    ids = tuple(range(n)) if ids is None else tuple(ids)
    B = bearing_laplacian(x, edges, sparse=True)
    Bff = follower_block(B, n_leaders, p)
    N = Bff.shape[0]
    norm = laplacian_row_bound(Bff)
    tol = null_rtol * norm
    ordering = follower_ordering(x, edges, n_leaders) if N > DENSE_MAX else None
    eig = smallest_eigenpairs(Bff, 1, ordering=ordering)
    lam = eig.value
    bound: LowerBound | None = None
    if rigorous and lam > tol:
        bound = lower_bound_lambda_min(x, edges, n_leaders, lam, targets_exact=targets_exact,
                                       B_ff=Bff)
        if bound.method == "none":
            warnings.warn(
                f"{name}: no rigorous bound on lambda_min(B_ff) for p n_f = {N}; "
                f"the float value {lam:.6g} is an estimate (residual {eig.residuals[0]:.1e})",
                NumericalApproximationWarning, stacklevel=3,
            )
        bound_method = bound.description
    elif not rigorous:
        bound_method = "not attempted (rigorous=False)"
    else:
        bound_method = f"not attempted: float lambda_min {lam:.3g} <= tolerance {tol:.3g}"
    lower = bound.value if bound is not None and bound.proven else None
    if lower is not None and lower > 0:
        unique: bool | None = True
    elif lam <= tol:
        unique = False
    else:
        unique = None
    free: list[dict[str, Any]] = []
    suggested: list[dict[str, Any]] = []
    complete = True
    null_dim = 0
    if unique is False:
        basis, _ = null_space(Bff, tol, ordering=ordering)
        null_dim = basis.shape[1]
        free = free_followers(basis, n_leaders, p, ids)
        if suggest:
            small = N <= DENSE_MAX
            suggested, complete = suggest_edges(
                x, edges, n_leaders, [f["index"] for f in free], ids, null_rtol,
                max_candidates=40 if small else 8, max_added=12 if small else 3)
    rank, rank_method = rigidity_rank(x, edges)
    expected = p * n - p - 1
    return RigidityReport(
        name=name, n=n, m=int(edges.shape[0]), dimension=p,
        leaders=list(ids[:n_leaders]), followers=list(ids[n_leaders:]),
        lambda_min=lam, lambda_min_method=eig.method,
        lambda_min_residual=float(eig.residuals[0]),
        lambda_min_lower_bound=lower, bound_method=bound_method, unique=unique,
        unique_numerical=bool(lam > tol), null_tolerance=tol, null_dimension=null_dim,
        infinitesimally_bearing_rigid=rank == expected, rigidity_rank=rank,
        expected_rank=expected, rank_method=rank_method, free_followers=free,
        suggested_edges=suggested, suggestions_complete=complete, bound=bound,
    )


def analyze_rigidity(formation, *, rigorous: bool = True) -> RigidityReport:
    """Analyse a formation: ``lambda_min(B_ff)``, a rigorous bound, uniqueness, rank test.

    Parameters
    ----------
    formation : Formation
        A loaded formation (:func:`bearingcert.load_formation`).
    rigorous : bool
        Prove a lower bound on ``lambda_min(B_ff)`` (exact or verified
        floating point, by size); without it the verdict can only be
        "not unique" or "inconclusive".

    Returns
    -------
    RigidityReport

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> r = analyze_rigidity(load_formation("paper-case1"))
    >>> r.unique, round(r.lambda_min, 3), r.lambda_min_lower_bound <= r.lambda_min
    (True, 0.102, True)
    """
    return analyze_targets(
        formation.targets, formation.edges, formation.n_leaders, ids=formation.ids,
        name=formation.name, targets_exact=formation.targets_exact, rigorous=rigorous,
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
        lengths = np.linalg.norm(targets[edges[:, 1]] - targets[edges[:, 0]], axis=1)
        bad = np.flatnonzero(lengths <= 1e-12 * max(1.0, float(np.abs(targets).max())))
        if bad.size:
            u, v = order[edges[bad[0], 0]], order[edges[bad[0], 1]]
            raise SpecError(f"nodes {u!r} and {v!r} share a position: bearing undefined",
                            field="graph.edges")
    name = str(graph.graph.get("name") or "graph")
    return analyze_targets(targets, edges, len(lead), ids=order, name=name, rigorous=rigorous)
