"""The proof layer under fuzzing: no proven claim may be contradicted by a 50-digit sample.

A seeded, fast subset of ``benchmarks/proof_fuzz.py`` (the generator and the
oracle are in ``tests/fuzzgen.py``): random bounds, psi and leader
velocities from the spec grammar, ids 0, negative and above 2^53, exact
and near-degenerate targets and starts, plus the cases of issue 18. Every
claim a proof function returns as proven (a sup, ``psitilde -> 0``,
Assumption 1 on a ball, a refutation's counterexample, the invariant ball's
``||e(0)|| <= r``, ``lambda_min`` lower bound, the input bound, the leaders'
displacement) is compared with dense samples evaluated in 50 digits;
a contradiction is confirmed by sympy's adaptive evaluation at the exact
point before it fails the test. A traceback (an exception that is not one of
bearingcert's documented errors), exit 2 for a valid spec, or a case over
its wall limit fails too.
"""

from __future__ import annotations

import time

import pytest

import fuzzgen as F

#: Seed and size of the suite's subset (the benchmark runs 10,000 and more; 160 keeps the
#: suite under its 10 minutes and still reaches 121 proven claims, every kind checked below).
SEED = 18
EXPRESSIONS = 160
WALL_S = 20.0

NEAR_ONE = F.NEAR_ONE
ZERO = F.EXACT_ZERO

#: Issue 18's attacks, as fuzz cases (each claim checked by the same oracle).
ISSUE_CASES = [
    F.Case("limit", -1, {"bound": "0.1/(1 + t*sin(t)**1000)"}),
    F.Case("limit", -2, {"bound": "0.1/(1 + t*sin(t)**2)"}),
    F.Case("limit", -3, {"bound": "0.1/(1 + t*(1 + sin(t))**2)"}),
    F.Case("limit", -4, {"bound": "0.1*exp(-t)*cosh(t*sin(t))"}),
    F.Case("sup", -5, {"bound": "0.1*exp(-t)*cosh(t*sin(t))"}),
    F.Case("sup", -6, {"bound": "1e300"}),
    F.Case("vel", -7, {"velocity": ["0.1/(2 + sin(t)*cos(t))", "0"]}),
    F.Case("vel", -8, {"velocity": ["0.01*atan(tan(t))", "0"]}),
    F.Case("a1", -9, {"psi": ["5*(1 - sign(i))", "0"], "bound": "0.1/(t + 1)",
                      "centres": [[1.0, 1.0], [0.0, 1.0]], "radius": 0.5, "ids": [0, -4]}),
    F.Case("a1", -10, {"psi": ["5*sin(pi*i/2)**2", "0"], "bound": "0.1/(t + 1)",
                       "centres": [[1.0, 1.0]], "radius": 0.5, "ids": [2**53 + 1]}),
    F.Case("a1", -11, {"psi": ["(abs(i) - i)/(t + 1)", "0"], "bound": "0.1/(t + 1)",
                       "centres": [[1.0, 1.0]], "radius": 0.5, "ids": [-4]}),
    F.Case("a1", -12, {"psi": ["0.03*tanh(x1)*exp(-t)", "0"], "bound": "0.05/(t + 1)",
                       "centres": [[1.0, 1.0], [0.0, 1.0]], "radius": 0.3, "ids": [3, 4]}),
    F.Case("formation", -13, {
        "dimension": 2,
        "robots": [{"id": 1, "role": "leader", "target": ["0", "0"]},
                   {"id": 2, "role": "leader", "target": ["1", "0"]},
                   {"id": 3, "role": "follower", "target": ["1", "1"],
                    "initial": [NEAR_ONE, "1"]},
                   {"id": 0, "role": "follower", "target": ["0", "1"],
                    "initial": ["-0.2", "1.3"]}],
        "edges": [[1, 2], [2, 3], [3, 0], [0, 1], [1, 3], [2, 0]],
        "bound": "0.1/(t + 1)",
        "default": ["0.05*sin(i*x1)/(t + 1)", "0.05*(1 - sign(i))/(t + 1)"],
        "gains": {"a": 20.0, "b": 2.0}, "regularization": 1e-6}),
    F.Case("formation", -14, {
        "dimension": 2,
        "robots": [{"id": 1, "role": "leader", "target": ["0", "0"]},
                   {"id": 2, "role": "leader", "target": ["1", "0"]},
                   {"id": 3, "role": "follower", "target": [f"1 + {ZERO}", "1"],
                    "initial": ["1.1", "1"]},
                   {"id": 4, "role": "follower", "target": ["0", "1"],
                    "initial": ["0", "1.1"]}],
        "edges": [[1, 2], [2, 3], [3, 4], [4, 1], [1, 3], [2, 4]],
        "bound": "1e300",
        "default": ["0", "0"], "velocity": ["0.01*atan(tan(t))", "0"],
        "gains": {"a": 20.0, "b": 2.0}, "regularization": 1e-6}),
]


@pytest.fixture(scope="module")
def fuzz_run() -> tuple[F.Summary, float]:
    t0 = time.perf_counter()
    summary = F.Summary()
    for case in ISSUE_CASES:
        summary.add(F.run_case(case, F.SUITE, WALL_S))
    summary.merge(F.run(EXPRESSIONS, SEED, F.SUITE, WALL_S))
    return summary, time.perf_counter() - t0


def test_fuzz_tries_enough(fuzz_run) -> None:
    summary, _ = fuzz_run
    assert summary.expressions >= EXPRESSIONS
    # the generator must reach the proofs: many claims are proven and checked
    assert sum(summary.claims.values()) >= 100, summary.report(verbose=False)
    for kind in ("psitilde.sup", "limit.vanishes", "assumption1.holds", "ball.holds"):
        assert summary.claims[kind] > 0, (kind, summary.report(verbose=False))


def test_no_proven_claim_is_contradicted(fuzz_run) -> None:
    summary, _ = fuzz_run
    assert not summary.contradictions, summary.report()


def test_no_traceback(fuzz_run) -> None:
    summary, _ = fuzz_run
    assert not summary.errors, summary.report()


def test_no_hang(fuzz_run) -> None:
    summary, _ = fuzz_run
    assert not summary.timeouts, summary.report()


def test_the_oracle_itself_ran_clean(fuzz_run) -> None:
    summary, _ = fuzz_run
    assert not summary.oracle_errors, summary.report()


def test_oracle_catches_a_false_sup() -> None:
    """The oracle is not vacuous: a wrong sup, a wrong limit and a wrong ball are caught."""
    from dataclasses import replace

    from bearingcert.proofs.sups import sup_norm_all_time
    from bearingcert.proofs.start import LimitCheck

    res = F.Result(F.Case("sup", 0, {}))
    ck = F.Checker(res, F.FAST, F.np.random.default_rng(0))
    b = F.oracle_parse("0.1/(1 + t*sin(t)**2)")
    true = sup_norm_all_time([b])
    assert true.proven
    ck.check_sup("psitilde", [b], replace(true, value=0.05))
    ck.check_limit(b, LimitCheck(True, "0", "a wrong limit"))
    claims = {c["claim"]: c for c in res.contradictions}
    # the false sup is caught twice (a sample above it, and its own lower end above it)
    assert set(claims) == {"psitilde.sup", "psitilde.lower<=value", "limit.vanishes"}, claims
    assert "pi" in claims["limit.vanishes"]["t"]   # found at t = k pi, exactly


def test_oracle_caps_towers_of_exponentials() -> None:
    """The oracle declines tanh(cosh(exp(t))) at t = 1e10 (it would not finish) and keeps
    every value it does take exact: the saturated tanh equals mpmath's to 50 digits."""
    import mpmath
    import sympy as sp

    t = sp.Symbol("t")
    tower = F.compile_mp([sp.tanh(sp.cosh(sp.exp(t)))], [t])
    assert tower(mpmath.mpf(10**10)) == [None]
    with mpmath.mp.workdps(F.DPS):
        assert tower(mpmath.mpf(1)) == [mpmath.tanh(mpmath.cosh(mpmath.e))]
        for x in (1001, -1500):
            sat = F.compile_mp([sp.tanh(t)], [t])(mpmath.mpf(x))[0]
            assert abs(sat - mpmath.tanh(mpmath.mpf(x))) < mpmath.mpf(10) ** (-F.DPS)
    # a decaying exponential far out is still sampled (only growing towers are declined)
    assert F.compile_mp([sp.exp(-t)], [t])(mpmath.mpf(10**18))[0] > 0
