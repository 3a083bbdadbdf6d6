"""The plotting API (``bearingcert.plot``): matplotlib Axes from bearingcert's results.

Each function draws one quantity on an Axes and returns it, in the style of
python-control's response plots::

    import bearingcert as bc
    cert = bc.certify(bc.load_formation("square"))
    ax = bc.plot.errors(cert)                    # ||e_i(t)||, the proven bound, the ball
    bc.plot.trajectories(cert.trajectory, ax=my_ax)

* The first argument is a :class:`~bearingcert.simulation.trajectory.Trajectory`
  or a :class:`~bearingcert.certificate.certify.Certificate` (its trajectory,
  on the dense grid when it has one, and its proven bound are then used).
* ``ax=None`` makes a new figure: through :mod:`matplotlib.pyplot` when the
  session has already imported it (so a notebook or ``plt.show()`` displays
  it), otherwise a bare :class:`~matplotlib.figure.Figure` (``ax.figure``;
  save it with ``ax.figure.savefig``). This module never imports pyplot,
  never selects a backend and never changes ``rcParams``.
* Robots are named by their spec ids; spec text is escaped for mathtext.
* A bound is drawn as *proven* only when the certificate's proof covers the
  start; any other bound is labelled "NOT guaranteed" in the legend.

The reports (:mod:`bearingcert.reports.figures`) draw every figure with these
functions, inside :func:`report_style`.
"""

from __future__ import annotations

import io
import math
import sys
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import matplotlib
import matplotlib.style
import numpy as np
from matplotlib.backends.backend_svg import FigureCanvasSVG
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from bearingcert.checks.trajectory import transient_end
from bearingcert.dynamics.laws import law_uses_eps
from bearingcert.errors import ArgumentError
from bearingcert.types import FloatArray

__all__ = [
    "RC_PARAMS",
    "report_style",
    "MAX_PLOTTED_ROBOTS",
    "MAX_LABELLED_ROBOTS",
    "MAX_POINTS",
    "topology",
    "trajectories",
    "errors",
    "bearing_errors",
    "inputs",
    "distances",
    "scale",
    "comparison",
    "gains",
    "pareto",
    "pareto_front",
    "input_stats",
    "min_pair_distance",
    "plot_index",
    "transient_time",
    "follower_colours",
    "certificate_overlays",
    "figure_trajectory",
    "figure_svg",
    "plot_text",
    "plotted_followers",
]

#: Matplotlib settings for every report figure and its SVG/PDF output.
RC_PARAMS: dict[str, Any] = {
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "font.family": "DejaVu Sans",
    "font.size": 8.5,
    "axes.titlesize": 9.5,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "figure.dpi": 100,
    "path.simplify": True,
    "axes.unicode_minus": False,
    "legend.framealpha": 0.85,
    "axes.titley": 1.0,  # a fixed title position: no tight-bbox search at every draw
    "axes.titlepad": 5.0,
}
#: Followers drawn individually in the trajectory, error and input plots (an even subsample beyond).
MAX_PLOTTED_ROBOTS = 40
#: Robots numbered in the topology and trajectory figures (beyond this, too many labels to read).
MAX_LABELLED_ROBOTS = 60
#: Points per curve (chosen densely where the state moves fast, see :func:`plot_index`).
MAX_POINTS = 500
#: Followers (edges) named one by one in a legend; beyond, one entry for all.
_LEGEND_NAMED = 8
_LEADER = "#d62728"
_TOTAL = "#111111"
_PROVEN = "#1a7f37"
_UNPROVEN = "#6e7781"
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#bcbd22", "#7f7f7f", "#aec7e8", "#ffbb78", "#98df8a", "#c5b0d5", "#c49c94",
            "#f7b6d2", "#9edae5", "#dbdb8d")
_TINY = 1e-300
#: A transient shorter than this fraction of the horizon gets a zoomed inset.
INSET_FRACTION = 0.1
#: Characters per line of a legend entry outside the axes.
_LABEL_WIDTH = 34
_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 has only trapz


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


def follower_colours(count: int) -> list[Any]:
    """One colour per follower (never the leaders' red), the same in every plot.

    Parameters
    ----------
    count : int
        Number of followers.

    Returns
    -------
    list
        Matplotlib colours, follower ``k`` (0-based among the followers) gets entry ``k``.

    Examples
    --------
    >>> follower_colours(2)
    ['#1f77b4', '#ff7f0e']
    >>> len(follower_colours(100))
    100
    """
    if count <= len(_PALETTE):
        return list(_PALETTE[:count])
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(v) for v in np.linspace(0.0, 0.92, count)]


def plot_index(trajectory: Any, limit: int = MAX_POINTS) -> np.ndarray:
    """Output times drawn: all of them, or ``limit`` placed where the run changes fast.

    The points are spaced evenly in a blend of time, path length of the
    robots and change of ``log ||e||``, so a transient that takes 1 % of the
    horizon is still a curve and the slow tail is not lost.

    Parameters
    ----------
    trajectory : Trajectory
        The trajectory (``t``, ``x``, ``error_norm``).
    limit : int
        Largest number of points.

    Returns
    -------
    ndarray of int
        Increasing indices, the first and the last included.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 10, 1001)
    >>> x = np.exp(-20 * t)[:, None, None] * np.ones((1, 2, 2))
    >>> e = np.exp(-20 * t) + 1e-6
    >>> idx = plot_index(SimpleNamespace(t=t, x=x, error_norm=e), 100)
    >>> int(idx[0]), int(idx[-1]), bool((t[idx] < 0.5).sum() > 30)
    (0, 1000, True)
    """
    t = np.asarray(trajectory.t, dtype=float)
    T = t.size
    if T <= limit:
        return np.arange(T)
    parts = [np.diff(t)]
    x = np.asarray(trajectory.x, dtype=float)
    motion = np.linalg.norm(np.diff(x, axis=0), axis=-1).sum(axis=1)
    with np.errstate(all="ignore"):
        logs = np.log(np.maximum(np.asarray(trajectory.error_norm, dtype=float), _TINY))
    parts.append(np.abs(np.diff(logs)))
    parts.append(motion)
    weight = np.zeros(T - 1)
    for w in parts:
        w = np.nan_to_num(np.asarray(w, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
        total = float(w.sum())
        if total > 0:
            weight += w / total
    s = np.concatenate([[0.0], np.cumsum(weight)])
    if not s[-1] > 0:
        return np.unique(np.linspace(0, T - 1, limit).round().astype(int))
    idx = np.searchsorted(s, np.linspace(0.0, s[-1], limit))
    return np.unique(np.clip(np.concatenate([[0], idx, [T - 1]]), 0, T - 1))


# --------------------------------------------------------------------------- helpers


def _new_axes(ax: Any, projection: str | None = None, size: tuple[float, float] = (6.4, 4.4)):
    if ax is not None:
        if projection == "3d" and getattr(ax, "name", "") != "3d":
            raise ArgumentError("ax: a 3-D formation needs a 3-D Axes "
                                "(fig.add_subplot(projection='3d'))")
        return ax
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:  # the user's session has pyplot: let it manage (and show) the figure
        fig = pyplot.figure(figsize=size, layout="constrained")
    else:
        fig = Figure(figsize=size, layout="constrained")
    return fig.add_subplot(projection=projection)


def _is_certificate(obj: Any) -> bool:
    return hasattr(obj, "verdict") and hasattr(obj, "proof") and hasattr(obj, "trajectory")


def figure_trajectory(certificate: Any) -> Any:
    """The trajectory a certificate's figures draw: the dense re-run when there is one.

    Parameters
    ----------
    certificate : Certificate
        The certificate.

    Returns
    -------
    Trajectory or None
    """
    runs = getattr(certificate, "figure_runs", None)
    dense = None if runs is None else runs.dense
    return dense if dense is not None else certificate.trajectory


def _trajectory(obj: Any) -> tuple[Any, Any]:
    if _is_certificate(obj):
        traj = figure_trajectory(obj)
        if traj is None:
            raise ArgumentError("the certificate has no trajectory to plot (the simulation did "
                                "not run)")
        return traj, obj
    if not hasattr(obj, "t") or not hasattr(obj, "x"):
        raise ArgumentError(f"expected a Trajectory or a Certificate, got {type(obj).__name__}")
    return obj, None


def _legend(ax: Any, where: str | None, ncol: int = 1) -> None:
    if not where:
        return
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return
    if where == "outside":
        labels = [_wrap_label(text) for text in labels]
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  borderaxespad=0.0, ncol=ncol)
    else:
        ax.legend(handles, labels, loc=where, ncol=ncol)


def _wrap_label(text: str, width: int = _LABEL_WIDTH) -> str:
    return "\n".join(textwrap.wrap(text, width=width, break_on_hyphens=False)) or text


def _title(ax: Any, title: str | None, default: str) -> None:
    ax.set_title(default if title is None else title)


def _positive_limits(ax: Any, values: Sequence[FloatArray], floor: float = 1e-14) -> None:
    finite = [np.asarray(v, dtype=float)[np.isfinite(v)] for v in values]
    pos = np.concatenate([v[v > 0] for v in finite] or [np.zeros(0)])
    if pos.size == 0:
        ax.set_ylim(floor, 1.0)
        return
    lo = max(float(pos.min()) / 3, floor)
    hi = float(pos.max()) * 3
    ax.set_ylim(lo, max(hi, lo * 10))


def _plain_log_ticks(v: float, _pos: Any = None) -> str:
    """A log axis's tick label as plain text (``1e-04``): no mathtext, no embedded fonts."""
    if not v > 0:
        return ""
    k = math.log10(v)
    if abs(k - round(k)) > 1e-9:
        return ""
    k = int(round(k))
    return f"{10.0 ** k:g}" if -2 <= k <= 3 else f"1e{k}"


def _log_axis(axis: Any) -> None:
    """Plain-text decade labels and no minor ticks (a 16-decade axis would need 128 of them)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, NullLocator

    axis.set_major_locator(LogLocator(base=10.0, numticks=9))
    axis.set_major_formatter(FuncFormatter(_plain_log_ticks))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def _log_y(ax: Any) -> None:
    ax.set_yscale("log")
    _log_axis(ax.yaxis)


def _log_x(ax: Any) -> None:
    ax.set_xscale("log")
    _log_axis(ax.xaxis)


def _ids(traj: Any) -> tuple[Any, ...]:
    return tuple(getattr(traj, "ids", ())) or tuple(range(1, traj.n + 1))


def _edge_segments(pos: FloatArray, edges: np.ndarray) -> np.ndarray:
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return np.stack([pos[edges[:, 0]], pos[edges[:, 1]]], axis=1)


def _segments(ax: Any, seg: np.ndarray, p: int, **kw: Any) -> None:
    if not seg.shape[0]:
        return
    if p == 3:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        ax.add_collection3d(Line3DCollection(seg, **kw))
    else:
        ax.add_collection(LineCollection(seg, **kw))


def _equal_space(ax: Any, points: FloatArray, p: int) -> None:
    pts = np.asarray(points, dtype=float).reshape(-1, p)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        return
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    half = float((hi - lo).max()) / 2 * 1.08 or 1.0
    if p == 3:
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    else:  # the limits follow the data (datalim), widened to the box's aspect
        ax.update_datalim(np.array([lo, hi]))
        ax.margins(0.06)
        ax.autoscale_view()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x")
        ax.set_ylabel("y")


def _coords(a: FloatArray) -> list[FloatArray]:
    a = np.asarray(a, dtype=float)
    return [a[..., d] for d in range(a.shape[-1])]


def transient_time(trajectory: Any) -> float | None:
    """When ``||e(t)||`` first falls to TRANSIENT_FRACTION (10 %) of ``||e(0)||``, or None.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run.

    Returns
    -------
    float or None

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 10, 101)
    >>> transient_time(SimpleNamespace(t=t, x=np.zeros((101, 1, 2)), error_norm=np.exp(-t)))
    2.4
    """
    traj, _ = _trajectory(trajectory)
    if np.asarray(traj.error_norm).size < 2:
        return None
    return transient_end(traj.t, traj.error_norm)


def _inset_window(traj: Any, inset: bool | None) -> float | None:
    if inset is False:
        return None
    t = np.asarray(traj.t, dtype=float)
    T = float(t[-1] - t[0])
    tf = transient_time(traj)
    if tf is None or not tf > 0 or not T > 0:
        return None
    if inset is None and tf > INSET_FRACTION * T:
        return None
    return float(min(t[-1], t[0] + 2.5 * (tf - t[0])))


def _free_corner(ax: Any, curves: list[tuple[FloatArray, FloatArray, dict]],
                 log: bool) -> list[float] | None:
    """The right-hand corner (upper or lower) of the Axes the curves leave free, or None."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    ys = []
    for t, y, _ in curves:
        keep = np.asarray(t) >= x0 + 0.5 * (x1 - x0)
        v = np.asarray(y, dtype=float)[keep]
        v = v[np.isfinite(v) & (v > 0)] if log else v[np.isfinite(v)]
        if v.size:
            ys.append(((np.log10(v) - math.log10(y0)) / (math.log10(y1) - math.log10(y0)))
                      if log else (v - y0) / (y1 - y0))
    if not ys:
        return [0.52, 0.5, 0.45, 0.44]
    frac = np.concatenate(ys)
    upper, lower = float(np.mean(frac > 0.45)), float(np.mean(frac < 0.55))
    if min(upper, lower) > 0.1:
        return None
    return [0.52, 0.5, 0.45, 0.44] if upper <= lower else [0.52, 0.08, 0.45, 0.42]


def _draw_inset(ax: Any, curves: list[tuple[FloatArray, FloatArray, dict]], window: float,
                log: bool = True) -> Any:
    """Replay the curves on ``[0, window]`` in an inset, in the corner the data leave free."""
    rect = _free_corner(ax, curves, log)
    if rect is None:
        return None
    ins = ax.inset_axes(rect)
    lo, hi = math.inf, -math.inf
    for t, y, style in curves:
        keep = t <= window
        if keep.sum() < 2:
            continue
        tt, yy = t[keep], y[keep]
        if tt.size > MAX_POINTS:
            pick = np.unique(np.linspace(0, tt.size - 1, MAX_POINTS).round().astype(int))
            tt, yy = tt[pick], yy[pick]
        ins.plot(tt, yy, **style)
        good = yy[np.isfinite(yy) & (yy > (0 if log else -np.inf))]
        if good.size:
            lo, hi = min(lo, float(good.min())), max(hi, float(good.max()))
    if log:
        from matplotlib.ticker import LogLocator

        _log_y(ins)
        ins.yaxis.set_major_locator(LogLocator(base=10.0, numticks=4))
        if math.isfinite(lo) and hi > 0:
            ins.set_ylim(max(lo / 3, hi * 1e-16), hi * 3)
    ins.set_xlim(0.0, window)
    from matplotlib.ticker import MaxNLocator

    ins.xaxis.set_major_locator(MaxNLocator(nbins=3))
    ins.tick_params(labelsize=6)
    ins.set_title(f"zoom: t in [0, {window:.3g}]", fontsize=6.5)
    ins.grid(True, alpha=0.3)
    return ins


# --------------------------------------------------------------------------- the API


def topology(formation: Any, ax: Any = None, *, labels: bool | None = None,
             legend: str | None = "best", title: str | None = None) -> Any:
    """The sensing graph on the target formation (as the paper's Fig. 1).

    Leaders are red stars, followers hollow circles, sensing edges grey
    lines; robots are numbered by their spec ids.

    Parameters
    ----------
    formation : Formation or Certificate
        The formation (a certificate's formation is used).
    ax : matplotlib Axes, optional
        Where to draw (3-D for a 3-D formation); a new figure when None.
    labels : bool, optional
        Number the robots (default: up to :data:`MAX_LABELLED_ROBOTS` robots).
    legend : str or None
        Legend location (``"best"``, ``"outside"``, any matplotlib location), or None.
    title : str, optional
        Axes title (default: the counts).

    Returns
    -------
    matplotlib.axes.Axes
    """
    f = formation.formation if _is_certificate(formation) else formation
    pos = np.asarray(f.targets, dtype=float)
    p, nl = f.dimension, f.n_leaders
    ax = _new_axes(ax, "3d" if p == 3 else None)
    _segments(ax, _edge_segments(pos, f.edges), p, colors="0.5", linewidths=0.9, zorder=1)
    size = 34 if f.n <= 200 else 7
    ax.scatter(*_coords(pos[nl:]), s=size, marker="o", facecolors="white",
               edgecolors=_PALETTE[0], linewidths=1.1, zorder=3, label="follower")
    ax.scatter(*_coords(pos[:nl]), s=max(size * 4, 110), marker="*", color=_LEADER, zorder=4,
               label="leader")
    if labels if labels is not None else f.n <= MAX_LABELLED_ROBOTS:
        span = float(np.ptp(pos, axis=0).max()) or 1.0
        for k, rid in enumerate(f.ids):
            ax.text(*(pos[k] + 0.03 * span), plot_text(rid), fontsize=7.5, zorder=5)
    _equal_space(ax, pos, p)
    _title(ax, title, f"Sensing graph on the target formation: n = {f.n}, m = {f.m}")
    _legend(ax, legend)
    return ax


def trajectories(trajectory: Any, ax: Any = None, *, targets: bool = True,
                 labels: bool | None = None, max_followers: int = MAX_PLOTTED_ROBOTS,
                 legend: str | None = "best", title: str | None = None) -> Any:
    """Robot paths: one colour per follower with its id, leaders red stars (paths when moving).

    The target formation at the final time is drawn dashed; hollow markers
    are the start, filled ones the end. Equal axis scaling (2-D and 3-D).

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run (a certificate's dense trajectory when it has one).
    ax : matplotlib Axes, optional
        Where to draw (3-D for a 3-D formation); a new figure when None.
    targets : bool
        Draw the target formation (dashed edges, ``+`` at the targets).
    labels : bool, optional
        Write each follower's id at its start (default: up to
        :data:`MAX_LABELLED_ROBOTS` robots).
    max_followers : int
        Followers drawn individually (an even subsample beyond).
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, _ = _trajectory(trajectory)
    x = np.asarray(traj.x, dtype=float)
    p, nl, n = traj.dimension, traj.n_leaders, traj.n
    ax = _new_axes(ax, "3d" if p == 3 else None)
    idx = plot_index(traj)
    shown = plotted_followers(nl, n, max_followers)
    colours = follower_colours(n - nl)
    ids = _ids(traj)
    final_targets = np.asarray(traj.targets, dtype=float)[-1]
    if targets:
        _segments(ax, _edge_segments(final_targets, traj.edges), p, colors="0.55",
                  linewidths=0.8, linestyles="--", zorder=1)
        ax.scatter(*_coords(final_targets[nl:]), s=22, marker="+", color="0.4", linewidths=0.8,
                   zorder=2)
    for k in shown:
        ax.plot(*_coords(x[idx, k]), color=colours[k - nl], lw=1.0, zorder=3)
    ax.scatter(*_coords(x[0, shown]), s=20, facecolors="none",
               edgecolors=[colours[k - nl] for k in shown], linewidths=0.9, zorder=4)
    ax.scatter(*_coords(x[-1, shown]), s=14, c=[colours[k - nl] for k in shown], zorder=4)
    moving = bool(getattr(traj, "moving_leaders", False))
    if moving:
        for k in range(nl):
            ax.plot(*_coords(x[idx, k]), color=_LEADER, lw=1.3, zorder=3)
        ax.scatter(*_coords(x[0, :nl]), s=70, marker="*", facecolors="none",
                   edgecolors=_LEADER, linewidths=0.8, zorder=5)
    ax.scatter(*_coords(x[-1, :nl]), s=110, marker="*", color=_LEADER, zorder=5)
    if labels if labels is not None else n <= MAX_LABELLED_ROBOTS:
        span = float(np.nanmax(np.ptp(x.reshape(-1, p), axis=0))) or 1.0
        for k in shown:
            ax.text(*(x[0, k] + 0.02 * span), plot_text(ids[k]), fontsize=7,
                    color=colours[k - nl], zorder=6)
    _equal_space(ax, np.concatenate([x[idx].reshape(-1, p), final_targets]), p)
    handles = [Line2D([], [], color=colours[0] if colours else _PALETTE[0], lw=1.0,
                      label="follower path (colour per robot, id at start)"),
               Line2D([], [], ls="none", marker="o", mfc="none", color="0.3", label="start x(0)"),
               Line2D([], [], ls="none", marker="o", color="0.3", ms=4, label="end x(T)"),
               Line2D([], [], ls="none", marker="*", color=_LEADER, ms=10,
                      label="leader (path in red)" if moving else "leader (fixed)")]
    if targets:
        handles.append(Line2D([], [], color="0.55", ls="--", lw=0.8,
                              label="target formation at T"))
    if legend:
        kw = dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0) \
            if legend == "outside" else dict(loc=legend)
        if legend == "outside":
            for h in handles:
                h.set_label(_wrap_label(h.get_label()))
        ax.legend(handles=handles, **kw)
    extra = "" if shown.size == n - nl else f" ({shown.size} of {n - nl} followers shown)"
    _title(ax, title, f"Trajectories over [0, {float(traj.t[-1]):g}]{extra}")
    return ax


def certificate_overlays(certificate: Any, t: FloatArray | None = None) -> dict[str, Any]:
    """What a certificate adds to the error plot: its bound, whether proven, the ball.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    t : ndarray, optional
        Times for the bound (default: the figure trajectory's).

    Returns
    -------
    dict
        ``bound`` (ndarray or None) on ``bound_t``, ``proven`` (bool), ``ball``
        (the radius of the proven invariant ball, or None), ``entry_time``,
        ``conditional`` (the paper-style radius, not guaranteed, or None).
    """
    from bearingcert.certificate.promise import proven_bound

    cert = certificate
    traj = figure_trajectory(cert)
    proof = cert.proof
    out: dict[str, Any] = {"bound": None, "bound_t": None, "proven": False, "ball": None,
                           "entry_time": cert.entry_time, "conditional": None}
    if proof is None or traj is None:
        return out
    tt = np.asarray(traj.t if t is None else t, dtype=float)
    e0 = float(np.asarray(cert.trajectory.error_norm)[0]) if cert.trajectory is not None \
        else float(proof.ball.e0_norm)
    if cert.formation is not None:
        out["bound"] = proven_bound(cert.formation, proof, tt, e0)
        out["bound_t"] = tt
    out["proven"] = bool(proof.holds)
    ball = proof.ball
    a1 = proof.assumption1
    others = (proof.law_covered and proof.psitilde_sup.proven
              and (proof.vtilde is None or proof.vtilde.proven)
              and (proof.limit is None or proof.limit.vanishes is True))
    if ball.r_min is not None and ball.r_min < ball.radius and a1 is not None \
            and a1.holds is True and others:
        out["ball"] = float(min(ball.radius, a1.radius))
    ap = getattr(cert.gains, "apriori", None)
    if ap is not None:
        r = getattr(getattr(ap, "sharpened", None), "radius", None)
        if r is not None and math.isfinite(r) and r > 0:
            out["conditional"] = float(r)
    return out


def errors(trajectory: Any, ax: Any = None, *, bound: FloatArray | None = None,
           bound_t: FloatArray | None = None, proven: bool | None = None,
           ball: float | None = None, entry_time: float | None = None,
           conditional: float | None = None, total: bool = True,
           max_followers: int = MAX_PLOTTED_ROBOTS, inset: bool | None = None,
           legend: str | None = "best", title: str | None = None) -> Any:
    """Formation errors ``||e_i(t)||`` per follower on a log axis, with the proof's bound.

    Given a certificate, its bound on ``||e(t)||`` (the compensation-free
    invariant ball's), the certified ball and the entry time are drawn
    automatically: as *proven* only when the proof covers the start, and
    otherwise labelled "NOT guaranteed".

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    bound : ndarray, optional
        A bound on ``||e(t)||`` (on ``bound_t``, default the trajectory's times).
    bound_t : ndarray, optional
        Its times.
    proven : bool, optional
        The bound is guaranteed (default False for a given bound: labelled NOT guaranteed).
    ball : float, optional
        Radius of a proven invariant ball: every start inside converges.
    entry_time : float, optional
        When the run enters that ball.
    conditional : float, optional
        A paper-style radius (conditional on no sliding): drawn as NOT guaranteed.
    total : bool
        Draw ``||e(t)||`` (all robots stacked) in black.
    max_followers : int
        Followers drawn individually.
    inset : bool, optional
        Zoom on a fast transient in an inset (None: when ``||e||`` falls to 5 %
        of ``||e(0)||`` within the first 10 % of the horizon).
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if cert is not None:
        over = certificate_overlays(cert)
        bound = over["bound"] if bound is None else bound
        bound_t = over["bound_t"] if bound_t is None else bound_t
        proven = over["proven"] if proven is None else proven
        ball = over["ball"] if ball is None else ball
        entry_time = over["entry_time"] if entry_time is None else entry_time
        conditional = over["conditional"] if conditional is None else conditional
    ax = _new_axes(ax)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    errs = np.asarray(traj.errors, dtype=float)
    enorm = np.asarray(traj.error_norm, dtype=float)
    nl, n = traj.n_leaders, traj.n
    shown = plotted_followers(nl, n, max_followers)
    colours = follower_colours(n - nl)
    ids = _ids(traj)
    curves: list[tuple[FloatArray, FloatArray, dict]] = []
    for j, k in enumerate(shown):
        label = (f"||e_{plot_text(ids[k])}(t)||" if shown.size <= _LEGEND_NAMED
                 else ("followers ||e_i(t)||" if j == 0 else None))
        ax.plot(t[idx], np.maximum(errs[idx, k], _TINY), color=colours[k - nl], lw=0.9,
                label=label)
        curves.append((t, np.maximum(errs[:, k], _TINY), {"color": colours[k - nl], "lw": 0.7}))
    values = [errs[:, shown], enorm]
    if total:
        ax.plot(t[idx], np.maximum(enorm[idx], _TINY), color=_TOTAL, lw=1.8, label="||e(t)||")
        curves.append((t, np.maximum(enorm, _TINY), {"color": _TOTAL, "lw": 1.4}))
    if bound is not None:
        b = np.asarray(bound, dtype=float)
        bt = t if bound_t is None else np.asarray(bound_t, dtype=float)
        bi = np.unique(np.linspace(0, bt.size - 1, min(bt.size, MAX_POINTS)).round().astype(int))
        style = {"color": _PROVEN, "lw": 1.6} if proven else \
            {"color": _UNPROVEN, "lw": 1.3, "ls": "--"}
        ax.plot(bt[bi], np.maximum(b[bi], _TINY), **style,
                label="proven bound on ||e(t)|| (invariant ball, all t >= 0)" if proven else
                "ball bound: NOT guaranteed (the proof does not cover this start)")
        curves.append((bt, np.maximum(b, _TINY), style))
        values.append(b[np.isfinite(b)])
    if ball is not None and math.isfinite(ball) and ball > 0:
        ax.axhline(ball, color=_PROVEN, lw=1.0, ls="-.",
                   label=f"certified ball ||e|| < {ball:.4g} (proven: every start inside converges)")
        values.append(np.array([ball]))
    if conditional is not None and math.isfinite(conditional) and conditional > 0:
        ax.axhline(conditional, color="#8250df", lw=1.0, ls=":",
                   label=f"paper-style radius {conditional:.4g}: NOT guaranteed (assumes no sliding)")
        values.append(np.array([conditional]))
    if entry_time is not None and math.isfinite(entry_time):
        ax.axvline(entry_time, color=_PROVEN, lw=0.9, ls=":",
                   label=f"enters the certified ball (t = {entry_time:.4g})")
    _log_y(ax)
    _positive_limits(ax, values)
    ax.set_xlim(float(t[0]), float(t[-1]))
    window = _inset_window(traj, inset)
    if window is not None:
        _draw_inset(ax, curves, window)
    ax.set_xlabel("t")
    ax.set_ylabel("error norm")
    extra = "" if shown.size == n - nl else f" ({shown.size} of {n - nl} followers shown)"
    _title(ax, title, "Formation errors ||e_i(t)||" + extra)
    _legend(ax, legend)
    return ax


def bearing_errors(trajectory: Any, ax: Any = None, *, max_edges: int = MAX_PLOTTED_ROBOTS,
                   eps: float | None = None, inset: bool | None = None,
                   legend: str | None = "best", title: str | None = None) -> Any:
    """Bearing errors ``||xi_k(t)|| = ||z_k(t) - z*_k||`` per edge on a log axis.

    The quantity the law acts on. Leader-leader edges (``xi = 0`` for ever)
    are left out. With the regularised law, ``sqrt(eps)`` is drawn: a bearing
    error chattering at that level is sliding on ``xi = 0``.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    max_edges : int
        Edges drawn individually (an even subsample beyond).
    eps : float, optional
        The regularisation (default: the run's; 0 draws no line).
    inset : bool, optional
        Zoom on a fast transient in an inset (None: when ``||e||`` falls to 5 %
        of ``||e(0)||`` within the first 10 % of the horizon).
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, _ = _trajectory(trajectory)
    ax = _new_axes(ax)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    xi = np.asarray(traj.xi_norm, dtype=float)
    edges = np.asarray(traj.edges, dtype=np.int64).reshape(-1, 2)
    ids = _ids(traj)
    nl = traj.n_leaders
    follower_edges = np.flatnonzero((edges[:, 0] >= nl) | (edges[:, 1] >= nl))
    pick = follower_edges
    if pick.size > max_edges:
        pick = pick[np.unique(np.linspace(0, pick.size - 1, max_edges).round().astype(int))]
    cmap = matplotlib.colormaps["viridis"]
    curves: list[tuple[FloatArray, FloatArray, dict]] = []
    for j, k in enumerate(pick):
        u, v = edges[k]
        label = (f"||xi|| {plot_text(ids[u])}-{plot_text(ids[v])}" if pick.size <= _LEGEND_NAMED
                 else ("edges ||xi_k(t)||" if j == 0 else None))
        colour = cmap(0.9 * j / max(pick.size - 1, 1))
        ax.plot(t[idx], np.maximum(xi[idx, k], _TINY), color=colour, lw=0.8, label=label)
        curves.append((t, np.maximum(xi[:, k], _TINY), {"color": colour, "lw": 0.6}))
    values = [xi[:, pick]] if pick.size else []
    if pick.size:
        worst = xi[:, follower_edges].max(axis=1)
        ax.plot(t[idx], np.maximum(worst[idx], _TINY), color=_TOTAL, lw=1.5,
                label="max over edges")
        curves.append((t, np.maximum(worst, _TINY), {"color": _TOTAL, "lw": 1.2}))
    stats = getattr(traj, "stats", None)
    if eps is None and stats is not None and law_uses_eps(getattr(stats, "law", "")):
        eps = float(getattr(stats, "regularization", 0.0) or 0.0)
    if eps is not None and eps > 0:
        ax.axhline(math.sqrt(eps), color=_LEADER, lw=0.9, ls=":",
                   label=f"sqrt(eps) = {math.sqrt(eps):.3g} (regularisation scale)")
        values.append(np.array([math.sqrt(eps)]))
    _log_y(ax)
    _positive_limits(ax, values, floor=1e-16)
    ax.set_xlim(float(t[0]), float(t[-1]))
    window = _inset_window(traj, inset)
    if window is not None and curves:
        _draw_inset(ax, curves, window)
    ax.set_xlabel("t")
    ax.set_ylabel("bearing error ||xi_k||")
    extra = "" if pick.size == follower_edges.size else (
        f" ({pick.size} of {follower_edges.size} edges shown)")
    _title(ax, title, "Bearing errors ||xi_k(t)||" + extra)
    _legend(ax, legend)
    return ax


def input_stats(trajectory: Any) -> dict[str, Any]:
    """Peak and RMS of the followers' inputs ``||u_i(t)||``.

    ``rms`` is ``sqrt((1/T) int_0^T (1/n_f) sum_i ||u_i(t)||^2 dt)``
    (trapezoidal rule on the output grid).

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run.

    Returns
    -------
    dict
        ``peak``, ``peak_robot`` (spec id), ``peak_time``, ``rms`` and
        ``per_robot``: ``(id, peak, time of peak, rms)`` per follower.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 1, 3)
    >>> u = np.array([[0, 2.0], [0, 1.0], [0, 0.0]])
    >>> s = input_stats(SimpleNamespace(t=t, x=np.zeros((3, 2, 2)), control=u, n_leaders=1,
    ...                                 ids=(1, 2), n=2))
    >>> s["peak"], s["peak_robot"], round(s["rms"], 4)
    (2.0, 2, 1.2247)
    """
    traj, _ = _trajectory(trajectory)
    t = np.asarray(traj.t, dtype=float)
    u = np.asarray(traj.control, dtype=float)[:, traj.n_leaders:]
    ids = _ids(traj)[traj.n_leaders:]
    if u.size == 0:
        return {"peak": 0.0, "peak_robot": None, "peak_time": 0.0, "rms": 0.0, "per_robot": []}
    span = float(t[-1] - t[0]) or 1.0
    safe = np.nan_to_num(u, nan=0.0)
    flat = int(np.argmax(safe))
    ti, ri = np.unravel_index(flat, u.shape)
    mean_sq = _trapezoid(np.mean(safe**2, axis=1), t) / span if t.size > 1 else \
        float(np.mean(safe**2))
    per = []
    for k in range(u.shape[1]):
        kt = int(np.argmax(safe[:, k]))
        rms_k = math.sqrt(_trapezoid(safe[:, k] ** 2, t) / span) if t.size > 1 else \
            float(abs(safe[0, k]))
        per.append((ids[k], float(safe[kt, k]), float(t[kt]), rms_k))
    return {"peak": float(safe[ti, ri]), "peak_robot": ids[ri], "peak_time": float(t[ti]),
            "rms": math.sqrt(float(mean_sq)), "per_robot": per}


def inputs(trajectory: Any, ax: Any = None, *, u_max: float | None = None,
           max_followers: int = MAX_PLOTTED_ROBOTS, log: bool = True,
           inset: bool | None = None, legend: str | None = "best",
           title: str | None = None) -> Any:
    """Control inputs ``||u_i(t)||`` per follower, with ``u_max`` as a line when set.

    Peak input decides whether the compensation term can run on hardware;
    :func:`input_stats` gives the peak and RMS.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run (a certificate supplies its spec's ``u_max``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    u_max : float, optional
        The input limit.
    max_followers : int
        Followers drawn individually.
    log : bool
        Logarithmic input axis.
    inset : bool, optional
        Zoom on a fast transient in an inset (None: when ``||e||`` falls to 5 %
        of ``||e(0)||`` within the first 10 % of the horizon).
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if cert is not None and u_max is None and cert.formation is not None:
        u_max = cert.formation.spec.u_max
    ax = _new_axes(ax)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    u = np.asarray(traj.control, dtype=float)
    nl, n = traj.n_leaders, traj.n
    shown = plotted_followers(nl, n, max_followers)
    colours = follower_colours(n - nl)
    ids = _ids(traj)
    floor = _TINY if log else 0.0
    curves: list[tuple[FloatArray, FloatArray, dict]] = []
    for j, k in enumerate(shown):
        label = (f"||u_{plot_text(ids[k])}(t)||" if shown.size <= _LEGEND_NAMED
                 else ("followers ||u_i(t)||" if j == 0 else None))
        ax.plot(t[idx], np.maximum(u[idx, k], floor), color=colours[k - nl], lw=0.9,
                label=label)
        curves.append((t, np.maximum(u[:, k], floor), {"color": colours[k - nl], "lw": 0.7}))
    values = [u[:, shown]]
    if u_max is not None:
        ax.axhline(u_max, color=_LEADER, lw=1.2, ls="--", label=f"u_max = {u_max:.4g}")
        values.append(np.array([u_max]))
    if log:
        _log_y(ax)
        _positive_limits(ax, values, floor=1e-12)
    else:
        top = max(float(np.nanmax(v)) for v in values if np.size(v)) if values else 1.0
        ax.set_ylim(0.0, 1.08 * top if top > 0 else 1.0)
    ax.set_xlim(float(t[0]), float(t[-1]))
    window = _inset_window(traj, inset)
    if window is not None and curves:
        _draw_inset(ax, curves, window, log=log)
    ax.set_xlabel("t")
    ax.set_ylabel("input norm ||u_i||")
    extra = "" if shown.size == n - nl else f" ({shown.size} of {n - nl} followers shown)"
    _title(ax, title, "Control inputs ||u_i(t)||" + extra)
    _legend(ax, legend)
    return ax


def min_pair_distance(trajectory: Any) -> FloatArray:
    """The smallest distance between any two robots (not only neighbours), per output time.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run.

    Returns
    -------
    ndarray, shape (T,)

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> x = np.array([[[0., 0.], [3., 0.], [0., 1.]]])
    >>> min_pair_distance(SimpleNamespace(t=np.zeros(1), x=x)).tolist()
    [1.0]
    """
    traj, _ = _trajectory(trajectory)
    x = np.asarray(traj.x, dtype=float)
    T, n, _p = x.shape
    if n < 2:
        return np.full(T, np.inf)
    if n <= 120:
        i, j = np.triu_indices(n, k=1)
        return np.linalg.norm(x[:, i] - x[:, j], axis=-1).min(axis=1)
    from scipy.spatial import cKDTree

    out = np.empty(T)
    for k in range(T):
        pts = x[k]
        if not np.all(np.isfinite(pts)):
            out[k] = np.nan
            continue
        d, _ = cKDTree(pts).query(pts, k=2)
        out[k] = float(d[:, 1].min())
    return out


def distances(trajectory: Any, ax: Any = None, *, sigma: float | None = None,
              collision: float | None = None, legend: str | None = "best",
              title: str | None = None) -> Any:
    """The smallest distance over all pairs of robots and over the sensing edges.

    Against Assumption 4's ``sigma`` and the collision distance
    (:func:`bearingcert.rigidity.graph.collision_distance`); the edge curve
    includes the dense check grid the integrator recorded.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run (a certificate supplies sigma and the collision distance).
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    sigma : float, optional
        Assumption 4's sigma.
    collision : float, optional
        The collision distance.
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if cert is not None:
        if sigma is None and cert.trajectory_report is not None:
            sigma = cert.trajectory_report.sigma
        if collision is None and cert.formation is not None:
            from bearingcert.rigidity.graph import collision_distance

            collision = collision_distance(cert.formation.targets, cert.formation.edges)
    ax = _new_axes(ax)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    pairs = min_pair_distance(traj)
    ax.plot(t[idx], pairs[idx], color=_PALETTE[1], lw=1.3, label="min over all pairs")
    st = np.asarray(getattr(traj, "step_times", np.zeros(0)), dtype=float)
    se = np.asarray(getattr(traj, "step_min_edge_length", np.zeros(0)), dtype=float)
    if st.size > t.size:
        si = np.unique(np.linspace(0, st.size - 1, min(st.size, 3 * MAX_POINTS))
                       .round().astype(int))
        ax.plot(st[si], se[si], color=_PALETTE[0], lw=1.1, label="min over sensing edges")
    else:
        ax.plot(t[idx], np.asarray(traj.min_edge_length)[idx], color=_PALETTE[0], lw=1.1,
                label="min over sensing edges")
    if sigma is not None and math.isfinite(sigma):
        ax.axhline(sigma, color=_LEADER, lw=1.0, ls="--", label=f"sigma = {sigma:.4g}")
    if collision is not None and collision > 0:
        ax.axhline(collision, color=_TOTAL, lw=1.0, ls=":",
                   label=f"collision distance = {collision:.3g}")
    top = float(np.nanmax(np.concatenate([pairs, np.asarray(traj.min_edge_length, float)])))
    ax.set_ylim(0.0, 1.1 * top if math.isfinite(top) and top > 0 else 1.0)
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("t")
    ax.set_ylabel("distance")
    _title(ax, title, "Smallest distances")
    _legend(ax, legend)
    return ax


def scale(trajectory: Any, ax: Any = None, *, S0: float | None = None,
          legend: str | None = "best", title: str | None = None) -> Any:
    """The formation scale ``S(t)`` against Assumption 2's ``S_0``.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run (a certificate supplies ``S_0``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    S0 : float, optional
        Assumption 2's bound.
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if cert is not None and S0 is None and cert.trajectory_report is not None:
        S0 = cert.trajectory_report.S0
    ax = _new_axes(ax)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    ax.plot(t[idx], np.asarray(traj.scale, dtype=float)[idx], color=_PALETTE[0], lw=1.3,
            label="S(t)")
    if S0 is not None and math.isfinite(S0):
        ax.axhline(S0, color=_LEADER, lw=1.0, ls="--", label=f"S0 = {S0:.4g}")
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("t")
    ax.set_ylabel("formation scale S")
    _title(ax, title, "Formation scale S(t) <= S0 (Assumption 2)")
    _legend(ax, legend)
    return ax


def comparison(trajectory: Any, plain: Any = None, ax: Any = None, *, quantity: str = "error",
               labels: tuple[str, str] = ("compensated law (3)", "plain bearing law"),
               legend: str | None = "best", title: str | None = None) -> Any:
    """Two laws on the same start overlaid: ``||e(t)||`` or the largest input.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The compensated run (a certificate supplies its plain-law run too).
    plain : Trajectory, optional
        The plain bearing law's run from the same start.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    quantity : {'error', 'input'}
        ``||e(t)||`` or ``max_i ||u_i(t)||``.
    labels : tuple of str
        Legend labels of the two runs.
    legend : str or None
        Legend location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if plain is None and cert is not None:
        runs = getattr(cert, "figure_runs", None)
        plain = None if runs is None else runs.other
    if plain is None:
        raise ArgumentError("comparison: no plain-law trajectory (pass plain=, or certify a "
                            "formation small enough for the overlay)")
    if quantity not in ("error", "input"):
        raise ArgumentError(f"quantity: expected 'error' or 'input', got {quantity!r}")
    ax = _new_axes(ax)
    for run, colour, style, label in ((traj, _TOTAL, "-", labels[0]),
                                      (plain, _PALETTE[1], "--", labels[1])):
        t = np.asarray(run.t, dtype=float)
        idx = plot_index(run)
        if quantity == "error":
            y = np.asarray(run.error_norm, dtype=float)
        else:
            y = np.asarray(run.control, dtype=float)[:, run.n_leaders:].max(axis=1) \
                if run.n > run.n_leaders else np.zeros(t.size)
        ax.plot(t[idx], np.maximum(y[idx], _TINY), color=colour, ls=style, lw=1.5, label=label)
    _log_y(ax)
    ys = [np.asarray(r.error_norm if quantity == "error" else
                     np.asarray(r.control)[:, r.n_leaders:], dtype=float) for r in (traj, plain)]
    _positive_limits(ax, ys)
    ax.set_xlabel("t")
    ax.set_ylabel("||e(t)||" if quantity == "error" else "max_i ||u_i(t)||")
    _title(ax, title, "Error norm: compensated vs plain" if quantity == "error"
           else "Largest input: compensated vs plain")
    _legend(ax, legend)
    return ax


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def gains(report: Any, ax: Any = None, *, spec_gains: tuple[float, float] | None = None,
          pareto: bool = True, legend: str | None = "outside", title: str | None = None) -> Any:
    """The gain plane ``(a, b)`` (log axes): the paper's kappa hyperbolas and the admissible region.

    The region is shaded where ``region.contains(a, b)`` holds (the gains the
    compensation-free proof certifies, with the margin and limits); the
    spec's gains are an X, the recommended ones a star, and with
    ``objective="pareto"`` the swept front is drawn.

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
    if region is not None:
        a_vals.extend(float(v) for v in region.a_limits if v > 0)
        b_vals.extend(float(v) for v in region.b_limits if v > 0)
    a_lo, a_hi = min(a_vals) / 4, max(a_vals) * 4
    b_lo, b_hi = min(b_vals) / 4, max(b_vals) * 4
    ax = _new_axes(ax)
    aa = np.geomspace(a_lo, a_hi, 160)
    if region is not None and not bool(region.empty):
        bb = np.geomspace(b_lo, b_hi, 160)
        A, B = np.meshgrid(aa, bb)
        inside = np.asarray(region.contains(A, B), dtype=float)
        if inside.any():
            ax.contourf(A, B, inside, levels=[0.5, 1.5], colors=[_PROVEN], alpha=0.25)
        threshold = region.threshold
        text = f"a b >= {threshold:.4g}, " if threshold is not None else ""
        ax.plot([], [], lw=8, color=_PROVEN, alpha=0.25,
                label=f"admissible (proof): {text}margin {region.margin:g}")
        bounds = region.boundary(160)
        box = bounds.get("limits")
        if box is not None and len(box):
            ax.plot(box[:, 0], box[:, 1], ":", color="0.3", lw=1.0, label="gain limits")
        effort = bounds.get("effort")
        if effort is not None and len(effort) >= 2:
            ax.plot(effort[:, 0], effort[:, 1], "-.", color="#9467bd", lw=1.0,
                    label="input limit u_max")
    for k, name, style in ((k1, "kappa1 (8)", "-"), (k2, "kappa2 (18)", "--")):
        if k is not None and k > 0:
            applies = (name.startswith("kappa2")) == moving
            ax.plot(aa, k / aa, style, color="k", lw=1.2 if applies else 0.8,
                    alpha=1.0 if applies else 0.5,
                    label=f"a b = {name} = {k:.4g}" + ("" if applies else " (does not apply)"))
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
    ax.set_xlabel("a")
    ax.set_ylabel("b")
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
    key, xlabel = ("bound_radius", "ultimate-bound radius") if moving else ("b", "b")
    ax = _new_axes(ax)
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
