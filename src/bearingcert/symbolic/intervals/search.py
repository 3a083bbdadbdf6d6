"""The branch and bound of the interval proofs (one implementation, every caller).

* :func:`_branch_and_bound` — best-first bisection of a box until
  ``||psi||^2 - psitilde^2 <= 0`` (or its ratio form) is proved on every
  piece, or refuted at a point, or the budget runs out: Assumption 1 on a
  finite window (:func:`bearingcert.symbolic.intervals.verify_psi_bound`) and
  for all time on compactified time
  (:func:`bearingcert.proofs.alltime.verify_psi_bound_all_time`);
* :func:`best_first_sup` — best-first bisection of an interval for a rigorous
  upper bound of ``sup ||v||^2``: on a finite window
  (:func:`bearingcert.symbolic.intervals.sup_norm`) and on compactified time
  (:func:`bearingcert.proofs.sups.sup_norm_all_time`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from mpmath import iv, mp

from bearingcert.rounding import float_up
from bearingcert.symbolic.cas import out_of_search_time
from bearingcert.symbolic.intervals.arithmetic import (
    _Evaluator,
    _hi,
    _Interval,
    _lo,
    _make,
    _safe_eval,
)

__all__ = ["SupSearch", "best_first_sup"]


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


@dataclass
class SupSearch:
    """Where a best-first sup search (:func:`best_first_sup`) stopped.

    Attributes
    ----------
    heap : list of tuple
        The remaining pieces ``(key, a, b, upper)``: ``upper`` is a rigorous
        upper end of the function on ``[a, b]``, ``key`` orders the heap
        (largest ``upper`` first).
    lower : mpmath.mpf
        The largest value proved at a point: a lower bound of the sup.
    evaluations : int
        Evaluations counted, those before the search included.
    converged : bool
        True when the tolerance was reached.
    timed_out : bool
        True when the search time budget ran out first.
    """

    heap: list[tuple[float, float, float, Any]]
    lower: Any
    evaluations: int
    converged: bool = False
    timed_out: bool = False

    @property
    def upper(self) -> Any:
        """The largest upper end over the remaining pieces: a rigorous upper bound of the sup."""
        return max(entry[3] for entry in self.heap)


def best_first_sup(
    upper: Callable[[float, float], Any],
    lower_at: Callable[[float], Any],
    a: float,
    b: float,
    lower: Any,
    *,
    rtol: float,
    atol: float,
    max_evaluations: int,
    evaluations: int = 0,
    box_cost: int = 1,
    time_limited: bool = False,
) -> SupSearch:
    """Bisect ``[a, b]`` best first for a rigorous upper bound of ``sup g`` (``g >= 0``).

    The piece with the largest upper end is halved; its midpoint's value
    raises the lower bound. The search stops when ``sqrt(upper) -
    sqrt(lower) <= rtol sqrt(lower) + atol`` (the tolerance is on ``sqrt g``,
    a norm when ``g`` is a squared norm), when ``max_evaluations`` are
    used, when a piece cannot be halved in floating point, or (with
    ``time_limited``) when the search time budget runs out. The bound is
    rigorous wherever it stops (:attr:`SupSearch.upper`), only looser.

    Parameters
    ----------
    upper : callable
        ``upper(lo, hi)``: a rigorous upper end of ``g`` on ``[lo, hi]``
        (an mpmath number; ``inf`` when not bounded).
    lower_at : callable
        ``lower_at(c)``: a rigorous lower end of ``g`` at the point ``c``
        (counted as one evaluation).
    a : float
        The left end of the interval.
    b : float
        The right end.
    lower : mpmath.mpf
        A lower bound of the sup known before the search (values at points).
    rtol : float
        Relative tolerance between the upper and the lower bound of ``sqrt g``.
    atol : float
        Absolute tolerance.
    max_evaluations : int
        Budget of evaluations, ``evaluations`` included.
    evaluations : int
        Evaluations already spent (on ``lower``).
    box_cost : int
        Evaluations counted per call of ``upper``.
    time_limited : bool
        Stop when :func:`bearingcert.symbolic.cas.out_of_search_time` says so.

    Returns
    -------
    SupSearch

    Examples
    --------
    >>> from mpmath import iv
    >>> g = lambda x: x * (2 - x)              # sup on [0, 2] is 1, at x = 1
    >>> up = lambda lo, hi: _hi(g(iv.mpf([lo, hi])))
    >>> at = lambda c: _lo(g(iv.mpf(c)))
    >>> res = best_first_sup(up, at, 0.0, 2.0, at(0.0), rtol=1e-3, atol=0.0,
    ...                      max_evaluations=1000, evaluations=1)
    >>> res.converged, 1 <= res.upper <= 1.002 ** 2, res.lower <= 1
    (True, True, True)
    """
    evals = evaluations

    def item(lo: float, hi: float) -> tuple:
        nonlocal evals
        evals += box_cost
        up = upper(lo, hi)
        key = -float(up) if mp.isfinite(up) else -math.inf
        return (key, lo, hi, up)

    def point(c: float) -> Any:
        nonlocal evals
        evals += 1
        return lower_at(c)

    heap = [item(a, b)]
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
        if time_limited and out_of_search_time():
            timed_out = True
            break
        entry = heapq.heappop(heap)
        lo, hi = entry[1], entry[2]
        c = 0.5 * (lo + hi)
        if not lo < c < hi:
            heapq.heappush(heap, entry)
            break
        lower = max(lower, point(c))
        heapq.heappush(heap, item(lo, c))
        heapq.heappush(heap, item(c, hi))
    return SupSearch(heap, lower, evals, converged, timed_out)
