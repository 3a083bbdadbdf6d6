"""Assumption 1 and sup norms on a finite time window, rigorously by intervals.

* :func:`verify_psi_bound` — Assumption 1, ``||psi_i(x, t)|| <= psitilde(t)``
  on boxes for ``t`` in a window, by the branch and bound of
  :mod:`bearingcert.symbolic.intervals.search`;
* :func:`sup_norm` — a rigorous upper bound of ``sup_t ||v(t)||`` on a window.

An expression the interval evaluator cannot enclose makes both fall back to
dense sampling, which is stated in the result's ``method`` (it is *not*
rigorous).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv, mp

from bearingcert.rounding import float_down, float_up
from bearingcert.symbolic.expressions import TIME, position_symbols
from bearingcert.symbolic.cas import out_of_search_time
from bearingcert.symbolic.intervals.arithmetic import (
    IntervalUnsupported,
    _Evaluator,
    _hi,
    _lo,
    _make,
    _safe_eval,
    compile_interval,
)
from bearingcert.symbolic.intervals.search import _branch_and_bound, _Forms, best_first_sup

__all__ = [
    "BoundCheck",
    "SupNormBound",
    "verify_psi_bound",
    "sup_norm",
    "INTERVAL_METHOD",
    "SAMPLING_METHOD",
]

#: Method name of the rigorous checks.
INTERVAL_METHOD = "interval arithmetic (mpmath.iv, outward rounding) with adaptive bisection"
#: Method name of the non-rigorous fallback.
SAMPLING_METHOD = "dense sampling (NOT rigorous: expression not enclosable by interval arithmetic)"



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
    >>> from bearingcert.symbolic.expressions import TIME as t, position_symbols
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
    >>> from bearingcert.symbolic.expressions import TIME as t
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
    def upper(a: float, b: float):
        return _hi(_safe_eval(f, [iv.mpf([a, b])]))

    def lower_at(c: float):
        v = _safe_eval(f, [iv.mpf(c)])
        return _lo(v) if mp.isfinite(_lo(v)) else mp.mpf(0)

    lower = max(lower_at(t0), lower_at(t1), mp.mpf(0))
    res = best_first_sup(upper, lower_at, t0, t1, lower, rtol=rtol, atol=atol,
                         max_evaluations=max_evaluations, evaluations=2)
    evals, converged, lower, top_exact = res.evaluations, res.converged, res.lower, res.upper
    value = float_up(_hi(iv.sqrt(_make(mp.mpf(0), top_exact)))) if mp.isfinite(top_exact) \
        else math.inf
    settings.update({"rtol": rtol, "atol": atol, "max_evaluations": int(max_evaluations),
                     "evaluations": evals, "converged": converged,
                     "lower_bound": float_down(mp.sqrt(lower)),
                     "precision_bits": int(iv.prec)})
    return value, SupNormBound(value, sampled, INTERVAL_METHOD, settings)
