"""Issue 18, items 1 and 2: robot ids and starts are what the proof and the simulation share.

* The robot id ``i`` carries only what the schema guarantees (an integer: 0 and
  negative ids are valid), stays an exact integer in every proof path, and the
  simulation evaluates the same ``psi`` as the proof (an id no double holds is
  substituted exactly, robot by robot).
* The start ``x(0)`` is enclosed rigorously exactly as the targets are; every
  start quantity a proof uses comes from that enclosure, and the simulated
  (float) start must lie in it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

import bearingcert
from bearingcert.checks.trajectory import psi_along_trajectory
from bearingcert.proofs import start as proof_module
from bearingcert.gains.apriori.certificate import _e0_bounds
from bearingcert.proofs.start import follower_psi_rows
from bearingcert.proofs.ball import compensation_free_certificate, start_error_bounds
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.symbolic.expressions import ROBOT_ID, parse_expression, parse_number
from bearingcert.proofs.alltime import _id_value, verify_psi_bound_all_time

LAMBDA_SQUARE = 1 - 1 / math.sqrt(2)
BIG = 2**53 + 1  # odd; its nearest double 2^53 is even
LOG_ONE = "10**50*log(1 + 1/10**50)"  # 1 - 5e-51; sympy.N says 0


def _square() -> dict[str, Any]:
    return load_formation("square").spec.model_dump(exclude_none=True)


def _renamed(first_follower: int, dynamics: list[str]) -> dict[str, Any]:
    """The shipped square with follower 3 renamed ``first_follower`` and a default psi."""
    d = _square()
    d["robots"][2]["id"] = first_follower
    d["edges"] = [[first_follower if u == 3 else u, first_follower if v == 3 else v]
                  for u, v in d["edges"]]
    d["dynamics"] = {"default": dynamics}
    return d


# ------------------------------------------------------------------------- item 1: ids


def test_id_symbol_assumes_only_integrality():
    assert ROBOT_ID.is_integer and ROBOT_ID.is_positive is None and ROBOT_ID.is_nonnegative is None
    i = ROBOT_ID
    assert parse_expression("sign(i)", [i]) == sp.sign(i)          # not rewritten to 1
    assert parse_expression("abs(i) - i", [i]) != 0                 # not rewritten to 0
    assert parse_expression("sin(pi*i)", [i]) == 0                  # true for every integer


CASES = [
    (["5*(1 - sign(i))", "0"], {0: 5, -4: 10, BIG: 0}),
    (["5*sin(pi*i/2)**2", "0"], {0: 0, -4: 0, BIG: 5}),
]


def _casadi_psi(f) -> np.ndarray:
    """The CasADi closed loop's psi (p x n_f) at t = 0 and the spec's start."""
    from bearingcert.simulation.closedloop import _psi_matrix

    t = ca.SX.sym("t")
    X = ca.SX.sym("X", f.dimension, f.n)
    fn = ca.Function("psi", [t, X], [_psi_matrix(f, t, X)])
    return np.array(fn(0.0, f.initial.T))


@pytest.mark.parametrize("dynamics,values", CASES, ids=["sign", "sin2"])
@pytest.mark.parametrize("robot_id", [0, -4, BIG])
def test_proof_and_simulation_see_one_psi(monkeypatch, dynamics, values, robot_id):
    f = formation_from_dict(_renamed(robot_id, dynamics))
    pos = list(f.follower_ids).index(robot_id)
    want = values[robot_id]
    # the formation's own row: the id substituted exactly
    assert f.dynamics[pos][0] == want
    # the proof: capture what prove_start hands the all-time verifier, evaluate it the way
    # the verifier substitutes ids, and run the verifier at the value and just below it
    seen: dict[str, Any] = {}

    def capture(dyn, bound, centres, radius, **kw):
        seen.setdefault("args", (dyn, centres, radius, kw))
        return verify_psi_bound_all_time(dyn, bound, centres, radius, **kw)

    monkeypatch.setattr(proof_module, "verify_psi_bound_all_time", capture)
    from bearingcert.dynamics.laws import get_law

    proof_module.prove_start(f, LAMBDA_SQUARE * 0.99, get_law(f.spec.simulation.law), 1e-6)
    dyn, centres, radius, kw = seen["args"]
    ids = kw["ids"]
    assert all(type(v) is int for v in ids)
    expr = sp.sympify(dyn[pos][0])
    if expr.has(ROBOT_ID):
        expr = expr.subs(ROBOT_ID, _id_value(ids[pos]))
    assert expr == want
    for bound, holds in ((sp.Integer(want), True), (sp.Rational(want) - sp.Rational(1, 100), False)):
        if bound < 0:
            continue
        res = verify_psi_bound_all_time([dyn[pos]], bound, centres[pos:pos + 1], radius,
                                        ids=[ids[pos]], labels=[robot_id])
        assert res.holds is holds, res.reason
    # apriori's path: exact ids too
    adyn, aids = follower_psi_rows(f)
    aexpr = sp.sympify(adyn[pos][0])
    aexpr = aexpr.subs(ROBOT_ID, _id_value(aids[pos])) if aexpr.has(ROBOT_ID) else aexpr
    assert aexpr == want
    # the simulation: the CasADi closed loop and the numpy evaluation of the checks
    assert _casadi_psi(f)[0, pos] == pytest.approx(want, abs=1e-12)
    norms = psi_along_trajectory(f, np.array([0.0]), f.initial[None])
    assert norms[0, pos] == pytest.approx(want, abs=1e-12)


def test_huge_id_is_substituted_exactly_not_vectorised():
    f = formation_from_dict(_renamed(BIG, ["5*sin(pi*i/2)**2", "0"]))
    g = f.dynamics_groups
    pos = list(f.follower_ids).index(BIG)
    assert pos in g.override_followers.tolist() and pos not in g.default_followers.tolist()
    assert all(abs(v) <= 2**53 for v in g.default_ids.tolist())
    assert list(g.default_id_values) == [int(v) for v in g.default_ids.tolist()]


def test_follower_with_id_zero_is_not_certified():
    """psi = (5, 0) for ever at id 0: the old symbol said sign(0) = 1, psi = 0, certified."""
    f = formation_from_dict(_renamed(0, ["5*(1 - sign(i))", "0"]))
    assert f.dynamics[0] == (5, 0)
    cert = bearingcert.certify(f)
    assert cert.verdict != "certified"
    assert cert.proof.assumption1 is None or cert.proof.assumption1.holds is not True


# ----------------------------------------------------------------------- item 2: starts


def test_parse_number_float_comes_from_an_enclosure():
    assert sp.N(parse_expression(LOG_ONE), 30) == 0  # the sympy answer the float once was
    assert parse_number(LOG_ONE)[1] == 1.0
    assert parse_number(LOG_ONE + " - 1")[1] == pytest.approx(-5e-51, rel=1e-12)
    assert parse_number("sqrt(2)/2")[1] == math.sqrt(2) / 2


def _log_one() -> mpmath.mpf:
    """``10**50 log(1 + 10**-50)`` to the working precision (``1 - 5e-51``; log1p, no cancellation)."""
    return mpmath.mpf(10) ** 50 * mpmath.log1p(mpmath.mpf(10) ** -50)


def _exact_e0(x4_first: mpmath.mpf, x4_second: str) -> mpmath.mpf:
    """||e(0)|| of the square with follower 4 at (x4_first, x4_second), in 60 digits."""
    e3 = (mpmath.mpf("1.3") - 1) ** 2 + (mpmath.mpf("1.4") - 1) ** 2
    e4 = x4_first ** 2 + (mpmath.mpf(x4_second) - 1) ** 2  # its target is (0, 1)
    return mpmath.sqrt(e3 + e4)


def test_start_outside_the_ball_is_not_certified():
    """x_4(0) = (1 - 5e-51, 1.3): ||e(0)|| = 1.16 > r_sigma = 0.707; floats said x = 0."""
    d = _square()
    d["robots"][3]["initial"] = [LOG_ONE, 1.3]
    f = formation_from_dict(d)
    assert f.initial[3, 0] == 1.0
    ball = compensation_free_certificate(f, LAMBDA_SQUARE * 0.99, psitilde_sup=0.1)
    assert not ball.holds and "too far" in ball.reason
    with mpmath.workdps(60):
        exact = _exact_e0(_log_one(), "1.3")
        assert _log_one() < 1
        assert mpmath.mpf(ball.e0_lower) <= exact <= mpmath.mpf(ball.e0_upper)
    assert ball.e0_upper - ball.e0_lower < 1e-12
    assert ball.e0_lower > ball.radius
    # No ball proves it. The validated transient (docs/theory.md section 16) may: from the
    # rigorous start box, which must hold the exact start (1 - 5e-51, 1.3) and the float one.
    c = bearingcert.certify(f)
    assert c.check("ball").status == "fail" and c.check("pattern").status != "pass"
    if c.verdict == "certified":
        assert c.check("prefix").status == "pass" and c.check("prefix").role == "proof"
        enc = c.proof.prefix.enclosure
        k = 2 * (3 - f.n_leaders)  # robot 4's x coordinate in the followers' state
        with mpmath.workdps(60):
            assert mpmath.mpf(enc.lo[0, k]) <= _log_one() <= mpmath.mpf(enc.hi[0, k])
        assert enc.lo[0, k] <= f.initial[3, 0] <= enc.hi[0, k]


def test_ball_e0_bound_encloses_the_exact_value_inside_the_ball():
    """x_4(0) = (10**50 log(1 + 10**-50) - 1 + 0.1, 1.3): inside the ball, bounds tight."""
    d = _square()
    d["robots"][3]["initial"] = [LOG_ONE + " - 0.9", 1.3]
    f = formation_from_dict(d)
    ball = compensation_free_certificate(f, LAMBDA_SQUARE * 0.99, psitilde_sup=0.1)
    assert ball.holds
    with mpmath.workdps(60):
        exact = _exact_e0(_log_one() - mpmath.mpf("0.9"), "1.3")
        assert mpmath.mpf(ball.e0_lower) <= exact <= mpmath.mpf(ball.e0_upper)
        assert mpmath.mpf(ball.r) >= exact
    e0, e0_hi, why = _e0_bounds(f)
    assert why is None and e0_hi >= float(exact)


def test_a_start_of_the_wrong_shape_is_an_argument_error():
    """``start_enclosure(x0)`` names the shape it wants, as the package's ArgumentError."""
    from bearingcert.errors import ArgumentError

    f = load_formation("square")
    with pytest.raises(ArgumentError, match=r"x0 must have shape \(4, 2\), got \(4, 3\)"):
        f.start_enclosure(np.zeros((4, 3)))
    box = f.start_enclosure(np.ones((4, 2)))  # the right shape: the floats exactly as given
    assert not box.exact and box.lo == box.hi == [[1, 1]] * 4


def test_simulated_start_off_the_exact_start_is_not_proven():
    """A float start that is not the spec's exact start (the old sympy.N float): not proven."""
    d = _square()
    d["robots"][3]["initial"] = [LOG_ONE, 1.3]
    f = formation_from_dict(d)
    bad = f.initial.copy()
    bad[3, 0] = 0.0  # what sympy.N made of the coordinate
    g = dataclasses.replace(f, initial=bad, _initial_float=bad)
    box = g.start_enclosure()
    assert box.exact and "not the spec's exact start" in box.problem
    ball = compensation_free_certificate(g, LAMBDA_SQUARE * 0.99, psitilde_sup=0.1)
    assert not ball.holds and "not proven" in ball.reason and math.isnan(ball.e0_upper)
    lo, hi, why = start_error_bounds(g)
    assert hi is None and why == box.problem
    assert _e0_bounds(g)[2] == box.problem


def test_floats_given_as_the_start_are_exact_as_given():
    f = load_formation("square")
    x0 = f.initial.copy()
    x0[2] = [1.1, 1.2]
    ball = compensation_free_certificate(f, LAMBDA_SQUARE * 0.99, psitilde_sup=0.1, x0=x0)
    e0 = math.hypot(math.hypot(0.1, 0.2), math.hypot(0.2, 0.3))
    assert ball.e0_lower <= e0 <= ball.e0_upper and ball.e0_upper - ball.e0_lower < 1e-15
    # a formation copied with other floats (campaigns): those floats are its start
    g = dataclasses.replace(f, initial=x0)
    assert g.initial_exact is None and not g.start_enclosure().exact
    assert start_error_bounds(g)[2] is None


def test_leader_not_proven_at_its_target_blocks_the_proof():
    d = _square()
    d["robots"][1]["initial"] = ["sin(pi/7)**2 + cos(pi/7)**2", 0]  # = 1, not structurally
    f = formation_from_dict(d)
    assert "leader 2 is not proven to start at its target" in f.start_enclosure().problem
    assert not compensation_free_certificate(f, LAMBDA_SQUARE * 0.99, psitilde_sup=0.1).holds
    d["robots"][1]["initial"] = ["1.0", "0"]  # the same exact value: fine
    assert formation_from_dict(d).start_enclosure().problem is None


def test_spec_start_enclosure_covers_exact_and_simulated_start():
    d = _square()
    d["robots"][2]["initial"] = ["1 + sqrt(2)/5", 1.4]
    f = formation_from_dict(d)
    box = f.start_enclosure()
    assert box.problem is None and box.exact
    lo, hi = box.lo[2][0], box.hi[2][0]
    assert lo <= f.initial[2, 0] <= hi and hi - lo < 2**-50
    assert box.exact_lo[2][0] <= box.exact_hi[2][0] and box.exact_hi[2][0] - box.exact_lo[2][0] < 2**-100
    with mpmath.workdps(60):
        v = 1 + mpmath.sqrt(2) / 5
        assert mpmath.mpf(lo.numerator) / lo.denominator <= v <= mpmath.mpf(hi.numerator) / hi.denominator


def test_float_coincident_start_names_the_rounding():
    d = _square()
    d["robots"][3]["initial"] = [LOG_ONE, "0"]  # 5e-51 from leader 2 at (1, 0)
    f = formation_from_dict(d)
    from bearingcert.errors import SpecError
    from bearingcert.simulation.closedloop import initial_state

    with pytest.raises(SpecError, match="round to the same doubles"):
        initial_state(f)


def test_a_refutation_at_a_point_that_is_not_real_is_not_a_refutation():
    """Found by benchmarks/proof_fuzz.py (seed 1, case 2762): a leader velocity with acos(10)
    (not a real number) moved the targets off the reals; Assumption 1 was 'refuted' at
    x = (nan, 2). A counterexample must be a finite real point, else "not proven"."""
    from bearingcert.proofs.alltime import verify_psi_bound_all_time
    from bearingcert.symbolic.expressions import TIME, position_symbols

    x1, x2 = position_symbols(2)
    t = TIME
    psi = [[sp.Rational(7, 10) * sp.sin(x2) / (t + 1), sp.Integer(1)]]
    bound = sp.Rational(1, 2) / (t + 1)
    disp = (t * sp.Float(0.001) / 7 / sp.acos(10), t)
    res = verify_psi_bound_all_time(psi, bound, np.array([[1.0, 1.0]]), 0.3, ids=[1],
                                    labels=[1], displacement=disp, max_evaluations=400)
    assert res.holds is None and "not a finite real point" in res.reason
    # the same with a real velocity is a genuine refutation, at a finite point
    real = verify_psi_bound_all_time(psi, bound, np.array([[1.0, 1.0]]), 0.3, ids=[1],
                                     labels=[1], displacement=(t / 1000, t), max_evaluations=400)
    assert real.holds is False and all(math.isfinite(c) for c in real.counterexample["x"])


def test_fuzzer_seed1_cases_3881_and_3940_neither_hang_nor_traceback():
    """benchmarks/proof_fuzz.py (seed 1): parsing (1e-3**1000)**1000 built a rational of three
    million digits (a hang); psi = max(e/14, asin(i)) at the id -47 is not real and sympy's
    substitution raised ValueError out of the proof. Now: the power is kept as a power (its
    value enclosed later) and the follower's claim is 'not proven'."""
    from bearingcert.proofs.alltime import verify_psi_bound_all_time
    from bearingcert.symbolic.expressions import ROBOT_ID, TIME, parse_expression, position_symbols

    e = parse_expression("((1e-3)**1000)**1000")
    # kept as a power of a 10^3000-sized rational, not expanded to 3 million digits
    assert isinstance(e, sp.Pow) and e.exp == 1000 and int(e.base.q).bit_length() < 20000
    assert parse_expression("(1/3)**4") == sp.Rational(1, 81)  # small powers stay exact
    syms = (TIME, ROBOT_ID, *position_symbols(3))
    psi = [parse_expression(s, syms) for s in
           ("max((e / 2/7), asin(i))", "0.001/(1 + 0.5*t)*sin((i / x3))", "0")]
    res = verify_psi_bound_all_time([tuple(psi)] * 2, parse_expression("2/(1 + 0.5*t)", (TIME,)),
                                    np.array([[3.0, 1.0, -0.5], [0.0, 0.0, 0.0]]), 1.0,
                                    ids=[-47, 5], labels=[-47, 5], max_evaluations=200)
    assert res.holds is not True


def test_a_refutation_far_beyond_float_resolution_names_its_offset():
    """benchmarks/proof_fuzz.py (seed 1, case 5065): leaders at 1e300 carry x*(t) to 3.6e302,
    where floats are 5e286 apart; the refutation (rigorous on the box around x*(t)) was
    reported at a float x that is not within r of x*(t). The counterexample now names the
    exact offset from the moving target, within r."""
    from bearingcert.proofs.alltime import verify_psi_bound_all_time
    from bearingcert.symbolic.expressions import TIME, position_symbols

    x1, x2 = position_symbols(2)
    t = TIME
    psi = [[sp.Integer(0), sp.Float("0.0099") / (t + 2) * sp.atan(sp.Rational(1, 2) - x1)]]
    res = verify_psi_bound_all_time(psi, 2 / (1 + t ** 2), np.array([[1.0, 1.0]]), 0.1,
                                    ids=[0], labels=[0],
                                    displacement=(sp.Float("1e300") * t, t / (t + 1)),
                                    max_evaluations=400)
    assert res.holds is False
    off = res.counterexample["offset"]
    assert len(off) == 2 and all(abs(o) <= 0.1 * (1 + 1e-12) for o in off)
