"""Assumption 1 for every ``t >= 0`` on an invariant ball.

Assumption 1, ``||psi_i(x, t)|| <= psitilde(t)``, is needed on the ball
``{x : ||x - x*_i(t)|| <= r}`` of every follower for every ``t >= 0``; the ball lies
in the box ``x*_i(t) +- r`` per coordinate, which is what is checked (sound: a proof on
the box covers the ball). With moving leaders ``x*_i(t) = x*_i(0) + d(t)``, ``d`` the
checked closed-form leader displacement, is substituted into ``psi_i`` so the box is
fixed (without one, :mod:`bearingcert.proofs.quadrature` proves it slab by slab).
``psi_i / psitilde`` is simplified symbolically first (the paper's ``1/(t+1)`` factors
cancel; checked, :mod:`bearingcert.proofs.forms`), and a branch and bound on
compactified time decides ``sum_k (psi_k / psitilde)^2 <= 1`` (and
``||psi||^2 <= psitilde^2``). A refutation is rigorous: a point at a finite time where
the enclosure of ``||psi||^2 - psitilde^2`` is positive.
"""


from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
import math
from typing import Any

from mpmath import iv, mp
import numpy as np
import sympy as sp

from bearingcert.proofs.forms import (
    _SEARCH_POINTS,
    _SIGN_MAX_EVALUATIONS,
    _TOTAL_MAX_EVALUATIONS,
    _TOTAL_PER_BUDGET,
    ASSUMPTION1_METHOD,
    SimplificationDisagrees,
    _bound_sign,
    _Dual,
    _numeric,
    _point_float,
    _safe,
    _simplified,
    _SquareSum,
    _t_of,
    _timed,
    current_proof_budget,
)
from bearingcert.rounding import float_down, float_up
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.symbolic.cas import (
    out_of_search_time,
)
from bearingcert.symbolic.intervals.arithmetic import (
    IntervalUnsupported,
    _hi,
    _lo,
    _make,
)
from bearingcert.symbolic.intervals.search import _branch_and_bound, _Forms

__all__ = [
    "AllTimeBound",
    "verify_psi_bound_all_time",
]

# --------------------------------------------------------------------------- problems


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
    >>> from bearingcert.symbolic.expressions import TIME as t, ROBOT_ID as i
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
            try:
                own = tuple(e.subs(ROBOT_ID, _id_value(ids[k])) for e in moved) if with_id \
                    else moved
            except (ValueError, TypeError, ArithmeticError) as exc:
                # sympy evaluates on substitution: max(1, asin(i)) at i = -47 is not a real
                # number ("not comparable"); psi of this follower is not a real function
                verdicts[k] = {"holds": None, "reason": f"psi of follower {labels[k]} cannot be "
                               f"formed with its id ({type(exc).__name__}: {exc})"}
                continue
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
        if not all(math.isfinite(c) for c in pos):
            # the box refutes, but the point it names is not a real position (a leader
            # velocity that is not real, e.g. acos(10)): no claim about a real trajectory
            return result(None, f"not proven: the bound fails at t = {t:.6g} on a box whose "
                                f"position is not a finite real point (x = {pos}; the leaders' "
                                "displacement there is not a real number)", evals=total)
        subs = {TIME: t, **{x: val for x, val in zip(xs, rel)}, **theta}
        exprs = v["exprs"]
        pn = _report_norm([_numeric(e, subs) for e in exprs])
        pt = _numeric(bound, {TIME: t})
        # the point as an exact offset from the moving target (x = x*_i(t) + offset): with a
        # displacement beyond float resolution (leaders at 1e300) the float x alone is not
        # within r of x*_i(t), though the refutation is about that point
        offset = [r_ - 0.5 * (float(arr[k, c, 0]) + float(arr[k, c, 1]))
                  for c, r_ in enumerate(rel)]
        cex = {"robot": labels[k], "t": t, "x": pos, "offset": offset, "psi_norm": pn,
               "psitilde": pt}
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


