"""Exact null vectors of ``B_ff`` beyond the exact-rank size: candidates, verified exactly.

For larger formations with rational targets (:mod:`bearingcert.rigidity.singular`'s
``exact-vector`` method), candidate vectors are verified by an exact sparse
product ``B_ff v`` over the rationals (:func:`verify_null_vector`, ``O(m)``
fraction operations per vector): *structural* ones — a follower without edges
(``e_i (x) e_a``), or whose edges all have collinear target bearings
(``e_i (x) y``: every incident ``P_k y = 0``) — from
:func:`structural_null_vectors`, and the float null basis brought to reduced
form (identity on pivot rows, so the candidates are independent) and rounded
to nearby rationals by :func:`rational_null_candidates`. Only verified vectors
count.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import scipy.linalg as sla

from bearingcert.types import FloatArray, IntArray

__all__ = [
    "NULL_DENOMINATOR_MAX",
    "verify_null_vector",
    "structural_null_vectors",
    "rational_null_candidates",
]

#: Largest denominator tried when a float null vector (in reduced form) is
#: rounded to rationals before its exact verification. The rounding only
#: proposes a candidate; the exact product ``B_ff v = 0`` is the proof.
NULL_DENOMINATOR_MAX = 2**20


def _edge_data(rat: list[list[Fraction]], edges: IntArray):
    p = len(rat[0])
    out = []
    for t, h in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        t, h = int(t), int(h)
        y = [rat[h][a] - rat[t][a] for a in range(p)]
        out.append((t, h, y, sum(c * c for c in y)))
    return out


def verify_null_vector(
    rat: list[list[Fraction]],
    edges: IntArray,
    n_leaders: int,
    vector: dict[int, list[Fraction]],
    *,
    edge_data: list | None = None,
) -> bool:
    """Check ``B_ff v = 0`` exactly, by a sparse product over the rationals.

    ``(B_ff v)_i = sum_{k = (i, j)} P_k (v_i - v_j)`` with ``v_leader = 0`` and
    ``P_k w = w - y_k (y_k . w) / (y_k . y_k)``, every term a fraction.

    Parameters
    ----------
    rat : list of list of Fraction
        Exact (rational) targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    vector : dict
        Follower index (``0 .. n_f-1``) -> its p-block of ``v``; absent = 0.
    edge_data : list, optional
        Precomputed ``(tail, head, y_k, y_k . y_k)`` per edge, to verify many
        vectors against the same targets (computed when omitted).

    Returns
    -------
    bool
        True when ``v != 0`` and ``B_ff v = 0`` exactly.

    Examples
    --------
    >>> F = Fraction
    >>> x = [[F(0), F(0)], [F(1), F(0)], [F(2), F(0)]]
    >>> verify_null_vector(x, np.array([[0, 2], [1, 2]]), 2, {0: [F(1), F(0)]})
    True
    >>> verify_null_vector(x, np.array([[0, 2], [1, 2]]), 2, {0: [F(0), F(1)]})
    False
    """
    if not any(c != 0 for blk in vector.values() for c in blk):
        return False
    p = len(rat[0])
    data = _edge_data(rat, edges) if edge_data is None else edge_data
    zero = [Fraction(0)] * p
    out: dict[int, list[Fraction]] = {}
    for t, h, y, s in data:
        ft, fh = t - n_leaders, h - n_leaders
        vt = vector.get(ft, zero) if ft >= 0 else zero
        vh = vector.get(fh, zero) if fh >= 0 else zero
        w = [vt[a] - vh[a] for a in range(p)]
        if not any(w):
            continue
        c = sum(y[a] * w[a] for a in range(p)) / s
        pw = [w[a] - c * y[a] for a in range(p)]
        for f, sgn in ((ft, 1), (fh, -1)):
            if f < 0:
                continue
            acc = out.setdefault(f, [Fraction(0)] * p)
            for a in range(p):
                acc[a] += sgn * pw[a]
    return all(c == 0 for blk in out.values() for c in blk)


def structural_null_vectors(
    rat: list[list[Fraction]], edges: IntArray, n_leaders: int
) -> list[tuple[int, dict[int, list[Fraction]], str]]:
    """Null vectors of ``B_ff`` read off the graph: free followers.

    A follower without edges can move in any direction (``p`` vectors
    ``e_i (x) e_a``); one whose edges all have collinear target bearings can
    slide along that line (``e_i (x) y``, since ``P_k y = 0`` for every
    incident edge). The vectors are candidates: :func:`verify_null_vector`
    proves them.

    Parameters
    ----------
    rat : list of list of Fraction
        Exact targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges.
    n_leaders : int
        Number of leaders.

    Returns
    -------
    list of (int, dict, str)
        ``(robot index, vector, reason)``.

    Examples
    --------
    >>> F = Fraction
    >>> x = [[F(0), F(0)], [F(1), F(0)], [F(2), F(0)]]
    >>> [(i, why) for i, _, why in structural_null_vectors(x, np.array([[0, 2], [1, 2]]), 2)]
    [(2, 'all 2 edges collinear')]
    """
    n, p = len(rat), len(rat[0])
    inc: list[list[list[Fraction]]] = [[] for _ in range(n)]
    for t, h in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        t, h = int(t), int(h)
        y = [rat[h][a] - rat[t][a] for a in range(p)]
        inc[t].append(y)
        inc[h].append(y)
    out = []
    for i in range(n_leaders, n):
        f = i - n_leaders
        ys = inc[i]
        if not ys:
            for a in range(p):
                out.append((i, {f: [Fraction(int(a == b)) for b in range(p)]}, "no edges"))
            continue
        d = ys[0]
        pairs = [(a, b) for a in range(p) for b in range(a + 1, p)]
        if all(d[a] * y[b] - d[b] * y[a] == 0 for y in ys[1:] for a, b in pairs):
            out.append((i, {f: list(d)}, f"all {len(ys)} edges collinear" if len(ys) > 1
                        else "a single edge"))
    return out


def rational_null_candidates(
    basis: FloatArray, p: int, *, max_denominator: int = NULL_DENOMINATOR_MAX
) -> list[dict[int, list[Fraction]]]:
    """Round a float null basis to rational candidates in reduced form.

    The basis ``V`` is replaced by ``W = V V[piv]^{-1}`` (pivot rows chosen by
    QR with column pivoting on ``V^T``), the unique basis of the same space
    with the identity on the pivot rows; a rational null space has a rational
    ``W``. Entries are rounded with :meth:`fractions.Fraction.limit_denominator`
    and the pivot rows set exactly to the identity (so the candidates are
    independent).

    Parameters
    ----------
    basis : ndarray, shape (N, d)
        A float null basis.
    p : int
        Block size (dimension).
    max_denominator : int
        Largest denominator of the rounding.

    Returns
    -------
    list of dict
        Sparse candidates, follower index -> p-block.

    Examples
    --------
    >>> V = np.array([[0.0], [0.6], [0.0], [0.8]])
    >>> c = rational_null_candidates(V, 2)
    >>> c == [{0: [Fraction(0), Fraction(3, 4)], 1: [Fraction(0), Fraction(1)]}]
    True
    """
    V = np.asarray(basis, dtype=float)
    N, d = V.shape
    if d == 0:
        return []
    _, _, piv = sla.qr(V.T, mode="economic", pivoting=True)
    piv = piv[:d]
    W = V @ np.linalg.inv(V[piv])
    out = []
    for c in range(d):
        col = [Fraction(float(v)).limit_denominator(max_denominator) for v in W[:, c]]
        for r, pr in enumerate(piv):
            col[pr] = Fraction(int(r == c))
        vec: dict[int, list[Fraction]] = {}
        for f in range(N // p):
            blk = col[f * p:(f + 1) * p]
            if any(blk):
                vec[f] = blk
        out.append(vec)
    return out


def _to_dense(vec: dict[int, list[Fraction]], N: int, p: int) -> FloatArray:
    v = np.zeros(N)
    for f, blk in vec.items():
        v[f * p:(f + 1) * p] = [float(c) for c in blk]
    return v
