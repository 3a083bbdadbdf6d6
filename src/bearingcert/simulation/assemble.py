"""Trajectories from integrated positions, shared by every continuous back end.

The CasADi route (:mod:`bearingcert.simulation.integrate`) and the ``cvode``
back end (:mod:`bearingcert.simulation.cvode_backend`) and SciPy's
(:mod:`bearingcert.simulation.scipy_backend`) integrate in their own ways and
meet here: the targets along the run (fixed or moving leaders), the fine
grid's scale and edge lengths, the derived series of a :class:`Trajectory`,
and the words for a solver's failure codes and for a collision.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bearingcert.graph import edge_lengths, formation_scale
from bearingcert.simulation.closedloop import ClosedLoop, target_bearings
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.symbolic.expressions import TIME
from bearingcert.model.formation import Formation, leader_displacement
from bearingcert.symbolic.backends import NUMPY_OPS, sympy_to_backend
from bearingcert.types import FloatArray

__all__ = [
    "REASONS",
    "target_trajectory",
    "step_summary",
    "derived_series",
    "assemble_trajectory",
    "finish_trajectory",
    "collision_message",
]

#: What SUNDIALS' failure codes mean (CVODES, IDAS, CVODE), for the failure messages.
REASONS = {
    "TOO_MUCH_WORK": "too much work: the step limit (max_steps = {max_steps} per output "
    "interval) was reached",
    "TOO_MUCH_ACC": "the requested accuracy cannot be reached",
    "ERR_FAILURE": "error test failed repeatedly (step size collapsed)",
    "CONV_FAILURE": "the Newton iteration failed to converge repeatedly",
    "LSETUP_FAIL": "the linear solver setup failed",
    "LSOLVE_FAIL": "the linear solve failed",
    "RHSFUNC_FAIL": "the right-hand side failed",
    "REPTD_RHSFUNC_ERR": "the right-hand side failed repeatedly",
    "RES_FAIL": "the residual failed",
    "REP_RES_ERR": "the residual failed repeatedly",
}


def target_trajectory(
    formation: Formation, t: FloatArray, positions: FloatArray
) -> tuple[FloatArray, str]:
    """Return the targets ``x*(t)`` along a trajectory.

    Fixed leaders: ``x*`` is constant. Moving leaders: ``x*(t) = x*(0) + d(t)``
    with ``d`` the closed-form integral of ``v`` when sympy finds one, else
    the integrated displacement of the first leader.

    Parameters
    ----------
    formation : Formation
        The formation.
    t : ndarray, shape (T,)
        Times.
    positions : ndarray, shape (T, n, p)
        Positions along the trajectory (used only for the fallback).

    Returns
    -------
    targets : ndarray, shape (T, n, p)
    method : str
        How they were obtained.
    """
    t = np.asarray(t, dtype=float)
    base = np.broadcast_to(formation.targets, (t.size, *formation.targets.shape))
    if not formation.moving_leaders:
        return np.array(base), "fixed leaders: constant targets"
    d = leader_displacement(formation)
    if d is not None:
        cols = [np.broadcast_to(np.asarray(sympy_to_backend(e, {TIME: t}, NUMPY_OPS), float),
                                t.shape) for e in d]
        disp = np.stack(cols, axis=-1)
        method = "x*(0) + closed-form integral of v(t) (sympy)"
    else:
        disp = positions[:, 0, :] - positions[0, 0, :]
        method = "x*(0) + integrated displacement of the first leader"
    return base + disp[:, None, :], method


def step_summary(positions: FloatArray, edges: np.ndarray) -> tuple[FloatArray, FloatArray]:
    """The formation scale ``S`` and the smallest edge length at each of a set of positions.

    Parameters
    ----------
    positions : ndarray, shape (K, n, p)
    edges : ndarray, shape (m, 2)

    Returns
    -------
    scale, min_edge_length : ndarray, shape (K,)
    """
    scale = np.atleast_1d(formation_scale(positions))
    if edges.shape[0]:
        lengths = edge_lengths(positions, edges).min(axis=-1)
    else:
        lengths = np.full(positions.shape[0], np.inf)
    return scale, np.atleast_1d(lengths)


def derived_series(formation: Formation, t: FloatArray, x: FloatArray) -> dict[str, Any]:
    """The series and identity fields a :class:`Trajectory` derives from its positions.

    Targets along the run (and how they were evaluated), errors and their norm, the scale,
    the edge lengths and their minimum, ``||xi_k||``, and the formation's ids, leaders,
    edges, name, hash and whether its leaders move: the keyword arguments of
    :class:`Trajectory` that every back end computes the same way.

    Parameters
    ----------
    formation : Formation
        The formation that was integrated.
    t : ndarray, shape (T,)
        Output times.
    x : ndarray, shape (T, n, p)
        Positions at ``t``.

    Returns
    -------
    dict
        Keyword arguments of :class:`Trajectory`.
    """
    f = formation
    targets, method = target_trajectory(f, t, x)
    err = np.linalg.norm(x - targets, axis=-1)
    y = x[:, f.edges[:, 1], :] - x[:, f.edges[:, 0], :]
    lengths = np.linalg.norm(y, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = y / lengths[..., None]
    xi = np.linalg.norm(z - target_bearings(f)[None], axis=-1) if f.m else np.zeros((t.size, 0))
    return {
        "targets": targets,
        "errors": err,
        "error_norm": np.sqrt((err**2).sum(axis=1)),
        "scale": np.atleast_1d(formation_scale(x)),
        "min_edge_length": lengths.min(axis=1) if f.m else np.full(t.size, np.inf),
        "edge_lengths": lengths,
        "xi_norm": xi,
        "ids": f.ids,
        "n_leaders": f.n_leaders,
        "edges": f.edges,
        "formation_name": f.name,
        "sha256": f.sha256,
        "moving_leaders": f.moving_leaders,
        "target_method": method,
    }


def assemble_trajectory(
    loop: ClosedLoop,
    t: FloatArray,
    positions: FloatArray,
    step_times: FloatArray,
    step_scale: FloatArray,
    step_min_edge_length: FloatArray,
    step_source: str,
    stats: SolverStats,
    gains: FloatArray | None = None,
) -> Trajectory:
    """Compute the derived series and build a :class:`Trajectory`.

    Parameters
    ----------
    loop : ClosedLoop or CompiledClosedLoop
        The closed loop that was integrated (its control function is
        evaluated along the trajectory).
    t : ndarray, shape (T,)
        Output times.
    positions : ndarray, shape (T, n, p)
        Positions at ``t``.
    step_times : ndarray, shape (K,)
        Times of the fine checks.
    step_scale : ndarray, shape (K,)
        ``S`` at ``step_times``.
    step_min_edge_length : ndarray, shape (K,)
        Smallest edge length at ``step_times``.
    step_source : str
        What ``step_times`` are.
    stats : SolverStats
        Solver statistics.
    gains : ndarray, optional
        The values of the loop's runtime gains the run used
        (:meth:`ClosedLoop.gain_values`); default the formation's.

    Returns
    -------
    Trajectory
    """
    f = loop.formation
    t = np.asarray(t, dtype=float)
    x = np.asarray(positions, dtype=float).reshape(t.size, f.n, f.dimension)
    series = derived_series(f, t, x)
    if hasattr(loop, "control_series"):  # the cvode back end's compiled loop
        u = loop.control_series(t, x)
    else:
        g = loop.gain_values() if gains is None else gains
        u = np.asarray(loop.parametric_control.map(t.size)(t[None, :], x.reshape(t.size, -1).T,
                                                            g))
        u = u.reshape(f.dimension, t.size, f.n).transpose(1, 2, 0)
    return Trajectory(
        t=t,
        x=x,
        control=np.linalg.norm(u, axis=-1),
        step_times=np.asarray(step_times, dtype=float),
        step_scale=np.asarray(step_scale, dtype=float),
        step_min_edge_length=np.asarray(step_min_edge_length, dtype=float),
        step_source=step_source,
        stats=stats,
        **series,
    )


def finish_trajectory(loop: Any, ts: list, xs: list, ft: list, fs: list, fe: list,
                      stats: SolverStats, step_source: str,
                      gains: FloatArray | None = None) -> Trajectory:
    """Stack a back end's collected output and fine-grid blocks into a :class:`Trajectory`.

    Parameters
    ----------
    loop : ClosedLoop or CompiledClosedLoop
    ts, xs : list
        Output times and positions (n, p), in order.
    ft, fs, fe : list of ndarray
        Fine-grid blocks: times, ``S`` and smallest edge lengths.
    stats : SolverStats
    step_source : str
        What the fine grid is.
    gains : ndarray, optional
        The values of the loop's runtime gains (default the formation's).

    Returns
    -------
    Trajectory
    """
    return assemble_trajectory(
        loop, np.asarray(ts), np.stack(xs), np.concatenate(ft), np.concatenate(fs),
        np.concatenate(fe), step_source, stats, gains)


def collision_message(formation: Formation, positions: FloatArray, length: float) -> str:
    """The failure message of a collision: the closest neighbours, named by their spec ids.

    Parameters
    ----------
    formation : Formation
        The formation.
    positions : ndarray, shape (n, p)
        Positions at the collision.
    length : float
        The smallest edge length there.

    Returns
    -------
    str
    """
    e = int(np.argmin(edge_lengths(positions, formation.edges)))
    a, b = (formation.ids[i] for i in formation.edges[e])
    return f"collision: robots {a!r} and {b!r} met (edge length {length:.3g}): bearing undefined"
