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
from bearingcert.symbolic.cas import (
    BUDGET_ENV,
    PROOF_TIME_ENV,
    cas_budget,
    cas_call,
    certificate_time_budget,
    current_budget,
)
from bearingcert.tolerances import CAS_BUDGET_S, PROOF_TIME_BUDGET_S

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
    monkeypatch.delenv(PROOF_TIME_ENV, raising=False)
    assert certificate_time_budget() == PROOF_TIME_BUDGET_S
    monkeypatch.setenv(PROOF_TIME_ENV, "7.5")
    assert certificate_time_budget() == 7.5
    monkeypatch.setenv(PROOF_TIME_ENV, "-1")
    assert certificate_time_budget() == PROOF_TIME_BUDGET_S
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


# --------------------------------------------------------------------------- the cases of item 4

import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import mpmath  # noqa: E402
import numpy as np  # noqa: E402

from bearingcert.model import load_formation  # noqa: E402
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SQUARE_YAML = (REPO / "formations" / "square.yaml").read_text()
CASE2_YAML = (REPO / "formations" / "paper-case2.yaml").read_text()
CASE2_VELOCITY = 'velocity: ["0.1", "0.1*sin(pi*t/80) + 0.01*cos(pi*t/50)**5"]'
ZERO = "cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2"  # exactly 0
# sympy.limit(Abs(.), t, oo) runs for minutes on this bound (then a TypeError deep in
# gruntz); the proof no longer takes limits, so the whole certify must stay well bounded
SLOW_LIMIT_BOUND = "0.1*(t+1)**(-sin(t)**2 - 1)"


def _replace(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _square_bound(bound: str) -> str:
    return _replace(SQUARE_YAML, 'bound: "0.1/(t+1)"', f'bound: "{bound}"')


def _case2_velocity(v: str) -> str:
    return _replace(CASE2_YAML, CASE2_VELOCITY, f'velocity: ["{v}", "0"]')


def _square_exact_zero_cycle() -> str:
    """The square without diagonals (singular: the exact route runs), a target x = ZERO."""
    text = _replace(SQUARE_YAML, "target: [0, 1], initial", f'target: ["{ZERO}", 1], initial')
    return _replace(text, "  - [1, 3]\n  - [2, 4]\n", "")


CASES = {
    "a-limit-attributeerror": lambda: _square_bound("0.1*exp(-t)*cosh(t*sin(t))"),
    "b-exact-zero-target": _square_exact_zero_cycle,
    "c-complex-integral": lambda: _case2_velocity("0.1/(2 + sin(t)*cos(t))"),
    "d-floor-integral": lambda: _case2_velocity("0.01*atan(tan(t))"),
    "e-slow-limit": lambda: _square_bound(SLOW_LIMIT_BOUND),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_certify_cli_never_exit_2_never_a_traceback(case, tmp_path):
    spec = tmp_path / f"{case}.yaml"
    spec.write_text(CASES[case]())
    # both budgets small (limits of effort): the case must still end as a verdict, fast
    env = {**os.environ, BUDGET_ENV: "2", PROOF_TIME_ENV: "10"}
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "bearingcert", "certify", str(spec), "--json", "--format", "json",
         "--out", str(tmp_path / "reports"), "-q"],
        capture_output=True, text=True, env=env, timeout=150, cwd=tmp_path)
    spent = time.monotonic() - start
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert proc.returncode in (1, 3), (proc.returncode, proc.stderr[-2000:])
    assert spent < 120, spent
    cert = json.loads(proc.stdout)
    assert cert["verdict"] != "certified"


# ------------------------------------------- no closed form of d(t): validated quadrature


def _case2_with(velocity: str, default: str | None = None) -> dict:
    import yaml

    data = yaml.safe_load(_case2_velocity(velocity))
    if default is not None:
        data["dynamics"] = {"default": [default, "0"]}
    return data


def test_no_closed_form_displacement_is_enclosed_by_quadrature():
    """d(t) of 0.01 atan(tan t) has no checked closed form (floor): the proof of
    Assumption 1 on the moving ball runs slab by slab on the quadrature enclosure, and
    proves it when psi is bounded by psitilde whatever the position (sin)."""
    from bearingcert.dynamics.laws import get_law
    from bearingcert.proofs.start import prove_start
    from bearingcert.model import formation_from_dict
    from bearingcert.model.formation import leader_displacement

    f = formation_from_dict(_case2_with("0.01*atan(tan(t))"))
    assert leader_displacement(f) is None
    pr = prove_start(f, 0.05, get_law(f.spec.simulation.law), 1e-6)
    a1 = pr.assumption1
    assert a1 is not None and a1.holds is True, a1
    assert "validated quadrature" in a1.reason and "slabs" in a1.reason


def test_quadrature_tail_cannot_prove_what_depends_on_an_unbounded_position():
    """psi = x1 exp(-t)/4 is bounded by 1/(t+1) only near a bounded target: the leaders
    drift without bound (v_x = 0.01 atan(tan t) >= 0 on average), so the tail slab's box is
    unbounded and the claim stays "not proven" (never True)."""
    from bearingcert.dynamics.laws import get_law
    from bearingcert.proofs.start import prove_start
    from bearingcert.model import formation_from_dict

    from bearingcert.symbolic.cas import search_time_budget

    f = formation_from_dict(_case2_with("0.01*atan(tan(t))", default="x1*exp(-t)/4"))
    with search_time_budget(5.0):  # a limit of effort: the answer is "not proven" either way
        pr = prove_start(f, 0.05, get_law(f.spec.simulation.law), 1e-6)
    a1 = pr.assumption1
    assert a1 is not None and a1.holds is not True
    assert "validated quadrature" in a1.reason


def test_cas_call_inside_a_search_keeps_to_the_search_deadline():
    from bearingcert.symbolic.cas import search_time_budget

    from bearingcert.symbolic.cas import search_clock, search_time_left

    with search_time_budget(0.5):
        with pytest.raises(CasFailure, match="timed out after 0.5"):
            cas_call(_slow_sympy, what="slow", budget=30.0)
        # the deadline counts this thread's CPU time: waiting spends none of it, work does
        left = search_time_left()
        time.sleep(0.2)
        assert search_time_left() > left - 0.1
        burn = search_clock()
        while search_clock() - burn < 0.6:
            sum(range(1000))
        with pytest.raises(CasFailure, match="search time budget ran out"):
            cas_call(lambda: 1, what="late")


def test_trigonometry_of_a_huge_argument_is_bounded_not_reduced():
    """sin(cosh(2^53 + 1)) would need pi to 10^16 bits: enclosed by [-1, 1] at once, and
    a moderate argument still reduced exactly (sin(2^100) is far from +-1)."""
    from mpmath import iv

    from bearingcert.symbolic.intervals import compile_interval

    big = sp.Integer(2**53 + 1)
    start = time.monotonic()
    f = compile_interval(sp.sin(sp.cosh(big)) + sp.cos(sp.cosh(big)) * t, [t])
    val = f([iv.mpf(1)])
    assert time.monotonic() - start < 2.0
    assert float(val.a) >= -2 and float(val.b) <= 2
    g = compile_interval(sp.sin(sp.Integer(2) ** 100) + t, [t])([iv.mpf(0)])
    ref = float(mpmath.sin(mpmath.mpf(2) ** 100))
    assert float(g.a) <= ref <= float(g.b) and float(g.b - g.a) < 1e-10


def test_exp_of_a_huge_argument_is_enclosed_not_evaluated():
    """exp(cosh(2^53 + 1)) has an exponent of ~10^16 bits (a MemoryError): beyond 2^40
    the enclosure is [exp(lower end), inf] (exp increasing), and [0, exp(upper end)] below
    -2^40; within, the plain enclosure (checked against mpmath at 50 digits)."""
    from mpmath import iv

    from bearingcert.symbolic.intervals.arithmetic import _exp, compile_interval

    big = sp.Integer(2**53 + 1)
    start = time.monotonic()
    f = compile_interval(sp.exp(sp.cosh(big)) * t + sp.tanh(sp.sinh(big)) + sp.exp(-sp.cosh(big)), [t])
    val = f([iv.mpf(1)])
    assert time.monotonic() - start < 2.0
    assert val.b == mpmath.inf and val.a > mpmath.mpf(10) ** 10**9
    low = _exp(iv.mpf([-(2.0**60), -(2.0**50)]))
    assert low.a == 0 and 0 < low.b < mpmath.mpf(10) ** -10**6
    with mpmath.workdps(50):
        ref = mpmath.exp(mpmath.mpf(3))
    mid = _exp(iv.mpf(3))
    assert mid.a <= ref <= mid.b and float(mid.b - mid.a) < 1e-12


def test_a_swallowed_alarm_is_followed_by_another():
    """A budget must hold even when the first alarm lands in code with a bare ``except:``
    (sympy has some): the timer re-fires until the call stops (a suite once hung here)."""
    def swallows_the_first():
        swallowed = 0
        while True:
            try:
                while True:
                    sum(range(100))
            except BaseException:  # noqa: BLE001 - the point of the test
                swallowed += 1
                if swallowed > 1:
                    raise

    start = time.monotonic()
    with pytest.raises(CasFailure, match="timed out after 0.3 s"):
        cas_call(swallows_the_first, what="swallow", budget=0.3)
    assert time.monotonic() - start < 1.5
    assert signal.getitimer(signal.ITIMER_REAL)[0] == 0


def test_an_alarm_landing_in_the_disarm_does_not_escape(monkeypatch):
    """The fuzz of issue 18 (case after 750 on 1cada1a): the re-fired alarm ran its handler
    inside ``signal.signal`` while the call was being disarmed; ``_CasTimeout`` escaped from
    ``cas_call`` and the timer kept firing (into the harness's traceback formatting). Here the
    first handler swap of the disarm raises as that alarm did: the call must still end in
    ``CasFailure``, with the timer off and the caller's handler back."""
    import bearingcert.symbolic.cas as cas

    real = signal.signal
    state = {"armed": False, "fired": 0}

    def flaky(sig, handler):
        if handler is cas._ignore_alarm and state["armed"] and not state["fired"]:
            state["fired"] += 1
            raise cas._CasTimeout()
        return real(sig, handler)

    def slow():
        state["armed"] = True
        while True:
            sum(range(100))

    before = signal.getsignal(signal.SIGALRM)
    monkeypatch.setattr(cas.signal, "signal", flaky)
    with pytest.raises(CasFailure, match="timed out after 0.2 s"):
        cas_call(slow, what="slow", budget=0.2)
    monkeypatch.setattr(cas.signal, "signal", real)
    assert state["fired"] == 1
    assert signal.getitimer(signal.ITIMER_REAL)[0] == 0
    assert signal.getsignal(signal.SIGALRM) is before
    time.sleep(0.15)  # a timer still armed would fire (and raise) here


def test_a_call_that_returns_as_the_alarm_lands_is_a_timeout_not_an_escape(monkeypatch):
    """An alarm landing in the disarm of a call that *returned* (budget spent just then) must
    not escape either: the answer comes back, the timer is off."""
    import bearingcert.symbolic.cas as cas

    real = signal.signal
    state = {"fired": 0}

    def flaky(sig, handler):
        if handler is cas._ignore_alarm and not state["fired"]:
            state["fired"] += 1
            raise cas._CasTimeout()
        return real(sig, handler)

    monkeypatch.setattr(cas.signal, "signal", flaky)
    assert cas_call(lambda: 42, what="quick", budget=5.0) == 42
    monkeypatch.setattr(cas.signal, "signal", real)
    assert state["fired"] == 1 and signal.getitimer(signal.ITIMER_REAL)[0] == 0
