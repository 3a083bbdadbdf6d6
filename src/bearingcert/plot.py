"""Plots from the API (``bearingcert.plot``): each function draws on an Axes and returns it.

In the style of python-control's response plots: the first argument is a
:class:`~bearingcert.simulation.trajectory.Trajectory` or a
:class:`~bearingcert.certificate.model.Certificate`, ``ax=None`` makes a
new figure, and the reports draw every figure with these same functions::

    import bearingcert as bc
    cert = bc.certify(bc.load_formation("square"))
    bc.plot.trajectories(cert)          # paths, target formation dashed, leaders red stars
    bc.plot.errors(cert)                # ||e_i(t)||, the proven bound, the certified ball
    bc.plot.bearing_errors(cert)        # ||xi_k(t)||
    bc.plot.inputs(cert)                # ||u_i(t)||, u_max
    bc.plot.distances(cert)             # smallest distance over all pairs and over edges
    bc.plot.scale(cert)                 # S(t) against S0
    bc.plot.comparison(cert)            # law (3) against the plain bearing law
    bc.plot.gains(cert)                 # the (a, b) plane
    bc.plot.pareto(gain_report)         # the Pareto front (objective='pareto')
    bc.plot.topology(cert.formation)    # the sensing graph
    anim = bc.animate(cert)             # HTML(anim.to_jshtml()) in a notebook

The implementation is :mod:`bearingcert.reports.plots`; this module never
imports pyplot, never selects a backend and leaves ``rcParams`` alone.
"""

from __future__ import annotations

from bearingcert.reports.animation import animate, save_animation
from bearingcert.reports.plots import (
    bearing_errors,
    comparison,
    distances,
    errors,
    gains,
    input_stats,
    inputs,
    min_pair_distance,
    pareto,
    scale,
    topology,
    trajectories,
    transient_time,
)

__all__ = [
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
    "animate",
    "save_animation",
    "input_stats",
    "min_pair_distance",
    "transient_time",
]
