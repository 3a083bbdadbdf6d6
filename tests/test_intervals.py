"""Interval enclosures, Assumption 1 checks and sup norms (bearingcert.symbolic.intervals)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from bearingcert.errors import ExpressionError
from bearingcert.model import load_formation
from bearingcert.symbolic.expressions import TIME as t
from bearingcert.symbolic.expressions import parse_expression, position_symbols
from bearingcert.symbolic.intervals import (
    INTERVAL_METHOD,
    SAMPLING_METHOD,
    IntervalUnsupported,
    compile_interval,
    enclose,
    sup_norm,
    verify_psi_bound,
)

X1, X2 = position_symbols(2)
WIDE = np.array([[[-20.0, 20.0], [-20.0, 20.0]]])

EXPRESSIONS = [
    "sin(3*x1)/(2*(t+1)) + cos(x2)**3",
    "tan(x1/4) - exp(-t) * x2**2",
    "log(1 + x1**2) + sqrt(t + 1) - abs(x2)",
    "asin(x1/25) + acos(x2/25) + atan(t - x1)",
    "sinh(x1/10) * cosh(x2/10) - tanh(t - 3)",
    "atan2(x2, x1) + sign(x1 - 1)",
    "min(x1, x2, t) + max(x1*x2, 1/(t+2))",
    "(t + 1)**(1/3) - (t + 2)**(-3/2) + 2**(x1/10) + pi*e",
    "(x1 - x2)**2 - x1**2 + 0.1*x1*x2",
]


@pytest.mark.parametrize("text", EXPRESSIONS)
def test_enclose_contains_samples(text):
    expr = parse_expression(text, (t, X1, X2))
    rng = np.random.default_rng(1)
    f = sp.lambdify((t, X1, X2), expr, "numpy")
    for _ in range(6):
        c = rng.uniform(-10, 10, size=2)
        w = rng.uniform(0.01, 4, size=2)
        t0 = rng.uniform(0, 5)
        box = {t: (t0, t0 + 1.0), X1: (c[0], c[0] + w[0]), X2: (c[1], c[1] + w[1])}
        lo, hi = enclose(expr, box)
        pts = [rng.uniform(a, b, 400) for a, b in box.values()]
        with np.errstate(all="ignore"):
            vals = np.broadcast_to(f(*pts), (400,))
        vals = vals[np.isfinite(vals)]
        assert lo <= vals.min() and vals.max() <= hi, (text, box, lo, hi)


def test_enclose_known_values():
    assert enclose(1 / (t + 1), {t: (0.0, 3.0)}) == (0.25, 1.0)
    lo, hi = enclose(sp.sin(t) ** 2 + sp.cos(t) ** 2, {t: (0.0, 0.0)})
    assert lo <= 1.0 <= hi and hi - lo < 1e-15
    # the dependency problem: x - x encloses [-1, 1] on [0, 1], never less than the truth
    assert enclose(X1 - 2 * X1 + X1 + t - t, {t: (0.0, 1.0), X1: (0.0, 1.0)}) == (0.0, 0.0)
    lo, hi = enclose(X1 * (1 - X1), {X1: (0.0, 1.0)})
    assert lo <= 0.0 and hi >= 0.25


def test_enclose_atan2_branch_cut():
    # x1 < 0 and x2 crossing 0: the values near +pi and -pi are both in the range
    lo, hi = enclose(sp.atan2(X2, X1), {X1: (-1.0, -0.5), X2: (-0.1, 0.1)})
    assert lo <= -math.pi + 0.2 and hi >= math.pi - 1e-12
    lo, hi = enclose(sp.atan2(X2, X1), {X1: (1.0, 3.0), X2: (1.0, 2.0)})
    assert lo <= math.atan2(1, 3) <= lo + 1e-12 and hi - 1e-12 <= math.atan2(2, 1) <= hi


def test_enclose_sign_min_max():
    assert enclose(sp.sign(X1), {X1: (-1.0, 2.0)}) == (-1.0, 1.0)
    assert enclose(sp.sign(X1), {X1: (0.5, 2.0)}) == (1.0, 1.0)
    assert enclose(sp.Min(X1, 3), {X1: (1.0, 5.0)}) == (1.0, 3.0)
    assert enclose(sp.Max(X1, X2), {X1: (1.0, 2.0), X2: (0.0, 3.0)}) == (1.0, 3.0)


def test_enclose_not_real_is_unbounded():
    assert enclose(sp.log(X1), {X1: (-1.0, 1.0)}) == (-math.inf, math.inf)


def test_compile_interval_error():
    with pytest.raises(IntervalUnsupported, match="gamma"):
        compile_interval(sp.gamma(t), [t])
    with pytest.raises(ExpressionError, match="x1"):
        compile_interval(X1 + t, [t])


def test_sup_norm_known():
    value, rec = sup_norm([3 * sp.cos(t), 4 * sp.sin(t)], (0.0, 10.0), rtol=1e-4)
    assert 4.0 <= value <= 4.0 * (1 + 1e-4) + 1e-12
    assert rec.rigorous and rec.settings["converged"] and rec.sampled <= 4.0
    value, rec = sup_norm([t**2 - 2 * t], (0.0, 3.0))  # |.| max 3 at t = 3 (min -1 at t = 1)
    assert 3.0 <= value <= 3.003
    assert sup_norm([sp.Integer(0), sp.Integer(0)], (0.0, 1.0))[0] == 0.0


def test_sup_norm_paper_case2_velocity():
    v = load_formation("paper-case2").leader_velocity
    value, rec = sup_norm(v, (0.0, 60.0), rtol=1e-4)
    ts = np.linspace(0.0, 60.0, 600_001)
    dense = np.hypot(0.1, 0.1 * np.sin(np.pi * ts / 80) + 0.01 * np.cos(np.pi * ts / 50) ** 5).max()
    assert dense <= value <= dense * (1 + 1e-4) + 1e-9
    assert rec.sampled <= dense + 1e-15 and rec.settings["lower_bound"] <= dense + 1e-12


def test_sup_norm_budget_still_an_upper_bound():
    value, rec = sup_norm([sp.sin(7 * t) * sp.exp(-t / 5)], (0.0, 20.0), max_evaluations=5)
    assert not rec.settings["converged"]
    ts = np.linspace(0, 20, 200_001)
    assert value >= np.abs(np.sin(7 * ts) * np.exp(-ts / 5)).max()


def test_sup_norm_sampling_fallback():
    value, rec = sup_norm([sp.gamma(t)], (1.0, 2.0), sampling_margin=0.05)
    assert rec.method == SAMPLING_METHOD and not rec.rigorous
    assert rec.sampled == pytest.approx(1.0) and value == pytest.approx(1.05)


def test_verify_psi_bound_paper_dynamics():
    f = load_formation("paper-case1")
    boxes = np.tile(WIDE, (f.n_followers, 1, 1))
    check = verify_psi_bound(f.dynamics, f.bound, boxes, (0.0, 30.0))
    assert check.holds is True and check.method == INTERVAL_METHOD
    # ||psi|| <= sqrt(1/2)/(t+1) is attained on the wide box: max of ||psi|| - 1/(t+1) at t = 30
    exact = (math.sqrt(0.5) - 1) / 31
    assert exact - 1e-12 <= check.worst <= exact + 1e-9


def test_verify_psi_bound_is_not_violating_bound():
    check = verify_psi_bound([(2 / (t + 1), sp.Integer(0))], 1 / (t + 1), WIDE, (0.0, 30.0))
    assert check.holds is False and check.worst > 0
    tc, *_ = check.settings["followers"][0]["counterexample"]
    assert 2 / (tc + 1) > 1 / (tc + 1)
    assert check.worst == pytest.approx(1 / (tc + 1))


def test_verify_psi_bound_x_dependent():
    psi = [(X1 / 10, X2 / 10)]
    box = np.array([[[0.0, 1.0], [0.0, 2.0]]])
    ok = verify_psi_bound(psi, 1 / (t + 1), box, (0.0, 3.0))
    assert ok.holds is True
    assert ok.worst == pytest.approx(math.sqrt(5) / 10 - 0.25, abs=1e-12)
    bad = verify_psi_bound(psi, 1 / (t + 1), box, (0.0, 5.0))
    tc, a, b = bad.settings["followers"][0]["counterexample"]
    assert bad.holds is False and math.hypot(a, b) / 10 > 1 / (tc + 1)


def test_verify_psi_bound_is_inconclusive_with_small_budget():
    psi = [(sp.exp(-t) / 2, sp.Integer(0))]
    small = verify_psi_bound(psi, 1 / (t + 1), WIDE, (0.0, 30.0), max_evaluations=1)
    assert small.holds is None and small.worst > 0
    full = verify_psi_bound(psi, 1 / (t + 1), WIDE, (0.0, 30.0))
    assert full.holds is True and full.worst < 0


def test_verify_psi_bound_is_inconclusive_when_tight():
    # cos^2 + sin^2 = 1 exactly: true, but no enclosure of the difference is <= 0
    check = verify_psi_bound([(sp.cos(t), sp.sin(t))], sp.Integer(1), WIDE, (0.0, 3.0),
                             max_evaluations=100)
    assert check.holds is None and 0 < check.worst < 0.1


def test_verify_psi_bound_zero_psi_and_negative_bound():
    zero = [(sp.Integer(0), sp.Integer(0))]
    check = verify_psi_bound(zero, 1 / (t + 1), WIDE, (0.0, 3.0))
    assert check.holds is True and check.method == "trivial (psi = 0)"
    assert check.worst == pytest.approx(-0.25)
    neg = verify_psi_bound(zero, 1 - t, WIDE, (0.0, 3.0))
    assert neg.holds is False


def test_verify_psi_bound_groups_identical_followers():
    psi = [(sp.sin(X1) / (2 * (t + 1)), sp.sin(X2) / (2 * (t + 1)))] * 1000
    boxes = np.tile(WIDE, (1000, 1, 1))
    check = verify_psi_bound(psi, 1 / (t + 1), boxes, (0.0, 30.0))
    assert check.holds is True and check.settings["groups"] == 1


def test_verify_psi_bound_sampling_fallback():
    check = verify_psi_bound([(sp.gamma(t + 1) / 1000, sp.Integer(0))], 1 / (t + 1), WIDE,
                             (0.0, 3.0), samples=5000)
    assert check.method == SAMPLING_METHOD and check.holds is True
    # max over t of gamma(t+1)/1000 - 1/(t+1) on [0, 3] is at t = 3: 6/1000 - 1/4
    assert check.worst == pytest.approx(0.006 - 0.25, abs=1e-9)
    assert check.settings["samples_per_follower"] == 5000
    bad = verify_psi_bound([(sp.gamma(t + 1) / 10, sp.Integer(0))], 1 / (t + 1), WIDE,
                           (0.0, 3.0))
    assert bad.holds is False and bad.worst == pytest.approx(0.6 - 0.25)


def test_verify_psi_bound_error():
    with pytest.raises(ValueError, match="shape"):
        verify_psi_bound([(X1, X2)], sp.Integer(1), np.zeros((1, 2)), (0.0, 1.0))
    with pytest.raises(ValueError, match="t_range"):
        verify_psi_bound([(X1, X2)], sp.Integer(1), WIDE, (1.0, 0.0))
    with pytest.raises(ValueError, match="followers"):
        verify_psi_bound([(X1, X2)] * 2, sp.Integer(1), WIDE, (0.0, 1.0))


def test_bound_check_to_dict():
    check = verify_psi_bound([(sp.Integer(0), sp.Integer(0))], sp.Integer(1), WIDE, (0.0, 1.0))
    d = check.to_dict()
    assert d["holds"] is True and d["worst"] == -1.0 and d["settings"]["t_range"] == [0.0, 1.0]
