"""The validated transient's figure: the enclosure tube over the simulated trajectory.

Kept beside :mod:`bearingcert.reports.plots` (not inside it) so the certificate kinds each
have their own drawing: this one draws :class:`~bearingcert.proofs.prefix.PrefixCertificate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from bearingcert.reports.plots import follower_colours

__all__ = ["prefix_tube"]


def prefix_tube(prefix: Any, formation: Any, ax: Any, *, trajectory: Any = None,
                legend: str | None = "outside", title: str | None = None) -> Any:
    """Draw the enclosure boxes of ``[0, T]`` per follower (2-D: the plane; 3-D: x1-x2).

    Parameters
    ----------
    prefix : PrefixCertificate
        The validated transient (with its enclosure).
    formation : Formation
        The formation (targets, leaders).
    ax : matplotlib Axes
        Where to draw.
    trajectory : Trajectory, optional
        The simulated run, drawn thin over ``[0, T]`` for comparison.
    legend : str or None
        ``"outside"``, a location, or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    enc = prefix.enclosure
    p, nl = formation.dimension, formation.n_leaders
    colours = follower_colours(formation.n_followers)
    lo, hi = np.asarray(enc.tube_lo), np.asarray(enc.tube_hi)
    for k in range(formation.n_followers):
        a, b = k * p, k * p + 1
        polys = [[(l[a], l[b]), (h[a], l[b]), (h[a], h[b]), (l[a], h[b])]
                 for l, h in zip(lo, hi)]
        ax.add_collection(PolyCollection(polys, facecolors=colours[k], edgecolors=colours[k],
                                         alpha=0.35, linewidths=0.6, zorder=2))
        ax.plot(enc.centres[:, a], enc.centres[:, b], color=colours[k], lw=0.6, zorder=3)
        ax.plot(*formation.targets[nl + k, :2], marker="+", color="0.3", ms=7, zorder=4)
    if trajectory is not None:
        t = np.asarray(trajectory.t)
        x = np.asarray(trajectory.x)[t <= enc.times[-1]]
        for k in range(formation.n_followers):
            ax.plot(x[:, nl + k, 0], x[:, nl + k, 1], color="k", lw=0.5, ls=":", zorder=5)
    ax.scatter(formation.targets[:nl, 0], formation.targets[:nl, 1], s=90, marker="*",
               color="tab:red", zorder=5)
    handles = [Line2D([], [], color=colours[0], lw=4, alpha=0.35,
                      label="enclosure on [0, T] (boxes per step)"),
               Line2D([], [], color="k", lw=0.5, ls=":", label="simulated path"),
               Line2D([], [], ls="none", marker="+", color="0.3", label="target")]
    if p == 2 and prefix.suffix is not None and prefix.suffix.radius and formation.n_followers == 1:
        ax.add_patch(Circle(formation.targets[nl, :2], prefix.suffix.radius, fill=False,
                            ls="--", color="tab:green", lw=0.9, zorder=1))
        handles.append(Line2D([], [], color="tab:green", ls="--",
                              label="pattern-certified ball"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    if legend:
        kw = (dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
              if legend == "outside" else dict(loc=legend))
        ax.legend(handles=handles, fontsize=7, **kw)
    state = ("reached T = %.4g" % prefix.T if prefix.stopped_at is None
             else "stopped at t = %.4g" % prefix.stopped_at)
    ax.set_title(title or f"Validated transient: {state}", fontsize=9)
    return ax
