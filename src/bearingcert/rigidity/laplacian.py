"""The bearing Laplacian ``B``, its follower block ``B_ff`` and the bearing rigidity matrix.

Assembly is vectorised over edges: the ``p x p`` projection blocks
``P_k = I_p - z_k z_k^T`` of all edges are computed at once, the diagonal
blocks summed per robot with :func:`numpy.bincount` and the off-diagonal
blocks scattered as COO triplets (no Python loop over edges). Robots are
assumed ordered leaders first (as in :class:`~bearingcert.model.Formation`);
the follower block is the trailing ``p n_f x p n_f`` submatrix.

Conventions (docs/theory.md): the off-diagonal block ``(i, j)`` for an edge is
``z z^T - I_p = -P``, the diagonal block ``i`` is ``sum_{k in N_i} P_k``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from bearingcert.graph import edge_vectors
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "DENSE_MAX",
    "projection_blocks",
    "edge_contributions",
    "bearing_laplacian",
    "partition_laplacian",
    "follower_block",
    "formation_laplacian",
    "formation_follower_block",
    "bearing_rigidity_matrix",
    "laplacian_row_bound",
    "nested_dissection_order",
    "follower_ordering",
]

#: Largest matrix dimension ``p n`` assembled dense when ``sparse=None``.
DENSE_MAX = 600


def projection_blocks(positions: FloatArray, edges: IntArray) -> FloatArray:
    """Return ``P_k = I_p - z_k z_k^T`` for every edge, computed from ``y_k``.

    Computed as ``I - y y^T / (y^T y)`` (no square root), the form whose
    rounding errors :mod:`bearingcert.rigidity.verified` bounds.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions (targets).
    edges : ndarray, shape (m, 2)
        Edges as (tail, head) index pairs.

    Returns
    -------
    ndarray, shape (m, p, p)

    Examples
    --------
    >>> projection_blocks(np.array([[0., 0.], [2., 0.]]), np.array([[0, 1]]))[0]
    array([[0., 0.],
           [0., 1.]])
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    y = edge_vectors(np.asarray(positions, dtype=float), edges)
    p = y.shape[-1]
    s = (y * y).sum(axis=-1)
    q = y[:, :, None] * y[:, None, :] / s[:, None, None]
    return np.eye(p)[None, :, :] - q


def edge_contributions(positions: FloatArray, pairs: IntArray, n_leaders: int) -> FloatArray:
    """Return each pair's contribution ``B_ff^(k)`` to the follower block (dense).

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Target positions, leaders first.
    pairs : ndarray, shape (N, 2)
        Candidate edges.
    n_leaders : int
        Number of leaders.

    Returns
    -------
    ndarray, shape (N, p n_f, p n_f)
        Summing the contributions of a graph's edges gives its ``B_ff``.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.]])
    >>> edge_contributions(x, np.array([[0, 2], [1, 2]]), 2).sum(axis=0)
    array([[ 1.5, -0.5],
           [-0.5,  0.5]])
    """
    x = np.asarray(positions, dtype=float)
    n, p = x.shape
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    d = p * (n - n_leaders)
    P = projection_blocks(x, pairs)
    out = np.zeros((pairs.shape[0], d, d))
    k = np.arange(pairs.shape[0])
    a = np.arange(p)
    fi, fj = pairs[:, 0] - n_leaders, pairs[:, 1] - n_leaders
    for fu, fv, sign in ((fi, fi, 1.0), (fj, fj, 1.0), (fi, fj, -1.0), (fj, fi, -1.0)):
        ok = (fu >= 0) & (fv >= 0)
        rows = fu[ok, None, None] * p + a[None, :, None]
        cols = fv[ok, None, None] * p + a[None, None, :]
        out[k[ok, None, None], rows, cols] += sign * P[ok]
    return out


def _triplets(blocks: FloatArray, edges: IntArray, p: int) -> tuple[IntArray, IntArray, FloatArray]:
    """COO triplets of the off-diagonal blocks ``-P_k`` at (tail, head) and (head, tail)."""
    t, h = edges[:, 0], edges[:, 1]
    a = np.arange(p)
    bi = np.stack([t, h])  # (2, m)
    bj = np.stack([h, t])
    shape = (2, edges.shape[0], p, p)
    rows = np.broadcast_to(bi[:, :, None, None] * p + a[None, None, :, None], shape)
    cols = np.broadcast_to(bj[:, :, None, None] * p + a[None, None, None, :], shape)
    vals = np.broadcast_to(-blocks[None, :, :, :], shape)
    return rows.ravel(), cols.ravel(), vals.ravel()


def bearing_laplacian(
    positions: FloatArray, edges: IntArray, *, sparse: bool | None = None
) -> FloatArray | sps.csr_matrix:
    """Assemble the bearing Laplacian ``B = H~^T blkdiag(P_k) H~`` (pn x pn).

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Target positions ``x*``.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head) index pairs.
    sparse : bool or None
        True for a ``scipy.sparse.csr_matrix``, False for a dense array, None
        to choose dense when ``p n <= DENSE_MAX``.

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix
        Symmetric positive semidefinite, with ``B x* = 0`` and ``B (1 (x) I_p) = 0``.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> B = bearing_laplacian(x, np.array([[0, 1], [1, 2], [2, 0]]))
    >>> bool(np.allclose(B @ x.ravel(), 0))
    True
    """
    x = np.asarray(positions, dtype=float)
    n, p = x.shape
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    P = projection_blocks(x, edges)
    # diagonal blocks: sum_k P_k over incident edges, by bincount (the same
    # summation order for entries (a, b) and (b, a), so B is exactly symmetric)
    D = np.empty((n, p, p))
    t, h = edges[:, 0], edges[:, 1]
    for a in range(p):
        for b in range(p):
            D[:, a, b] = np.bincount(t, P[:, a, b], n) + np.bincount(h, P[:, a, b], n)
    rows, cols, vals = _triplets(P, edges, p)
    node = np.arange(n)
    ar = np.arange(p)
    shape = (n, p, p)
    drows = np.broadcast_to(node[:, None, None] * p + ar[None, :, None], shape)
    dcols = np.broadcast_to(node[:, None, None] * p + ar[None, None, :], shape)
    B = sps.csr_matrix(
        (np.concatenate([D.ravel(), vals]),
         (np.concatenate([drows.ravel(), rows]), np.concatenate([dcols.ravel(), cols]))),
        shape=(p * n, p * n),
    )
    if sparse is None:
        sparse = p * n > DENSE_MAX
    return B if sparse else B.toarray()


def partition_laplacian(
    B: FloatArray | sps.spmatrix, n_leaders: int, p: int
) -> tuple[object, object, object, object]:
    """Split ``B`` into the leader/follower blocks ``(B_ll, B_lf, B_fl, B_ff)``.

    Parameters
    ----------
    B : ndarray or scipy.sparse matrix, shape (pn, pn)
        A bearing Laplacian with the leaders first.
    n_leaders : int
        Number of leaders.
    p : int
        Dimension.

    Returns
    -------
    tuple
        The four blocks, dense or sparse like ``B``.

    Examples
    --------
    >>> B = np.arange(16.0).reshape(4, 4)
    >>> [b.shape for b in partition_laplacian(B, 1, 2)]
    [(2, 2), (2, 2), (2, 2), (2, 2)]
    """
    k = p * n_leaders
    if sps.issparse(B):
        B = sps.csr_matrix(B)
    return B[:k, :k], B[:k, k:], B[k:, :k], B[k:, k:]


def follower_block(B: FloatArray | sps.spmatrix, n_leaders: int, p: int) -> FloatArray | sps.csr_matrix:
    """Return ``B_ff``, the follower block of ``B`` (leaders first).

    Parameters
    ----------
    B : ndarray or scipy.sparse matrix
        A bearing Laplacian.
    n_leaders : int
        Number of leaders.
    p : int
        Dimension.

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix

    Examples
    --------
    >>> follower_block(np.eye(4), 1, 2)
    array([[1., 0.],
           [0., 1.]])
    """
    return partition_laplacian(B, n_leaders, p)[3]


def formation_laplacian(formation, *, sparse: bool | None = None) -> FloatArray | sps.csr_matrix:
    """Assemble the bearing Laplacian of a formation's targets.

    Parameters
    ----------
    formation : Formation
        A loaded formation (leaders first).
    sparse : bool or None
        As in :func:`bearing_laplacian`.

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix
    """
    return bearing_laplacian(formation.targets, formation.edges, sparse=sparse)


def formation_follower_block(formation, *, sparse: bool | None = None) -> FloatArray | sps.csr_matrix:
    """Return ``B_ff`` of a formation.

    Parameters
    ----------
    formation : Formation
        A loaded formation.
    sparse : bool or None
        As in :func:`bearing_laplacian`.

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix
    """
    return follower_block(
        formation_laplacian(formation, sparse=sparse), formation.n_leaders, formation.dimension
    )


def bearing_rigidity_matrix(positions: FloatArray, edges: IntArray) -> sps.csr_matrix:
    """The bearing rigidity matrix ``R_B = blkdiag(P_k / ||y_k||) H~`` (Zhao & Zelazo 2016).

    Shape ``(m p, n p)``. The framework is infinitesimally bearing rigid iff
    ``rank R_B = p n - p - 1``. Note ``R_B^T R_B`` is the bearing Laplacian
    with weights ``1/||y_k||^2``, so ``rank R_B = rank B``.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).

    Returns
    -------
    scipy.sparse.csr_matrix

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> R = bearing_rigidity_matrix(x, np.array([[0, 1], [1, 2], [2, 0]]))
    >>> R.shape, int(np.linalg.matrix_rank(R.toarray()))
    ((6, 6), 3)
    """
    x = np.asarray(positions, dtype=float)
    n, p = x.shape
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    m = edges.shape[0]
    P = projection_blocks(x, edges) / np.linalg.norm(edge_vectors(x, edges), axis=-1)[:, None, None]
    a = np.arange(p)
    k = np.arange(m)
    rows = np.broadcast_to(k[None, :, None, None] * p + a[None, None, :, None], (2, m, p, p))
    ends = np.stack([edges[:, 0], edges[:, 1]])
    cols = np.broadcast_to(ends[:, :, None, None] * p + a[None, None, None, :], (2, m, p, p))
    vals = np.array([-1.0, 1.0])[:, None, None, None] * P[None]
    return sps.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(m * p, n * p))


def laplacian_row_bound(B: FloatArray | sps.spmatrix) -> float:
    """Return ``max_i sum_j |B_ij|``, an upper bound on ``||B||_2`` for symmetric ``B``.

    Parameters
    ----------
    B : ndarray or scipy.sparse matrix
        A symmetric matrix.

    Returns
    -------
    float

    Examples
    --------
    >>> laplacian_row_bound(np.array([[2., -1.], [-1., 2.]]))
    3.0
    """
    if B.shape[0] == 0:
        return 0.0
    if sps.issparse(B):
        return float(abs(B).sum(axis=1).max())
    return float(np.abs(B).sum(axis=1).max())


def nested_dissection_order(positions: FloatArray, edges: IntArray, *, leaf: int = 64) -> IntArray:
    """A geometric nested-dissection ordering of the vertices (for sparse factorisation).

    Recursively halves the vertex set at the median of its widest coordinate;
    the vertices of the first half adjacent to the second form the separator,
    ordered last. Pre-ordering ``B_ff`` this way makes SuperLU's factorisation
    several times faster on mesh-like formations.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Vertex positions.
    edges : ndarray, shape (m, 2)
        Edges.
    leaf : int
        Sets of at most this size are not split.

    Returns
    -------
    ndarray, shape (n,)
        A permutation of ``0 .. n-1``.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [2., 0.], [3., 0.]])
    >>> nested_dissection_order(x, np.array([[0, 1], [1, 2], [2, 3]]), leaf=1).tolist()
    [0, 3, 2, 1]
    """
    x = np.asarray(positions, dtype=float)
    n = x.shape[0]
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    A = sps.coo_matrix(
        (np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)
    ).tocsr()
    side = np.zeros(n, dtype=np.int8)
    pieces: list[IntArray] = []
    stack: list[tuple[IntArray, bool]] = [(np.arange(n), False)]
    # iterative post-order: a set is emitted as (left, right, separator)
    while stack:
        idx, done = stack.pop()
        if done or idx.size <= leaf:
            pieces.append(idx)
            continue
        pts = x[idx]
        axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
        half = idx.size // 2
        part = np.argpartition(pts[:, axis], half)
        left, right = idx[part[:half]], idx[part[half:]]
        side[right] = 1
        sub = A[left]
        hit = (side[sub.indices] == 1).astype(np.int64)
        counts = np.zeros(left.size, dtype=np.int64)
        nonempty = np.diff(sub.indptr) > 0
        if hit.size:
            counts[nonempty] = np.add.reduceat(hit, sub.indptr[:-1][nonempty])
        side[right] = 0
        sep = counts > 0
        # pushed in reverse: left first, then right, then the separator
        stack.append((left[sep], True))
        stack.append((right, False))
        stack.append((left[~sep], False))
    return np.concatenate(pieces) if pieces else np.arange(0)


def follower_ordering(positions: FloatArray, edges: IntArray, n_leaders: int) -> IntArray:
    """Nested-dissection permutation of the rows/columns of ``B_ff`` (p per follower).

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions, leaders first.
    edges : ndarray, shape (m, 2)
        Edges.
    n_leaders : int
        Number of leaders.

    Returns
    -------
    ndarray, shape (p n_f,)

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [2., 0.]])
    >>> follower_ordering(x, np.array([[0, 1], [1, 2]]), 1).tolist()
    [0, 1, 2, 3]
    """
    x = np.asarray(positions, dtype=float)
    p = x.shape[1]
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    ff = e[(e >= n_leaders).all(axis=1)] - n_leaders
    order = nested_dissection_order(x[n_leaders:], ff)
    return (order[:, None] * p + np.arange(p)[None, :]).ravel()
