"""The certificate: each verdict reached by a constructed spec, and every way the old
semantics printed 'certified' for a system no proof covers, as a regression test."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import make_spec

from bearingcert.certificate import Certificate, Check, certify, decide_verdict, strip_timings
from bearingcert.errors import ArgumentError, NumericalApproximationWarning, SpecError
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.simulation import simulate as bc_simulate
from bearingcert.simulation.scipy_backend import simulate_scipy
from bearingcert.simulation.settings import resolve_settings

LAMBDA_SQUARE = 1 - 1 / math.sqrt(2)  # lambda_min(B_ff) of the square with both diagonals


def _square(**changes):
    """The shipped square (certified): a = 20, b = 2, psi of norm <= 0.05 sqrt(2)/(t+1)."""
    base = load_formation("square").spec.model_dump(exclude_none=True)
    base.update(changes)
    return formation_from_dict(base)


@pytest.fixture(scope="module")
def certified_square() -> Certificate:
    return certify(load_formation("square"))


@pytest.fixture(scope="module")
def case1() -> Certificate:
    return certify(load_formation("paper-case1"))


def test_certify_square_is_certified(certified_square):
    c = certified_square
    assert c.verdict == "certified" and c.exit_code == 0
    proof = [ch for ch in c.checks if ch.role == "proof"]
    assert proof and all(ch.status == "pass" for ch in proof), [ch.to_dict() for ch in proof]
    assert c.check("corroboration").status == "pass"
    # the ball's closed form: e0 = ||(0.3, 0.4), (-0.2, 0.3)||, beta = a lam / (2 (sqrt2 + r))
    ball = c.proof.ball
    e0 = math.sqrt(0.38)
    assert ball.e0_norm == pytest.approx(e0, rel=1e-14)
    assert ball.radius == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    lam = c.rigidity.lambda_min_lower_bound
    assert LAMBDA_SQUARE * 0.99 <= lam <= LAMBDA_SQUARE
    assert ball.beta == pytest.approx(20 * lam / (2 * (math.sqrt(2) + e0)), rel=1e-9)
    # the simulated error lies under the proven bound, recomputed here in closed form
    t = c.trajectory.t
    d = math.sqrt(2) * 0.1 / (t + 1)
    h = np.diff(t)
    bound = [e0]
    for k in range(1, t.size):
        decay = math.exp(-ball.beta * h[k - 1])
        bound.append(decay * bound[-1] + d[k - 1] * (1 - decay) / ball.beta)
    assert np.all(c.trajectory.error_norm <= np.array(bound) * (1 + 1e-9))
    assert c.headline.startswith("Certified: proven to converge")
    ap = c.to_dict()["apriori"]
    assert ap["certified_by"] == "sliding-pattern certificate and compensation-free invariant ball"
    assert ap["assumption1_all_time"] is True and ap["e0_norm"] == pytest.approx(e0)


def test_certify_paper_case1_is_empirical(case1):
    c = case1
    assert c.verdict == "empirical" and c.exit_code == 1
    assert c.check("ball").status == "fail"
    assert c.check("convergence").status == "pass"
    assert c.trajectory.error_norm[-1] < 1e-3 * c.trajectory.error_norm[0]
    assert "converged empirically" in c.headline and c.headline.startswith("Not certified")
    # the paper's own condition, as published: a b = 20 against kappa1 ~ 242 (sigma = 3)
    paper = c.check("paper_condition")
    assert paper.role == "evidence" and paper.status == "fail"
    S0 = float(np.sqrt(((c.formation.initial - c.formation.initial.mean(0)) ** 2).sum() / 8))
    assert S0 == pytest.approx(8.67, abs=0.01)  # THEORY.md
    kappa1 = 2 * 64 * S0 / (15 * 3 * c.gains.lambda_min_used)
    assert paper.values["kappa1"] == pytest.approx(kappa1, rel=1e-12)
    assert kappa1 == pytest.approx(242.2, rel=1e-3)
    assert c.check("corroboration").status == "not-applicable"


def test_certify_paper_case2_is_empirical():
    c = certify(load_formation("paper-case2"), horizon=20)
    assert c.verdict == "empirical"
    assert c.check("boundedness").status == "pass"
    assert c.check("leader_speed").status == "pass"
    vt = c.proof.vtilde  # sup over [0, inf) >= the largest speed within the horizon
    assert vt.proven and vt.lower <= vt.value and vt.value >= 0.140014 * (1 - 1e-6)


def test_certify_cycle_is_failed():
    c = certify(load_formation("cycle"), horizon=2)
    assert c.verdict == "failed" and c.exit_code == 1
    assert c.check("uniqueness").status == "fail"
    assert c.rigidity.status == "not unique"
    assert c.headline.startswith("Failed: B_ff is singular")


def test_certify_integrator_failure_is_inconclusive():
    """The paper's exact law (eps = 0) with a small step limit: CVODES gives up."""
    c = certify(load_formation("paper-case1"), regularization=0.0, max_steps=100, horizon=10)
    assert c.verdict == "inconclusive" and c.exit_code == 3
    check = c.check("integration")
    assert check.status == "inconclusive"
    assert "too much work" in check.message and "max_steps = 100" in check.message
    assert c.check("uniqueness").status == "pass"  # the rest still ran
    assert c.simulation.settings.regularization == 0.0
    assert c.headline.startswith("Inconclusive: the integrator stopped")


def test_certify_broken_proof_is_failed_loudly(monkeypatch):
    """A proof holds but the simulation leaves its bound: 'failed', loudly."""
    import bearingcert.certificate.promise as promise

    monkeypatch.setattr(promise, "ball_envelope",
                        lambda t, e0, beta, d: 1e-9 * e0 * np.ones_like(t))
    c = certify(load_formation("square"))
    assert c.verdict == "failed"
    assert c.check("corroboration").status == "fail"
    assert c.headline.startswith("FAILED LOUDLY")


# --------------------------------------------------------------------------- regressions
# Each of these printed 'certified' (exit 0) before the proof decided the verdict.


def test_is_not_certified_psi_breaks_bound_after_horizon():
    """psi = (0.001 exp(t), 0) respects psitilde = 1 up to t = 6.9 and breaks it after."""
    f = _square(dynamics={"default": ["0.001*exp(t)", "0"]}, bound="1",
                simulation={"horizon": 5})
    c = certify(f)
    assert c.verdict != "certified"
    a1 = c.check("assumption1_all_time")
    assert a1.status == "fail" and a1.values["counterexample"]["t"] > 5


def test_is_not_certified_leader_speed_unbounded_after_horizon():
    f = _square(leaders={"velocity": ["0.001*exp(t)", "0"]}, simulation={"horizon": 5})
    c = certify(f)
    assert c.verdict != "certified"
    assert c.check("leader_speed").status != "pass"


def test_swapped_start_is_proven_through_the_dip_between_samples():
    """Followers that start swapped pass within 0.0078 of each other at t = 0.0204 (a 50-digit
    reference, tests/mp_reference.py, gives 0.007793 there), between the 11 output samples.
    No ball reaches the start; the validated transient proves it, and its tube's shortest
    follower edge lies below that closest approach (a collision would refute it), which a
    dense independent run (SciPy's Radau) sees while the 11 samples do not."""
    robots = [dict(r) for r in load_formation("square").spec.model_dump()["robots"]]
    robots[2]["initial"], robots[3]["initial"] = [-0.3, 2], [2.3, 2]
    f = _square(robots=robots, simulation={"horizon": 5, "points": 11})
    c = certify(f)
    assert c.check("ball").status == "fail" and "too far" in c.check("ball").message
    pre = c.check("prefix")
    assert c.verdict == "certified" and pre.status == "pass"
    dense = simulate_scipy(f, "Radau", settings=resolve_settings(f, horizon=0.2, points=2001,
                                                                  rtol=1e-10, atol=1e-12))
    gap = np.linalg.norm(dense.x[:, 2] - dense.x[:, 3], axis=1)
    assert pre.values["min_edge"] <= gap.min() < 0.0079
    coarse = bc_simulate(f)
    assert np.linalg.norm(coarse.x[:, 2] - coarse.x[:, 3], axis=1).min() > 0.5


def test_is_not_certified_by_loose_settings():
    """points, rtol and eps cannot turn an unproven start into a certified one. The start is
    beyond the balls' geometric limit and its transient slides (t = 0.068) before it reaches
    the pattern ball, where the validated transient stops: nothing proves it."""
    robots = [dict(r) for r in load_formation("square").spec.model_dump()["robots"]]
    robots[2]["initial"] = [2.5, 1.5]
    f = _square(robots=robots)
    for settings in ({"points": 2}, {"rtol": 0.02}, {"rtol": 0.5}, {"regularization": 0.3}):
        c = certify(f, **settings)
        assert c.verdict != "certified", settings
        assert c.check("ball").status == "fail"
        assert c.check("prefix").status != "pass"


def test_a_far_start_proven_by_the_transient_does_not_depend_on_the_settings():
    """A start just beyond the geometric limit (||e(0)|| = 0.74 > 0.7071) is proven by the
    validated transient, whose figures no output grid or integrator tolerance changes; a
    tolerance too loose to corroborate makes it inconclusive, never certified by the run; a
    large eps (a different law) is not proven (no practical radius)."""
    robots = [dict(r) for r in load_formation("square").spec.model_dump()["robots"]]
    robots[2]["initial"] = [1.45, 1.5]
    f = _square(robots=robots)
    seen = {}
    for settings in ({}, {"points": 2}, {"rtol": 0.5}, {"regularization": 0.3}):
        c = certify(f, **settings)
        assert c.check("ball").status == "fail"
        seen[tuple(settings)] = (c.verdict, c.check("prefix").status,
                                 c.check("prefix").values.get("e_T_upper"))
    assert seen[()][:2] == ("certified", "pass")
    assert seen[("points",)] == seen[()]
    assert seen[("rtol",)][0] == "inconclusive" and seen[("rtol",)][1:] == seen[()][1:]
    assert seen[("regularization",)][:2] == ("empirical", "fail")


def test_loose_rtol_cannot_corroborate():
    c = certify(load_formation("square"), rtol=0.5)
    assert c.check("corroboration").status == "inconclusive"
    assert c.verdict == "inconclusive"


@pytest.mark.parametrize("eps", [1e-6, 0.0])
def test_inaccurate_fixed_step_run_decides_nothing(eps):
    """A fixed-step rk run whose step-doubling estimate exceeds its tolerance neither
    certifies (eps = 1e-6: it stays under the bound) nor fails (eps = 0: its error breaks
    the bound although the proof holds): both are inconclusive, and the certificate says why."""
    with pytest.warns(NumericalApproximationWarning, match="no error control"):
        c = certify(load_formation("square"), integrator="rk", regularization=eps)
    est = c.simulation.stats.error_estimate
    assert est > c.simulation.stats.error_tolerance
    assert c.check("ball").status == "pass"  # the proof itself is unaffected
    assert c.check("integration").status == "inconclusive"
    assert "not accurate" in c.check("integration").message
    assert c.check("corroboration").status == "inconclusive"
    assert c.verdict == "inconclusive"


def test_large_eps_is_covered_by_the_proof():
    """The compensation-free proof covers the regularised law for every eps: eps = 0.3
    stays under the proven bound (no floor allowance is made, none is needed)."""
    c = certify(load_formation("square"), regularization=0.3)
    assert c.check("corroboration").status == "pass"
    assert c.verdict == "certified"
    assert "eps = 0.3" in c.check("law").message


def test_is_not_certified_gains_outside_limits():
    c = certify(_square(gains={"a": 60, "b": 2}))
    assert c.verdict != "certified"
    assert c.check("gain_limits").status == "fail" and "a = 60" in c.check("gain_limits").message


def test_is_not_certified_input_bound_above_u_max():
    c = certify(_square(u_max=1.0))
    assert c.verdict != "certified"
    chk = c.check("input_bound")
    # deg 3, 2 a + b psitilde^2 / (2 sqrt(eps)) = 40 + 2 * 0.01 / 0.002 = 50
    assert chk.status == "fail" and chk.values["bound"] == pytest.approx(150.0)


def test_is_not_certified_by_leader_edges():
    """Fifteen leader-leader edges (xi = 0 for ever) must not turn a case certified."""
    spec = load_formation("paper-case1").spec.model_dump(exclude_none=True)
    extra = [{"id": 100 + k, "role": "leader", "target": [20 + 3 * k, -5 - k * k]}
             for k in range(5)]
    spec["robots"] = spec["robots"][:2] + extra + spec["robots"][2:]
    leaders = [1, 2] + [100 + k for k in range(5)]
    pairs = [[u, v] for i, u in enumerate(leaders) for v in leaders[i + 1:] if {u, v} != {1, 2}]
    spec["edges"] = spec["edges"] + pairs[:15]
    spec["simulation"] = {"horizon": 10}
    c = certify(formation_from_dict(spec))
    assert c.verdict == "empirical" and c.proof.ball.m_f == 14


def test_fixed_leader_off_target_is_bad_input():
    robots = [dict(r) for r in load_formation("square").spec.model_dump()["robots"]]
    robots[0]["initial"] = [0.1, 0]
    with pytest.raises(SpecError, match="leader must start at its target"):
        _square(robots=robots)


def test_user_S0_below_S0_is_bad_input():
    with pytest.raises(SpecError, match="S0"):
        _square(S0=0.5)


def test_certify_error():
    with pytest.raises(ArgumentError, match="did you mean 'horizon'"):
        certify(load_formation("square"), horizn=3)


# --------------------------------------------------------------------------- the result


def test_certificate_to_dict_is_json(certified_square):
    data = json.loads(json.dumps(certified_square.to_dict()))
    assert data["verdict"] == "certified" and data["reasons"]
    for key in ("e0_norm", "radius_paper", "radius_sharpened", "certified_by",
                "assumption1_all_time", "sigma", "Y", "Sbar", "rate", "method"):
        assert key in data["apriori"]
    for key in ("lambda_min", "lambda_min_lower_bound", "unique"):
        assert key in data["rigidity"]
    for key in ("kappa1", "kappa2", "S0", "sigma", "theorem1", "recommended"):
        assert key in data["gains"]
    for key in ("steps", "rhs_evaluations", "wall_time_s", "regularization", "status"):
        assert key in data["simulation"]["stats"]
    for check in data["checks"]:
        assert check["method"] and check["tolerance"] and check["role"]
    quiet = certified_square.to_dict(timings=False)
    assert "wall_time_s" not in quiet["simulation"]["stats"] and "timings" not in quiet


def test_strip_timings():
    data = {"a": [{"wall_time_s": 1.0, "b": 2}], "timings": {"x": 1}, "c": 3}
    assert strip_timings(data) == {"a": [{"b": 2}], "c": 3}


def _checks(**status: str) -> list[Check]:
    roles = {"uniqueness": "proof", "ball": "proof", "assumption1_all_time": "proof",
             "integration": "corroboration", "corroboration": "corroboration",
             "convergence": "motion", "assumption2": "evidence", "paper_condition": "evidence"}
    return [Check(k, k, status.get(k, "pass"), f"{k}.", "m", role=r) for k, r in roles.items()]


def test_decide_verdict():
    assert decide_verdict(_checks()) == "certified"
    assert decide_verdict(_checks(ball="fail")) == "empirical"
    assert decide_verdict(_checks(ball="fail", convergence="fail")) == "failed"
    assert decide_verdict(_checks(uniqueness="fail")) == "failed"
    assert decide_verdict(_checks(corroboration="fail")) == "failed"
    assert decide_verdict(_checks(corroboration="inconclusive")) == "inconclusive"
    assert decide_verdict(_checks(integration="inconclusive")) == "inconclusive"
    assert decide_verdict(_checks(uniqueness="inconclusive")) == "inconclusive"
    # evidence never decides: a failing sampled check or paper condition leaves 'certified'
    assert decide_verdict(_checks(assumption2="fail", paper_condition="fail")) == "certified"
    # an undecided part of the proof with a converging run is empirical, not certified
    assert decide_verdict(_checks(assumption1_all_time="inconclusive")) == "empirical"


def test_empirical_start_enters_the_certified_ball():
    """A start outside the ball that converges: the certificate says when the ball is entered."""
    robots = [dict(r) for r in load_formation("square").spec.model_dump()["robots"]]
    robots[2]["initial"], robots[3]["initial"] = [1.5, 1.5], [-0.5, 1.5]  # ||e(0)|| = 1 > 0.7071
    c = certify(_square(robots=robots))
    assert c.verdict == "empirical" and c.check("ball").status == "fail"
    t_in = c.entry_time
    assert t_in is not None and 0 < t_in < c.trajectory.t[-1]
    k = int(np.searchsorted(c.trajectory.t, t_in))
    e, radius = c.trajectory.error_norm, c.proof.ball.radius
    assert e[k] < radius <= e[k - 1]  # the first output time inside the ball
    assert any("From t = " in n and "convergence is proven" in n for n in c.notes)
    assert "certified ball" in c.headline


def test_certificate_files_hold_no_durations():
    """Durations anywhere in the certificate (e.g. the exact null-vector proof's seconds) are
    left out of the written file, so two runs give identical bytes."""
    c = certify(load_formation("cycle"), horizon=1)
    quiet = json.dumps(c.to_dict(timings=False))
    assert "seconds_" not in quiet and "wall_time_s" not in quiet
    assert "seconds_total" in json.dumps(c.to_dict())  # kept where timings are asked for


def test_is_not_certified_for_a_parameter_class_it_did_not_prove():
    """psi = k sin(i x)/(t+1) with k in [0.01, 0.5]: the nominal k = 0.05 respects
    psitilde = 0.1/(t+1), k = 0.5 does not; proving the nominal alone must not certify."""
    spec = load_formation("square").spec.model_dump(exclude_none=True)
    spec["dynamics"] = {"default": ["k*sin(i*x1)/(t+1)", "k*sin(i*x2)/(t+1)"]}
    spec["parameters"] = {"k": {"range": [0.01, 0.5], "value": 0.05}}
    c = certify(formation_from_dict(spec))
    assert c.check("assumption1_all_time").status == "pass"  # the nominal system is fine
    assert c.check("parameter_class").status == "fail" and c.verdict != "certified"
    assert not c.proof.holds
    # the counterexample is a real member of the class: evaluate psi there independently
    cx = c.check("parameter_class").values["counterexample"]
    k, t = cx["parameters"]["k"], cx["t"]
    i = cx["robot"]  # the robot id is the i of its dynamics
    x1, x2 = cx["x"]
    norm = k * math.hypot(math.sin(i * x1), math.sin(i * x2)) / (t + 1)
    assert 0.01 <= k <= 0.5 and norm > 0.1 / (t + 1)
    assert norm == pytest.approx(cx["psi_norm"], rel=1e-9)
    spec["parameters"] = {"k": {"range": [0.05, 0.05]}}  # a degenerate class is the nominal
    assert certify(formation_from_dict(spec)).verdict == "certified"


def test_is_certified_for_a_parameter_class_it_proved():
    """k in [0.01, 0.07]: ||psi|| <= 0.07 sqrt(2)/(t+1) < 0.1/(t+1) for every member (closed
    form), so the class is proven with k as an interval coordinate, and certified."""
    f = load_formation("square-class")  # the shipped example of a certified class
    assert f.parameters == {"k": 0.05} and f.spec.parameters["k"].range == [0.01, 0.07]
    c = certify(f)
    check = c.check("parameter_class")
    assert check.status == "pass" and "every k in [0.01, 0.07]" in check.message
    assert c.proof.holds and c.verdict == "certified"
    assert "every member of the declared class (k in [0.01, 0.07])" in c.reasons[0]
    # a rigorous upper bound of sup ||psi||/psitilde over the class: the closed form's sup
    # 0.07 sqrt(2)/0.1 is attained in the box (sin(i x) = 1 in both coordinates), nominal 0.05
    closed = 0.07 * math.sqrt(2) / 0.1
    assert closed - 1e-12 <= c.proof.parameter_class.ratio_bound <= closed * (1 + 1e-9)
    assert c.proof.assumption1.ratio_bound == pytest.approx(0.05 * math.sqrt(2) / 0.1, rel=1e-9)


def test_is_not_certified_when_only_the_range_end_breaks_the_bound():
    """k in [0.01, 0.0708]: only members with k > 0.1/sqrt(2) = 0.07071 (the last 0.13 % of
    the range) can exceed psitilde; the nominal k = 0.05 is fine. The class is not certified."""
    spec = load_formation("square").spec.model_dump(exclude_none=True)
    spec["dynamics"] = {"default": ["k*sin(i*x1)/(t+1)", "k*sin(i*x2)/(t+1)"]}
    spec["parameters"] = {"k": {"range": [0.01, 0.0708], "value": 0.05}}
    c = certify(formation_from_dict(spec))
    assert c.check("assumption1_all_time").status == "pass"
    assert c.check("parameter_class").status in ("fail", "inconclusive")
    assert c.verdict != "certified" and not c.proof.holds
