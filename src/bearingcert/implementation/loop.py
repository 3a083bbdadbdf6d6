"""The sampled-data loop itself: sample, measure, delay, saturate, hold, move.

:func:`run_loop` is what :meth:`~bearingcert.implementation.sampled.SampledSimulator.run`
runs, on the simulator's controller, ``psi`` and leader paths; the method
(RK4 substeps or the exact flow, what is recorded between samples, the
stiffness estimate) is described in :mod:`bearingcert.implementation.sampled`.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.implementation.controller import sampled_steps
from bearingcert.implementation.model import DelayLine, draw_noise, saturate
from bearingcert.implementation.result import SampledRun, SampleRecord
from bearingcert.graph import formation_scale
from bearingcert.simulation.assemble import derived_series
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.model.spec import ImplementationSpec
from bearingcert.tolerances import RK4_STABILITY_LIMIT
from bearingcert.types import FloatArray

if TYPE_CHECKING:  # the simulator imports this module
    from bearingcert.implementation.sampled import SampledSimulator

__all__ = ["run_loop"]


def run_loop(sim: SampledSimulator, x_init: FloatArray, impl: ImplementationSpec,
             record: bool) -> SampledRun:
    """Run the sampled-data loop of a built simulator from ``x_init``.

    Parameters
    ----------
    sim : SampledSimulator
        Its formation, settings, controller, ``psi`` and leader paths.
    x_init : ndarray, shape (n, p)
        Initial positions (all robots).
    impl : ImplementationSpec
        This run's controller (period, noise, bias, delay, saturation, seed, substeps).
    record : bool
        Keep every sample (:class:`~bearingcert.implementation.result.SampleRecord`).

    Returns
    -------
    SampledRun

    Raises
    ------
    ArgumentError
        When the loop would take more steps than ``max_steps``.
    IntegrationError
        On a collision or a NaN state (``err.partial`` holds the trajectory before it).
    """
    f, s, ctl, psi = sim.formation, sim.settings, sim.controller, sim.psi
    p, nl, nf = f.dimension, f.n_leaders, f.n_followers
    kern = ctl.kernels
    h, horizon = float(impl.period), float(s.horizon)
    exact = sim.exact_flow
    N, sub = sampled_steps(horizon, h, impl.substeps, exact)
    if N * sub > s.max_steps:
        raise ArgumentError(f"the sampled-data loop would take {N} samples x {sub} substeps = "
                            f"{N * sub} steps, more than max_steps = {s.max_steps} (raise "
                            "max_steps, or lengthen the period)")
    times = np.minimum(np.arange(N + 1) * h, horizon)
    times[-1] = horizon
    n_out = min(int(s.points), N + 1)
    out_idx = np.unique(np.rint(np.linspace(0, N, n_out)).astype(np.int64))
    is_out = np.zeros(N + 1, dtype=bool)
    is_out[out_idx] = True
    moving = f.moving_leaders
    rng = np.random.default_rng(impl.seed)
    noise, bias = float(impl.noise), float(impl.bias)
    K = ctl.count
    angles = np.empty(K) if noise > 0 else None
    dirs = np.empty((K, 3)) if noise > 0 and p == 3 else None
    line = DelayLine(impl.delay)
    targets0 = f.targets

    X = np.array(x_init, dtype=float, order="C")
    X0 = X.copy()
    evals0 = psi.evaluations if psi is not None else 0

    # per-sample and between-sample series
    err_k = np.empty(N + 1)
    scale_k = np.empty(N + 1)
    minlen_k = np.empty(N + 1)
    inner_max = np.full(N, -np.inf)
    sat_frac = np.zeros(N)
    robot_sat = np.zeros(nf)
    step_t: list[float] = []
    step_s: list[float] = []
    step_e: list[float] = []
    out_x: list[FloatArray] = []
    out_u: list[FloatArray] = []
    motion = 0.0
    max_u = max_raw = 0.0
    stiff, stiff_t = 0.0, None
    rec_states: list[FloatArray] = []
    rec_meas: list[FloatArray] = []
    rec_in: list[FloatArray] = []
    rec_raw: list[FloatArray] = []
    Uf = np.zeros((nf, p))

    zero = np.zeros(p)

    def stats_at(t: float, Xc: FloatArray) -> tuple[float, float, bool]:
        off = sim._offset(t, Xc, X0)
        return kern.point_stats(Xc, targets0, zero if off is None else off)

    def check_point(t: float, Xc: FloatArray, k: int) -> None:
        lmin = kern.min_length(Xc, ctl.tails, ctl.heads)
        e, sc, finite = stats_at(t, Xc)
        step_t.append(t)
        step_s.append(sc)
        step_e.append(lmin)
        inner_max[k] = max(inner_max[k], e)
        _guard(t, Xc, lmin, finite)

    def _guard(t: float, Xc: FloatArray, lmin: float, finite: bool) -> None:
        if not finite or not math.isfinite(lmin):
            raise _Failure("the state became NaN or infinite", t)
        if lmin <= sim.collision:
            d = ctl.bearings(Xc)[1]
            e = int(np.argmin(d))
            a, b = (f.ids[i] for i in f.edges[e])
            raise _Failure(f"collision: robots {a!r} and {b!r} met (edge length {lmin:.3g}): "
                           "bearing undefined", t)

    start = time.perf_counter()
    try:
        P = psi(0.0, X[nl:]) if psi is not None else None
        for k in range(N + 1):
            t = float(times[k])
            Z, L = ctl.bearings(X)
            lmin = float(L.min()) if L.size else math.inf
            err_k[k], scale_k[k], finite = stats_at(t, X)
            if k == 0:  # S(0) exactly as the trajectory computes it: S0 = S(0) compares exactly
                scale_k[0] = float(formation_scale(X))
            minlen_k[k] = lmin
            _guard(t, X, lmin, finite)
            if is_out[k]:
                out_x.append(X.copy())
            if record:
                rec_states.append(X.copy())
            if k == N:
                break
            # measure, delay, compute, saturate, hold
            if noise > 0:
                draw_noise(rng, K, p, angles, dirs)
            xi = ctl.measure(X, noise=noise, bias=bias, angles=angles, directions=dirs,
                             bearings=Z)
            U = ctl.inputs(line.push(xi), t)
            Uf = U[nl:]
            raw = np.sqrt(np.einsum("ij,ij->i", Uf, Uf))
            max_raw = max(max_raw, float(raw.max(initial=0.0)))
            if record:
                rec_meas.append(xi)
                rec_raw.append(U.copy())
            Uf, active = saturate(Uf, impl.saturation)
            if impl.saturation is not None:
                hits = int(active.sum())
                sat_frac[k] = hits / nf
                robot_sat += active
                norms = np.where(active, np.linalg.norm(Uf, axis=1), raw)
            else:
                norms = raw
            max_u = max(max_u, float(norms.max(initial=0.0)))
            if is_out[k]:
                out_u.append(norms.copy())
            if record:
                rec_in.append(U.copy())
            # move to the next sample
            t_next = float(times[k + 1])
            Xk = X[nl:].copy()
            if exact:
                span = t_next - t
                Xm = X.copy()
                Xm[nl:] += (0.5 * span) * Uf
                X[nl:] += span * Uf
                if moving:
                    off_m = sim._offset(t + 0.5 * span, X, X0)
                    off_b = sim._offset(t_next, X, X0)
                    Xm[:nl] = X0[:nl] + off_m
                    X[:nl] = X0[:nl] + off_b
                check_point(t + 0.5 * span, Xm, k)
            else:
                dt = (t_next - t) / sub
                for j in range(sub):
                    ta = t + j * dt
                    tb = t_next if j == sub - 1 else t + (j + 1) * dt
                    hd = 0.5 * (tb - ta)
                    tm = ta + hd
                    step = tb - ta
                    Xa = X[nl:]
                    k1 = P + Uf
                    P2 = psi(tm, Xa + hd * k1)
                    k2 = P2 + Uf
                    P3 = psi(tm, Xa + hd * k2)
                    k3 = P3 + Uf
                    P4 = psi(tb, Xa + step * k3)
                    k4 = P4 + Uf
                    Xb = Xa + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                    Pb = psi(tb, Xb)
                    if j == 0:
                        rho = kern.stiffness(P, P2, P3, hd)
                        if rho * step > stiff:
                            stiff, stiff_t = rho * step, t
                    Xm = X.copy()
                    Xm[nl:] = 0.5 * (Xa + Xb) + (step / 8.0) * (P - Pb)
                    if moving:
                        va, vm, vb = (sim._velocity_at(tt) for tt in (ta, tm, tb))
                        lead_a = X[:nl].copy()
                        X[:nl] += (step / 6.0) * (va + 4.0 * vm + vb)
                        Xm[:nl] = 0.5 * (lead_a + X[:nl]) + (step / 8.0) * (va - vb)
                    X[nl:] = Xb
                    P = Pb
                    check_point(tm, Xm, k)
                    if j < sub - 1:
                        check_point(tb, X, k)
            dx = X[nl:] - Xk
            motion = max(motion, float(np.sqrt(np.einsum("ij,ij->i", dx, dx).max(initial=0.0))))
    except _Failure as fail:
        wall = time.perf_counter() - start
        partial = None
        if out_x:
            m_out = len(out_x)
            partial = _trajectory(sim, times[out_idx[:m_out]], out_x, out_u, np.array(step_t),
                                  np.array(step_s), np.array(step_e), times[: k + 1],
                                  scale_k[: k + 1], minlen_k[: k + 1],
                                  _stats(sim, impl, exact, sub, k, wall, fail.reason,
                                         psi, evals0, stiff))
        raise IntegrationError(fail.reason, fail.time, partial) from None
    wall = time.perf_counter() - start

    period_max = np.maximum(inner_max, np.maximum(err_k[:-1], err_k[1:]))
    excess = float(np.max(inner_max - np.maximum(err_k[:-1], err_k[1:]), initial=0.0))
    evals = (psi.evaluations - evals0) if psi is not None else 0
    stats = _stats(sim, impl, exact, sub, N, wall, "success", psi, evals0, stiff)
    traj = _trajectory(sim, times[out_idx], out_x, out_u, np.array(step_t), np.array(step_s),
                       np.array(step_e), times, scale_k, minlen_k, stats)
    rec = None
    if record:
        rec = SampleRecord(times=times.copy(), states=np.stack(rec_states),
                           measurements=np.stack(rec_meas) if rec_meas else np.zeros((0, K, p)),
                           inputs=np.stack(rec_in), unsaturated=np.stack(rec_raw))
    return SampledRun(
        trajectory=traj, implementation=impl, settings=s,
        integrator="exact-flow" if exact else "sampled-zoh(rk4)",
        kernels=kern.backend, samples=N, substeps=sub, sample_times=times, sample_error=err_k,
        period_max_error=period_max, intersample_excess=max(excess, 0.0),
        max_intersample_motion=motion, saturated_fraction=sat_frac,
        saturation_duty_cycle=float(sat_frac.mean()) if N else 0.0,
        saturation_any=float((sat_frac > 0).mean()) if N else 0.0,
        robot_duty_cycle=robot_sat / N, max_input=max_u, max_unsaturated_input=max_raw,
        stiffness=None if exact else stiff, stiffness_time=None if exact else stiff_t,
        rk4_stable=None if exact else bool(stiff <= RK4_STABILITY_LIMIT),
        psi_evaluations=evals, wall_time_s=wall, build_time_s=sim.build_time_s, record=rec)


class _Failure(Exception):
    def __init__(self, reason: str, t: float) -> None:
        super().__init__(reason)
        self.reason, self.time = reason, t


def _stats(sim: SampledSimulator, impl: ImplementationSpec, exact: bool, sub: int, samples: int,
           wall: float, status: str, psi: Any, evals0: int, stiff: float) -> SolverStats:
    s = sim.settings
    h = float(impl.period)
    name = "exact-flow" if exact else "sampled-zoh(rk4)"
    msg = (f"sample period h = {h:g} s, zero-order hold; noise {impl.noise:g} rad, bias "
           f"{impl.bias:g} rad, delay {impl.delay} samples, saturation "
           f"{'none' if impl.saturation is None else f'{impl.saturation:g}'}, seed {impl.seed}; "
           f"kernels: {sim.controller.kernels.backend}")
    if not exact:
        msg += f"; {sub} RK4 substeps per period, max h_sub rho = {stiff:.3g}"
        if stiff > RK4_STABILITY_LIMIT:
            need = math.ceil(sub * stiff / RK4_STABILITY_LIMIT)
            msg += (f" > {RK4_STABILITY_LIMIT:g}: the substeps are too long for psi (RK4 "
                    f"unstable there); use substeps >= {need}")
    return SolverStats(
        integrator=name, steps=int(samples), rejected_steps=None,
        rhs_evaluations=(psi.evaluations - evals0) if psi is not None else 0,
        jacobian_evaluations=None, min_step=h / sub,
        min_step_source="sample period (exact flow)" if exact else
        "fixed RK4 substep: period / substeps (the last period may be shorter)",
        wall_time_s=wall, build_time_s=sim.build_time_s, rtol=s.rtol, atol=s.atol,
        regularization=s.regularization, law=s.law, status=status, horizon=s.horizon,
        nonlinear_failures=None, max_steps=s.max_steps, messages=msg,
        linear_solver="none (explicit, no linear solves)",
        evaluation=f"{sim.controller.kernels.backend} kernels")


def _trajectory(sim: SampledSimulator, t: FloatArray, xs: list, us: list, st: FloatArray,
                ss: FloatArray, se: FloatArray, sample_t: FloatArray, sample_s: FloatArray,
                sample_e: FloatArray, stats: SolverStats) -> Trajectory:
    f = sim.formation
    nl = f.n_leaders
    t = np.asarray(t, dtype=float)
    x = np.stack(xs)
    control = np.zeros((t.size, f.n))
    for row, u in enumerate(us[: t.size]):
        control[row, nl:] = u
    if len(us) < t.size and us:  # the last output instant is the horizon: the last held input
        control[len(us):, nl:] = us[-1]
    times = np.concatenate([sample_t, st])
    order = np.argsort(times, kind="stable")
    return Trajectory(
        t=t, x=x, control=control,
        step_times=times[order], step_scale=np.concatenate([sample_s, ss])[order],
        step_min_edge_length=np.concatenate([sample_e, se])[order],
        step_source="sample instants, RK4 substep ends and substep midpoints (cubic Hermite "
        "interpolation of the substep's ends)",
        stats=stats, **derived_series(f, t, x))
