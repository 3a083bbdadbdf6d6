"""Computer algebra without bounds (issue 18, item 4): every sympy call a verdict depends on
runs under a wall-time budget, and a timeout or any exception is "not proven", never a
traceback, a hang or exit 2 for a valid spec."""

from __future__ import annotations

import math
import signal
import threading
import time

import pytest
import sympy as sp

from bearingcert.errors import BearingCertError, CasFailure, exit_code_for
from bearingcert.symbolic.cas import BUDGET_ENV, cas_budget, cas_call, current_budget
from bearingcert.tolerances import CAS_BUDGET_S

t = sp.Symbol("t", real=True)


def _slow_sympy(n: int = 10**9) -> sp.Expr:
    """A pure-sympy loop that runs far longer than any budget here."""
    acc = sp.Integer(0)
    for k in range(n):
        acc = sp.expand((acc + sp.Rational(1, k + 1) * t) ** 1)
    return acc


def test_failure_class_and_exit_code():
    err = CasFailure("sympy.limit timed out after 10 s")
    assert isinstance(err, BearingCertError) and isinstance(err, ArithmeticError)
    assert err.reason == str(err) == "sympy.limit timed out after 10 s"
    assert exit_code_for(err) == 3


def test_budget_default_context_and_env(monkeypatch):
    monkeypatch.delenv(BUDGET_ENV, raising=False)
    assert current_budget() == CAS_BUDGET_S
    monkeypatch.setenv(BUDGET_ENV, "3.5")
    assert current_budget() == 3.5
    with cas_budget(0.25):
        assert current_budget() == 0.25
        with cas_budget(None):
            assert current_budget() == 0.25
    assert current_budget() == 3.5
    monkeypatch.setenv(BUDGET_ENV, "nonsense")
    assert current_budget() == CAS_BUDGET_S
    with pytest.raises(ValueError):
        with cas_budget(0):
            pass


def test_answer_passes_through():
    assert cas_call(sp.integrate, t, t, what="sympy.integrate") == t**2 / 2
    assert cas_call(sp.limit, 1 / t, t, sp.oo, what="sympy.limit", budget=math.inf) == 0


def test_an_exception_becomes_a_cas_failure():
    def broken():
        raise AttributeError("'NoneType' object has no attribute 'is_positive'")

    with pytest.raises(CasFailure) as err:
        cas_call(broken, what="sympy.limit")
    assert err.value.reason == ("sympy.limit raised AttributeError: "
                                "'NoneType' object has no attribute 'is_positive'")
    with pytest.raises(CasFailure, match="sympy.integrate raised ZeroDivisionError"):
        cas_call(lambda: 1 / 0, what="sympy.integrate", budget=math.inf)


def test_a_slow_sympy_call_stops_within_budget():
    before = signal.getsignal(signal.SIGALRM)
    start = time.monotonic()
    with pytest.raises(CasFailure, match=r"^slow timed out after 0.5 s$"):
        cas_call(_slow_sympy, what="slow", budget=0.5)
    assert time.monotonic() - start < 1.5
    # the handler and the (unarmed) timer are restored
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL)[0] == 0


def test_the_context_budget_applies():
    start = time.monotonic()
    with cas_budget(0.3), pytest.raises(CasFailure, match="timed out after 0.3 s"):
        cas_call(_slow_sympy, what="slow")
    assert time.monotonic() - start < 1.3


def test_nested_calls_take_the_smaller_remaining_budget():
    def outer():
        try:
            cas_call(_slow_sympy, what="inner", budget=0.3)
        except CasFailure as err:
            assert "inner timed out after 0.3 s" in err.reason
        # the inner call swallowed its failure; the outer's budget still stops it
        return cas_call(_slow_sympy, what="inner2", budget=100)

    start = time.monotonic()
    with pytest.raises(CasFailure) as err:
        cas_call(outer, what="outer", budget=0.8)
    assert time.monotonic() - start < 1.8
    assert "enclosing time budget ran out" in err.value.reason


def test_an_enclosing_foreign_timer_is_restored():
    fired = []
    prev = signal.signal(signal.SIGALRM, lambda *_: fired.append(True))
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.4)
        assert cas_call(sp.integrate, t, t, what="sympy.integrate", budget=5) == t**2 / 2
        remaining = signal.getitimer(signal.ITIMER_REAL)[0]
        assert 0 < remaining <= 0.4
        time.sleep(0.6)
        assert fired == [True]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, prev)


def test_off_the_main_thread_a_forked_child_is_bounded():
    out: dict = {}

    def run():
        out["ok"] = cas_call(sp.integrate, t, t, what="sympy.integrate", budget=20)
        start = time.monotonic()
        try:
            cas_call(_slow_sympy, what="slow", budget=0.5)
        except CasFailure as err:
            out["reason"] = err.reason
        out["spent"] = time.monotonic() - start
        try:
            cas_call(lambda: 1 / 0, what="div", budget=5)
        except CasFailure as err:
            out["div"] = err.reason

    th = threading.Thread(target=run)
    th.start()
    th.join(30)
    assert out["ok"] == t**2 / 2
    assert out["reason"] == "slow timed out after 0.5 s" and out["spent"] < 1.5
    assert out["div"].startswith("div raised ZeroDivisionError")
