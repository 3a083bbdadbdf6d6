"""The machinery of the all-time proofs: compactified time, checked rewritings, enclosures.

Time is *compactified*: ``s = t / (1 + t)`` maps ``[0, inf)`` onto ``[0, 1)``, so a
bisection of ``s in [0, 1]`` covers all times with finitely many boxes (the last box
``[s0, 1]`` is the tail ``[t0, inf)``). Every box is enclosed twice and the two
enclosures are intersected:

* in ``t``: the ``s``-interval is mapped to ``[s0/(1-s0), s1/(1-s1)]`` (outward
  rounding; ``+inf`` for ``s1 = 1``) and the expression is evaluated by
  :mod:`mpmath.iv`, which handles infinite endpoints (``sin`` of a tail is
  ``[-1, 1]``, ``1/(t+1)`` is ``[0, 1/(t0+1)]``);
* in ``s``: ``t = s / (1 - s)`` is substituted and the result simplified by sympy,
  so ``(t+1)/(t+2)`` becomes ``1/(2 - s)`` and is enclosed without dependency loss,
  up to and including the limit ``s = 1``.

Every symbolic rewriting is checked (docs/theory.md section 14): ``cancel`` is accepted
only when multiplying out gives 0, and the form as written is enclosed beside the
rewritten one on every box (disjoint enclosures raise :class:`SimplificationDisagrees`).
Here too: the budgets of the searches (:func:`proof_budget`), the sign of
``psitilde``, and the squared-sum forms with their derivative refinements used by
:mod:`bearingcert.proofs.alltime` (Assumption 1) and :mod:`bearingcert.proofs.sups`
(sups and tails).
"""


from collections.abc import Callable, Iterator, Sequence
import contextlib
import contextvars
import functools
import math
from typing import Any

from mpmath import iv, mp
import sympy as sp

from bearingcert.symbolic.expressions import TIME
from bearingcert.symbolic.cas import (
    CasFailure,
    cas_call,
    current_budget,
    out_of_search_time,
    search_time_budget,
)
from bearingcert.symbolic.intervals.arithmetic import (
    IntervalUnsupported,
    _entire,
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
    "SimplificationDisagrees",
    "compactify",
    "time_interval",
    "proof_budget",
    "current_proof_budget",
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
    >>> from bearingcert.symbolic.expressions import TIME as t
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
