"""Assumptions 1, 2, 4 and convergence figures along simulated trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_spec

from bearingcert.checks.trajectory import (
    analyze_trajectory,
    convergence_metrics,
    psi_along_trajectory,
)
from bearingcert.simulation import simulate
from bearingcert.model import formation_from_dict, load_formation


def test_convergence_metrics_closed_form():
    t = np.linspace(0, 10, 1001)
    e = 3.0 * np.exp(-0.8 * t) + 1e-8
    m = convergence_metrics(t, e)
    assert m["empirical_rate"] == pytest.approx(0.8, rel=1e-4)
    # transient ends at 3 exp(-0.8 t) = 0.3, settles at 3 exp(-0.8 t) = 0.06
    assert m["transient_end"] == pytest.approx(math.log(10) / 0.8, abs=0.011)
    assert m["settling_time"] == pytest.approx(math.log(50) / 0.8, abs=0.011)
    assert m["max_error_after_transient"] == pytest.approx(0.3, rel=0.01)
    assert m["converged"] and m["bounded"]
    assert m["max_sq_error_last_half"] == pytest.approx(e[500] ** 2)


def test_convergence_metrics_not_converged():
    t = np.linspace(0, 10, 101)
    m = convergence_metrics(t, 1.0 + 0.1 * t)
    assert not m["converged"] and not m["bounded"]
    assert m["settling_time"] is None and m["transient_end"] is None


def test_paper_case1_report():
    f = load_formation("paper-case1")
    traj = simulate(f, horizon=10, points=201)
    rep = analyze_trajectory(traj, f)
    assert rep.final_error == traj.final_error < 1e-3
    assert rep.converged and rep.assumption2_holds and rep.assumption4_holds
    assert rep.assumption1_holds is True
    assert "sampled" in rep.assumption1_method and "interval" in rep.assumption1_method
    assert rep.sigma_source.startswith("posterior")
    direct = min(traj.min_edge_length.min(), traj.step_min_edge_length.min())
    assert rep.sigma == rep.min_edge_length == direct
    # S0 = S(0) from the paper's initial points, independently
    x0 = f.initial
    assert rep.S0 == pytest.approx(np.sqrt(((x0 - x0.mean(0)) ** 2).sum() / f.n), rel=1e-12)
    assert rep.empirical_rate > 0
    d = rep.to_dict()
    assert d["assumption1_box"]["holds"] is True and "definitions" in d


def test_psi_along_trajectory_closed_form():
    f = load_formation("paper-case1")
    t = np.array([0.0, 2.0])
    x = np.stack([f.initial, f.targets])
    vals = psi_along_trajectory(f, t, x)
    for k, i in enumerate(range(3, 9)):
        xi = x[1, f.n_leaders + k]
        ref = 0.5 * np.hypot(np.sin(i * xi[0]), np.sin(i * xi[1])) / 3.0
        assert vals[1, k] == pytest.approx(ref, rel=1e-13)


def test_assumption1_violation(square_dict):
    spec = make_spec(square_dict, dynamics={"default": ["2", "0"]}, bound="1")
    f = formation_from_dict(spec)
    traj = simulate(f, horizon=2, points=21)
    rep = analyze_trajectory(traj, f)
    assert rep.assumption1_holds is False and not rep.assumption1_grid_holds
    assert rep.assumption1_grid_worst == pytest.approx(1.0, abs=1e-12)  # ||psi|| - bound = 2 - 1
    assert rep.assumption1_box["holds"] is False


def test_assumption2_violation(square_dict):
    # followers start bunched near the leaders' midpoint: the formation must grow
    spec = make_spec(square_dict)
    spec["robots"][2]["initial"] = [0.6, 0.2]
    spec["robots"][3]["initial"] = [0.4, 0.3]
    f = formation_from_dict(spec)
    traj = simulate(f, horizon=5, points=51)
    rep = analyze_trajectory(traj, f)
    x0 = f.initial
    S0 = np.sqrt(((x0 - x0.mean(0)) ** 2).sum() / 4)
    assert rep.S0 == pytest.approx(S0, rel=1e-12)
    assert not rep.assumption2_holds
    assert rep.assumption2_first_violation is not None and rep.assumption2_first_violation > 0
    # the unit square's scale is sqrt(1/2): the excess tends to sqrt(1/2) - S0
    assert rep.max_scale == pytest.approx(math.sqrt(0.5), abs=1e-3)
    assert rep.assumption2_max_excess == pytest.approx(math.sqrt(0.5) - S0, abs=1e-3)


def test_assumption2_with_spec_s0(square_dict):
    spec = make_spec(square_dict, S0=[0.5, 2.0])
    spec["robots"][2]["initial"] = [0.6, 0.2]
    spec["robots"][3]["initial"] = [0.4, 0.3]
    f = formation_from_dict(spec)
    rep = analyze_trajectory(simulate(f, horizon=3, points=31), f)
    assert rep.S0 == 2.0 and "upper end" in rep.S0_source
    assert rep.assumption2_holds


def test_assumption4_violation(square_dict):
    # the followers start swapped (every edge > 0.5 at t = 0, so sigma = 0.5 is not refuted
    # by the spec) and pass close to each other on the way: ||y_34|| dips below sigma
    spec = make_spec(square_dict, sigma=0.5)
    spec["robots"][2]["initial"] = [-0.3, 2]
    spec["robots"][3]["initial"] = [2.3, 2]
    f = formation_from_dict(spec)
    traj = simulate(f, horizon=3, points=31)
    rep = analyze_trajectory(traj, f)
    assert not rep.assumption4_holds
    assert rep.sigma == 0.5 and rep.sigma_source == "spec sigma"
    assert rep.min_edge_length < 0.5
    assert set(rep.min_edge) == {3, 4}


def test_assumption4_sigma_interval_and_auto(square_dict):
    f = formation_from_dict(make_spec(square_dict, sigma=[0.2, 5.0]))
    traj = simulate(f, horizon=3, points=31)
    rep = analyze_trajectory(traj, f)
    assert rep.sigma == 0.2 and "lower end" in rep.sigma_source
    assert rep.assumption4_holds == bool(rep.min_edge_length > 0.2)
    auto = analyze_trajectory(traj, formation_from_dict(make_spec(square_dict)))
    assert auto.sigma == auto.min_edge_length and auto.assumption4_holds


def test_moving_leaders_report():
    f = load_formation("paper-case2")
    traj = simulate(f, horizon=12, points=121)
    rep = analyze_trajectory(traj, f)
    assert rep.moving_leaders and rep.bounded
    half = traj.t >= 6.0
    assert rep.max_sq_error_last_half == pytest.approx((traj.error_norm[half] ** 2).max())
    # leaders track their moving targets: their errors are integration error only
    assert traj.errors[:, :2].max() < 1e-5


def test_box_check_skipped_is_not_a_pass():
    f = load_formation("paper-case1")
    rep = analyze_trajectory(simulate(f, horizon=2, points=21), f, box_check=False)
    assert rep.assumption1_holds is None and rep.assumption1_grid_holds
    assert rep.assumptions_hold is None
