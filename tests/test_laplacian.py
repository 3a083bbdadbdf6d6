"""Bearing Laplacian assembly: closed forms, dense vs sparse, invariants, a naive reference."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps

from bearingcert.design.generators import delaunay_layout
from bearingcert.rigidity.laplacian import (
    bearing_laplacian,
    bearing_rigidity_matrix,
    follower_block,
    follower_ordering,
    formation_follower_block,
    laplacian_row_bound,
    nested_dissection_order,
    partition_laplacian,
    projection_blocks,
)


def naive_laplacian(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Reference assembly with a Python loop over edges (THEORY.md definition)."""
    n, p = x.shape
    B = np.zeros((n * p, n * p))
    for i, j in edges:
        z = (x[j] - x[i]) / np.linalg.norm(x[j] - x[i])
        P = np.eye(p) - np.outer(z, z)
        for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            B[a * p:(a + 1) * p, b * p:(b + 1) * p] += s * P
    return B


def test_square_closed_form(square):
    Bff = formation_follower_block(square, sparse=False)
    assert np.linalg.eigvalsh(Bff)[0] == pytest.approx(1 - 1 / np.sqrt(2), abs=1e-14)


@pytest.mark.parametrize("p", [2, 3])
def test_laplacian_matches_naive_loop(p):
    lay = delaunay_layout(40, p, seed=p)
    B = bearing_laplacian(lay.positions, lay.edges, sparse=False)
    assert np.abs(B - naive_laplacian(lay.positions, lay.edges)).max() < 1e-13


@pytest.mark.parametrize("p", [2, 3])
def test_laplacian_invariants(p):
    lay = delaunay_layout(120, p, seed=7)
    x = lay.positions
    B = bearing_laplacian(x, lay.edges, sparse=True)
    n = x.shape[0]
    assert abs(B - B.T).max() == 0
    assert np.abs(B @ x.ravel()).max() < 1e-12 * np.abs(x).max()
    ones = np.kron(np.ones((n, 1)), np.eye(p))
    assert np.abs(B @ ones).max() < 1e-12
    assert np.linalg.eigvalsh(B.toarray())[0] > -1e-12


def test_dense_and_sparse_agree():
    lay = delaunay_layout(400, 2, seed=3)  # p n = 800 > DENSE_MAX: sparse by default
    Bs = bearing_laplacian(lay.positions, lay.edges)
    Bd = bearing_laplacian(lay.positions, lay.edges, sparse=False)
    assert sps.issparse(Bs) and isinstance(Bd, np.ndarray)
    assert np.array_equal(Bs.toarray(), Bd)
    Ff = follower_block(Bs, 2, 2)
    assert np.array_equal(Ff.toarray(), Bd[4:, 4:])


def test_partition_blocks_reassemble(square):
    B = bearing_laplacian(square.targets, square.edges, sparse=False)
    ll, lf, fl, ff = partition_laplacian(B, 2, 2)
    assert np.array_equal(np.block([[ll, lf], [fl, ff]]), B)
    assert np.array_equal(lf, fl.T)


def test_projection_blocks_are_projections():
    lay = delaunay_layout(30, 3, seed=1)
    P = projection_blocks(lay.positions, lay.edges)
    assert np.abs(P @ P - P).max() < 1e-14
    assert np.allclose(np.trace(P, axis1=1, axis2=2), 2.0)


def test_rigidity_matrix_gram_is_weighted_laplacian():
    lay = delaunay_layout(25, 2, seed=2)
    x, e = lay.positions, lay.edges
    R = bearing_rigidity_matrix(x, e).toarray()
    w = 1.0 / np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1) ** 2
    n, p = x.shape
    ref = np.zeros((n * p, n * p))
    for k, (i, j) in enumerate(e):
        ref += w[k] * naive_laplacian(x, np.array([[i, j]]))
    assert np.abs(R.T @ R - ref).max() < 1e-13
    assert np.linalg.matrix_rank(R) == np.linalg.matrix_rank(naive_laplacian(x, e))


def test_row_bound_is_norm_bound():
    lay = delaunay_layout(60, 2, seed=5)
    B = bearing_laplacian(lay.positions, lay.edges, sparse=True)
    assert laplacian_row_bound(B) >= np.linalg.norm(B.toarray(), 2)


def test_nested_dissection_is_permutation_and_preserves_spectrum():
    lay = delaunay_layout(500, 2, seed=4)
    order = nested_dissection_order(lay.positions, lay.edges)
    assert np.array_equal(np.sort(order), np.arange(500))
    dof = follower_ordering(lay.positions, lay.edges, 2)
    assert np.array_equal(np.sort(dof), np.arange(2 * 498))
    Bff = follower_block(bearing_laplacian(lay.positions, lay.edges, sparse=True), 2, 2)
    a = np.linalg.eigvalsh(Bff.toarray())[:3]
    b = np.linalg.eigvalsh(Bff[dof][:, dof].toarray())[:3]
    assert np.allclose(a, b, atol=1e-13)
