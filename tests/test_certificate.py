"""The certificate: each verdict reached by a constructed spec, checked against closed forms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import make_spec

from bearingcert.certificate import (
    Certificate,
    Check,
    certify,
    decide_verdict,
    regularization_floor,
)
from bearingcert.certificate.certify import strip_timings
from bearingcert.spec import formation_from_dict, load_formation

LAMBDA_SQUARE = 1 - 1 / math.sqrt(2)  # lambda_min(B_ff) of the square with both diagonals


def _scale(x: np.ndarray) -> float:
    """S = ||x - 1 (x) xbar|| / sqrt(n), computed independently of the package."""
    return float(np.sqrt(((x - x.mean(axis=0)) ** 2).sum() / x.shape[0]))


@pytest.fixture(scope="module")
def certified_square() -> Certificate:
    """The square with both diagonals and a b = 40, well above kappa1 ~ 17."""
    return certify(formation_from_dict(make_spec(gains={"a": 20, "b": 2})))


@pytest.fixture(scope="module")
def case1() -> Certificate:
    return certify(load_formation("paper-case1"))


def test_certify_square_is_certified(certified_square):
    c = certified_square
    assert c.verdict == "certified" and c.exit_code == 0
    assert all(ch.status == "pass" for ch in c.checks), [ch.to_dict() for ch in c.checks]
    # kappa1 = 2 n^2 S0 / (m sigma lambda) with the posterior sigma (the trajectory's
    # smallest edge length) and S0 from the initial positions, recomputed here
    f = c.formation
    S0 = _scale(f.initial)
    grid_min = float(np.min(np.linalg.norm(
        c.trajectory.x[:, f.edges[:, 1]] - c.trajectory.x[:, f.edges[:, 0]], axis=-1)))
    g = c.gains_posterior
    sigma = g["sigma"]
    # the posterior sigma is the smallest edge length seen (output grid and finer checks)
    assert sigma == c.trajectory_report["min_edge_length"]
    assert grid_min * (1 - 1e-3) <= sigma <= grid_min * (1 + 1e-12)
    assert g["S0"] == pytest.approx(S0, rel=1e-12)
    # the rigorous bound is within 1% below the closed form
    assert LAMBDA_SQUARE * 0.99 <= g["lambda_min_used"] <= LAMBDA_SQUARE
    kappa1 = 2 * 16 * S0 / (6 * sigma * g["lambda_min_used"])
    assert g["kappa1"] == pytest.approx(kappa1, rel=1e-12)
    assert 40 > 2 * kappa1  # "well above"
    rate = 20 * g["lambda_min_used"] / (2 * 4 * S0) - 4 / (2 * 6 * sigma)
    assert g["theorem1"]["rate"] == pytest.approx(rate, rel=1e-12)
    # the simulated errors lie under Theorem 1's envelope (psi = 0 here: no floor)
    e = c.trajectory.error_norm
    env = e[0] * np.exp(-rate * c.trajectory.t / 2)
    assert np.all(e <= env * (1 + 1e-6) + 1e-6)
    assert c.promise["status"] == "pass"
    assert c.headline.startswith("Certified by Theorem 1")


def test_certify_paper_case1_is_empirical(case1):
    c = case1
    assert c.verdict == "empirical" and c.exit_code == 1
    cond = c.check("condition")
    assert cond.status == "fail"
    g = c.gains_posterior
    f = c.formation
    S0 = _scale(f.initial)
    assert S0 == pytest.approx(8.67, abs=0.01)  # THEORY.md
    assert g["ab"] == 20
    kappa1 = 2 * 8**2 * S0 / (15 * g["sigma"] * g["lambda_min_used"])
    assert g["kappa1"] == pytest.approx(kappa1, rel=1e-12)
    # even the most generous sigma = 3 needs a b > 242 (THEORY.md)
    assert 2 * 64 * S0 / (15 * 3 * g["lambda_min_used"]) == pytest.approx(242, rel=0.01)
    assert c.check("convergence").status == "pass"
    assert c.trajectory.error_norm[-1] < 1e-3 * c.trajectory.error_norm[0]
    assert "Not certified by Theorem 1" in c.headline and "converged empirically" in c.headline
    assert c.promise["status"] == "not-applicable"
    # the eps > 0 floor is stated
    assert c.notes and "eps = 1e-06" in c.notes[0]


def test_certify_paper_case2_is_empirical():
    c = certify(load_formation("paper-case2"))
    assert c.verdict == "empirical"
    g = c.gains_posterior
    assert g["ab"] == 15
    kappa2 = 4 * 6**2 * _scale(c.formation.initial) / (11 * g["sigma"] * g["lambda_min_used"])
    assert g["kappa2"] == pytest.approx(kappa2, rel=1e-12)
    assert g["kappa2"] > 342  # THEORY.md: at least 342 on the reconstruction
    assert c.check("boundedness").status == "pass"
    assert "Theorem 2" in c.headline


def test_certify_cycle_is_failed():
    c = certify(formation_from_dict(make_spec(name="cycle", edges=[[1, 2], [2, 3], [3, 4], [4, 1]],
                                              simulation={"horizon": 2})))
    assert c.verdict == "failed" and c.exit_code == 1
    assert c.check("uniqueness").status == "fail"
    assert c.rigidity["unique"] is False
    # followers 3 and 4 can move together vertically: both are free
    assert {r["id"] for r in c.rigidity["free_followers"]} == {3, 4}
    assert c.headline.startswith("Failed: B_ff is singular")


def test_certify_integrator_failure_is_inconclusive():
    """The paper's exact law (eps = 0) with a small step limit: CVODES gives up."""
    c = certify(load_formation("paper-case1"), regularization=0.0, max_steps=100, horizon=10)
    assert c.verdict == "inconclusive" and c.exit_code == 3
    check = c.check("integration")
    assert check.status == "inconclusive"
    assert "too much work" in check.message and "max_steps = 100" in check.message
    assert c.check("uniqueness").status == "pass"  # the rest still ran
    assert c.check("convergence").status == "inconclusive"
    assert c.simulation["settings"]["regularization"] == 0.0
    assert c.headline.startswith("Inconclusive: the integrator stopped")


def test_certify_broken_promise_is_failed_loudly(monkeypatch):
    """Conditions hold but the simulation exceeds the envelope: 'failed', loudly."""
    import bearingcert.gains.conditions as gains

    monkeypatch.setattr(gains, "envelope", lambda t, e0, rate: 1e-9 * e0 * np.ones_like(t))
    c = certify(formation_from_dict(make_spec(gains={"a": 20, "b": 2})))
    assert c.verdict == "failed"
    assert c.check("promise").status == "fail"
    assert c.headline.startswith("FAILED LOUDLY")


def test_certificate_to_dict_is_json(certified_square):
    data = json.loads(json.dumps(certified_square.to_dict()))
    assert data["verdict"] == "certified" and data["reasons"]
    for key in ("lambda_min", "lambda_min_lower_bound", "unique", "free_followers"):
        assert key in data["rigidity"]
    for key in ("kappa1", "kappa2", "S0", "sigma", "sigma_source", "theorem1", "recommended"):
        assert key in data["gains"]
    for key in ("steps", "rhs_evaluations", "wall_time_s", "regularization", "status"):
        assert key in data["simulation"]["stats"]
    for check in data["checks"]:
        assert check["method"] and check["tolerance"]
    quiet = certified_square.to_dict(timings=False)
    assert "wall_time_s" not in quiet["simulation"]["stats"] and "timings" not in quiet


def test_strip_timings():
    data = {"a": [{"wall_time_s": 1.0, "b": 2}], "timings": {"x": 1}, "c": 3}
    assert strip_timings(data) == {"a": [{"b": 2}], "c": 3}


def test_regularization_floor():
    t = np.linspace(0, 1, 3)
    psi = 1 / (t + 1)
    f = regularization_floor(t, psi, a=2.0, b=3.0, eps=0.5, lambda_min=0.25, d_max=4.0,
                             n_followers=9)
    expected = 3 * psi * 4.0 / ((2.0 + 3.0 * psi**2 / 0.5) * 0.25)
    np.testing.assert_allclose(f, expected, rtol=1e-14)
    exact = regularization_floor(t, psi, a=2.0, b=3.0, eps=0.0, lambda_min=0.25, d_max=4.0,
                                 n_followers=9)
    assert np.all(exact == 0)
    plain = regularization_floor(t, psi, a=2.0, b=0.0, eps=0.0, lambda_min=0.25, d_max=4.0,
                                 n_followers=9)
    np.testing.assert_allclose(plain, 3 * psi * 4.0 / (2.0 * 0.25), rtol=1e-14)


def test_regularization_floor_error():
    f = regularization_floor(np.zeros(2), np.ones(2), a=1.0, b=1.0, eps=1.0, lambda_min=0.0,
                             d_max=1.0, n_followers=1)
    assert np.all(np.isinf(f))


def _checks(**status: str) -> list[Check]:
    keys = ("uniqueness", "integration", "condition", "assumption1", "assumption2",
            "assumption4", "convergence", "promise")
    return [Check(k, k, status.get(k, "pass"), f"{k}.", "m") for k in keys]


def test_decide_verdict():
    assert decide_verdict(_checks()) == "certified"
    assert decide_verdict(_checks(condition="fail")) == "empirical"
    assert decide_verdict(_checks(assumption2="fail", promise="not-applicable")) == "empirical"
    assert decide_verdict(_checks(convergence="fail", condition="fail")) == "failed"
    assert decide_verdict(_checks(uniqueness="fail")) == "failed"
    assert decide_verdict(_checks(promise="fail")) == "failed"
    assert decide_verdict(_checks(integration="inconclusive")) == "inconclusive"
    # only the bound's rigour is missing: inconclusive, not empirical
    assert decide_verdict(_checks(uniqueness="inconclusive")) == "inconclusive"
    # a definite failure of a condition outweighs an unverified bound
    assert decide_verdict(_checks(uniqueness="inconclusive", condition="fail")) == "empirical"
