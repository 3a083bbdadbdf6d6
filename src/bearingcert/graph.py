"""Graph primitives on plain arrays: incidence, edge vectors, bearings, scale.

Every function is vectorised over edges (no Python loop per edge) and takes
positions as an ``(n, p)`` array (or ``(T, n, p)`` for a trajectory where
noted) and edges as an ``(m, 2)`` integer array oriented tail -> head.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from bearingcert.tolerances import COINCIDENT_RTOL, COLLISION_RTOL
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "incidence_matrix",
    "edge_vectors",
    "bearings",
    "formation_scale",
    "edge_lengths",
    "coincident_edges",
    "collision_distance",
]


def incidence_matrix(edges: IntArray, n: int) -> sps.csr_matrix:
    """Return the oriented incidence matrix ``H`` (m x n), sparse.

    Row k has -1 at the tail and +1 at the head of edge k.

    Parameters
    ----------
    edges : ndarray, shape (m, 2)
        Edges as (tail, head) index pairs.
    n : int
        Number of vertices.

    Returns
    -------
    scipy.sparse.csr_matrix

    Examples
    --------
    >>> incidence_matrix(np.array([[0, 1], [1, 2]]), 3).toarray()
    array([[-1.,  1.,  0.],
           [ 0., -1.,  1.]])
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    m = edges.shape[0]
    rows = np.repeat(np.arange(m), 2)
    cols = edges.ravel()
    vals = np.tile([-1.0, 1.0], m)
    return sps.csr_matrix((vals, (rows, cols)), shape=(m, n))


def edge_vectors(positions: FloatArray, edges: IntArray) -> FloatArray:
    """Return ``y_k = x_head - x_tail`` for every edge.

    Parameters
    ----------
    positions : ndarray, shape (..., n, p)
        Positions (a leading time axis is allowed).
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).

    Returns
    -------
    ndarray, shape (..., m, p)

    Examples
    --------
    >>> edge_vectors(np.array([[0., 0.], [3., 4.]]), np.array([[0, 1]]))
    array([[3., 4.]])
    """
    positions = np.asarray(positions, dtype=float)
    return positions[..., edges[:, 1], :] - positions[..., edges[:, 0], :]


def edge_lengths(positions: FloatArray, edges: IntArray) -> FloatArray:
    """Return ``||y_k||`` for every edge.

    Parameters
    ----------
    positions : ndarray, shape (..., n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).

    Returns
    -------
    ndarray, shape (..., m)
    """
    return np.linalg.norm(edge_vectors(positions, edges), axis=-1)


def bearings(positions: FloatArray, edges: IntArray) -> FloatArray:
    """Return the unit bearings ``z_k = y_k / ||y_k||`` (equation (1)).

    Parameters
    ----------
    positions : ndarray, shape (..., n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).

    Returns
    -------
    ndarray, shape (..., m, p)

    Examples
    --------
    >>> bearings(np.array([[0., 0.], [3., 4.]]), np.array([[0, 1]]))
    array([[0.6, 0.8]])
    """
    y = edge_vectors(positions, edges)
    return y / np.linalg.norm(y, axis=-1, keepdims=True)


def formation_scale(positions: FloatArray) -> FloatArray | float:
    """Return the formation scale ``S = ||x - 1 (x) xbar|| / sqrt(n)``.

    Parameters
    ----------
    positions : ndarray, shape (..., n, p)
        Positions of all robots (a leading time axis gives one value per time).

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> formation_scale(np.array([[1., 0.], [-1., 0.]]))
    1.0
    """
    x = np.asarray(positions, dtype=float)
    centred = x - x.mean(axis=-2, keepdims=True)
    n = x.shape[-2]
    s = np.sqrt((centred**2).sum(axis=(-2, -1)) / n)
    return float(s) if np.ndim(s) == 0 else s


def coincident_edges(positions: FloatArray, edges: IntArray) -> IntArray:
    """Return the edges whose two ends coincide (bearing undefined).

    The one definition of coincident points: closer than
    ``COINCIDENT_RTOL * max(1, max |coordinate|)``
    (:data:`bearingcert.tolerances.COINCIDENT_RTOL`).

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges.

    Returns
    -------
    ndarray of int
        Indices of the coincident edges, in order.

    Examples
    --------
    >>> coincident_edges(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]), np.array([[0, 1], [1, 2]]))
    array([1])
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if not edges.shape[0]:
        return np.zeros(0, dtype=np.int64)
    x = np.asarray(positions, dtype=float)
    scale = max(1.0, float(np.abs(x).max()))
    return np.flatnonzero(edge_lengths(x, edges) <= COINCIDENT_RTOL * scale)


def collision_distance(targets: FloatArray, edges: IntArray) -> float:
    """Edge length below which two neighbours have collided.

    The one definition of a collision: ``COLLISION_RTOL`` times the shortest
    target edge (:data:`bearingcert.tolerances.COLLISION_RTOL`).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Target positions.
    edges : ndarray, shape (m, 2)
        Edges.

    Returns
    -------
    float
        0 for a graph without edges.

    Examples
    --------
    >>> collision_distance(np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[0, 1]]))
    2e-06
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if not edges.shape[0]:
        return 0.0
    return COLLISION_RTOL * float(edge_lengths(targets, edges).min())
