"""Rigorous enclosures of spec expressions over boxes (interval arithmetic).

The parsed sympy expressions of a spec (:mod:`bearingcert.spec.expressions`)
are compiled by an explicit tree walker into closures over
:mod:`mpmath.iv` intervals, whose endpoints are rounded outward, so the
value of an expression on a box is *contained* in the computed interval.
Adaptive bisection (branch and bound) sharpens the enclosures until an
inequality is proved or refuted, or a budget runs out.

Supported nodes: ``Add``, ``Mul``, ``Pow`` (integer, rational and symbolic
exponents), ``sin``, ``cos``, ``tan``, ``asin``, ``acos``, ``atan``,
``atan2``, ``sinh``, ``cosh``, ``tanh``, ``exp``, ``log``, ``Abs``,
``sign``, ``Min``, ``Max``, integers, rationals, floats, ``pi``, ``E`` and
symbols — everything :func:`~bearingcert.spec.expressions.parse_expression`
can produce. Anything else makes the checks fall back to dense sampling,
which is stated in the result's ``method`` (it is *not* rigorous).

Public functions:

* :func:`enclose` — one enclosure of an expression over a box;
* :func:`verify_psi_bound` — Assumption 1, ``||psi_i(x, t)|| <= psitilde(t)``;
* :func:`sup_norm` — a rigorous upper bound of ``sup_t ||v(t)||``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv, mp

from bearingcert.errors import ExpressionError
from bearingcert.rounding import float_down, float_up
from bearingcert.symbolic.backends import compile_expression
from bearingcert.symbolic.cas import out_of_search_time, search_time_budget, search_time_left
from bearingcert.spec.expressions import TIME, position_symbols

__all__ = [
    "INTERVAL_OPS",
    "BoundCheck",
    "SupNormBound",
    "IntervalUnsupported",
    "compile_interval",
    "enclose",
    "verify_psi_bound",
    "sup_norm",
    "search_time_budget",
    "search_time_left",
    "INTERVAL_METHOD",
    "SAMPLING_METHOD",
]

#: Method name of the rigorous checks.
INTERVAL_METHOD = "interval arithmetic (mpmath.iv, outward rounding) with adaptive bisection"
#: Method name of the non-rigorous fallback.
SAMPLING_METHOD = "dense sampling (NOT rigorous: expression not enclosable by interval arithmetic)"

_Interval = Any  # an mpmath.iv.mpf
_Evaluator = Callable[[Sequence[_Interval]], _Interval]


class IntervalUnsupported(ValueError):
    """An expression uses a node the interval evaluator cannot enclose."""


class _DomainError(ArithmeticError):
    """The expression is not real-valued on (part of) the box."""


# ---------------------------------------------------------------------------
# interval helpers (raw mpmath endpoints, no float rounding)


def _lo(x: _Interval):
    return mp.make_mpf(x._mpi_[0])


def _hi(x: _Interval):
    return mp.make_mpf(x._mpi_[1])


def _make(lo, hi) -> _Interval:
    return iv.make_mpf((lo._mpf_, hi._mpf_))


def _hull(*xs: _Interval) -> _Interval:
    return _make(min(_lo(x) for x in xs), max(_hi(x) for x in xs))


def _point(value: float) -> _Interval:
    return iv.mpf(float(value))


_ENTIRE = None  # built lazily: iv.mpf(['-inf', 'inf'])


def _entire() -> _Interval:
    global _ENTIRE
    if _ENTIRE is None:
        _ENTIRE = iv.mpf(["-inf", "inf"])
    return _ENTIRE


def _monotone(point_fn: Callable[[_Interval], _Interval], increasing: bool) -> Callable:
    """Enclosure of a monotone function from rigorous point enclosures at the endpoints."""

    def fn(x: _Interval) -> _Interval:
        a, b = point_fn(_make(_lo(x), _lo(x))), point_fn(_make(_hi(x), _hi(x)))
        return _hull(a, b) if increasing else _hull(b, a)

    return fn


def _check_unit(x: _Interval) -> None:
    if _lo(x) < -1 or _hi(x) > 1:
        raise _DomainError("argument outside [-1, 1]")


def _sqrt_point(x: _Interval) -> _Interval:
    if _lo(x) < 0:
        raise _DomainError("square root of a negative number")
    return iv.sqrt(x)


def _asin_point(x: _Interval) -> _Interval:
    return iv.atan2(x, _sqrt_point(1 - x * x))


def _acos_point(x: _Interval) -> _Interval:
    return iv.atan2(_sqrt_point(1 - x * x), x)


def _asin(x: _Interval) -> _Interval:
    _check_unit(x)
    return _monotone(_asin_point, True)(x)


def _acos(x: _Interval) -> _Interval:
    _check_unit(x)
    return _monotone(_acos_point, False)(x)


_atan = _monotone(lambda x: iv.atan2(x, iv.mpf(1)), True)
#: Beyond this magnitude exp is not evaluated: exp(cosh(2^53)) has an exponent of some
#: 10^16 bits (a MemoryError). Above it, exp is enclosed by [exp(lower end), +inf]; below
#: its negative, by [0, exp(upper end)] (exp is increasing; exp(+-2^40) is cheap).
_EXP_MAX_ARGUMENT = mp.mpf(2) ** 40


def _exp(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    if -_EXP_MAX_ARGUMENT <= lo and hi <= _EXP_MAX_ARGUMENT:
        return iv.exp(x)
    cap = _EXP_MAX_ARGUMENT
    bottom = mp.mpf(0) if lo < -cap else _lo(iv.exp(_make(min(lo, cap), min(lo, cap))))
    top = mp.inf if hi > cap else _hi(iv.exp(_make(max(hi, -cap), max(hi, -cap))))
    return _make(bottom, top)


_sinh = _monotone(lambda x: (_exp(x) - _exp(-x)) / 2, True)
_tanh = _monotone(lambda x: 1 - 2 / (_exp(2 * x) + 1), True)


#: Beyond this magnitude a trigonometric argument is not reduced: the reduction needs pi
#: to about as many bits as the argument's exponent (sin(cosh(2^53)) would compute pi to
#: 10^16 bits), so sin and cos are enclosed by [-1, 1] and tan by the whole line.
_TRIG_MAX_MAGNITUDE = mp.mpf(2) ** 4096


def _huge(x: _Interval) -> bool:
    return not (abs(_lo(x)) < _TRIG_MAX_MAGNITUDE and abs(_hi(x)) < _TRIG_MAX_MAGNITUDE)


def _sin(x: _Interval) -> _Interval:
    return _make(mp.mpf(-1), mp.mpf(1)) if _huge(x) else iv.sin(x)


def _cos(x: _Interval) -> _Interval:
    return _make(mp.mpf(-1), mp.mpf(1)) if _huge(x) else iv.cos(x)


def _tan(x: _Interval) -> _Interval:
    return _entire() if _huge(x) else iv.tan(x)


def _cosh(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    point = lambda v: (_exp(_make(v, v)) + _exp(-_make(v, v))) / 2  # noqa: E731
    top = _hull(point(lo), point(hi))
    if lo <= 0 <= hi:
        return _make(mp.mpf(1), _hi(top))
    return top


def _log(x: _Interval) -> _Interval:
    if _lo(x) <= 0:
        raise _DomainError("logarithm of a non-positive number")
    return iv.log(x)


def _atan2(y: _Interval, x: _Interval) -> _Interval:
    full = _make(-_hi(iv.pi), _hi(iv.pi))
    # the branch cut (x < 0, y = 0) or the origin inside the box: the whole range
    if _lo(x) < 0 and _lo(y) < 0 <= _hi(y):
        return full
    if _lo(x) <= 0 <= _hi(x) and _lo(y) <= 0 <= _hi(y):
        return full
    out = iv.atan2(y, x)
    return out if _lo(out) <= _hi(out) else full


def _sign(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    a = -1 if lo < 0 else (0 if lo == 0 else 1)
    b = 1 if hi > 0 else (0 if hi == 0 else -1)
    return iv.mpf([a, b])


def _min(*xs: _Interval) -> _Interval:
    return _make(min(_lo(x) for x in xs), min(_hi(x) for x in xs))


def _max(*xs: _Interval) -> _Interval:
    return _make(max(_lo(x) for x in xs), max(_hi(x) for x in xs))


def _pow_rational(base: _Interval, p: int, q: int) -> _Interval:
    """``base**(p/q)`` with q > 1 (sympy's principal branch: real only for base >= 0)."""
    lo, hi = _lo(base), _hi(base)
    if lo < 0:
        raise _DomainError("fractional power of a negative number")
    r = mp.mpf(p) / q

    def point(v):
        if v == 0:
            if p < 0:
                return _entire()
            return iv.mpf(0)
        pv = _make(v, v)
        if q == 2:
            return iv.sqrt(pv) ** p
        return _exp(iv.mpf(p) / q * iv.log(pv))

    a, b = point(lo), point(hi)
    return _hull(a, b) if r > 0 else _hull(b, a)


def _pow_general(base: _Interval, expo: _Interval) -> _Interval:
    if _lo(base) <= 0:
        raise _DomainError("real power of a non-positive number")
    return _exp(expo * iv.log(base))


_UNARY: Mapping[type, Callable[[_Interval], _Interval]] = {
    sp.sin: _sin,
    sp.cos: _cos,
    sp.tan: _tan,
    sp.exp: _exp,
    sp.log: _log,
    sp.asin: _asin,
    sp.acos: _acos,
    sp.atan: _atan,
    sp.sinh: _sinh,
    sp.cosh: _cosh,
    sp.tanh: _tanh,
    sp.Abs: abs,
    sp.sign: _sign,
}


def _constant(expr: sp.Expr) -> _Interval:
    if expr.is_Integer:
        return iv.mpf(int(expr))
    if expr.is_Rational:
        return iv.mpf(int(expr.p)) / iv.mpf(int(expr.q))
    if expr.is_Float:
        value = mp.mpf(expr._mpf_)
        one_ulp = iv.mpf([1 - mp.mpf(2) ** -52, 1 + mp.mpf(2) ** -52])
        return iv.mpf([value, value]) * one_ulp
    if expr is sp.pi:
        return iv.pi
    if expr is sp.E:
        return iv.e
    raise IntervalUnsupported(f"constant {expr} is not supported by the interval evaluator")


#: The interval back end's table for the one walker
#: (:func:`bearingcert.symbolic.backends.compile_expression`): outward-rounded
#: enclosures, domain errors where an expression is not real-valued.
INTERVAL_OPS: Mapping[Any, Callable[..., Any]] = {
    **_UNARY,
    sp.atan2: _atan2,
    sp.Min: _min,
    sp.Max: _max,
    "const": _constant,
    "pow": lambda b, n: b**n,
    "inv": lambda b: b**-1,
    "sqrt": lambda b: _pow_rational(b, 1, 2),
    "pow_rational": _pow_rational,
    "pow_real": _pow_general,
}


def compile_interval(expr: sp.Expr, symbols: Sequence[sp.Symbol]) -> _Evaluator:
    """Compile a sympy expression into an interval evaluator.

    The sympy tree is walked once; the returned closure takes one
    :class:`mpmath.iv.mpf` per symbol (in the order of ``symbols``) and
    returns an interval that contains every value of the expression on the
    box. It raises ``ArithmeticError`` where the expression is not
    real-valued on (part of) the box.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : sequence of sympy.Symbol
        The symbols, in the order the evaluator takes their intervals.

    Returns
    -------
    callable
        ``f(intervals) -> mpmath.iv.mpf``.

    Raises
    ------
    IntervalUnsupported
        If the expression uses a node without an interval enclosure.
    ExpressionError
        If the expression uses a symbol not in ``symbols``.

    Examples
    --------
    >>> from mpmath import iv
    >>> t = sp.Symbol("t", real=True)
    >>> f = compile_interval(sp.sin(t) ** 2 + 1, [t])
    >>> f([iv.mpf([0, 4])])
    mpi('1.0', '2.0')
    """
    index = {s: k for k, s in enumerate(symbols)}
    extra = sorted(str(s) for s in sp.sympify(expr).free_symbols if s not in index)
    if extra:
        raise ExpressionError(f"unexpected symbol(s) {', '.join(extra)} (allowed: "
                              f"{', '.join(str(s) for s in symbols)})")
    fn = compile_expression(expr, tuple(symbols), INTERVAL_OPS, unsupported=IntervalUnsupported)
    return lambda env: fn(*env)


def _safe_eval(f: _Evaluator, env: Sequence[_Interval]) -> _Interval:
    try:
        return f(env)
    except (ArithmeticError, ValueError):
        # not real-valued on (part of) the box, or an mpmath domain error
        return _entire()


def enclose(expr: sp.Expr, box: Mapping[sp.Symbol, tuple[float, float]]) -> tuple[float, float]:
    """Return a rigorous enclosure ``[lo, hi]`` of an expression over a box.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    box : mapping of sympy.Symbol to (float, float)
        The interval of every symbol of the expression.

    Returns
    -------
    (float, float)
        Floats rounded outward from the interval endpoints: every value of
        the expression on the box lies between them (``(-inf, inf)`` where
        the expression is not real-valued or not bounded on the box).

    Raises
    ------
    IntervalUnsupported
        If the expression uses a node without an interval enclosure.

    Examples
    --------
    >>> t = sp.Symbol("t", real=True)
    >>> enclose(1 / (t + 1), {t: (0.0, 3.0)})
    (0.25, 1.0)
    """
    symbols = list(box)
    f = compile_interval(expr, symbols)
    out = _safe_eval(f, [iv.mpf([float(a), float(b)]) for a, b in box.values()])
    return float_down(_lo(out)), float_up(_hi(out))


# ---------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class BoundCheck:
    """The verdict of an inequality check over boxes.

    Attributes
    ----------
    holds : bool or None
        True proved (or, for the sampling fallback, met with the stated
        margin at every sample), False refuted at a point, None inconclusive.
    method : str
        How it was decided (:data:`INTERVAL_METHOD`, :data:`SAMPLING_METHOD`,
        or ``"trivial (psi = 0)"``).
    settings : dict
        Budgets, precision, boxes used, counterexample, per-follower details.
    worst : float
        The largest value of ``||psi|| - psitilde`` bounded (rigorous upper
        bound when proved or inconclusive) or found (at a counterexample);
        negative means a margin.
    """

    holds: bool | None
    method: str
    settings: dict = field(default_factory=dict)
    worst: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        """Return the check as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"holds": self.holds, "method": self.method, "settings": dict(self.settings),
                "worst": self.worst}


@dataclass(frozen=True)
class SupNormBound:
    """An upper bound of ``sup_t ||v(t)||`` with the sampled maximum beside it.

    Attributes
    ----------
    value : float
        The upper bound (rigorous with :data:`INTERVAL_METHOD`).
    sampled : float
        The largest ``||v||`` on a uniform grid (a lower estimate of the sup).
    method : str
        How the bound was obtained.
    settings : dict
        Tolerances, budgets, grid size, whether the tolerance was reached.
    """

    value: float
    sampled: float
    method: str
    settings: dict = field(default_factory=dict)

    @property
    def rigorous(self) -> bool:
        """True when ``value`` is a rigorous upper bound."""
        return self.method == INTERVAL_METHOD

    def to_dict(self) -> dict[str, Any]:
        """Return the bound as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"value": self.value, "sampled": self.sampled, "method": self.method,
                "rigorous": self.rigorous, "settings": dict(self.settings)}


# ---------------------------------------------------------------------------
# sampling


def _sampler(exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol]) -> Callable:
    """Vectorised float evaluator of several expressions (sympy's numpy printer)."""
    fns = [sp.lambdify(list(symbols), e, modules=["numpy", "scipy"]) for e in exprs]

    def call(f: Callable, columns: Sequence[np.ndarray], shape: tuple) -> np.ndarray:
        try:
            out = f(*columns)
        except TypeError:  # a scalar-only function (math.*): evaluate point by point
            out = np.vectorize(f, otypes=[float])(*columns)
        return np.broadcast_to(np.asarray(out, dtype=float), shape)

    def run(*columns: np.ndarray) -> np.ndarray:
        shape = np.broadcast(*columns).shape if columns else ()
        with np.errstate(all="ignore"):
            vals = [call(f, columns, shape) for f in fns]
        return np.stack(vals) if vals else np.zeros((0, *shape))

    return run


def _grid(box: np.ndarray, total: int) -> list[np.ndarray]:
    """A tensor grid over a box with about ``total`` points (at most)."""
    widths = box[:, 1] - box[:, 0]
    active = int(np.count_nonzero(widths > 0))
    per = max(2, int(total ** (1.0 / max(active, 1))))
    axes = [np.linspace(lo, hi, per) if hi > lo else np.array([lo]) for lo, hi in box]
    return [g.ravel() for g in np.meshgrid(*axes, indexing="ij")]


# ---------------------------------------------------------------------------
# Assumption 1


@dataclass
class _Forms:
    """Compiled forms of ||psi||^2 - psitilde^2 (and the ratio form).

    ``refine``, when given, returns a second rigorous upper end of ``diff`` on
    a box (monotonicity and mean-value forms from derivatives; ``+inf`` when
    it has none); the branch and bound uses the smaller. It may leave a list
    ``contributions`` (per coordinate, how much of the enclosure's width that
    coordinate causes) on ``refine.__self__`` for the choice of the coordinate
    to split.
    """

    diff: _Evaluator
    ratio: _Evaluator | None
    bound: _Evaluator
    depends: tuple[bool, ...]
    evaluations: int = 0
    refine: Callable[[Sequence[_Interval]], Any] | None = None
    contributions: list[float] | None = None


def _box_env(box: Sequence[tuple[float, float]]) -> list[_Interval]:
    return [iv.mpf([lo, hi]) for lo, hi in box]


def _box_bounds(forms: _Forms, box) -> tuple[Any, Any, Any]:
    """(upper of best form, lower of best form, psitilde enclosure) on a box."""
    env = _box_env(box)
    forms.evaluations += 1
    g = _safe_eval(forms.diff, env)
    s = _safe_eval(forms.bound, env)
    ups, lows = [_hi(g)], [_lo(g)]
    gh = None
    if forms.ratio is not None:
        gh = _safe_eval(forms.ratio, env)
        ups.append(_hi(gh))
        lows.append(_lo(gh))
    forms.contributions = None
    if forms.refine is not None and min(ups) > 0:
        forms.evaluations += 1
        sharper = forms.refine(env)
        # both are rigorous, so sharper >= lo(g) whenever the form is defined on the box;
        # anything else is not trusted (the plain enclosure alone is used)
        if _lo(g) <= sharper:
            ups.append(sharper)
            if sharper < _hi(g):
                g = _make(_lo(g), sharper)  # the same value, a rigorous smaller upper end
        forms.contributions = getattr(getattr(forms.refine, "__self__", None),
                                      "contributions", None)
    return (g, gh, s), min(ups), max(lows)


def _worst_on_box(encl) -> float:
    """Upper bound of ||psi|| - psitilde on a box from the enclosures (rounded up)."""
    g, gh, s = encl
    pl, ph = _lo(s), _hi(s)
    if pl < 0 or not mp.isfinite(ph):
        return math.inf
    best = math.inf
    G = _hi(g)
    if mp.isfinite(G):
        sstar = ph if G <= 0 else pl
        sv = _make(sstar, sstar)
        inner = sv * sv + _make(G, G)
        inner = _make(max(mp.mpf(0), _lo(inner)), max(mp.mpf(0), _hi(inner)))
        best = min(best, float_up(_hi(iv.sqrt(inner) - sv)))
    if gh is not None and mp.isfinite(_hi(gh)) and pl > 0:
        H = _hi(gh)
        sstar = pl if H <= 0 else ph
        inner = 1 + _make(H, H)
        inner = _make(max(mp.mpf(0), _lo(inner)), max(mp.mpf(0), _hi(inner)))
        best = min(best, float_up(_hi(_make(sstar, sstar) * (iv.sqrt(inner) - 1))))
    return best


def _point_value(forms: _Forms, point: Sequence[float]) -> tuple[Any, Any]:
    """Enclosures of the best form and of psitilde at a point."""
    env = [iv.mpf(float(v)) for v in point]
    forms.evaluations += 1
    g = _safe_eval(forms.diff, env)
    low = _lo(g)
    if forms.ratio is not None:
        low = max(low, _lo(_safe_eval(forms.ratio, env)))
    return low, _safe_eval(forms.bound, env)


def _branch_and_bound(forms: _Forms, box: list[tuple[float, float]], max_evaluations: int,
                      psi_norm: Callable[[Sequence[float]], float],
                      open_above: float | None = None) -> dict[str, Any]:
    """Prove ``form <= 0`` on a box by best-first bisection; refute at a point.

    ``open_above``: the last coordinate's values ``>= open_above`` are not points of the
    problem (compactified time ``s = 1`` is ``t = inf``): a counterexample is taken only
    below it.
    """
    start = forms.evaluations
    encl, up, low = _box_bounds(forms, box)
    counter = 0
    heap = [(-float(up), counter, box, encl, up, low, forms.contributions)]
    proved_worst = -math.inf
    leaves = 0
    while heap:
        _, _, b, encl, up, low, contrib = heapq.heappop(heap)
        if up <= 0:
            proved_worst = max(proved_worst, _worst_on_box(encl))
            leaves += 1
            continue
        mid = [0.5 * (lo + hi) for lo, hi in b]
        admissible = True
        if open_above is not None and mid[-1] >= open_above:
            mid[-1] = math.nextafter(open_above, -math.inf)
            admissible = mid[-1] >= b[-1][0]
        if not admissible:
            point_low = -math.inf
        elif low > 0:
            point_low = low
        else:
            point_low, _ = _point_value(forms, mid)
        if point_low > 0:
            return {"holds": False, "counterexample": mid,
                    "worst": psi_norm(mid), "evaluations": forms.evaluations - start}
        timed_out = out_of_search_time()
        if forms.evaluations - start >= max_evaluations or timed_out:
            rest = [encl] + [item[3] for item in heap]
            out = {"holds": None, "worst": max(_worst_on_box(e) for e in rest),
                   "evaluations": forms.evaluations - start, "unresolved_boxes": len(rest),
                   "proved_boxes": leaves}
            if timed_out:
                out["timed_out"] = True
                out["reason"] = "the search time budget ran out"
            return out
        best = None
        splittable = [d for d, (lo, hi) in enumerate(b) if hi > lo and forms.depends[d]]
        if contrib is not None and splittable:
            # the derivative refinement said how much of the width each coordinate causes:
            # split the largest contributor only (two evaluations instead of two per coordinate)
            top = max(contrib[d] for d in splittable)
            if top > 0 and math.isfinite(top):
                splittable = [max(splittable, key=lambda d: contrib[d])]
        for d in splittable:
            lo, hi = b[d]
            c = 0.5 * (lo + hi)
            kids = []
            for part in ((lo, c), (c, hi)):
                kb = list(b)
                kb[d] = part
                kids.append((kb, *_box_bounds(forms, kb), forms.contributions))
            # lowest worst child; ties (common: the worst corner is shared) by the sum
            score = (max(k[2] for k in kids), kids[0][2] + kids[1][2])
            if best is None or score < best[0]:
                best = (score, kids)
        if best is None:  # a point: nothing left to split
            rest = [encl] + [item[3] for item in heap]
            return {"holds": None, "worst": max(_worst_on_box(e) for e in rest),
                    "evaluations": forms.evaluations - start, "unresolved_boxes": len(rest),
                    "proved_boxes": leaves}
        for kb, kencl, kup, klow, kcontrib in best[1]:
            counter += 1
            heapq.heappush(heap, (-float(kup), counter, kb, kencl, kup, klow, kcontrib))
    return {"holds": True, "worst": proved_worst, "evaluations": forms.evaluations - start,
            "proved_boxes": leaves}


def _bound_sign(bound_fn: _Evaluator, t_range: tuple[float, float],
                max_evaluations: int) -> dict[str, Any]:
    """Prove psitilde > 0 (else >= 0) on t_range by bisection; its rigorous minimum.

    ``positive`` / ``nonnegative`` are True when proved, False when refuted
    (``nonnegative`` only) or not proved (``positive``), None when unproved.
    """
    evals = 0
    stack = [(t_range[0], t_range[1])]
    min_lower = mp.inf
    positive, nonneg = True, True
    while stack:
        a, b = stack.pop()
        s = _safe_eval(bound_fn, [iv.mpf([a, b])])
        evals += 1
        min_lower = min(min_lower, _lo(s))
        if _lo(s) > 0:
            continue
        if _lo(s) >= 0:  # touches zero: nonnegative, positivity not provable here
            positive = False
            continue
        c = 0.5 * (a + b)
        ps = _safe_eval(bound_fn, [iv.mpf(c)])
        evals += 1
        if _hi(ps) < 0:
            return {"positive": False, "nonnegative": False,
                    "min_lower": float_down(_lo(ps)), "negative_at": c, "evaluations": evals}
        if evals >= max_evaluations or not a < c < b or out_of_search_time():
            positive, nonneg = False, None
            continue
        stack.extend([(a, c), (c, b)])
    return {"positive": positive, "nonnegative": nonneg, "min_lower": float_down(min_lower),
            "evaluations": evals}


def _check_boxes(boxes: np.ndarray, t_range: tuple[float, float]) -> tuple[np.ndarray, int]:
    arr = np.asarray(boxes, dtype=float)
    if arr.ndim != 3 or arr.shape[2] != 2:
        raise ValueError(f"boxes must have shape (n_f, p, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr[..., 0] > arr[..., 1]):
        raise ValueError("boxes must be finite with lo <= hi")
    t0, t1 = (float(v) for v in t_range)
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 <= t1):
        raise ValueError(f"t_range must be finite with t0 <= t1, got {t_range}")
    return arr, arr.shape[1]


def verify_psi_bound(
    dynamics: Sequence[Sequence[sp.Expr]],
    bound: sp.Expr,
    boxes: np.ndarray,
    t_range: tuple[float, float],
    *,
    max_evaluations: int = 4000,
    samples: int = 20_000,
    sampling_margin: float = 1e-3,
) -> BoundCheck:
    """Check Assumption 1: ``||psi_i(x, t)|| <= psitilde(t)`` on boxes.

    For every follower i, every ``x`` in its box and every ``t`` in
    ``t_range``. First ``psitilde >= 0`` is proved by bisection in t (the
    squared form below needs it). Then ``||psi||^2 - psitilde^2 <= 0`` is
    proved by best-first bisection of the box ``t_range x box_i`` (the
    coordinate to split is the one whose halves lower the bound most),
    using two enclosures: the difference itself and, where ``psitilde > 0``
    is proved, the ratio form ``sum (psi_k / psitilde)^2 - 1`` (sympy
    cancels common factors such as ``1/(t+1)``, which removes the
    dependency problem of the paper's dynamics (24)). A box is refuted when
    the enclosure's lower end, or its value at the box centre, is positive
    (a rigorous counterexample). Followers with identical expressions are
    checked once over the hull of their boxes (a proof there covers every
    box); only when that fails is each follower checked on its own box.

    Parameters
    ----------
    dynamics : sequence of sequence of sympy.Expr
        ``psi_i`` per follower (p components each) in ``t`` and ``x1..xp``,
        with the robot id already substituted.
    bound : sympy.Expr
        ``psitilde(t)``.
    boxes : ndarray, shape (n_f, p, 2)
        Per follower, ``[lo, hi]`` of every coordinate.
    t_range : (float, float)
        The time interval.
    max_evaluations : int
        Budget of box evaluations per follower (or group); when it runs out
        the result is inconclusive (``holds=None``).
    samples : int
        Grid size of the sampling fallback, per follower.
    sampling_margin : float
        The fallback reports ``holds=True`` only when every sample meets the
        bound with this margin, ``max(||psi|| - psitilde) <= -sampling_margin``.

    Returns
    -------
    BoundCheck
        ``holds`` True/False/None, ``method``, ``settings`` (budgets,
        evaluations, ``followers`` with per-follower verdicts for those not
        proved, counterexample ``(t, x...)``) and ``worst``, the largest
        ``||psi|| - psitilde`` bounded or found.

    Examples
    --------
    >>> from bearingcert.spec.expressions import TIME as t, position_symbols
    >>> x1, x2 = position_symbols(2)
    >>> psi = [(sp.sin(3 * x1) / (2 * (t + 1)), sp.sin(3 * x2) / (2 * (t + 1)))]
    >>> box = np.array([[[-10.0, 10.0], [-10.0, 10.0]]])
    >>> check = verify_psi_bound(psi, 1 / (t + 1), box, (0.0, 30.0))
    >>> check.holds, check.worst < 0
    (True, True)
    """
    arr, p = _check_boxes(boxes, t_range)
    t0, t1 = float(t_range[0]), float(t_range[1])
    if arr.shape[0] != len(dynamics):
        raise ValueError(f"{len(dynamics)} followers but {arr.shape[0]} boxes")
    symbols = (TIME, *position_symbols(p))
    bound = sp.sympify(bound)
    base_settings: dict[str, Any] = {
        "t_range": [t0, t1], "max_evaluations": int(max_evaluations),
        "precision_bits": int(iv.prec), "followers_checked": int(arr.shape[0]),
    }
    try:
        bound_fn = compile_interval(bound, (TIME,))
    except IntervalUnsupported as exc:
        return _psi_by_sampling(dynamics, bound, arr, (t0, t1), samples, sampling_margin,
                                {**base_settings, "reason": str(exc)})
    sign = _bound_sign(bound_fn, (t0, t1), max_evaluations)
    base_settings["bound_sign"] = {k: v for k, v in sign.items() if k != "evaluations"}
    if sign["nonnegative"] is False:
        return BoundCheck(False, INTERVAL_METHOD,
                          {**base_settings, "reason": f"psitilde < 0 at t = {sign['negative_at']}"},
                          -sign["min_lower"])

    groups: dict[tuple, list[int]] = {}
    for i, row in enumerate(dynamics):
        if len(row) != p:
            raise ValueError(f"follower {i}: {len(row)} components, boxes have p = {p}")
        groups.setdefault(tuple(sp.sympify(e) for e in row), []).append(i)

    verdicts: dict[int, dict[str, Any]] = {}
    methods: set[str] = set()
    groups_evaluated: list[_Forms] = []
    for exprs, members in groups.items():
        if all(e == 0 for e in exprs):
            if sign["nonnegative"] is None:
                res = {"holds": None, "worst": -sign["min_lower"], "method": INTERVAL_METHOD}
            else:
                res = {"holds": True, "worst": -sign["min_lower"], "method": "trivial (psi = 0)"}
            for i in members:
                verdicts[i] = res
            methods.add(res["method"])
            continue
        try:
            forms = _psi_forms(exprs, bound, symbols, sign["positive"] is True)
        except IntervalUnsupported as exc:
            sub = _psi_by_sampling([exprs] * len(members), bound, arr[members], (t0, t1),
                                   samples, sampling_margin, {"reason": str(exc)})
            for i in members:
                verdicts[i] = {"holds": sub.holds, "worst": sub.worst, "method": SAMPLING_METHOD,
                               "samples": sub.settings.get("samples")}
            methods.add(SAMPLING_METHOD)
            continue
        methods.add(INTERVAL_METHOD)
        norm = _point_norm_minus_bound(exprs, bound, symbols)
        groups_evaluated.append(forms)
        hull = arr[members]
        hull_box = [(t0, t1)] + [(float(hull[:, k, 0].min()), float(hull[:, k, 1].max()))
                                 for k in range(p)]
        res = _branch_and_bound(forms, hull_box, max_evaluations, norm)
        if res["holds"] is True or len(members) == 1:
            for i in members:
                verdicts[i] = {**res, "method": INTERVAL_METHOD}
            continue
        for i in members:
            box = [(t0, t1)] + [(float(arr[i, k, 0]), float(arr[i, k, 1])) for k in range(p)]
            verdicts[i] = {**_branch_and_bound(forms, box, max_evaluations, norm),
                           "method": INTERVAL_METHOD}
    holds_all = [v["holds"] for v in verdicts.values()]
    holds: bool | None
    if any(h is False for h in holds_all):
        holds = False
    elif all(h is True for h in holds_all):
        holds = True
    else:
        holds = None
    if SAMPLING_METHOD in methods:
        method = SAMPLING_METHOD
    elif INTERVAL_METHOD in methods or not methods:
        method = INTERVAL_METHOD
    else:
        method = "trivial (psi = 0)"
    worst = max((float(v["worst"]) for v in verdicts.values()), default=-math.inf)
    details = []
    for i in sorted(verdicts):
        v = verdicts[i]
        if v["holds"] is not True:
            entry = {"follower": i, "holds": v["holds"], "worst": float(v["worst"]),
                     "method": v["method"]}
            if "counterexample" in v:
                entry["counterexample"] = [float(c) for c in v["counterexample"]]
            details.append(entry)
    settings = {**base_settings, "groups": len(groups), "methods": sorted(methods),
                "evaluations": int(sign["evaluations"]
                                   + sum(f.evaluations for f in groups_evaluated)),
                "followers": details}
    if SAMPLING_METHOD in methods:
        settings.update({"samples_per_follower": int(samples), "sampling_margin": sampling_margin})
    return BoundCheck(holds, method, settings, worst)


def _psi_forms(exprs: Sequence[sp.Expr], bound: sp.Expr, symbols: Sequence[sp.Symbol],
               bound_positive: bool) -> _Forms:
    # squares and sums are composed on intervals (building them in sympy is slow);
    # the ratios psi_k / psitilde are built in sympy so that common factors cancel
    comps = [compile_interval(e, symbols) for e in exprs]
    fbound = compile_interval(bound, symbols)

    def diff(env):
        acc = -(fbound(env) ** 2)
        for f in comps:
            acc = acc + f(env) ** 2
        return acc

    ratio = None
    if bound_positive:
        ratios = [compile_interval(sp.Mul(e, sp.Pow(bound, -1)), symbols) for e in exprs]

        def ratio(env):
            acc = iv.mpf(-1)
            for f in ratios:
                acc = acc + f(env) ** 2
            return acc

    free = set().union(*(sp.sympify(e).free_symbols for e in exprs)) | bound.free_symbols
    return _Forms(diff=diff, ratio=ratio, bound=fbound,
                  depends=tuple(s in free for s in symbols))


def _point_norm_minus_bound(exprs, bound, symbols) -> Callable[[Sequence[float]], float]:
    cache: list[Callable] = []  # lambdify lazily: only needed at a counterexample

    def value(point: Sequence[float]) -> float:
        if not cache:
            cache.append(_sampler([*exprs, bound], symbols))
        vals = cache[0](*(np.asarray(v, dtype=float) for v in point))
        return float(np.linalg.norm(vals[:-1]) - vals[-1])

    return value


def _psi_by_sampling(dynamics, bound, arr, t_range, samples, margin, settings) -> BoundCheck:
    p = arr.shape[1]
    symbols = (TIME, *position_symbols(p))
    worst = -math.inf
    failed = []
    for i, exprs in enumerate(dynamics):
        run = _sampler([*exprs, bound], symbols)
        box = np.vstack([[t_range[0], t_range[1]], arr[i]])
        cols = _grid(box, samples)
        vals = run(*cols)
        gap = np.linalg.norm(vals[:-1], axis=0) - vals[-1]
        w = float(np.nanmax(gap)) if np.isfinite(gap).any() else math.inf
        if np.isnan(gap).any():
            w = math.inf if w <= 0 else w
        worst = max(worst, w)
        if w > 0:
            failed.append(i)
    if worst > 0 and math.isfinite(worst):
        holds: bool | None = False
    elif worst <= -margin:
        holds = True
    else:
        holds = None
    return BoundCheck(holds, SAMPLING_METHOD,
                      {**settings, "samples": int(samples), "sampling_margin": margin,
                       "violating_followers": failed}, worst)


# ---------------------------------------------------------------------------
# sup norm


def sup_norm(
    exprs: Sequence[sp.Expr],
    t_range: tuple[float, float],
    *,
    rtol: float = 1e-3,
    atol: float = 1e-12,
    max_evaluations: int = 20_000,
    grid: int = 2001,
    sampling_margin: float = 0.05,
) -> tuple[float, SupNormBound]:
    """Return a rigorous upper bound of ``sup_{t in t_range} ||v(t)||``.

    Best-first bisection of ``t_range`` on an interval enclosure of
    ``||v||^2 = sum_k v_k^2``: the upper bound is the largest enclosure over
    the remaining sub-intervals, the lower bound the largest rigorous value
    at their centres; bisection stops when ``upper - lower <= rtol * lower
    + atol`` (in ``||v||``) or the budget runs out (then the bound is still
    rigorous, only looser; ``settings['converged']`` says which). The
    largest ``||v||`` on a uniform grid of ``grid`` points is reported
    beside it. If an expression cannot be enclosed, the bound is the
    sampled maximum times ``1 + sampling_margin`` and the method says it is
    not rigorous.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        The components of ``v`` in the time symbol ``t``.
    t_range : (float, float)
        The time interval.
    rtol : float
        Relative tolerance between the upper and the lower bound.
    atol : float
        Absolute tolerance.
    max_evaluations : int
        Budget of interval evaluations.
    grid : int
        Number of points of the sampled maximum.
    sampling_margin : float
        Relative safety margin of the (non-rigorous) sampling fallback.

    Returns
    -------
    value : float
        The upper bound (rounded up).
    record : SupNormBound
        ``value``, ``sampled``, ``method`` and ``settings``.

    Examples
    --------
    >>> from bearingcert.spec.expressions import TIME as t
    >>> value, rec = sup_norm([3 * sp.cos(t), 4 * sp.sin(t)], (0.0, 10.0))
    >>> 4.0 <= value <= 4.0 * (1 + 1e-3), rec.rigorous
    (True, True)
    """
    t0, t1 = float(t_range[0]), float(t_range[1])
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 <= t1):
        raise ValueError(f"t_range must be finite with t0 <= t1, got {t_range}")
    exprs = [sp.sympify(e) for e in exprs]
    ts = np.linspace(t0, t1, max(int(grid), 2))
    vals = _sampler(exprs, (TIME,))(ts)
    sampled = float(np.max(np.linalg.norm(vals, axis=0))) if len(exprs) else 0.0
    settings: dict[str, Any] = {"t_range": [t0, t1], "grid": int(grid)}
    if all(e == 0 for e in exprs):
        return 0.0, SupNormBound(0.0, 0.0, INTERVAL_METHOD, {**settings, "converged": True,
                                                             "evaluations": 0})
    try:
        f = compile_interval(sp.Add(*[e**2 for e in exprs]), (TIME,))
    except IntervalUnsupported as exc:
        value = sampled * (1 + sampling_margin)
        return value, SupNormBound(value, sampled, SAMPLING_METHOD,
                                   {**settings, "sampling_margin": sampling_margin,
                                    "reason": str(exc)})
    evals = 0

    def item(a: float, b: float) -> tuple:
        nonlocal evals
        evals += 1
        up = _hi(_safe_eval(f, [iv.mpf([a, b])]))
        return (-float(up), a, b, up)

    def lower_at(c: float):
        nonlocal evals
        evals += 1
        v = _safe_eval(f, [iv.mpf(c)])
        return _lo(v) if mp.isfinite(_lo(v)) else mp.mpf(0)

    lower = max(lower_at(t0), lower_at(t1), mp.mpf(0))
    heap = [item(t0, t1)]
    converged = False
    while True:
        top = heap[0][3]
        up_norm = float(mp.sqrt(top)) if mp.isfinite(top) else math.inf
        lo_norm = float(mp.sqrt(lower))
        if up_norm - lo_norm <= rtol * lo_norm + atol:
            converged = True
            break
        if evals >= max_evaluations:
            break
        entry = heapq.heappop(heap)
        a, b = entry[1], entry[2]
        c = 0.5 * (a + b)
        if not a < c < b:
            heapq.heappush(heap, entry)
            break
        lower = max(lower, lower_at(c))
        heapq.heappush(heap, item(a, c))
        heapq.heappush(heap, item(c, b))
    top_exact = max(entry[3] for entry in heap)
    value = float_up(_hi(iv.sqrt(_make(mp.mpf(0), top_exact)))) if mp.isfinite(top_exact) \
        else math.inf
    settings.update({"rtol": rtol, "atol": atol, "max_evaluations": int(max_evaluations),
                     "evaluations": evals, "converged": converged,
                     "lower_bound": float_down(mp.sqrt(lower)),
                     "precision_bits": int(iv.prec)})
    return value, SupNormBound(value, sampled, INTERVAL_METHOD, settings)
