"""What a sampled-data run returns: :class:`SampledRun` and, on request, :class:`SampleRecord`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bearingcert.jsonutil import to_jsonable
from bearingcert.simulation.settings import SimulationSettings
from bearingcert.simulation.trajectory import Trajectory
from bearingcert.model.spec import ImplementationSpec
from bearingcert.types import FloatArray, KernelBackend, SampledIntegrator

__all__ = [
    "SampleRecord",
    "SampledRun",
]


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
        Largest ``h_sub rho`` (see :mod:`bearingcert.implementation.sampled`); None on
        the exact flow.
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
