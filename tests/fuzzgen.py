"""A proof-layer fuzzer: random spec expressions, every proven claim checked by 50-digit sampling.

Used by ``tests/test_proof_fuzz.py`` (a fast seeded subset) and
``benchmarks/proof_fuzz.py`` (long runs). Nothing here is part of the
package: it attacks the proof functions from outside.

What is generated (all from the spec grammar of
:mod:`bearingcert.symbolic.expressions`: numbers, ``+ - * / **``, the functions
of ``FUNCTIONS``, ``t``, ``i``, ``x1..xp``, ``pi``, ``e``):

* bounds ``psitilde(t)``: decaying templates (``c/(1+t)**k``, ``c exp(-a t)``),
  adversarial ones (``c/(1 + t sin(t)**2)``, ``c exp(-t) cosh(t sin t)``),
  huge and tiny constants (``1e300``), and free random trees in ``t``;
* leader velocities: constants, periodic, ``c/(2 + sin t cos t)``,
  ``atan(tan t)``, decaying, random trees;
* psi: ``bound-like factor * bounded factor(x, t, i)``, id traps
  (``sign(i)``, ``abs(i) - i``, ``sin(pi i / 2)**2``, ``(-1)**i``), random trees;
* ids: 0, negative, ``2**53 + 1``, ``10**20`` and ordinary ones;
* targets and starts: exact and near-degenerate coordinates (``sqrt(2)/2``,
  ``1/3``, ``10**50*log(1 + 1/10**50)``, a sum of cosines that is exactly 0).

What is checked (the *oracle*): every claim a proof function returns as
proven is compared with samples evaluated in 50-digit arithmetic (mpmath;
the spec text is parsed *again* with assumption-free symbols, and ids are
substituted as exact integers, so the oracle does not share the project's
reading of ``i``). A sample that seems to contradict a claim is confirmed by
sympy's adaptive ``evalf(60)`` at the exact sample point (``k*pi`` stays
``k*pi``) before it counts. Claims checked:

* ``sup_norm_all_time``: ``|f(t)| <= value`` (bound and leader speed), ``lower <= value``;
* ``vanishes_at_infinity`` (``True``): no late sample (``t >= 1e6``, among them
  ``k pi``) as large as 0.9 times the largest sample in ``[1e3, 1e4]``; a
  reported verified tail bound/majorant is checked at every sample;
* ``verify_psi_bound_all_time`` (``holds``): ``||psi_i(x, t)|| <= psitilde(t)``
  and ``||psi_i|| / psitilde <= ratio_bound`` at points of the ball; a
  refutation's counterexample must really violate the bound;
* ``compensation_free_certificate`` via ``prove_start`` (``holds``): the exact
  ``||e(0)|| <= r``, ``radius <= min ||y*_k|| / c_k``, ``sigma`` and ``Y`` bounds,
  ``e0_norm`` equal to the exact ``||e(0)||`` to 1e-9 relative;
* ``analyze_rigidity``: ``lambda_min_lower_bound <= lambda_min(B_ff)`` (50 digits);
* ``input_bound``: the bound is at least its formula at the sampled ``sup psitilde``;
* moving leaders: the displacement ``d(t)`` used by the proof has ``d(0) = 0``
  and ``d' = v`` at the sampled times.
"""

from __future__ import annotations

import math
import signal
import time
import traceback
from pathlib import Path
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from mpmath import mp

from bearingcert.errors import ArgumentError, BearingCertError, SpecError
from bearingcert.symbolic.expressions import FUNCTIONS, parse_expression
from bearingcert.symbolic.cas import search_time_budget

DPS = 50
#: A claimed ``psitilde -> 0`` is contradicted when some sample at ``t >= 1e6`` is at least
#: this fraction of the largest sample on ``[1e3, 1e4]`` (``1/log t`` gives about 0.5,
#: ``1/sqrt(log t)`` 0.73; the issue's traps give 1).
LIMIT_RATIO = 0.9

# --------------------------------------------------------------------------- the grammar

#: Exact, awkward constants (near-degenerate on purpose).
NEAR_ONE = "10**50*log(1 + 1/10**50)"          # 1 - 5e-51, 0 in a float cancellation
EXACT_ZERO = "cos(pi/7) - cos(2*pi/7) + cos(3*pi/7) - 1/2"   # exactly 0
NUMBERS = ["1", "2", "3", "0.5", "0.1", "0.05", "0.01", "0.001", "1/3", "2/7",
           "sqrt(2)/2", "pi/4", "e", "1e-3", "1e-8", "7", "10", "0.3"]
HUGE = ["1e300", "1e150", "10**200", "1e-300"]
COEFFS = ["0.1", "0.05", "0.2", "1", "0.01", "1/3", "sqrt(2)/20", "pi/30", "2", "5", "0.001"]
IDS = [0, -4, -1, 2**53 + 1, 2**53, 10**20 + 1, 1, 2, 3, 4, 5, 7, 12]

UNARY = ["sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log",
         "sqrt", "abs", "sign"]
BOUNDED = ["sin", "cos", "tanh", "atan", "sign"]
assert set(UNARY) | {"atan2", "min", "max"} == set(FUNCTIONS), "grammar drifted from FUNCTIONS"


class Gen:
    """Random spec expressions (strings), seeded."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def pick(self, seq):
        return seq[int(self.rng.integers(len(seq)))]

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    # ---- trees
    def tree(self, names: list[str], depth: int = 3) -> str:
        """A free random tree over the grammar."""
        r = self.rng.random()
        if depth <= 0 or r < 0.25:
            if names and self.chance(0.6):
                return self.pick(names)
            return self.pick(NUMBERS + ["pi", "e"] + (HUGE if self.chance(0.05) else []))
        r = self.rng.random()
        if r < 0.35:
            return f"{self.pick(UNARY)}({self.tree(names, depth - 1)})"
        if r < 0.42:
            f = self.pick(["atan2", "min", "max"])
            return f"{f}({self.tree(names, depth - 1)}, {self.tree(names, depth - 1)})"
        if r < 0.52:
            ex = self.pick(["2", "3", "-1", "0.5", "1000", "-2", "1/3"])
            return f"({self.tree(names, depth - 1)})**{ex}" if not ex.startswith("-") \
                else f"({self.tree(names, depth - 1)})**({ex})"
        op = self.pick(["+", "-", "*", "/"])
        return f"({self.tree(names, depth - 1)} {op} {self.tree(names, depth - 1)})"

    def bounded(self, names: list[str], depth: int = 2) -> str:
        """A factor of modulus at most about 1 (bounded functions of a random tree)."""
        f = self.pick(BOUNDED)
        return f"{f}({self.tree(names, depth)})"

    # ---- bounds psitilde(t)
    def decay(self) -> str:
        """A positive, decaying expression in t."""
        c = self.pick(COEFFS)
        k = self.pick(["1", "2", "0.5", "3"])
        a = self.pick(["1", "0.1", "2", "0.5"])
        return self.pick([
            f"{c}/(t + 1)", f"{c}/(t + 1)**{k}", f"{c}*exp(-{a}*t)", f"{c}/(1 + t**2)",
            f"{c}/sqrt(1 + t)", f"{c}/(t + 2)", f"{c}/log(t + 2)", f"{c}*(t + 2)/(t**2 + 1)",
            f"{c}/(1 + {a}*t)", f"{c}*exp(-t) + {c}/(t + 1)", f"{c}/(t + 1) + {c}/(t + 1)**2",
        ])

    def bound(self) -> str:
        r = self.rng.random()
        c = self.pick(COEFFS)
        if r < 0.35:
            return self.decay()
        if r < 0.55:  # adversarial tails (the limit traps and relatives)
            g = self.pick(["sin(t)**2", "sin(t)**1000", "(1 + sin(t))**2", "cos(t)**2",
                           "sin(t/2)**2", "abs(sin(t))", "sin(pi*t)**2", "(1 - cos(t))",
                           "sin(t)**4"])
            return self.pick([f"{c}/(1 + t*{g})", f"{c}*exp(-t)*cosh(t*sin(t))",
                              f"{c}/(1 + t**2*{g})", f"{c}*(1 + sin(t))/(1 + t*{g})",
                              f"{c}/(1 + t*{g}) + {self.decay()}",
                              f"{c}*exp(-t*{g})", f"{c}*abs(sin(t))**(1/(t + 1))",
                              f"{c}*t*exp(-t*{g})/(t + 1)"])
        if r < 0.65:  # constants, some huge or awkward
            return self.pick([c, "1e300", "1e-300", "10**200", NEAR_ONE, f"{c}*{NEAR_ONE}",
                              f"({NEAR_ONE} - 1)*10**50", f"{c} + {EXACT_ZERO}",
                              "sqrt(2)/2", "1/3"])
        if r < 0.85:  # decaying times a bounded oscillation, shifted to stay positive
            return self.pick([f"{self.decay()}*(2 + {self.bounded(['t'])})",
                              f"{self.decay()}*(1 + {self.bounded(['t'])}**2)",
                              f"{self.decay()} + {c}*{self.decay()}*abs({self.bounded(['t'])})",
                              f"max({self.decay()}, {self.decay()})",
                              f"min({c}, {self.decay()})"])
        return self.tree(["t"], 3)

    def velocity(self) -> str:
        c = self.pick(["0.1", "0.01", "0.05", "1", "0.001", "1/7"])
        return self.pick([
            c, "0", f"{c}*sin(t)", f"{c}*cos(t/3)", f"{c}/(2 + sin(t)*cos(t))",
            f"{c}*atan(tan(t))", f"{c}*exp(-t)", f"{c}/(t + 1)", f"{c}*tanh(t)",
            f"{c}*sin(t)/(t + 1)", f"{c}*sign(sin(t))", f"{c}*t/(t + 1)", f"{c}*t",
            f"{c}*{self.bounded(['t'], 2)}", self.tree(["t"], 2), f"{c}*sin(t)**2",
            f"{c}*exp(-t)*cosh(t*sin(t))", "1e300",
        ])

    # ---- psi
    def psi_component(self, p: int, bound_text: str) -> str:
        xs = [f"x{k + 1}" for k in range(p)]
        names = xs + ["t", "i"]
        r = self.rng.random()
        c = self.pick(["0.5", "0.7", "0.3", "1", "0.99", "1.01", "0.1", "2", "0.05", "0.5/sqrt(2)"])
        if r < 0.35:  # a fraction of the bound times a bounded factor
            f = self.pick([f"sin(i*{self.pick(xs)})", f"cos({self.pick(xs)} + t)",
                           f"tanh({self.pick(xs)})", f"sin({self.pick(xs)})*cos(t)",
                           self.bounded(names, 2), f"atan({self.pick(xs)})/2",
                           f"sin({self.pick(xs)} - t)", "1", f"sign({self.pick(xs)})"])
            return f"{c}*({bound_text})*{f}"
        if r < 0.5:  # the robot-id traps
            trap = self.pick(["(1 - sign(i))", "(abs(i) - i)", "sin(pi*i/2)**2", "(-1)**i",
                              "cos(pi*i)", "(i - abs(i))/2", "sign(i)", "min(i, 1)",
                              "max(-i, 0)", "sin(i*pi)", "cos(pi*i/2)**2", "1/(i**2 + 1)"])
            return self.pick([f"{c}*({bound_text})*{trap}", f"5*{trap}",
                              f"{c}*{self.decay()}*{trap}*sin({self.pick(xs)})",
                              f"{c}*({bound_text})*{trap}*tanh({self.pick(xs)})"])
        if r < 0.65:  # a decaying profile (maybe not below the bound)
            return f"{c}*{self.decay()}*{self.bounded(names, 1)}"
        if r < 0.75:
            return "0"
        if r < 0.85:  # depends on the position (exact on the target, maybe not on the ball)
            x = self.pick(xs)
            return self.pick([f"{c}*({bound_text})*({x} - 1)", f"{c}*({bound_text})*abs({x})",
                              f"{c}*({bound_text})*sqrt(abs({x}))", f"({x} - 1)*exp(-t)",
                              f"{c}*({bound_text})*{x}**2"])
        return self.tree(names, 2)

    def psi(self, p: int, bound_text: str) -> list[str]:
        return [self.psi_component(p, bound_text) for _ in range(p)]

    # ---- positions
    def coord(self, base: str) -> str:
        """An exact coordinate equal or close to ``base`` (text)."""
        return self.pick([
            base, base, f"{base} + 1/3 - 1/3", f"{base}*{NEAR_ONE}", f"{base} + {EXACT_ZERO}",
            f"{base} + 1/10**30", f"{base} - 1/10**12", f"({base})*sqrt(2)/sqrt(2)",
            f"{base} + sqrt(2)/2 - 1/sqrt(2)", f"{base} + 1/7",
        ])

    def start(self, base: str) -> str:
        off = self.pick(["0", "1/10", "-1/7", "1/10**30", f"{NEAR_ONE} - 1", "sqrt(2)/20",
                         "0.3", "-0.2", "1/3", "0.05", f"{EXACT_ZERO}", "2", "1e-9",
                         f"(1 - {NEAR_ONE})*10**50"])
        return f"{base} + ({off})"

    def ids(self, n: int) -> list[int]:
        out: list[int] = []
        while len(out) < n:
            v = self.pick(IDS) if self.chance(0.8) else int(self.rng.integers(-50, 50))
            if v not in out:
                out.append(v)
        return out


# --------------------------------------------------------------------------- cases


@dataclass
class Case:
    """One fuzz case: which proof function, and its inputs as spec text."""

    kind: str           # "sup", "limit", "vel", "a1", "formation"
    seed: int
    data: dict[str, Any]

    @property
    def expressions(self) -> int:
        """How many generated expressions the case feeds to the proof."""
        d = self.data
        if self.kind in ("sup", "limit"):
            return 1
        if self.kind == "vel":
            return 1
        if self.kind == "a1":
            return 1 + len(d["psi"])
        n = 1 + (1 if d.get("velocity") else 0) + 1 + len(d.get("overrides", {}))
        return n

    def describe(self) -> str:
        return f"{self.kind} seed={self.seed} {self.data!r}"


SQUARE_2D = {"leaders": [("0", "0"), ("1", "0")], "followers": [("1", "1"), ("0", "1")],
             "edges": [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)]}
TRIANGLE_2D = {"leaders": [("0", "0"), ("1", "0")], "followers": [("sqrt(2)/2", "1/3")],
               "edges": [(0, 1), (1, 2), (0, 2)]}
TETRA_3D = {"leaders": [("0", "0", "0"), ("1", "0", "0"), ("0", "1", "0")],
            "followers": [("1/3", "1/3", "1")],
            "edges": [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]}


def make_case(seed: int, kind: str | None = None, simple: bool = False) -> Case:
    """The case of one seed (deterministic); ``simple``: formations with decaying bounds and
    plain velocities only (their proofs are quick: for the suite's time budget)."""
    rng = np.random.default_rng(seed)
    g = Gen(rng)
    if kind is None:
        kind = g.pick(["sup", "sup", "limit", "limit", "vel", "a1", "a1", "a1", "formation"])
    if kind == "sup" or kind == "limit":
        return Case(kind, seed, {"bound": g.bound()})
    if kind == "vel":
        p = 2 if g.chance(0.8) else 3
        return Case(kind, seed, {"velocity": [g.velocity() for _ in range(p)]})
    if kind == "a1":
        p = 2 if g.chance(0.8) else 3
        bound = g.bound() if g.chance(0.4) else g.decay()
        nf = int(rng.integers(1, 3))
        psi = g.psi(p, bound)
        centres = [[float(rng.choice([0.0, 1.0, -0.5, 0.25, 1e-9, 3.0])) for _ in range(p)]
                   for _ in range(nf)]
        radius = float(rng.choice([0.1, 0.5, 1.0, 0.01, 2.0, 0.0]))
        return Case(kind, seed, {"psi": psi, "bound": bound, "centres": centres,
                                 "radius": radius, "ids": g.ids(nf)})
    # a whole formation through prove_start
    shape = g.pick([SQUARE_2D, SQUARE_2D, TRIANGLE_2D, TETRA_3D] if not simple
                   else [SQUARE_2D, TRIANGLE_2D])
    p = len(shape["leaders"][0])
    bound = g.bound() if g.chance(0.5) and not simple else g.decay()
    nl, nf = len(shape["leaders"]), len(shape["followers"])
    ids = g.ids(nl + nf)
    robots = []
    for k, pos in enumerate(shape["leaders"]):
        robots.append({"id": ids[k], "role": "leader",
                       "target": [g.coord(c) if g.chance(0.3) else c for c in pos]})
    for k, pos in enumerate(shape["followers"]):
        tgt = [g.coord(c) for c in pos]
        robots.append({"id": ids[nl + k], "role": "follower", "target": tgt,
                       "initial": [g.start(c) if g.chance(0.7) else c for c in tgt]})
    data: dict[str, Any] = {
        "dimension": p, "robots": robots,
        "edges": [[ids[a], ids[b]] for a, b in shape["edges"]],
        "bound": bound,
        "default": g.psi(p, bound),
        "gains": {"a": float(g.pick([1, 5, 20, 100, 0.5])), "b": float(g.pick([0, 1, 2]))},
    }
    if g.chance(0.3):
        fid = ids[nl + int(rng.integers(nf))]
        data["overrides"] = {fid: g.psi(p, bound)}
    if g.chance(0.35):
        data["velocity"] = [g.velocity() if not simple else
                            g.pick(["0.01", "0", "0.01*sin(t)", "0.01/(t + 1)", "0.01*exp(-t)"])
                            for _ in range(p)]
    if g.chance(0.3):
        data["u_max"] = float(g.pick([1.0, 100.0, 1e6]))
    data["regularization"] = float(g.pick([1e-6, 1e-3, 0.0]))
    return Case("formation", seed, data)


def spec_dict(case: Case) -> dict[str, Any]:
    """The formation spec of a ``formation`` case."""
    d = case.data
    dyn: dict[Any, Any] = {"default": list(d["default"])}
    for k, v in d.get("overrides", {}).items():
        dyn[k] = list(v)
    spec = {"name": f"fuzz-{case.seed}", "dimension": d["dimension"], "robots": d["robots"],
            "edges": d["edges"], "dynamics": dyn, "bound": d["bound"], "gains": d["gains"],
            "simulation": {"horizon": 1, "regularization": d["regularization"]}}
    if d.get("velocity"):
        spec["leaders"] = {"velocity": list(d["velocity"])}
    if d.get("u_max") is not None:
        spec["u_max"] = d["u_max"]
    return spec


# --------------------------------------------------------------------------- the oracle

T = sp.Symbol("t", real=True)          # the oracle's own symbols: no assumptions on i
I = sp.Symbol("i")


def X(p: int) -> tuple[sp.Symbol, ...]:
    return tuple(sp.Symbol(f"x{k + 1}", real=True) for k in range(p))


def oracle_parse(text, p: int = 3) -> sp.Expr:
    """The spec text, parsed with assumption-free ``i`` (the oracle's reading)."""
    return parse_expression(text, [T, I, *X(p)])


def exact_const(text) -> sp.Expr:
    return parse_expression(text, ())


@dataclass
class Sample:
    """A sample time: its 50-digit value and an exact sympy form (``k*pi`` stays symbolic)."""

    value: Any
    exact: sp.Expr


def mpf_exact(v) -> sp.Expr:
    """The exact binary rational of an mpf."""
    man, exp = mpmath.mpf(v).man_exp
    man = int(man)
    exp = int(exp)
    return sp.Integer(man) * sp.Integer(2) ** exp if exp >= 0 else sp.Rational(man, 2 ** -exp)


def time_samples(dense: int, logn: int, rng: np.random.Generator) -> list[Sample]:
    """t dense on [0, 50], log-spaced to 1e8, k*pi and k*pi + pi/2 (a few random ones too)."""
    out: list[Sample] = []
    with mp.workdps(DPS):
        for k in range(dense + 1):
            q = sp.Rational(50 * k, dense)
            out.append(Sample(mp.mpf(50) * k / dense, q))
        for k in range(logn):
            e10 = 1.7 + (8 - 1.7) * k / max(1, logn - 1)
            q = mpf_exact(mp.mpf(10) ** e10)
            out.append(Sample(mp.mpf(10) ** e10, q))
        ks = [1, 2, 3, 5, 10, 31, 100, 1000, 3001, 10**4, 10**6, 10**6 + 1, 3 * 10**6, 10**7,
              10**7 + 3, 3 * 10**7]
        ks += [int(k) for k in rng.integers(1, 10**7, 4)]
        for k in ks:
            out.append(Sample(k * mp.pi, k * sp.pi))
            out.append(Sample(k * mp.pi + mp.pi / 2, k * sp.pi + sp.pi / 2))
        for s in rng.random(6):
            q = mpf_exact(mp.mpf(float(s)) * 50)
            out.append(Sample(mp.mpf(float(s)) * 50, q))
    return out


def _real(v):
    """An mpf, or None when the value is not a finite real number."""
    if isinstance(v, mpmath.mpc):
        if abs(v.imag) > mp.mpf(10) ** (-40) * max(1, abs(v.real)):
            return None
        v = v.real
    try:
        v = mp.mpf(v)
    except (TypeError, ValueError):
        return None
    return v if mp.isfinite(v) else None


class _Unsampled(ArithmeticError):
    """A sample the oracle does not take (its value would cost more than it tells)."""


def _trig(fn):
    def g(x):
        # sin of an argument with a 10^6-bit exponent would compute pi to 10^6 bits
        if abs(x) > mp.mpf(2) ** 4096:
            raise _Unsampled("huge trigonometric argument")
        return fn(x)
    return g


#: Largest argument the exponential family is evaluated at: exp(2^64) has a 65-bit exponent
#: still, but cosh of exp(1e10) (tanh(cosh(exp(t))) at t = 1e10) would not finish.
_EXP_ARG_MAX = mp.mpf(2) ** 64
#: Beyond this |x|, tanh(x) = sign(x) (1 - 2/(e^(2|x|) + 1)) is +-1 to far more than 50 digits.
_TANH_SATURATED = mp.mpf(1000)


def _exp_family(fn):
    def g(x):
        if abs(x) > _EXP_ARG_MAX:
            raise _Unsampled("huge exponential argument")
        return fn(x)
    return g


def _tanh(x):
    if abs(x) > _TANH_SATURATED:
        return mp.sign(x) * mp.mpf(1)
    return mpmath.tanh(x)


_ORACLE_MODULES = [{"sin": _trig(mpmath.sin), "cos": _trig(mpmath.cos), "tan": _trig(mpmath.tan),
                    "exp": _exp_family(mpmath.exp), "cosh": _exp_family(mpmath.cosh),
                    "sinh": _exp_family(mpmath.sinh), "tanh": _tanh},
                   "mpmath"]


def compile_mp(exprs, syms):
    """A 50-digit evaluator of several expressions: None entries where undefined."""
    f = sp.lambdify(syms, list(exprs), modules=_ORACLE_MODULES)

    def ev(*args):
        with mp.workdps(DPS):
            try:
                vals = f(*args)
            except (ZeroDivisionError, ValueError, TypeError, OverflowError, ArithmeticError,
                    AttributeError):  # mpmath's atan2 of a complex (acos(t), t > 1)
                return [None] * len(exprs)
            return [_real(v) for v in vals]

    return ev


#: Seconds the oracle's exact evaluation at a point may take.
EXACT_VALUE_S = 5.0


def exact_value(expr: sp.Expr, subs: dict) -> Any:
    """sympy's adaptive 60-digit value at an exact point (None when not real)."""
    from bearingcert.symbolic.cas import CasFailure, cas_call

    try:
        # bounded: N(exp(cosh(2^53 + 1))) would run for ever (the sample is then not taken)
        v = cas_call(lambda: sp.N(sp.sympify(expr).subs(subs), 60), what="oracle N",
                     budget=EXACT_VALUE_S, within_search=False)
        if v.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            return None
        c = complex(v)
        if c.imag != 0:
            return None
        return mp.mpf(str(sp.re(v))) if not isinstance(v, sp.Float) else mp.mpf(str(v))
    except (TypeError, ValueError, ZeroDivisionError, OverflowError, ArithmeticError,
            CasFailure, MemoryError):
        return None


def mp_of(x) -> Any:
    with mp.workdps(DPS):
        return mp.mpf(x) if not isinstance(x, sp.Expr) else mp.mpf(str(sp.N(x, 60)))


# --------------------------------------------------------------------------- running


class CaseTimeout(BaseException):
    """The per-case wall limit (a BaseException: sympy's ``except Exception`` misses it)."""


@dataclass
class Result:
    case: Case
    claims: Counter = field(default_factory=Counter)       # proven claims checked, by name
    contradictions: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None          # traceback type (a failure)
    error_text: str = ""
    documented: str | None = None     # a documented error (BearingCertError)
    rejected: str | None = None       # the spec was refused at load (SpecError)
    timeout: bool = False
    seconds: float = 0.0
    phase: str = "oracle"             # where an exception came from: "project" or "oracle"
    oracle_error: str | None = None   # a bug of the fuzzer itself (reported apart)

    @property
    def failed(self) -> bool:
        return bool(self.contradictions or self.error or self.timeout or self.oracle_error)

    def call(self, what: str, fn, *args, **kwargs):
        """Call a project function (an exception there is the project's)."""
        self.phase = what
        out = fn(*args, **kwargs)   # on an exception the phase stays: it is the project's
        self.phase = "oracle"
        return out


@dataclass
class Profile:
    """How densely to sample."""

    dense: int = 60
    logn: int = 30
    x_per_t: int = 3
    a1_times: int = 45
    sup_max_evaluations: int = 1500
    a1_max_evaluations: int = 600
    quad_upto: int = 10
    #: Wall time of all rigorous searches of one case together (the project's
    #: search_time_budget; a limit of effort, so a case's wall limit is a real hang)
    search_s: float = 10.0


FAST = Profile()
#: The suite's subset: sparse samples, small budgets.
SUITE = Profile(dense=30, logn=12, x_per_t=2, a1_times=16, sup_max_evaluations=600,
                a1_max_evaluations=300, quad_upto=4, search_s=3.0)
FULL = Profile(dense=200, logn=80, x_per_t=5, a1_times=120, sup_max_evaluations=3000,
               a1_max_evaluations=1500, quad_upto=30)


class Checker:
    """Compares claims with samples; records confirmed contradictions."""

    def __init__(self, result: Result, profile: Profile, rng: np.random.Generator) -> None:
        self.r = result
        self.prof = profile
        self.rng = rng
        self.times = time_samples(profile.dense, profile.logn, rng)

    def contradict(self, claim: str, detail: dict[str, Any]) -> None:
        self.r.contradictions.append({"claim": claim, **detail})

    # ---- sup norm
    def check_sup(self, name: str, exprs: list[sp.Expr], res) -> Any:
        """Check an AllTimeSupNorm against samples; return the sampled max (mpf)."""
        ev = compile_mp(exprs, [T])
        best, best_t = mp.mpf(0), None
        for s in self.times:
            vals = ev(s.value)
            if any(v is None for v in vals):
                continue
            with mp.workdps(DPS):
                nrm = mp.sqrt(mp.fsum(v * v for v in vals))
            if nrm > best:
                best, best_t = nrm, s
        if res is None or not getattr(res, "proven", False):
            return best
        self.r.claims[f"{name}.sup"] += 1
        value = res.value
        if value is None or not (value == value):
            self.contradict(f"{name}.sup", {"why": "proven without a value", "value": value})
            return best
        if res.lower is not None and res.lower == res.lower and res.lower > value:
            self.contradict(f"{name}.lower<=value", {"lower": res.lower, "value": value})
        if best_t is not None and best > mp.mpf(value):
            # confirm at the exact point with adaptive precision
            vals = [exact_value(e, {T: best_t.exact}) for e in exprs]
            if all(v is not None for v in vals):
                with mp.workdps(DPS):
                    nrm = mp.sqrt(mp.fsum(v * v for v in vals))
                if nrm > mp.mpf(value):
                    self.contradict(f"{name}.sup", {"t": str(best_t.exact), "sampled": mp.nstr(nrm, 20),
                                                    "claimed": value})
        return best

    # ---- limit
    def check_limit(self, expr: sp.Expr, res) -> None:
        if res is None:
            return
        vanishes = getattr(res, "vanishes", None)
        ev = compile_mp([expr], [T])
        mid, late = mp.mpf(0), mp.mpf(0)
        late_t = None
        vals = []
        for s in self.times:
            v = ev(s.value)[0]
            if v is None:
                continue
            v = abs(v)
            vals.append((s, v))
            if 1e3 <= s.value <= 1e4:
                mid = max(mid, v)
            if s.value >= 1e6 and v > late:
                late, late_t = v, s
        if vanishes is False:
            self.r.claims["limit.refuted"] += 1
        if vanishes is True:
            self.r.claims["limit.vanishes"] += 1
            if late_t is not None and late > mp.mpf(10) ** -20 and late >= LIMIT_RATIO * mid:
                ex = exact_value(sp.Abs(expr), {T: late_t.exact})
                if ex is not None and ex >= LIMIT_RATIO * mid and ex > mp.mpf(10) ** -20:
                    self.contradict("limit.vanishes", {
                        "t": str(late_t.exact), "value": mp.nstr(ex, 15),
                        "max_on_[1e3,1e4]": mp.nstr(mid, 15), "method": res.method})
        # a verified tail majorant or tail bound, if the proof reports one
        self._check_tail_claims(expr, res, vals)

    def _check_tail_claims(self, expr, res, vals) -> None:
        """A verified majorant ``C (1+t)^-q`` or a tail lower bound ``|g| >= c on [T, inf)``,
        as the result states it (fields ``exponent``/``constant``, or the printed
        ``q = .., C = ..`` and ``|psitilde(t)| >= c for every t >= T``, 6 digits: checked
        with a relative slack of 1e-5)."""
        import re

        text = " ".join(str(getattr(res, k, "")) for k in ("limit", "method", "reason"))
        vanishes = getattr(res, "vanishes", None)
        if vanishes is True:
            q = getattr(res, "exponent", None)
            C = getattr(res, "constant", None)
            slack = 1
            if q is None or C is None:
                m = re.search(r"q = ([0-9./*()+-]+), C = ([0-9.e+-]+)", text)
                if not m:
                    return
                q, C, slack = m.group(1), float(m.group(2)), 1 + 1e-5
            qx = sp.sympify(q)
            with mp.workdps(DPS):
                qm = mp_of(qx)
                Cm = mp.mpf(C) * slack
            self.r.claims["limit.majorant"] += 1
            for s, v in vals:
                with mp.workdps(DPS):
                    bad = v > Cm * (1 + s.value) ** (-qm)
                if bad:
                    ex = exact_value(sp.Abs(expr) * (1 + T) ** qx, {T: s.exact})
                    if ex is not None and ex > Cm:
                        self.contradict("limit.majorant", {"t": str(s.exact),
                                                           "|g|(1+t)^q": mp.nstr(ex, 15),
                                                           "C": C, "q": str(q)})
                        return
        elif vanishes is False:
            m = re.search(r">= ([0-9.e+-]+) for every t >= ([0-9.e+-]+)", text)
            if not m:
                return
            c, T0 = float(m.group(1)), float(m.group(2))
            self.r.claims["limit.tail_lower"] += 1
            for s, v in vals:
                if s.value >= T0 * (1 + 1e-5) + 1e-5 and v < mp.mpf(c) * (1 - 1e-5):
                    ex = exact_value(sp.Abs(expr), {T: s.exact})
                    if ex is not None and ex < mp.mpf(c) * (1 - 1e-5):
                        self.contradict("limit.tail_lower", {"t": str(s.exact),
                                                             "|g|": mp.nstr(ex, 15),
                                                             "c": c, "T": T0})
                        return

    # ---- Assumption 1
    def check_a1(self, psis: list[list[sp.Expr]], bound: sp.Expr, centres, radius: float,
                 res, p: int, labels: list, disp: list[sp.Expr] | None = None) -> None:
        """``psis[k]`` the oracle's psi of follower k (id substituted exactly); ``centres[k]``
        exact mpf coordinates at t = 0; ``disp`` the (checked) displacement or None."""
        if res is None:
            return
        xs = X(p)
        holds = getattr(res, "holds", None)
        if holds is True:
            self.r.claims["assumption1.holds"] += 1
            rb = getattr(res, "ratio_bound", math.nan)
            has_rb = isinstance(rb, float) and math.isfinite(rb)
            if has_rb:
                self.r.claims["assumption1.ratio_bound"] += 1
            r_mp = mp.mpf(float(res.radius))
            times = self.times
            if len(times) > self.prof.a1_times:
                idx = np.unique(np.linspace(0, len(times) - 1, self.prof.a1_times).astype(int))
                times = [times[j] for j in idx]
            bnd = compile_mp([bound], [T])
            dev = compile_mp(disp, [T]) if disp else None
            for k, psi in enumerate(psis):
                ev = compile_mp(list(psi), [T, *xs])
                for s in times:
                    b = bnd(s.value)[0]
                    if b is None:
                        continue
                    d = dev(s.value) if dev else [mp.mpf(0)] * p
                    if any(v is None for v in d):
                        continue
                    with mp.workdps(DPS):
                        ctr = [centres[k][c] + d[c] for c in range(p)]
                        pts = [ctr]
                        for _ in range(self.prof.x_per_t):
                            u = self.rng.standard_normal(p)
                            u = u / max(np.linalg.norm(u), 1e-300)
                            scale = 1.0 if self.rng.random() < 0.6 else float(self.rng.random())
                            pts.append([ctr[c] + r_mp * mp.mpf(float(u[c] * scale)) * (1 - mp.mpf(10) ** -30)
                                        for c in range(p)])
                    for x in pts:
                        vals = ev(s.value, *x)
                        if any(v is None for v in vals):
                            continue
                        with mp.workdps(DPS):
                            nrm = mp.sqrt(mp.fsum(v * v for v in vals))
                            bad = nrm > b
                            badr = has_rb and b > 0 and nrm / b > mp.mpf(rb)
                        if bad or badr:
                            subs = {T: s.exact, **{xs[c]: mpf_exact(x[c]) for c in range(p)}}
                            ev_ex = [exact_value(e, subs) for e in psi]
                            b_ex = exact_value(bound, {T: s.exact})
                            if b_ex is None or any(v is None for v in ev_ex):
                                continue
                            with mp.workdps(DPS):
                                nrm = mp.sqrt(mp.fsum(v * v for v in ev_ex))
                            if nrm > b_ex:
                                self.contradict("assumption1.holds", {
                                    "robot": labels[k], "t": str(s.exact),
                                    "x": [mp.nstr(c, 20) for c in x],
                                    "psi_norm": mp.nstr(nrm, 15), "psitilde": mp.nstr(b_ex, 15),
                                    "psi": [str(e) for e in psi]})
                                return
                            if has_rb and b_ex > 0 and nrm / b_ex > mp.mpf(rb):
                                self.contradict("assumption1.ratio_bound", {
                                    "robot": labels[k], "t": str(s.exact),
                                    "x": [mp.nstr(c, 20) for c in x],
                                    "ratio": mp.nstr(nrm / b_ex, 15), "claimed": rb})
                                return
        elif holds is False and getattr(res, "counterexample", None):
            cx = res.counterexample
            if cx.get("robot") is None or cx.get("x") is None:
                # psitilde < 0 at t
                self.r.claims["assumption1.refuted(psitilde<0)"] += 1
                tq = sp.Rational(repr(float(cx["t"]))) if math.isfinite(cx["t"]) else None
                if tq is not None:
                    b_ex = exact_value(bound, {T: tq})
                    if b_ex is not None and b_ex >= 0:
                        self.contradict("assumption1.refuted", {"why": "psitilde >= 0 at the "
                                        "claimed negative point", "t": cx["t"],
                                        "psitilde": mp.nstr(b_ex, 15)})
                return
            self.r.claims["assumption1.refuted"] += 1
            if cx.get("parameters"):
                return
            if not (isinstance(cx.get("t"), (int, float)) and math.isfinite(cx["t"])):
                self.contradict("assumption1.refuted", {
                    "why": "the counterexample is not at a finite time", "robot": cx["robot"],
                    "t": cx.get("t"), "x": cx.get("x")})
                return
            try:
                k = labels.index(cx["robot"])
            except ValueError:
                self.contradict("assumption1.refuted", {"why": "unknown robot", "cex": cx})
                return
            if not all(math.isfinite(float(c)) for c in [cx["t"], *cx["x"]]):
                self.contradict("assumption1.refuted", {
                    "why": "the counterexample is not a finite point", "robot": cx["robot"],
                    "t": cx["t"], "x": cx["x"]})
                return
            tq = sp.Rational(repr(float(cx["t"])))
            xq = [sp.Rational(repr(float(c))) for c in cx["x"]]
            subs = {T: tq, **{xs[c]: xq[c] for c in range(p)}}
            ev_ex = [exact_value(e, subs) for e in psis[k]]
            b_ex = exact_value(bound, {T: tq})
            if b_ex is None or any(v is None for v in ev_ex):
                return
            with mp.workdps(DPS):
                nrm = mp.sqrt(mp.fsum(v * v for v in ev_ex))
                dd = [mp.mpf(0)] * p
                if disp:
                    dd = [exact_value(e, {T: tq}) for e in disp]
                inside = all(v is not None for v in dd) and all(
                    abs(mp_of(xq[c]) - centres[k][c] - dd[c]) <= mp.mpf(float(res.radius)) * (1 + 1e-9) + 1e-12
                    for c in range(p))
                off = cx.get("offset")
                if not inside and off is not None and all(v is not None for v in dd) and all(
                        abs(float(o)) <= float(res.radius) * (1 + 1e-9) + 1e-12 for o in off):
                    # the point x*_i(t) + offset, exactly: evaluate psi there instead
                    oq = [sp.Rational(repr(float(o))) for o in off]
                    x_ex = [sp.Rational(repr(float(centres[k][c]))) + oq[c] for c in range(p)]
                    dsym = [sp.sympify(e).subs({T: tq}) for e in disp] if disp else [0] * p
                    dsym = [v if getattr(v, "is_number", True) else None for v in dsym]
                    if all(v is not None for v in dsym):
                        subs = {T: tq, **{xs[c]: x_ex[c] + dsym[c] for c in range(p)}}
                        ev_ex = [exact_value(e, subs) for e in psis[k]]
                        if any(v is None for v in ev_ex):
                            return
                        nrm = mp.sqrt(mp.fsum(v * v for v in ev_ex))
                        inside = True
            if not nrm > b_ex:
                self.contradict("assumption1.refuted", {
                    "why": "the counterexample satisfies the bound", "robot": cx["robot"],
                    "t": cx["t"], "x": cx["x"], "psi_norm": mp.nstr(nrm, 15),
                    "psitilde": mp.nstr(b_ex, 15)})
            elif not inside:
                self.contradict("assumption1.refuted", {
                    "why": "the counterexample is outside the box x*(t) +- r", "robot": cx["robot"],
                    "t": cx["t"], "x": cx["x"]})


# ---- exact geometry of a formation


def exact_positions(spec: dict[str, Any]):
    """Exact targets and starts in internal order (leaders first), as 60-digit mpf."""
    p = spec["dimension"]
    robots = [r for r in spec["robots"] if r["role"] == "leader"] + \
        [r for r in spec["robots"] if r["role"] == "follower"]
    with mp.workdps(DPS + 10):
        tg = [[mp_of(exact_const(c)) for c in r["target"]] for r in robots]
        st = [[mp_of(exact_const(c)) for c in (r.get("initial") or r["target"])] for r in robots]
    assert all(len(row) == p for row in tg)
    return robots, tg, st


def exact_lambda(targets, edges_idx, nl: int, p: int):
    """lambda_min(B_ff) of the exact targets, 50 digits."""
    n = len(targets)
    with mp.workdps(DPS + 10):
        B = mp.zeros(n * p, n * p)
        for a, b in edges_idx:
            g = [targets[b][c] - targets[a][c] for c in range(p)]
            nrm = mp.sqrt(mp.fsum(v * v for v in g))
            g = [v / nrm for v in g]
            P = mp.eye(p) - mp.matrix([[g[r] * g[c] for c in range(p)] for r in range(p)])
            for (u, v, sgn) in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
                for r in range(p):
                    for c in range(p):
                        B[u * p + r, v * p + c] += sgn * P[r, c]
        m = (n - nl) * p
        Bff = mp.matrix(m, m)
        for r in range(m):
            for c in range(m):
                Bff[r, c] = B[nl * p + r, nl * p + c]
        ev = mp.eigsy(Bff, eigvals_only=True)
        return min(ev[j] for j in range(m))


def _err_name(exc: BaseException) -> str:
    return f"{type(exc).__module__}.{type(exc).__name__}".replace("builtins.", "")


def run_case(case: Case, profile: Profile = FAST, wall: float = 20.0) -> Result:
    """Run one case under a wall limit; every proven claim checked against samples."""
    res = Result(case)
    rng = np.random.default_rng(case.seed + 7919)
    old = signal.getsignal(signal.SIGALRM)

    def on_alarm(signum, frame):
        raise CaseTimeout()

    t0 = time.perf_counter()
    signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, wall)
    try:
        with mp.workdps(15), search_time_budget(profile.search_s):
            _dispatch(case, profile, rng, res)  # the project runs at the default precision
    except CaseTimeout as exc:
        res.timeout = True
        frames = traceback.extract_tb(exc.__traceback__)
        ours = [f for f in frames if "bearingcert" in f.filename]
        where = "; ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in ours[-3:])
        inner = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} {frames[-1].name}" \
            if frames else ""
        res.error_text = f"timed out in {res.phase} (at {where}; innermost {inner})"
    except BaseException as exc:  # noqa: BLE001
        if isinstance(exc, KeyboardInterrupt):
            raise
        if res.phase == "oracle":
            res.oracle_error = _err_name(exc)
            res.error_text = "".join(traceback.format_exception(exc))[-3000:]
        else:
            _classify(res, exc)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    res.seconds = time.perf_counter() - t0
    return res


def _classify(res: Result, exc: BaseException) -> None:
    try:
        raise exc
    except SpecError as exc:
        # raised after the spec was accepted: exit 2 for a valid spec is a failure
        res.error = "exit2:" + _err_name(exc)
        res.error_text = str(exc)[:500]
    except BearingCertError as exc:
        res.documented = _err_name(exc)
        res.error_text = str(exc)[:500]
    except BaseException as exc:  # noqa: BLE001 - that is what is being counted
        res.error = _err_name(exc)
        res.error_text = f"in {res.phase}: " + "".join(traceback.format_exception(exc))[-3000:]


class _Rejected(Exception):
    pass


def _dispatch(case: Case, prof: Profile, rng, res: Result) -> None:
    from bearingcert.proofs.start import vanishes_at_infinity
    from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
    from bearingcert.proofs.alltime import verify_psi_bound_all_time
    from bearingcert.proofs.sups import sup_norm_all_time

    d = case.data
    if case.kind in ("sup", "limit", "vel"):
        texts = [d["bound"]] if case.kind != "vel" else list(d["velocity"])
        try:
            proj = [res.call("parse_expression", parse_expression, s, (TIME,)) for s in texts]
        except SpecError as exc:
            res.rejected = str(exc)[:200]
            return
        ours = [oracle_parse(s) for s in texts]
        ck = Checker(res, prof, rng)
        if case.kind == "limit":
            out = res.call("vanishes_at_infinity", vanishes_at_infinity, proj[0])
            ck.check_limit(ours[0], out)
            return
        out = res.call("sup_norm_all_time", sup_norm_all_time, proj, max_evaluations=prof.sup_max_evaluations)
        ck.check_sup("vtilde" if case.kind == "vel" else "psitilde", ours, out)
        return
    if case.kind == "a1":
        p = len(d["centres"][0])
        syms = (TIME, ROBOT_ID, *position_symbols(p))
        try:
            proj_psi = [res.call("parse_expression", parse_expression, s, syms) for s in d["psi"]]
            proj_b = res.call("parse_expression", parse_expression, d["bound"], (TIME,))
        except SpecError as exc:
            res.rejected = str(exc)[:200]
            return
        nf = len(d["centres"])
        out = res.call("verify_psi_bound_all_time", verify_psi_bound_all_time, [tuple(proj_psi)] * nf, proj_b, np.array(d["centres"]),
                                        d["radius"], ids=list(d["ids"]),
                                        labels=list(d["ids"]),
                                        max_evaluations=prof.a1_max_evaluations)
        try:
            ours = [[oracle_parse(s).subs(I, sp.Integer(k)) for s in d["psi"]] for k in d["ids"]]
        except (ValueError, TypeError, ArithmeticError) as exc:
            # psi is not a real function for some id (max(1, asin(i)) at i = -47): nothing can
            # be proven about it, and the library must not claim it holds
            if out is not None and getattr(out, "holds", None) is True:
                res.contradictions.append({"claim": "assumption1.holds",
                                           "why": f"psi is not real for an id: {exc}"})
            return
        centres = [[mp.mpf(c) for c in row] for row in d["centres"]]
        ck = Checker(res, prof, rng)
        ck.check_a1(ours, oracle_parse(d["bound"]), centres, d["radius"], out, p, list(d["ids"]))
        return
    _formation(case, prof, rng, res)


def _formation(case: Case, prof: Profile, rng, res: Result) -> None:
    from bearingcert.dynamics.laws import get_law
    from bearingcert.proofs.start import prove_start
    from bearingcert.rigidity import analyze_rigidity
    from bearingcert.model import formation_from_dict
    from bearingcert.model.formation import leader_displacement

    spec = spec_dict(case)
    try:
        f = res.call("formation_from_dict", formation_from_dict, spec)
    except SpecError as exc:
        res.rejected = str(exc)[:200]
        return
    p = spec["dimension"]
    robots, tg, st = exact_positions(spec)
    nl = sum(1 for r in robots if r["role"] == "leader")
    ids = [r["id"] for r in robots]
    assert list(f.ids) == ids, (f.ids, ids)
    edges_idx = [(ids.index(a), ids.index(b)) for a, b in spec["edges"]]
    ck = Checker(res, prof, rng)

    rig = res.call("analyze_rigidity", analyze_rigidity, f)
    lam = rig.lambda_min_lower_bound if rig.status == "unique" else None
    lam_exact = exact_lambda(tg, edges_idx, nl, p)
    if lam is not None:
        res.claims["rigidity.lambda_lower"] += 1
        if mp.mpf(lam) > lam_exact:
            ck.contradict("rigidity.lambda_lower", {"claimed": lam, "exact": mp.nstr(lam_exact, 20)})
    law = get_law(f.spec.simulation.law)
    eps = f.spec.simulation.regularization
    proof = res.call("prove_start", prove_start, f, lam, law, eps)

    bound_o = oracle_parse(spec["bound"])
    smax = ck.check_sup("psitilde", [bound_o], proof.psitilde_sup)
    if proof.limit is not None:
        ck.check_limit(bound_o, proof.limit)
    disp_checked = None
    if spec.get("leaders"):
        vel_o = [oracle_parse(s) for s in spec["leaders"]["velocity"]]
        ck.check_sup("vtilde", vel_o, proof.vtilde)
        if proof.assumption1 is not None and proof.assumption1.holds is not None:
            disp = res.call("leader_displacement", leader_displacement, f)
            if disp:
                disp_checked = _check_displacement(ck, [sp.sympify(e).subs(
                    {s: T for s in sp.sympify(e).free_symbols if s.name == "t"}) for e in disp],
                    vel_o, prof)
    # the ball
    ball = proof.ball
    a_gain, _ = law.effective_gains(*f.gains)
    _check_ball(ck, ball, tg, st, edges_idx, nl, p, lam_exact, a_gain)
    # Assumption 1 on the ball
    a1 = proof.assumption1
    if a1 is not None and not (spec.get("leaders") and disp_checked is None and a1.holds):
        followers = robots[nl:]
        dyn = spec["dynamics"]
        psis = []
        for r in followers:
            rows = dyn.get(r["id"], dyn["default"])
            psis.append([oracle_parse(s).subs(I, sp.Integer(r["id"])) for s in rows])
        ck.check_a1(psis, bound_o, tg[nl:], a1.radius, a1, p, [r["id"] for r in followers],
                    disp_checked)
    # the input bound
    inp = proof.inputs
    if proof.psitilde_sup.proven and smax is not None:
        res.claims["inputs.bound"] += 1
        _, b_gain = law.effective_gains(*f.gains)
        deg = Counter()
        for a, b in edges_idx:
            deg[a] += 1
            deg[b] += 1
        dmax = max((deg[k] for k in range(nl, len(robots))), default=0)
        with mp.workdps(DPS):
            if b_gain == 0:
                need = dmax * 2 * mp.mpf(a_gain)
            elif eps <= 0:
                need = mp.inf
            else:
                need = dmax * (2 * mp.mpf(a_gain) + mp.mpf(b_gain) * smax ** 2 / (2 * mp.sqrt(mp.mpf(eps))))
            if not (mp.mpf(inp.bound) >= need):
                ck.contradict("inputs.bound", {"claimed": inp.bound, "formula_at_sampled_sup":
                                               mp.nstr(need, 15)})
            if inp.holds is True and inp.u_max is not None and need > mp.mpf(inp.u_max):
                ck.contradict("inputs.holds", {"u_max": inp.u_max, "need": mp.nstr(need, 15)})
    # the whole verdict: holds needs every part proven (consistency only)
    if proof.holds:
        res.claims["proof.holds"] += 1


def _check_displacement(ck: Checker, disp, vel, prof: Profile):
    """d(0) = 0, d' = v at the sample times, and d(t) = quad(v) on [0, quad_upto]."""
    ck.r.claims["displacement"] += 1
    dd = [sp.diff(e, T) for e in disp]
    evd = compile_mp(disp, [T])
    evdd = compile_mp(dd, [T])
    evv = compile_mp(vel, [T])
    d0 = evd(mp.mpf(0))
    if any(v is None or abs(v) > mp.mpf(10) ** -30 for v in d0):
        ck.contradict("displacement", {"why": "d(0) != 0", "d": [str(e) for e in disp]})
        return None
    for s in ck.times:
        a, b = evdd(s.value), evv(s.value)
        if any(v is None for v in a + b):
            continue
        for u, w in zip(a, b):
            if abs(u - w) > mp.mpf(10) ** -25 * max(1, abs(w)) * max(1, s.value):
                ex_u = exact_value(sp.diff(disp[a.index(u)], T), {T: s.exact})
                ck.contradict("displacement", {"why": "d'(t) != v(t)", "t": str(s.exact),
                                               "d": [str(e) for e in disp],
                                               "d'": mp.nstr(u, 15), "v": mp.nstr(w, 15),
                                               "exact d'": None if ex_u is None else mp.nstr(ex_u, 15)})
                return None
    with mp.workdps(30):
        acc = [mp.mpf(0)] * len(vel)
        fs = [sp.lambdify([T], v, modules="mpmath") for v in vel]
        for k in range(prof.quad_upto):
            try:
                acc = [acc[c] + mp.quad(fs[c], [k, k + 0.5, k + 1]) for c in range(len(vel))]
            except (ZeroDivisionError, ValueError, TypeError, ArithmeticError):
                return disp
            dk = evd(mp.mpf(k + 1))
            if any(v is None for v in dk):
                return disp
            for c in range(len(vel)):
                if abs(dk[c] - acc[c]) > mp.mpf(10) ** -12 * max(1, abs(acc[c])):
                    ck.contradict("displacement", {"why": "d(t) != integral of v", "t": k + 1,
                                                   "d": [str(e) for e in disp],
                                                   "d(t)": mp.nstr(dk[c], 15),
                                                   "quad": mp.nstr(acc[c], 15)})
                    return None
    return disp


def _check_ball(ck: Checker, ball, tg, st, edges_idx, nl, p, lam_exact, a_gain) -> None:
    if not ball.holds:
        return
    ck.r.claims["ball.holds"] += 1
    with mp.workdps(DPS):
        e0 = mp.sqrt(mp.fsum((st[k][c] - tg[k][c]) ** 2 for k in range(nl, len(tg))
                             for c in range(p)))
        r = mp.mpf(ball.r)
        # the proof's r is an exact rational that ball.r rounds up: it lies in [r_lo, r]
        r_lo = mp.mpf(math.nextafter(ball.r, -math.inf))
        scale = max(abs(v) for row in tg + st for v in row)
        if e0 > r:
            ck.contradict("ball.e0<=r", {"e0_exact": mp.nstr(e0, 20), "r": ball.r})
        if abs(mp.mpf(ball.e0_norm) - e0) > mp.mpf(10) ** -9 * e0 + mp.mpf(10) ** -15 * scale:
            ck.contradict("ball.e0_norm", {"e0_exact": mp.nstr(e0, 20), "e0_norm": ball.e0_norm})
        lens, cs = [], []
        for a, b in edges_idx:
            if a < nl and b < nl:
                continue
            lens.append(mp.sqrt(mp.fsum((tg[b][c] - tg[a][c]) ** 2 for c in range(p))))
            cs.append(mp.sqrt(2) if (a >= nl and b >= nl) else mp.mpf(1))
        rs = min(L / c for L, c in zip(lens, cs))
        if mp.mpf(ball.radius) > rs:
            ck.contradict("ball.radius", {"claimed": ball.radius, "exact": mp.nstr(rs, 20)})
        sig = min(L - c * r_lo for L, c in zip(lens, cs))
        Y = max(L + c * r_lo for L, c in zip(lens, cs))
        if ball.sigma is not None and mp.mpf(ball.sigma) > sig:
            ck.contradict("ball.sigma", {"claimed": ball.sigma, "exact": mp.nstr(sig, 20)})
        if ball.Y is not None and mp.mpf(ball.Y) < Y:
            ck.contradict("ball.Y", {"claimed": ball.Y, "exact": mp.nstr(Y, 20)})
        if ball.beta is not None and mp.mpf(ball.beta) > mp.mpf(a_gain) * lam_exact / (2 * Y):
            ck.contradict("ball.beta", {"claimed": ball.beta,
                                        "exact": mp.nstr(mp.mpf(a_gain) * lam_exact / (2 * Y), 20)})
        # invariance at r with the exact lambda and the claimed sups (which are checked apart)
        nf = len(tg) - nl
        dist = mp.sqrt(nf) * (mp.mpf(ball.psitilde_sup) + mp.mpf(ball.vtilde))
        Y_hi = max(L + c * r for L, c in zip(lens, cs))
        if not (mp.mpf(a_gain) * lam_exact * r / (2 * Y_hi) > dist
                and min(L - c * r_lo for L, c in zip(lens, cs)) > 0):
            ck.contradict("ball.invariance", {"r": ball.r, "sigma_exact": mp.nstr(sig, 15),
                                              "beta_r_exact": mp.nstr(mp.mpf(a_gain) * lam_exact * r / (2 * Y_hi), 15),
                                              "disturbance": mp.nstr(dist, 15)})


# --------------------------------------------------------------------------- a run


@dataclass
class Summary:
    tried_cases: int = 0
    expressions: int = 0
    rejected: int = 0
    claims: Counter = field(default_factory=Counter)
    contradictions: list[Result] = field(default_factory=list)
    errors: list[Result] = field(default_factory=list)
    documented: Counter = field(default_factory=Counter)
    timeouts: list[Result] = field(default_factory=list)
    oracle_errors: list[Result] = field(default_factory=list)
    seconds: float = 0.0
    slowest: list[tuple[float, str]] = field(default_factory=list)
    by_kind: Counter = field(default_factory=Counter)
    seconds_by_kind: Counter = field(default_factory=Counter)

    def add(self, r: Result) -> None:
        self.tried_cases += 1
        self.by_kind[r.case.kind] += 1
        self.seconds_by_kind[r.case.kind] += r.seconds
        self.expressions += r.case.expressions
        if r.rejected:
            self.rejected += 1
        self.claims.update(r.claims)
        if r.contradictions:
            self.contradictions.append(r)
        if r.error:
            self.errors.append(r)
        if r.documented:
            self.documented[r.documented] += 1
        if r.timeout:
            self.timeouts.append(r)
        if r.oracle_error:
            self.oracle_errors.append(r)
        self.seconds += r.seconds
        self.slowest.append((r.seconds, r.case.describe()[:300]))
        self.slowest = sorted(self.slowest, reverse=True)[:5]

    def merge(self, other: "Summary") -> None:
        self.tried_cases += other.tried_cases
        self.expressions += other.expressions
        self.rejected += other.rejected
        self.claims.update(other.claims)
        self.contradictions += other.contradictions
        self.errors += other.errors
        self.documented.update(other.documented)
        self.timeouts += other.timeouts
        self.oracle_errors += other.oracle_errors
        self.by_kind.update(other.by_kind)
        self.seconds_by_kind.update(other.seconds_by_kind)
        self.seconds += other.seconds
        self.slowest = sorted(self.slowest + other.slowest, reverse=True)[:5]

    def report(self, verbose: bool = True) -> str:
        lines = [f"cases tried: {self.tried_cases} ({dict(self.by_kind)}); expressions: "
                 f"{self.expressions}; specs refused at load: {self.rejected}",
                 f"proven claims checked: {sum(self.claims.values())} {dict(sorted(self.claims.items()))}",
                 f"contradictions: {sum(len(r.contradictions) for r in self.contradictions)} "
                 f"in {len(self.contradictions)} cases",
                 f"tracebacks: {len(self.errors)} "
                 f"{dict(Counter(r.error for r in self.errors))}",
                 f"documented errors: {dict(self.documented)}",
                 f"timeouts: {len(self.timeouts)}",
                 f"fuzzer (oracle) errors: {len(self.oracle_errors)}",
                 f"case time: {self.seconds:.1f} s (by kind: "
                 f"{ {k: round(v, 1) for k, v in self.seconds_by_kind.items()} })"]
        if verbose:
            for r in self.contradictions:
                lines.append(f"CONTRADICTION {r.case.describe()}")
                for c in r.contradictions:
                    lines.append(f"    {c}")
            for r in self.errors:
                lines.append(f"TRACEBACK {r.error} {r.case.describe()}")
                lines.append("    " + r.error_text.strip().splitlines()[-1][:400]
                             if r.error_text.strip() else "")
            for r in self.timeouts:
                lines.append(f"TIMEOUT ({r.error_text}) {r.case.describe()}")
            for r in self.oracle_errors:
                lines.append(f"ORACLE ERROR {r.oracle_error} {r.case.describe()}")
                lines.append("    " + (r.error_text.strip().splitlines() or [""])[-1][:400])
            for s, d in self.slowest:
                lines.append(f"slow {s:.1f} s: {d}")
        return "\n".join(lines)


def run(n_expressions: int, seed: int, profile: Profile = FAST, wall: float = 20.0,
        kinds: list[str] | None = None, progress=None, simple: bool = False) -> Summary:
    """Run cases from ``seed`` on until ``n_expressions`` expressions have been tried."""
    summ = Summary()
    k = 0
    base = seed * 1_000_003
    while summ.expressions < n_expressions:
        kind = None if kinds is None else kinds[k % len(kinds)]
        case = make_case(base + k, kind, simple)
        k += 1
        r = run_case(case, profile, wall)
        summ.add(r)
        if progress is not None:
            progress(summ, r)
    return summ
