"""Integrating the closed loop with CasADi: CVODES, IDAS, fixed-step RK4 and collocation.

CVODES (BDF with CasADi's exact, sparse Jacobian) is the default. The
output grid has ``points`` times; on top of it the state is also recorded
on a grid ``check_refine`` times finer (or, for the fixed-step methods, at
every step), where the formation scale and the edge lengths are evaluated
for the checks of Assumptions 2 and 4. For CVODES and IDAS that finer grid
is *dense output* (the solver's own interpolant), not the internal step
times, which CasADi does not expose; :attr:`Trajectory.step_source` says so.

The run may be split into ``chunks`` equal pieces (for a progress bar);
one integrator object is built per chunk length and reused, with the start
time as a parameter. Each chunk restarts the BDF method, so a few more
steps are taken than in one call; the statistics are summed over chunks.

Failures are :class:`~bearingcert.errors.IntegrationError` with the time
(parsed from the SUNDIALS message when it gives one) and, as ``partial``,
the trajectory up to the failure when it can be recovered. The step limit
``max_steps`` is SUNDIALS' ``mxstep``, which counts steps per output
interval of the fine grid; the total is also checked after every chunk.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from bearingcert.errors import IntegrationError, SpecError
from bearingcert.rigidity.graph import edge_lengths, formation_scale
from bearingcert.rigidity.laplacian import nested_dissection_order
from bearingcert.simulation.closedloop import (
    ClosedLoop,
    build_closed_loop,
    check_initial_positions,
    leader_displacement,
    target_bearings,
)
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.spec.expressions import TIME
from bearingcert.spec.formation import Formation
from bearingcert.symbolic.backends import NUMPY_OPS, sympy_to_backend
from bearingcert.types import FloatArray, IntArray, Integrator, Law

__all__ = [
    "INTEGRATORS",
    "SimulationSettings",
    "resolve_settings",
    "simulate",
    "target_trajectory",
    "assemble_trajectory",
    "collision_tolerance",
]

#: Integrators accepted by :func:`simulate`.
INTEGRATORS: tuple[str, ...] = ("cvodes", "idas", "rk", "collocation")

_REASONS = {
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


@dataclass(frozen=True)
class SimulationSettings:
    """Resolved settings of a simulation run.

    Attributes
    ----------
    integrator : str
        ``cvodes``, ``idas``, ``rk`` or ``collocation``.
    law : str
        ``compensated`` or ``plain``.
    horizon : float
        Final time.
    points : int
        Output grid points (including t = 0).
    rtol, atol : float
        Tolerances of the variable-step methods.
    regularization : float
        ``eps`` of the compensation term.
    max_steps : int
        Step limit.
    steps_per_interval : int
        Fixed-step methods: steps per output interval; variable-step
        methods: the refinement of the dense check grid.
    newton : str
        CVODES/IDAS linear algebra: ``direct`` (sparse factorisation of the
        exact Jacobian) or ``gmres`` (Jacobian-free Newton-Krylov with exact
        AD Jacobian-vector products, no preconditioner).
    """

    integrator: str
    law: str
    horizon: float
    points: int
    rtol: float
    atol: float
    regularization: float
    max_steps: int
    steps_per_interval: int
    newton: str = "direct"


def resolve_settings(
    formation: Formation,
    *,
    integrator: Integrator | None = None,
    law: Law | None = None,
    horizon: float | None = None,
    points: int | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    regularization: float | None = None,
    max_steps: int | None = None,
    step_size: float | None = None,
    check_refine: int = 10,
    newton: str = "direct",
) -> SimulationSettings:
    """Merge keyword overrides with ``formation.simulation`` and check them.

    Parameters
    ----------
    formation : Formation
        The formation.
    integrator : str, optional
        Override of ``simulation.integrator``.
    law : str, optional
        Override of ``simulation.law``.
    horizon : float, optional
        Override of ``simulation.horizon``.
    points : int, optional
        Override of ``simulation.points``.
    rtol : float, optional
        Override of ``simulation.rtol``.
    atol : float, optional
        Override of ``simulation.atol``.
    regularization : float, optional
        Override of ``simulation.regularization``.
    max_steps : int, optional
        Override of ``simulation.max_steps``.
    step_size : float, optional
        Step of the fixed-step methods (rounded down so that each output
        interval has a whole number of steps); default ``check_refine``
        steps per output interval.
    check_refine : int
        Refinement of the check grid for CVODES/IDAS (dense output).
    newton : {"direct", "gmres"}
        Linear algebra of CVODES/IDAS (see :class:`SimulationSettings`).

    Returns
    -------
    SimulationSettings

    Raises
    ------
    SpecError
        For an out-of-range value, naming the setting.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> s = resolve_settings(load_formation("paper-case1"), horizon=10, points=101)
    >>> s.integrator, s.horizon, s.points, s.regularization
    ('cvodes', 10.0, 101, 1e-06)
    """
    sim = formation.simulation
    integ = sim.integrator if integrator is None else integrator
    if integ not in INTEGRATORS:
        raise SpecError(f"unknown integrator {integ!r} (use {', '.join(INTEGRATORS)})",
                        field="simulation.integrator")
    law_ = sim.law if law is None else law
    if law_ not in ("compensated", "plain"):
        raise SpecError(f"unknown law {law_!r} (use compensated or plain)", field="simulation.law")

    def positive(value: Any, default: float, name: str) -> float:
        v = float(default if value is None else value)
        if not (math.isfinite(v) and v > 0):
            raise SpecError(f"must be a finite number > 0, got {value}", field=f"simulation.{name}")
        return v

    T = positive(horizon, sim.horizon, "horizon")
    rt = positive(rtol, sim.rtol, "rtol")
    at = positive(atol, sim.atol, "atol")
    eps = float(sim.regularization if regularization is None else regularization)
    if not (math.isfinite(eps) and eps >= 0):
        raise SpecError(f"must be a finite number >= 0, got {regularization}",
                        field="simulation.regularization")
    pts = int(sim.points if points is None else points)
    if pts < 2:
        raise SpecError(f"must be at least 2, got {points}", field="simulation.points")
    steps_cap = int(sim.max_steps if max_steps is None else max_steps)
    if steps_cap < 1:
        raise SpecError(f"must be at least 1, got {max_steps}", field="simulation.max_steps")
    if int(check_refine) < 1:
        raise SpecError(f"check_refine must be at least 1, got {check_refine}")
    per = int(check_refine)
    if integ in ("rk", "collocation") and step_size is not None:
        h = float(step_size)
        if not (math.isfinite(h) and h > 0):
            raise SpecError(f"step size must be > 0, got {step_size}")
        per = max(1, math.ceil(T / (pts - 1) / h - 1e-9))
    if integ in ("rk", "collocation") and per * (pts - 1) > steps_cap:
        raise SpecError(
            f"the fixed-step method would take {per * (pts - 1)} steps, more than "
            f"max_steps = {steps_cap}", field="simulation.max_steps")
    if newton not in ("direct", "gmres"):
        raise SpecError(f"unknown Newton scheme {newton!r} (use direct or gmres)")
    return SimulationSettings(integ, law_, T, pts, rt, at, eps, steps_cap, per, newton)


@contextlib.contextmanager
def _captured_output() -> Iterator[list[str]]:
    """Capture what C code prints on file descriptors 1 and 2 (SUNDIALS, CasADi)."""
    box: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no usable descriptors: do not capture
        yield box
        return
    libc = ctypes.CDLL(None)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        py_out = io.StringIO()
        try:
            with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_out):
                yield box
        finally:
            libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            box.append(tmp.read().decode(errors="replace") + py_out.getvalue())


def collision_tolerance(formation: Formation) -> float:
    """Edge length below which two neighbours are taken to have collided.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    float
        ``1e-9`` times the shortest target edge length.
    """
    if formation.m == 0:
        return 0.0
    return 1e-9 * float(edge_lengths(formation.targets, formation.edges).min())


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


def _step_summary(positions: FloatArray, edges: np.ndarray) -> tuple[FloatArray, FloatArray]:
    scale = np.atleast_1d(formation_scale(positions))
    if edges.shape[0]:
        lengths = edge_lengths(positions, edges).min(axis=-1)
    else:
        lengths = np.full(positions.shape[0], np.inf)
    return scale, np.atleast_1d(lengths)


def assemble_trajectory(
    loop: ClosedLoop,
    t: FloatArray,
    positions: FloatArray,
    step_times: FloatArray,
    step_scale: FloatArray,
    step_min_edge_length: FloatArray,
    step_source: str,
    stats: SolverStats,
) -> Trajectory:
    """Compute the derived series and build a :class:`Trajectory`.

    Parameters
    ----------
    loop : ClosedLoop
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

    Returns
    -------
    Trajectory
    """
    f = loop.formation
    t = np.asarray(t, dtype=float)
    x = np.asarray(positions, dtype=float).reshape(t.size, f.n, f.dimension)
    targets, method = target_trajectory(f, t, x)
    err = np.linalg.norm(x - targets, axis=-1)
    y = x[:, f.edges[:, 1], :] - x[:, f.edges[:, 0], :]
    lengths = np.linalg.norm(y, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = y / lengths[..., None]
    xi = np.linalg.norm(z - target_bearings(f)[None], axis=-1) if f.m else np.zeros((t.size, 0))
    u = np.asarray(loop.control.map(t.size)(t[None, :], x.reshape(t.size, -1).T))
    u = u.reshape(f.dimension, t.size, f.n).transpose(1, 2, 0)
    return Trajectory(
        t=t,
        x=x,
        targets=targets,
        errors=err,
        error_norm=np.sqrt((err**2).sum(axis=1)),
        scale=np.atleast_1d(formation_scale(x)),
        min_edge_length=lengths.min(axis=1) if f.m else np.full(t.size, np.inf),
        edge_lengths=lengths,
        xi_norm=xi,
        control=np.linalg.norm(u, axis=-1),
        step_times=np.asarray(step_times, dtype=float),
        step_scale=np.asarray(step_scale, dtype=float),
        step_min_edge_length=np.asarray(step_min_edge_length, dtype=float),
        step_source=step_source,
        stats=stats,
        ids=f.ids,
        n_leaders=f.n_leaders,
        edges=f.edges,
        formation_name=f.name,
        sha256=f.sha256,
        moving_leaders=f.moving_leaders,
        target_method=method,
    )


def _plugin_options(s: SimulationSettings) -> dict[str, Any]:
    if s.integrator in ("cvodes", "idas"):
        opts = {"abstol": s.atol, "reltol": s.rtol, "max_num_steps": s.max_steps}
        if s.newton == "gmres":
            opts.update(newton_scheme="gmres", use_preconditioner=False)
        return opts
    if s.integrator == "rk":
        return {"number_of_finite_elements": 1}
    return {"number_of_finite_elements": 1, "collocation_scheme": "radau",
            "interpolation_order": 3}


class _Runner:
    """Builds and caches one integrator per chunk length (start time as a parameter)."""

    def __init__(self, loop: ClosedLoop, s: SimulationSettings, dt: float) -> None:
        self.loop, self.s, self.dt = loop, s, dt
        tau, t0 = ca.SX.sym("tau"), ca.SX.sym("t0")
        ode = ca.substitute(loop.ode, loop.t, t0 + tau)
        self.perm = _state_ordering(loop, s)
        if self.perm is None:
            x = loop.x
        else:
            # integrate the states in nested-dissection order: less fill in the sparse
            # LU factors of the Newton matrix (x = xs[inverse], xs = x[perm])
            self.inverse = np.argsort(self.perm)
            x = ca.SX.sym("xs", loop.n_states)
            ode = ca.substitute(ode, loop.x, x[self.inverse.tolist()])[self.perm.tolist()]
        self.dae = {"t": tau, "x": x, "p": t0, "ode": ode}
        self.options = _plugin_options(s)
        if s.integrator in ("rk", "collocation"):
            self.linear_solver = ""
        elif s.newton != "direct":
            self.linear_solver = f"{s.newton} (Jacobian-free Newton-Krylov, no preconditioner)"
        elif self.perm is None:
            self.linear_solver = "qr (CasADi's default sparse QR)"
        else:
            self.options["linear_solver"] = "csparse"
            self.linear_solver = (f"csparse LU, states in geometric nested-dissection order "
                                  f"(leaf {ORDERING_LEAF})")
        self.cache: dict[int, Any] = {}
        self.build_time = 0.0

    def get(self, k: int) -> Any:
        """The integrator over ``k`` fine intervals."""
        if k not in self.cache:
            start = time.perf_counter()
            grid = (self.dt * np.arange(1, k + 1)).tolist()
            self.cache[k] = ca.integrator(f"closed_loop_{k}", self.s.integrator, self.dae,
                                          0.0, grid, self.options)
            self.build_time += time.perf_counter() - start
        return self.cache[k]

    def run(self, k: int, x0: FloatArray, t0: float) -> tuple[FloatArray, dict, float, str]:
        """Integrate ``k`` fine intervals from ``(t0, x0)``; raise ``RuntimeError`` on failure."""
        F = self.get(k)
        failure = None
        with _captured_output() as box:
            start = time.perf_counter()
            try:
                out = F(x0=x0 if self.perm is None else np.asarray(x0)[self.perm], p=t0)
            except RuntimeError as exc:
                failure = exc
            elapsed = time.perf_counter() - start
        text = box[0] if box else ""
        if failure is not None:
            raise _RunFailure(f"{failure}\n{text}") from None
        xf = np.array(out["xf"])
        return (xf if self.perm is None else xf[self.inverse]), F.stats(), elapsed, text


#: Smallest state dimension at which the direct solvers integrate in nested-dissection order.
ORDERING_MIN_STATES = 400
#: Leaf size of that ordering (measured on grid-1000: leaf 8 halves the csparse LU time).
ORDERING_LEAF = 8


def _state_ordering(loop: ClosedLoop, s: SimulationSettings) -> IntArray | None:
    """A fill-reducing state permutation for CVODES/IDAS with a direct solver, or None."""
    if s.integrator not in ("cvodes", "idas") or s.newton != "direct":
        return None
    if loop.n_states < ORDERING_MIN_STATES:
        return None
    f = loop.formation
    p = f.dimension
    robots = nested_dissection_order(f.targets, f.edges, leaf=ORDERING_LEAF)
    perm = (robots[:, None] * p + np.arange(p)[None, :]).ravel()
    extra = np.arange(p * f.n, loop.n_states)  # states beyond the positions keep their place
    return np.concatenate([perm, extra]).astype(np.int64)


class _RunFailure(RuntimeError):
    """An integrator call failed; the message includes what the solver printed."""


def _failure_reason(text: str, s: SimulationSettings) -> tuple[str, float | None]:
    code = re.search(r'returned "(?:CV_|IDA_)?([A-Z_]+)"', text)
    when = re.search(r"t = ([-+]?\d[\d.]*(?:[eE][-+]?\d+)?)", text)
    t_fail = float(when.group(1)) if when else None
    if code:
        key = code.group(1)
        template = _REASONS.get(key, key.lower().replace("_", " "))
        reason = f"{template.format(max_steps=s.max_steps)} ({s.integrator.upper()}: {key})"
    elif "rootfinder" in text or "Newton" in text:
        reason = f"the implicit step's Newton iteration failed ({s.integrator})"
    else:
        last = [ln for ln in text.strip().splitlines() if ln.strip()]
        reason = f"{s.integrator} failed: {last[-1][:200] if last else 'unknown error'}"
    return reason, t_fail


def simulate(
    formation: Formation,
    *,
    integrator: Integrator | None = None,
    law: Law | None = None,
    horizon: float | None = None,
    points: int | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    regularization: float | None = None,
    max_steps: int | None = None,
    step_size: float | None = None,
    check_refine: int = 10,
    newton: str = "direct",
    chunks: int = 1,
    progress: Callable[[float, float], None] | None = None,
    loop: ClosedLoop | None = None,
) -> Trajectory:
    """Integrate the closed loop (11) of a formation.

    Parameters
    ----------
    formation : Formation
        The formation.
    integrator : {"cvodes", "idas", "rk", "collocation"}, optional
        Default ``simulation.integrator`` (CVODES, BDF with the exact Jacobian).
    law : {"compensated", "plain"}, optional
        Default ``simulation.law``.
    horizon : float, optional
        Final time; default ``simulation.horizon``.
    points : int, optional
        Output grid points; default ``simulation.points``.
    rtol : float, optional
        Relative tolerance; default ``simulation.rtol``.
    atol : float, optional
        Absolute tolerance; default ``simulation.atol``.
    regularization : float, optional
        ``eps``; default ``simulation.regularization``. 0 is the paper's law.
    max_steps : int, optional
        Step limit; default ``simulation.max_steps``.
    step_size : float, optional
        Step of the fixed-step methods.
    check_refine : int
        Dense check grid refinement for CVODES/IDAS (per output interval).
    newton : {"direct", "gmres"}
        CVODES/IDAS linear algebra: sparse direct factorisation of the exact
        Jacobian (default) or Jacobian-free GMRES with exact AD products.
    chunks : int
        Number of pieces the run is split into (progress reporting).
    progress : callable, optional
        Called as ``progress(t_reached, horizon)`` after every chunk.
    loop : ClosedLoop, optional
        A prebuilt closed loop (must match ``law`` and ``regularization``).

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        When the integrator gives up, the state becomes NaN, or two
        neighbours collide; ``err.partial`` holds the trajectory up to the
        failure (or None).
    SpecError
        For bad settings or coincident initial neighbours.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> traj = simulate(load_formation("paper-case1"), horizon=10, points=101)
    >>> traj.x.shape, traj.stats.integrator, traj.stats.status
    ((101, 8, 2), 'cvodes', 'success')
    >>> bool(traj.final_error < 1e-3)
    True
    """
    s = resolve_settings(
        formation, integrator=integrator, law=law, horizon=horizon, points=points, rtol=rtol,
        atol=atol, regularization=regularization, max_steps=max_steps, step_size=step_size,
        check_refine=check_refine, newton=newton)
    check_initial_positions(formation)
    if loop is None:
        loop = build_closed_loop(formation, law=s.law, regularization=s.regularization)
    elif loop.law != s.law or loop.regularization != s.regularization:
        raise SpecError("the prebuilt closed loop does not match the law or regularisation")
    n, p = formation.n, formation.dimension
    n_int, r = s.points - 1, s.steps_per_interval
    t_out = np.linspace(0.0, s.horizon, s.points)
    dt = s.horizon / (n_int * r)
    chunks = max(1, min(int(chunks), n_int))
    q = math.ceil(n_int / chunks)
    runner = _Runner(loop, s, dt)
    fixed = s.integrator in ("rk", "collocation")
    collide = collision_tolerance(formation)

    x0 = formation.initial.ravel().astype(float)
    out_x = [formation.initial.copy()]
    out_t = [0.0]
    sc0, me0 = _step_summary(formation.initial[None], formation.edges)
    fine_t, fine_s, fine_e = [np.zeros(1)], [sc0], [me0]
    tot = {"steps": 0, "rej": 0, "rhs": 0, "jac": 0, "ncf": 0, "wall": 0.0}
    hmin = math.inf
    messages: list[str] = []

    def stats(status: str) -> SolverStats:
        if fixed:
            return SolverStats(
                integrator=s.integrator, steps=tot["steps"], rejected_steps=None,
                rhs_evaluations=4 * tot["steps"] if s.integrator == "rk" else None,
                jacobian_evaluations=None, min_step=dt,
                min_step_source="fixed step", wall_time_s=tot["wall"],
                build_time_s=loop.build_time_s + runner.build_time, rtol=s.rtol, atol=s.atol,
                regularization=s.regularization, law=s.law, status=status, horizon=s.horizon,
                nonlinear_failures=None, max_steps=s.max_steps, messages="".join(messages)[-2000:])
        name = s.integrator if s.newton == "direct" else f"{s.integrator}-{s.newton}"
        return SolverStats(
            integrator=name, steps=tot["steps"], rejected_steps=tot["rej"],
            rhs_evaluations=tot["rhs"], jacobian_evaluations=tot["jac"],
            min_step=None if math.isinf(hmin) else hmin,
            min_step_source=f"smallest of the first and last step sizes {s.integrator.upper()} "
            "reports per call (the minimum over all steps is not exposed)",
            wall_time_s=tot["wall"], build_time_s=loop.build_time_s + runner.build_time,
            rtol=s.rtol, atol=s.atol, regularization=s.regularization, law=s.law,
            status=status, horizon=s.horizon, nonlinear_failures=tot["ncf"],
            max_steps=s.max_steps, messages="".join(messages)[-2000:],
            linear_solver=runner.linear_solver)

    def partial(status: str, extra: tuple | None = None) -> Trajectory:
        ts, xs = list(out_t), list(out_x)
        ft, fs, fe = list(fine_t), list(fine_s), list(fine_e)
        if extra is not None:
            ets, exs, eft, efs, efe = extra
            ts += ets
            xs += exs
            ft.append(eft)
            fs.append(efs)
            fe.append(efe)
        return _finish(loop, ts, xs, ft, fs, fe, fixed, s, stats(status))

    def fine_block(xf: FloatArray, start: int, k: int):
        pos = xf.T.reshape(k, n, p)
        times = t_out[start] + dt * np.arange(1, k + 1)
        scale, mind = _step_summary(pos, formation.edges)
        return pos, times, scale, mind

    def fail(reason: str, t_fail: float | None, extra: tuple | None = None) -> IntegrationError:
        err = IntegrationError(reason, t_fail)
        err.partial = partial(reason, extra)
        return err

    for c0 in range(0, n_int, q):
        nq = min(q, n_int - c0)
        k = nq * r
        try:
            xf, st, elapsed, text = runner.run(k, x0, float(t_out[c0]))
        except _RunFailure as exc:
            reason, t_fail = _failure_reason(str(exc), s)
            raise fail(reason, t_fail if t_fail is not None else float(t_out[c0]),
                       _recover(runner, x0, c0, t_fail, t_out, r, dt, fine_block)) from None
        messages.append(text)
        tot["wall"] += elapsed
        if fixed:
            tot["steps"] += k
        else:
            tot["steps"] += int(st.get("nsteps", 0))
            tot["rej"] += int(st.get("netfails", 0))
            tot["rhs"] += int(st.get("nfevals", 0))
            tot["jac"] += int(st.get("n_call_jacF", 0)) + int(st.get("n_call_jtimesF", 0))
            tot["ncf"] += int(st.get("nncfails", 0))
            for key in ("hinused", "hlast"):
                h = float(st.get(key, math.nan))
                if math.isfinite(h) and h > 0:
                    hmin = min(hmin, h)
        pos, times, scale, mind = fine_block(xf, c0, k)
        bad = ~np.isfinite(xf).all(axis=0)
        hit = mind <= collide
        if bad.any() or hit.any():
            j = int(np.argmax(bad | hit))
            keep = (j // r) * r  # whole output intervals before the failure
            extra = ([float(v) for v in t_out[c0 + 1: c0 + 1 + keep // r]],
                     list(pos[r - 1: keep: r]), times[:j], scale[:j], mind[:j])
            if bad[j]:
                raise fail("the state became NaN or infinite", float(times[j]), extra)
            e = int(np.argmin(edge_lengths(pos[j], formation.edges)))
            a, b = (formation.ids[i] for i in formation.edges[e])
            raise fail(f"collision: robots {a!r} and {b!r} met (edge length "
                       f"{mind[j]:.3g}): bearing undefined", float(times[j]), extra)
        out_t.extend(float(v) for v in t_out[c0 + 1: c0 + 1 + nq])
        out_x.extend(pos[r - 1:: r])
        fine_t.append(times)
        fine_s.append(scale)
        fine_e.append(mind)
        x0 = xf[:, -1]
        if progress is not None:
            progress(float(t_out[c0 + nq]), s.horizon)
        if not fixed and tot["steps"] > s.max_steps and c0 + nq < n_int:
            raise fail(f"too much work: {tot['steps']} steps exceed the step limit "
                       f"max_steps = {s.max_steps}", float(t_out[c0 + nq]))
    return _finish(loop, out_t, out_x, fine_t, fine_s, fine_e, fixed, s, stats("success"))


def _recover(runner: _Runner, x0: FloatArray, c0: int, t_fail: float | None,
             t_out: FloatArray, r: int, dt: float, fine_block: Callable) -> tuple | None:
    """Re-integrate up to just before a failure to recover a partial trajectory."""
    if t_fail is None:
        return None
    k = int(math.floor((t_fail - t_out[c0]) / dt - 1e-9))
    if k < 1:
        return None
    try:
        xf, _, _, _ = runner.run(k, x0, float(t_out[c0]))
    except _RunFailure:
        return None
    if not np.isfinite(xf).all():
        return None
    pos, times, scale, mind = fine_block(xf, c0, k)
    keep = (k // r) * r
    return ([float(v) for v in t_out[c0 + 1: c0 + 1 + keep // r]], list(pos[r - 1: keep: r]),
            times, scale, mind)


def _finish(loop: ClosedLoop, ts: list, xs: list, ft: list, fs: list, fe: list, fixed: bool,
            s: SimulationSettings, stats: SolverStats) -> Trajectory:
    source = ("integrator steps (fixed step)" if fixed else
              f"dense output of {s.integrator.upper()} on a grid {s.steps_per_interval}x finer "
              "than the output grid (internal step times are not exposed by CasADi)")
    return assemble_trajectory(
        loop, np.asarray(ts), np.stack(xs), np.concatenate(ft), np.concatenate(fs),
        np.concatenate(fe), source, stats)
