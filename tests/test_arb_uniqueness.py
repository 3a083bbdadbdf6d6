"""Uniqueness at tiny lambda: the multi-precision ball Cholesky in arb (issue 18, item 8).

The fixture tests/data/tiny-lambda-37.yaml has 37 robots (2 leaders, 35 followers:
70 states) with irrational targets and lambda_min(B_ff) = 3.7e-12. Rump's
double-precision test cannot resolve it (its shift for N = 70 is 4.5e-12) and
the exact LDL^T stops at 60 states: before the ball Cholesky it was "inconclusive".
"""

from __future__ import annotations

import functools
from fractions import Fraction
from pathlib import Path

import flint
import mpmath
import numpy as np
import pytest
import sympy as sp

from bearingcert.rigidity import analyze_rigidity
from bearingcert.rigidity.multiprecision import (
    ball_cholesky_test,
    ball_follower_block,
    envelope_order,
    multiprecision_lower_bound,
    target_balls,
)
from bearingcert.rigidity.verified import EXACT_MAX, lower_bound_lambda_min
from bearingcert.model import load_formation
from bearingcert.model.loader import loads_formation

DATA = Path(__file__).parent / "data" / "tiny-lambda-37.yaml"
PENDANT = '"cos(pi/7)/1420000"]'  # the y target of follower 37 in the fixture
HEIGHT = "cos(pi/7)/1420000"
DEEP = "cos(pi/7)/(142*10**23)"  # lambda ~ 3.7e-50: 64 and 128 bits do not resolve


@functools.lru_cache(maxsize=None)
def _variant(height: str):
    """The fixture with follower 37 at ``height`` above the segment of 21 and 23."""
    text = DATA.read_text()
    assert text.count(PENDANT) == 1
    return loads_formation(text.replace(PENDANT, f'"{height}"]'))


@functools.lru_cache(maxsize=None)
def _lambda_of(height: str, dps: int = 60) -> mpmath.mpf:
    """:func:`_lambda_mp` of :func:`_variant` (computed once per test run)."""
    return _lambda_mp(_variant(height), dps)


def _lambda_mp(formation, dps: int = 60) -> mpmath.mpf:
    """Independent lambda_min(B_ff): mpmath's eigsy at ``dps`` digits on the exact targets."""
    T = formation.targets_exact
    nl = formation.n_leaders
    with mpmath.workdps(dps):
        X = [[mpmath.mpf(str(T[i, a].evalf(dps + 10))) for a in range(T.shape[1])]
             for i in range(T.shape[0])]
        p = len(X[0])
        N = p * (len(X) - nl)
        B = mpmath.zeros(N, N)
        for t, h in formation.edges:
            y = [X[h][a] - X[t][a] for a in range(p)]
            s = sum(v * v for v in y)
            for i, j, sg in ((t, t, 1), (h, h, 1), (t, h, -1), (h, t, -1)):
                if i < nl or j < nl:
                    continue
                for a in range(p):
                    for b in range(p):
                        B[p * (i - nl) + a, p * (j - nl) + b] += sg * (
                            (1 if a == b else 0) - y[a] * y[b] / s)
        return min(mpmath.eigsy(B, eigvals_only=True))


@pytest.fixture(scope="module")
def tiny():
    return _variant(HEIGHT)


@pytest.fixture(scope="module")
def tiny_report(tiny):
    return analyze_rigidity(tiny)


def test_fixture_is_out_of_reach_of_the_other_methods(tiny, tiny_report):
    N = 2 * (len(tiny.ids) - tiny.n_leaders)
    assert len(tiny.ids) == 37 and tiny.n_leaders == 2 and N == 70 > EXACT_MAX
    assert 3e-12 < tiny_report.lambda_min < 4.5e-12
    # the double-precision test alone is inconclusive ...
    lb = lower_bound_lambda_min(tiny.targets, tiny.edges, tiny.n_leaders,
                                tiny_report.lambda_min, targets_exact=tiny.targets_exact,
                                multiprecision_max=0)
    assert not lb.proven and lb.method == "verified"
    assert "below its resolution" in lb.description


def test_tiny_lambda_37_is_unique(tiny, tiny_report):
    r = tiny_report
    assert r.unique is True and r.status == "unique"
    bound = r.lambda_min_lower_bound
    assert r.bound.proven and r.bound.method == "multiprecision"
    assert 0 < bound < r.lambda_min
    assert "ball Cholesky in arb at 64 bits" in r.bound.description
    assert r.bound.settings["precision_bits"] == 64
    # consistent with an independent computation: mpmath eigsy at 60 digits
    lam = _lambda_of(HEIGHT)
    assert 0 < bound <= lam
    assert float(lam) == pytest.approx(r.lambda_min, rel=1e-3)
    assert float(lam) == pytest.approx(3.7185e-12, rel=1e-4)


def test_tiny_lambda_37_is_sharp(tiny):
    """At 1 + 1e-6 times the 60-digit lambda the ball Cholesky proves indefiniteness."""
    lam = float(_lambda_of(HEIGHT))
    old = flint.ctx.prec
    try:
        flint.ctx.prec = 128
        A = ball_follower_block(target_balls(tiny.targets, tiny.targets_exact, 128),
                                tiny.edges, tiny.n_leaders)
        order, first = envelope_order(tiny.edges, tiny.n_leaders, len(tiny.ids), 2)
        assert ball_cholesky_test(A, lam * (1 - 1e-6), order, first)[0] == "pd"
        assert ball_cholesky_test(A, lam * (1 + 1e-6), order, first)[0] == "not pd"
    finally:
        flint.ctx.prec = old


def test_precision_is_raised_until_resolved():
    f = _variant(DEEP)
    lam = _lambda_of(DEEP, 100)
    assert 3e-50 < lam < 4.5e-50
    lb = lower_bound_lambda_min(f.targets, f.edges, f.n_leaders, float(lam),
                                targets_exact=f.targets_exact)
    assert lb.proven and 0 < lb.value <= lam
    bits = [a["precision_bits"] for a in lb.settings["attempts"]]
    assert bits == [64, 128, 256]
    assert all(a["status"] == "unresolved" for a in lb.settings["attempts"][:-1])
    assert f"at {bits[-1]} bits" in lb.description


def test_limits_are_reported_not_proven():
    f = _variant(DEEP)
    lam = float(_lambda_of(DEEP, 100))
    lb = multiprecision_lower_bound(f.targets, f.edges, f.n_leaders, lam,
                                    targets_exact=f.targets_exact, max_prec=64)
    assert not lb.proven and "precision limit 64 bits" in lb.description
    lb = multiprecision_lower_bound(f.targets, f.edges, f.n_leaders, lam,
                                    targets_exact=f.targets_exact, time_budget=0.0)
    assert not lb.proven and "time budget" in lb.description


def test_singular_70_states_is_not_proven_unique():
    """Follower 37 exactly on the segment: B_ff is singular; no bound may be proven."""
    f = _variant("0")
    for guess in (1e-12, 1e-16, 1e-30):
        lb = lower_bound_lambda_min(f.targets, f.edges, f.n_leaders, guess,
                                    targets_exact=f.targets_exact)
        assert not lb.proven
        assert "proven not positive definite" in lb.description
    assert analyze_rigidity(f).unique is not True


def test_cycle_stays_not_unique():
    r = analyze_rigidity(load_formation("cycle"))
    assert r.unique is False and r.status != "unique"


def test_square_closed_form():
    """A unit square rotated by pi/7 (irrational targets): lambda_min = 1 - sqrt(2)/2."""
    s, c = sp.sin(sp.pi / 7), sp.cos(sp.pi / 7)
    sq = sp.Matrix([[0, 0], [c, s], [c - s, s + c], [-s, c]])
    x = np.array(sq.evalf(30), dtype=float)
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    exact = 1 - sp.sqrt(2) / 2
    lb = lower_bound_lambda_min(x, e, 2, float(exact), targets_exact=sq, method="multiprecision")
    assert lb.proven and lb.method == "multiprecision"
    assert sp.Rational(Fraction(lb.value)) < exact  # exact comparison
    assert lb.value == pytest.approx(float(exact), rel=2e-3)
    # sharp: just above the closed form the ball Cholesky proves B_ff - delta I indefinite
    old = flint.ctx.prec
    try:
        flint.ctx.prec = 128
        A = ball_follower_block(target_balls(x, sq, 128), e, 2)
        assert ball_cholesky_test(A, float(exact) * (1 - 1e-12))[0] == "pd"
        assert ball_cholesky_test(A, float(exact) * (1 + 1e-12))[0] == "not pd"
    finally:
        flint.ctx.prec = old


def test_precision_is_restored():
    old = flint.ctx.prec
    x = np.array([[0., 0.], [2., 0.], [1., 1e-9]])
    multiprecision_lower_bound(x, np.array([[0, 2], [1, 2]]), 2, 2e-18)
    assert flint.ctx.prec == old


def test_float_estimate_too_high_is_corrected():
    """A float estimate 1 % high: the closest shift is proven indefinite, then 0.5, sharpened."""
    s, c = sp.sin(sp.pi / 7), sp.cos(sp.pi / 7)
    sq = sp.Matrix([[0, 0], [c, s], [c - s, s + c], [-s, c]])
    x = np.array(sq.evalf(30), dtype=float)
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    exact = 1 - sp.sqrt(2) / 2
    lb = multiprecision_lower_bound(x, e, 2, 1.01 * float(exact), targets_exact=sq)
    steps = [(a["delta_factor"], a["status"]) for a in lb.settings["attempts"]]
    assert steps == [(1 - 2**-10, "not pd"), (0.5, "pd"), (1 - 2**-8, "not pd"), (0.99, "pd")]
    assert lb.proven and lb.settings["delta_factor"] == 0.99
    assert sp.Rational(Fraction(lb.value)) < exact
