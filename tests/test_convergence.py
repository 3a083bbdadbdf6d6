"""One meaning of "converged": the regularisation floor and the test simulate, certify and the
campaigns share (bearingcert.checks.convergence)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bearingcert as bc
from bearingcert.checks.convergence import Floor, convergence, end_test, regularisation_floor
from bearingcert.model.loader import formation_from_dict
from bearingcert.tolerances import CONVERGENCE_RTOL, FLOOR_FACTOR


@pytest.fixture(scope="module")
def case1():
    return bc.load_formation("paper-case1")


def _linear_floor(f, t: float, eps: float) -> float:
    """The floor by a second method: the closed loop linearised at the target,
    ``de_f/dt = psi_f(x*, t) - k(t) Ltilde_ff e_f`` with ``k = a + b psitilde^2 / eps`` and
    ``Ltilde`` the bearing Laplacian weighted by ``1 / ||x*_j - x*_i||``; paper-case1's psi
    written out by hand (``0.5 sin(i x_d) / (t + 1)``, ``psitilde = 1 / (t + 1)``)."""
    nl, p = f.n_leaders, f.dimension
    x = f.targets
    nf = f.n - nl
    L = np.zeros((nf * p, nf * p))
    for i, j in f.edges:
        d = x[j] - x[i]
        r = np.linalg.norm(d)
        P = (np.eye(p) - np.outer(d, d) / r**2) / r
        for u, v in ((i, j), (j, i)):
            if u >= nl:
                a = (u - nl) * p
                L[a:a + p, a:a + p] += P
                if v >= nl:
                    b = (v - nl) * p
                    L[a:a + p, b:b + p] -= P
    ids = [f.ids[k] for k in range(nl, f.n)]
    psi = np.concatenate([0.5 * np.sin(i * x[nl + q]) / (t + 1) for q, i in enumerate(ids)])
    a, b = f.gains
    k = a + b * (1.0 / (t + 1)) ** 2 / eps
    return float(np.linalg.norm(np.linalg.solve(k * L, psi)))


def test_the_floor_is_where_the_simulation_settles(case1):
    # the figures: ||e|| rises from 2.9e-5 at t = 2 to 2.0e-3 at t = 300 (eps = 1e-6)
    traj = bc.simulate(case1, horizon=300, points=301)
    fl = regularisation_floor(case1, traj.t)
    for when in (2.0, 100.0, 300.0):
        k = int(np.argmin(abs(traj.t - when)))
        sim, est = float(traj.error_norm[k]), float(fl.at(traj.t[k])[0])
        assert abs(est - sim) <= 0.01 * sim, (when, est, sim)
    assert f"{fl.at(2.0)[0]:.2g}" == "2.9e-05" and f"{fl.at(300.0)[0]:.2g}" == "0.002"


def test_the_floor_agrees_with_the_linearised_closed_loop(case1):
    # with eps = 1e-8 the bearing errors at the floor are far below sqrt(eps): the closed
    # loop is linear there, and its equilibrium is a linear solve
    for t in (10.0, 300.0):
        est = regularisation_floor(case1, t, eps=1e-8).value[0]
        lin = _linear_floor(case1, t, 1e-8)
        assert abs(est - lin) <= 0.01 * lin, (t, est, lin)
    # the floor shrinks with eps: 100 x smaller eps, the gain b psitilde^2 / eps dominates
    hi = regularisation_floor(case1, 300.0, eps=1e-6).value[0]
    lo = regularisation_floor(case1, 300.0, eps=1e-8).value[0]
    assert 50 < hi / lo < 100


def test_simulate_and_certify_say_the_same_about_a_start_at_the_floor(case1):
    # a start near the target: ||e(T)|| sits at the floor (3e-4), above 1e-3 ||e(0)|| = 6.9e-5
    # (the relative test alone says "not converged"), within twice the floor
    x0 = case1.targets[case1.n_leaders:] + 0.02
    traj = bc.simulate(case1, x0=x0, horizon=30)
    rep = bc.analyze_trajectory(traj, case1, box_check=False)
    assert traj.final_error > CONVERGENCE_RTOL * traj.error_norm[0]
    assert rep.converged and rep.regularisation_floor is not None
    assert rep.convergence_threshold == pytest.approx(FLOOR_FACTOR * rep.regularisation_floor)
    assert not convergence(traj.t, traj.error_norm).converged      # without the floor
    from bearingcert.certificate.promise import motion_check

    check = motion_check(case1, traj, False)
    assert check.status == "pass" and "regularisation floor" in check.message
    assert check.values["floor"] == pytest.approx(rep.regularisation_floor)


def test_a_run_that_has_not_settled_is_not_converged_even_with_a_floor(case1):
    traj = bc.simulate(case1, horizon=1.0, points=51)
    rep = bc.analyze_trajectory(traj, case1, box_check=False)
    assert not rep.converged and rep.final_error > 100 * rep.regularisation_floor
    from bearingcert.certificate.promise import motion_check

    assert motion_check(case1, traj, False).status == "fail"


def test_no_floor_without_disturbance_moving_leaders_or_exact_law():
    sq = bc.load_formation("square")
    assert regularisation_floor(sq, 10.0, eps=0.0) is None          # law (3) exactly: 0
    assert regularisation_floor(bc.load_formation("paper-case2"), 10.0) is None   # moving
    spec = bc.load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    spec["dynamics"] = {"default": ["0", "0"]}
    spec["bound"] = "0"
    assert regularisation_floor(formation_from_dict(spec), 10.0) is None
    # the plain law (b = 0) has a floor: psi against the gain a alone; in the linear regime the
    # ratio is the gains' (a + b psitilde^2 / eps) / a = (20 + 2 (0.1/11)^2 / 1e-6) / 20
    plain = regularisation_floor(sq, 10.0, law="plain").value[0]
    comp = regularisation_floor(sq, 10.0).value[0]
    assert plain / comp == pytest.approx((20 + 2 * (0.1 / 11) ** 2 / 1e-6) / 20, rel=0.02)


def test_floor_interpolation_is_nan_outside_its_samples():
    fl = Floor(np.array([1.0, 2.0]), np.array([1e-3, 3e-3]), "given")
    v = fl.at(np.array([0.5, 1.5, 2.5]))
    assert math.isnan(v[0]) and v[1] == pytest.approx(2e-3) and math.isnan(v[2])
    one = Floor(np.array([5.0]), np.array([1e-3]), "given")
    assert one.at(5.0)[0] == 1e-3 and math.isnan(one.at(4.0)[0])
    # where the floor is unknown the relative test alone applies
    t = np.array([0.0, 4.0, 5.0])
    c = convergence(t, np.array([1.0, 1.5e-3, 1.5e-3]), one)
    assert c.converged and c.convergence_time == 5.0 and c.floor_limited
    assert not convergence(t, np.array([1.0, 1e-4, np.nan]), one).converged


def test_end_test_is_convergence_s_verdict():
    # the campaign's per-sample verdict against the full test, on runs with and without a floor
    # (one sample at the end, or interpolated), NaN in the error or the floor
    rng = np.random.default_rng(3)
    for k in range(300):
        t = np.sort(rng.uniform(0.0, 10.0, int(rng.integers(1, 20))))
        e = np.abs(rng.normal(size=t.size)) * 10.0 ** rng.uniform(-4, 0, t.size)
        if k % 7 == 0 and t.size > 1:   # not at t[0]: a NaN threshold is never equal to itself
            e[rng.integers(1, t.size)] = np.nan
        floor = [None, Floor(t[-1:].copy(), np.array([[np.nan, 1e-3, 1e-5][k % 3]]), "given"),
                 Floor(np.array([0.0, 5.0, 11.0]), np.array([1e-4, np.nan, 2e-3]), "given")][k % 3]
        c = convergence(t, e, floor)
        assert end_test(t, e, floor) == (c.converged, c.threshold, c.floor_at_end)
