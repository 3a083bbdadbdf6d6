"""Proofs for every ``t >= 0``: Assumption 1 on an invariant ball and ``sup ||v||``.

A check on ``[0, T]`` proves nothing after ``T``. Here time is
*compactified*: ``s = t / (1 + t)`` maps ``[0, inf)`` onto ``[0, 1)``, so
a bisection of ``s in [0, 1]`` covers all times with finitely many boxes
(the last box ``[s0, 1]`` is the tail ``[t0, inf)``). Every box is
enclosed twice and the two enclosures are intersected:

* in ``t``: the ``s``-interval is mapped to ``[s0/(1-s0), s1/(1-s1)]``
  (outward rounding; ``+inf`` for ``s1 = 1``) and the expression is
  evaluated by :mod:`mpmath.iv`, which handles infinite endpoints
  (``sin`` of a tail is ``[-1, 1]``, ``1/(t+1)`` is ``[0, 1/(t0+1)]``);
* in ``s``: ``t = s / (1 - s)`` is substituted and the result simplified
  by sympy, so ``(t+1)/(t+2)`` becomes ``1/(2 - s)`` and is enclosed
  without dependency loss, up to and including the limit ``s = 1``.

Assumption 1, ``||psi_i(x, t)|| <= psitilde(t)``, is needed on the ball
``{x : ||x - x*_i(t)|| <= r}`` of every follower for every ``t >= 0``;
the ball lies in the box ``x*_i(t) +- r`` per coordinate, which is what is
checked (sound: a proof on the box covers the ball). With moving leaders
``x*_i(t) = x*_i(0) + d(t)``, ``d`` the closed-form leader displacement,
is substituted into ``psi_i`` so the box is fixed. ``psi_i / psitilde`` is
simplified symbolically first (the paper's ``1/(t+1)`` factors cancel), and
the branch and bound of :func:`bearingcert.symbolic.intervals.verify_psi_bound`
decides ``sum_k (psi_k / psitilde)^2 <= 1`` (and ``||psi||^2 <= psitilde^2``).
A refutation is rigorous: a point (at a finite time) where the enclosure of
``||psi||^2 - psitilde^2`` is positive.

Public functions:

* :func:`verify_psi_bound_all_time` — Assumption 1 for all ``t >= 0``;
* :func:`sup_norm_all_time` — a rigorous upper bound of ``sup_{t >= 0} ||v(t)||``;
* :func:`compactify` — ``expr(t = s/(1-s))``, simplified.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import heapq
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv, mp

from bearingcert.rounding import float_down, float_up
from bearingcert.spec.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.symbolic.cas import (
    CasFailure,
    cas_call,
    current_budget,
    out_of_search_time,
    search_time_budget,
)
from bearingcert.symbolic.intervals import (
    IntervalUnsupported,
    _branch_and_bound,
    _entire,
    _Forms,
    _hi,
    _lo,
    _make,
    compile_interval,
)
from bearingcert.tolerances import PROOF_MAX_EVALUATIONS

__all__ = [
    "COMPACT_TIME",
    "ALLTIME_METHOD",
    "ASSUMPTION1_METHOD",
    "AllTimeBound",
    "AllTimeSupNorm",
    "compactify",
    "time_interval",
    "verify_psi_bound_all_time",
    "sup_norm_all_time",
    "current_proof_budget",
    "proof_budget",
    "MAJORANT_EXPONENTS",
    "MAJORANT_METHOD",
    "SimplificationDisagrees",
    "TailVerdict",
    "vanishing_majorant",
]

#: The compactified time ``s = t / (1 + t)`` in ``[0, 1)``.
COMPACT_TIME = sp.Symbol("s", real=True)

#: Method string of the all-time proofs.
ALLTIME_METHOD = ("interval arithmetic on compactified time s = t/(1+t) in [0, 1] (mpmath.iv, "
                  "outward rounding; t- and s-forms intersected, disjoint ones stop the proof) "
                  "with best-first bisection, monotonicity and mean-value forms from first "
                  "derivatives")
#: Method string of the all-time Assumption 1 proof.
ASSUMPTION1_METHOD = (ALLTIME_METHOD + "; psi_i/psitilde simplified symbolically first (sympy "
                      "cancel, verified by multiplying out; the ratio as written enclosed "
                      "beside it); the ball x*_i(t) +- r enclosed by its box")

# Expressions with more operations than this are not cancelled symbolically (cancel can take
# seconds on long expressions); they are enclosed as they are.
_SIMPLIFY_MAX_OPS = 200
# The budget of box evaluations per follower group (and per follower in the fallback) is
# the documented setting PROOF_MAX_EVALUATIONS (tolerances.py), overridden by the spec's
# `proof: {max_evaluations: N}` and by `bearingcert certify --proof-budget N`
# (current_proof_budget).
# Budget over all followers of one check (the per-follower fallback stops there): at least
# this many, and at least _TOTAL_PER_BUDGET times the per-group budget.
_TOTAL_MAX_EVALUATIONS = 200_000
_TOTAL_PER_BUDGET = 50

_PROOF_BUDGET: contextvars.ContextVar[int | None] = contextvars.ContextVar("proof_budget",
                                                                           default=None)


@contextlib.contextmanager
def proof_budget(max_evaluations: int | None) -> Iterator[int | None]:
    """Set the all-time branch and bound's evaluation budget inside a ``with`` block.

    It overrides the spec's ``proof.max_evaluations`` (``bearingcert certify
    --proof-budget N`` uses it). A limit of effort only: a proof that does not
    finish within it is "not proven".

    Parameters
    ----------
    max_evaluations : int or None
        Box evaluations per follower group (at least 1); None keeps the enclosing setting.

    Yields
    ------
    int or None
        The budget in force inside the block (None: the spec's or the default).

    Raises
    ------
    ValueError
        When ``max_evaluations`` is not an integer of at least 1.

    Examples
    --------
    >>> with proof_budget(100):
    ...     current_proof_budget(5000)
    100
    >>> current_proof_budget(5000), current_proof_budget() == PROOF_MAX_EVALUATIONS
    (5000, True)
    """
    if max_evaluations is None:
        yield _PROOF_BUDGET.get()
        return
    if isinstance(max_evaluations, bool) or int(max_evaluations) != max_evaluations \
            or max_evaluations < 1:
        raise ValueError(f"a proof budget must be an integer >= 1, not {max_evaluations!r}")
    token = _PROOF_BUDGET.set(int(max_evaluations))
    try:
        yield int(max_evaluations)
    finally:
        _PROOF_BUDGET.reset(token)


def current_proof_budget(spec_value: int | None = None) -> int:
    """The evaluation budget in force: :func:`proof_budget`, else the spec's, else the default.

    Parameters
    ----------
    spec_value : int or None
        The spec's ``proof.max_evaluations`` (None: not set).

    Returns
    -------
    int
        :data:`bearingcert.tolerances.PROOF_MAX_EVALUATIONS` when neither is set.
    """
    value = _PROOF_BUDGET.get()
    if value is not None:
        return value
    return int(spec_value) if spec_value is not None else int(PROOF_MAX_EVALUATIONS)
# Scattered points tried for a counterexample when the bisection is undecided.
_SEARCH_POINTS = 2000
# Budget of the positivity proof of psitilde over [0, inf).
_SIGN_MAX_EVALUATIONS = 2000


def _timed(fn: Callable) -> Callable:
    """Run a rigorous search under :func:`search_time_budget` (its own, within the caller's)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with search_time_budget():
            return fn(*args, **kwargs)

    return wrapper


# --------------------------------------------------------------------------- symbolic


class SimplificationDisagrees(Exception):
    """Two rigorous enclosures of one value are disjoint: a symbolic rewriting was wrong.

    Raised by the all-time evaluators when the enclosure of an expression as
    written and of its simplified (or compactified) form do not intersect on a
    box; the proof that met it says "not proven: simplification disagrees".
    """


def _is_zero_checked(expr: sp.Expr) -> bool:
    """True only when ``sympy.expand`` (distributing products, under the budget) gives 0."""
    try:
        return cas_call(sp.expand, expr, what="sympy.expand") == 0
    except CasFailure:
        return False


def _simplified(expr: sp.Expr) -> sp.Expr:
    """A cheap, *checked* symbolic simplification: rational cancellation (identities only).

    ``cancel(together(.))`` removes common factors such as the paper's
    ``1/(t+1)``; sympy's general ``simplify`` is not used (it can take
    minutes on the leaders' trigonometric displacement). Each step runs under
    the computer-algebra budget (:func:`bearingcert.symbolic.cas.cas_call`)
    and the cancellation is verified before it is used: with ``together(e) =
    n1/d1`` and ``cancel(n1/d1) = n2/d2``, ``expand(n1 d2 - n2 d1)`` must be
    0 (multiplying out checks the polynomial gcd that ``cancel`` computed). A
    rewriting that times out, fails, or is not verified is dropped: the
    expression is then used as it is (weaker enclosures, never a wrong one).
    ``together`` (bringing sums of fractions over one denominator) is relied
    upon; what guards it, and everything else, is that the evaluators enclose
    the expression *as written* beside the simplified one on every box and
    stop with :class:`SimplificationDisagrees` when the two are disjoint. The
    shorter of the expression and its verified cancelled form is returned.
    """
    expr = sp.sympify(expr)
    if sp.count_ops(expr) > _SIMPLIFY_MAX_OPS:
        return expr
    try:
        joined = cas_call(sp.together, expr, what="sympy.together")
        cancelled = cas_call(sp.cancel, joined, what="sympy.cancel")
    except CasFailure:
        return expr
    if not (isinstance(joined, sp.Expr) and isinstance(cancelled, sp.Expr)) \
            or cancelled == expr or cancelled.has(sp.Piecewise, sp.zoo, sp.nan, sp.oo, -sp.oo):
        return expr
    n1, d1 = sp.fraction(joined)
    n2, d2 = sp.fraction(cancelled)
    if not _is_zero_checked(n1 * d2 - n2 * d1):
        return expr
    return min([expr, cancelled], key=sp.count_ops)


def _derivative(expr: sp.Expr, sym: sp.Symbol) -> sp.Expr | None:
    """``d expr / d sym`` (sympy's differentiation rules, under the budget), or None."""
    try:
        out = cas_call(sp.diff, expr, sym, what="sympy.diff")
    except CasFailure:
        return None
    if not isinstance(out, sp.Expr) or out.has(sp.Derivative, sp.Subs, sp.Piecewise,
                                                   sp.DiracDelta, sp.Heaviside):
        return None
    return out


def compactify(expr: sp.Expr) -> sp.Expr:
    """Return ``expr`` with ``t = s / (1 - s)`` substituted, simplified.

    Parameters
    ----------
    expr : sympy.Expr
        An expression in the time symbol ``t`` (and possibly others).

    Returns
    -------
    sympy.Expr
        The same function of ``s = t / (1 + t)`` (valid for ``s in [0, 1)``).

    Examples
    --------
    >>> from bearingcert.spec.expressions import TIME as t
    >>> compactify((t + 1) / (t + 2))
    -1/(s - 2)
    >>> compactify(1 / (t + 1))
    1 - s
    """
    expr = sp.sympify(expr)
    if TIME not in expr.free_symbols:
        return expr
    return _simplified(expr.subs(TIME, COMPACT_TIME / (1 - COMPACT_TIME)))


# --------------------------------------------------------------------------- intervals


def _is_bad(x) -> bool:
    return mp.isnan(_lo(x)) or mp.isnan(_hi(x))


def _meet(a, b):
    """Intersection of two rigorous enclosures of the same value.

    Raises
    ------
    SimplificationDisagrees
        When they are disjoint: then one of them is not an enclosure of the
        same function, i.e. a symbolic rewriting was wrong, and nothing may
        be concluded from either.
    """
    if _is_bad(a):
        return b
    if _is_bad(b):
        return a
    lo, hi = max(_lo(a), _lo(b)), min(_hi(a), _hi(b))
    if lo > hi:
        raise SimplificationDisagrees(
            f"simplification disagrees: enclosures [{mp.nstr(_lo(a), 8)}, {mp.nstr(_hi(a), 8)}] "
            f"and [{mp.nstr(_lo(b), 8)}, {mp.nstr(_hi(b), 8)}] of one value are disjoint")
    return _make(lo, hi)


def _safe(f: Callable, env):
    try:
        out = f(env)
    except SimplificationDisagrees:
        raise
    except (ArithmeticError, ValueError, TypeError):
        return _entire()
    return _entire() if _is_bad(out) else out


def time_interval(s):
    """Map an interval of ``s`` in ``[0, 1]`` to the interval of ``t = s / (1 - s)``.

    Parameters
    ----------
    s : mpmath.iv.mpf
        An interval inside ``[0, 1]``.

    Returns
    -------
    mpmath.iv.mpf
        ``[s0 / (1 - s0), s1 / (1 - s1)]`` rounded outward; the upper end is
        ``+inf`` when ``s1 = 1``.

    Examples
    --------
    >>> time_interval(iv.mpf([0.5, 1]))
    mpi('1.0', '+inf')
    """
    lo, hi = _lo(s), _hi(s)
    if lo < 0 or hi > 1:
        raise ValueError("compactified time must lie in [0, 1]")
    if lo >= 1:
        return _make(mp.inf, mp.inf)
    one = iv.mpf(1)
    pl = _make(lo, lo)
    tl = _lo(pl / (one - pl))
    if hi >= 1:
        th = mp.inf
    else:
        ph = _make(hi, hi)
        th = _hi(ph / (one - ph))
    return _make(max(tl, mp.mpf(0)), th)


class _Dual:
    """An expression enclosed in ``t`` and in ``s`` on the same box; the enclosures intersected.

    ``expr`` is the form to enclose (possibly simplified symbolically);
    ``raw``, when given, is the same function as the spec wrote it (before any
    symbolic rewriting): it is enclosed in ``t`` as well, so on every box
    where it is finite a wrong rewriting shows as disjoint enclosures
    (:class:`SimplificationDisagrees`), and the intersection never relies on
    the rewriting there. Only where the raw form's enclosure is unbounded
    (the tail ``t -> inf`` of a ``0 * inf`` product) does the verified
    simplified form alone decide.
    """

    def __init__(self, expr: sp.Expr, others: Sequence[sp.Symbol],
                 raw: sp.Expr | None = None) -> None:
        expr = sp.sympify(expr)
        raw = None if raw is None else sp.sympify(raw)
        self.has_time = TIME in expr.free_symbols or (raw is not None
                                                      and TIME in raw.free_symbols)
        self.t_forms: list[Callable] = []
        self.s_form = None
        errors = []
        for e in ([expr] if raw is None or raw == expr else [raw, expr]):
            try:
                self.t_forms.append(compile_interval(e, (*others, TIME)))
            except IntervalUnsupported as exc:
                errors.append(str(exc))
        if TIME in expr.free_symbols:
            try:
                self.s_form = compile_interval(compactify(expr), (*others, COMPACT_TIME))
            except IntervalUnsupported as exc:
                errors.append(str(exc))
        if not self.t_forms and self.s_form is None:
            raise IntervalUnsupported("; ".join(errors))

    @property
    def t_form(self):
        """The first compiled ``t``-form (None when there is none)."""
        return self.t_forms[0] if self.t_forms else None

    def __call__(self, env):
        out = None
        if self.t_forms:
            env_t = [*env[:-1], time_interval(env[-1])] if self.has_time else env
            for form in self.t_forms:
                val = _safe(form, env_t)
                out = val if out is None else _meet(out, val)
        if self.s_form is not None:
            val = _safe(self.s_form, env)
            out = val if out is None else _meet(out, val)
        return out


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class AllTimeBound:
    """Assumption 1 on a ball for every follower and every ``t >= 0``.

    Attributes
    ----------
    holds : bool or None
        True proved, False refuted at a point (see ``counterexample``),
        None not proved either way (``reason`` says why).
    reason : str
        One sentence: what was proved, refuted or why it is undecided.
    method : str
        How (:data:`ASSUMPTION1_METHOD`, or a trivial case).
    radius : float
        The ball radius ``r`` (the box ``x*_i(t) +- r`` was checked).
    evaluations : int
        Interval evaluations used.
    counterexample : dict or None
        ``robot`` (spec id), ``t``, ``x`` (position), ``psi_norm``,
        ``psitilde`` at a point where ``||psi|| > psitilde``.
    ratio_bound : float
        When proved: a rigorous upper bound of ``sup ||psi_i|| / psitilde``
        over every follower, box and time, from one enclosure per group
        (below 1 is a margin; ``nan`` without the ratio form). When refuted:
        ``||psi|| / psitilde`` at the counterexample.
    settings : dict
        Budgets, precision, groups, per-follower details.
    """

    holds: bool | None
    reason: str
    method: str
    radius: float
    evaluations: int = 0
    counterexample: dict[str, Any] | None = None
    ratio_bound: float = float("nan")
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the result as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"holds": self.holds, "reason": self.reason, "method": self.method,
                "radius": self.radius, "evaluations": self.evaluations,
                "counterexample": None if self.counterexample is None
                else dict(self.counterexample),
                "ratio_bound": self.ratio_bound, "settings": dict(self.settings)}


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


# --------------------------------------------------------------------------- helpers


def _t_of(s: float) -> float:
    return math.inf if s >= 1 else s / (1.0 - s)


def _point_float(expr: sp.Expr, t: float) -> float:
    """The float nearest the midpoint of an interval enclosure of ``expr(t)`` (else evalf)."""
    try:
        val = compile_interval(sp.sympify(expr), [TIME])([iv.mpf(t)])
        return float((_lo(val) + _hi(val)) / 2)
    except (IntervalUnsupported, ArithmeticError, TypeError, ValueError):
        return _numeric(expr, {TIME: t})


#: Seconds a figure printed with a refutation may take (sympy evalf at a point).
_FIGURE_BUDGET_S = 2.0


def _numeric(expr: sp.Expr, values: dict) -> float:
    """Float value of an expression at a point (sympy evalf, under the budget).

    For the figures printed with a refutation only: the refutation itself is the
    interval enclosure at the point, never this value.
    """
    try:
        # a figure, not a proof step: its own short budget, not the search's deadline
        v = complex(cas_call(lambda: sp.sympify(expr).evalf(30, subs=values),
                             what="sympy.evalf", budget=min(current_budget(), _FIGURE_BUDGET_S),
                             within_search=False))
    except (CasFailure, TypeError, ValueError, ZeroDivisionError):
        return math.nan
    return v.real if v.imag == 0 else math.nan


#: Nodes whose presence makes an argument possibly non-real (a domain restriction).
_DOMAIN_RESTRICTED = (sp.log, sp.asin, sp.acos)


def _sign_by_structure(expr: sp.Expr) -> str | None:
    """``"pos"``, ``"nonneg"`` or None: the sign of ``expr`` for every ``t >= 0``, by structure.

    A small, conservative rule set on the expression tree (our own, not
    sympy's assumptions): positive numbers (decided exactly), ``t >= 0``,
    sums and products of signed terms, ``exp`` and ``cosh`` of real arguments,
    powers of positive bases, even integer powers. Anything else is None. It
    proves what interval bisection cannot: a strict sign on the tail box that
    reaches ``t = inf`` (``1/(t+1) > 0`` for every finite ``t``).
    """
    def real_arg(arg: sp.Expr) -> bool:
        return not arg.has(*_DOMAIN_RESTRICTED) and not any(
            isinstance(p, sp.Pow) and not (p.exp.is_Integer or _sign_by_structure(p.base) == "pos")
            for p in sp.preorder_traversal(arg))

    if expr.is_Rational or isinstance(expr, sp.Float):
        return "pos" if expr > 0 else ("nonneg" if expr == 0 else None)
    if expr in (sp.pi, sp.E):
        return "pos"
    if expr == TIME:
        return "nonneg"
    if isinstance(expr, (sp.Add, sp.Mul)):
        signs = [_sign_by_structure(a) for a in expr.args]
        if any(sg is None for sg in signs):
            return None
        if isinstance(expr, sp.Add):
            return "pos" if "pos" in signs else "nonneg"
        return "pos" if all(sg == "pos" for sg in signs) else "nonneg"
    if isinstance(expr, (sp.exp, sp.cosh)):
        return "pos" if real_arg(expr.args[0]) else None
    if isinstance(expr, sp.Pow):
        base, ex = expr.args
        b = _sign_by_structure(base)
        if b == "pos" and real_arg(ex):
            return "pos"
        if ex.is_Integer and ex > 0 and (b == "nonneg" or (int(ex) % 2 == 0
                                                          and real_arg(base))):
            return "nonneg"
        return None
    return None


def _bound_sign(bound: sp.Expr, max_evaluations: int) -> dict[str, Any]:
    """Prove ``psitilde(t) > 0`` (else ``>= 0``) for every ``t >= 0``; or refute at a point.

    By :func:`_sign_by_structure` first, else by interval bisection of
    compactified time (sympy's assumptions, ``is_positive``, are not a
    checked proof step and are not used).
    """
    structural = _sign_by_structure(sp.sympify(bound))
    if structural == "pos":
        return {"positive": True, "nonnegative": True,
                "how": "sign rules on the expression tree (t >= 0)"}
    try:
        dual = _Dual(bound, ())
    except IntervalUnsupported as exc:
        return {"positive": None, "nonnegative": None, "how": f"not enclosable ({exc})"}
    evals = 0
    stack = [(0.0, 1.0)]
    positive, nonneg = True, True
    while stack:
        a, c1 = stack.pop()
        v = dual([iv.mpf([a, c1])])
        evals += 1
        if _lo(v) > 0:
            continue
        mid = 0.5 * (a + c1)
        pv = dual([iv.mpf(mid)])
        evals += 1
        if _hi(pv) < 0:
            return {"positive": False, "nonnegative": False, "negative_at": _t_of(mid),
                    "how": ALLTIME_METHOD, "evaluations": evals}
        if _lo(v) >= 0:
            positive = None
            continue
        if evals >= max_evaluations or not a < mid < c1 or out_of_search_time():
            positive, nonneg = None, None
            continue
        stack.extend([(a, mid), (mid, c1)])
    return {"positive": positive, "nonnegative": nonneg, "how": ALLTIME_METHOD,
            "evaluations": evals}


def _group_followers(dynamics) -> dict[tuple, list[int]]:
    groups: dict[tuple, list[int]] = {}
    for k, row in enumerate(dynamics):
        groups.setdefault(tuple(sp.sympify(e) for e in row), []).append(k)
    return groups


def _id_value(v) -> sp.Expr:
    """A robot id as an exact sympy number (an int stays exact at any size, never a float)."""
    if isinstance(v, (int, np.integer, sp.Integer)) and not isinstance(v, bool):
        return sp.Integer(int(v))
    q = Fraction(float(v))
    return sp.Integer(q.numerator) if q.denominator == 1 else sp.Rational(q.numerator,
                                                                             q.denominator)


#: Nodes whose expressions get no derivative-based refinement (a jump or a kink: the
#: atan2 branch cut, sign, Abs, Min, Max); everything else the interval evaluator
#: compiles is real-analytic wherever it is defined.
_NOT_SMOOTH = (sp.atan2, sp.sign, sp.Abs, sp.Min, sp.Max)


class _SquareSum:
    """``F = const + sum_k c_k f_k^2`` on boxes ``[others..., s]``, with a derivative refinement.

    Each ``f_k`` is a :class:`_Dual` (its simplified form, the form as written
    beside it). :meth:`__call__` is the plain enclosure. :meth:`upper` sharpens
    the upper end with first derivatives (``dF/dz = sum_k 2 c_k f_k df_k/dz``,
    sympy's derivative of each ``f_k`` compiled once, lazily, to the same
    interval evaluator, its own simplification checked like every other; each
    ``d(f_k^2)/dz`` is enclosed both as ``2 f_k df_k/dz`` and as one simplified
    expression, and the two intersected):

    * monotonicity: where the enclosure of ``dF/dz`` over the whole box has
      one sign, ``sup F`` is attained on the face ``z = lo`` (decreasing) or
      ``z = hi`` (increasing); every such coordinate is fixed at its face
      (the tail's face ``s = 1`` is never used: it is a limit, not a point);
    * mean value on what is left: ``F(x) in F(c) + sum_z dF/dz(box) (x_z - c_z)``
      (``dF/ds = dF/dt (1 + t)^2``), coordinates without a derivative kept as
      intervals in ``F(c)``.

    Both are valid because every ``f_k`` is free of the nodes in
    :data:`_NOT_SMOOTH`, hence real-analytic where defined; where it is not
    defined or has a pole on the box the enclosures are unbounded and the
    refinement returns nothing better. ``widths`` (``|dF/dz| * width``) tell
    the branch and bound which coordinate contributes most.
    """

    def __init__(self, parts: Sequence[tuple[int, sp.Expr, sp.Expr | None]], const: int,
                 others: Sequence[sp.Symbol]) -> None:
        self.others = tuple(others)
        self.coords = (*self.others, TIME)
        self.const = const
        self.exprs = [(c, sp.sympify(e)) for c, e, _ in parts]
        self.parts = [(c, _Dual(e, self.others, raw)) for c, e, raw in parts]
        self.smooth = not any(sp.sympify(e).has(*_NOT_SMOOTH) for _, e, _ in parts)
        self._grads: dict[int, list] | None = None
        self.contributions: list[float] | None = None

    def __call__(self, env):
        acc = iv.mpf(self.const)
        for c, f in self.parts:
            sq = f(env) ** 2
            acc = acc + sq if c > 0 else acc - sq
        return acc

    def _gradients(self) -> dict[int, list]:
        if self._grads is None:
            grads: dict[int, list] = {}
            if self.smooth:
                for j, sym in enumerate(self.coords):
                    row = []
                    for c, e in self.exprs:
                        if sym not in e.free_symbols:
                            row.append(None)
                            continue
                        # d f/dz (for 2 f df/dz) and d (f^2)/dz, simplified as one
                        # expression (no dependency between f and df/dz: a sign shows)
                        d, dsq = _derivative(e, sym), _derivative(e**2, sym)
                        if d is None or dsq is None:
                            row = None
                            break
                        try:
                            row.append((_Dual(_simplified(d), self.others, raw=d),
                                        _Dual(_simplified(dsq), self.others, raw=dsq)))
                        except IntervalUnsupported:
                            row = None
                            break
                    if row is not None and any(r is not None for r in row):
                        grads[j] = row
            self._grads = grads
        return self._grads

    def upper(self, env):
        """A sharper rigorous upper end of ``F`` on the box ``env`` (``+inf`` if none)."""
        self.contributions = None
        grads = self._gradients()
        if not grads:
            return mp.inf
        vals = [f(env) for _, f in self.parts]
        last = len(env) - 1
        dF: dict[int, Any] = {}
        for j, row in grads.items():
            if not _hi(env[j]) > _lo(env[j]):
                continue
            g = iv.mpf(0)
            for (c, _), fk, pair in zip(self.parts, vals, row):
                if pair is not None:
                    term = _meet(2 * fk * _safe(pair[0], env), _safe(pair[1], env))
                    g = g + term if c > 0 else g - term
            if not _is_bad(g):
                dF[j] = g
        reduced = list(env)
        fixed = set()
        for j, g in dF.items():
            if _hi(g) <= 0:
                reduced[j] = _make(_lo(env[j]), _lo(env[j]))
                fixed.add(j)
            elif _lo(g) >= 0 and (j != last or _hi(env[j]) < 1):
                reduced[j] = _make(_hi(env[j]), _hi(env[j]))
                fixed.add(j)
        best = mp.inf
        if fixed:
            best = min(best, _hi(_safe(self, reduced)))
        slopes = {}
        for j, g in dF.items():
            if j in fixed:
                continue
            if j == last:
                tt = time_interval(env[j])
                g = g * (1 + tt) ** 2
            if mp.isfinite(_lo(g)) and mp.isfinite(_hi(g)):
                slopes[j] = g
        if slopes:
            centre = list(reduced)
            for j in slopes:
                m = (_lo(env[j]) + _hi(env[j])) / 2
                centre[j] = _make(m, m)
            mv = _safe(self, centre)
            for j, g in slopes.items():
                mv = mv + g * (reduced[j] - centre[j])
            if not _is_bad(mv):
                best = min(best, _hi(mv))
        widths = [0.0] * len(env)
        for j, g in slopes.items():
            mag = max(abs(_lo(g)), abs(_hi(g))) * (_hi(env[j]) - _lo(env[j]))
            widths[j] = float(mag)
        used = set().union(*(e.free_symbols for _, e in self.exprs)) if self.exprs else set()
        for j, sym in enumerate(self.coords[:len(env)]):
            if sym in used and j not in slopes and j not in fixed:
                widths[j] = math.inf  # unknown: the branch and bound tries every coordinate
        self.contributions = widths
        return best


class _Problem:
    """Compiled form of one follower group (psi with or without the id symbol).

    With ``psitilde > 0`` proved, the form is ``sum_k (psi_k / psitilde)^2 - 1``
    with the ratios simplified symbolically (common factors cancel, and a
    ratio free of ``t`` is never bisected in time; the ratio as written is
    enclosed beside it); else ``||psi||^2 - psitilde^2``. The box is
    ``[(i), x1 .. xp, (parameters), s]``. The branch and bound sharpens the
    upper end with :meth:`_SquareSum.upper` (monotonicity, mean value).
    """

    def __init__(self, exprs: Sequence[sp.Expr], bound: sp.Expr, p: int, with_id: bool,
                 ratio: bool, params: Sequence[sp.Symbol] = ()) -> None:
        xs = position_symbols(p)
        self.others = ((ROBOT_ID,) if with_id else ()) + xs + tuple(params)
        self.bound = _Dual(bound, self.others)
        self.ratios = self.comps = None
        exprs = [sp.sympify(e) for e in exprs]
        if ratio:
            raws = [sp.Mul(e, sp.Pow(bound, -1)) for e in exprs]
            rexprs = [_simplified(r) for r in raws]
            self.ratios = _SquareSum([(1, r, raw) for r, raw in zip(rexprs, raws) if r != 0],
                                     -1, self.others)
            free = set().union(*(r.free_symbols for r in rexprs))
            form = self.ratios
        else:
            self.comps = _SquareSum([*((1, e, None) for e in exprs if e != 0),
                                     (-1, sp.sympify(bound), None)], 0, self.others)
            free = set().union(*(e.free_symbols for e in exprs)) | sp.sympify(bound).free_symbols
            form = self.comps
        depends = (*(s in free for s in self.others), TIME in free)
        self.forms = _Forms(diff=form, ratio=None, bound=self.bound, depends=depends,
                            refine=form.upper)

    def _diff(self, env):
        return self.comps(env)

    def _ratio(self, env):
        return self.ratios(env)


def _box_around(centres: np.ndarray, radius: float) -> np.ndarray:
    """Per follower and coordinate ``[c_lo - r, c_hi + r]`` rounded outward (infinite ends kept)."""
    out = np.empty(centres.shape[:2] + (2,))
    r = Fraction(radius)
    for i in range(centres.shape[0]):
        for k in range(centres.shape[1]):
            lo, hi = float(centres[i, k, 0]), float(centres[i, k, 1])
            out[i, k, 0] = lo if math.isinf(lo) else float_down(Fraction(lo) - r)
            out[i, k, 1] = hi if math.isinf(hi) else float_up(Fraction(hi) + r)
    return out


# --------------------------------------------------------------------------- Assumption 1


@_timed
def verify_psi_bound_all_time(
    dynamics: Sequence[Sequence[sp.Expr]],
    bound: sp.Expr,
    centres: np.ndarray,
    radius: float,
    *,
    ids: Sequence[float] | None = None,
    labels: Sequence[Any] | None = None,
    displacement: Sequence[sp.Expr] | None = (),
    parameters: Mapping[sp.Symbol, tuple[float, float]] | None = None,
    max_evaluations: int | None = None,
    enclose_displacement: Callable[[float, float], Sequence[tuple[float, float]]] | None = None,
    s_range: tuple[float, float] = (0.0, 1.0),
) -> AllTimeBound:
    """Prove Assumption 1 on the ball of radius ``r`` around every ``x*_i(t)``, for all ``t >= 0``.

    For every follower ``i``, every ``x`` with ``||x - x*_i(t)|| <= r`` and
    every ``t >= 0``: ``||psi_i(x, t)|| <= psitilde(t)``. The ball is
    enclosed by the box ``x*_i(t) +- r``; time is compactified
    (``s = t / (1 + t)``). First ``psitilde > 0`` (or ``>= 0``) is proved
    for all ``t >= 0`` (sympy's assumptions, else interval bisection of
    ``s in [0, 1]``). Followers with the same expression (``psi`` may keep
    the robot id ``i``, whose values are ``ids``) are checked together on
    the hull of their boxes with ``i`` as an interval; only if that is not
    proved is each follower checked on its own box (a counterexample is
    then a real follower's).

    Parameters
    ----------
    dynamics : sequence of sequence of sympy.Expr
        ``psi_i`` per follower (``p`` components in ``t``, ``x1..xp`` and
        possibly ``i``).
    bound : sympy.Expr
        ``psitilde(t)``.
    centres : ndarray, shape (n_f, p) or (n_f, p, 2)
        ``x*_i(0)`` per follower, or a rigorous enclosure ``[lo, hi]`` of it.
    radius : float
        The ball radius ``r >= 0``.
    ids : sequence of float, optional
        The value of ``i`` per follower (needed when an expression has ``i``).
    labels : sequence, optional
        Robot ids for the report (default ``0 .. n_f-1``).
    displacement : sequence of sympy.Expr or None
        ``d(t)`` with ``x*_i(t) = x*_i(0) + d(t)`` (moving leaders); ``()``
        for fixed leaders; None when no closed form exists (then nothing can
        be proved: ``holds=None``, unless ``enclose_displacement`` is given).
    parameters : mapping of sympy.Symbol to (lo, hi), optional
        Dynamics parameters left symbolic in ``dynamics``, each with its
        declared range: the bound is then proved for every parameter value in
        the box (rounded outward by one ulp, so a decimal endpoint is inside)
        as extra interval coordinates; a counterexample names the parameter
        values (``counterexample["parameters"]``).
    max_evaluations : int, optional
        Budget of box evaluations per group (and per follower in the fallback);
        default :func:`current_proof_budget` (the :func:`proof_budget` context,
        else :data:`bearingcert.tolerances.PROOF_MAX_EVALUATIONS`). The check
        stops after ``max(200000, 50 * max_evaluations)`` in all.
    enclose_displacement : callable, optional
        Used when ``displacement`` is None: ``enclose(t_lo, t_hi) -> [(lo, hi), ...]``, a
        rigorous enclosure of ``d(t)`` on a time box (validated quadrature,
        :func:`bearingcert.proofs.quadrature.leader_displacement_enclosure`); the check then
        runs slab by slab in time (:func:`bearingcert.proofs.quadrature.verify_on_time_slabs`).
    s_range : tuple of float
        The compactified times ``s = t / (1 + t)`` checked (default ``(0, 1)``: all ``t >= 0``).

    Returns
    -------
    AllTimeBound

    Examples
    --------
    >>> from bearingcert.spec.expressions import TIME as t, ROBOT_ID as i
    >>> x1, x2 = position_symbols(2)
    >>> psi = [(sp.sin(i * x1) / (2 * (t + 1)), sp.sin(i * x2) / (2 * (t + 1)))] * 2
    >>> centres = np.array([[1.0, 1.0], [0.0, 1.0]])
    >>> res = verify_psi_bound_all_time(psi, 1 / (t + 1), centres, 0.5, ids=[3, 4])
    >>> res.holds, res.ratio_bound < 1
    (True, True)
    >>> bad = verify_psi_bound_all_time([(sp.exp(t) / 1000, sp.Integer(0))], sp.Integer(1),
    ...                                 np.zeros((1, 2)), 1.0)
    >>> bad.holds, 6.9 < bad.counterexample["t"] < 20
    (False, True)
    >>> k = sp.Symbol("k", real=True)
    >>> cls = [(k * sp.sin(x1) / (t + 1), sp.Integer(0))]
    >>> verify_psi_bound_all_time(cls, 1 / (t + 1), np.zeros((1, 2)), 1.0,
    ...                           parameters={k: (0.1, 0.9)}).holds
    True
    >>> wide = verify_psi_bound_all_time(cls, 1 / (t + 1), np.zeros((1, 2)), 1.0,
    ...                                  parameters={k: (0.1, 2.0)})
    >>> wide.holds, wide.counterexample["parameters"]["k"] > 1
    (False, True)
    """
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a finite number >= 0, got {radius}")
    radius = float(radius)
    if max_evaluations is None:
        max_evaluations = current_proof_budget()
    total_budget = max(_TOTAL_MAX_EVALUATIONS, _TOTAL_PER_BUDGET * int(max_evaluations))
    arr = np.asarray(centres, dtype=float)
    if arr.ndim == 2:
        arr = np.stack([arr, arr], axis=-1)
    if arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[0] != len(dynamics):
        raise ValueError(f"centres must have shape (n_f, p) or (n_f, p, 2) for "
                         f"{len(dynamics)} followers, got {np.shape(centres)}")
    n_f, p = arr.shape[0], arr.shape[1]
    labels = list(labels) if labels is not None else list(range(n_f))
    bound = sp.sympify(bound)
    params = tuple(parameters or {})
    pbox = []
    for sym in params:
        lo, hi = (float(v) for v in parameters[sym])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"parameter {sym}: range must be finite with lo <= hi, got "
                             f"[{lo}, {hi}]")
        pbox.append((float(np.nextafter(lo, -np.inf)), float(np.nextafter(hi, np.inf))))
    settings: dict[str, Any] = {"max_evaluations": int(max_evaluations),
                                "total_max_evaluations": int(total_budget),
                                "precision_bits": int(iv.prec), "followers": n_f,
                                "box": "x*_i(t) +- r per coordinate (contains the ball)"}
    if params:
        settings["parameters"] = {str(sym): list(b) for sym, b in zip(params, pbox)}

    def result(holds, reason, method=ASSUMPTION1_METHOD, evals=0, cex=None, ratio_bound=math.nan,
               **extra) -> AllTimeBound:
        return AllTimeBound(holds, reason, method, radius, int(evals), cex, float(ratio_bound),
                            {**settings, **extra})

    if displacement is None and enclose_displacement is not None:
        from bearingcert.proofs.quadrature import verify_on_time_slabs

        return verify_on_time_slabs(dynamics, bound, arr, radius, enclose_displacement,
                                    s_range=s_range, ids=ids, labels=labels,
                                    parameters=parameters, max_evaluations=max_evaluations)
    if displacement is None:
        return result(None, "the leaders' displacement d(t) = integral of v has no closed form, "
                            "so the moving ball x*_i(t) +- r cannot be enclosed for all t")
    try:
        sign = _bound_sign(bound, _SIGN_MAX_EVALUATIONS)
    except SimplificationDisagrees as exc:
        return result(None, f"not proven (the sign of psitilde): {exc}")
    settings["bound_sign"] = dict(sign)
    evals = int(sign.get("evaluations", 0))
    if sign["nonnegative"] is False:
        tneg = sign["negative_at"]
        return result(False, f"psitilde < 0 at t = {tneg:.6g}", evals=evals,
                      cex={"robot": None, "t": tneg, "x": None, "psi_norm": None,
                           "psitilde": _numeric(bound, {TIME: tneg})}, ratio_bound=math.inf)
    if all(e == 0 for row in dynamics for e in row):
        if sign["nonnegative"]:
            return result(True, "psi = 0 and psitilde >= 0 for all t >= 0",
                          method=f"trivial (psi = 0; psitilde >= 0 by {sign['how']})",
                          evals=evals, ratio_bound=0.0)
        return result(None, "psi = 0 but psitilde >= 0 for all t >= 0 is not proved",
                      evals=evals)
    if sign["nonnegative"] is not True:
        return result(None, "psitilde >= 0 for all t >= 0 is not proved (needed to compare "
                            "||psi||^2 with psitilde^2)", evals=evals)
    ratio = sign["positive"] is True

    xs = position_symbols(p)
    shift = {x: x + d for x, d in zip(xs, displacement)} if displacement else {}
    boxes = _box_around(arr, radius)
    groups = _group_followers(dynamics)
    verdicts: dict[int, dict[str, Any]] = {}
    group_log = []
    total = evals
    for exprs, members in groups.items():
        moved = tuple(sp.sympify(e).subs(shift, simultaneous=True) if shift else sp.sympify(e)
                      for e in exprs)
        with_id = any(ROBOT_ID in e.free_symbols for e in moved)
        if with_id and ids is None:
            raise ValueError("the dynamics use the robot id i: pass ids")
        if with_id and len(members) > 1:
            # the group at once: i as an interval over the hull of the boxes (a proof there
            # covers every member; a refutation there may be at no member, so it is not used)
            # the id interval rounded outward (an id above 2^53 is not a float)
            idv = [float(float_down(Fraction(int(ids[k])))) for k in members] \
                + [float(float_up(Fraction(int(ids[k])))) for k in members]
            hull = [(float(boxes[members, j, 0].min()), float(boxes[members, j, 1].max()))
                    for j in range(p)]
            try:
                prob = _Problem(moved, bound, p, True, ratio, params)
            except IntervalUnsupported as exc:
                for k in members:
                    verdicts[k] = {"holds": None, "reason": f"not enclosable ({exc})"}
                continue
            gbox = [(min(idv), max(idv)), *hull, *pbox, tuple(s_range)]
            try:
                res = _branch_and_bound(prob.forms, gbox, max_evaluations,
                                        _norm_minus_bound(moved, bound, p, True, params),
                                        open_above=1.0)
            except SimplificationDisagrees as exc:
                return result(None, f"not proven: {exc}", evals=total + prob.forms.evaluations)
            total += prob.forms.evaluations
            group_log.append({"members": len(members), "robot_id_interval": True,
                              "holds": res["holds"], "evaluations": res["evaluations"]})
            if res["holds"] is True:
                rb = _ratio_upper(prob, gbox)
                for k in members:
                    verdicts[k] = {"holds": True, "ratio_bound": rb}
                continue
        # each follower on its own box, with i fixed (a counterexample is then a real one);
        # identical expressions without i share the compiled forms
        shared = None
        for k in members:
            if total >= total_budget:
                verdicts[k] = {"holds": None, "reason": "the total evaluation budget "
                                                        f"({total_budget}) ran out"}
                continue
            if out_of_search_time():
                verdicts[k] = {"holds": None, "reason": "the search time budget ran out"}
                continue
            own = tuple(e.subs(ROBOT_ID, _id_value(ids[k])) for e in moved) if with_id \
                else moved
            try:
                single = shared if shared is not None else _Problem(own, bound, p, False, ratio,
                                                                    params)
            except IntervalUnsupported as exc:
                verdicts[k] = {"holds": None, "reason": f"not enclosable ({exc})"}
                continue
            if not with_id:
                shared = single
            before = single.forms.evaluations
            kbox = [(float(boxes[k, j, 0]), float(boxes[k, j, 1])) for j in range(p)] \
                + pbox + [tuple(s_range)]
            try:
                res = _branch_and_bound(single.forms, kbox, max_evaluations,
                                        _norm_minus_bound(own, bound, p, False, params),
                                        open_above=1.0)
            except SimplificationDisagrees as exc:
                return result(None, f"not proven: {exc}",
                              evals=total + single.forms.evaluations - before)
            total += single.forms.evaluations - before
            if res["holds"] is not True:
                group_log.append({"members": 1, "robot": labels[k], "holds": res["holds"],
                                  "evaluations": res["evaluations"]})
            else:
                res["ratio_bound"] = _ratio_upper(single, kbox)
            if res["holds"] is None:
                # bisection can starve on one coordinate's midpoint: look for a rigorous
                # counterexample at scattered points before calling it undecided
                try:
                    found = _search_counterexample(single, kbox, _SEARCH_POINTS)
                except SimplificationDisagrees as exc:
                    return result(None, f"not proven: {exc}", evals=total)
                total += found[1]
                if found[0] is not None:
                    res = {**res, "holds": False, "counterexample": found[0]}
            verdicts[k] = {**res, "exprs": own}
            if res["holds"] is False:
                break
        if any(verdicts.get(k, {}).get("holds") is False for k in members):
            break
    settings["groups"] = group_log
    failed = [k for k, v in verdicts.items() if v["holds"] is False]
    if failed:
        k = failed[0]
        v = verdicts[k]
        cx = v["counterexample"]
        t = _t_of(cx[-1])
        rel = [float(c) for c in cx[:p]]
        theta = {sym: float(c) for sym, c in zip(params, cx[p:p + len(params)])}
        d = [_point_float(di, t) for di in displacement] if displacement else [0.0] * p
        pos = [r_ + d_ for r_, d_ in zip(rel, d)]
        subs = {TIME: t, **{x: val for x, val in zip(xs, rel)}, **theta}
        exprs = v["exprs"]
        pn = _report_norm([_numeric(e, subs) for e in exprs])
        pt = _numeric(bound, {TIME: t})
        cex = {"robot": labels[k], "t": t, "x": pos, "psi_norm": pn, "psitilde": pt}
        at_theta = ""
        if theta:
            cex["parameters"] = {str(sym): val for sym, val in theta.items()}
            at_theta = ", " + ", ".join(f"{sym} = {val:.6g}" for sym, val in theta.items())
        return result(False, f"||psi_{labels[k]}|| = {pn:.6g} > psitilde = {pt:.6g} at "
                              f"t = {t:.6g}, x = ({', '.join(f'{c:.6g}' for c in pos)}){at_theta}, "
                              f"within r = {radius:.6g} of its target", evals=total, cex=cex,
                      ratio_bound=pn / pt if pt > 0 else math.inf)
    undecided = [k for k in range(n_f) if verdicts.get(k, {}).get("holds") is not True]
    rbs = [float(v.get("ratio_bound", math.nan)) for v in verdicts.values()]
    worst = max(rbs) if rbs and not any(math.isnan(x) for x in rbs) else math.nan
    if undecided:
        k = undecided[0]
        why = verdicts.get(k, {}).get("reason") or "the evaluation budget ran out"
        return result(None, f"not proved for {len(undecided)} follower(s) (first: "
                            f"{labels[k]}): {why}", evals=total,
                      undecided=[labels[j] for j in undecided])
    where = "with the leaders' displacement d(t)" if displacement else "fixed targets"
    every = "".join(f", every {sym} in [{lo:g}, {hi:g}]" for sym, (lo, hi)
                    in ((sym, parameters[sym]) for sym in params))
    return result(True, f"||psi_i|| <= psitilde proved for all {n_f} followers, all t >= 0"
                        f"{every} and ||x - x*_i(t)|| <= {radius:.6g} ({where})", evals=total,
                  ratio_bound=worst)


#: Where an unbounded box coordinate is sampled for counterexample candidates.
_FINITE_SAMPLE = 1e150


def _search_counterexample(prob: _Problem, box, points: int) -> tuple[list[float] | None, int]:
    """A point of the box where the form's enclosure is positive (a rigorous refutation)."""
    rng = np.random.default_rng(0)  # deterministic: reports must be reproducible
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])
    hi[-1] = min(hi[-1], 1.0 - 2.0**-30)  # s < 1: a finite time
    # candidates only (each is evaluated rigorously): finite points of an unbounded box
    lo, hi = np.clip(lo, -_FINITE_SAMPLE, _FINITE_SAMPLE), np.clip(hi, -_FINITE_SAMPLE, _FINITE_SAMPLE)
    pts = lo + (hi - lo) * rng.random((points, len(box)))
    evals = 0
    for pt in pts:
        evals += 1
        v = _safe(prob.forms.diff, [iv.mpf(float(c)) for c in pt])
        if _lo(v) > 0:
            return [float(c) for c in pt], evals
    return None, evals


def _ratio_upper(prob: _Problem, box) -> float:
    """Upper bound of ``||psi|| / psitilde`` over a box from one ratio enclosure (or nan)."""
    if prob.ratios is None:
        return math.nan
    env = [iv.mpf([a, b]) for a, b in box]
    try:
        h = min(_hi(_safe(prob._ratio, env)), prob.ratios.upper(env))
    except SimplificationDisagrees:
        return math.nan
    if not mp.isfinite(h):
        return math.nan
    top = _hi(iv.mpf(1) + _make(h, h))
    return float_up(_hi(iv.sqrt(_make(mp.mpf(0), max(mp.mpf(0), top)))))


def _report_norm(values: Sequence[float]) -> float:
    """The Euclidean norm of floats for a report (not a proof step): inf or nan, never raises."""
    try:
        return math.hypot(*values)
    except (OverflowError, ValueError):
        return math.nan


def _norm_minus_bound(exprs, bound, p, with_id, params: Sequence[sp.Symbol] = ()
                      ) -> Callable[[Sequence[float]], float]:
    xs = position_symbols(p)

    def value(point: Sequence[float]) -> float:
        t = _t_of(float(point[-1]))
        rest = list(point[:-1])
        subs = {TIME: t}
        if with_id:
            subs[ROBOT_ID] = rest.pop(0)
        subs.update({x: float(v) for x, v in zip((*xs, *params), rest)})
        return _report_norm([_numeric(e, subs) for e in exprs]) - _numeric(bound, subs)

    return value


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
    >>> from bearingcert.spec.expressions import TIME as t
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
    evals = 0

    def item(a: float, b: float) -> tuple:
        nonlocal evals
        evals += 2
        env = [iv.mpf([a, b])]
        up = min(_hi(f(env)), f.upper(env))  # plain, and monotone / mean-value forms
        key = -float(up) if mp.isfinite(up) else -math.inf
        return (key, a, b, up)

    def lower_at(c: float):
        nonlocal evals
        evals += 1
        v = f([iv.mpf(c)])
        return _lo(v) if mp.isfinite(_lo(v)) else mp.mpf(0)

    lower = max(lower_at(0.0), mp.mpf(0))
    heap = [item(0.0, 1.0)]
    converged = timed_out = False
    while True:
        top = heap[0][3]
        up_norm = float(mp.sqrt(top)) if mp.isfinite(top) else math.inf
        lo_norm = float(mp.sqrt(lower))
        if up_norm - lo_norm <= rtol * lo_norm + atol:
            converged = True
            break
        if evals >= max_evaluations:
            break
        if out_of_search_time():
            timed_out = True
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
    >>> from bearingcert.spec.expressions import TIME as t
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
