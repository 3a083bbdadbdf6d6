"""Leader selection (issue 22): enumeration against brute force, greedy <= exact <= bound,
the one-leader explanation, the CLI."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.design.leaders import leader_upper_bounds, select_leaders
from bearingcert.errors import ArgumentError
from bearingcert.rigidity import analyze_rigidity, analyze_targets
from bearingcert.rigidity.laplacian import bearing_laplacian
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.tolerances import LEADER_ENUMERATION_MAX

from conftest import make_spec

SMALL = ["square", "triangle-far", "cycle", "paper-case1", "paper-case2", "bipyramid-3d",
         "cube-3d", "near-degenerate"]
runner = CliRunner()


def _brute_force(f, k):
    """Every k-set's lambda_min(B_ff), recomputed independently: a fresh spec with those
    robots as leaders (the spec layer reorders them), its B_ff assembled and eigvalsh'ed."""
    data = f.spec.model_dump(mode="json", exclude_none=True)
    out = {}
    for combo in itertools.combinations(range(f.n), k):
        ids = {str(f.ids[i]) for i in combo}
        robots = [dict(r, role="leader" if str(r["id"]) in ids else "follower",
                       initial=r.get("initial", r["target"])) for r in data["robots"]]
        for r in robots:
            if r["role"] == "leader":
                r.pop("initial")
        g = formation_from_dict({"name": "x", "dimension": f.dimension, "robots": robots,
                                 "edges": data["edges"], "gains": {"a": 1, "b": 1}})
        B = bearing_laplacian(g.targets, g.edges, sparse=False)
        out[tuple(sorted(ids))] = float(np.linalg.eigvalsh(B[g.n_leaders * g.dimension:,
                                                              g.n_leaders * g.dimension:])[0])
    return out


@pytest.mark.parametrize("name", SMALL)
def test_enumeration_greedy_and_bounds_against_brute_force(name):
    f = load_formation(name)
    for k in range(2, f.n):
        brute = _brute_force(f, k)
        best = max(brute.values())
        exact = select_leaders(f, k)
        greedy = select_leaders(f, k, method="greedy")
        assert exact.optimal and exact.method == "enumeration" and exact.sets == len(brute)
        assert exact.lambda_min == pytest.approx(best, rel=1e-9, abs=1e-12)
        key = tuple(sorted(str(v) for v in exact.leaders))
        assert brute[key] == pytest.approx(exact.lambda_min, rel=1e-9, abs=1e-12)
        # greedy <= exact <= every bound (the bounds hold for every set)
        assert greedy.lambda_min <= best + 1e-12 and not greedy.optimal
        assert greedy.optimality_gap >= 0
        for bound in exact.bounds.values():
            assert best <= bound
        assert exact.upper_bound == min(exact.bounds.values())


def test_bounds_closed_form_and_keep():
    B = np.diag(np.arange(8.0))  # four "robots" in p = 2, blocks {0,1}, {2,3}, {4,5}, {6,7}
    b = leader_upper_bounds(B, 2, 2)
    # interlacing: lambda_5 = 4; diagonal: the third smallest block minimum, 4
    assert b["interlacing"] == pytest.approx(4.0) and b["diagonal"] == pytest.approx(4.0)
    # keep robot 3 (block {6, 7}): B_S = diag(0..5), one more leader: lambda_3(B_S) = 2
    kept = leader_upper_bounds(B, 2, 2, keep=[3])
    assert kept["interlacing"] == pytest.approx(2.0) and kept["diagonal"] == pytest.approx(2.0)


def test_keep_and_greedy_beyond_the_enumeration_limit():
    f = load_formation("paper-case1")
    s = select_leaders(f, 3, keep=[1])
    assert 1 in s.leaders and s.sets == 21 and s.keep == [1]
    brute = _brute_force(f, 3)
    assert s.lambda_min == pytest.approx(max(v for k, v in brute.items() if "1" in k), rel=1e-9)
    g = select_leaders(f, 4, enumeration_max=10)  # 70 sets > 10: auto falls back to greedy
    assert g.method == "greedy" and not g.optimal and g.evaluated < 70
    assert g.optimality_gap == pytest.approx(g.upper_bound - g.lambda_min)
    with pytest.raises(ArgumentError, match="exceed enumeration_max"):
        select_leaders(f, 4, method="exact", enumeration_max=10)


def test_chosen_set_is_proven_by_the_rigidity_analysis():
    s = select_leaders("paper-case1", 2)
    assert s.leaders == [4, 7] and s.status == "unique" and s.exit_code == 0
    assert 0 < s.lambda_min_lower_bound <= s.lambda_min
    assert s.rigidity.leaders == [4, 7] and s.rigidity.bound.proven
    assert s.lambda_min > s.baseline_lambda_min  # the paper's leaders 1, 2: 0.102
    json.dumps(s.to_dict(), allow_nan=False)


def test_cycle_has_no_good_pair_and_says_so():
    s = select_leaders("cycle", 2)
    # the cycle is not infinitesimally bearing rigid: lambda_5(B) = 0, no pair fixes it
    assert s.upper_bound < 1e-10 and s.status == "not unique" and s.exit_code == 1


@pytest.mark.parametrize("k", [0, 1])
def test_fewer_than_two_leaders_is_refused_with_the_reason(k):
    with pytest.raises(ArgumentError, match="at least two leaders") as err:
        select_leaders("square", k)
    assert "scaling" in str(err.value)


def _one_leader_square():
    return formation_from_dict(make_spec(robots=[
        {"id": 1, "role": "leader", "target": [0, 0]},
        {"id": 2, "role": "follower", "target": [1, 0], "initial": [1.1, 0]},
        {"id": 3, "role": "follower", "target": [1, 1], "initial": [1.3, 1.4]},
        {"id": 4, "role": "follower", "target": [0, 1], "initial": [-0.2, 1.3]},
    ], name="one-leader"))


def test_one_leader_says_a_second_leader_is_needed():
    f = _one_leader_square()
    assert f.m == 6  # the complete graph: no edge is missing, yet B_ff is singular
    r = analyze_rigidity(f)
    assert r.unique is False and r.suggested_edges == [] and not r.suggestions_complete
    lead = r.leader_suggestion
    assert lead["edges_can_fix"] is False and "a second leader, at another target, is needed" in lead["summary"]
    assert "scaling" in lead["reason"]
    # the free motion is the scaling about the leader: v_i = x*_i - x*_1
    v = np.array([ff["directions"][0] for ff in r.free_followers])
    x = f.targets[1:] - f.targets[0]
    assert np.allclose(np.abs(np.sum(v * x / np.linalg.norm(x, axis=1)[:, None], axis=1)), 1)
    # the suggested robot is the best of the three two-leader sets keeping robot 1
    best = select_leaders(f, 2, keep=[1])
    assert lead["add_leaders"] == [v for v in best.leaders if v != 1] == [3]
    assert lead["lambda_min_after"] == pytest.approx(best.lambda_min, rel=1e-12)
    assert "second leader" in r.reason and "make robot 3 a leader" in r.reason


def test_zero_leaders_and_coincident_leaders():
    x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    r = analyze_targets(x, e, 0)
    assert r.unique is False and r.suggested_edges == []
    assert r.leader_suggestion["distinct_leader_targets"] == 0
    assert len(r.leader_suggestion["add_leaders"]) == 2
    assert analyze_targets(x, e, 2).leader_suggestion is None


def test_cli_rigidity_one_leader(tmp_path):
    path = tmp_path / "one.json"
    path.write_text(json.dumps(_one_leader_square().spec.model_dump(mode="json",
                                                                    exclude_none=True)))
    res = runner.invoke(app, ["rigidity", str(path)])
    assert res.exit_code == 1
    assert "no edge can fix" in res.stdout and "make robot 3 a leader" in res.stdout
    assert "suggested edges" not in res.stdout
    res = runner.invoke(app, ["rigidity", str(path), "--json"])
    d = json.loads(res.stdout)
    assert d["leader_suggestion"]["add_leaders"] == [3] and d["suggested_edges"] == []


def test_cli_design_leaders():
    res = runner.invoke(app, ["design", "paper-case1", "--leaders", "2", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["leaders"] == [4, 7] and d["optimal"] and d["sets"] == 28
    assert d["lambda_min_lower_bound"] <= d["lambda_min"] <= d["upper_bound"]
    res = runner.invoke(app, ["design", "paper-case1", "--leaders", "4", "--method", "greedy"])
    assert res.exit_code == 0 and "gap" in res.stdout and "greedy" in res.stdout
    res = runner.invoke(app, ["design", "cycle", "--leaders", "2"])
    assert res.exit_code == 1 and "NOT UNIQUE" in res.stderr


@pytest.mark.parametrize("args, words", [
    (["--leaders", "1"], "at least two leaders"),
    (["--leaders", "9"], "between 2 and n - 1"),
    (["--leaders", "2", "--edges", "3"], "--leaders chooses roles"),
    (["--leaders", "2", "--keep", "9"], "unknown robot id"),
    (["--leaders", "2", "--method", "best"], "unknown leader-selection method"),
    (["--method", "greedy"], "apply to --leaders"),
])
def test_cli_design_leaders_bad_input(args, words):
    res = runner.invoke(app, ["design", "square", *args])
    assert res.exit_code == 2, res.output
    assert words in res.stderr and "Traceback" not in res.output
    assert len(res.stderr.strip().splitlines()) == 1


def test_readme_documents_design_leaders():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `bearingcert design")
               and "--leaders K" in line)
    assert f"{LEADER_ENUMERATION_MAX:,}" in row
    claim = re.search(r"--leaders 2` enumerates the (\d+) pairs and finds robots (\d+) and (\d+),\s*"
                      r"`lambda_min = ([\d.]+)`", readme)
    s = select_leaders("paper-case1", 2)
    assert int(claim.group(1)) == s.sets and [int(claim.group(2)), int(claim.group(3))] == s.leaders
    assert float(claim.group(4)) == pytest.approx(s.lambda_min, abs=5e-5)


def test_cli_design_leaders_refuses_beyond_the_dense_size():
    res = runner.invoke(app, ["design", "grid-1000", "--leaders", "2"])
    assert res.exit_code == 2 and "p*n = 2000 exceeds" in res.stderr
    assert "grid-1000" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_theory_figures_paper_case1():
    """docs/theory.md 17.3: K = 2 optimum 0.1718 (interlacing 0.4628, diagonal 1.191);
    K = 4: greedy 0.884, optimum 1.070, bound 1.191."""
    two = select_leaders("paper-case1", 2)
    assert two.bounds["interlacing"] == pytest.approx(0.4628, abs=5e-5)
    assert two.bounds["diagonal"] == pytest.approx(1.191, abs=5e-4)
    exact, greedy = select_leaders("paper-case1", 4), select_leaders("paper-case1", 4, method="greedy")
    assert exact.lambda_min == pytest.approx(1.070, abs=5e-4)
    assert greedy.lambda_min == pytest.approx(0.884, abs=5e-4)
    assert greedy.upper_bound == pytest.approx(1.191, abs=5e-4)
    assert greedy.optimality_gap == pytest.approx(0.307, abs=5e-4)
