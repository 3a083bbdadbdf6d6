"""The ``cvode`` back end: SUNDIALS CVODE (scikit-sundae) on compiled kernels, for large formations.

The same closed loop (11), the same BDF method with the same ``rtol``,
``atol`` and ``eps`` as CasADi's CVODES, organised for formations of
hundreds to thousands of robots:

- the right-hand side and the exact Jacobian are numba kernels
  (:mod:`bearingcert.simulation.kernels`); the Jacobian is written into a
  CSR pattern fixed once (``p x p`` blocks along the sensing graph);
  ``psi_i`` and its ``p x p`` derivative are NumPy code of the spec's
  expressions, vectorised over the followers that share ``dynamics.default``;
- the Newton systems ``(I - gamma J) d = r`` are solved by GMRES (SUNDIALS
  SPGMR) with ``J v`` from the stored Jacobian (so the Newton iteration is
  CVODE's modified Newton, exactly as with a direct solver) and a
  preconditioner that is an *exact* factorisation when it matters and a
  cheap one when it suffices: the ILU(0) factors of ``I - gamma J`` while
  ``gamma max_i |J_ii|`` is below :data:`ILU_GAMMA_LIMIT` (small steps, the
  Newton matrix is close to the identity except along the few stiff edges),
  else a SuperLU factorisation in nested-dissection order. A factorisation is
  reused while ``gamma`` stays within a factor :data:`REFACTOR_RATIO` of the
  ``gamma`` it was made for (GMRES absorbs the difference); the Jacobian is
  re-evaluated when CVODE asks for it.

Why: the stiffness of this loop lives on the edges whose bearing error is
inside the regularisation layer ``||xi||^2 ~ eps``; each edge's entry into
that layer costs a few steps of size ``~eps / c``, so the step count grows
with the number of edges (12-15k steps for grid-1000, almost all within
the first 0.1 s, with steps below 1e-5). With a factorisation per Newton
setup (CasADi's CVODES), a 2,000-state sparse LU and its triangular solves
are the bulk of the time; on those tiny steps ILU(0) of the same matrix
factors and solves an order of magnitude faster, and GMRES needs little more
than one iteration per Newton iteration (``benchmarks/simulate.py``).

Steps are taken one at a time (CVODE's one-step mode), so the step count,
the smallest step and a progress report are exact; the fine check grid is
the solver's dense output (its interpolant), as for CVODES. Everything is
sequential (no threads): results are identical run to run on one machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from bearingcert.errors import IntegrationError
from bearingcert.graph import formation_scale
from bearingcert.rigidity.laplacian import nested_dissection_order
from bearingcert.simulation.assemble import (
    REASONS,
    collision_message,
    finish_trajectory,
    step_summary,
)
from bearingcert.simulation.compiled_loop import (
    CompiledClosedLoop,
    available,
    backend_modules,
    missing_reason,
)
from bearingcert.types import FloatArray

__all__ = [
    "available",
    "missing_reason",
    "CompiledClosedLoop",
    "integrate_cvode",
    "ILU_GAMMA_LIMIT",
    "REFACTOR_RATIO",
    "KRYLOV_DIM",
]

#: ILU(0) preconditions the Newton matrix while ``gamma * max_i |J_ii|`` is below this;
#: above it (large steps: the Newton matrix is far from the identity), a sparse LU.
ILU_GAMMA_LIMIT = 30.0
#: A factorisation made for ``gamma0`` is reused while ``gamma / gamma0`` is within
#: ``[1 / REFACTOR_RATIO, REFACTOR_RATIO]``.
REFACTOR_RATIO = 1.3
#: Krylov dimension of GMRES (SPGMR's ``maxl``).
KRYLOV_DIM = 10
#: When GMRES needed more than this many ``J v`` products per Newton iteration since the
#: last factorisation, the next factorisation is the full LU whatever ``gamma``.
ILU_MAX_ITERATIONS = 4.0
#: BDF order cap (measured: 3 takes the fewest steps here, 12.4k on grid-1000 against
#: 16.8k at 5, 15.9k at 4 and 12.6k at 2; 7.3k against 7.7k on grid-250).
MAX_ORDER = 3
#: SuperLU's diagonal pivot threshold for the full LU (1.0 is partial pivoting; a small
#: value keeps the nested-dissection order and its fill).
LU_PIVOT_THRESHOLD = 0.01
#: A right-hand side within this relative distance of a multiple of the last one reuses
#: its preconditioner solve (rounding-level differences only).
PROPORTIONAL_RTOL = 1e-13

#: Within an output interval, progress is reported (at most every 0.25 s) every this many steps.
PROGRESS_EVERY_STEPS = 200

_FLAGS = {
    -1: "TOO_MUCH_WORK", -2: "TOO_MUCH_ACC", -3: "ERR_FAILURE", -4: "CONV_FAILURE",
    -5: "LINIT_FAIL", -6: "LSETUP_FAIL", -7: "LSOLVE_FAIL", -8: "RHSFUNC_FAIL",
    -9: "FIRST_RHSFUNC_ERR", -10: "REPTD_RHSFUNC_ERR", -11: "UNREC_RHSFUNC_ERR",
}


class _Newton:
    """CVODE's Newton linear algebra: stored Jacobian, ILU(0) or SuperLU preconditioner."""

    def __init__(self, cl: CompiledClosedLoop, kernels: Any) -> None:
        self.cl, self.k = cl, kernels
        N = cl.n_states
        self.m_data = np.zeros(cl.indices.size)
        self.ilu_data = np.zeros(cl.indices.size)
        self.kind = ""
        self.gamma = math.nan
        self.dmax = 0.0
        self.have_jacobian = False
        self.lu: Any = None
        self.counts = {"jacobians": 0, "ilu": 0, "lu": 0, "psolve": 0, "jtimes": 0, "rhs": 0,
                       "reused": 0}
        self._last_in = np.zeros(N)
        self._last_out = np.zeros(N)
        self._have_last = False
        self._since = (0, 0)  # (jtimes, rhs) at the last factorisation
        self.force_lu = False
        f = cl.formation
        p = cl.p
        robots = nested_dissection_order(f.targets, f.edges, leaf=8) if f.m else np.arange(f.n)
        self.perm = (robots[:, None] * p + np.arange(p)[None, :]).ravel().astype(np.int64)
        # the permuted Newton matrix in CSC: data = m_data[self.pmap] on a fixed pattern
        marker = sps.csr_matrix((np.arange(1, cl.indices.size + 1, dtype=float), cl.indices,
                                 cl.indptr), shape=(N, N))
        permuted = sps.csc_matrix(marker[self.perm][:, self.perm])
        permuted.sort_indices()
        self.pmap = (permuted.data - 1).astype(np.int64)
        self.lu_indices, self.lu_indptr = permuted.indices, permuted.indptr

    def rhs_called(self) -> None:
        self.counts["rhs"] += 1

    def setup(self, t: float, y: FloatArray, yp: FloatArray, jok: int, jnew: list,
              gamma: float) -> None:
        cl = self.cl
        if not jok or not self.have_jacobian:
            with np.errstate(all="ignore"):
                cl.jacobian(t, y)
            self._have_last = False
            self.counts["jacobians"] += 1
            self.have_jacobian = True
            self.dmax = float(np.abs(cl.jdata[cl.diag]).max()) if cl.n_states else 0.0
            jnew[0] = 1
            self._factor(gamma)
            return
        jnew[0] = 0
        ratio = gamma / self.gamma
        if not (1.0 / REFACTOR_RATIO <= ratio <= REFACTOR_RATIO):
            self._factor(gamma)

    def _factor(self, gamma: float) -> None:
        cl, c = self.cl, self.counts
        jt, nr = c["jtimes"] - self._since[0], c["rhs"] - self._since[1]
        if self.kind == "ilu" and nr > 0 and jt / nr > ILU_MAX_ITERATIONS:
            self.force_lu = True  # ILU(0) was too weak at this gamma: exact factors next
        elif self.kind == "lu":
            self.force_lu = self.force_lu and gamma * self.dmax >= ILU_GAMMA_LIMIT / 10
        self._since = (c["jtimes"], c["rhs"])
        self.k.newton_matrix(cl.jdata, gamma, cl.diag, self.m_data)
        self.gamma = gamma
        self._have_last = False
        if gamma * self.dmax < ILU_GAMMA_LIMIT and not self.force_lu:
            self.ilu_data[:] = self.m_data
            if self.k.ilu0(cl.indptr, cl.indices, cl.diag, self.ilu_data):
                self.kind = "ilu"
                c["ilu"] += 1
                return
        A = sps.csc_matrix((self.m_data[self.pmap], self.lu_indices, self.lu_indptr),
                           shape=(cl.n_states, cl.n_states))
        try:
            self.lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=LU_PIVOT_THRESHOLD,
                                options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular in this order: let SuperLU pivot and order
            self.lu = spla.splu(A, permc_spec="COLAMD")
        self.kind = "lu"
        c["lu"] += 1

    def solve(self, t: float, y: FloatArray, yp: FloatArray, rv: FloatArray, zv: FloatArray,
              gamma: float, delta: float, lr: int) -> None:
        self.counts["psolve"] += 1
        cl = self.cl
        if self._have_last:
            # GMRES with right preconditioning ends with P^-1 of a multiple of the vector
            # it preconditioned first: after one iteration, reuse that solve
            alpha = self.k.proportional(rv, self._last_in, PROPORTIONAL_RTOL)
            if alpha == alpha:
                np.multiply(self._last_out, alpha, out=zv)
                self.counts["reused"] += 1
                return
        if self.kind == "ilu":
            self.k.ilu_solve(cl.indptr, cl.indices, cl.diag, self.ilu_data, rv, zv)
        else:
            zv[self.perm] = self.lu.solve(rv[self.perm])
        self._last_in[:] = rv
        self._last_out[:] = zv
        self._have_last = True

    def jtimes(self, t: float, y: FloatArray, yp: FloatArray, v: FloatArray,
               Jv: FloatArray) -> None:
        self.counts["jtimes"] += 1
        self.cl.jacobian_times(v, Jv)

    @property
    def description(self) -> str:
        return (f"GMRES (SUNDIALS SPGMR, Krylov dimension {KRYLOV_DIM}) on the stored exact "
                f"Jacobian, preconditioned by ILU(0) of I - gamma J while gamma max|J_ii| < "
                f"{ILU_GAMMA_LIMIT:g}, else by SuperLU in nested-dissection order; factors reused "
                f"within a factor {REFACTOR_RATIO:g} of gamma")


def integrate_cvode(sim: Any, x_init: FloatArray, chunks: int,
                    progress: Callable[[float, float], None] | None) -> Any:
    """Integrate a :class:`~bearingcert.simulation.integrate.Simulator`'s loop with CVODE.

    Parameters
    ----------
    sim : Simulator
        Its settings, CasADi loop (for the derived series) and compiled loop.
    x_init : ndarray, shape (n, p)
        Initial positions.
    chunks : int
        Progress is reported at least at these many equal pieces of the horizon
        (the integration itself is one run: no restarts).
    progress : callable, optional
        ``progress(t_reached, horizon)``; ``sim.live`` holds the steps so far.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        With ``partial`` the trajectory up to the last whole output interval.
    """
    from bearingcert.graph import collision_distance
    from bearingcert.simulation.trajectory import SolverStats

    formation, s = sim.formation, sim.settings
    cl: CompiledClosedLoop = sim.compiled
    n, p = formation.n, formation.dimension
    n_int, r, dt = sim._n_int, sim._per, sim._dt
    T = float(s.horizon)
    t_out = np.linspace(0.0, T, s.points)
    chunks = max(1, min(int(chunks), n_int))
    q = math.ceil(n_int / chunks)
    report_at = set(range(q, n_int, q)) | {n_int}
    collide = collision_distance(formation.targets, formation.edges)
    sun, kernels = backend_modules()
    newton = _Newton(cl, kernels)
    build_start = time.perf_counter()

    def rhsfn(t: float, y: FloatArray, yp: FloatArray) -> None:
        newton.counts["rhs"] += 1
        with np.errstate(all="ignore"):
            cl.rhs(t, y, yp)
        if not np.isfinite(yp).all():
            raise _NotFinite(t)

    solver = sun.cvode.CVODE(
        rhsfn, method="BDF", rtol=s.rtol, atol=s.atol, linsolver="gmres",
        krylov_dim=KRYLOV_DIM, max_order=MAX_ORDER, max_num_steps=max(10, s.max_steps),
        precond=sun.cvode.CVODEPrecond(newton.setup, newton.solve, side="right"),
        jactimes=sun.cvode.CVODEJacTimes(None, newton.jtimes),
    )
    x0 = x_init.ravel().astype(float)
    solver.init_step(0.0, x0)
    build_time = time.perf_counter() - build_start

    out_t, out_x = [0.0], [x_init.copy()]
    sc0, me0 = step_summary(x_init[None], formation.edges)
    fine_t, fine_s, fine_e = [np.zeros(1)], [sc0], [me0]
    block = np.empty((r, n * p))
    steps, since_fine, hmin = 0, 0, math.inf
    t_now = 0.0
    last: Any = None
    wall = 0.0
    last_report = time.perf_counter()
    messages: list[str] = []

    def stats(status: str) -> SolverStats:
        c = newton.counts
        return SolverStats(
            integrator="cvode", steps=steps, rejected_steps=None, rhs_evaluations=c["rhs"],
            jacobian_evaluations=c["jacobians"], min_step=None if math.isinf(hmin) else hmin,
            min_step_source="smallest accepted step (CVODE one-step mode)", wall_time_s=wall,
            build_time_s=sim.compile_time_s + build_time, rtol=s.rtol,
            atol=s.atol, regularization=s.regularization, law=s.law, status=status, horizon=T,
            nonlinear_failures=None, max_steps=s.max_steps, messages="".join(messages)[-2000:],
            linear_solver=newton.description, factorizations=c["ilu"] + c["lu"],
            factorization_kinds={"ilu0": c["ilu"], "superlu": c["lu"], "psolve": c["psolve"], "psolve_reused": c["reused"]},
            linear_iterations=c["jtimes"], evaluation="numba-compiled kernels")

    def partial(reason: str) -> Any:
        return finish_trajectory(cl, list(out_t), list(out_x), list(fine_t), list(fine_s),
                                 list(fine_e), stats(reason), _STEP_SOURCE.format(r=r))

    def fail(reason: str, t_fail: float) -> IntegrationError:
        return IntegrationError(reason, t_fail, partial(reason))

    start = time.perf_counter()
    for j in range(n_int):  # output interval j: fine points j r + 1 .. (j + 1) r
        for i in range(r):
            tf = float(t_out[j] + dt * (i + 1)) if i < r - 1 else float(t_out[j + 1])
            while t_now < tf:
                try:
                    last = res = solver.step(T, method="onestep", tstop=T)
                except _NotFinite as exc:
                    wall += time.perf_counter() - start
                    raise fail(f"the right-hand side is NaN or infinite at t = {exc.t:.6g} "
                               "(CVODE)", exc.t) from None
                except Exception as exc:  # another callback failure
                    wall += time.perf_counter() - start
                    raise fail(f"the right-hand side or the linear solver failed: "
                               f"{type(exc).__name__}: {exc}", t_now) from None
                if not res.success:
                    wall += time.perf_counter() - start
                    key = _FLAGS.get(int(res.status), str(res.status))
                    messages.append(str(res.message))
                    template = REASONS.get(key, key.lower().replace("_", " "))
                    raise fail(f"{template.format(max_steps=s.max_steps)} (CVODE: {key})",
                               float(res.t))
                h = float(res.t) - t_now
                if h > 0:
                    hmin = min(hmin, h)
                t_now = float(res.t)
                steps += 1
                since_fine += 1
                if not np.isfinite(res.y).all():
                    wall += time.perf_counter() - start
                    raise fail("the state became NaN or infinite", t_now)
                if since_fine > s.max_steps:
                    wall += time.perf_counter() - start
                    raise fail(REASONS["TOO_MUCH_WORK"].format(max_steps=s.max_steps)
                               + " (CVODE: TOO_MUCH_WORK)", t_now)
                if progress is not None and not steps % PROGRESS_EVERY_STEPS:
                    now = time.perf_counter()
                    if now - last_report > 0.25:  # inside a long output interval (the transient)
                        last_report = now
                        sim.live.update(t=t_now, steps=steps, wall=wall + now - start)
                        progress(t_now, T)
            block[i] = solver.step(tf, method="normal").y if t_now > tf else last.y
            since_fine = 0
        # the output interval is complete: its fine checks, its output row
        pos = block.reshape(r, n, p)
        times = t_out[j] + dt * np.arange(1, r + 1)
        times[-1] = t_out[j + 1]
        scale = np.atleast_1d(formation_scale(pos))
        mind = np.full(r, math.inf)
        if formation.m:
            kernels.min_edge_lengths(block, cl.tails, cl.heads, p, mind)
        hit = mind <= collide
        if hit.any():
            wall += time.perf_counter() - start
            k = int(np.argmax(hit))
            fine_t.append(times[:k])
            fine_s.append(scale[:k])
            fine_e.append(mind[:k])
            raise fail(collision_message(formation, pos[k], mind[k]), float(times[k]))
        fine_t.append(times)
        fine_s.append(scale)
        fine_e.append(mind)
        out_t.append(float(t_out[j + 1]))
        out_x.append(pos[-1].copy())
        sim.live.update(t=float(t_out[j + 1]), steps=steps,
                        wall=wall + time.perf_counter() - start)
        now = time.perf_counter()
        if progress is not None and ((j + 1) in report_at or now - last_report > 0.25):
            last_report = now
            progress(float(t_out[j + 1]), T)
        if chunks > 1 and (j + 1) in report_at and j + 1 < n_int and steps > s.max_steps:
            wall += time.perf_counter() - start
            raise fail(f"too much work: {steps} steps exceed the step limit "
                       f"max_steps = {s.max_steps}", float(t_out[j + 1]))
    wall += time.perf_counter() - start
    return finish_trajectory(cl, out_t, out_x, fine_t, fine_s, fine_e, stats("success"),
                             _STEP_SOURCE.format(r=r))


class _NotFinite(ArithmeticError):
    """The right-hand side was NaN or infinite (raised through the solver's callback)."""

    def __init__(self, t: float) -> None:
        super().__init__(f"not finite at t = {t}")
        self.t = float(t)


_STEP_SOURCE = ("dense output of CVODE on a grid {r}x finer than the output grid (the "
                "solver's interpolant; the step count and smallest step are exact)")
