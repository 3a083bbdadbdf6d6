"""The compensation-free invariant-ball certificate (bearingcert.proofs.ball)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bearingcert.proofs.ball import (
    ball_envelope,
    compensation_free_certificate,
    edge_length_bounds,
    follower_edges,
)
from bearingcert.rigidity import analyze_rigidity
from bearingcert.simulation import Simulator
from bearingcert.model import formation_from_dict, load_formation
from conftest import make_spec

LAM_SQUARE = 1 - math.sqrt(2) / 2


def test_compensation_free_certificate_square_closed_form(square):
    """r_sigma = 1/sqrt(2) (diagonal follower edge length 1, c = sqrt(2)); r_min solves
    a lam r / (2 (sqrt(2) + r)) = sqrt(2) psitilde_sup, i.e. r = 0.4 / (20 lam - 0.2 sqrt(2))."""
    a = square.gains[0]
    cert = compensation_free_certificate(square, LAM_SQUARE, psitilde_sup=0.1)
    r_min = 2 * math.sqrt(2) * 0.1 * math.sqrt(2) / (a * LAM_SQUARE - 2 * math.sqrt(2) * 0.1)
    assert cert.holds
    assert cert.radius == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert cert.radius <= 1 / math.sqrt(2)  # rounded towards safety
    assert cert.r_min == pytest.approx(r_min, rel=1e-6)
    assert cert.r_min >= r_min * (1 - 1e-12)
    e0 = math.sqrt(0.38)  # (0.3, 0.4) and (-0.2, 0.3) off target
    assert cert.e0_norm == pytest.approx(e0, rel=1e-14)
    assert cert.beta == pytest.approx(a * LAM_SQUARE / (2 * (math.sqrt(2) + e0)), rel=1e-9)
    assert cert.beta <= a * LAM_SQUARE / (2 * (math.sqrt(2) + e0))


def test_compensation_free_certificate_error(square):
    assert not compensation_free_certificate(square, None, psitilde_sup=0.1).holds
    assert not compensation_free_certificate(square, 0.0, psitilde_sup=0.1).holds
    no_sup = compensation_free_certificate(square, LAM_SQUARE, psitilde_sup=None)
    assert not no_sup.holds and "not proven" in no_sup.reason
    far = compensation_free_certificate(square, LAM_SQUARE, psitilde_sup=0.1,
                                        x0=square.targets + np.array([[0, 0]] * 2 + [[0.5, 0.5]] * 2))
    assert not far.holds and "too far" in far.reason
    strong = compensation_free_certificate(square, LAM_SQUARE, psitilde_sup=10.0)
    assert not strong.holds and "no invariant ball" in strong.reason


def test_compensation_free_certificate_ignores_leader_edges(square_dict):
    """Leader-leader edges have xi = 0 for ever: they must not change the certificate."""
    spec = make_spec(square_dict)
    spec["robots"] += [{"id": 10 + k, "role": "leader", "target": [3 + k, -2 - k * k]}
                       for k in range(5)]
    leaders = [1, 2] + [10 + k for k in range(5)]
    extra = [[u, v] for i, u in enumerate(leaders) for v in leaders[i + 1:]
             if [u, v] not in ([1, 2], [2, 1])]
    spec["edges"] += extra[:15]
    big = formation_from_dict(spec)
    small = formation_from_dict(make_spec(square_dict))
    lam = analyze_rigidity(small).lambda_min_lower_bound
    assert analyze_rigidity(big).lambda_min_lower_bound == pytest.approx(lam, rel=1e-9)
    c_small = compensation_free_certificate(small, lam, psitilde_sup=0.1)
    c_big = compensation_free_certificate(big, lam, psitilde_sup=0.1)
    assert (c_big.holds, c_big.radius, c_big.r_min, c_big.beta, c_big.m_f) == \
        (c_small.holds, c_small.radius, c_small.r_min, c_small.beta, c_small.m_f)


def test_edge_length_bounds_exact_targets():
    f = load_formation("paper-case1")
    index, _ = follower_edges(f)
    exact = [float(np.linalg.norm(f.targets[j] - f.targets[i])) for i, j in f.edges[index]]
    for (lo, hi), d in zip(edge_length_bounds(f, index), exact):
        assert lo <= hi and float(lo) <= d * (1 + 1e-15) and d <= float(hi) * (1 + 1e-15)
        assert float(hi - lo) < 1e-12


def test_ball_envelope_closed_form():
    t = np.linspace(0, 5, 501)
    env = ball_envelope(t, 2.0, 0.7, 0.3)
    exact = 2.0 * np.exp(-0.7 * t) + 0.3 / 0.7 * (1 - np.exp(-0.7 * t))
    assert np.allclose(env, exact, rtol=1e-12)


@pytest.mark.slow
def test_simulated_error_stays_in_ball_envelope(square):
    """Seeded random starts inside 0.95 r* on the square: no simulated error may exceed the
    proven bound (a proof of the regularised law: no regularisation floor allowance)."""
    lam = analyze_rigidity(square).lambda_min_lower_bound
    ref = compensation_free_certificate(square, lam, psitilde_sup=0.1)
    sim = Simulator(square, horizon=5.0, points=201, rtol=1e-9, atol=1e-11)
    rng = np.random.default_rng(20261214)
    nf, p = square.n_followers, square.dimension
    worst = 0.0
    for _ in range(12):
        d = rng.normal(size=(nf, p))
        d *= 0.95 * ref.radius * rng.uniform(0.2, 1.0) / np.linalg.norm(d)
        x0 = square.targets[square.n_leaders:] + d
        cert = compensation_free_certificate(square, lam, psitilde_sup=0.1,
                                             x0=np.vstack([square.targets[:2], x0]))
        assert cert.holds
        traj = sim.run(x0)
        dist = math.sqrt(nf) * 0.1 / (traj.t + 1)
        env = ball_envelope(traj.t, cert.e0_norm, cert.beta, dist)
        tol = 1e-7 * (1 + env)
        assert np.all(traj.error_norm <= env + tol)
        worst = max(worst, float(np.max(traj.error_norm / env)))
    assert worst <= 1.0 + 1e-6


def test_simulated_error_stays_in_ball_envelope_3d():
    """The same check in 3-D on the shipped bipyramid with psi = 0 (the ball then holds up to
    the geometric limit, r_sigma = sqrt(2)): the bound is e0 exp(-beta t)."""
    spec = load_formation("bipyramid-3d").spec.model_dump(exclude_none=True)
    spec.pop("dynamics")
    spec["bound"] = "0"
    f = formation_from_dict(spec)
    lam = analyze_rigidity(f).lambda_min_lower_bound
    sim = Simulator(f, horizon=4.0, points=161, rtol=1e-9, atol=1e-11)
    rng = np.random.default_rng(7)
    nf, p = f.n_followers, f.dimension
    for _ in range(12):
        d = rng.normal(size=(nf, p))
        d *= 0.95 * math.sqrt(2) * rng.uniform(0.2, 1.0) / np.linalg.norm(d)
        x0 = f.targets[f.n_leaders:] + d
        cert = compensation_free_certificate(f, lam, psitilde_sup=0.0,
                                             x0=np.vstack([f.targets[:2], x0]))
        assert cert.holds and cert.r_min == 0
        traj = sim.run(x0)
        env = cert.e0_norm * np.exp(-cert.beta * traj.t)
        assert np.all(traj.error_norm <= env * (1 + 1e-6) + 1e-9)
