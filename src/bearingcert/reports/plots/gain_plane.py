"""Figures of the gain design: the (a, b) plane and the Pareto front."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bearingcert.errors import ArgumentError

from bearingcert.reports.plots.style import (
    _LEADER,
    _PROVEN,
    _is_certificate,
    _legend,
    _log_x,
    _log_y,
    _new_axes,
    _title,
    plot_math,
)

__all__ = [
    "gains",
    "gains_parts",
    "pareto",
    "pareto_front",
]

def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _limits_text(lim: tuple[float, float], name: str) -> str:
    lo, hi = lim
    return f"${name} = {lo:.4g}$" if lo == hi else f"${name} \\in [{lo:.4g}, {hi:.4g}]$"


def gains_parts(report: Any, *, pareto: bool = True) -> dict[str, bool]:
    """What :func:`gains` draws for a gain analysis (its caption says exactly this).

    Parameters
    ----------
    report : GainReport or Certificate
        The gain analysis (a certificate's is used).
    pareto : bool
        The Pareto front is drawn when the design has one.

    Returns
    -------
    dict of bool
        ``shaded`` (the admissible region, non-empty), ``limits`` (the spec's or
        the default gain limits, a box), ``floor`` (the invariant ball's floor on
        ``a``, a vertical line), ``cap`` (the certificate's cap on ``b``),
        ``effort`` (the input limit's line), ``front``, ``recommended`` (a star).
    """
    rep = report.gains if _is_certificate(report) else report
    region = getattr(rep, "region", None)
    rec = rep.to_dict().get("recommended") or {}
    given = None if region is None else region.gain_limits
    floor = region is not None and region.a_floor is not None and given is not None \
        and region.a_limits[0] > given[0][0]
    cap = region is not None and given is not None and region.b_limits[1] < given[1][1]
    effort = region is not None and not bool(region.empty) and region.has_effort_limit
    return {"shaded": region is not None and not bool(region.empty),
            "limits": given is not None, "floor": bool(floor), "cap": bool(cap),
            "effort": bool(effort), "front": bool(pareto and pareto_front(rep)),
            "recommended": bool(_finite(rec.get("a")) and _finite(rec.get("b")))}


def gains(report: Any, ax: Any = None, *, spec_gains: tuple[float, float] | None = None,
          pareto: bool = True, legend: str | None = "outside", title: str | None = None) -> Any:
    """The gain plane ``(a, b)`` (log axes): the paper's kappa hyperbolas and the admissible region.

    The region is shaded where ``region.contains(a, b)`` holds (the gains the
    compensation-free proof certifies, with the margin and limits); each line
    is named for what it is: the spec's gain limits (a box), the invariant
    ball's floor on ``a`` and the certificate's cap on ``b`` where they cut
    into them; the spec's gains are an X, the recommended ones a star, and
    with ``objective="pareto"`` the swept front is drawn
    (:func:`gains_parts` says which of these a report has).

    Parameters
    ----------
    report : GainReport or Certificate
        The gain analysis (a certificate's is used).
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    spec_gains : tuple of float, optional
        The spec's ``(a, b)`` (default: the report's).
    pareto : bool
        Draw the Pareto front when the design has one.
    legend : str or None
        Legend location (default outside the data, to the right), or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    rep = report.gains if _is_certificate(report) else report
    if rep is None:
        raise ArgumentError("gains: no gain analysis to plot")
    d = rep.to_dict()
    region = getattr(rep, "region", None)
    moving = bool(d.get("moving_leaders"))
    a0, b0 = spec_gains if spec_gains is not None else (float(rep.a), float(rep.b))
    k1, k2 = _finite(d.get("kappa1")), _finite(d.get("kappa2"))
    rec = d.get("recommended") or {}
    ra, rb = _finite(rec.get("a")), _finite(rec.get("b"))
    front = [(float(p["a"]), float(p["b"])) for p in pareto_front(rep)] if pareto else []
    a_vals = [v for v in (a0, ra, *(p[0] for p in front)) if v and v > 0]
    b_vals = [v for v in (b0, rb, *(p[1] for p in front)) if v and v > 0]
    for k in (k2 if moving else k1,):
        if k is not None and k > 0:
            a_vals.append(math.sqrt(k))
            b_vals.append(math.sqrt(k))
    parts = gains_parts(rep, pareto=pareto)
    given = None if region is None else region.gain_limits
    if region is not None:
        for (alim, blim) in ((region.a_limits, region.b_limits), given or ((), ())):
            a_vals.extend(float(v) for v in alim if v > 0)
            b_vals.extend(float(v) for v in blim if v > 0)
    if parts["floor"]:
        a_vals.append(float(region.a_floor))
    a_lo, a_hi = min(a_vals) / 4, max(a_vals) * 4
    b_lo, b_hi = min(b_vals) / 4, max(b_vals) * 4
    ax = _new_axes(ax, legend=legend)
    aa = np.geomspace(a_lo, a_hi, 160)
    if parts["shaded"]:
        bb = np.geomspace(b_lo, b_hi, 160)
        A, B = np.meshgrid(aa, bb)
        inside = np.asarray(region.contains(A, B), dtype=float)
        if inside.any():
            ax.contourf(A, B, inside, levels=[0.5, 1.5], colors=[_PROVEN], alpha=0.25)
        threshold = region.threshold
        text = f"a b >= {threshold:.4g}, " if threshold is not None else ""
        ax.plot([], [], lw=8, color=_PROVEN, alpha=0.25,
                label=plot_math(f"admissible (proof): {text}margin {region.margin:g}"))
    if parts["limits"]:
        (alo, ahi), (blo, bhi) = given
        source = "spec" if region.limits_source == "spec" else "default"
        ax.plot([alo, ahi, ahi, alo, alo], [blo, blo, bhi, bhi, blo], ":", color="0.3", lw=1.0,
                label=f"gain limits ({source}): {_limits_text((alo, ahi), 'a')}, "
                      f"{_limits_text((blo, bhi), 'b')}")
    if parts["floor"]:
        lo_b, hi_b = region.b_limits
        ax.plot([region.a_floor] * 2, [lo_b, hi_b], "-", color="#0969da", lw=1.4,
                label=f"invariant ball's floor $a \\geq {region.a_floor:.4g}$ (the proof)")
    if parts["cap"]:
        ax.plot(list(region.a_limits), [region.b_limits[1]] * 2, "-", color="#bf8700", lw=1.4,
                label=f"certificate's cap $b \\leq {region.b_limits[1]:.4g}$")
    if parts["effort"]:
        effort = region.boundary(160).get("effort")
        if effort is not None and len(effort) >= 2:
            ax.plot(effort[:, 0], effort[:, 1], "-.", color="#9467bd", lw=1.0,
                    label=plot_math("input limit u_max"))
    for k, name, style in ((k1, "kappa1 (8)", "-"), (k2, "kappa2 (18)", "--")):
        if k is not None and k > 0:
            applies = (name.startswith("kappa2")) == moving
            ax.plot(aa, k / aa, style, color="k", lw=1.2 if applies else 0.8,
                    alpha=1.0 if applies else 0.5,
                    label=plot_math(f"a b = {name} = {k:.4g}")
                    + ("" if applies else " (does not apply)"))
    if front:
        fa, fb = zip(*front)
        ax.plot(fa, fb, "o-", color="#ff7f0e", ms=3, lw=1.0,
                label="Pareto front (rate vs bound radius)" if moving
                else "Pareto sweep (rate vs b; fixed leaders have no bound)")
    ax.plot([a0], [b0], "X", color=_LEADER, ms=9, label=f"spec gains ({a0:g}, {b0:g})")
    if ra and rb:
        ax.plot([ra], [rb], "*", color="#ff7f0e", ms=13, mec="k", mew=0.5,
                label=f"recommended ({ra:.4g}, {rb:.4g})")
    _log_x(ax)
    _log_y(ax)
    ax.set_xlim(a_lo, a_hi)
    ax.set_ylim(b_lo, b_hi)
    ax.set_xlabel("gain $a$")
    ax.set_ylabel("gain $b$")
    _title(ax, title, "Gains: the (a, b) plane")
    _legend(ax, legend)
    return ax


def pareto_front(report: Any) -> list[dict[str, float]]:
    """The Pareto sweep of a gain design (``objective="pareto"``), point by point.

    Parameters
    ----------
    report : GainReport or Certificate
        The gain analysis (a certificate's is used).

    Returns
    -------
    list of dict
        ``a, b, rate, bound_radius, rate_floor`` per point, in sweep order;
        empty when the design is not a ``pareto`` one or found no point.
    """
    rep = report.gains if _is_certificate(report) else report
    if rep is None:
        return []
    rec = getattr(rep, "recommended", None)
    return [dict(p) for p in (getattr(rec, "pareto", None) or [])
            if all(_finite(p.get(k)) is not None for k in ("a", "b", "rate", "bound_radius"))]


def pareto(report: Any, ax: Any = None, *, legend: str | None = "outside",
           title: str | None = None) -> Any:
    """The Pareto front of a ``pareto`` gain design: the decay rate against what it costs.

    With moving leaders each point of the sweep is drawn at its ultimate-bound
    radius and rate (a faster decay needs a larger ``b``, and the bound grows
    with ``b``); with fixed leaders there is no bound (the error converges to
    0), so the rate is drawn against ``b``. The recommended point (nearest
    the utopia point) is a star.

    Parameters
    ----------
    report : GainReport or Certificate
        A gain analysis with ``objective="pareto"``
        (:func:`bearingcert.gains.analyze.analyze_gains`).
    ax : matplotlib Axes, optional
        The Axes to draw the front on (None: a new figure).
    legend : str or None
        Where the legend goes: ``"outside"`` (right of the front, the
        default), a matplotlib location, or None for none.
    title : str, optional
        The Axes title (default "Gains: the Pareto front").

    Returns
    -------
    matplotlib.axes.Axes
        The front is the line with gid ``"pareto-front"``.

    Raises
    ------
    ArgumentError
        When the report has no front (another objective, or an empty region).
    """
    rep = report.gains if _is_certificate(report) else report
    front = pareto_front(rep)
    if not front:
        status = getattr(getattr(rep, "recommended", None), "status", "no design")
        raise ArgumentError("pareto: the gain design has no Pareto front (use "
                            f"objective='pareto'; design status: {status})")
    moving = bool(getattr(rep, "moving_leaders", False))
    key, xlabel = ("bound_radius", "ultimate-bound radius") if moving else ("b", "gain $b$")
    ax = _new_axes(ax, legend=legend)
    ax.plot([p[key] for p in front], [p["rate"] for p in front], "o-", color="#ff7f0e", ms=3,
            lw=1.0, gid="pareto-front",
            label=f"Pareto front ({len(front)} points): rate vs " + (
                "bound radius" if moving else "b (fixed leaders: no bound)"))
    rec = rep.recommended
    ra, rate = _finite(getattr(rec, "a", None)), _finite(getattr(rec, "rate", None))
    rx = _finite(getattr(rec, "bound_radius" if moving else "b", None))
    if ra is not None and rate is not None and rx is not None:
        ax.plot([rx], [rate], "*", color="#ff7f0e", ms=13, mec="k", mew=0.5,
                label=f"recommended (a, b) = ({ra:.4g}, {float(rec.b):.4g})")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("decay rate")
    _title(ax, title, "Gains: the Pareto front")
    _legend(ax, legend)
    return ax
