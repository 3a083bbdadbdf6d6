"""Topology design: the SDP relaxation against brute force and THEORY.md's figure."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.design.topology import (
    candidate_pairs,
    design_topology,
    edge_contributions,
    exhaustive_topology,
)
from bearingcert.errors import SpecError
from bearingcert.rigidity.laplacian import formation_follower_block
from bearingcert.model import load_formation


def test_edge_contributions_sum_to_follower_block():
    f = load_formation("paper-case1")
    B_ff = formation_follower_block(f, sparse=False)
    np.testing.assert_allclose(edge_contributions(f.targets, f.edges, f.n_leaders).sum(axis=0),
                               B_ff, atol=1e-14)


def test_candidate_pairs():
    f = load_formation("paper-case1")
    pairs = candidate_pairs(f.targets, f.n_leaders, 6.5)
    # THEORY.md: 21 pairs closer than 6.5, one of them the leader pair, which never enters B_ff
    d = np.linalg.norm(f.targets[:, None] - f.targets[None], axis=-1)
    close = [(i, j) for i in range(8) for j in range(i + 1, 8) if d[i, j] < 6.5]
    assert len(close) == 21 and len(pairs) == 20
    assert all(j >= f.n_leaders for _, j in pairs)


def test_design_topology_matches_exhaustive_case1():
    f = load_formation("paper-case1")
    design = design_topology(f, 13, radius=6.5)
    best, _ = exhaustive_topology(f, 13, radius=6.5)
    # THEORY.md: the exhaustive optimum is about 0.191, with fewer edges than the 15 of case 1
    assert best == pytest.approx(0.191, abs=5e-4)
    assert design.lambda_min == pytest.approx(best, rel=1e-9)
    assert design.lambda_min <= design.relaxation_bound * (1 + 1e-6) + 1e-9
    assert design.m == 14 and design.baseline_m == 15
    assert design.kappa1 < design.baseline_kappa1
    # the design's own B_ff, recomputed from its formation, has the reported lambda_min
    B_ff = formation_follower_block(design.formation, sparse=False)
    assert np.linalg.eigvalsh(B_ff)[0] == pytest.approx(design.lambda_min, rel=1e-12)


@pytest.mark.parametrize("budget", [6, 8, 10])
def test_relaxation_bounds_every_choice(budget):
    f = load_formation("paper-case2")
    design = design_topology(f, budget)
    best, _ = exhaustive_topology(f, budget)
    assert design.lambda_min <= best * (1 + 1e-9) + 1e-12
    assert best <= design.relaxation_bound * (1 + 1e-6) + 1e-9


def test_design_topology_error():
    f = load_formation("paper-case2")
    with pytest.raises(SpecError, match="budget 99"):
        design_topology(f, 99)


def test_design_cli(tmp_path):
    out = tmp_path / "designed.yaml"
    result = CliRunner().invoke(app, ["design", "paper-case1", "--edges", "13", "--radius", "6.5",
                                      "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["lambda_min"] == pytest.approx(0.19098, abs=1e-4)
    designed = load_formation(out)
    assert designed.m == doc["m"] == 14
    assert yaml.safe_load(out.read_text())["name"] == "paper-case1-designed"


# ------------------------------------------------------- rounding repaired, NOT UNIQUE said loudly


def _ring(n: int = 20, radius: float = 2.5) -> dict:
    """``n`` robots on a circle, leaders 1 and 2 adjacent, the ring's sides as edges."""
    import math

    robots = []
    for k in range(n):
        th = 2 * math.pi * k / n
        pos = [round(radius * math.cos(th), 6), round(radius * math.sin(th), 6)]
        robot = {"id": k + 1, "role": "leader" if k < 2 else "follower", "target": pos}
        if k >= 2:
            robot["initial"] = [pos[0] + 0.1, pos[1] - 0.1]
        robots.append(robot)
    return {"name": "ring", "dimension": 2, "robots": robots,
            "edges": [[k + 1, (k + 1) % n + 1] for k in range(n)], "gains": {"a": 10, "b": 1}}


def test_rounding_repairs_a_singular_choice():
    """A 20-robot ring with 40 edges within range 3: largest-weight rounding alone leaves B_ff
    singular (lambda_min ~ 1e-15, the relaxation bound 0.00099); the swaps repair it."""
    from bearingcert.design.topology import _relaxation
    from bearingcert.model import formation_from_dict

    f = formation_from_dict(_ring())
    pairs = candidate_pairs(f.targets, f.n_leaders, 3.0)
    contrib = edge_contributions(f.targets, pairs, f.n_leaders)
    weights, bound, _ = _relaxation(contrib, 40)
    plain = np.zeros(len(pairs), dtype=bool)
    plain[np.argsort(-weights, kind="stable")[:40]] = True
    assert np.linalg.eigvalsh(contrib[plain].sum(axis=0))[0] < 1e-12  # the rounding alone
    design = design_topology(f, 40, radius=3.0)
    assert design.status == "unique" and design.lambda_min > 0.5 * bound
    assert design.lambda_min <= bound * (1 + 1e-6)


def test_design_cli_says_not_unique_loudly(tmp_path):
    from bearingcert.model import load_formation as load

    spec = tmp_path / "ring.yaml"
    spec.write_text(yaml.safe_dump(_ring(radius=5.0)))
    out = tmp_path / "designed.yaml"
    res = CliRunner().invoke(app, ["design", str(spec), "--edges", "18", "--out", str(out)])
    assert res.exit_code == 1
    assert "NOT UNIQUE" in res.stderr and "NOT UNIQUE" in res.stdout
    assert "marked NOT UNIQUE" in res.stdout
    assert out.read_text().startswith("# NOT UNIQUE")
    assert load(out).m == 19  # still written, for the user to repair


def test_design_reports_kappa2_for_moving_leaders():
    res = CliRunner().invoke(app, ["design", "paper-case2", "--edges", "8"])
    assert res.exit_code == 0, res.output
    assert "kappa2" in res.stdout and "kappa1" not in res.stdout
    doc = json.loads(CliRunner().invoke(app, ["design", "paper-case2", "--edges", "8",
                                              "--json"]).stdout)
    assert doc["kappa_applicable"] == "kappa2" and doc["moving_leaders"] is True
    assert doc["kappa2"] == pytest.approx(2 * doc["kappa1"])
    assert doc["status"] == "unique"
