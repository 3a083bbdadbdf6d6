"""The plotting API (``bearingcert.plot``): matplotlib Axes from bearingcert's results.

Each function draws one quantity on an Axes and returns it, in the style of
python-control's response plots::

    import bearingcert as bc
    cert = bc.certify(bc.load_formation("square"))
    ax = bc.plot.errors(cert)                    # ||e_i(t)||, the proven bound, the ball
    bc.plot.trajectories(cert.trajectory, ax=my_ax)

* The first argument is a :class:`~bearingcert.simulation.trajectory.Trajectory`
  or a :class:`~bearingcert.certificate.model.Certificate` (its trajectory,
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

The figures live in :mod:`~bearingcert.reports.plots.geometry` (space),
:mod:`~bearingcert.reports.plots.time_series` (time) and
:mod:`~bearingcert.reports.plots.gain_plane` (gains), on the common ground of
:mod:`~bearingcert.reports.plots.style`; this package re-exports them.
"""

from __future__ import annotations

from bearingcert.reports.plots.style import (
    RC_PARAMS,
    report_style,
    MAX_PLOTTED_ROBOTS,
    MAX_LABELLED_ROBOTS,
    MAX_POINTS,
    plot_index,
    transient_time,
    follower_colours,
    figure_trajectory,
    figure_svg,
    plot_text,
    plot_math,
    robot_symbol,
    TIME_LABEL,
    time_text,
    plotted_followers,
)
from bearingcert.reports.plots.geometry import (
    topology,
    trajectories,
)
from bearingcert.reports.plots.time_series import (
    errors,
    bearing_errors,
    inputs,
    distances,
    scale,
    comparison,
    input_stats,
    min_pair_distance,
    certificate_overlays,
)
from bearingcert.reports.plots.gain_plane import (
    gains,
    pareto,
    pareto_front,
    gains_parts,
)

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
    "gains_parts",
    "input_stats",
    "min_pair_distance",
    "plot_index",
    "transient_time",
    "follower_colours",
    "certificate_overlays",
    "figure_trajectory",
    "figure_svg",
    "plot_text",
    "plot_math",
    "robot_symbol",
    "TIME_LABEL",
    "time_text",
    "plotted_followers",
]
