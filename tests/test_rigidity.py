"""Uniqueness (Lemma 1), the rank test, free followers, suggested edges, and the CLI."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest
from conftest import make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.design.generators import delaunay_layout, grid_layout
from bearingcert.errors import NumericalApproximationWarning, SpecError
from bearingcert.rigidity import (
    analyze_rigidity,
    analyze_targets,
    lambda_min,
    rigidity_from_graph,
    rigidity_rank,
    smallest_eigenpairs,
)
from bearingcert.rigidity.graph import bearings
from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
from bearingcert.spec import formation_from_dict, load_formation

REQUIRED_KEYS = {"name", "n", "m", "dimension", "leaders", "followers", "lambda_min",
                 "lambda_min_lower_bound", "method", "unique", "infinitesimally_bearing_rigid",
                 "free_followers", "suggested_edges"}


def test_square_closed_form(square):
    r = analyze_rigidity(square)
    assert r.lambda_min == pytest.approx(1 - 1 / np.sqrt(2), abs=1e-13)
    assert r.unique is True and r.exit_code == 0 and r.status == "unique"
    assert r.lambda_min_lower_bound <= r.lambda_min <= r.lambda_min_lower_bound * 1.01
    assert r.leaders == [1, 2] and r.followers == [3, 4]


@pytest.mark.parametrize("name, lam", [("paper-case1", 0.102), ("paper-case2", 0.056)])
def test_paper_cases(name, lam):
    """THEORY.md: lambda_min(B_ff) ~ 0.102 (case 1), ~ 0.056 (case 2)."""
    r = analyze_rigidity(load_formation(name))
    assert r.lambda_min == pytest.approx(lam, abs=1e-3)
    assert r.unique is True and r.infinitesimally_bearing_rigid
    assert r.bound.method == "exact"


def test_is_unique_lemma1(square):
    """Unique: B_ff nonsingular, and B_ff x_f = -B_fl x_l recovers exactly the targets."""
    B = bearing_laplacian(square.targets, square.edges, sparse=False)
    xl, xf = square.targets[:2].ravel(), square.targets[2:].ravel()
    solved = np.linalg.solve(B[4:, 4:], -B[4:, :4] @ xl)
    assert np.allclose(solved, xf, atol=1e-12)
    assert analyze_rigidity(square).unique is True


def test_is_not_unique_lemma1():
    """Not unique: moving the followers along a null vector of B_ff keeps every bearing."""
    f = load_formation("cycle")
    r = analyze_rigidity(f)
    assert r.unique is False and r.exit_code == 1 and r.lambda_min_lower_bound is None
    Bff = follower_block(bearing_laplacian(f.targets, f.edges, sparse=False), 2, 2)
    vals, vecs = np.linalg.eigh(Bff)
    moved = f.targets.copy()
    moved[2:] += 0.1 * vecs[:, 0].reshape(-1, 2)
    assert np.abs(moved - f.targets).max() > 0.01
    assert np.allclose(bearings(moved, f.edges), bearings(f.targets, f.edges), atol=1e-12)


def test_cycle_free_followers_and_suggestions():
    f = load_formation("cycle")
    r = analyze_rigidity(f)
    assert r.null_dimension == 3
    assert sorted(ff["id"] for ff in r.free_followers) == [3, 4, 5, 6]
    for ff in r.free_followers:
        d = np.array(ff["directions"])
        assert np.allclose(d @ d.T, np.eye(len(d)), atol=1e-9)
    assert r.suggestions_complete and r.suggested_edges[-1]["null_dimension"] == 0
    # independent check: add the suggested edges to the spec and re-analyse
    data = make_spec(f.spec.model_dump(mode="json"))
    data["edges"] = data["edges"] + [s["edge"] for s in r.suggested_edges]
    fixed = analyze_rigidity(formation_from_dict(data))
    assert fixed.unique is True
    assert fixed.lambda_min == pytest.approx(r.suggested_edges[-1]["lambda_min"], rel=1e-9)


def test_near_degenerate_closed_form():
    """Follower 3 at height h = 1/50 over the midpoint of leaders 2 apart each way: 2 h^2/(4 + h^2)."""
    r = analyze_rigidity(load_formation("near-degenerate"))
    assert r.lambda_min == pytest.approx(2 / 10001, rel=1e-10)
    assert r.unique is True and 0 < r.lambda_min_lower_bound <= r.lambda_min


def test_3d_formation():
    r = analyze_rigidity(load_formation("bipyramid-3d"))
    assert r.dimension == 3 and r.unique is True and r.infinitesimally_bearing_rigid
    assert r.rigidity_rank == 3 * 6 - 4


@pytest.mark.parametrize("x, edges, rigid", [
    # 2-D: triangle (rigid), square cycle (flexible), square + diagonal (rigid)
    ([[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 2], [2, 0]], True),
    ([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1], [1, 2], [2, 3], [3, 0]], False),
    ([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]], True),
    # 3-D: tetrahedron (rigid), triangle (rigid), skew 4-cycle (rigid: 4 bearings in R^3
    # leave only scaling), planar 4-cycle (flexible), path (flexible)
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], True),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 1]], [[0, 1], [1, 2], [2, 0]], True),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]], [[0, 1], [1, 2], [2, 3], [3, 0]], True),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1], [1, 2], [2, 3], [3, 0]], False),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 1]], [[0, 1], [1, 2]], False),
])
def test_rank_known_frameworks(x, edges, rigid):
    x, edges = np.array(x, float), np.array(edges)
    n, p = x.shape
    rank, method = rigidity_rank(x, edges)
    assert (rank == p * n - p - 1) is rigid
    assert rank == np.linalg.matrix_rank(bearing_laplacian(x, edges, sparse=False))
    assert "SVD" in method


@pytest.mark.parametrize("p", [2, 3])
def test_rank_sparse_matches_svd(p):
    lay = grid_layout(150 if p == 2 else 64, p)
    dense = rigidity_rank(lay.positions, lay.edges, svd_max=10**6)
    sparse = rigidity_rank(lay.positions, lay.edges, svd_max=0)
    assert dense[0] == sparse[0] == p * lay.n - p - 1
    assert "eigenvalues" in sparse[1]


def test_dense_and_sparse_lambda_agree():
    lay = delaunay_layout(300, 2, seed=8)
    Bff = follower_block(bearing_laplacian(lay.positions, lay.edges, sparse=True), 2, 2)
    d = smallest_eigenpairs(Bff.toarray(), 3)
    s = smallest_eigenpairs(Bff, 3, dense_max=0)
    assert "dense" in d.method and "shift-invert" in s.method
    assert np.allclose(d.values, s.values, rtol=1e-9, atol=1e-14)
    assert lambda_min(Bff)[0] == pytest.approx(d.value, rel=1e-9)


def test_rigidity_from_graph(square):
    G = nx.Graph([("a", "b"), ("b", "c"), ("c", "d"), ("d", "a"), ("a", "c"), ("b", "d")])
    pos = {"a": (0, 0), "b": (1, 0), "c": (1, 1), "d": (0, 1)}
    r = rigidity_from_graph(G, pos, ["a", "b"])
    assert r.lambda_min == pytest.approx(analyze_rigidity(square).lambda_min, rel=1e-12)
    assert r.followers == ["c", "d"] and r.unique is True


def test_rigidity_from_graph_error():
    G = nx.path_graph(3)
    with pytest.raises(SpecError, match="unknown leader"):
        rigidity_from_graph(G, np.eye(3, 2), [7])
    with pytest.raises(SpecError, match="no follower"):
        rigidity_from_graph(G, np.eye(3, 2), [0, 1, 2])
    with pytest.raises(SpecError, match="share a position"):
        rigidity_from_graph(G, np.zeros((3, 2)), [0])


def test_large_is_inconclusive_with_warning():
    """Beyond the verified size there is no rigorous bound: inconclusive, with a warning."""
    lay = delaunay_layout(3100, 2, seed=1)  # p n_f = 6196 > VERIFIED_MAX
    with pytest.warns(NumericalApproximationWarning, match="no rigorous bound"):
        r = analyze_targets(lay.positions, lay.edges, 2)
    assert r.unique is None and r.exit_code == 3 and r.unique_numerical is True
    assert r.lambda_min_lower_bound is None and "shift-invert" in r.lambda_min_method


def test_not_rigorous_is_inconclusive(square):
    r = analyze_rigidity(square, rigorous=False)
    assert r.unique is None and r.bound is None and r.unique_numerical


def test_report_to_dict(square):
    d = analyze_rigidity(square).to_dict()
    assert REQUIRED_KEYS <= set(d)
    json.dumps(d, allow_nan=False)


runner = CliRunner()


def test_cli_rigidity_json_unique():
    res = runner.invoke(app, ["rigidity", "paper-case1", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert REQUIRED_KEYS <= set(d)
    assert d["unique"] is True and d["lambda_min"] == pytest.approx(0.102, abs=1e-3)


def test_cli_rigidity_json_not_unique():
    res = runner.invoke(app, ["rigidity", "cycle", "--json"])
    assert res.exit_code == 1
    d = json.loads(res.stdout)
    assert d["unique"] is False and len(d["free_followers"]) == 4 and d["suggested_edges"]


def test_cli_rigidity_summary():
    res = runner.invoke(app, ["rigidity", "cycle"])
    assert res.exit_code == 1
    assert "NOT UNIQUE" in res.stdout and "suggested edges" in res.stdout


def test_cli_rigidity_default_and_bad_input(tmp_path):
    assert runner.invoke(app, ["rigidity"]).exit_code == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    res = runner.invoke(app, ["rigidity", str(bad)])
    assert res.exit_code == 2 and "bad.yaml" in res.stderr
