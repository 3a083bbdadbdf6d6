"""A campaign's statistics: exact binomial intervals, percentiles, levels and worst cases.

Per level (one radius at one gain point, speed factor and parameter point),
the probability of success — convergence for fixed leaders; convergence or
boundedness for moving leaders — with the exact Clopper–Pearson interval
(:func:`clopper_pearson`, scipy's ``binomtest(k, n).proportion_ci(method="exact")``),
and percentiles of the final error, the settling time and the peak input.
The worst cases are every sample whose run contradicts the proof, then per
failure outcome the one that started closest to the target, and the slowest
converged sample.

Per implementation level (the sampled-data runs, pooled over the radii;
:func:`summarize_implementation`): the error floor (percentiles of the
ultimate error), the probabilities of convergence and of convergence or
boundedness with their intervals, the saturation duty cycle and the runs
whose RK4 substeps were too long for ``psi``.

Examples
--------
>>> lo, hi = clopper_pearson(0, 20)
>>> lo, round(hi, 6), round(1 - 0.025 ** (1 / 20), 6)
(0.0, 0.168433, 0.168433)
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from bearingcert.campaigns.result import ImplementationSummary, LevelSummary
from bearingcert.types import CAMPAIGN_OUTCOMES

__all__ = [
    "CONFIDENCE",
    "PERCENTILES",
    "clopper_pearson",
    "percentiles",
    "is_success",
    "summarize_levels",
    "summarize_implementation",
    "select_worst",
]

#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: Percentiles reported (``numpy.percentile``, linear interpolation).
PERCENTILES: tuple[int, ...] = (5, 25, 50, 75, 95)
#: Worst cases listed per kind (and violations at most).
_MAX_VIOLATIONS = 20


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact (Clopper–Pearson) interval of a binomial proportion ``k / n``.

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials (``n = 0`` gives ``(0, 1)``).
    confidence : float
        The confidence level.

    Returns
    -------
    tuple of float
        ``(low, high)``.

    Examples
    --------
    >>> clopper_pearson(10, 10)[1], round(clopper_pearson(10, 10)[0], 6)
    (1.0, 0.691503)
    """
    if n == 0:
        return 0.0, 1.0
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def percentiles(values: Sequence[float | None]) -> dict[str, float | None]:
    """``min``, the :data:`PERCENTILES` and ``max`` of the values that are not None.

    Parameters
    ----------
    values : sequence of float or None
        The values.

    Returns
    -------
    dict
        ``{"n": count, "min": ..., "p5": ..., ..., "max": ...}`` (None without values).

    Examples
    --------
    >>> percentiles([1.0, None, 3.0])["p50"]
    2.0
    """
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    out: dict[str, float | None] = {"n": int(v.size)}
    keys = ["min", *(f"p{q}" for q in PERCENTILES), "max"]
    if not v.size:
        return {**out, **{k: None for k in keys}}
    qs = np.percentile(v, [0, *PERCENTILES, 100])
    return {**out, **{k: float(q) for k, q in zip(keys, qs)}}


def is_success(outcome: str, moving_leaders: bool) -> bool:
    """Success of one sample: converged (fixed leaders), converged or bounded (moving leaders).

    Parameters
    ----------
    outcome : str
        The sample's outcome.
    moving_leaders : bool
        Whether the leaders move (no convergence to zero is expected then).

    Returns
    -------
    bool

    Examples
    --------
    >>> is_success("bounded", False), is_success("bounded", True)
    (False, True)
    """
    return outcome == "converged" or (moving_leaders and outcome == "bounded")


def summarize_levels(plan: Any, records: Sequence[dict[str, Any]]) -> tuple[LevelSummary, ...]:
    """One :class:`~bearingcert.campaigns.result.LevelSummary` per level of the plan.

    Parameters
    ----------
    plan : CampaignPlan
        The plan.
    records : sequence of dict
        Every sample's record.

    Returns
    -------
    tuple of LevelSummary
    """
    by_level: dict[int, list[dict[str, Any]]] = {}
    for rec in records:
        by_level.setdefault(int(rec["level"]), []).append(rec)
    moving = plan.moving_leaders
    out = []
    for lv in plan.levels:
        recs = by_level.get(lv.index, [])
        model = plan.models[lv.model]
        cert = plan.certificates[lv.model]
        n = len(recs)
        outcomes = Counter(r["outcome"] for r in recs)
        success = sum(1 for r in recs if is_success(r["outcome"], moving))
        checks = Counter(r["proof_check"] for r in recs)
        out.append(LevelSummary(
            index=lv.index, model=lv.model, point=model, n=n,
            converged=outcomes.get("converged", 0), success=success,
            p=success / n if n else math.nan, ci=clopper_pearson(success, n),
            outcomes={k: outcomes.get(k, 0) for k in CAMPAIGN_OUTCOMES},
            certified=sum(1 for r in recs if r["certified"]),
            violations=checks.get("violation", 0), unsettled=checks.get("unsettled", 0),
            unverified=checks.get("unverified", 0),
            inside_paper=sum(1 for r in recs if r["inside_paper"]),
            inside_sharpened=sum(1 for r in recs if r["inside_sharpened"]),
            bound_exceeded=sum(1 for r in recs if r["bound_respected"] is False),
            final_error=percentiles([r["final_error"] for r in recs]),
            settling_time=percentiles([r["settling_time"] for r in recs]),
            peak_control=percentiles([r["peak_control"] for r in recs]),
            min_pair_distance=min((r["min_pair_distance"] for r in recs
                                   if r["min_pair_distance"] is not None), default=None),
            ball_limit=cert.limit if cert.holds else None,
            radius_paper=cert.radius_paper, radius_sharpened=cert.radius_sharpened,
            level=lv, ultimate_error=percentiles([r["ultimate_error"] for r in recs])))
    return tuple(out)


def summarize_implementation(plan: Any, records: Sequence[dict[str, Any]],
                             pool_models: bool = False) -> tuple[ImplementationSummary, ...]:
    """One :class:`~bearingcert.campaigns.result.ImplementationSummary` per model and
    implementation level (pooled over the radii); empty without an implementation axis.

    Parameters
    ----------
    plan : CampaignPlan
        The plan.
    records : sequence of dict
        Every sample's record.
    pool_models : bool
        One summary per implementation level, pooled over the gain / speed /
        parameter points too (its ``model`` is -1).

    Returns
    -------
    tuple of ImplementationSummary
    """
    groups: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for rec in records:
        if rec.get("implementation") is not None:
            key = -1 if pool_models else int(rec["model"])
            groups.setdefault((key, int(rec["implementation"])), []).append(rec)
    out = []
    for m in ([-1] if pool_models else [m.index for m in plan.models]):
        for lvl in plan.implementations:
            recs = groups.get((m, lvl.index), [])
            n = len(recs)
            outcomes = Counter(r["outcome"] for r in recs)
            conv = outcomes.get("converged", 0)
            bounded = conv + outcomes.get("bounded", 0)
            # without a saturation the duty cycle has no meaning (n/a, not 0)
            duty = [r["saturation_duty_cycle"] for r in recs
                    if r["saturation_duty_cycle"] is not None] if lvl.saturation is not None \
                else []
            out.append(ImplementationSummary(
                implementation=lvl.index, model=m, period=lvl.period, noise=lvl.noise,
                bias=lvl.bias, delay=lvl.delay, saturation=lvl.saturation, label=lvl.label(),
                n=n, converged=conv, bounded=bounded,
                p_converged=conv / n if n else math.nan, p_bounded=bounded / n if n else math.nan,
                ci_converged=clopper_pearson(conv, n), ci_bounded=clopper_pearson(bounded, n),
                outcomes={k: outcomes.get(k, 0) for k in CAMPAIGN_OUTCOMES},
                certified=sum(1 for r in recs if r["certified"]),
                ultimate_error=percentiles([r["ultimate_error"] for r in recs]),
                final_error=percentiles([r["final_error"] for r in recs]),
                saturation_duty_cycle=float(np.mean(duty)) if duty else None,
                rk4_unstable=sum(1 for r in recs if r["rk4_stable"] is False)))
    return tuple(out)


def select_worst(records: Sequence[dict[str, Any]], moving_leaders: bool,
                 ) -> list[tuple[dict[str, Any], str]]:
    """The worst cases, each with why it is listed.

    Every sample whose run contradicts the proof (``proof_check ==
    "violation"``, up to 20); then, for each failure outcome (collision,
    diverged, inconclusive, and bounded for fixed leaders), the sample of that
    outcome with the smallest ``||e(0)||``; then the converged sample with
    the longest settling time.

    Parameters
    ----------
    records : sequence of dict
        The records, in (level, index) order.
    moving_leaders : bool
        Whether the leaders move.

    Returns
    -------
    list of (dict, str)
    """
    chosen: list[tuple[dict[str, Any], str]] = []
    seen: set[str] = set()

    def add(rec: dict[str, Any], why: str) -> None:
        if rec["id"] not in seen:
            seen.add(rec["id"])
            chosen.append((rec, why))

    for rec in [r for r in records if r["proof_check"] == "violation"][:_MAX_VIOLATIONS]:
        add(rec, "contradicts the proof: " + rec["proof_note"])
    kinds = ["collision", "diverged", "inconclusive"] + ([] if moving_leaders else ["bounded"])
    for kind in kinds:
        group = [r for r in records if r["outcome"] == kind]
        if group:
            rec = min(group, key=lambda r: r["e0"])
            add(rec, f"the {kind} sample closest to the target (||e(0)|| = {rec['e0']:.4g})")
    conv = [r for r in records if r["outcome"] == "converged" and r["settling_time"] is not None]
    if conv:
        rec = max(conv, key=lambda r: r["settling_time"])
        add(rec, f"the slowest converged sample (settling time {rec['settling_time']:.4g})")
    return chosen
