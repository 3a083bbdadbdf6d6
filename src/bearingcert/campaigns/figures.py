"""A campaign's figures, each with its caption (:func:`campaign_figures`).

Matplotlib's object-oriented API, bare :class:`~matplotlib.figure.Figure`
objects rendered by their own canvases, inside
:func:`bearingcert.reports.plots.report_style`: no backend is selected and
the user's ``rcParams`` are untouched:

* the probability of success against ``||e(0)||`` with its Clopper–Pearson
  band, and the certified radii as vertical lines: the compensation-free ball
  (the proof) solid, the corrected-paper and sharpened radii dashed
  (conditional on no sliding) — the picture of how conservative the theorem is;
* for gain sweeps, the ``(a, b)`` plane per radius: the empirical
  probability at every gain point, the paper-style regions' boundaries
  ``a b = kappa(r)`` and the compensation-free one ``a = a_ball(r)``;
* for speed sweeps, the probability against the speed factor;
* for an implementation axis (sampled-data levels), the error floor — the
  ultimate error's median with its 5–95 % spread — against the noise level
  and against the sample period ``h``, and the probabilities of convergence
  and of convergence or boundedness against ``h``, with the continuous law's
  certified radius drawn; a table of the same, and the statement that these
  runs are evidence about the implemented controller, not part of the
  continuous law's certificate;
* histograms of the final error, the settling time and the peak input.

:mod:`~bearingcert.campaigns.report` puts them in ``campaign.html`` and ``campaign.pdf``.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from bearingcert.campaigns.axes import MODEL_AXES
from bearingcert.campaigns.result import IMPLEMENTATION_EVIDENCE
from bearingcert.reports.plots import plot_math, report_style

__all__ = [
    "campaign_figures",
    "figure_convergence",
    "figure_gain_map",
    "figure_speeds",
    "figure_implementation",
    "figure_histograms",
]

_BALL, _PAPER, _SHARP = "#1a7f37", "#d9822b", "#8250df"


def _legend(ax: Any, **kwargs: Any) -> None:
    """A legend when something is labelled (a campaign whose every sample was refused
    draws no labelled artist; matplotlib would warn)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def _success_label(result: Any) -> str:
    return "P(converged or bounded)" if result.plan.moving_leaders else "P(converged)"


def _radius_lines(ax: Any, result: Any) -> None:
    c = result.plan.nominal
    ball_limit = c.ball_limit if c.ball_limit or c.pattern_limit else (c.limit if c.holds else 0)
    if c.holds and ball_limit > 0:
        ax.axvline(ball_limit, color=_BALL, lw=2.0,
                   label=f"compensation-free ball (proof): {ball_limit:.4g}")
    if c.holds and c.pattern_limit > 0:
        ax.axvline(c.pattern_limit, color=_BALL, lw=2.0, ls=":",
                   label=f"sliding-pattern certificate (proof): {c.pattern_limit:.4g}")
    if c.radius_paper > 0:
        ax.axvline(c.radius_paper, color=_PAPER, lw=1.5, ls="--",
                   label=f"corrected paper (conditional on no sliding): {c.radius_paper:.4g}")
    if c.radius_sharpened > 0:
        ax.axvline(c.radius_sharpened, color=_SHARP, lw=1.5, ls="--",
                   label=f"sharpened (conditional on no sliding): {c.radius_sharpened:.4g}")


def _impl_label(plan: Any, index: int | None) -> str:
    return "continuous law" if index is None else plan.implementations[index].label()


def figure_convergence(result: Any) -> Figure:
    """The probability of success against ``||e(0)||``, with its band and the certified radii.

    One curve per gain / speed / parameter point when there are at most six,
    else one curve pooled over them.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from bearingcert.campaigns.stats import clopper_pearson

    fig = Figure(figsize=(7.0, 4.2))
    ax = fig.add_subplot()
    plan = result.plan
    levels = result.levels
    kinds = {(lv.model, lv.implementation) for lv in levels}

    def label_of(lv: Any) -> str:
        if len(kinds) == 1:
            return "campaign"
        if len(kinds) > 6:
            # pooled over the models: one curve per implementation level, or one in all
            return (_impl_label(plan, lv.implementation) if plan.implementations else
                    f"pooled over {len(plan.models)} gain / speed / parameter points")
        m = plan.models[lv.model]
        label = ", ".join(p for axis in MODEL_AXES for p in axis.point_parts(plan, m, True))
        if plan.implementations:
            label = _impl_label(plan, lv.implementation) + (
                f" ({label})" if len(plan.models) > 1 else "")
        return label

    pooled: dict[str, dict[float, list[int]]] = {}
    for lv in levels:
        acc = pooled.setdefault(label_of(lv), {}).setdefault(lv.radius, [0, 0, 0])
        acc[0] += lv.success
        acc[1] += lv.n
        acc[2] += lv.violations
    groups = {label: [(r, s_, n_, v_) for r, (s_, n_, v_) in sorted(by_r.items())]
              for label, by_r in pooled.items()}
    for k, (label, pts) in enumerate(groups.items()):
        pts = sorted(pts)
        r = np.array([p[0] for p in pts])
        n = np.array([p[2] for p in pts])
        s = np.array([p[1] for p in pts])
        p = np.where(n > 0, s / np.maximum(n, 1), np.nan)
        ci = np.array([clopper_pearson(int(a), int(b)) for a, b in zip(s, n)])
        line, = ax.plot(r, p, marker="o", ms=4, label=label)
        ax.fill_between(r, ci[:, 0], ci[:, 1], color=line.get_color(), alpha=0.18, lw=0)
        bad = [q for q in pts if q[3] > 0]
        if bad:
            ax.plot([q[0] for q in bad], [q[1] / q[2] for q in bad], "x", color="#cf222e",
                    ms=10, mew=2.5, label="proof contradicted" if k == 0 else None)
    _radius_lines(ax, result)
    if not plan.nominal.holds:
        ax.text(0.01, 0.02, "no compensation-free certificate: " + textwrap.shorten(
            plan.nominal.reason.removeprefix("no start is certified: "), 90),
            transform=ax.transAxes, fontsize=7, color="#57606a")
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlim(left=0)
    ax.set_xlabel(plot_math("||e(0)|| (initial error of the followers)"))
    ax.set_ylabel(_success_label(result))
    ax.set_title(f"{plan.name}: empirical basin (95 % Clopper-Pearson band) and certified radii")
    _legend(ax, fontsize=7, loc="lower left" if plan.nominal.holds else "center left")
    return fig


def figure_gain_map(result: Any) -> Figure | None:
    """The ``(a, b)`` plane: the empirical probability per gain point and the certified regions.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    matplotlib.figure.Figure or None
        None without a gain sweep.
    """
    if not result.gain_boundaries:
        return None
    panels = result.gain_boundaries
    fig = Figure(figsize=(3.3 * len(panels) + 0.8, 3.6))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    plan = result.plan
    a_all = np.array([m.a for m in plan.models])
    b_all = np.array([m.b for m in plan.models])
    pad_a = 0.06 * (a_all.max() - a_all.min() or a_all.max())
    pad_b = 0.06 * (b_all.max() - b_all.min() or max(b_all.max(), 1.0))
    a_grid = np.linspace(max(a_all.min() - pad_a, 1e-9), a_all.max() + pad_a, 200)
    sc = None
    for ax, panel in zip(axes, panels):
        r = panel["radius"]
        acc: dict[tuple[float, float], list[int]] = {}
        for lv in result.levels:
            if lv.radius == r:
                x = acc.setdefault((lv.a, lv.b), [0, 0])
                x[0] += lv.success
                x[1] += lv.n
        pts = np.array([[a, b, s / n if n else np.nan] for (a, b), (s, n) in acc.items()])
        sc = ax.scatter(pts[:, 0], pts[:, 1], c=pts[:, 2], cmap="viridis", vmin=0, vmax=1,
                        s=40, edgecolors="k", linewidths=0.4)
        for key, colour in (("kappa_paper", _PAPER), ("kappa_sharpened", _SHARP)):
            kappa = panel.get(key)
            if kappa is not None:
                ax.plot(a_grid, kappa / a_grid, ls="--", color=colour, lw=1.3)
        if panel.get("a_ball") is not None:
            ax.axvline(panel["a_ball"], color=_BALL, lw=1.8)
        if all(panel.get(k) is None for k in ("a_ball", "kappa_paper", "kappa_sharpened")):
            ax.text(0.5, 0.97, "no certificate at this radius", ha="center", va="top",
                    transform=ax.transAxes, fontsize=7, color="#57606a",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
        ax.set_xlim(a_grid[0], a_grid[-1])
        ax.set_ylim(max(b_all.min() - pad_b, 0), b_all.max() + pad_b)
        ax.set_title(plot_math(f"||e(0)|| = {r:.3g}"), fontsize=9)
        ax.set_xlabel("a")
    axes[0].set_ylabel("b")
    if sc is not None:
        fig.colorbar(sc, ax=list(axes), label=_success_label(result), shrink=0.85)
    fig.suptitle("Gain plane: empirical probability; certified regions a b > kappa(r) (dashed: "
                 "paper-style, conditional), a > a_ball(r) (solid: proof)", fontsize=8)
    return fig


def figure_speeds(result: Any) -> Figure | None:
    """The probability of success against the leader-speed factor, one curve per radius.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    matplotlib.figure.Figure or None
        None without a speed sweep.
    """
    speeds = sorted({m.speed for m in result.plan.models})
    if len(speeds) < 2:
        return None
    fig = Figure(figsize=(6.0, 3.6))
    ax = fig.add_subplot()
    for r in result.plan.radii:
        acc: dict[float, list[int]] = {}
        for lv in result.levels:
            if lv.radius == r:
                x = acc.setdefault(lv.speed, [0, 0])
                x[0] += lv.success
                x[1] += lv.n
        xs = sorted(acc)
        ax.plot(xs, [acc[s][0] / max(acc[s][1], 1) for s in xs], marker="o", ms=4,
                label=plot_math(f"||e(0)|| = {r:.3g}"))
    ax.set_xlabel("factor on the leaders' velocity")
    ax.set_ylabel(_success_label(result))
    ax.set_ylim(-0.03, 1.03)
    _legend(ax, fontsize=7)
    ax.set_title("Leader speed")
    return fig


def figure_implementation(result: Any) -> Figure | None:
    """The implemented controller: error floor against noise and ``h``, convergence against ``h``.

    Three panels, pooled over the gain / speed / parameter points and the
    radii: the ultimate error (median, bars from the 5th to the 95th
    percentile) against the noise level, one line per sample period and
    other setting; the same against ``h``, one line per noise level and other
    setting; the probabilities of convergence (solid) and of convergence or
    boundedness (dotted) with their 95 % intervals against ``h``. The
    continuous law's certified radius (the compensation-free ball, a proof)
    is drawn as a horizontal line on the error panels: an error floor below
    it keeps the implemented robots where the continuous law's proof holds.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    matplotlib.figure.Figure or None
        None without an implementation axis.
    """
    from bearingcert.campaigns.stats import summarize_implementation

    pooled = summarize_implementation(result.plan, result.records, pool_models=True)
    if not pooled:
        return None
    levels = result.plan.implementations
    fig = Figure(figsize=(11.0, 3.9))
    ax_noise, ax_h, ax_p = fig.subplots(1, 3)
    nominal = result.plan.nominal
    continuous = [r for r in result.records if r.get("implementation") is None]
    cont_floor = [r["ultimate_error"] for r in continuous
                  if r["ultimate_error"] is not None and r["ultimate_error"] > 0]
    for ax, x_key, without, xlabel in ((ax_noise, "noise", "noise", "bearing noise (deg, std)"),
                                       (ax_h, "period", "period", "sample period h (ms)")):
        lines: dict[str, list[Any]] = {}
        for row in pooled:
            lines.setdefault(levels[row.implementation].label(omit=without), []).append(row)
        for label, rows in lines.items():
            rows = sorted((r for r in rows if r.ultimate_error["p50"] is not None),
                          key=lambda r: getattr(r, x_key))
            if not rows:
                continue
            scale = math.degrees(1.0) if x_key == "noise" else 1000.0
            x = np.array([getattr(r, x_key) * scale for r in rows])
            mid = np.array([r.ultimate_error["p50"] for r in rows])
            lo = mid - np.array([r.ultimate_error["p5"] for r in rows])
            hi = np.array([r.ultimate_error["p95"] for r in rows]) - mid
            ax.errorbar(x, mid, yerr=[lo, hi], marker="o", ms=4, capsize=3, label=label)
        if nominal.holds:
            ax.axhline(nominal.limit, color=_BALL, lw=1.6,
                       label=f"certified radius, continuous law (proof): {nominal.limit:.4g}")
        if cont_floor:
            ax.axhline(float(np.median(cont_floor)), color="#57606a", lw=1.2, ls="--",
                       label="continuous law, same starts (median)")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(plot_math("ultimate ||e|| (median, 5-95 %)"))
        _legend(ax, fontsize=6)
    ax_noise.set_title("Error floor against noise", fontsize=9)
    ax_h.set_title("Error floor against h", fontsize=9)
    lines_p: dict[str, list[Any]] = {}
    for row in pooled:
        lines_p.setdefault(levels[row.implementation].label(omit="period"), []).append(row)
    for label, rows in lines_p.items():
        rows = sorted(rows, key=lambda r: r.period)
        x = np.array([r.period * 1000.0 for r in rows])
        n = np.maximum(np.array([r.n for r in rows]), 1)
        for key, ci_key, style in (("converged", "ci_converged", "-"),
                                   ("bounded", "ci_bounded", ":")):
            p = np.array([getattr(r, key) for r in rows]) / n
            ci = np.array([getattr(r, ci_key) for r in rows])
            ax_p.errorbar(x, p, yerr=[p - ci[:, 0], ci[:, 1] - p], ls=style, marker="o", ms=4,
                          capsize=3, label=f"{'P(converged)' if key == 'converged' else 'P(conv. or bounded)'}: {label}")
    if continuous:
        conv = sum(1 for r in continuous if r["outcome"] == "converged") / len(continuous)
        ax_p.axhline(conv, color="#57606a", lw=1.2, ls="--",
                     label=f"P(converged), continuous law: {conv:.3g}")
    ax_p.set_ylim(-0.03, 1.03)
    ax_p.set_xlabel("sample period h (ms)")
    ax_p.set_ylabel("probability (95 % interval)")
    ax_p.set_title("Convergence against h", fontsize=9)
    _legend(ax_p, fontsize=5.5)
    fig.suptitle("Implemented controller (evidence, not part of the continuous law's "
                 "certificate)", fontsize=9)
    fig.tight_layout()
    return fig



def figure_histograms(result: Any) -> Figure:
    """Histograms of the final error, the settling time and the peak input.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9.0, 3.0))
    axes = fig.subplots(1, 3)
    recs = result.records
    final = np.array([r["final_error"] for r in recs if r["final_error"]], dtype=float)
    settle = np.array([r["settling_time"] for r in recs if r["settling_time"] is not None],
                      dtype=float)
    peak = np.array([r["peak_control"] for r in recs if r["peak_control"] is not None],
                    dtype=float)
    for ax, values, title, log in ((axes[0], final, plot_math("final ||e(T)||"), True),
                                   (axes[1], settle, "settling time (s)", False),
                                   (axes[2], peak, plot_math("peak ||u_i||"), False)):
        values = values[np.isfinite(values) & ((values > 0) if log else True)]
        if values.size:
            if log:
                ax.hist(np.log10(values), bins=30, color="#1f77b4")
                ax.set_xlabel(f"$\\log_{{10}}$ {title}")
            else:
                ax.hist(values, bins=30, color="#1f77b4")
                ax.set_xlabel(title)
        else:
            ax.text(0.5, 0.5, "no values", ha="center", transform=ax.transAxes)
            ax.set_xlabel(title)
        ax.set_ylabel("samples")
    fig.tight_layout()
    return fig


def campaign_figures(result: Any) -> dict[str, tuple[Figure, str]]:
    """Every figure of the report with its caption, by key.

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    dict of str to (Figure, str)
    """
    out: dict[str, tuple[Figure, str]] = {}
    with report_style():
        out["convergence"] = (figure_convergence(result), (
            f"{_success_label(result)} per radius with its exact 95 % interval. Solid line: the "
            "radius below which the compensation-free invariant ball proves convergence for all "
            "t (what certify decides); dashed: the paper-style radii, proofs only on time "
            "intervals without sliding. Red crosses: levels where a certified start's run "
            "contradicted the proof."))
        gm = figure_gain_map(result)
        if gm is not None:
            out["gains"] = (gm, "The gain plane at up to four radii: empirical probability per "
                            "gain point (colour); certified regions' boundaries.")
        sp = figure_speeds(result)
        if sp is not None:
            out["speeds"] = (sp, "Probability of success against the factor on v(t).")
        im = figure_implementation(result)
        if im is not None:
            out["implementation"] = (im, (
                "The implemented controller (sampled-data runs, pooled over the radii and the "
                "gain / speed / parameter points): the ultimate error (max ||e|| over the last "
                "10 % of the horizon; median, bars 5th-95th percentile) against the noise level "
                "and the sample period h, and the probability of convergence (solid) and of "
                "convergence or boundedness (dotted) against h. Green line: the continuous "
                "law's certified radius (proof). " + IMPLEMENTATION_EVIDENCE))
        out["histograms"] = (figure_histograms(result), "Final error (log scale), settling time "
                             "(||e|| <= 2 % of ||e(0)|| from then on) and peak control input, "
                             "over every sample.")
    return out
