"""Gain certification and design (bearingcert.gains.analyze, ``bearingcert gains``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import SolverError, SpecError
from bearingcert.gains import (
    DEFAULT_GAIN_LIMITS,
    admissible_region,
    analyze_gains,
    convergence_rate,
    design_gains,
    envelope,
    kappa_threshold,
    ultimate_bound_radius,
)
from bearingcert.gains import design as gains_mod
from bearingcert.gains import analyze as analyze_mod
from bearingcert.model import formation_from_dict, load_formation

LAMBDA_SQUARE = 1 - 1 / math.sqrt(2)


def _square_S0() -> float:
    x = np.array([[0, 0], [1, 0], [1.3, 1.4], [-0.2, 1.3]])
    c = x.mean(axis=0)
    return math.sqrt(sum(((p - c) ** 2).sum() for p in x) / 4)


def _B_ff_lambda(f) -> float:
    """lambda_min(B_ff) by a dense eigen-decomposition (independent of the rigidity module)."""
    p, n = f.dimension, f.n
    B = np.zeros((p * n, p * n))
    for i, j in f.edges:
        z = f.targets[j] - f.targets[i]
        z /= np.linalg.norm(z)
        P = np.eye(p) - np.outer(z, z)
        for u, v in ((i, j), (j, i)):
            B[p * u:p * u + p, p * u:p * u + p] += P
            B[p * u:p * u + p, p * v:p * v + p] -= P
    k = p * f.n_leaders
    return float(np.linalg.eigvalsh(B[k:, k:])[0])


def test_kappa_square_by_hand(square):
    S0 = _square_S0()
    kappa1 = 2 * 4**2 * S0 / (6 * 1.0 * LAMBDA_SQUARE)  # sigma = 1: the target sides
    r = analyze_gains(square, lambda_min=LAMBDA_SQUARE)
    assert r.S0 == pytest.approx(S0, rel=1e-14)
    assert r.sigma == pytest.approx(1.0) and r.sigma_source.startswith("a priori")
    assert r.kappa1 == pytest.approx(kappa1, rel=1e-12)
    assert r.kappa2 == pytest.approx(2 * kappa1, rel=1e-12)
    # square spec gains a = 10, b = 1: a b = 10 < kappa1 (about 19.6): the paper's condition
    # fails, but with psi = 0 the compensation-free invariant ball proves the start (exit 0)
    assert r.ab == 10.0 and not r.satisfied and r.exit_code == 0 and r.proof.ball.r_min == 0
    assert r.theorem1.margin == pytest.approx(10 / kappa1)
    rate = 10 * LAMBDA_SQUARE / (2 * 4 * S0) - 4 / (1 * 6 * 1.0)
    assert r.theorem1.rate == pytest.approx(rate, rel=1e-12) and rate < 0


def test_kappa_square_with_rigidity(square):
    exact = analyze_gains(square, lambda_min=LAMBDA_SQUARE)
    r = analyze_gains(square)
    assert r.lambda_rigorous and r.lambda_min_used <= LAMBDA_SQUARE
    # the proved bound sits a little below the eigenvalue (about 0.1 % here); the float beside it
    assert r.lambda_min_used == pytest.approx(LAMBDA_SQUARE, rel=5e-3)
    assert r.lambda_min_float == pytest.approx(LAMBDA_SQUARE, rel=1e-10)
    assert r.kappa1 >= exact.kappa1 and r.kappa1 == pytest.approx(exact.kappa1, rel=5e-3)


def test_square_satisfied_with_large_gains(square_dict):
    f = formation_from_dict(make_spec(square_dict, gains={"a": 10, "b": 2}))
    r = analyze_gains(f, lambda_min=LAMBDA_SQUARE)
    # a b = 20 lies between kappa1 (about 16.9) and kappa2 = 2 kappa1
    assert r.kappa1 < 20 < r.kappa2
    assert r.satisfied and r.theorem1.satisfied and not r.theorem2.satisfied
    # kappa_S(||e(0)||) ~ 21.6 > a b = 20: the sharpened (no-sliding) radius does not reach the
    # start, but the verdict is the compensation-free proof, which holds here (psi = 0)
    assert r.apriori.sharpened.radius < r.apriori.e0_norm < r.apriori.sharpened.radius * 1.1
    assert r.verdict == "certified" and r.exit_code == 0
    rate = r.theorem1.rate
    assert rate == pytest.approx(convergence_rate(10, 2, 4, 6, r.S0, 1.0, LAMBDA_SQUARE))
    e0 = r.theorem1.e0
    assert e0 == pytest.approx(math.hypot(0.3, 0.4, 0.2, 0.3))
    assert envelope(4.0, e0, rate) == pytest.approx(e0 * math.exp(-2 * rate))


def test_rate_positive_iff_condition():
    n, m, S0, sigma, lam = 8, 15, 8.67, 3.0, 0.102
    k1 = kappa_threshold(n, m, S0, sigma, lam)
    a, b = np.meshgrid(np.geomspace(1, 300, 40), np.geomspace(0.1, 30, 40))
    rate = convergence_rate(a, b, n, m, S0, sigma, lam)
    np.testing.assert_array_equal(rate > 0, a * b > k1 * (1 + 1e-12))
    # (a b m sigma lambda - 2 n^2 S0) / (2 b m n sigma S0), THEORY.md's first form
    first = (a * b * m * sigma * lam - 2 * n**2 * S0) / (2 * b * m * n * sigma * S0)
    np.testing.assert_allclose(rate, first, rtol=1e-12, atol=1e-14)


def test_ultimate_bound_radius_formula():
    b, n, m, sigma, vt = 1.5, 6, 11, 2.0, 0.14
    assert ultimate_bound_radius(b, n, m, sigma, vt) == pytest.approx(
        math.sqrt(4 * b**2 * m**2 * sigma**2 * vt**2 / n))


def test_kappa_threshold_error():
    assert kappa_threshold(4, 6, 1.0, 1.0, 0.0) == math.inf
    with pytest.raises(ValueError):
        kappa_threshold(4, 6, 1.0, 1.0, 0.5, theorem=3)


# --------------------------------------------------------------------- objectives

C1, C2 = 0.1, 0.5


def _grid(region, num=801):
    a = np.linspace(*region.a_limits, num)
    b = np.linspace(*region.b_limits, num)
    A, B = np.meshgrid(a, b)
    ok = region.contains(A, B)
    return A[ok], B[ok]


def test_max_rate_at_upper_corner():
    # the rate c1 a - c2/b grows in both gains: without an effort limit the optimum is (a_hi, b_hi)
    r = admissible_region(10.0, 0.1, (1, 5), (0.5, 4))
    d = design_gains(r, "max-rate", rate_coeffs=(C1, C2))
    assert d.status == "optimal" and d.solver == "CLARABEL"
    assert d.a == pytest.approx(5, rel=1e-6) and d.b == pytest.approx(4, rel=1e-6)
    assert d.rate == pytest.approx(C1 * 5 - C2 / 4, rel=1e-6)


def test_max_rate_with_effort_limit_matches_grid():
    r = admissible_region(6.0, 0.1, (1, 10), (0.5, 10), u_max=30.0, max_degree=2,
                          psitilde_max=1.0, regularization=0.25)  # c = 1/(2*0.5) = 1
    assert r.effort_coeff == pytest.approx(1.0) and r.effort_rhs == 15.0
    d = design_gains(r, "max-rate", rate_coeffs=(C1, C2))
    A, B = _grid(r)
    best = (C1 * A - C2 / B).max()
    assert d.rate >= best - 1e-6 and d.rate <= best + 1e-3
    assert r.contains(d.a, d.b, rtol=1e-7)
    # on the active effort line 2a + b = 15 the optimum is where c1 = 2 c2 / b^2 ... b = sqrt(2 c2/c1)*... check KKT
    assert 2 * d.a + d.b == pytest.approx(15.0, rel=1e-6)
    lam = C2 / d.b**2  # stationarity along the line: c1 / 2 = c2 / b^2 (times 1)
    assert lam == pytest.approx(C1 / 2, rel=1e-4)


def test_min_bound_closed_form():
    r = admissible_region(10.0, 0.1, (1, 5), (0.5, 4))
    d = design_gains(r, "min-bound", rate_coeffs=(C1, C2), bound_coeff=2.0)
    # smallest b with a b >= 11 is at a = 5: b = 2.2 (the rate floor 0 needs b >= c2/(5 c1) = 1)
    assert d.b == pytest.approx(11 / 5, rel=1e-6) and d.a == 5.0
    assert d.bound_radius == pytest.approx(2.0 * d.b)
    floor = 0.3  # now b >= c2 / (5 c1 - 0.3) = 2.5
    d2 = design_gains(r, "min-bound", rate_coeffs=(C1, C2), bound_coeff=2.0, rate_floor=floor)
    assert d2.b == pytest.approx(C2 / (5 * C1 - floor), rel=1e-6)
    assert d2.rate == pytest.approx(floor, rel=1e-5)


def test_min_gain_closed_form_and_grid():
    r = admissible_region(16.0, 0.0, (1, 10), (1, 10))
    d = design_gains(r, "min-gain", rate_coeffs=(C1, C2))
    assert d.a == pytest.approx(4, rel=1e-6) and d.b == pytest.approx(4, rel=1e-6)
    clipped = admissible_region(16.0, 0.0, (1, 10), (1, 2.5))  # b <= 2.5 forces a >= 6.4
    d = design_gains(clipped, "min-gain", rate_coeffs=(C1, C2))
    assert d.a == pytest.approx(6.4, rel=1e-6) and d.b == pytest.approx(2.5, rel=1e-6)
    A, B = _grid(clipped, 1601)
    assert d.a + d.b <= (A + B).min() + 1e-6


def test_pareto_sweep():
    r = admissible_region(10.0, 0.1, (1, 5), (0.5, 4))
    d = design_gains(r, "pareto", rate_coeffs=(C1, C2), bound_coeff=1.0, points=6)
    pts = d.pareto
    assert len(pts) == 6
    rates = [p["rate"] for p in pts]
    bounds = [p["bound_radius"] for p in pts]
    assert all(x <= y + 1e-7 for x, y in zip(rates, rates[1:]))
    assert all(x <= y + 1e-7 for x, y in zip(bounds, bounds[1:]))
    assert pts[0]["b"] == pytest.approx(2.2, rel=1e-6)  # the min-bound end
    assert pts[-1]["rate"] == pytest.approx(C1 * 5 - C2 / 4, rel=1e-6)  # the max-rate end
    assert any(d.a == p["a"] and d.b == p["b"] for p in pts)


def test_empty_region_message():
    r = admissible_region(35.0 / 1.1, 0.1, (1, 5), (1, 5))
    assert r.empty and r.reason == "needs a·b >= 35, but a <= 5 and b <= 5 give at most 25"
    d = design_gains(r, "max-rate", rate_coeffs=(C1, C2))
    assert d.status == "region empty" and d.a is None


def test_empty_region_effort_limit():
    r = admissible_region(20.0, 0.0, (1, 10), (1, 10), u_max=20.0, max_degree=2,
                          psitilde_max=1.0, regularization=0.25)
    # 2a + b <= 10: the largest a b is at a = 2.5, b = 5 -> 12.5 < 20
    assert r.empty and r.max_product == pytest.approx(12.5)
    assert "at most 12.5" in r.reason and "control-effort" in r.reason
    eps0 = admissible_region(1.0, 0.0, (1, 10), (1, 10), u_max=20.0, max_degree=2,
                             psitilde_max=1.0, regularization=0.0)
    assert eps0.empty and "eps = 0" in eps0.reason


def test_region_contains_and_boundary():
    r = admissible_region(10.0, 0.2, (1, 5), (1, 5))
    pts = r.boundary(50)
    h = pts["hyperbola"]
    np.testing.assert_allclose(h[:, 0] * h[:, 1], 12.0, rtol=1e-12)
    assert h[:, 0].min() == pytest.approx(12 / 5) and h[:, 0].max() == pytest.approx(5)
    assert r.contains(5, 2.4) and not r.contains(5, 2.3) and not r.contains(6, 3)
    assert not r.empty and "non-empty" in r.reason


def test_is_not_unique_lambda_zero(square):
    r = analyze_gains(square, lambda_min=0.0)
    assert r.kappa1 == math.inf and not r.satisfied and r.region.empty
    assert "Assumption 3" in r.region.reason and r.exit_code == 1


def test_robust_interval_worst_case(square_dict):
    f = formation_from_dict(make_spec(square_dict, sigma=[0.5, 1.0], S0=[1.0, 2.0]))
    r = analyze_gains(f, lambda_min=LAMBDA_SQUARE)
    worst = 2 * 16 * 2.0 / (6 * 0.5 * LAMBDA_SQUARE)
    best = 2 * 16 * 1.0 / (6 * 1.0 * LAMBDA_SQUARE)
    assert r.sigma == 0.5 and r.S0 == 2.0 and r.sigma_source == "interval (worst case)"
    assert r.kappa1 == pytest.approx(worst) and r.kappa_range["worst"] == pytest.approx(worst)
    assert r.kappa_range["best"] == pytest.approx(best)


def test_sigma_sources(square, square_dict):
    given = analyze_gains(formation_from_dict(make_spec(square_dict, sigma=0.8)),
                          lambda_min=LAMBDA_SQUARE)
    assert given.sigma == 0.8 and given.sigma_source == "given"
    post = analyze_gains(square, lambda_min=LAMBDA_SQUARE, sigma=0.7, S0=1.5)
    assert post.sigma_source.startswith("posterior") and post.S0_source.startswith("posterior")
    assert post.kappa1 == pytest.approx(2 * 16 * 1.5 / (6 * 0.7 * LAMBDA_SQUARE))
    with pytest.raises(SpecError, match="sigma"):
        analyze_gains(square, lambda_min=LAMBDA_SQUARE, sigma=-1.0)
    with pytest.raises(SpecError, match="objective"):
        analyze_gains(square, lambda_min=LAMBDA_SQUARE, objective="fastest")


def test_theorem2_moving_leaders(square_dict):
    f = formation_from_dict(make_spec(square_dict, leaders={"velocity": ["0.1", "0.2*sin(t)"]},
                                      gains={"a": 40, "b": 2}))
    r = analyze_gains(f, lambda_min=LAMBDA_SQUARE)
    vt = math.hypot(0.1, 0.2)  # sin reaches 1 within the horizon 10
    assert r.applicable == 2 and r.theorem2.vtilde == pytest.approx(vt, rel=1e-3)
    assert r.theorem2.vtilde >= vt
    assert r.theorem2.bound_radius == pytest.approx(2 * 2 * 6 * 1.0 * r.theorem2.vtilde / 2)
    assert r.satisfied == (80 > r.kappa2)


@pytest.mark.parametrize("case, kappa_name", [("paper-case1", "kappa1"), ("paper-case2", "kappa2")])
def test_is_not_satisfied_paper_cases(case, kappa_name):
    f = load_formation(case)
    r = analyze_gains(f)
    lam = _B_ff_lambda(f)
    S0 = float(np.sqrt(((f.initial - f.initial.mean(axis=0)) ** 2).sum() / f.n))
    y = np.concatenate([f.targets[f.edges[:, 1]] - f.targets[f.edges[:, 0]],
                        f.initial[f.edges[:, 1]] - f.initial[f.edges[:, 0]]])
    sigma = float(np.linalg.norm(y, axis=1).min())
    factor = 2 if kappa_name == "kappa1" else 4
    kappa = factor * f.n**2 * S0 / (f.m * sigma * lam)
    assert getattr(r, kappa_name) == pytest.approx(kappa, rel=1e-3)
    assert getattr(r, kappa_name) >= kappa * (1 - 1e-12)  # lambda is a lower bound
    assert not r.satisfied and r.exit_code == 1
    a, b = f.gains
    assert r.ab == a * b < getattr(r, kappa_name)


def test_paper_case_thresholds_match_theory():
    # THEORY.md: case 1 needs a b > 242 with sigma = 3, case 2 needs a b > 342
    assert analyze_gains(load_formation("paper-case1")).kappa1 == pytest.approx(242, abs=0.5)
    assert analyze_gains(load_formation("paper-case2")).kappa2 == pytest.approx(342, abs=0.5)


def test_solver_inconclusive(square_dict):
    r = admissible_region(10.0, 0.1, (1, 5), (1, 5))
    with pytest.raises(SolverError, match="user_limit"):
        design_gains(r, "max-rate", rate_coeffs=(C1, C2), solver_options={"max_iter": 1})
    f = formation_from_dict(make_spec(square_dict, gains={"a": 20, "b": 2}))
    rep = analyze_gains(f, lambda_min=LAMBDA_SQUARE, solver_options={"max_iter": 1})
    assert rep.recommended.status.startswith("inconclusive") and rep.recommended.a is None
    assert rep.exit_code == 3 and rep.verdict.startswith("inconclusive")


def test_default_limits_stated(square):
    r = analyze_gains(square, lambda_min=LAMBDA_SQUARE)
    assert r.region.a_limits == DEFAULT_GAIN_LIMITS["a"]
    assert "default" in r.region.limits_source


# --------------------------------------------------------------------- CLI

runner = CliRunner()


def _write(tmp_path, data) -> str:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_cli_gains_json_paper_case1():
    res = runner.invoke(app, ["gains", "paper-case1", "--json"])
    assert res.exit_code == 1
    d = json.loads(res.stdout)
    for key in ("n", "m", "S0", "sigma", "sigma_source", "lambda_min_used", "kappa1", "kappa2",
                "ab", "theorem1", "theorem2", "region", "recommended"):
        assert key in d
    assert d["n"] == 8 and d["m"] == 15 and d["ab"] == 20
    assert d["theorem1"]["satisfied"] is False and d["region"]["empty"] is True
    assert set(d["recommended"]) >= {"a", "b", "objective", "solver", "status"}
    assert set(d["theorem2"]) >= {"satisfied", "margin", "bound_radius", "vtilde"}


def test_cli_gains_exit_codes(tmp_path, square_dict):
    good = _write(tmp_path, make_spec(square_dict, gains={"a": 20, "b": 2}))
    res = runner.invoke(app, ["gains", good, "--json", "--objective", "min-gain"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["recommended"]["objective"] == "min-gain" and d["recommended"]["status"] == "optimal"
    # min-gain: a = b = sqrt(threshold); the region is the sliding-pattern certificate's
    # (issue 19): a b >= kappa_P(||e(0)||) (1 + margin), no longer the paper's kappa1
    from bearingcert.proofs.pattern import pattern_data
    from bearingcert.rigidity import analyze_rigidity

    f = load_formation(good)
    k = d["region"]["threshold"]
    pd = pattern_data(f, analyze_rigidity(f).lambda_min_lower_bound)
    assert d["pattern_radius"] == pytest.approx(d["apriori"]["pattern"]["r"], rel=1e-12)
    assert d["region"]["kappa"] == pytest.approx(pd.kappa(d["pattern_radius"]), rel=1e-12)
    assert d["region"]["kappa"] < d["apriori"]["conditional"]["kappa"]  # below kappa_S there
    assert d["recommended"]["a"] == pytest.approx(math.sqrt(k), rel=1e-5)
    assert d["recommended"]["settings"]["certifies_radius"] is True
    res = runner.invoke(app, ["gains", good])
    assert res.exit_code == 0 and "Verdict: certified" in res.stdout
    res = runner.invoke(app, ["gains", good, "--objective", "fastest"])
    assert res.exit_code == 2
    res = runner.invoke(app, ["gains", good, "--margin", "-1"])
    assert res.exit_code == 2


def test_cli_gains_inconclusive(tmp_path, square_dict, monkeypatch):
    def failing(*args, **kwargs):
        raise SolverError("user_limit")

    monkeypatch.setattr(analyze_mod, "design_gains", failing)
    good = _write(tmp_path, make_spec(square_dict, gains={"a": 20, "b": 2}))
    res = runner.invoke(app, ["gains", good, "--json"])
    assert res.exit_code == 3
    assert json.loads(res.stdout)["recommended"]["status"] == "inconclusive (user_limit)"


def test_is_dpp_and_reused(monkeypatch, square):
    for effort in (False, True):
        probs = gains_mod._Problems(effort)
        assert all(p.is_dcp(dpp=True) for p in probs.problems.values())
    built = []
    real = gains_mod._Problems

    def counting(effort):
        built.append(effort)
        return real(effort)

    monkeypatch.setattr(gains_mod, "_Problems", counting)
    report = analyze_gains(square, objective="pareto", lambda_min=LAMBDA_SQUARE)
    assert len(report.to_dict()["recommended"]["pareto"]) > 2
    assert len(built) == 1  # the whole sweep reuses one set of compiled problems


def test_effort_limit_from_spec(square_dict):
    data = make_spec(square_dict, gains={"a": 10, "b": 2}, u_max=300.0, bound="1/(t+1)",
                     simulation={"horizon": 10, "regularization": 0.01})
    r = analyze_gains(formation_from_dict(data), lambda_min=LAMBDA_SQUARE)
    # both followers have degree 3; psitilde_max = psitilde(0) = 1; c = 1 / (2 sqrt(0.01)) = 5
    assert r.region.max_degree == 3 and r.region.effort_rhs == pytest.approx(100.0)
    assert r.region.effort_coeff == pytest.approx(5.0, rel=1e-3) and r.region.effort_coeff >= 5.0
    rec = r.recommended
    assert r.region.contains(rec.a, rec.b, rtol=1e-7)
    assert 3 * (2 * rec.a + 5.0 * rec.b) <= 300 * (1 + 1e-6)
    # the region is the sliding-pattern certificate's: no floor on a (the ball's would be
    # a > 2 sqrt(2) Y(r_s) / (lam r_s) = 2 sqrt2 (3/sqrt2) / (lam / sqrt2), reported in a note)
    a_ball = 2 * math.sqrt(2) * (3 / math.sqrt(2)) / (LAMBDA_SQUARE / math.sqrt(2))
    assert r.pattern_radius is not None and rec.a * rec.b >= r.region.threshold * (1 - 1e-9)
    assert any(f"needs a > {a_ball:.6g}" in n for n in r.notes)
    data["simulation"]["regularization"] = 0.0
    r0 = analyze_gains(formation_from_dict(data), lambda_min=LAMBDA_SQUARE)
    assert r0.region.empty and "eps = 0" in r0.region.reason and r0.exit_code == 1


def test_recommended_gains_do_not_depend_on_earlier_solves(square):
    """Reports must be reproducible: a design is the same whatever ran before it."""
    first = analyze_gains(square, objective="min-gain", lambda_min=1 - 1 / np.sqrt(2))
    for objective in ("max-rate", "pareto", "min-gain"):
        analyze_gains(square, objective=objective, lambda_min=1 - 1 / np.sqrt(2))
    again = analyze_gains(square, objective="min-gain", lambda_min=1 - 1 / np.sqrt(2))
    keys = ("a", "b", "status", "rate")
    assert [first.to_dict()["recommended"][k] for k in keys] == \
        [again.to_dict()["recommended"][k] for k in keys]
