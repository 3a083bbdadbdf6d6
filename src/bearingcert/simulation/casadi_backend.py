"""The CasADi route: CVODES, IDAS, fixed-step RK4 and collocation on the SX closed loop.

:func:`integrate_casadi` runs a :class:`~bearingcert.simulation.integrate.Simulator`
whose route (:func:`~bearingcert.simulation.integrate.select_route`) is CasADi's:
one ``casadi.integrator`` per chunk length (built once and cached, the start
time a parameter), the states of large formations in nested-dissection order for the
direct solvers, the compiled right-hand side of :mod:`bearingcert.simulation.jit`
when the ``jit`` policy says so, what SUNDIALS prints captured and parsed into a
failure's reason and time. For the fixed-step methods :func:`with_error_estimate`
estimates the run's error by step doubling.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import io
import math
import os
import re
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from bearingcert.errors import IntegrationError, NumericalApproximationWarning
from bearingcert.graph import collision_distance
from bearingcert.rigidity.laplacian import nested_dissection_order
from bearingcert.simulation import jit
from bearingcert.simulation.assemble import (
    REASONS,
    collision_message,
    finish_trajectory,
    step_summary,
)
from bearingcert.simulation.closedloop import ClosedLoop
from bearingcert.simulation.settings import SimulationSettings
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.types import FloatArray, IntArray

if TYPE_CHECKING:  # the simulator imports this module
    from bearingcert.simulation.integrate import Simulator

__all__ = [
    "integrate_casadi",
    "with_error_estimate",
    "casadi_plugin",
    "VM_EVALUATION",
    "ORDERING_MIN_STATES",
    "ORDERING_LEAF",
    "FIXED_STEP",
    "FIXED_STEP_ORDER",
]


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


def casadi_plugin(integrator: str) -> str:
    """The CasADi integrator plugin of a CasADi-run ``integrator`` setting.

    Parameters
    ----------
    integrator : str
        ``cvodes``, ``casadi-cvodes``, ``idas``, ``rk`` or ``collocation``.

    Returns
    -------
    str

    Examples
    --------
    >>> casadi_plugin("casadi-cvodes"), casadi_plugin("rk")
    ('cvodes', 'rk')
    """
    return "cvodes" if integrator in ("cvodes", "casadi-cvodes") else integrator


def _plugin_options(s: SimulationSettings) -> dict[str, Any]:
    if casadi_plugin(s.integrator) in ("cvodes", "idas"):
        opts = {"abstol": s.atol, "reltol": s.rtol, "max_num_steps": s.max_steps}
        if s.newton == "gmres":
            opts.update(newton_scheme="gmres", use_preconditioner=False)
        return opts
    if s.integrator == "rk":
        return {"number_of_finite_elements": 1}
    return {"number_of_finite_elements": 1, "collocation_scheme": "radau",
            "interpolation_order": 3}


class _Runner:
    """Builds and caches one integrator per chunk length.

    The integrator's parameter vector is the chunk's start time, the loop's runtime
    gains (:attr:`ClosedLoop.gains`) and its runtime dynamics parameters
    (:attr:`ClosedLoop.parameters`): :attr:`gains` and :attr:`parameters` hold their values
    for the next runs.
    """

    def __init__(self, loop: ClosedLoop, s: SimulationSettings, dt: float) -> None:
        self.loop, self.s, self.dt = loop, s, dt
        self.plugin = casadi_plugin(s.integrator)
        #: Values of the loop's runtime gains for the next runs (the formation's).
        self.gains = loop.gain_values()
        #: Values of the loop's runtime dynamics parameters for the next runs.
        self.parameters = loop.parameter_values()
        runtime = ca.vertcat(loop.gains, loop.parameters)
        tau, t0 = ca.SX.sym("tau"), ca.SX.sym("p", 1 + runtime.numel())
        if runtime.numel():
            ode = ca.substitute(loop.parametric_ode, ca.vertcat(loop.t, runtime),
                                ca.vertcat(t0[0] + tau, t0[1:]))
        else:  # a law without runtime gains: the start time is the only parameter
            ode = ca.substitute(loop.parametric_ode, loop.t, t0[0] + tau)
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
        #: How the right-hand side and the Jacobian are evaluated (see :mod:`.jit`).
        self.evaluation = VM_EVALUATION
        self._jit = (s.jit != "never" and self.plugin in ("cvodes", "idas")
                     and s.newton == "direct" and loop.n_states < jit.JIT_MAX_STATES)
        self._ode_fn: Any = None
        self._key = ""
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

    def prepare(self) -> None:
        """Before a run: switch to the compiled right-hand side when ``jit`` says so.

        ``auto``: when the cache holds it, or once this process has spent
        :data:`~.jit.JIT_BREAK_EVEN_S` integrating this closed loop (then compiled
        here); ``always``: compiled on a miss.
        """
        if not self._jit:
            return
        if self._ode_fn is None:
            d = self.dae
            self._ode_fn = ca.Function("ode", [d["t"], d["x"], d["p"]], [d["ode"]],
                                       ["t", "x", "p"], ["ode"])
            self._key = jit.ode_key(self._ode_fn)
        got, why_not = jit.obtain(self._ode_fn, self._key, self.s.jit)
        if got is None and not why_not:
            return  # auto, before the break-even: the run is counted (spent) afterwards
        self._jit = False  # decided for this simulator
        if got is None:
            self.evaluation = f"{VM_EVALUATION} ({why_not})"
            return
        self.build_time += got.compile_time_s
        self.dae = got.dae
        self.cache.clear()
        self.evaluation = got.description

    def spent(self, seconds: float) -> None:
        """Record a run's integrator time in the virtual machine (for ``jit = "auto"``)."""
        if self._jit and self._key:
            jit.spend(self._key, seconds)

    def get(self, k: int) -> Any:
        """The integrator over ``k`` fine intervals."""
        if k not in self.cache:
            start = time.perf_counter()
            grid = (self.dt * np.arange(1, k + 1)).tolist()
            self.cache[k] = ca.integrator(f"closed_loop_{k}", self.plugin, self.dae,
                                          0.0, grid, self.options)
            self.build_time += time.perf_counter() - start
        return self.cache[k]

    def run(self, k: int, x0: FloatArray, t0: float) -> tuple[FloatArray, dict, float, str]:
        """Integrate ``k`` fine intervals from ``(t0, x0)``; raise ``RuntimeError`` on failure."""
        F = self.get(k)
        # CasADi's buffer interface: the integrator reads x0 and writes the k states
        # straight into NumPy memory (column-major n_states x k is row-major k x n_states),
        # no DM in between (converting a DM of 3000 x 16 costs 2 ms)
        start_x = np.ascontiguousarray(x0 if self.perm is None else np.asarray(x0)[self.perm],
                                       dtype=float)
        start_t = np.concatenate([[float(t0)], self.gains, self.parameters]).astype(float)
        res = np.empty((k, self.loop.n_states))
        buf, trigger = F.buffer()
        buf.set_arg(F.index_in("x0"), memoryview(start_x))
        buf.set_arg(F.index_in("p"), memoryview(start_t))
        buf.set_res(F.index_out("xf"), memoryview(res))
        failure = None
        with _captured_output() as box:
            start = time.perf_counter()
            try:
                trigger()
            except RuntimeError as exc:
                failure = exc
            elapsed = time.perf_counter() - start
        text = box[0] if box else ""
        if failure is not None:
            raise _RunFailure(f"{failure}\n{text}") from None
        xf = res.T  # (n_states, k), a view
        return (xf if self.perm is None else xf[self.inverse]), buf.stats(), elapsed, text


#: :attr:`SolverStats.evaluation` of CasADi's own evaluation of the SX expressions.
VM_EVALUATION = "CasADi SX virtual machine"
#: Smallest state dimension at which the direct solvers integrate in nested-dissection order.
ORDERING_MIN_STATES = 400
#: Leaf size of that ordering (measured on grid-1000: leaf 8 halves the csparse LU time).
ORDERING_LEAF = 8


def _state_ordering(loop: ClosedLoop, s: SimulationSettings) -> IntArray | None:
    """A fill-reducing state permutation for CVODES/IDAS with a direct solver, or None."""
    if casadi_plugin(s.integrator) not in ("cvodes", "idas") or s.newton != "direct":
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
    name = casadi_plugin(s.integrator)
    code = re.search(r'returned "(?:CV_|IDA_)?([A-Z_]+)"', text)
    when = re.search(r"t = ([-+]?\d[\d.]*(?:[eE][-+]?\d+)?)", text)
    t_fail = float(when.group(1)) if when else None
    if code:
        key = code.group(1)
        template = REASONS.get(key, key.lower().replace("_", " "))
        reason = f"{template.format(max_steps=s.max_steps)} ({name.upper()}: {key})"
    elif "rootfinder" in text or "Newton" in text:
        reason = f"the implicit step's Newton iteration failed ({name})"
    else:
        last = [ln for ln in text.strip().splitlines() if ln.strip()]
        reason = f"{name} failed: {last[-1][:200] if last else 'unknown error'}"
    return reason, t_fail


#: The fixed-step methods (no error control: their error is estimated by step doubling).
FIXED_STEP = ("rk", "collocation")
#: Their orders: RK4, and CasADi's Radau collocation of degree 3 (``2 s - 1 = 5``).
FIXED_STEP_ORDER = {"rk": 4, "collocation": 5}


def integrate_casadi(sim: Simulator, x_init: FloatArray, chunks: int,
                     progress: Callable[[float, float], None] | None) -> Trajectory:
    """Integrate a :class:`~bearingcert.simulation.integrate.Simulator`'s loop with CasADi.

    Parameters
    ----------
    sim : Simulator
        Its settings, CasADi loop and runner (one integrator per chunk length).
    x_init : ndarray, shape (n, p)
        Initial positions.
    chunks : int
        Number of pieces the run is split into (each restarts the integrator).
    progress : callable, optional
        ``progress(t_reached, horizon)`` after every chunk.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        When the integrator gives up, the state becomes NaN, or two neighbours
        collide; ``partial`` the trajectory up to the failure (or None).
    """
    formation, s, loop, runner = sim.formation, sim.settings, sim.loop, sim._runner
    assert runner is not None
    n, p = formation.n, formation.dimension
    n_int, r, dt = sim._n_int, sim._per, sim._dt
    t_out = np.linspace(0.0, s.horizon, s.points)
    chunks = max(1, min(int(chunks), n_int))
    q = math.ceil(n_int / chunks)
    fixed = s.integrator in ("rk", "collocation")
    collide = collision_distance(formation.targets, formation.edges)

    x0 = x_init.ravel().astype(float)
    out_x = [x_init.copy()]
    out_t = [0.0]
    sc0, me0 = step_summary(x_init[None], formation.edges)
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
                build_time_s=sim.loop_build_time_s + runner.build_time, rtol=s.rtol, atol=s.atol,
                regularization=s.regularization, law=s.law, status=status, horizon=s.horizon,
                nonlinear_failures=None, max_steps=s.max_steps, messages="".join(messages)[-2000:],
                evaluation=runner.evaluation)
        plugin = runner.plugin
        name = plugin if s.newton == "direct" else f"{plugin}-{s.newton}"
        return SolverStats(
            integrator=name, steps=tot["steps"], rejected_steps=tot["rej"],
            rhs_evaluations=tot["rhs"], jacobian_evaluations=tot["jac"],
            min_step=None if math.isinf(hmin) else hmin,
            min_step_source=f"smallest of the first and last step sizes {plugin.upper()} "
            "reports per call (the minimum over all steps is not exposed)",
            wall_time_s=tot["wall"], build_time_s=sim.loop_build_time_s + runner.build_time,
            rtol=s.rtol, atol=s.atol, regularization=s.regularization, law=s.law,
            status=status, horizon=s.horizon, nonlinear_failures=tot["ncf"],
            max_steps=s.max_steps, messages="".join(messages)[-2000:],
            linear_solver=runner.linear_solver, evaluation=runner.evaluation)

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
        return _finish(loop, ts, xs, ft, fs, fe, fixed, s, stats(status), runner.gains)

    def fine_block(xf: FloatArray, start: int, k: int):
        pos = xf.T.reshape(k, n, p)
        times = t_out[start] + dt * np.arange(1, k + 1)
        scale, mind = step_summary(pos, formation.edges)
        return pos, times, scale, mind

    def fail(reason: str, t_fail: float | None, extra: tuple | None = None) -> IntegrationError:
        return IntegrationError(reason, t_fail, partial(reason, extra))

    runner.prepare()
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
            raise fail(collision_message(formation, pos[j], mind[j]), float(times[j]), extra)
        out_t.extend(float(v) for v in t_out[c0 + 1: c0 + 1 + nq])
        out_x.extend(pos[r - 1:: r])
        fine_t.append(times)
        fine_s.append(scale)
        fine_e.append(mind)
        x0 = xf[:, -1]
        sim.live.update(t=float(t_out[c0 + nq]), steps=tot["steps"], wall=tot["wall"])
        if progress is not None:
            progress(float(t_out[c0 + nq]), s.horizon)
        if not fixed and tot["steps"] > s.max_steps and c0 + nq < n_int:
            raise fail(f"too much work: {tot['steps']} steps exceed the step limit "
                       f"max_steps = {s.max_steps}", float(t_out[c0 + nq]))
    runner.spent(tot["wall"])
    return _finish(loop, out_t, out_x, fine_t, fine_s, fine_e, fixed, s, stats("success"),
                   runner.gains)



def with_error_estimate(sim: Simulator, x_init: FloatArray, traj: Trajectory) -> Trajectory:
    """Estimate a fixed-step run's error by step doubling; warn when it exceeds the tolerance.

    The same run is repeated with twice the step (half the steps per output
    interval; with one step per interval, with half the step instead) and the
    largest difference ``D`` of any coordinate at the output times gives
    Richardson's estimate of the run's error, ``D / (2^q - 1)`` (``D 2^q /
    (2^q - 1)`` when the check run is the finer one), ``q`` the method's order
    (RK4: 4; CasADi's Radau collocation of degree 3: 5). It assumes the
    solution is smooth at the step's scale; where it is not (the chattering of
    the exact law, ``eps = 0``) the two runs part ways and ``D`` itself is of
    the order of the error, far above the tolerance, which is what a
    variable-step method is asked for: ``rtol max(1, max |x|) + atol``.

    Parameters
    ----------
    sim : Simulator
        The simulator that ran (its coarse runner is cached).
    x_init : ndarray, shape (n, p)
        The start.
    traj : Trajectory
        The fixed-step run.

    Returns
    -------
    Trajectory
        ``traj`` with ``stats.error_estimate``, ``error_tolerance`` and
        ``error_estimate_method`` set.

    Warns
    -----
    NumericalApproximationWarning
        When the estimate exceeds the tolerance (or the check run failed).
    """
    s, f = sim.settings, sim.formation
    r = sim._per
    r2 = r // 2 if r >= 2 else 2
    dt2 = s.horizon / (sim._n_int * r2)
    if sim._check_runner is None:
        sim._check_runner = _Runner(sim.loop, s, dt2)
    assert sim._runner is not None
    sim._check_runner.gains = sim._runner.gains  # the run's gains and parameters
    sim._check_runner.parameters = sim._runner.parameters
    k = sim._n_int * r2
    q = FIXED_STEP_ORDER[s.integrator]
    factor = 1.0 / (2**q - 1) if r2 < r else 2**q / (2**q - 1)
    how = "twice the step" if r2 < r else "half the step"
    method = (f"step doubling: the same {s.integrator} run with {how} ({dt2:.3g}); the largest "
              f"coordinate difference at the output times x {factor:.3g} (Richardson, order {q})")
    try:
        xf, _, _, _ = sim._check_runner.run(k, x_init.ravel().astype(float), 0.0)
        other = np.asarray(xf).T.reshape(k, f.n, f.dimension)[r2 - 1:: r2]
        with np.errstate(invalid="ignore"):
            diff = float(np.abs(other - traj.x[1:]).max()) if traj.t.size > 1 else 0.0
        estimate = diff * factor if math.isfinite(diff) else math.inf
    except _RunFailure:
        estimate = math.inf
    tol = s.rtol * max(1.0, float(np.abs(traj.x).max())) + s.atol
    stats = dataclasses.replace(traj.stats, error_estimate=estimate, error_tolerance=tol,
                                error_estimate_method=method)
    if not estimate <= tol:
        warnings.warn(
            f"{s.integrator} has no error control: its estimated error {estimate:.3g} (step "
            f"doubling) exceeds the tolerance {tol:.3g} (rtol max(1, max|x|) + atol); this "
            f"trajectory is not accurate (use cvodes, or a smaller step_size than "
            f"{sim._dt:.3g})", NumericalApproximationWarning, stacklevel=3)
    return dataclasses.replace(traj, stats=stats)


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


def _finish(loop: Any, ts: list, xs: list, ft: list, fs: list, fe: list, fixed: bool,
            s: SimulationSettings, stats: SolverStats, gains: FloatArray) -> Trajectory:
    source = (
        "integrator steps (fixed step)" if fixed else
        f"dense output of {casadi_plugin(s.integrator).upper()} on a grid "
        f"{s.steps_per_interval}x finer than the output grid (internal step times are not "
        "exposed by CasADi)")
    return finish_trajectory(loop, ts, xs, ft, fs, fe, stats, source, gains)
