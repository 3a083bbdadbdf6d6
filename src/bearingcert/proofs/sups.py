"""Sups over ``[0, inf)`` and the tail ``psitilde -> 0``, proven.

* :func:`sup_norm_all_time` — a rigorous upper bound of ``sup_{t >= 0} ||v(t)||``
  (``sup psitilde``, the leader speed ``vtilde``);
* :func:`vanishing_majorant` — a verified majorant ``|psitilde(t)| <= C (1+t)^-q``
  (the proof of ``psitilde -> 0``; ``sympy.limit`` is not a proof step), or a tail
  ``t >= T`` on which ``|psitilde| >= c > 0`` (a refutation).
"""


from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import Any

from mpmath import iv, mp
import sympy as sp

from bearingcert.proofs.forms import (
    ALLTIME_METHOD,
    SimplificationDisagrees,
    _Dual,
    _is_bad,
    _simplified,
    _SquareSum,
    _t_of,
    _timed,
    time_interval,
)
from bearingcert.rounding import float_down, float_up
from bearingcert.symbolic.expressions import TIME
from bearingcert.symbolic.intervals.arithmetic import (
    IntervalUnsupported,
    _hi,
    _lo,
    _make,
    compile_interval,
)
from bearingcert.symbolic.intervals.search import best_first_sup

__all__ = [
    "AllTimeSupNorm",
    "sup_norm_all_time",
    "MAJORANT_EXPONENTS",
    "MAJORANT_METHOD",
    "TailVerdict",
    "vanishing_majorant",
]

@dataclass(frozen=True)
class AllTimeSupNorm:
    """A rigorous upper bound of ``sup_{t >= 0} ||v(t)||``, or why there is none.

    Attributes
    ----------
    value : float or None
        The upper bound (rounded up), None when not proved finite.
    proven : bool
        True when ``value`` is a proved bound on ``[0, inf)``.
    lower : float
        The largest ``||v||`` proved at a point (a lower bound of the sup).
    reason : str
        One sentence.
    method : str
        :data:`ALLTIME_METHOD` or ``"trivial (v = 0)"``.
    evaluations : int
        Interval evaluations used.
    settings : dict
        Tolerances, budget, whether the tolerance was reached.
    """

    value: float | None
    proven: bool
    lower: float
    reason: str
    method: str
    evaluations: int = 0
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the bound as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"value": self.value, "proven": self.proven, "lower": self.lower,
                "reason": self.reason, "method": self.method, "evaluations": self.evaluations,
                "t_range": [0.0, "inf"], "settings": dict(self.settings)}


# --------------------------------------------------------------------------- sup ||v||


@_timed
def sup_norm_all_time(
    exprs: Sequence[sp.Expr],
    *,
    rtol: float = 1e-3,
    atol: float = 1e-12,
    max_evaluations: int = 20_000,
) -> AllTimeSupNorm:
    """Return a rigorous upper bound of ``sup_{t >= 0} ||v(t)||`` (time compactified).

    Best-first bisection of ``s in [0, 1]`` (``t = s / (1 - s)``; the last
    box is the tail up to ``t = inf``) on the enclosure of ``||v||^2``
    (``t``- and ``s``-forms intersected); the lower bound is the largest
    value proved at box centres. Stops when ``upper - lower <= rtol lower +
    atol`` or the budget runs out (the bound is then still rigorous, only
    looser). When the enclosure of the tail stays infinite (``v``
    unbounded, or not enclosable), ``value`` is None and ``proven`` False.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        The components of ``v`` in ``t``.
    rtol : float
        Relative tolerance between the upper and the lower bound.
    atol : float
        Absolute tolerance.
    max_evaluations : int
        Budget of interval evaluations.

    Returns
    -------
    AllTimeSupNorm

    Examples
    --------
    >>> from bearingcert.symbolic.expressions import TIME as t
    >>> v = sup_norm_all_time([sp.Rational(1, 10), sp.sin(sp.pi * t / 80) / 10])
    >>> v.proven, 0.1414 < v.value < 0.1416
    (True, True)
    >>> sup_norm_all_time([t / 10, sp.Integer(0)]).proven
    False
    """
    exprs = [sp.sympify(e) for e in exprs]
    settings: dict[str, Any] = {"rtol": rtol, "atol": atol,
                                "max_evaluations": int(max_evaluations),
                                "precision_bits": int(iv.prec)}
    if all(e == 0 for e in exprs):
        return AllTimeSupNorm(0.0, True, 0.0, "v = 0", "trivial (v = 0)", 0, settings)
    try:
        f = _SquareSum([(1, _simplified(e), e) for e in exprs if e != 0], 0, ())
    except IntervalUnsupported as exc:
        return AllTimeSupNorm(None, False, 0.0, f"||v|| is not enclosable ({exc})",
                              ALLTIME_METHOD, 0, settings)
    try:
        return _sup_norm_search(f, rtol, atol, max_evaluations, settings)
    except SimplificationDisagrees as exc:
        return AllTimeSupNorm(None, False, 0.0, f"not proven: {exc}", ALLTIME_METHOD, 0,
                              settings)


def _sup_norm_search(f: _SquareSum, rtol: float, atol: float, max_evaluations: int,
                     settings: dict[str, Any]) -> AllTimeSupNorm:
    """Best-first bisection of ``s in [0, 1]`` for :func:`sup_norm_all_time`."""

    def upper(a: float, b: float):
        env = [iv.mpf([a, b])]
        return min(_hi(f(env)), f.upper(env))  # plain, and monotone / mean-value forms

    def lower_at(c: float):
        v = f([iv.mpf(c)])
        return _lo(v) if mp.isfinite(_lo(v)) else mp.mpf(0)

    lower = max(lower_at(0.0), mp.mpf(0))
    res = best_first_sup(upper, lower_at, 0.0, 1.0, lower, rtol=rtol, atol=atol,
                         max_evaluations=max_evaluations, evaluations=1, box_cost=2,
                         time_limited=True)
    heap, lower, evals, top_exact = res.heap, res.lower, res.evaluations, res.upper
    converged, timed_out = res.converged, res.timed_out
    lo_f = float_down(mp.sqrt(lower))
    settings.update({"evaluations": evals, "converged": converged, "timed_out": timed_out})
    if not mp.isfinite(top_exact):
        worst = max(heap, key=lambda e: e[3])
        return AllTimeSupNorm(None, False, lo_f,
                              f"||v(t)|| is not bounded by interval arithmetic on t in "
                              f"[{_t_of(worst[1]):.6g}, {_t_of(worst[2]):.6g}] (at least "
                              f"{lo_f:.6g} is reached; v may be unbounded)", ALLTIME_METHOD,
                              evals, settings)
    value = float_up(_hi(iv.sqrt(_make(mp.mpf(0), top_exact))))
    return AllTimeSupNorm(value, True, lo_f,
                          f"sup_(t >= 0) ||v(t)|| <= {value:.6g} (and >= {lo_f:.6g})",
                          ALLTIME_METHOD, evals, settings)


# --------------------------------------------------------------------------- psitilde -> 0

#: Exponents ``q`` tried for the majorant ``|g(t)| <= C (1 + t)^-q`` (largest first).
MAJORANT_EXPONENTS = (sp.Integer(1), sp.Rational(1, 2), sp.Rational(1, 4), sp.Rational(1, 8))

#: Method string of the verified tail: no computer-algebra limit is a proof step.
MAJORANT_METHOD = ("verified majorant psitilde <= C (1+t)^-q, interval branch and bound on "
                   "compactified time")


@dataclass(frozen=True)
class TailVerdict:
    """Whether ``g(t) -> 0`` as ``t -> inf``, proved with a verified majorant (or refuted).

    Attributes
    ----------
    vanishes : bool or None
        True: ``|g(t)| <= C (1 + t)^-q`` proved for all ``t >= 0`` with some
        ``q > 0`` (so ``g -> 0``); False: ``|g(t)| >= c > 0`` proved on a tail
        ``[T, inf)``; None: neither (``reason`` says why).
    limit : str
        ``"0"``, the exact constant, ``"not 0 (...)"`` or ``"undetermined"``.
    method : str
        :data:`MAJORANT_METHOD` (with ``q`` and ``C``), or how it was refuted.
    reason : str
        One sentence.
    exponent : str or None
        The ``q`` of the proved majorant.
    constant : float or None
        Its ``C`` (rounded up).
    evaluations : int
        Interval evaluations used.
    """

    vanishes: bool | None
    limit: str
    method: str
    reason: str
    exponent: str | None = None
    constant: float | None = None
    evaluations: int = 0


def _tail_lower(expr: sp.Expr) -> tuple[float, float] | None:
    """``(c, T)`` with ``|expr(t)| >= c > 0`` proved for every ``t >= T``, or None."""
    try:
        f = _Dual(_simplified(expr), (), raw=expr)
    except IntervalUnsupported:
        return None
    for k in (4, 8, 16, 24, 32, 40, 48):
        s0 = 1.0 - 2.0**-k
        try:
            v = f([iv.mpf([s0, 1.0])])
        except SimplificationDisagrees:
            return None
        if _is_bad(v):
            continue
        lo, hi = _lo(v), _hi(v)
        c = lo if lo > 0 else (-hi if hi < 0 else None)
        if c is not None and mp.isfinite(c):
            return float_down(c), float(_lo(time_interval(iv.mpf(s0))))
    return None


@_timed
def vanishing_majorant(expr: sp.Expr, *, exponents: Sequence[sp.Expr] = MAJORANT_EXPONENTS,
                       max_evaluations: int = 500) -> TailVerdict:
    """Prove ``g(t) -> 0`` (``t -> inf``) by a verified monotone majorant, or refute it.

    For each ``q`` in ``exponents``, ``sup_{t >= 0} |g(t)| (1 + t)^q <= C`` is
    proved (or not) by :func:`sup_norm_all_time` (interval branch and bound on
    compactified time, monotonicity on the tail). A finite ``C`` gives
    ``|g(t)| <= C (1 + t)^-q -> 0``. Failing that, a tail ``[T, inf)`` on which
    the enclosure of ``g`` stays away from 0 refutes it. No computer-algebra
    limit is taken: sympy's ``limit`` returns 0 for ``1/(1 + t sin(t)^2)``,
    which is 1 at every ``t = k pi``.

    Parameters
    ----------
    expr : sympy.Expr
        ``g`` in the time symbol ``t``.
    exponents : sequence of sympy.Expr
        Positive exponents ``q`` to try.
    max_evaluations : int
        Budget of each :func:`sup_norm_all_time` call.

    Returns
    -------
    TailVerdict

    Examples
    --------
    >>> from bearingcert.symbolic.expressions import TIME as t
    >>> vanishing_majorant(1 / (t + 1)).vanishes, vanishing_majorant(sp.Integer(1)).vanishes
    (True, False)
    >>> vanishing_majorant(1 / (1 + t * sp.sin(t) ** 2)).vanishes is None
    True
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return TailVerdict(True, "0", "identically zero", "g = 0")
    evals = 0
    if TIME not in expr.free_symbols:
        try:
            v = compile_interval(expr, ())([])
        except (IntervalUnsupported, ArithmeticError, ValueError) as exc:
            return TailVerdict(None, "undetermined", "interval arithmetic",
                               f"not proven: the constant is not enclosable ({exc})")
        if _lo(v) > 0 or _hi(v) < 0:
            return TailVerdict(False, str(expr), "interval enclosure of the constant",
                               f"g is the constant {expr} != 0")
        return TailVerdict(None, "undetermined", "interval enclosure of the constant",
                           "not proven: the constant's enclosure contains 0")
    tried = []
    for q in exponents:
        q = sp.sympify(q)
        res = sup_norm_all_time([expr * (1 + TIME) ** q], max_evaluations=max_evaluations)
        evals += res.evaluations
        tried.append(str(q))
        if res.proven and res.value is not None and math.isfinite(res.value):
            return TailVerdict(True, "0", f"{MAJORANT_METHOD} (q = {q}, C = {res.value:.6g})",
                               f"|psitilde(t)| <= {res.value:.6g} (1+t)^-{q} for all t >= 0",
                               str(q), float(res.value), evals)
    low = _tail_lower(expr)
    if low is not None:
        c, T = low
        return TailVerdict(False, f"not 0 (|psitilde(t)| >= {c:.6g} for every t >= {T:.6g})",
                           "interval enclosure of the tail t >= T (compactified time)",
                           f"|psitilde(t)| >= {c:.6g} for every t >= {T:.6g}", None, None, evals)
    return TailVerdict(None, "undetermined", MAJORANT_METHOD,
                       "not proven: no majorant C (1+t)^-q was verified for q in "
                       f"{', '.join(tried)}, and no tail t >= T with |psitilde| >= c > 0 either",
                       None, None, evals)

