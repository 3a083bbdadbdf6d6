"""Figures over time: errors with the proven bound, bearing errors, inputs, distances, scale and
the comparison of two laws."""

from __future__ import annotations

import math
from typing import Any

import matplotlib
import matplotlib.style
import numpy as np

from bearingcert.dynamics.laws import law_uses_eps
from bearingcert.errors import ArgumentError
from bearingcert.types import FloatArray
from bearingcert.tolerances import FLOOR_FACTOR

from bearingcert.reports.plots.style import (
    MAX_PLOTTED_ROBOTS,
    MAX_POINTS,
    TIME_LABEL,
    _LEADER,
    _LEGEND_NAMED,
    _PALETTE,
    _PROVEN,
    _TINY,
    _TOTAL,
    _UNPROVEN,
    _draw_inset,
    _ids,
    _inset_window,
    _legend,
    _log_y,
    _new_axes,
    _positive_limits,
    _title,
    _trajectory,
    _trapezoid,
    figure_trajectory,
    follower_colours,
    plot_index,
    plot_math,
    plotted_followers,
    robot_symbol,
)

__all__ = [
    "errors",
    "bearing_errors",
    "inputs",
    "distances",
    "scale",
    "comparison",
    "input_stats",
    "min_pair_distance",
    "certificate_overlays",
]


def _plot_followers(ax: Any, traj: Any, t: FloatArray, idx: Any, series: FloatArray,
                    max_followers: int, symbol: str,
                    floor: float) -> tuple[Any, list[tuple[FloatArray, FloatArray, dict]]]:
    """Draw ``||symbol_i(t)||`` (``series[:, i]``, at least ``floor``) per plotted follower.

    Returns the followers drawn and their curves for the inset.
    """
    nl, n = traj.n_leaders, traj.n
    shown = plotted_followers(nl, n, max_followers)
    colours = follower_colours(n - nl)
    ids = _ids(traj)
    curves: list[tuple[FloatArray, FloatArray, dict]] = []
    for j, k in enumerate(shown):
        label = (robot_symbol(symbol, ids[k]) if shown.size <= _LEGEND_NAMED
                 else (plot_math(f"followers ||{symbol}_i(t)||") if j == 0 else None))
        ax.plot(t[idx], np.maximum(series[idx, k], floor), color=colours[k - nl], lw=0.9,
                label=label)
        curves.append((t, np.maximum(series[:, k], floor), {"color": colours[k - nl],
                                                            "lw": 0.7}))
    return shown, curves


def _finish_time_axes(ax: Any, traj: Any, t: FloatArray,
                      curves: list[tuple[FloatArray, FloatArray, dict]], inset: bool | None,
                      ylabel: str, heading: str, shown: tuple[int, int, str], title: str | None,
                      legend: str | None, *, log: bool = True) -> Any:
    """The common end of a time-series figure: limits, the inset, labels, title and legend.

    ``shown`` is ``(drawn, of, what)``: the title says ``(drawn of of what shown)`` when
    not all are drawn. No inset is drawn without curves.
    """
    ax.set_xlim(float(t[0]), float(t[-1]))
    window = _inset_window(traj, inset)
    if window is not None and curves:
        _draw_inset(ax, curves, window, log=log)
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(ylabel)
    drawn, total, what = shown
    extra = "" if drawn == total else f" ({drawn} of {total} {what} shown)"
    _title(ax, title, heading + extra)
    _legend(ax, legend)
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
        ``conditional`` (the paper-style radius, not guaranteed, or None), ``floor`` (the
        regularisation floor of the run, or None).
    """
    from bearingcert.certificate.promise import proven_bound

    cert = certificate
    traj = figure_trajectory(cert)
    proof = cert.proof
    out: dict[str, Any] = {"bound": None, "bound_t": None, "proven": False, "ball": None,
                           "entry_time": cert.entry_time, "conditional": None,
                           "floor": getattr(cert.trajectory_report, "floor", None)}
    if proof is None or traj is None:
        return out
    tt = np.asarray(traj.t if t is None else t, dtype=float)
    e0 = float(np.asarray(cert.trajectory.error_norm)[0]) if cert.trajectory is not None \
        else float(proof.ball.e0_norm)
    if cert.formation is not None:
        out["bound"] = proven_bound(cert.formation, proof, tt, e0)
        out["bound_t"] = tt
    out["proven"] = bool(proof.holds)
    sr = proof.start_radius
    if sr is not None:
        out["ball"] = sr.radius
    ap = getattr(cert.gains, "apriori", None)
    if ap is not None:
        r = getattr(getattr(ap, "sharpened", None), "radius", None)
        if r is not None and math.isfinite(r) and r > 0:
            out["conditional"] = float(r)
    return out


def errors(trajectory: Any, ax: Any = None, *, bound: FloatArray | None = None,
           bound_t: FloatArray | None = None, proven: bool | None = None,
           ball: float | None = None, entry_time: float | None = None,
           conditional: float | None = None, floor: Any = None, total: bool = True,
           max_followers: int = MAX_PLOTTED_ROBOTS, inset: bool | None = None,
           legend: str | None = "outside", title: str | None = None) -> Any:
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
    floor : Floor, optional
        The regularisation floor (:func:`bearingcert.checks.convergence.regularisation_floor`,
        numerical: where the regularised law settles); from a certificate by default.
    total : bool
        Draw ``||e(t)||`` (all robots stacked) in black.
    max_followers : int
        Followers drawn individually.
    inset : bool, optional
        Zoom on a fast transient in an inset (None: when ``||e||`` falls to 5 %
        of ``||e(0)||`` within the first 10 % of the horizon).
    legend : str or None
        ``"outside"`` (right of the axes, clear of the data and the inset: the
        default), a matplotlib location (``"best"`` avoids the inset too), or None.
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
        floor = over["floor"] if floor is None else floor
    ax = _new_axes(ax, legend=legend)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    errs = np.asarray(traj.errors, dtype=float)
    enorm = np.asarray(traj.error_norm, dtype=float)
    nl, n = traj.n_leaders, traj.n
    shown, curves = _plot_followers(ax, traj, t, idx, errs, max_followers, "e", _TINY)
    values = [errs[:, shown], enorm]
    if total:
        ax.plot(t[idx], np.maximum(enorm[idx], _TINY), color=_TOTAL, lw=1.8, label=plot_math("||e(t)||"))
        curves.append((t, np.maximum(enorm, _TINY), {"color": _TOTAL, "lw": 1.4}))
    if bound is not None:
        b = np.asarray(bound, dtype=float)
        bt = t if bound_t is None else np.asarray(bound_t, dtype=float)
        bi = np.unique(np.linspace(0, bt.size - 1, min(bt.size, MAX_POINTS)).round().astype(int))
        style = {"color": _PROVEN, "lw": 1.6} if proven else \
            {"color": _UNPROVEN, "lw": 1.3, "ls": "--"}
        ax.plot(bt[bi], np.maximum(b[bi], _TINY), **style,
                label=plot_math("proven bound on ||e(t)|| (all t >= 0)") if proven else
                "ball bound: NOT guaranteed (the proof does not cover this start)")
        curves.append((bt, np.maximum(b, _TINY), style))
        values.append(b[np.isfinite(b)])
    if ball is not None and math.isfinite(ball) and ball > 0:
        ax.axhline(ball, color=_PROVEN, lw=1.0, ls="-.",
                   label=plot_math(f"certified ball ||e|| < {ball:.4g} (proven: every start "
                                   "inside converges)"))
        values.append(np.array([ball]))
    if conditional is not None and math.isfinite(conditional) and conditional > 0:
        ax.axhline(conditional, color="#8250df", lw=1.0, ls=":",
                   label=f"paper-style radius {conditional:.4g}: NOT guaranteed (assumes no sliding)")
        values.append(np.array([conditional]))
    if floor is not None:
        ft, fv = np.asarray(floor.t, dtype=float), np.asarray(floor.value, dtype=float)
        ok = np.isfinite(fv) & (fv > 0)
        if ok.any():
            ax.plot(ft[ok], fv[ok], color="#6e7781", lw=1.1, ls=(0, (4, 2)),
                    label=plot_math("regularisation floor (frozen-time equilibrium; "
                                    f"converged: ||e(T)|| <= {FLOOR_FACTOR:g} x floor)"))
            values.append(fv[ok])
    if entry_time is not None and math.isfinite(entry_time):
        ax.axvline(entry_time, color=_PROVEN, lw=0.9, ls=":",
                   label=f"enters the certified ball ($t$ = {entry_time:.4g} s)")
    _log_y(ax)
    _positive_limits(ax, values)
    return _finish_time_axes(ax, traj, t, curves, inset, plot_math("error norm ||e_i(t)||"),
                             "Formation errors", (shown.size, n - nl, "followers"), title,
                             legend)


def bearing_errors(trajectory: Any, ax: Any = None, *, max_edges: int = MAX_PLOTTED_ROBOTS,
                   eps: float | None = None, inset: bool | None = None,
                   legend: str | None = "outside", title: str | None = None) -> Any:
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
        ``"outside"`` (right of the axes, clear of the data and the inset: the
        default), a matplotlib location (``"best"`` avoids the inset too), or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, _ = _trajectory(trajectory)
    ax = _new_axes(ax, legend=legend)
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
        label = (robot_symbol("xi", f"{ids[u]}-{ids[v]}") if pick.size <= _LEGEND_NAMED
                 else (plot_math("edges ||xi_k(t)||") if j == 0 else None))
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
                   label=plot_math(f"sqrt(eps) = {math.sqrt(eps):.3g} (regularisation scale)"))
        values.append(np.array([math.sqrt(eps)]))
    _log_y(ax)
    _positive_limits(ax, values, floor=1e-16)
    return _finish_time_axes(ax, traj, t, curves, inset, plot_math("bearing error ||xi_k(t)||"),
                             "Bearing errors", (pick.size, follower_edges.size, "edges"), title,
                             legend)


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
           inset: bool | None = None, legend: str | None = "outside",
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
        ``"outside"`` (right of the axes, clear of the data and the inset: the
        default), a matplotlib location (``"best"`` avoids the inset too), or None.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    traj, cert = _trajectory(trajectory)
    if cert is not None and u_max is None and cert.formation is not None:
        u_max = cert.formation.spec.u_max
    ax = _new_axes(ax, legend=legend)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    u = np.asarray(traj.control, dtype=float)
    nl, n = traj.n_leaders, traj.n
    shown, curves = _plot_followers(ax, traj, t, idx, u, max_followers, "u",
                                    _TINY if log else 0.0)
    values = [u[:, shown]]
    if u_max is not None:
        ax.axhline(u_max, color=_LEADER, lw=1.2, ls="--", label=plot_math(f"u_max = {u_max:.4g}"))
        values.append(np.array([u_max]))
    if log:
        _log_y(ax)
        _positive_limits(ax, values, floor=1e-12)
    else:
        top = max(float(np.nanmax(v)) for v in values if np.size(v)) if values else 1.0
        ax.set_ylim(0.0, 1.08 * top if top > 0 else 1.0)
    return _finish_time_axes(ax, traj, t, curves, inset, plot_math("input norm ||u_i(t)||"),
                             "Control inputs", (shown.size, n - nl, "followers"), title, legend,
                             log=log)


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
    (:func:`bearingcert.graph.collision_distance`); the edge curve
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
            from bearingcert.graph import collision_distance

            collision = collision_distance(cert.formation.targets, cert.formation.edges)
    ax = _new_axes(ax, legend=legend)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    pairs = min_pair_distance(traj)
    # the pairs wide and pale under the edges (dashed): both show where they coincide
    ax.plot(t[idx], pairs[idx], color=_PALETTE[1], lw=2.4, alpha=0.8, zorder=3,
            label="min over all pairs")
    st = np.asarray(getattr(traj, "step_times", np.zeros(0)), dtype=float)
    se = np.asarray(getattr(traj, "step_min_edge_length", np.zeros(0)), dtype=float)
    if st.size <= t.size:
        st, se = t[idx], np.asarray(traj.min_edge_length, dtype=float)[idx]
    else:
        si = np.unique(np.linspace(0, st.size - 1, min(st.size, 3 * MAX_POINTS))
                       .round().astype(int))
        st, se = st[si], se[si]
    ax.plot(st, se, color=_PALETTE[0], lw=1.1, ls=(0, (4, 2)), zorder=4,
            label="min over sensing edges")
    top = float(np.nanmax(np.concatenate([pairs, np.asarray(traj.min_edge_length, float)])))
    top = top if math.isfinite(top) and top > 0 else 1.0
    if sigma is not None and math.isfinite(sigma):
        # a wide translucent band behind the data, named at the right end below the line:
        # told apart from a distance curve that sits on it (a posterior sigma is its minimum)
        on_curve = bool(np.nanmin(se) - sigma <= 0.02 * top) if se.size else False
        ax.axhline(sigma, color=_LEADER, lw=5.0, alpha=0.3, zorder=1,
                   label=plot_math(f"sigma = {sigma:.4g}" + (
                       " (Assumption 4), on the edge curve" if on_curve else " (Assumption 4)")))
        ax.annotate(plot_math(f"sigma = {sigma:.4g}"), xy=(1.0, sigma),
                    xycoords=("axes fraction", "data"), xytext=(-4, -5),
                    textcoords="offset points", ha="right", va="top", color=_LEADER,
                    fontsize=7.5, zorder=5)
    if collision is not None and collision > 0:
        ax.axhline(collision, color=_TOTAL, lw=1.0, ls=":",
                   label=f"collision distance = {collision:.3g}")
    ax.set_ylim(0.0, 1.1 * top)
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel(TIME_LABEL)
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
    ax = _new_axes(ax, legend=legend)
    t = np.asarray(traj.t, dtype=float)
    idx = plot_index(traj)
    ax.plot(t[idx], np.asarray(traj.scale, dtype=float)[idx], color=_PALETTE[0], lw=1.3,
            label="$S(t)$")
    if S0 is not None and math.isfinite(S0):
        ax.axhline(S0, color=_LEADER, lw=1.0, ls="--", label=plot_math(f"S0 = {S0:.4g}"))
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel("formation scale $S$")
    _title(ax, title, plot_math("Formation scale S(t) <= S0 (Assumption 2)"))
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
    ax = _new_axes(ax, legend=legend)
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
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(plot_math("||e(t)||" if quantity == "error" else "max_i ||u_i(t)||"))
    _title(ax, title, "Error norm: compensated vs plain" if quantity == "error"
           else "Largest input: compensated vs plain")
    _legend(ax, legend)
    return ax
