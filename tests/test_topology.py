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
from bearingcert.spec import load_formation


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
