"""The sampled-data closed loop: law (3) as a digital controller runs it.

At every sample instant ``t_k = k h`` each follower measures the bearings to
its neighbours (with the noise and bias of
:mod:`bearingcert.implementation.model`), the controller computes ``u_i``
from the measurements taken ``delay`` samples earlier, saturates it and
holds it until ``t_k+1``. Between samples the followers move under
``dx_i/dt = psi_i(x_i, t) + u_i`` with ``u_i`` constant, which is not stiff
in ``u`` and has no linear algebra, so it is integrated by fixed-step
classical RK4 (``substeps`` steps per period), vectorised over robots; when
every ``psi_i = 0`` the flow is exact (``x + (t - t_k) u_i``). The moving
leaders follow ``v(t)`` (RK4, exact for ``v`` of degree <= 3, or the closed
form of its integral on the exact flow).

Cost per sample: ``O(m)`` for the bearings, the measurement and the scatter
(numba kernels when installed, :mod:`bearingcert.implementation.kernels`),
``O(n)`` per RK4 stage; no linear solves.

What is recorded, beside the :class:`~bearingcert.simulation.trajectory.Trajectory`
(on the output grid, which is made of sample instants; ``control`` is the
held input ``||u_i||``):

* **between samples**: ``||e||``, ``S`` and the shortest edge at every RK4
  substep end and at every substep midpoint (the cubic Hermite interpolant
  of the two ends and their derivatives, as accurate as RK4 itself); the
  trajectory's ``step_times`` are these points and the sample instants, so
  Assumptions 2 and 4 are checked between samples too. The *inter-sample
  excess* is how far ``||e||`` rises above its values at the period's two
  sample instants.
* **saturation**: the fraction of followers saturated at each sample; the
  *duty cycle* is its mean (the fraction of follower-samples saturated).
* **stiffness**: ``h_sub rho``, with ``rho = ||k3 - k2|| / ||(h_sub/2)(k2 - k1)||``
  per follower (the two middle RK4 stages share their time, so this is a
  local Lipschitz estimate of ``psi``), against RK4's stability limit
  (:data:`~bearingcert.tolerances.RK4_STABILITY_LIMIT`): above it the
  substeps are too long for ``psi`` and the run says so.

The input at ``t_k`` of a run without noise, bias, delay and saturation is
exactly the continuous law's input at ``x(t_k)``; as ``h -> 0`` the run
converges to the continuous one at first order (zero-order hold).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from bearingcert.dynamics.laws import ControlLaw, get_law
from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.implementation.kernels import Kernels, get_kernels
from bearingcert.implementation.model import (
    IMPLEMENTATION_FIELDS,
    DelayLine,
    draw_noise,
    resolve_implementation,
    saturate,
)
from bearingcert.jsonutil import to_jsonable
from bearingcert.rigidity.graph import collision_distance, formation_scale
from bearingcert.simulation.closedloop import initial_state, target_bearings
from bearingcert.simulation.assemble import target_trajectory
from bearingcert.simulation.settings import (
    SETTING_NAMES,
    SimulationSettings,
    resolve_settings,
    split_overrides,
)
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.spec.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.spec.formation import Formation, leader_displacement
from bearingcert.spec.loader import FormationLike, as_formation
from bearingcert.spec.model import ImplementationSpec
from bearingcert.symbolic.backends import compile_expression
from bearingcert.tolerances import RK4_STABILITY_LIMIT
from bearingcert.types import FloatArray, KernelBackend, SampledIntegrator

__all__ = [
    "SampledController",
    "SampleRecord",
    "SampledRun",
    "SampledSimulator",
    "simulate_sampled",
    "flow_is_exact",
    "sampled_steps",
    "USED_SETTINGS",
]

#: The simulation settings the sampled-data loop uses; an explicit override of any other
#: (``integrator``, ``rtol``, ``atol`` ...: the continuous integrators') is an error.
USED_SETTINGS: tuple[str, ...] = ("horizon", "points", "law", "regularization", "max_steps")


def _psi_is_zero(formation: Formation) -> bool:
    g = formation.dynamics_groups
    if g.default is not None and g.default_followers.size and any(e != 0 for e in g.default):
        return False
    return all(e == 0 for pos in g.override_followers.tolist() for e in formation.dynamics[pos])


def flow_is_exact(formation: Formation) -> bool:
    """True when the followers' flow between two samples is computed exactly.

    That is when every ``psi_i = 0`` and the leaders are fixed or move along a
    closed-form path (:func:`~bearingcert.spec.formation.leader_displacement`);
    otherwise each sample period is integrated by ``substeps`` RK4 steps.

    Parameters
    ----------
    formation : Formation

    Returns
    -------
    bool
    """
    if not _psi_is_zero(formation):
        return False
    return not formation.moving_leaders or leader_displacement(formation) is not None


def sampled_steps(horizon: float, period: float, substeps: int, exact: bool) -> tuple[int, int]:
    """The samples over the horizon and the steps per sample of the sampled-data loop.

    Parameters
    ----------
    horizon, period : float
    substeps : int
        RK4 steps per sample period when the flow is not exact.
    exact : bool
        :func:`flow_is_exact`.

    Returns
    -------
    tuple of int
        ``(N, sub)``: ``N`` samples, ``sub`` steps each (1 for the exact flow);
        the loop takes ``N sub`` steps, held against ``max_steps``.

    Examples
    --------
    >>> sampled_steps(10.0, 0.01, 4, False), sampled_steps(10.0, 0.01, 4, True)
    ((1000, 4), (1000, 1))
    """
    return max(1, math.ceil(horizon / period - 1e-9)), (1 if exact else int(substeps))


class _PsiField:
    """``psi`` of every follower, vectorised over the followers on ``dynamics.default``."""

    def __init__(self, formation: Formation) -> None:
        p = formation.dimension
        g = formation.dynamics_groups
        args = (TIME, ROBOT_ID, *position_symbols(p))
        self.p, self.nf = p, formation.n_followers
        self.cols = g.default_followers
        self.all_default = bool(self.cols.size == self.nf and
                                np.array_equal(self.cols, np.arange(self.nf)))
        self.ids = g.default_ids
        self.default = ([compile_expression(e, args) for e in g.default]
                        if self.cols.size and g.default is not None else [])
        self.rest = [(pos, [compile_expression(e, args) for e in formation.dynamics[pos]])
                     for pos in g.override_followers.tolist()
                     if any(e != 0 for e in formation.dynamics[pos])]
        self.evaluations = 0

    def __call__(self, t: float, Xf: FloatArray) -> FloatArray:
        self.evaluations += 1
        out = np.zeros((self.nf, self.p))
        if self.default:
            if self.all_default:
                coords = [Xf[:, k] for k in range(self.p)]
                for k, fn in enumerate(self.default):
                    out[:, k] = fn(t, self.ids, *coords)
            else:
                coords = [Xf[self.cols, k] for k in range(self.p)]
                for k, fn in enumerate(self.default):
                    out[self.cols, k] = fn(t, self.ids, *coords)
        for pos, fns in self.rest:
            coords = [float(Xf[pos, k]) for k in range(self.p)]
            for k, fn in enumerate(fns):
                out[pos, k] = float(fn(t, 0.0, *coords))
        return out


class SampledController:
    """The digital controller: measurement rows, the measurement and the input.

    Built once per formation and law. Measurement ``r`` is one follower's
    measurement of one edge: the tails' measurements (edges with a follower
    tail, in edge order) then the heads'.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : str or ControlLaw
        The control law.
    regularization : float
        ``eps`` of the law's b-term.
    kernels : {'numba', 'numpy'}, optional
        The kernels' back end (default numba when installed).

    Attributes
    ----------
    edge, sign, robot : ndarray, shape (K,)
        Measurement ``r``'s edge, its sign (+1 tail, -1 head) and the robot measuring.
    kernels : Kernels
        The kernels used.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> f = load_formation("square")
    >>> c = SampledController(f, "compensated", 1e-6, kernels="numpy")
    >>> xi = c.measure(f.initial)
    >>> xi.shape, c.inputs(xi, 0.0).shape
    ((6, 2), (4, 2))
    """

    def __init__(self, formation: Formation, law: str | ControlLaw, regularization: float,
                 kernels: KernelBackend | None = None) -> None:
        self.formation = formation
        self.law = get_law(law)
        self.a, self.b = self.law.effective_gains(*formation.gains)
        self.eps = float(regularization)
        nl = formation.n_leaders
        e = formation.edges
        self.tails = np.ascontiguousarray(e[:, 0], dtype=np.int64)
        self.heads = np.ascontiguousarray(e[:, 1], dtype=np.int64)
        tail_rows = np.flatnonzero(self.tails >= nl)
        head_rows = np.flatnonzero(self.heads >= nl)
        self.edge = np.concatenate([tail_rows, head_rows]).astype(np.int64)
        self.sign = np.concatenate([np.ones(tail_rows.size), -np.ones(head_rows.size)])
        self.robot = np.concatenate([self.tails[tail_rows], self.heads[head_rows]]).astype(np.int64)
        self.zstar = np.ascontiguousarray(target_bearings(formation)) if formation.m else \
            np.zeros((0, formation.dimension))
        self.kernels: Kernels = get_kernels(kernels)
        self._bound = compile_expression(formation.bound, (TIME,))

    @property
    def count(self) -> int:
        """Number of measurements per sample, K."""
        return int(self.edge.size)

    def psitilde(self, t: float) -> float:
        """``psitilde(t)``.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        float
        """
        return float(self._bound(t))

    def bearings(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """True unit bearings and lengths of every edge.

        Parameters
        ----------
        X : ndarray, shape (n, p)
            Positions.

        Returns
        -------
        Z : ndarray, shape (m, p)
        L : ndarray, shape (m,)
        """
        return self.kernels.bearings(np.ascontiguousarray(X, dtype=float), self.tails, self.heads)

    def measure(self, X: FloatArray, *, noise: float = 0.0, bias: float = 0.0,
                angles: FloatArray | None = None, directions: FloatArray | None = None,
                bearings: FloatArray | None = None) -> FloatArray:
        """The bearing errors the followers measure (:mod:`~bearingcert.implementation.model`).

        Parameters
        ----------
        X : ndarray, shape (n, p)
            Positions at the sample instant.
        noise, bias : float
            The angular noise (std) and bias, radians.
        angles, directions : ndarray, optional
            The standard normals of the noise
            (:func:`~bearingcert.implementation.model.draw_noise`).
        bearings : ndarray, shape (m, p), optional
            The true bearings, when already computed.

        Returns
        -------
        ndarray, shape (K, p)
            ``xi`` of each measurement, in its edge's orientation.
        """
        Z = self.bearings(X)[0] if bearings is None else bearings
        return self.kernels.measure(Z, self.edge, self.sign, self.zstar, float(noise), float(bias),
                                    angles, directions)

    def inputs(self, xi: FloatArray, t: float) -> FloatArray:
        """The law's input of every robot from measured bearing errors (before saturation).

        Parameters
        ----------
        xi : ndarray, shape (K, p)
            Measured bearing errors (:meth:`measure`).
        t : float
            The actuation time (``psitilde(t)`` of the b-term).

        Returns
        -------
        ndarray, shape (n, p)
            Zero for the leaders.
        """
        term = self.law.numpy_term(xi, a=self.a, b=self.b, psitilde=self.psitilde(t), eps=self.eps)
        return self.kernels.scatter(np.asarray(term, dtype=float), self.robot, self.sign,
                                    self.formation.n)


@dataclass(frozen=True, eq=False)
class SampleRecord:
    """Everything at every sample (``simulate_sampled(..., record=True)``; small runs only).

    Attributes
    ----------
    times : ndarray, shape (N+1,)
        Sample instants (the last is the horizon).
    states : ndarray, shape (N+1, n, p)
        Positions at the sample instants.
    measurements : ndarray, shape (N, K, p)
        The bearing errors measured at each sample (before the delay).
    inputs : ndarray, shape (N, n, p)
        The input held on ``[t_k, t_k+1)`` (after the delay and the saturation).
    unsaturated : ndarray, shape (N, n, p)
        The same before the saturation.
    """

    times: FloatArray
    states: FloatArray
    measurements: FloatArray
    inputs: FloatArray
    unsaturated: FloatArray


@dataclass(frozen=True, eq=False)
class SampledRun:
    """A sampled-data run: its trajectory and what only a sampled run has.

    Attributes
    ----------
    trajectory : Trajectory
        On an output grid of sample instants; ``stats.integrator`` is
        ``sampled-zoh(rk4)`` or ``exact-flow``, ``stats.steps`` the number of
        samples; the same checks and reports as a continuous run apply.
    implementation : ImplementationSpec
        The controller simulated.
    settings : SimulationSettings
        Horizon, output points, law and ``eps``.
    integrator : {'sampled-zoh(rk4)', 'exact-flow'}
        How the robots moved between samples.
    kernels : {'numba', 'numpy'}
        The back end of the per-edge kernels.
    samples : int
        Number of sample periods N (the last may be shorter, to end at the horizon).
    substeps : int
        RK4 steps per period (1 on the exact flow).
    sample_times : ndarray, shape (N+1,)
        The sample instants.
    sample_error : ndarray, shape (N+1,)
        ``||e(t_k)||``.
    period_max_error : ndarray, shape (N,)
        ``max ||e||`` over each period (its two instants, the substep ends and midpoints).
    intersample_excess : float
        ``max_k`` of how far ``||e||`` rises inside period k above
        ``max(||e(t_k)||, ||e(t_k+1)||)``.
    max_intersample_motion : float
        The farthest a follower moves in one period.
    saturated_fraction : ndarray, shape (N,)
        Fraction of the followers saturated at each sample (zeros without saturation).
    saturation_duty_cycle : float
        Fraction of follower-samples saturated.
    saturation_any : float
        Fraction of samples with at least one follower saturated.
    robot_duty_cycle : ndarray, shape (n_f,)
        Fraction of samples each follower was saturated.
    max_input : float
        Largest ``||u_i||`` applied (after saturation), over all samples.
    max_unsaturated_input : float
        Largest ``||u_i||`` the law asked for.
    stiffness : float or None
        Largest ``h_sub rho`` (see the module docstring); None on the exact flow.
    stiffness_time : float or None
        When it occurred.
    rk4_stable : bool or None
        ``stiffness <= RK4_STABILITY_LIMIT``; None on the exact flow.
    psi_evaluations : int
        Evaluations of the followers' ``psi``.
    wall_time_s : float
        Wall time of the loop.
    build_time_s : float
        Wall time of building the controller and ``psi`` (and compiling the kernels).
    record : SampleRecord or None
        Every sample's state, measurement and input, when asked for.
    """

    trajectory: Trajectory
    implementation: ImplementationSpec
    settings: SimulationSettings
    integrator: SampledIntegrator
    kernels: KernelBackend
    samples: int
    substeps: int
    sample_times: FloatArray
    sample_error: FloatArray
    period_max_error: FloatArray
    intersample_excess: float
    max_intersample_motion: float
    saturated_fraction: FloatArray
    saturation_duty_cycle: float
    saturation_any: float
    robot_duty_cycle: FloatArray
    max_input: float
    max_unsaturated_input: float
    stiffness: float | None
    stiffness_time: float | None
    rk4_stable: bool | None
    psi_evaluations: int
    wall_time_s: float
    build_time_s: float
    record: SampleRecord | None = None

    @property
    def period(self) -> float:
        """The sample period h."""
        return float(self.implementation.period)

    def to_dict(self) -> dict[str, Any]:
        """The run's figures as JSON-ready data (no per-sample arrays).

        Returns
        -------
        dict
        """
        return to_jsonable({
            "implementation": self.implementation.model_dump(),
            "integrator": self.integrator, "kernels": self.kernels, "samples": self.samples,
            "substeps": self.substeps, "final_error": float(self.sample_error[-1]),
            "max_error": float(max(self.sample_error.max(), self.period_max_error.max(initial=0))),
            "intersample_excess": self.intersample_excess,
            "max_intersample_motion": self.max_intersample_motion,
            "saturation_duty_cycle": self.saturation_duty_cycle,
            "saturation_any": self.saturation_any,
            "max_input": self.max_input, "max_unsaturated_input": self.max_unsaturated_input,
            "stiffness": self.stiffness, "stiffness_time": self.stiffness_time,
            "rk4_stable": self.rk4_stable, "psi_evaluations": self.psi_evaluations,
            "wall_time_s": self.wall_time_s, "build_time_s": self.build_time_s,
        })


def _split(overrides: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    known = SETTING_NAMES + IMPLEMENTATION_FIELDS
    split_overrides(overrides, known, "sampled-simulation setting")
    sim = {k: v for k, v in overrides.items() if k in SETTING_NAMES}
    impl = {k: v for k, v in overrides.items() if k in IMPLEMENTATION_FIELDS}
    for name, value in sim.items():
        if value is not None and name not in USED_SETTINGS:
            raise ArgumentError(f"simulation setting {name!r} is not used by the sampled-data "
                                "loop (fixed-step RK4 between samples, or the exact flow)")
    return sim, impl


class SampledSimulator:
    """The sampled-data loop built once (controller, ``psi``, kernels), run from any start.

    A campaign builds one per worker and calls :meth:`run` per sample, with
    per-run implementation overrides (seed, noise, period ...).

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.spec.as_formation`).
    implementation : ImplementationSpec or dict, optional
        Replaces the spec's ``implementation:`` section.
    settings : SimulationSettings, optional
        Replaces the spec's ``simulation`` section (horizon, points, law, eps).
    law : str or ControlLaw, optional
        A registered control law; default ``settings.law``.
    kernels : {'numba', 'numpy'}, optional
        The kernels' back end; default numba when installed.
    **overrides
        Simulation settings (``horizon``, ``points``, ``regularization``,
        ``max_steps``, ``law``) and implementation fields (``period``,
        ``noise``, ``bias``, ``delay``, ``saturation``, ``seed``,
        ``substeps``). Unknown names, and the integrator settings the loop
        does not use (``integrator``, ``rtol`` ...), are an ``ArgumentError``.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> sim = SampledSimulator(load_formation("square"), period=0.05, horizon=2, points=5)
    >>> run = sim.run(implementation={"period": 0.05, "noise": 0.01, "seed": 3})
    >>> run.samples, run.trajectory.stats.integrator, run.trajectory.t.tolist()
    (40, 'sampled-zoh(rk4)', [0.0, 0.5, 1.0, 1.5, 2.0])
    """

    def __init__(self, formation: FormationLike, implementation: Any = None,
                 settings: SimulationSettings | None = None, *, law: str | ControlLaw | None = None,
                 kernels: KernelBackend | None = None, **overrides: Any) -> None:
        formation = as_formation(formation)
        start = time.perf_counter()
        sim, impl = _split(overrides)
        if law is not None:
            sim["law"] = get_law(law).name
        self.formation = formation
        self.settings = resolve_settings(formation, settings, **sim)
        self.implementation = resolve_implementation(formation, implementation, impl)
        self.controller = SampledController(formation, self.settings.law,
                                            self.settings.regularization, kernels)
        self.psi_zero = _psi_is_zero(formation)
        self.psi = None if self.psi_zero else _PsiField(formation)
        self._velocity = (None if formation.leader_velocity is None else
                          [compile_expression(v, (TIME,)) for v in formation.leader_velocity])
        disp = leader_displacement(formation) if formation.moving_leaders else ()
        self._displacement = (None if disp is None or not formation.moving_leaders else
                              [compile_expression(d, (TIME,)) for d in disp])
        self.collision = collision_distance(formation.targets, formation.edges)
        self.build_time_s = time.perf_counter() - start
        self.runs = 0

    @property
    def exact_flow(self) -> bool:
        """True when the followers' flow between samples is exact (every ``psi_i = 0``)."""
        return self.psi_zero and (not self.formation.moving_leaders
                                  or self._displacement is not None)  # = flow_is_exact

    def _velocity_at(self, t: float) -> FloatArray:
        return np.array([float(v(t)) for v in self._velocity])

    def _offset(self, t: float, X: FloatArray, X0: FloatArray) -> FloatArray | None:
        """``x*(t) - x*(0)`` (a common shift), or None for fixed leaders."""
        if not self.formation.moving_leaders:
            return None
        if self._displacement is not None:
            return np.array([float(d(t)) for d in self._displacement])
        return X[0] - X0[0]

    def run(self, x0: FloatArray | None = None, *, implementation: Any = None,
            record: bool = False) -> SampledRun:
        """Run the sampled-data loop.

        Parameters
        ----------
        x0 : array_like, shape (n, p) or (n_f, p), optional
            Initial positions replacing the spec's.
        implementation : ImplementationSpec or dict, optional
            This run's controller; default the simulator's.
        record : bool
            Keep every sample's state, measurement and input
            (:class:`SampleRecord`; memory ``O(N K p)``).

        Returns
        -------
        SampledRun

        Raises
        ------
        IntegrationError
            When two neighbours collide or the state becomes NaN;
            ``err.partial`` is the trajectory on the output instants before it.
        ArgumentError
            For a bad ``x0`` or implementation, or more substeps than ``max_steps``.
        """
        impl = self.implementation if implementation is None else \
            resolve_implementation(self.formation, implementation)
        self.runs += 1
        return _run(self, initial_state(self.formation, x0), impl, record)


def simulate_sampled(
    formation: FormationLike,
    *,
    x0: FloatArray | None = None,
    implementation: Any = None,
    settings: SimulationSettings | None = None,
    law: str | ControlLaw | None = None,
    record: bool = False,
    kernels: KernelBackend | None = None,
    **overrides: Any,
) -> SampledRun:
    """Simulate the sampled-data closed loop of a formation (the law as robots run it).

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.spec.as_formation`).
    x0 : array_like, shape (n, p) or (n_f, p), optional
        Initial positions replacing the spec's.
    implementation : ImplementationSpec or dict, optional
        Replaces the spec's ``implementation:`` section.
    settings : SimulationSettings, optional
        Replaces the spec's ``simulation`` section.
    law : str or ControlLaw, optional
        A registered control law; default ``simulation.law``.
    record : bool
        Keep every sample (:class:`SampleRecord`).
    kernels : {'numba', 'numpy'}, optional
        The kernels' back end; default numba when installed.
    **overrides
        Simulation settings (``horizon``, ``points``, ``regularization``,
        ``max_steps``) and implementation fields (``period``, ``noise``,
        ``bias``, ``delay``, ``saturation``, ``seed``, ``substeps``).

    Returns
    -------
    SampledRun
        ``.trajectory`` is a :class:`~bearingcert.simulation.trajectory.Trajectory`.

    Raises
    ------
    ArgumentError
        For an unknown or bad setting, no ``period`` (and no ``implementation:``
        section), or an integrator setting the loop does not use.
    IntegrationError
        On a collision or a NaN state (``err.partial`` holds the trajectory before it).

    See Also
    --------
    SampledSimulator : build once, run from many starts.
    bearingcert.simulation.simulate : the continuous law.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> run = simulate_sampled(load_formation("square"), period=0.02, noise=0.0175, seed=1,
    ...                        horizon=10, points=11)
    >>> run.samples, run.trajectory.x.shape, bool(run.trajectory.final_error < 0.05)
    (500, (11, 4, 2), True)
    """
    formation = as_formation(formation)
    sim = SampledSimulator(formation, implementation, settings, law=law, kernels=kernels,
                           **overrides)
    return sim.run(x0, record=record)


# --------------------------------------------------------------------------- the loop


def _run(sim: SampledSimulator, x_init: FloatArray, impl: ImplementationSpec,
         record: bool) -> SampledRun:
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
    targets, method = target_trajectory(f, t, x)
    err = np.linalg.norm(x - targets, axis=-1)
    y = x[:, f.edges[:, 1], :] - x[:, f.edges[:, 0], :]
    lengths = np.linalg.norm(y, axis=-1)
    zstar = sim.controller.zstar
    with np.errstate(invalid="ignore", divide="ignore"):
        xi = (np.linalg.norm(y / lengths[..., None] - zstar[None], axis=-1) if f.m
              else np.zeros((t.size, 0)))
    control = np.zeros((t.size, f.n))
    for row, u in enumerate(us[: t.size]):
        control[row, nl:] = u
    if len(us) < t.size and us:  # the last output instant is the horizon: the last held input
        control[len(us):, nl:] = us[-1]
    times = np.concatenate([sample_t, st])
    order = np.argsort(times, kind="stable")
    return Trajectory(
        t=t, x=x, targets=targets, errors=err, error_norm=np.sqrt((err**2).sum(axis=1)),
        scale=np.atleast_1d(formation_scale(x)),
        min_edge_length=lengths.min(axis=1) if f.m else np.full(t.size, np.inf),
        edge_lengths=lengths, xi_norm=xi, control=control,
        step_times=times[order], step_scale=np.concatenate([sample_s, ss])[order],
        step_min_edge_length=np.concatenate([sample_e, se])[order],
        step_source="sample instants, RK4 substep ends and substep midpoints (cubic Hermite "
        "interpolation of the substep's ends)",
        stats=stats, ids=f.ids, n_leaders=nl, edges=f.edges, formation_name=f.name,
        sha256=f.sha256, moving_leaders=f.moving_leaders, target_method=method)
