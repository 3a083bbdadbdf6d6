"""Rigorous enclosures of spec expressions over boxes (interval arithmetic).

The parsed sympy expressions of a spec (:mod:`bearingcert.symbolic.expressions`)
are compiled by an explicit tree walker into closures over
:mod:`mpmath.iv` intervals, whose endpoints are rounded outward, so the
value of an expression on a box is *contained* in the computed interval.
Adaptive bisection (branch and bound) sharpens the enclosures until an
inequality is proved or refuted, or a budget runs out. Expressions the
evaluator cannot enclose make the checks fall back to dense sampling, which
is stated in the result's ``method`` (it is *not* rigorous).

* :mod:`~bearingcert.symbolic.intervals.arithmetic` — the interval table
  (:data:`INTERVAL_OPS`), :func:`compile_interval`, :func:`enclose`, :func:`interval_of`;
* :mod:`~bearingcert.symbolic.intervals.search` — the branch and bound every
  interval proof uses (finite windows here, all time in :mod:`bearingcert.proofs`);
* :mod:`~bearingcert.symbolic.intervals.windows` — on a finite time window:
  :func:`verify_psi_bound` (Assumption 1, ``||psi_i(x, t)|| <= psitilde(t)``)
  and :func:`sup_norm` (a rigorous upper bound of ``sup_t ||v(t)||``).
"""

from bearingcert.symbolic.cas import search_time_budget, search_time_left
from bearingcert.symbolic.intervals.arithmetic import (
    INTERVAL_OPS,
    IntervalUnsupported,
    compile_interval,
    enclose,
    interval_of,
)
from bearingcert.symbolic.intervals.windows import (
    INTERVAL_METHOD,
    SAMPLING_METHOD,
    BoundCheck,
    SupNormBound,
    sup_norm,
    verify_psi_bound,
)

__all__ = [
    "INTERVAL_OPS",
    "BoundCheck",
    "SupNormBound",
    "IntervalUnsupported",
    "compile_interval",
    "enclose",
    "interval_of",
    "verify_psi_bound",
    "sup_norm",
    "search_time_budget",
    "search_time_left",
    "INTERVAL_METHOD",
    "SAMPLING_METHOD",
]
