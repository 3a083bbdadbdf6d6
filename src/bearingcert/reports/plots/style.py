"""The report figures' common ground: style, colours, subsampling and axis helpers."""

from __future__ import annotations

import io
import math
import re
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
from matplotlib.patches import Rectangle

from bearingcert.checks.trajectory import transient_end
from bearingcert.errors import ArgumentError
from bearingcert.formatting import math_text
from bearingcert.types import FloatArray

__all__ = [
    "RC_PARAMS",
    "report_style",
    "MAX_PLOTTED_ROBOTS",
    "MAX_LABELLED_ROBOTS",
    "MAX_POINTS",
    "plot_index",
    "transient_time",
    "follower_colours",
    "figure_trajectory",
    "figure_svg",
    "plot_text",
    "plot_math",
    "robot_symbol",
    "TIME_LABEL",
    "time_text",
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
#: The time axis of every figure (the spec's time is in seconds).
TIME_LABEL = "time $t$ (s)"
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


def plot_math(text: str) -> str:
    """A figure label with its mathematics rendered (mathtext), the rest as plain text.

    The symbols are those of :data:`bearingcert.formatting.SYMBOLS` (the
    table ``Certificate.to_latex`` uses too), written in their plain spelling
    here (``"sigma = 1"``, ``"||e(t)||"``); any other ``$`` or backslash is
    escaped, so numbers and spec text print as they are.

    Parameters
    ----------
    text : str
        The label in plain spelling.

    Returns
    -------
    str

    Examples
    --------
    >>> print(plot_math("u_max = 5"))
    $u_{\\max}$ = 5
    """
    return math_text(text, escape=plot_text)


def robot_symbol(symbol: str, rid: object, argument: str = "(t)") -> str:
    """``||symbol_id(t)||`` in mathtext for one robot or edge (``$\\|e_{3}(t)\\|$``).

    Parameters
    ----------
    symbol : str
        ``e``, ``u`` or ``xi``.
    rid : object
        The spec id (subscript; upright); an id mathtext cannot hold is written plainly.
    argument : str
        What follows the subscript inside the norm.

    Returns
    -------
    str

    Examples
    --------
    >>> print(robot_symbol("e", 3))
    $\\|e_{\\mathrm{3}}(t)\\|$
    >>> print(robot_symbol("u", "a b"))
    ||u_a b(t)||
    """
    text = str(rid)
    head = "\\xi" if symbol == "xi" else symbol
    if text and all(ch.isascii() and (ch.isalnum() or ch in "-") for ch in text):
        return f"$\\|{head}_{{\\mathrm{{{text}}}}}{argument}\\|$"
    return plot_text(f"||{symbol}_{text}{argument}||")


def time_text(t: float) -> str:
    """A time for a figure: ``"t = 0.413 s"`` (mathtext ``t``).

    Parameters
    ----------
    t : float
        Seconds.

    Returns
    -------
    str

    Examples
    --------
    >>> time_text(0.41256)
    '$t$ = 0.413 s'
    """
    return f"$t$ = {t:.3g} s"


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


def _new_axes(ax: Any, projection: str | None = None, size: tuple[float, float] | None = None,
              legend: str | None = None):
    """The Axes to draw on: ``ax``, or a new figure's (wider for a legend outside the data)."""
    size = size or ((8.4, 4.4) if legend == "outside" else (6.4, 4.4))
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
    """Wrap a legend entry, never inside a ``$...$`` (a split would break its mathtext)."""
    parts = re.split(r"((?<!\\)\$.*?(?<!\\)\$)", text)
    glued = "".join(p.replace(" ", "\0") if p.startswith("$") else p for p in parts)
    lines = textwrap.wrap(glued, width=width, break_on_hyphens=False)
    return "\n".join(lines).replace("\0", " ") or text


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
    # an invisible box where the inset is, in data coordinates: a legend placed "best" avoids
    # it as it avoids the data (matplotlib's search sees the parent's patches, not its insets)
    (x0, y0), (x1, y1) = (ax.transAxes + ax.transData.inverted()).transform(
        [(rect[0], rect[1]), (rect[0] + rect[2], rect[1] + rect[3])])
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, visible=False, gid="inset-area",
                           label="_inset"))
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
    ins.set_title(f"zoom: $t \\in [0, {window:.3g}]$ s", fontsize=6.5)
    ins.grid(True, alpha=0.3)
    return ins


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
