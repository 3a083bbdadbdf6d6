"""Issue 18, items 3 and 7: the tail psitilde -> 0 is verified, and the all-time proof is
complete enough (and its budget a documented setting).

Item 3: ``sympy.limit`` returns 0 for ``0.1/(1 + t sin(t)^1000)``, ``0.1/(1 + t sin(t)^2)``
and ``0.1/(1 + t (1 + sin(t))^2)``, each 0.1 at every ``t = k pi``. The proof now needs a
verified majorant ``|psitilde| <= C (1+t)^-q``; none exists for these, so they are "not
proven" (never True), while ``0.1 exp(-t)``, ``0.1/(t+1)`` and ``0.1/sqrt(t+1)`` prove.

Item 7: ``psi = (0.03 tanh(x1) exp(-t), 0)`` under ``0.05/(t+1)`` ran out of its budget
(the tail box of ``(t+1) exp(-t)`` is ``0 * inf`` in plain interval arithmetic); the
derivative refinement (monotonicity in time) proves it in a few evaluations.
"""

from __future__ import annotations

import json
import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from conftest import make_spec
from mpmath import iv
from typer.testing import CliRunner

import bearingcert.proofs.alltime as alltime
import bearingcert.proofs.forms as forms
from bearingcert.cli.app import app
from bearingcert.errors import CasFailure
from bearingcert.gains import analyze_gains
from bearingcert.proofs.start import LimitCheck, proof_budget_of, vanishes_at_infinity
from bearingcert.model import formation_from_dict
from bearingcert.symbolic.expressions import TIME as t
from bearingcert.symbolic.expressions import position_symbols
from bearingcert.proofs.alltime import verify_psi_bound_all_time
from bearingcert.proofs.forms import (
    SimplificationDisagrees,
    current_proof_budget,
    proof_budget,
)
from bearingcert.proofs.sups import sup_norm_all_time, vanishing_majorant
from bearingcert.tolerances import PROOF_MAX_EVALUATIONS

R = sp.Rational(1, 10)
x1, x2 = position_symbols(2)
runner = CliRunner()

#: sympy.limit says 0 for each; each is 0.1 at every t = k pi.
SYMPY_WRONG = [R / (1 + t * sp.sin(t) ** 1000), R / (1 + t * sp.sin(t) ** 2),
               R / (1 + t * (1 + sp.sin(t)) ** 2)]


# --------------------------------------------------------------------------- item 3


@pytest.mark.parametrize("expr", SYMPY_WRONG, ids=["sin^1000", "sin^2", "(1+sin)^2"])
def test_sympy_limit_counterexamples_are_not_proven(expr):
    check = vanishes_at_infinity(expr)
    assert isinstance(check, LimitCheck)
    assert check.vanishes is not True
    assert check.vanishes is None and check.limit == "undetermined"
    assert "not proven" in check.method
    # the counterexample, densely and far out, in 50-digit arithmetic: 0.1 at t = k pi for
    # the sin^p ones; for (1 + sin)^2 at t = (2k + 3/2) pi, where sin = -1 (at k pi it is
    # 0.1/(1 + k pi): the "k pi" holds for the first two only)
    f = sp.lambdify(t, expr, modules="mpmath")
    with mpmath.workdps(50):
        for k in [*range(1, 2000, 7), 10**6, 10**9, 10**12]:
            tk = k * mpmath.pi if expr is not SYMPY_WRONG[2] \
                else (2 * k + mpmath.mpf(3) / 2) * mpmath.pi
            v = f(tk)
            assert abs(v - mpmath.mpf(1) / 10) < mpmath.mpf(10) ** -25, (k, v)


@pytest.mark.parametrize("expr, q", [(R * sp.exp(-t), "1"), (R / (t + 1), "1"),
                                     (R / sp.sqrt(t + 1), "1/2"), (1 / (t + 1), "1")])
def test_vanishing_bounds_prove(expr, q):
    check = vanishes_at_infinity(expr)
    assert check.vanishes is True and check.limit == "0"
    assert check.method.startswith("verified majorant psitilde <= C (1+t)^-q, interval branch "
                                   "and bound on compactified time")
    v = vanishing_majorant(expr)
    assert v.exponent == q and v.constant >= 0.1 * (1 - 1e-12)
    # the majorant holds at dense points in 50 digits
    f = sp.lambdify(t, expr * (1 + t) ** sp.Rational(q), modules="mpmath")
    with mpmath.workdps(50):
        for tk in [0, 1e-3, 0.5, 1, 3, 10, 1e3, 1e6, 1e12]:
            assert abs(f(mpmath.mpf(tk))) <= v.constant


def test_non_vanishing_bounds_are_disproved():
    assert vanishes_at_infinity(R).vanishes is False
    assert vanishes_at_infinity(R).limit == "1/10"
    c = vanishes_at_infinity(R * (t + 2) / (t + 1))
    assert c.vanishes is False and c.limit.startswith("not 0")
    assert vanishes_at_infinity(sp.Integer(0)).vanishes is True


def test_sympy_limit_is_not_a_proof_step(monkeypatch):
    """With sympy.limit broken, the verdicts are unchanged: it is not called."""
    def boom(*args, **kwargs):
        raise AssertionError("sympy.limit must not be a proof step")

    monkeypatch.setattr(sp, "limit", boom)
    assert vanishes_at_infinity(R / (t + 1)).vanishes is True
    assert vanishes_at_infinity(SYMPY_WRONG[1]).vanishes is None


def test_hard_bound_is_inconclusive_not_a_traceback():
    # issue 18 item 4's bound (AttributeError out of sympy.limit): not proven, and quickly
    check = vanishes_at_infinity(R * sp.exp(-t) * sp.cosh(t * sp.sin(t)))
    assert check.vanishes is None  # bounded by the search budgets (tested in test_cas_budget)


def test_cas_failure_is_not_proven_never_a_traceback(monkeypatch):
    """Every sympy rewriting failing: the simplification is dropped, nothing is concluded
    from it (the ratio is still enclosed as written)."""
    def fail(*args, what="", **kwargs):
        raise CasFailure(f"{what} timed out after 0 s")

    monkeypatch.setattr(forms, "cas_call", fail)
    assert forms._simplified((t + 1) / (t + 1) ** 2) == (t + 1) / (t + 1) ** 2
    assert vanishes_at_infinity(SYMPY_WRONG[0]).vanishes is None
    assert vanishes_at_infinity(R * sp.exp(-t)).vanishes in (True, None)


# --------------------------------------------------------------------------- soundness guards


def test_disjoint_enclosures_stop_the_proof():
    """A 'simplified' form that is not the function written: disjoint enclosures raise."""
    dual = forms._Dual(2 * x1 + 5, (x1, x2), raw=x1)
    with pytest.raises(SimplificationDisagrees, match="simplification disagrees"):
        dual([iv.mpf([0, 1]), iv.mpf([0, 1]), iv.mpf([0, 0.5])])


def test_wrong_simplification_is_caught_on_finite_boxes(monkeypatch):
    """psi/psitilde = 1.5 > 1; a (simulated) wrong simplification halving every ratio would
    prove it; the ratio as written, enclosed beside it, makes it 'not proven'."""
    real = forms._simplified

    def wrong(expr):
        out = real(expr)
        return out / 2 if x1 in out.free_symbols else out

    monkeypatch.setattr(alltime, "_simplified", wrong)   # the ratio psi/psitilde
    monkeypatch.setattr(forms, "_simplified", wrong)     # the derivative forms
    psi = [(sp.Rational(3, 2) * sp.cos(x1 / 100) / (t + 1), sp.Integer(0))]
    res = verify_psi_bound_all_time(psi, 1 / (t + 1), np.zeros((1, 2)), 0.5)
    assert res.holds is not True
    assert res.holds is None and "simplification disagrees" in res.reason


def test_cancel_is_verified_before_use(monkeypatch):
    """A wrong answer of sympy.cancel is not used (multiplying out does not give 0)."""
    real = forms.cas_call

    def lying(fn, *args, what="", **kwargs):
        out = real(fn, *args, what=what, **kwargs)
        return out * 2 if fn is sp.cancel else out

    monkeypatch.setattr(forms, "cas_call", lying)
    expr = (t + 1) / (t ** 2 + 2 * t + 1)
    assert forms._simplified(expr) == expr


@pytest.mark.parametrize("expr", [
    sp.Rational(3, 5) * sp.tanh(x1) * (t + 1) * sp.exp(-t),
    sp.sin(3 * x1) * sp.cos(x2) / (t + 2) + x1 * x2 / 10,
    sp.exp(-t) * (1 + t) ** 2 * sp.atan(x1 - x2),
    (x1 ** 2 - x2) * sp.sqrt(t + 1) * sp.exp(-t / 2),
])
def test_derivative_refinement_is_sound(expr):
    """The refined upper end of sum f^2 - 1 is never below a sampled value (60 digits)."""
    form = forms._SquareSum([(1, forms._simplified(expr), expr)], -1, (x1, x2))
    rng = np.random.default_rng(18)
    f = sp.lambdify((x1, x2, t), expr ** 2 - 1, modules="mpmath")
    with mpmath.workdps(60):
        for _ in range(40):
            lo = rng.uniform(-2, 2, 3)
            wid = rng.uniform(0, 1.5, 3)
            s_lo = float(rng.uniform(0, 0.95))
            s_hi = 1.0 if rng.random() < 0.3 else float(min(1.0, s_lo + wid[2] / 3))
            env = [iv.mpf([lo[0], lo[0] + wid[0]]), iv.mpf([lo[1], lo[1] + wid[1]]),
                   iv.mpf([s_lo, s_hi])]
            up = min(forms._hi(form(env)), form.upper(env))
            for _ in range(25):
                a = lo[0] + wid[0] * rng.random()
                b = lo[1] + wid[1] * rng.random()
                s = s_lo + (min(s_hi, 1 - 1e-9) - s_lo) * rng.random()
                value = f(mpmath.mpf(a), mpmath.mpf(b), mpmath.mpf(s) / (1 - mpmath.mpf(s)))
                assert value <= up, (expr, env, (a, b, s), value, up)


def test_no_derivative_refinement_across_jumps_and_kinks():
    for expr in (sp.atan2(x2, x1) / (t + 1), sp.Abs(x1) * sp.exp(-t), sp.sign(x1) / (t + 1)):
        form = forms._SquareSum([(1, expr, None)], -1, (x1, x2))
        assert form.upper([iv.mpf([-1, 1]), iv.mpf([-1, 1]), iv.mpf([0, 0.5])]) == mpmath.inf


# --------------------------------------------------------------------------- item 7


def _budget_case(bound: str, **extra):
    return formation_from_dict(make_spec(
        gains={"a": 20, "b": 2}, dynamics={"default": ["0.03*tanh(x1)*exp(-t)", "0"]},
        bound=bound, **extra))


def test_budget_case_proves_quickly():
    f = _budget_case("0.05/(t+1)")
    r = analyze_gains(f, lambda_min=1 - 1 / math.sqrt(2))
    ap = r.apriori
    assert ap.assumption1_all_time is True, ap.assumption1.reason
    assert ap.assumption1.evaluations < 200
    assert ap.certified and r.verdict == "certified"


def test_budget_case_direct_and_the_tail_product():
    psi = [(sp.Rational(3, 100) * sp.tanh(x1) * sp.exp(-t), sp.Integer(0))] * 2
    centres = np.array([[1.0, 1.0], [0.0, 1.0]])
    res = verify_psi_bound_all_time(psi, 1 / (20 * (t + 1)), centres, 0.6164414002968978)
    assert res.holds is True and res.evaluations < 100
    # the margin: 0.6 tanh(1.6164...) ~ 0.924 * 0.6
    assert res.ratio_bound < 1
    # over the ratio 0.6 tanh(x1) (t+1) exp(-t) <= 0.6 tanh(x1) (max at t = 0): a bound of
    # 0.55 psitilde is refuted, not undecided
    tight = verify_psi_bound_all_time(psi, 1 / (20 * (t + 1)) * sp.Rational(1, 2), centres,
                                      0.6164414002968978)
    assert tight.holds is False
    assert tight.counterexample["psi_norm"] > tight.counterexample["psitilde"]


def test_budget_is_a_setting_spec_context_and_default():
    f = _budget_case("0.05/(t+1)", proof={"max_evaluations": 7})
    assert f.spec.proof.max_evaluations == 7
    assert proof_budget_of(f) == 7
    assert proof_budget_of(_budget_case("0.05/(t+1)")) == PROOF_MAX_EVALUATIONS
    with proof_budget(3):
        assert proof_budget_of(f) == 3 and current_proof_budget() == 3
    assert current_proof_budget() == PROOF_MAX_EVALUATIONS
    with pytest.raises(ValueError):
        with proof_budget(0):
            pass


def test_spec_proof_section_validates():
    from bearingcert.errors import BearingCertError

    for bad in ({"max_evaluations": 0}, {"max_evaluations": 1.5}, {"budget": 10}):
        with pytest.raises((BearingCertError, ValueError)):
            _budget_case("0.05/(t+1)", proof=bad)


def test_a_small_budget_is_inconclusive_never_certified():
    # a case that needs bisection: 0.7 (sin x1 + cos x1) <= 0.7 sqrt(2) = 0.99 on a wide ball
    psi = [(sp.Rational(7, 10) * (sp.sin(x1) + sp.cos(x1)) / (t + 1), sp.Integer(0))]
    res = verify_psi_bound_all_time(psi, 1 / (t + 1), np.zeros((1, 2)), 2.0, max_evaluations=2)
    assert res.holds is None and "budget" in res.reason
    assert res.settings["max_evaluations"] == 2
    with proof_budget(2):
        assert verify_psi_bound_all_time(psi, 1 / (t + 1), np.zeros((1, 2)), 2.0).holds is None
    assert verify_psi_bound_all_time(psi, 1 / (t + 1), np.zeros((1, 2)), 2.0).holds is True


def test_cli_proof_budget_option(tmp_path):
    res = runner.invoke(app, ["certify", "square", "--proof-budget", "0", "--out",
                              str(tmp_path), "--format", "json", "-q"])
    assert res.exit_code == 2 and "--proof-budget" in res.output
    res = runner.invoke(app, ["certify", "--all", "--proof-budget", "10", "--out",
                              str(tmp_path), "--format", "json", "-q"])
    assert res.exit_code == 2
    # the option reaches the proof (and the shipped square stays certified)
    res = runner.invoke(app, ["certify", "square", "--proof-budget", "123", "--out",
                              str(tmp_path), "--format", "json", "--json", "-q"])
    assert res.exit_code == 0, res.output
    cert = json.loads(res.stdout)
    assert cert["verdict"] == "certified"
    assert cert["proof"]["assumption1"]["settings"]["max_evaluations"] == 123
    assert cert["proof"]["limit"]["vanishes"] is True
    assert cert["proof"]["limit"]["method"].startswith("verified majorant")


def test_sup_norm_tail_by_monotonicity():
    # (t+1) exp(-t): 0 * inf on the tail box without the derivative
    v = sup_norm_all_time([(t + 1) * sp.exp(-t) / 10])
    assert v.proven and 0.1 <= v.value <= 0.1 * (1 + 1e-3) + 1e-12
