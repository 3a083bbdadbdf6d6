"""The report's figure set: what each figure shows, its title, caption and size.

:func:`report_figures` returns :class:`ReportFigure` plans (nothing drawn
yet). A plan draws itself into a box of a figure with the public plotting
functions of :mod:`bearingcert.reports.plots` (the ``bearingcert.plot``
API), so the HTML figure (:func:`standalone`, rendered to SVG) and the PDF
page (the same box on an A4 page) show the same plot, each rendered once.
Layout is fixed margins in inches: no layout engine, no re-layout loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from bearingcert.reports import plots
from bearingcert.reports.plots import report_style
from bearingcert.dynamics.laws import law_label, law_uses_eps
from bearingcert.formatting import number

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["FIGURE_WIDTH", "ReportFigure", "report_figures", "standalone", "axes_in",
           "gains_figure"]

#: Width of every report figure, inches (the PDF page's text width).
FIGURE_WIDTH = 6.85
#: Right margin that holds a legend outside the axes, inches.
_LEGEND_ROOM = 2.45

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report, drawn on demand.

    Attributes
    ----------
    key : str
        Identifier (``errors``, ``inputs`` ...), the HTML id ``figure-<key>``
        and the file name of the separate SVG/PDF.
    title : str
        The title drawn in the figure (unique in the report).
    caption : str
        The caption, with its numbers.
    height : float
        Height in inches (width :data:`FIGURE_WIDTH`).
    draw : callable
        ``draw(fig, box)`` draws into ``box = (x, y, w, h)`` inches of ``fig``.
    """

    key: str
    title: str
    caption: str
    height: float
    draw: Callable[[Figure, Box], None]


def _lean(ax: Any) -> Any:
    """At most about five labelled ticks on a linear axis (each tick is several artists)."""
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "linear":
            axis.set_major_locator(MaxNLocator(nbins=5))
    return ax


def axes_in(fig: Figure, box: Box, *, left: float = 0.72, right: float = 0.18,
            bottom: float = 0.48, top: float = 0.32, projection: str | None = None) -> Any:
    """An Axes inside ``box`` (inches) with fixed margins for its labels.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    box : tuple of float
        ``(x, y, width, height)`` in inches from the figure's lower left corner.
    left, right, bottom, top : float
        Margins inside the box, inches.
    projection : str, optional
        ``"3d"`` for a 3-D Axes.

    Returns
    -------
    matplotlib.axes.Axes
    """
    W, H = fig.get_size_inches()
    x, y, w, h = box
    rect = [(x + left) / W, (y + bottom) / H, max(w - left - right, 0.5) / W,
            max(h - bottom - top, 0.5) / H]
    ax = fig.add_axes(rect, projection=projection)
    return ax if projection == "3d" else _lean(ax)


def _split(box: Box, parts: int, gap: float = 0.0) -> list[Box]:
    x, y, w, h = box
    width = (w - gap * (parts - 1)) / parts
    return [(x + k * (width + gap), y, width, h) for k in range(parts)]


def _box_title(fig: Figure, box: Box, text: str) -> Box:
    W, H = fig.get_size_inches()
    x, y, w, h = box
    fig.text((x + w / 2) / W, (y + h - 0.05) / H, text, ha="center", va="top",
             fontsize=10, weight="bold")
    return (x, y, w, h - 0.28)


def standalone(plan: ReportFigure) -> Figure:
    """The plan drawn on its own figure (for the HTML and the separate files).

    Parameters
    ----------
    plan : ReportFigure
        The figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    with report_style():
        fig = Figure(figsize=(FIGURE_WIDTH, plan.height))
        plan.draw(fig, (0.0, 0.0, FIGURE_WIDTH, plan.height))
    return fig


def gains_figure(report: Any) -> Figure:
    """The gain plane of a gain analysis, and its Pareto front below it when it has one.

    The figure of ``bearingcert gains --plot FILE``: the (a, b) plane of
    :func:`bearingcert.reports.plots.gains` and, for ``objective="pareto"``,
    the front of :func:`bearingcert.reports.plots.pareto`, each with its
    legend outside the data (fixed margins, no layout engine).

    Parameters
    ----------
    report : GainReport
        The gain analysis (:func:`bearingcert.gains.analyze.analyze_gains`).

    Returns
    -------
    matplotlib.figure.Figure
        A bare Figure (save it with ``fig.savefig``), drawn inside :func:`report_style`.
    """
    front = bool(plots.pareto_front(report))
    height = 3.3 * (2 if front else 1)
    with report_style():
        fig = Figure(figsize=(FIGURE_WIDTH, height))
        plots.gains(report, axes_in(fig, (0.0, height - 3.3, FIGURE_WIDTH, 3.3),
                                    right=_LEGEND_ROOM + 0.35), legend="outside")
        if front:
            plots.pareto(report, axes_in(fig, (0.0, 0.0, FIGURE_WIDTH, 3.3),
                                         right=_LEGEND_ROOM + 0.35), legend="outside")
    return fig


def _num(x: Any, digits: int = 4) -> str:
    return number(x, digits, scientific=True, unconvertible="missing")


def report_figures(certificate: Certificate) -> list[ReportFigure]:
    """The figures of a certificate's report, in report order.

    Parameters
    ----------
    certificate : Certificate
        The certificate (formation, trajectory, gain report, proof).

    Returns
    -------
    list of ReportFigure
        ``topology``, ``gains``, ``trajectories``, ``errors``,
        ``bearing_errors``, ``inputs``, ``distances``, ``comparison``; those that
        cannot be drawn (no trajectory, no gain plane, no second run) are left out.
    """
    cert = certificate
    f = cert.formation
    out: list[ReportFigure] = []
    p3 = f.dimension == 3
    topo_title = f"Sensing graph on the target formation: n = {f.n}, m = {f.m}"
    numbered = ("robots numbered by their spec ids" if f.n <= plots.MAX_LABELLED_ROBOTS
                else f"robots not numbered (more than {plots.MAX_LABELLED_ROBOTS})")

    def draw_topology(fig: Figure, box: Box) -> None:
        ax = axes_in(fig, box, right=1.6, projection="3d" if p3 else None,
                     left=0.2 if p3 else 0.72, bottom=0.1 if p3 else 0.48)
        plots.topology(f, ax, legend="outside", title=topo_title)

    out.append(ReportFigure("topology", topo_title, "Leaders red stars, followers circles, sensing "
                            f"edges grey; {numbered}.", 3.9 if p3 else 3.3, draw_topology))

    rep = cert.gains
    kappa = None if rep is None else (rep.kappa2 if f.moving_leaders else rep.kappa1)
    if rep is not None and kappa is not None and math.isfinite(kappa) and kappa > 0:
        def draw_gains(fig: Figure, box: Box) -> None:
            plots.gains(rep, axes_in(fig, box, right=_LEGEND_ROOM + 0.35), legend="outside",
                        title="Gains: the (a, b) plane")

        out.append(ReportFigure("gains", "Gains: the (a, b) plane", _gains_caption(cert), 3.3,
                                draw_gains))

    traj = plots.figure_trajectory(cert) if cert.trajectory is not None else None
    if traj is None:
        return out
    runs = getattr(cert, "figure_runs", None)
    dense = runs is not None and runs.dense is not None
    partial = "" if cert.trajectory_complete else "PARTIAL: the run up to the integration failure. "
    grid = (f" Drawn from the same simulation re-run on a {len(traj.t)}-point output grid (same "
            "integrator and tolerances) so that fast transients are curves." if dense else "")
    T = float(traj.t[-1])
    traj_title = f"Trajectories over [0, {T:g}] s"

    def draw_trajectories(fig: Figure, box: Box) -> None:
        ax = axes_in(fig, box, right=_LEGEND_ROOM, projection="3d" if p3 else None,
                     left=0.2 if p3 else 0.72, bottom=0.1 if p3 else 0.48)
        plots.trajectories(traj, ax, legend="outside", title=traj_title)

    moving = " and paths" if f.moving_leaders else ""
    out.append(ReportFigure(
        "trajectories", traj_title, partial + "One colour per follower (its id at the start): hollow "
        f"circle x(0), dot x(T); leaders red stars{moving}; dashed: the target formation at "
        f"t = {T:g} s. Equal axis scaling." + grid, 4.3 if p3 else 3.9, draw_trajectories))

    over = plots.certificate_overlays(cert)
    if over["bound"] is None:
        bound_text = "There is no invariant ball for this formation, so no bound is drawn."
    elif over["proven"]:
        route = getattr(cert.proof, "certified_by", None) or "the proof"
        bound_text = f"Green: the proven bound on ||e(t)|| for all t >= 0 ({route})."
    else:
        bound_text = ("Grey dashed: the invariant ball's bound evaluated from this start, NOT "
                      "guaranteed (the proof does not cover the start).")
    if over["ball"] is not None:
        bound_text += f" Dash-dot: the certified ball ||e|| < {_num(over['ball'])} (proven)."
    if over["conditional"] is not None:
        bound_text += (" Dotted: the paper-style (sharpened) radius, conditional on no sliding, "
                       "NOT guaranteed.")

    def draw_errors(fig: Figure, box: Box) -> None:
        plots.errors(cert, axes_in(fig, box, right=_LEGEND_ROOM), legend="outside",
                     title="Formation errors")

    out.append(ReportFigure(
        "errors", "Formation errors", partial + "Log axis; per follower in its "
        "colour, ||e(t)|| (all robots) in black. " + bound_text, 3.4, draw_errors))

    q = getattr(cert.proof, "prefix", None)
    # drawn when the enclosure reached T: where one stops, the float centre's last digits (not
    # bit-reproducible across processes) would make the figure differ run to run; its figures
    # are in the proof section
    if (q is not None and q.attempted and q.enclosure is not None and q.stopped_at is None
            and len(q.enclosure.tube_lo)):
        from bearingcert.reports.transient import prefix_tube

        state = (f"reached T = {_num(q.T)}" if q.stopped_at is None
                 else f"stopped at t = {_num(q.stopped_at)} (T = {_num(q.T)})")
        tube_title = f"Validated transient: the enclosure, {state}"

        def draw_tube(fig: Figure, box: Box) -> None:
            prefix_tube(q, f, axes_in(fig, box, right=_LEGEND_ROOM), trajectory=traj,
                        title=tube_title)

        out.append(ReportFigure(
            "prefix", tube_title, "Boxes: a rigorous enclosure of every follower's position on "
            "each validation step (ball arithmetic), followers in their colours; dotted: the "
            "simulated path; + the targets" + ("; dashed green: the pattern-certified ball the "
                                              "enclosure must reach at T" if f.n_followers == 1
                                              else "") + ". Equal axis scaling.",
            3.6, draw_tube))

    eps = float(cert.simulation.settings.regularization)
    m_f = int(np.sum((np.asarray(f.edges)[:, 0] >= f.n_leaders)
                     | (np.asarray(f.edges)[:, 1] >= f.n_leaders)))

    def draw_bearing(fig: Figure, box: Box) -> None:
        plots.bearing_errors(traj, axes_in(fig, box, right=_LEGEND_ROOM), legend="outside",
                             title="Bearing errors")

    sliding = _sliding_edges(traj, eps)
    slide_text = (f" {sliding} of {m_f} follower edges spend time below 10 sqrt(eps): sliding on "
                  "xi = 0, where the compensation term is switched off by the regularisation."
                  if sliding else "")
    out.append(ReportFigure(
        "bearing_errors", "Bearing errors", partial + "The quantity the law acts on, "
        f"per edge with a follower (m_f = {m_f}), log axis; black: the largest." + (
            f" Red dotted: sqrt(eps) = {_num(math.sqrt(eps))}." if eps > 0 and
            law_uses_eps(cert.simulation.settings.law) else "") + slide_text, 3.0, draw_bearing))

    stats = plots.input_stats(traj)
    u_max = f.spec.u_max

    def draw_inputs(fig: Figure, box: Box) -> None:
        plots.inputs(traj, axes_in(fig, box, right=_LEGEND_ROOM), u_max=u_max,
                     legend="outside", title="Control inputs")

    limit = (f"u_max = {_num(u_max)} (dashed)" if u_max is not None
             else "the spec sets no u_max")
    out.append(ReportFigure(
        "inputs", "Control inputs", partial + f"Peak ||u_i|| = {_num(stats['peak'])} "
        f"(robot {stats['peak_robot']}, t = {_num(stats['peak_time'])}); RMS "
        f"{_num(stats['rms'])} (sqrt of the time average of (1/n_f) sum_i ||u_i||^2); {limit}. "
        "Log axis.", 3.0, draw_inputs))

    trep = cert.trajectory_report
    sigma = None if trep is None else trep.sigma
    S0 = None if trep is None else trep.S0
    from bearingcert.graph import collision_distance

    collide = collision_distance(f.targets, f.edges)
    min_pairs = float(np.nanmin(plots.min_pair_distance(traj)))

    def draw_distances(fig: Figure, box: Box) -> None:
        inner = _box_title(fig, box, "Distances and scale")
        left, right = _split(inner, 2, gap=0.1)
        plots.distances(traj, axes_in(fig, left), sigma=sigma, collision=collide,
                        legend="best", title="Smallest distances (Assumption 4)")
        plots.scale(traj, axes_in(fig, right), S0=S0, legend="best",
                    title=plots.plot_math("Formation scale S(t) (Assumption 2)"))

    src = "" if trep is None else f" ({trep.sigma_source})"
    out.append(ReportFigure(
        "distances", "Distances and scale", partial + "Left: the smallest distance over all "
        f"pairs of robots (min {_num(min_pairs)}) and over the sensing edges (dense check grid), "
        f"against sigma = {_num(sigma)}{src} and the collision distance {_num(collide)}. Right: "
        f"S(t) against S0 = {_num(S0)}. Sampled along the run: evidence, not proof.", 3.1,
        draw_distances))

    if runs is not None and runs.other is not None:
        other_label = law_label(runs.other_law)
        this_label = law_label(cert.simulation.settings.law) + (
            ", certified" if cert.verdict == "certified" else ", the spec's law")
        base = runs.dense if runs.dense is not None else cert.trajectory
        labels = (this_label, other_label)

        def draw_comparison(fig: Figure, box: Box) -> None:
            inner = _box_title(fig, box, "Compensated law (3) vs the plain bearing law")
            left, right = _split(inner, 2, gap=0.1)
            plots.comparison(base, runs.other, axes_in(fig, left), quantity="error",
                             labels=labels, title=plots.plot_math("||e(t)||"))
            plots.comparison(base, runs.other, axes_in(fig, right), quantity="input",
                             labels=labels, title=plots.plot_math("max_i ||u_i(t)||"))

        fail = "" if runs.other_failure is None else (
            f" The {other_label} run stopped early: {runs.other_failure}.")
        this_final = float(base.error_norm[-1])
        other_final = float(runs.other.error_norm[-1])
        out.append(ReportFigure(
            "comparison", "Compensated law (3) vs the plain bearing law",
            f"The same start under both laws (same integrator and tolerances): final ||e|| = "
            f"{_num(this_final)} ({this_label}) against {_num(other_final)} ({other_label}); "
            "right: the largest input. For the figures only: the other run is not part of the "
            "verdict." + fail, 2.9, draw_comparison))
    return out


def _gains_caption(cert: Certificate) -> str:
    """The gain plane's caption: what :func:`bearingcert.reports.plots.gains` draws, no more."""
    f, rep = cert.formation, cert.gains
    parts = plots.gains_parts(rep)
    which = "kappa2 (18) applies (moving leaders)" if f.moving_leaders \
        else "kappa1 (8) applies (fixed leaders)"
    region = rep.region
    said = ["Log axes. " + (
        "Shaded: the gains the compensation-free proof certifies from this start (margin and "
        "limits included)" if parts["shaded"] else
        f"No region is shaded: no gains in the limits are certified from this start "
        f"({region.reason})")]
    if parts["limits"]:
        source = "the spec's" if region.limits_source == "spec" else "the default"
        said.append(f"dotted box: {source} gain limits")
    if parts["floor"]:
        said.append(f"blue: the invariant ball's floor a >= {_num(region.a_floor)} (the proof)")
    if parts["cap"]:
        said.append(f"gold: the certificate's cap b <= {_num(region.b_limits[1])}")
    if parts["effort"]:
        said.append("dash-dot: the input limit u_max")
    said.append(f"black: the paper's hyperbolas a b = kappa, {which}, evaluated with the sigma "
                "and S0 they assume (not a proof)")
    said.append("X the spec's gains")
    if parts["recommended"]:
        said.append("star the recommended ones")
    if parts["front"]:
        said.append("the Pareto front of rate against the bound radius" if f.moving_leaders
                    else "the Pareto sweep of rate against b")
    return "; ".join(said) + "."


def _sliding_edges(traj: Any, eps: float) -> int:
    """Follower edges whose bearing error stays below ``10 sqrt(eps)`` for a stretch."""
    if not eps > 0:
        return 0
    xi = np.asarray(traj.xi_norm, dtype=float)
    edges = np.asarray(traj.edges).reshape(-1, 2)
    nl = traj.n_leaders
    fe = (edges[:, 0] >= nl) | (edges[:, 1] >= nl)
    low = xi[:, fe] < 10 * math.sqrt(eps)
    # at least 5 consecutive output points, so one crossing does not count
    count = 0
    for k in range(low.shape[1]):
        run = best = 0
        for v in low[:, k]:
            run = run + 1 if v else 0
            best = max(best, run)
        count += best >= 5
    return int(count)
