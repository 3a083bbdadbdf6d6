"""Figures in space: the sensing graph on the targets, and the robots' paths."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.lines import Line2D


from bearingcert.reports.plots.style import (
    MAX_LABELLED_ROBOTS,
    MAX_PLOTTED_ROBOTS,
    _LEADER,
    _PALETTE,
    _coords,
    _edge_segments,
    _equal_space,
    _ids,
    _is_certificate,
    _legend,
    _new_axes,
    _segments,
    _title,
    _trajectory,
    _wrap_label,
    follower_colours,
    plot_index,
    plot_text,
    plotted_followers,
)

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate
    from bearingcert.model.loader import FormationLike

__all__ = [
    "topology",
    "trajectories",
]

def topology(formation: FormationLike | Certificate, ax: Any = None, *, labels: bool | None = None,
             legend: str | None = "best", title: str | None = None) -> Any:
    """The sensing graph on the target formation (as the paper's Fig. 1).

    Leaders are red stars, followers hollow circles, sensing edges grey
    lines; robots are numbered by their spec ids.

    Parameters
    ----------
    formation : Formation or Certificate or str or path-like
        The formation (a certificate's formation is used; a shipped formation's
        name or a spec file's path is loaded, :func:`bearingcert.model.as_formation`).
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
    from bearingcert.model.loader import as_formation

    f = as_formation(formation.formation if _is_certificate(formation) else formation)
    pos = np.asarray(f.targets, dtype=float)
    p, nl = f.dimension, f.n_leaders
    ax = _new_axes(ax, "3d" if p == 3 else None, legend=legend)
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
                 legend: str | None = "outside", title: str | None = None) -> Any:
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
        ``"outside"`` (right of the axes, clear of the data and the inset: the
        default), a matplotlib location (``"best"`` avoids the inset too), or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, _ = _trajectory(trajectory)
    x = np.asarray(traj.x, dtype=float)
    p, nl, n = traj.dimension, traj.n_leaders, traj.n
    ax = _new_axes(ax, "3d" if p == 3 else None, legend=legend)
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
               Line2D([], [], ls="none", marker="o", mfc="none", color="0.3",
                      label="start $x(0)$"),
               Line2D([], [], ls="none", marker="o", color="0.3", ms=4, label="end $x(T)$"),
               Line2D([], [], ls="none", marker="*", color=_LEADER, ms=10,
                      label="leader (path in red)" if moving else "leader (fixed)")]
    if targets:
        handles.append(Line2D([], [], color="0.55", ls="--", lw=0.8,
                              label="target formation at $T$"))
    if legend:
        kw = dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0) \
            if legend == "outside" else dict(loc=legend)
        if legend == "outside":
            for h in handles:
                h.set_label(_wrap_label(h.get_label()))
        ax.legend(handles=handles, **kw)
    extra = "" if shown.size == n - nl else f" ({shown.size} of {n - nl} followers shown)"
    _title(ax, title, f"Trajectories over [0, {float(traj.t[-1]):g}] s{extra}")
    return ax
