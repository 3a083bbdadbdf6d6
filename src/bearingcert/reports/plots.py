"""The report's figures (matplotlib, object-oriented API, no pyplot state).

Each ``figure_*`` function returns a :class:`matplotlib.figure.Figure`;
:func:`figure_svg` renders one to deterministic SVG text (fixed hash salt,
no date, text kept as text) for inlining in HTML, and the PDF report saves
the same figures to its pages. Spec-supplied text (robot ids) is escaped for
mathtext; the SVG writer escapes it for XML.

Importing this module or drawing a report never selects a matplotlib backend
and never changes the user's ``rcParams``: figures are bare
:class:`~matplotlib.figure.Figure` objects rendered by their own canvases
(SVG here, PDF in :mod:`bearingcert.reports.writer`), and the report's
settings (matplotlib's defaults and :data:`RC_PARAMS`) apply only inside
:func:`report_style`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import matplotlib
import matplotlib.style
import numpy as np
from matplotlib.backends.backend_svg import FigureCanvasSVG
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from bearingcert.spec import Formation
from bearingcert.types import FloatArray

__all__ = [
    "RC_PARAMS",
    "report_style",
    "MAX_PLOTTED_ROBOTS",
    "MAX_LABELLED_ROBOTS",
    "figure_topology",
    "figure_gain_region",
    "figure_trajectories",
    "figure_errors",
    "figure_assumptions",
    "report_figures",
    "figure_svg",
    "plot_text",
    "plotted_followers",
]

#: Matplotlib settings for every figure and its SVG/PDF output.
RC_PARAMS: dict[str, Any] = {
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "font.family": "DejaVu Sans",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "figure.dpi": 100,
    "path.simplify": True,
}
#: Followers drawn individually in the trajectory and error plots (an even subsample beyond).
MAX_PLOTTED_ROBOTS = 40
#: Robots numbered in the topology figure (beyond this, too many labels to read).
MAX_LABELLED_ROBOTS = 60
_MAX_POINTS = 400
_LEADER = "#d62728"
_FOLLOWER = "#1f77b4"


@contextmanager
def report_style(extra: Mapping[str, Any] | None = None) -> Iterator[None]:
    """Matplotlib's default settings updated by :data:`RC_PARAMS`, for this block only.

    The report does not depend on the user's ``rcParams`` or ``matplotlibrc``
    (the same spec gives the same bytes in any session), and the user's
    settings and backend are restored on exit (``backend`` is never touched).

    Parameters
    ----------
    extra : dict, optional
        Further settings on top (e.g. ``svg.hashsalt``).

    Yields
    ------
    None

    Examples
    --------
    >>> with report_style({"font.size": 7}):
    ...     matplotlib.rcParams["font.size"], matplotlib.rcParams["svg.fonttype"]
    (7.0, 'none')
    """
    with matplotlib.style.context(["default", {**RC_PARAMS, **(extra or {})}]):
        yield


def plot_text(text: object) -> str:
    """Make spec-supplied text safe for matplotlib (no mathtext interpretation).

    Parameters
    ----------
    text : object
        A robot id or name.

    Returns
    -------
    str

    Examples
    --------
    >>> plot_text("$x$")
    '\\\\$x\\\\$'
    """
    return str(text).replace("\\", "\\\\").replace("$", r"\$")


def plotted_followers(n_leaders: int, n: int, limit: int = MAX_PLOTTED_ROBOTS) -> np.ndarray:
    """Indices of the followers drawn individually: all, or an even subsample.

    Parameters
    ----------
    n_leaders : int
        Number of leaders (robots ``0 .. n_leaders-1``).
    n : int
        Number of robots.
    limit : int
        Largest number of followers drawn.

    Returns
    -------
    ndarray of int

    Examples
    --------
    >>> plotted_followers(2, 6).tolist()
    [2, 3, 4, 5]
    >>> len(plotted_followers(2, 1002, limit=10))
    10
    """
    followers = np.arange(n_leaders, n)
    if followers.size <= limit:
        return followers
    pick = np.unique(np.linspace(0, followers.size - 1, limit).round().astype(int))
    return followers[pick]


def _time_index(T: int) -> np.ndarray:
    if T <= _MAX_POINTS:
        return np.arange(T)
    return np.unique(np.linspace(0, T - 1, _MAX_POINTS).round().astype(int))


def _new_figure(width: float, height: float, projection3d: bool = False) -> tuple[Figure, Any]:
    fig = Figure(figsize=(width, height), layout="constrained")
    ax = fig.add_subplot(projection="3d" if projection3d else None)
    return fig, ax


def _label_space(ax: Any, p: int) -> None:
    if p == 2:
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if p == 3:
        ax.set_zlabel("z")


def _edge_segments(pos: FloatArray, edges: np.ndarray) -> np.ndarray:
    return np.stack([pos[edges[:, 0]], pos[edges[:, 1]]], axis=1)


def figure_topology(formation: Formation) -> Figure:
    """The sensing topology on the target formation (as the paper's Fig. 1).

    Leaders are red stars, followers circles, edges lines, robots numbered
    by their spec ids (up to :data:`MAX_LABELLED_ROBOTS` robots).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with report_style():
        pos = formation.targets
        p = formation.dimension
        nl = formation.n_leaders
        fig, ax = _new_figure(6.0, 4.6, projection3d=p == 3)
        seg = _edge_segments(pos, formation.edges)
        if p == 2:
            ax.add_collection(LineCollection(seg, colors="0.45", linewidths=0.9, zorder=1))
        else:
            from mpl_toolkits.mplot3d.art3d import Line3DCollection

            ax.add_collection3d(Line3DCollection(seg, colors="0.45", linewidths=0.9))
        size = 36 if formation.n <= 200 else 8
        coords = [pos[nl:, k] for k in range(p)]
        ax.scatter(*coords, s=size, marker="o", facecolors="white", edgecolors=_FOLLOWER,
                   linewidths=1.2, zorder=3, label="follower")
        coords = [pos[:nl, k] for k in range(p)]
        ax.scatter(*coords, s=max(size * 4, 110), marker="*", color=_LEADER, zorder=4,
                   label="leader")
        if formation.n <= MAX_LABELLED_ROBOTS:
            span = float(np.ptp(pos, axis=0).max()) or 1.0
            for k, rid in enumerate(formation.ids):
                xyz = pos[k] + 0.025 * span
                ax.text(*xyz, plot_text(rid), fontsize=8, zorder=5)
        _label_space(ax, p)
        ax.set_title(f"Sensing graph on the target formation: n = {formation.n}, "
                     f"m = {formation.m}")
        ax.legend(loc="best", fontsize=8)
    return fig


def figure_gain_region(
    gains: Mapping[str, Any], region: Any, spec_gains: tuple[float, float], moving: bool = False
) -> Figure | None:
    """The admissible region in the (a, b) plane with the kappa hyperbolas.

    The region is shaded where ``region.contains(a, b)`` holds on a log grid
    (so every constraint — margin, limits, effort — is drawn as the gain
    analysis defines it); the limit box and the effort line come from
    ``region.boundary()``.

    Parameters
    ----------
    gains : dict
        The gain analysis (``to_dict()`` of the
        :class:`~bearingcert.gains.analyze.GainReport`): ``kappa1``,
        ``kappa2``, ``recommended``...
    region : AdmissibleRegion or None
        The admissible region (``contains``, ``boundary``, ``a_limits``, ``b_limits``).
    spec_gains : tuple of float
        The spec's ``(a, b)``.
    moving : bool
        Moving leaders (kappa2 applies) or fixed (kappa1).

    Returns
    -------
    matplotlib.figure.Figure or None
        None when kappa is not finite and positive.
    """
    k1 = _finite(gains.get("kappa1"))
    k2 = _finite(gains.get("kappa2"))
    kappa = k2 if moving else k1
    if kappa is None or kappa <= 0:
        return None
    rec = gains.get("recommended") or {}
    ra, rb = _finite(rec.get("a")), _finite(rec.get("b"))
    a0, b0 = spec_gains
    a_vals = [v for v in (a0, ra, math.sqrt(kappa)) if v and v > 0]
    b_vals = [v for v in (b0, rb, math.sqrt(kappa)) if v and v > 0]
    bounds = region.boundary(200) if region is not None else {}
    if region is not None:
        a_vals.extend(float(v) for v in region.a_limits)
        b_vals.extend(float(v) for v in region.b_limits)
    a_lo, a_hi = min(a_vals) / 4, max(a_vals) * 4
    b_lo, b_hi = min(b_vals) / 4, max(b_vals) * 4
    with report_style():
        fig, ax = _new_figure(6.0, 4.4)
        aa = np.geomspace(a_lo, a_hi, 240)
        if region is not None and not bool(region.empty):
            bb = np.geomspace(b_lo, b_hi, 240)
            A, B = np.meshgrid(aa, bb)
            inside = np.asarray(region.contains(A, B), dtype=float)
            ax.contourf(A, B, inside, levels=[0.5, 1.5], colors=["#2ca02c"], alpha=0.3)
            ax.plot([], [], lw=8, color="#2ca02c", alpha=0.3,
                    label=f"admissible: a b >= {region.threshold:.4g} (margin {region.margin:g})")
        for k, name, style in ((k1, "kappa1", "-"), (k2, "kappa2", "--")):
            if k is not None and k > 0:
                ax.plot(aa, k / aa, style, color="k", lw=1.2, label=f"a b = {name} = {k:.4g}")
        box = bounds.get("limits")
        if box is not None and len(box):
            ax.plot(box[:, 0], box[:, 1], ":", color="0.3", lw=1.0, label="gain limits")
        effort = bounds.get("effort")
        if effort is not None and len(effort) >= 2:
            ax.plot(effort[:, 0], effort[:, 1], "-.", color="#9467bd", lw=1.0,
                    label="control-effort limit")
        ax.plot([a0], [b0], "X", color=_LEADER, ms=9, label=f"spec gains ({a0:g}, {b0:g})")
        if ra and rb:
            ax.plot([ra], [rb], "*", color="#ff7f0e", ms=13, mec="k", mew=0.5,
                    label=f"recommended ({ra:.4g}, {rb:.4g})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(a_lo, a_hi)
        ax.set_ylim(b_lo, b_hi)
        ax.set_xlabel("a")
        ax.set_ylabel("b")
        ax.set_title("Gains: condition " + ("(18)" if moving else "(8)") + " in the (a, b) plane")
        ax.legend(loc="best", fontsize=7)
    return fig


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def figure_trajectories(formation: Formation, trajectory: Any) -> Figure:
    """Robot paths (as the paper's Fig. 2 and 4); leaders' paths in red when they move.

    Initial positions are hollow markers, final positions filled, the target
    formation at the final time is drawn with dashed edges.

    Parameters
    ----------
    formation : Formation
        The formation.
    trajectory : Trajectory
        The simulated trajectory (``x`` of shape (T, n, p), ``targets``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    x = np.asarray(trajectory.x, dtype=float)
    tg = np.asarray(trajectory.targets, dtype=float)
    idx = _time_index(x.shape[0])
    p = formation.dimension
    nl = formation.n_leaders
    shown = plotted_followers(nl, formation.n)
    with report_style():
        fig, ax = _new_figure(6.0, 4.6, projection3d=p == 3)
        final_targets = tg[-1]
        seg = _edge_segments(final_targets, formation.edges)
        if p == 2:
            ax.add_collection(LineCollection(seg, colors="0.6", linewidths=0.7, linestyles="--",
                                             zorder=1))
        for k in shown:
            ax.plot(*[x[idx, k, d] for d in range(p)], color=_FOLLOWER, lw=0.9, alpha=0.8)
        for k in range(nl):
            ax.plot(*[x[idx, k, d] for d in range(p)], color=_LEADER, lw=1.4)
        ax.scatter(*[x[0, shown, d] for d in range(p)], s=22, facecolors="none",
                   edgecolors=_FOLLOWER, label="follower x(0)")
        ax.scatter(*[x[-1, shown, d] for d in range(p)], s=14, color=_FOLLOWER,
                   label="follower x(T)")
        ax.scatter(*[x[-1, :nl, d] for d in range(p)], s=90, marker="*", color=_LEADER,
                   label="leader x(T)")
        _label_space(ax, p)
        extra = "" if shown.size == formation.n_followers else (
            f" ({shown.size} of {formation.n_followers} followers shown)")
        ax.set_title(f"Trajectories over [0, {float(trajectory.t[-1]):g}]{extra}")
        ax.legend(loc="best", fontsize=7)
    return fig


def figure_errors(
    formation: Formation, trajectory: Any, series: Mapping[str, FloatArray] | None = None
) -> Figure:
    """Formation errors ``||e_i(t)||`` on a log axis with the theorem's envelope or bound.

    Parameters
    ----------
    formation : Formation
        The formation.
    trajectory : Trajectory
        The trajectory (``t``, ``errors`` (T, n), ``error_norm`` (T,)).
    series : dict, optional
        ``bound`` (the invariant ball's bound on ``||e(t)||``, shape (T,)) and
        ``proven`` (a one-element flag: the proof covers the start), from the
        certificate.

    Returns
    -------
    matplotlib.figure.Figure
    """
    series = series or {}
    t = np.asarray(trajectory.t, dtype=float)
    errs = np.asarray(trajectory.errors, dtype=float)
    total = np.asarray(trajectory.error_norm, dtype=float)
    idx = _time_index(t.size)
    shown = plotted_followers(formation.n_leaders, formation.n)
    tiny = 1e-300
    with report_style():
        fig, ax = _new_figure(6.0, 4.2)
        for j, k in enumerate(shown):
            label = (f"||e_{plot_text(formation.ids[k])}(t)||" if shown.size <= 8
                     else ("followers ||e_i(t)||" if j == 0 else None))
            ax.plot(t[idx], np.maximum(errs[idx, k], tiny), lw=0.8, alpha=0.8, label=label)
        ax.plot(t[idx], np.maximum(total[idx], tiny), color="k", lw=1.8, label="||e(t)||")
        bound = series.get("bound")
        if bound is not None:
            proven = bool(series.get("proven", np.zeros(1))[0])
            ax.plot(t[idx], np.maximum(bound[idx], tiny), "--", color=_LEADER, lw=1.5,
                    label="proven bound (invariant ball)" if proven else
                    "ball bound (NOT guaranteed: the proof does not cover this start)")
        positive = total[total > 0]
        lo = max(float(positive.min()) / 10 if positive.size else 1e-12, 1e-14)
        hi_vals = [float(np.nanmax(total))]
        ax.set_yscale("log")
        ax.set_ylim(lo, 10 * max(hi_vals))
        ax.set_xlabel("t")
        ax.set_ylabel("error norm")
        extra = "" if shown.size == formation.n_followers else (
            f" ({shown.size} of {formation.n_followers} followers shown)")
        ax.set_title("Formation errors" + extra)
        ax.legend(loc="best", fontsize=7)
    return fig


def figure_assumptions(trajectory: Any, S0: float | None, sigma: float | None) -> Figure:
    """``S(t)`` against ``S_0`` (Assumption 2) and the smallest edge length against sigma (4).

    Parameters
    ----------
    trajectory : Trajectory
        The trajectory (``t``, ``scale``, ``min_edge_length``).
    S0 : float or None
        Assumption 2's ``S_0``.
    sigma : float or None
        Assumption 4's sigma (the posterior value with ``sigma: auto``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(trajectory.t, dtype=float)
    idx = _time_index(t.size)
    with report_style():
        fig = Figure(figsize=(6.0, 4.6), layout="constrained")
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        ax1.plot(t[idx], np.asarray(trajectory.scale)[idx], color=_FOLLOWER, label="S(t)")
        if S0 is not None:
            ax1.axhline(S0, color=_LEADER, ls="--", label=f"S0 = {S0:.4g}")
        ax1.set_ylabel("formation scale")
        ax1.set_title("Assumption 2: S(t) <= S0")
        ax1.legend(loc="best", fontsize=7)
        ax2.plot(t[idx], np.asarray(trajectory.min_edge_length)[idx], color=_FOLLOWER,
                 label="min_k ||y_k(t)||")
        if sigma is not None:
            ax2.axhline(sigma, color=_LEADER, ls="--", label=f"sigma = {sigma:.4g}")
        ax2.set_ylabel("smallest edge length")
        ax2.set_xlabel("t")
        ax2.set_title("Assumption 4: ||y_k(t)|| > sigma")
        ax2.legend(loc="best", fontsize=7)
    return fig


def report_figures(certificate: Any) -> dict[str, tuple[Figure, str]]:
    """All figures of a certificate's report, in report order, with their captions.

    Parameters
    ----------
    certificate : Certificate
        The certificate (with its formation, trajectory and gain report).

    Returns
    -------
    dict of str to (Figure, str)
        Keys ``topology``, ``gains``, ``trajectories``, ``errors``,
        ``assumptions``; figures that cannot be drawn are left out.
    """
    cert = certificate
    f = cert.formation
    out: dict[str, tuple[Figure, str]] = {}
    numbered = ("robots numbered by their spec ids" if f.n <= MAX_LABELLED_ROBOTS
                else f"robots not numbered (more than {MAX_LABELLED_ROBOTS})")
    out["topology"] = (figure_topology(f), "Sensing graph on the target formation: leaders red "
                       f"stars, followers circles, edges lines; {numbered}.")
    gains = cert.gains.to_dict() if cert.gains is not None else None
    if gains:
        region = getattr(cert.gains, "region", None)
        fig = figure_gain_region(gains, region, f.gains, f.moving_leaders)
        if fig is not None:
            out["gains"] = (fig, "The (a, b) plane (log scales): the kappa hyperbolas, the "
                            "admissible region with its margin and limits, the spec's gains (X) "
                            "and the recommended gains (star).")
    traj = cert.trajectory
    partial = "" if getattr(cert, "trajectory_complete", True) else (
        "PARTIAL: the run up to the integration failure. ")
    if traj is not None:
        out["trajectories"] = (figure_trajectories(f, traj), partial + "Robot paths: followers blue "
                               "(hollow: start, filled: end), leaders red; dashed: the target "
                               "formation at the final time.")
        out["errors"] = (figure_errors(f, traj, cert.series), partial + "Formation errors on a log axis "
                         "with the invariant ball's bound (proven when the proof covers the "
                         "start, else drawn for reference and labelled so).")
        tr = cert.trajectory_report.to_dict() if cert.trajectory_report is not None else {}
        sigma = (gains or {}).get("sigma")
        out["assumptions"] = (figure_assumptions(traj, _finite(tr.get("S0")), _finite(sigma)),
                              partial + "Assumption 2 (scale) and Assumption 4 (edge lengths) along the "
                              "trajectory.")
    return out


def figure_svg(fig: Figure, salt: str) -> str:
    """Render a figure to deterministic SVG text for inlining in HTML.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    salt : str
        Hash salt for the SVG element ids (use a different one per figure of
        a page so ids do not collide).

    Returns
    -------
    str
        The ``<svg ...>...</svg>`` element (no XML prolog or DOCTYPE).

    Examples
    --------
    >>> fig = Figure(figsize=(2, 1)); _ = fig.add_subplot().plot([0, 1])
    >>> figure_svg(fig, "x") == figure_svg(fig, "x")
    True
    """
    buf = io.StringIO()
    with report_style({"svg.hashsalt": f"bearingcert-{salt}"}):
        FigureCanvasSVG(fig).print_figure(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    start = text.find("<svg")
    return text[start:].strip()
