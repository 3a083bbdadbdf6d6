"""A-priori (invariant-ball) certificates and the all-time proofs (issue 9, items 1 and 5).

The closed forms are derived here with sympy from THEORY.md's formulas
("Certificates that are proofs"), with the exact lambda_min(B_ff), independently
of bearingcert.gains.apriori.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
import sympy as sp
from conftest import make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.gains import (
    analyze_gains,
    ball_edge_data,
    certified_radius,
    check_condition,
    kappa_apriori,
    rate_apriori,
    set_radius,
)
from bearingcert.rigidity import analyze_rigidity
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.symbolic.expressions import TIME as t
from bearingcert.symbolic.expressions import ROBOT_ID, position_symbols
from bearingcert.proofs.alltime import verify_psi_bound_all_time
from bearingcert.proofs.forms import compactify, time_interval
from bearingcert.proofs.sups import sup_norm_all_time

r_ = sp.Symbol("r", nonnegative=True)
runner = CliRunner()

SQUARE_T = [(0, 0), (1, 0), (1, 1), (0, 1)]
SQUARE_E = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)]
TRI_T = [(0, 0), (1, 0), (sp.Rational(1, 2), sp.sqrt(3) / 2)]
TRI_E = [(0, 1), (0, 2), (1, 2)]


# --------------------------------------------------------------------------- closed forms


def _exact_lambda(targets, edges, nl):
    """lambda_min(B_ff) exactly (sympy), from the definition of the bearing Laplacian."""
    p = len(targets[0])
    n = len(targets)
    X = [sp.Matrix(x) for x in targets]
    B = sp.zeros(p * n, p * n)
    for i, j in edges:
        y = X[j] - X[i]
        z = y / sp.sqrt((y.T * y)[0])
        P = sp.eye(p) - z * z.T
        for u, v in ((i, j), (j, i)):
            B[p * u:p * u + p, p * u:p * u + p] += P
            B[p * u:p * u + p, p * v:p * v + p] -= P
    Bff = B[p * nl:, p * nl:]
    return sp.nsimplify(min(Bff.eigenvals(), key=lambda v: float(v)))


def _closed_form(targets, edges, nl, ab, lam, condition, theorem=1):
    """r* from THEORY.md: kappa(r*) = a b, with sigma, Y, Sbar on E_f (exact)."""
    n = len(targets)
    nf = n - nl
    X = [sp.Matrix(x) for x in targets]
    Ef = [(i, j) for i, j in edges if i >= nl or j >= nl]
    mf = len(Ef)
    L = [sp.sqrt(((X[j] - X[i]).T * (X[j] - X[i]))[0]) for i, j in Ef]
    c = [sp.sqrt(2) if (i >= nl and j >= nl) else 1 for i, j in Ef]
    xbar = sum(X, sp.zeros(len(targets[0]), 1)) / n
    S_star = sp.sqrt(sum(((x - xbar).T * (x - xbar))[0] for x in X) / n)
    r_sigma = min((Lk / ck for Lk, ck in zip(L, c)), key=lambda v: float(v))
    # sigma and Y are piecewise linear: the active edges at mid-range hold on (0, r_sigma) here
    mid = r_sigma / 2
    ks = min(range(mf), key=lambda k: float(L[k] - c[k] * mid))
    ky = max(range(mf), key=lambda k: float(L[k] + c[k] * mid))
    for k in range(mf):  # check that the pieces are the active ones on the whole range
        for rv in (sp.Rational(1, 100) * r_sigma, sp.Rational(99, 100) * r_sigma):
            assert float(L[k] - c[k] * rv) >= float(L[ks] - c[ks] * rv) - 1e-15
            assert float(L[k] + c[k] * rv) <= float(L[ky] + c[ky] * rv) + 1e-15
    sigma = L[ks] - c[ks] * r_
    Y = L[ky] + c[ky] * r_
    Sbar = S_star + r_ / sp.sqrt(n)
    f = 1 if theorem == 1 else 2
    kappa = f * (2 * n**2 * Sbar if condition == "paper" else nf * Y) / (mf * sigma * lam)
    roots = [s for s in sp.solve(sp.Eq(kappa, ab), r_)
             if s.is_real and 0 <= float(s) < float(r_sigma)]
    assert len(roots) == 1
    return sp.radsimp(roots[0]), kappa


def _data(targets, edges, nl):
    arr = np.array([[float(v) for v in x] for x in targets])
    return ball_edge_data(arr, np.array(edges), nl, targets_exact=sp.Matrix(targets))


@pytest.mark.parametrize("condition, expected", [
    ("paper", (583 * sp.sqrt(2) - 300) / 1442),
    ("sharpened", (4951 * sp.sqrt(2) - 300) / 10199),
])
def test_square_closed_form(condition, expected):
    lam = _exact_lambda(SQUARE_T, SQUARE_E, 2)
    assert sp.simplify(lam - (1 - sp.sqrt(2) / 2)) == 0
    root, _ = _closed_form(SQUARE_T, SQUARE_E, 2, 40, lam, condition)
    assert sp.simplify(root - expected) == 0  # docs/theory.md section 12
    rad = certified_radius(_data(SQUARE_T, SQUARE_E, 2), 20.0, 2.0, float(lam),
                           condition=condition)
    assert rad.verified and rad.radius == pytest.approx(float(root), abs=1e-9)
    assert rad.radius <= rad.radius_float


@pytest.mark.parametrize("condition, expected", [
    ("paper", (127 - 60 * sp.sqrt(3)) / 73),
    ("sharpened", sp.Rational(19, 21)),
])
def test_triangle_closed_form(condition, expected):
    lam = _exact_lambda(TRI_T, TRI_E, 2)
    assert lam == sp.Rational(1, 2)
    root, _ = _closed_form(TRI_T, TRI_E, 2, 20, lam, condition)
    assert sp.simplify(root - expected) == 0
    rad = certified_radius(_data(TRI_T, TRI_E, 2), 10.0, 2.0, 0.5, condition=condition)
    assert rad.verified and rad.radius == pytest.approx(float(root), abs=1e-9)


@pytest.mark.parametrize("name", ["square", "paper-case1", "bipyramid-3d"])
def test_verified_radius_is_tight(name):
    """r* satisfies the condition (proved); r* (1 + 1e-6) does not."""
    f = load_formation(name)
    lam = analyze_rigidity(f).lambda_min_lower_bound
    data = ball_edge_data(f.targets, f.edges, f.n_leaders, targets_exact=f.targets_exact)
    a, b = f.gains
    for condition in ("paper", "sharpened"):
        rad = certified_radius(data, a, b, lam, condition=condition)
        if not rad.verified:
            assert rad.radius == 0.0 and rad.kappa_at_zero >= a * b
            continue
        assert check_condition(data, rad.radius, a, b, lam, condition=condition).holds
        above = rad.radius * (1 + 1e-6)
        assert kappa_apriori(data, above, lam, condition=condition) >= a * b
        assert not check_condition(data, above, a, b, lam, condition=condition).holds


def test_theory_md_figures():
    """THEORY.md's measured figures (float lambda), and the proven ones just below them."""
    expect = {  # name: (kappa_paper(0), kappa_sharp(0), r*_paper, r*_sharp) from THEORY.md
        "square": (None, None, 0.3637, 0.6571),
        "paper-case1": (107.4, 6.80, None, 1.219),
        "bipyramid-3d": (None, None, 0.4679, 1.2820),
    }
    for name, (kp0, ks0, rp, rs) in expect.items():
        f = load_formation(name)
        rig = analyze_rigidity(f)
        data = ball_edge_data(f.targets, f.edges, f.n_leaders, targets_exact=f.targets_exact)
        a, b = f.gains
        if kp0 is not None:
            assert kappa_apriori(data, 0.0, rig.lambda_min, condition="paper") == \
                pytest.approx(kp0, abs=0.05)
            assert kappa_apriori(data, 0.0, rig.lambda_min) == pytest.approx(ks0, abs=0.005)
        for cond, want in (("paper", rp), ("sharpened", rs)):
            flt = certified_radius(data, a, b, rig.lambda_min, condition=cond)
            proven = certified_radius(data, a, b, rig.lambda_min_lower_bound, condition=cond)
            if want is None:
                assert flt.radius == 0.0 and proven.radius == 0.0
                continue
            assert flt.radius == pytest.approx(want, abs=5e-4)
            # the rigorous lambda bound is a little lower: the proven radius is a little smaller
            assert proven.radius <= flt.radius and proven.radius == pytest.approx(want, rel=2e-3)


def test_paper_case1_sharpened_ball_but_start_outside():
    """Issue 9 item 6: the paper's own condition fails everywhere, the sharpened one certifies a
    ball around the target, and the paper's start is outside it."""
    r = analyze_gains(load_formation("paper-case1"))
    ap = r.apriori
    assert ap.paper.radius == 0.0 and ap.paper.kappa_at_zero > 100
    assert 1.21 < ap.sharpened.radius < 1.219
    assert ap.e0_norm == pytest.approx(23.639, abs=1e-3) and ap.certified_by is None
    assert ap.assumption1_all_time is True  # |sin| bounds hold on any ball
    assert r.verdict == "not certified" and r.exit_code == 1
    assert r.region.empty
    # the region is the sliding-pattern certificate's (issue 19): no ball reaches the start
    assert r.region.reason.startswith("the radius 23.639 is not inside the geometric limit "
                                      "r_sigma = 2.12132")
    assert r.pattern_radius == pytest.approx(23.639, abs=1e-3)


def test_square_start_certified_by_sharpened_only():
    r = analyze_gains(load_formation("square"))
    ap = r.apriori
    assert ap.paper.radius < ap.e0_norm < ap.sharpened.radius
    assert ap.certified_by == "sharpened" and ap.certified and r.verdict == "certified"
    at = ap.at_start_sharpened
    assert at.r >= ap.e0_norm and at.r == pytest.approx(ap.e0_norm, rel=1e-12)
    data = ap.data
    # proven bounds (at r = an upper bound of ||e(0)||) against the floats
    assert at.sigma <= data.sigma(ap.e0_norm) + 1e-15
    assert at.sigma == pytest.approx(1 - math.sqrt(2) * ap.e0_norm)
    assert at.Y == pytest.approx(math.sqrt(2) + ap.e0_norm)
    assert at.Sbar == pytest.approx(math.sqrt(0.5) + ap.e0_norm / 2)
    lam = ap.lambda_min
    rate = 20 * lam / at.Y - 2 / (2 * 5 * at.sigma)
    # at.Y, at.sigma are rounded outward, so the float formula may fall an ulp below the
    # proven rate (which is a lower bound of the exact one)
    assert at.rate <= rate * (1 + 1e-15) and at.rate == pytest.approx(rate, rel=1e-12)
    assert rate_apriori(data, ap.e0_norm, 20, 2, lam) == pytest.approx(rate, rel=1e-9)
    env = ap.envelope([0.0, 1.0])
    assert env[0] >= ap.e0_norm and env[1] == pytest.approx(ap.e0_upper * math.exp(-at.rate / 2))


def test_leader_leader_edges_do_not_change_the_certificate(square_dict):
    """Issue 9: leader-leader edges count in the paper's m; they must not in m_f."""
    base = make_spec(square_dict, gains={"a": 20, "b": 2})
    extra = [{"id": k, "role": "leader", "target": [10 + k, -5]} for k in range(5, 10)]
    base["robots"] = base["robots"] + extra
    leaders = [1, 2, 5, 6, 7, 8, 9]
    base["edges"] = base["edges"] + [[k, k + 1] for k in range(5, 9)] + [[2, 5]]
    have = {frozenset(e) for e in base["edges"]}
    more = [list(p) for p in itertools.combinations(leaders, 2) if frozenset(p) not in have][:15]
    assert len(more) == 15
    with_ll = make_spec(base, edges=base["edges"] + more)
    f1, f2 = formation_from_dict(base), formation_from_dict(with_ll)
    assert f2.m == f1.m + 15
    r1 = analyze_gains(f1, lambda_min=1 - 1 / math.sqrt(2))
    r2 = analyze_gains(f2, lambda_min=1 - 1 / math.sqrt(2))
    assert r2.kappa1 < r1.kappa1  # the paper's condition is loosened by them ...
    d1, d2 = r1.apriori.to_dict(), r2.apriori.to_dict()
    for key in ("m", "assumption1", "assumption1_certified_ball"):
        d1.pop(key), d2.pop(key)
    assert d1 == d2  # ... the a-priori certificate is not
    assert d1["m_f"] == 5 and r1.region.threshold == r2.region.threshold


# --------------------------------------------------------------------------- Assumption 1


def test_psi_beyond_the_horizon_refuted(square_dict):
    """Issue 9: psi = (0.001 exp(t), 0) respects bound 1 up to the horizon 5, not after."""
    f = formation_from_dict(make_spec(square_dict, gains={"a": 20, "b": 2},
                                      dynamics={"default": ["0.001*exp(t)", "0"]}, bound="1",
                                      simulation={"horizon": 5}))
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2))
    ap = r.apriori
    assert ap.certified_by == "sharpened"  # the condition alone would certify ...
    assert ap.assumption1_all_time is False  # ... but Assumption 1 fails for t > ln(1000)
    cex = ap.assumption1.counterexample
    assert cex["t"] > math.log(1000) and cex["psi_norm"] > cex["psitilde"] == 1.0
    assert not ap.certified and r.verdict == "not certified" and r.exit_code == 1
    d = r.to_dict()["apriori"]
    assert d["assumption1_all_time"] is False and "psi" in d["assumption1_reason"]


def test_assumption1_holds_up_to_some_time_only():
    psi = [(sp.Rational(1, 2) / (t + 1), sp.Integer(0))]
    res = verify_psi_bound_all_time(psi, sp.exp(-t), np.zeros((1, 2)), 1.0)
    # 0.5 e^t / (t + 1) <= 1 only for t <= 1.678...
    assert res.holds is False and res.counterexample["t"] > 1.678
    assert res.counterexample["psi_norm"] > res.counterexample["psitilde"]


def test_assumption1_shipped_and_paper_case():
    x1, x2 = position_symbols(2)
    i = ROBOT_ID  # the parser's own id symbol (a look-alike would be a different symbol)
    psi = [(sp.sin(i * x1) / (2 * (t + 1)), sp.sin(i * x2) / (2 * (t + 1)))] * 6
    res = verify_psi_bound_all_time(psi, 1 / (t + 1), np.zeros((6, 2)), 30.0, ids=range(3, 9))
    assert res.holds is True and res.ratio_bound == pytest.approx(math.sqrt(0.5))
    assert res.method.startswith("interval arithmetic on compactified time")
    for name in ("square", "paper-case1", "paper-case2", "bipyramid-3d", "cycle",
                 "near-degenerate"):
        ap = analyze_gains(load_formation(name)).apriori
        assert ap.assumption1_all_time is True, (name, ap.assumption1.reason)


def test_assumption1_refuted_where_bisection_starves():
    """sin(x1)^2 + sin(x2)^2 > 1 near (pi/2, pi/2): a counterexample, not 'undecided'."""
    x1, x2 = position_symbols(2)
    res = verify_psi_bound_all_time([(sp.sin(x1) / (t + 1), sp.sin(x2) / (t + 1))], 1 / (t + 1),
                                    np.zeros((1, 2)), 2.0)
    assert res.holds is False
    x = res.counterexample["x"]
    assert math.sin(x[0]) ** 2 + math.sin(x[1]) ** 2 > 1


def test_assumption1_moving_ball():
    """x1 / 10 is bounded on a fixed ball, not on one that moves with d(t) = t / 10."""
    x1, _ = position_symbols(2)
    psi = [(x1 / (10 * (t + 1)), sp.Integer(0))]
    fixed = verify_psi_bound_all_time(psi, 1 / (t + 1), np.array([[1.0, 1.0]]), 2.0)
    assert fixed.holds is True
    moving = verify_psi_bound_all_time(psi, 1 / (t + 1), np.array([[1.0, 1.0]]), 2.0,
                                       displacement=(t / 10, sp.Integer(0)))
    assert moving.holds is False and moving.counterexample["t"] > 70
    assert moving.counterexample["x"][0] > 10
    unknown = verify_psi_bound_all_time(psi, 1 / (t + 1), np.array([[1.0, 1.0]]), 2.0,
                                        displacement=None)
    assert unknown.holds is None and "closed form" in unknown.reason


def test_negative_bound_and_trivial_cases():
    res = verify_psi_bound_all_time([(sp.Integer(0), sp.Integer(0))], 1 / (t + 1) - sp.Rational(1, 2),
                                    np.zeros((1, 2)), 1.0)
    assert res.holds is False and "psitilde < 0" in res.reason
    zero = verify_psi_bound_all_time([(sp.Integer(0), sp.Integer(0))], sp.Integer(0),
                                     np.zeros((1, 2)), 1.0)
    assert zero.holds is True and zero.method.startswith("trivial")


def test_compactified_time():
    from mpmath import iv

    assert compactify((t + 1) / (t + 2)).free_symbols == {sp.Symbol("s", real=True)}
    assert float(time_interval(iv.mpf([0.5, 0.75])).a) == 1.0
    assert float(time_interval(iv.mpf([0.5, 0.75])).b) == 3.0


# --------------------------------------------------------------------------- vtilde, Theorem 2


def test_vtilde_all_time():
    v = sup_norm_all_time([sp.Rational(1, 10), sp.sin(t) / 5])
    assert v.proven and math.hypot(0.1, 0.2) <= v.value <= math.hypot(0.1, 0.2) * (1 + 1e-3)
    # a speed that exceeds any bound after the horizon
    grows = sup_norm_all_time([sp.exp(t) / 1000, sp.Integer(0)])
    assert not grows.proven and grows.value is None
    case2 = load_formation("paper-case2")
    v2 = sup_norm_all_time(case2.leader_velocity)
    # 0.1 sin(pi t/80) + 0.01 cos(pi t/50)^5 reaches 0.11 at t = 200: sup = sqrt(0.01 + 0.0121)
    assert v2.proven and math.sqrt(0.0221) <= v2.value <= math.sqrt(0.0221) * (1 + 1e-3)


def test_velocity_unbounded_after_horizon_not_certified(square_dict):
    f = formation_from_dict(make_spec(square_dict, gains={"a": 30, "b": 2},
                                      leaders={"velocity": ["0.001*exp(t)", "0"]},
                                      simulation={"horizon": 5}))
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2))
    assert r.theorem2.vtilde < 0.2  # the horizon's sup looks harmless
    assert r.apriori.vtilde.proven is False and r.apriori.certified_by is None
    assert r.apriori.sharpened.radius == 0.0 and "vtilde" in r.apriori.sharpened.reason
    assert r.verdict.startswith("inconclusive") and r.exit_code == 3
    assert r.region.empty and "vtilde" in r.region.reason


def _moving_square(square_dict, **changes):
    data = make_spec(square_dict, **{"leaders": {"velocity": ["0.01", "0"]}, **changes})
    return formation_from_dict(data)


def test_theorem2_ball(square_dict):
    f = _moving_square(square_dict, gains={"a": 30, "b": 2})
    ap = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2)).apriori
    assert ap.theorem == 2 and ap.vtilde.value == pytest.approx(0.01)
    at = ap.at_start_sharpened
    assert ap.certified_by == "sharpened" and at.holds
    # 2 n_f Y / (m_f sigma lambda) at r = ||e(0)|| (the set's ball is smaller)
    lam = ap.lambda_min
    assert at.kappa == pytest.approx(2 * 2 * at.Y / (5 * at.sigma * lam), rel=1e-12)
    rho = 2 * 2 * 5 * at.sigma * 0.01 / math.sqrt(2)
    assert at.set_radius == pytest.approx(rho, rel=1e-9) and rho < at.r
    assert at.rate == pytest.approx(30 * lam / at.Y - 2 / (2 * 5 * at.sigma)
                                    - 2 / (2 * 2 * 5 * at.sigma), rel=1e-9)
    env = ap.envelope_dict()
    assert env["ultimate_radius"] <= at.set_radius
    assert set_radius(ap.data, at.r, 2.0, 0.01) == pytest.approx(rho, rel=1e-9)
    # the certified radius solves 2 kappa_S(r*) = a b (sigma = 1 - sqrt2 r, Y = sqrt2 + r)
    rs = ap.sharpened.radius
    k = 2 * 2 * (math.sqrt(2) + rs) / (5 * (1 - math.sqrt(2) * rs) * lam)
    assert ap.sharpened.verified and k == pytest.approx(60, rel=1e-9) and k < 60
    assert ap.sharpened.min_radius < ap.e0_norm < rs


def test_max_rate_optimises_theorem2_rate(square_dict):
    """Issue 9: for moving leaders max-rate maximises Theorem 2's rate, not Theorem 1's."""
    f = _moving_square(square_dict, gains={"a": 30, "b": 2}, u_max=300.0, bound="1/(t+1)",
                       simulation={"horizon": 10, "regularization": 0.01})
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2), objective="max-rate")
    ap, rec = r.apriori, r.recommended
    data, lam = ap.data, ap.lambda_min
    e0 = ap.e0_upper
    c1 = lam / float(data.Y_upper(e0))
    c2 = 1.5 * 2 / (5 * float(data.sigma_lower(e0)))  # n_f / (b m_f sigma) + n_f / (2 b m_f sigma)
    assert rec.settings["c1"] == pytest.approx(c1) and rec.settings["c2"] == pytest.approx(c2)
    coeff = r.region.effort_coeff  # 1 / (2 sqrt(0.01)) = 5: on 2 a + 5 b = 100
    assert coeff == pytest.approx(5.0, rel=1e-3)
    # stationarity on the effort line: b = sqrt(2 c2 / (c1 coeff)); Theorem 1's c2 is 2/3 of it
    assert rec.b == pytest.approx(math.sqrt(2 * c2 / (c1 * coeff)), rel=1e-3)
    assert rec.b > math.sqrt(2 * (c2 / 1.5) / (c1 * coeff)) * 1.1
    assert rec.rate == pytest.approx(rate_apriori(data, e0, rec.a, rec.b, lam, theorem=2),
                                     rel=1e-6)
    assert rec.bound_radius == pytest.approx(set_radius(data, e0, rec.b, 0.01), rel=1e-6)
    assert rec.settings["certifies_start"] is True


def test_min_bound_minimises_theorem2_set(square_dict):
    f = _moving_square(square_dict, gains={"a": 30, "b": 2})
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2), objective="min-bound")
    rec, ap = r.recommended, r.apriori
    # smallest b with a b >= kappa2_S(||e(0)||) (1.1) at a = a_hi = 100 (default limits)
    assert rec.a == pytest.approx(100.0) and rec.b == pytest.approx(r.region.threshold / 100,
                                                                    rel=1e-5)
    assert rec.bound_radius == pytest.approx(set_radius(ap.data, ap.e0_upper, rec.b, 0.01),
                                             rel=1e-6)


def test_theorem2_set_must_fit_the_ball(square_dict):
    """b large enough that the set exceeds ||e(0)||: the region caps b (with the reason)."""
    f = _moving_square(square_dict, gains={"a": 30, "b": 2},
                       leaders={"velocity": ["0.5", "0"]},
                       gain_limits={"a": [1, 50], "b": [2, 4]})
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2))
    assert r.region.empty and "set must fit in the ball" in r.region.reason


# --------------------------------------------------------------------------- CLI


def test_cli_gains_json_apriori_keys():
    res = runner.invoke(app, ["gains", "square", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    ap = d["apriori"]
    for key in ("e0_norm", "radius_paper", "radius_sharpened", "certified_by",
                "assumption1_all_time", "assumption1_reason", "sigma", "Y", "Sbar", "rate",
                "method"):
        assert key in ap
    # the proofs that decide are the sliding patterns and the compensation-free ball (both
    # hold on the square); the paper-style radii are conditional
    assert ap["certified_by"] == "sliding-pattern certificate and compensation-free invariant ball"
    assert ap["assumption1_all_time"] is True
    assert ap["radius_sharpened"] == pytest.approx(0.657053, abs=1e-6)
    assert ap["conditional"]["certified_by"] == "sharpened"
    assert d["theorem1"]["method"].startswith("the paper's condition (8) evaluated with sigma")
    assert "not proven" in d["theorem1"]["method"]
    human = runner.invoke(app, ["gains", "square"])
    assert "radius r* = 0.657" in human.stdout
    assert "Proof for all t >= 0 (compensation-free invariant ball): PROVEN" in human.stdout


def test_spec_gains_outside_limits_or_effort_not_certified():
    """Issue 9: gain_limits and u_max are part of the verdict."""
    base = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    out = formation_from_dict(make_spec(base, gains={"a": 60, "b": 2}))
    r = analyze_gains(out)
    assert r.apriori.certified_by == "sharpened" and r.apriori.certified
    assert r.spec_gains.in_limits is False and r.verdict == "not certified"
    tight = formation_from_dict(make_spec(base, u_max=1.0))
    r = analyze_gains(tight)
    # deg 3 (2 a + b 0.1^2 / (2 sqrt(1e-6))) = 3 (40 + 10) = 150 > u_max = 1
    assert r.spec_gains.input_bound == pytest.approx(150.0, rel=1e-3)
    assert r.spec_gains.effort_ok is False and r.verdict == "not certified"
    assert r.to_dict()["spec_gains"]["effort_ok"] is False
