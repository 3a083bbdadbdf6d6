"""When the formation is not unique: which followers are free, which edges fix it,
and — with fewer than two leaders at distinct targets, which no edge can fix — which
robot should lead.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from bearingcert.rigidity.eigen import (
    MAX_NULL_VECTORS,
    NULL_RTOL,
    leader_set_spectra,
    smallest_eigenpairs,
)
from bearingcert.rigidity.laplacian import (
    bearing_laplacian,
    edge_contributions,
    follower_block,
    laplacian_row_bound,
)
from bearingcert.tolerances import LEADER_DENSE_MAX, LEADER_ENUMERATION_MAX
from bearingcert.types import FloatArray, IntArray, RobotId

__all__ = ['free_followers', 'suggest_edges', 'suggest_leaders', 'TWO_LEADERS_WHY', 'strengthening_edges']

#: Why one leader never suffices, in one sentence (the rigidity report and leader selection).
TWO_LEADERS_WHY = (
    "the null space of the bearing Laplacian always holds the translations (1 (x) c) and the "
    "scaling (v = x*); one leader l removes the translations but not the scaling about itself "
    "(v_i = x*_i - x*_l gives B_ff v_f = 0 for every graph), so bearing-only formations need at "
    "least two leaders at distinct targets (necessary; sufficient when the framework is "
    "infinitesimally bearing rigid)")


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
    nullity = score(added, min(MAX_NULL_VECTORS, p * (n - n_leaders) - 1))[0]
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


def suggest_leaders(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    ids: tuple[RobotId, ...],
    *,
    dense_max: int = LEADER_DENSE_MAX,
    max_sets: int = LEADER_ENUMERATION_MAX,
) -> dict[str, Any] | None:
    """With fewer than two leaders at distinct targets: why no edge helps, and who should lead.

    The scaling about a leader ``l``, ``v_i = x*_i - x*_l``, satisfies ``B v = 0``
    for every sensing graph and vanishes on every leader at ``x*_l``, so ``B_ff``
    is singular whatever edges are added (:data:`TWO_LEADERS_WHY`). The robot
    (or, with no leader, the pair of robots) to promote is the one whose
    ``B_ff`` has the largest float ``lambda_min``, found by evaluating every
    candidate (:func:`~bearingcert.rigidity.eigen.leader_set_spectra`; the exact
    case of :func:`bearingcert.design.leaders.select_leaders` with ``k = 2``
    keeping the leader).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges.
    n_leaders : int
        Number of leaders (0 allowed).
    ids : tuple
        Spec ids, leaders first.
    dense_max : int
        No candidate is evaluated when ``p n`` exceeds this (dense ``B``).
    max_sets : int
        No candidate is evaluated when there are more candidate sets than this.

    Returns
    -------
    dict or None
        None when at least two leaders have distinct targets. Otherwise
        ``{"leaders_needed", "distinct_leader_targets", "edges_can_fix",
        "summary", "reason", "add_leaders", "lambda_min_after", "method"}``: the
        robots to make leaders (spec ids; empty when not evaluated) and the float
        ``lambda_min(B_ff)`` with them; ``summary`` is one line, ``reason`` the why.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    >>> s = suggest_leaders(x, e, 1, (1, 2, 3, 4))
    >>> s["edges_can_fix"], s["add_leaders"], round(s["lambda_min_after"], 6)
    (False, [3], 1.0)
    >>> suggest_leaders(x, e, 2, (1, 2, 3, 4)) is None
    True
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    distinct = int(np.unique(x[:n_leaders], axis=0).shape[0]) if n_leaders else 0
    if distinct >= 2:
        return None
    where = ("no leader" if n_leaders == 0 else
             f"one leader ({ids[0]})" if n_leaders == 1 else
             f"{n_leaders} leaders, all at the same target ({', '.join(map(str, ids[:n_leaders]))})")
    need = 2 - distinct
    reason = f"no edge can fix B_ff: {TWO_LEADERS_WHY}"
    out: dict[str, Any] = {"leaders_needed": 2, "distinct_leader_targets": distinct,
                           "edges_can_fix": False,
                           "summary": f"{where}: no edge can fix B_ff; "
                                      + ("a second leader, at another target, is needed"
                                         if need == 1 else
                                         "two leaders at distinct targets are needed"),
                           "reason": reason, "add_leaders": [], "lambda_min_after": None}
    kept = list(range(n_leaders))
    pool = [i for i in range(n_leaders, n) if not (distinct and np.array_equal(x[i], x[0]))]
    sets = ([kept + [c] for c in pool] if need == 1 else
            [kept + [a, b] for k, a in enumerate(pool) for b in pool[k + 1:]
             if not np.array_equal(x[a], x[b])])
    if p * n > dense_max or len(sets) > max_sets or not sets:
        out["method"] = (f"not evaluated: p n = {p * n} > {dense_max} or {len(sets)} candidate "
                         f"sets > {max_sets}" if sets else "no candidate at a distinct target")
        return out
    B = np.asarray(bearing_laplacian(x, np.asarray(edges, dtype=np.int64), sparse=False))
    values = leader_set_spectra(B, np.array(sets, dtype=np.int64), p)[:, 0]
    best = int(np.argmax(values))
    out["add_leaders"] = [ids[i] for i in sets[best][n_leaders:]]
    out["lambda_min_after"] = float(values[best])
    add = " and ".join(str(v) for v in out["add_leaders"])
    out["summary"] = (f"{out['summary']}: make robot{'s' if need == 2 else ''} {add} "
                      f"{'a leader' if need == 1 else 'leaders'} (then lambda_min(B_ff) = "
                      f"{values[best]:.6g}, the largest among the candidates)")
    out["method"] = (f"every one of the {len(sets)} candidate leader sets keeping the existing "
                     "leaders evaluated (float eigvalsh of B_ff); the largest lambda_min is chosen")
    return out


def strengthening_edges(
    targets: FloatArray, edges: IntArray, n_leaders: int, ids: tuple[RobotId, ...], *,
    top: int = 3, max_robots: int = 60,
) -> list[dict[str, Any]]:
    """The single added edges that raise ``lambda_min(B_ff)`` most (a unique formation).

    Every pair with a follower that is not yet an edge is tried: ``B_ff`` plus the pair's
    contribution (:func:`~bearingcert.rigidity.laplacian.edge_contributions`, the same
    projection blocks as ``B_ff``; floats, dense ``eigvalsh``: a ranking, not a proof).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Target positions (internal order: leaders first).
    edges : ndarray, shape (m, 2)
        The sensing graph.
    n_leaders : int
        Leaders first.
    ids : tuple
        Spec ids by internal index.
    top : int
        How many to return.
    max_robots : int
        Beyond this many robots nothing is tried (empty list).

    Returns
    -------
    list of dict
        ``edge`` (ids), ``lambda_min`` after adding it, best first.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    >>> best = strengthening_edges(x, np.array([[0, 1], [1, 2], [2, 3], [3, 0]]), 2,
    ...                            (1, 2, 3, 4), top=1)
    >>> best[0]["edge"], round(best[0]["lambda_min"], 4)
    ((1, 3), 0.1454)
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    E = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if n > max_robots or n - n_leaders < 1:
        return []
    B = follower_block(bearing_laplacian(x, E, sparse=False), n_leaders, p)
    B = np.asarray(B.toarray() if hasattr(B, "toarray") else B, dtype=float)
    have = {tuple(sorted(map(int, e))) for e in E}
    out = []
    for i in range(n):
        for j in range(max(i + 1, n_leaders), n):
            if (i, j) in have:
                continue
            if not np.linalg.norm(x[j] - x[i]) > 0.0:
                continue
            M = B + edge_contributions(x, np.array([[i, j]]), n_leaders)[0]
            out.append({"edge": (ids[i], ids[j]), "lambda_min": float(np.linalg.eigvalsh(M)[0])})
    out.sort(key=lambda d: -d["lambda_min"])
    return out[:top]
