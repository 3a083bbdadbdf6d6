"""Uniqueness (Lemma 1), the rank test, free followers, suggested edges, and the CLI."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest
import sympy as sp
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
    schur_rank,
    smallest_eigenpairs,
)
from bearingcert.rigidity.eigen import ShiftInvertFactor
from bearingcert.graph import bearings
from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
from bearingcert.model import formation_from_dict, load_formation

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


def _leaders_only_layout(n_f: int, seed: int = 3):
    """Three leaders with no edge between them; each follower senses two of them.

    ``B_ff`` is block diagonal and nonsingular (two non-parallel bearings per
    follower), but each leader can move on its own: ``nullity B = 2 * 3``.
    """
    rng = np.random.default_rng(seed)
    leaders = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]])
    followers = rng.uniform(1.0, 8.0, size=(n_f, 2))
    edges = [(3 + i, i % 3) for i in range(n_f)] + [(3 + i, (i + 1) % 3) for i in range(n_f)]
    return np.vstack([leaders, followers]), np.array(edges)


@pytest.mark.parametrize("p", [2, 3])
def test_schur_rank_matches_svd(p):
    # p n_f > DENSE_MAX: the sparse route, whose factorisation the rank test reuses
    lay = delaunay_layout(400, 2, seed=5) if p == 2 else grid_layout(250, 3)
    r = analyze_targets(lay.positions, lay.edges, lay.n_leaders, rigorous=False)
    assert "Schur complement" in r.rank_method and f"{p + 1} trivial motions" in r.rank_method
    B = bearing_laplacian(lay.positions, lay.edges, sparse=False)
    assert r.rigidity_rank == np.linalg.matrix_rank(B) == r.expected_rank
    assert r.infinitesimally_bearing_rigid


def test_schur_rank_is_not_rigid():
    x, e = _leaders_only_layout(320)
    r = analyze_targets(x, e, 3, rigorous=False)
    assert r.unique_numerical and "Schur complement" in r.rank_method
    svd = rigidity_rank(x, e, svd_max=10**6)
    assert "SVD" in svd[1]
    assert r.rigidity_rank == svd[0] == 2 * x.shape[0] - 6
    assert "trivial motions deflated" in r.rank_method
    assert not r.infinitesimally_bearing_rigid


def test_schur_rank_error():
    # a shift far larger than lambda_min(B_ff): the refined solves cannot converge, so the
    # Schur route declines (None) rather than guess, and analyze falls back to eigsh on B
    lay = delaunay_layout(400, 2, seed=5)
    B = bearing_laplacian(lay.positions, lay.edges, sparse=True)
    Bff = follower_block(B, 2, 2)
    assert schur_rank(B, 2, 2, ShiftInvertFactor(Bff, -1e3)) is None
    good = smallest_eigenpairs(Bff, 1, dense_max=0).factor
    assert schur_rank(B, 2, 2, good)[0] == 2 * 400 - 3
    deflated = schur_rank(B, 2, 2, good, leader_positions=lay.positions[:2])
    assert deflated[0] == 2 * 400 - 3 and "3 trivial motions deflated" in deflated[1]


def test_exact_targets_are_lazy():
    calls = []

    def exact():
        calls.append(1)
        return sp.Matrix([[0, 0], [1, 0], [1, 1], [0, 1]])

    x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    assert analyze_targets(x, e, 2, targets_exact=exact).unique is True
    assert len(calls) == 1
    # beyond every proof's limit the exact targets are never formed
    with pytest.warns(NumericalApproximationWarning, match="no rigorous bound"):
        r = analyze_targets(x, e, 2, targets_exact=exact, exact_max=0, verified_max=0,
                            verified_sparse_max=0, exact_null_max=0)
    assert r.unique is None and len(calls) == 1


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
    """Beyond the verified sizes there is no rigorous bound: inconclusive, with a warning."""
    lay = delaunay_layout(3100, 2, seed=1)  # p n_f = 6196 > VERIFIED_MAX
    with pytest.warns(NumericalApproximationWarning, match="no rigorous bound"):
        r = analyze_targets(lay.positions, lay.edges, 2, verified_sparse_max=6000)
    assert r.unique is None and r.exit_code == 3 and r.unique_numerical is True
    assert r.lambda_min_lower_bound is None and "shift-invert" in r.lambda_min_method


def test_large_is_unique_by_the_sparse_verified_bound():
    """Beyond the dense verified size the sparse Cholesky test proves the bound."""
    lay = delaunay_layout(3100, 2, seed=1)  # p n_f = 6196 > VERIFIED_MAX
    r = analyze_targets(lay.positions, lay.edges, 2)
    assert r.unique is True and r.exit_code == 0 and r.bound.method == "verified-sparse"
    assert 0 < r.lambda_min_lower_bound < r.lambda_min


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


# ------------------------------------------- uniqueness proven both ways (issue 9)


def _off_line_spec(h: str) -> dict:
    """Follower 3 at height h over the midpoint of leaders (0, 0) and (2, 0), one edge to each:
    lambda_min(B_ff) = 2 h^2 / (1 + h^2) exactly."""
    return make_spec(robots=[
        {"id": 1, "role": "leader", "target": [0, 0]},
        {"id": 2, "role": "leader", "target": [2, 0]},
        {"id": 3, "role": "follower", "target": [1, h], "initial": [1.5, 0.5]},
    ], edges=[[1, 3], [2, 3]], name=f"off-line-{h}")


def test_is_unique_follower_1e6_off_leader_line():
    """lambda = 2e-12 is below the numerical tolerance 1e-11 ||B_ff||, yet B_ff is provably
    nonsingular: the exact LDL^T is attempted whatever the float value, and proves it."""
    f = formation_from_dict(_off_line_spec("1e-6"))
    r = analyze_rigidity(f)
    exact = 2e-12 / (1 + 1e-12)
    assert not r.unique_numerical and r.lambda_min < r.null_tolerance  # the old rule: NOT UNIQUE
    assert r.unique is True and r.status == "unique" and r.exit_code == 0
    assert r.bound.method == "exact" and r.method.startswith("rigorous lower bound: exact")
    assert 0.99 * exact <= r.lambda_min_lower_bound < exact
    assert r.free_followers == [] and r.suggested_edges == []


def test_is_unique_1e6_cli(tmp_path):
    path = tmp_path / "off.json"
    path.write_text(json.dumps(_off_line_spec("1e-6")))
    res = runner.invoke(app, ["rigidity", str(path), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["status"] == "unique" and d["lambda_min_lower_bound"] > 1.9e-12


def test_is_unique_below_float_resolution():
    """h = 1e-9: lambda = 2e-18 is below the float eigenvalue's rounding level, so no float
    estimate is usable; the exact rank proves B_ff nonsingular and an exact search bounds it."""
    r = analyze_rigidity(formation_from_dict(_off_line_spec("1e-9")))
    exact = 2e-18 / (1 + 1e-18)
    assert r.unique is True and r.exit_code == 0
    assert r.singularity.method == "exact-rank" and r.singularity.singular is False
    assert exact / 2 <= r.lambda_min_lower_bound < exact
    assert "exact search after the exact rank" in r.bound_method


def test_is_not_unique_cycle_exact_null_vector():
    """The shipped cycle: rank 5 < 8 over QQ(sqrt 3), null vectors verified exactly."""
    f = load_formation("cycle")
    r = analyze_rigidity(f)
    assert r.unique is False and r.exit_code == 1 and r.status == "not unique"
    s = r.singularity
    assert s.method == "exact-rank" and s.singular is True and s.settings["field"] == "QQ<sqrt(3)>"
    assert r.null_dimension == 3 and r.null_dimension_exact
    assert r.method.startswith("exact null vector: exact: B_ff has rank 5 < 8 over QQ<sqrt(3)>")
    # independent exact check: sympy's own rank of the exact B_ff, and the float basis is null
    T, nl = f.targets_exact, f.n_leaders
    Bex = sp.zeros(8, 8)
    for t, h in f.edges:
        y = T[h, :] - T[t, :]
        P = sp.eye(2) - y.T * y / (y * y.T)[0]
        for i, j, sgn in ((t, t, 1), (h, h, 1), (t, h, -1), (h, t, -1)):
            if i >= nl and j >= nl:
                Bex[2 * (i - nl):2 * (i - nl) + 2, 2 * (j - nl):2 * (j - nl) + 2] += sgn * P
    assert sp.simplify(Bex).rank(simplify=True) == 5
    Bff = follower_block(bearing_laplacian(f.targets, f.edges, sparse=False), 2, 2)
    assert np.abs(Bff @ s.vectors).max() < 1e-14 and s.vectors.shape == (8, 3)


def _square_plus_dangling():
    """The square with diagonals (unique) plus follower 5 with a single edge to leader 1."""
    x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.], [3., 2.]])
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3], [0, 4]])
    return x, e


def test_is_not_unique_structural_null_vector_beyond_exact_limit():
    """Beyond the exact limit: a follower with one edge slides along it; e_5 (x) y is verified
    exactly by the sparse rational product."""
    x, e = _square_plus_dangling()
    r = analyze_targets(x, e, 2, ids=(1, 2, 3, 4, 5), exact_null_max=0)
    assert r.unique is False and r.exit_code == 1
    assert r.singularity.method == "exact-vector" and not r.null_dimension_exact
    assert "structural (follower 5: a single edge)" in r.method
    assert [ff["id"] for ff in r.free_followers] == [5]


def test_is_not_unique_rounded_float_vector_beyond_exact_limit():
    """Beyond the exact limit, rational targets: the float null vector of the 4-cycle, in reduced
    form and rounded to rationals, satisfies B_ff v = 0 exactly."""
    x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    r = analyze_targets(x, np.array([[0, 1], [1, 2], [2, 3], [3, 0]]), 2, exact_null_max=0)
    assert r.unique is False and r.singularity.method == "exact-vector"
    assert "1 rounded from the float null basis" in r.method
    assert r.singularity.dimension == 1


def test_is_not_unique_only_float_evidence_is_inconclusive(monkeypatch):
    """The cycle beyond the exact limit: irrational targets, no structural null vector: B_ff is
    numerically singular, but nothing is proven either way -> inconclusive (exit 3)."""
    from bearingcert.rigidity import singular

    monkeypatch.setattr(singular, "EXACT_NULL_MAX", 0)
    r = analyze_rigidity(load_formation("cycle"))
    assert r.unique is None and r.status == "inconclusive" and r.exit_code == 3
    assert not r.unique_numerical and r.lambda_min_lower_bound is None
    assert "no exact null vector" in r.method and "targets are irrational" in r.method
    assert r.free_followers and r.null_dimension == 3 and not r.null_dimension_exact  # evidence
    res = runner.invoke(app, ["rigidity", "cycle"])
    assert res.exit_code == 3 and "INCONCLUSIVE" in res.stdout


def test_is_not_unique_transcendental_targets_inconclusive():
    """Targets that are not algebraic (exp(1)) give no exact field: a singular-looking B_ff stays
    inconclusive even for a small formation."""
    data = make_spec(robots=[
        {"id": 1, "role": "leader", "target": [0, 0]},
        {"id": 2, "role": "leader", "target": [1, 0]},
        {"id": 3, "role": "follower", "target": [2, "exp(1)"], "initial": [2, 3]},
        {"id": 4, "role": "follower", "target": [0, 1], "initial": [0, 2]},
    ], edges=[[1, 2], [2, 3], [3, 4], [4, 1]])
    r = analyze_rigidity(formation_from_dict(data))
    assert r.unique is None and r.exit_code == 3
    assert "not algebraic" in r.singularity_method


def test_is_not_unique_requires_rigorous(square):
    """rigorous=False proves nothing: a singular formation is inconclusive, with float evidence."""
    r = analyze_rigidity(load_formation("cycle"), rigorous=False)
    assert r.unique is None and r.singularity is None and r.free_followers
