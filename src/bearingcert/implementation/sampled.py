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

Here: :class:`SampledSimulator` and :func:`simulate_sampled`; the controller
in :mod:`~bearingcert.implementation.controller`, the loop in
:mod:`~bearingcert.implementation.loop`, what a run returns in
:mod:`~bearingcert.implementation.result` (all importable from here).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from bearingcert.dynamics.laws import ControlLaw, get_law
from bearingcert.errors import ArgumentError
from bearingcert.implementation.controller import (
    SampledController,
    _psi_is_zero,
    _PsiField,
    flow_is_exact,
    sampled_steps,
)
from bearingcert.implementation.loop import run_loop
from bearingcert.implementation.model import IMPLEMENTATION_FIELDS, resolve_implementation
from bearingcert.implementation.result import SampledRun, SampleRecord
from bearingcert.graph import collision_distance
from bearingcert.simulation.closedloop import initial_state
from bearingcert.simulation.settings import (
    SETTING_NAMES,
    SimulationSettings,
    resolve_settings,
    split_overrides,
)
from bearingcert.symbolic.expressions import TIME
from bearingcert.model.formation import leader_displacement
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.symbolic.backends import compile_expression
from bearingcert.types import FloatArray, KernelBackend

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
        (:func:`bearingcert.model.as_formation`).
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
    >>> from bearingcert.model import load_formation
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
        return run_loop(self, initial_state(self.formation, x0), impl, record)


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
        (:func:`bearingcert.model.as_formation`).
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
    >>> from bearingcert.model import load_formation
    >>> run = simulate_sampled(load_formation("square"), period=0.02, noise=0.0175, seed=1,
    ...                        horizon=10, points=11)
    >>> run.samples, run.trajectory.x.shape, bool(run.trajectory.final_error < 0.05)
    (500, (11, 4, 2), True)
    """
    formation = as_formation(formation)
    sim = SampledSimulator(formation, implementation, settings, law=law, kernels=kernels,
                           **overrides)
    return sim.run(x0, record=record)
