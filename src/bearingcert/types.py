"""Type aliases shared across bearingcert: every option string is a ``Literal`` here, once.

The tuples of accepted values are derived with :func:`typing.get_args`, so a
new option is added in exactly one place.

Examples
--------
>>> INTEGRATORS
('cvodes', 'idas', 'rk', 'collocation', 'cvode', 'casadi-cvodes')
>>> VERDICTS
('certified', 'empirical', 'failed', 'inconclusive')
"""

from __future__ import annotations

from typing import Literal, TypeAlias, Union, get_args

import numpy as np
import numpy.typing as npt

__all__ = [
    "ReportFormat",
    "REPORT_FORMATS",
    "LeaderMethod",
    "LEADER_METHODS",
    "RobotId",
    "Coordinate",
    "Role",
    "Integrator",
    "Newton",
    "FrameChoice",
    "Law",
    "SigmaSetting",
    "Interval",
    "FloatArray",
    "IntArray",
    "Objective",
    "Verdict",
    "CheckStatus",
    "RigidityStatus",
    "AprioriCondition",
    "ROLES",
    "INTEGRATORS",
    "NEWTON_SCHEMES",
    "JitPolicy",
    "JIT_POLICIES",
    "OBJECTIVES",
    "VERDICTS",
    "CHECK_STATUSES",
    "RIGIDITY_STATUSES",
    "APRIORI_CONDITIONS",
    "CampaignOutcome",
    "NextStepKind",
    "StartSampling",
    "ParameterSampling",
    "CAMPAIGN_OUTCOMES",
    "START_SAMPLINGS",
    "PARAMETER_SAMPLINGS",
    "ImplementationMode",
    "SampledIntegrator",
    "KernelBackend",
    "IMPLEMENTATION_MODES",
    "SAMPLED_INTEGRATORS",
    "KERNEL_BACKENDS",
    "PracticalBound",
    "PRACTICAL_BOUNDS",
]

#: A robot's id in a spec: an integer (as in the paper) or a name.
RobotId: TypeAlias = Union[int, str]
#: A coordinate in a spec: a number or a constant expression string.
Coordinate: TypeAlias = Union[int, float, str]
#: The role of a robot.
Role: TypeAlias = Literal["leader", "follower"]
#: Integrators of the closed loop.
#: ``cvodes`` (the default) is SUNDIALS' BDF with the exact sparse Jacobian, run by CasADi's
#: CVODES for small formations and by ``cvode`` (scikit-sundae's CVODE on compiled
#: kernels) for large ones; ``casadi-cvodes`` and ``cvode`` pin one implementation.
Integrator: TypeAlias = Literal["cvodes", "idas", "rk", "collocation", "cvode", "casadi-cvodes"]
#: Linear algebra of the implicit integrators' Newton iteration.
Newton: TypeAlias = Literal["direct", "gmres"]
#: How the validated transient's plain step picks its coordinates
#: (:func:`bearingcert.proofs.prefix.enclosure.enclose_transient`): a fresh eigenbasis of the
#: Jacobian at every step (``fresh``), or the previous frame kept where carrying the error
#: into a fresh one would widen the box more (``cheaper``; docs/theory.md section 16.8).
FrameChoice: TypeAlias = Literal["fresh", "cheaper"]
#: When CasADi's right-hand side is compiled to C (see :mod:`bearingcert.simulation.jit`).
JitPolicy: TypeAlias = Literal["auto", "always", "never"]
#: A control law's registered name (see :mod:`bearingcert.dynamics.laws`; the
#: registry is open, so any registered name is valid — these two are built in).
Law: TypeAlias = str
#: A closed interval ``(lo, hi)``.
Interval: TypeAlias = tuple[float, float]
#: Assumption 4's sigma: ``"auto"``, a number, or an interval.
SigmaSetting: TypeAlias = Union[Literal["auto"], float, Interval]
#: Gain-design objectives.
Objective: TypeAlias = Literal["max-rate", "min-bound", "min-gain", "pareto"]
#: Certificate verdicts.
Verdict: TypeAlias = Literal["certified", "empirical", "failed", "inconclusive"]
#: Outcome of one check of a certificate.
CheckStatus: TypeAlias = Literal["pass", "fail", "inconclusive", "not-applicable"]
#: Outcome of the uniqueness test (Lemma 1).
RigidityStatus: TypeAlias = Literal["unique", "not unique", "inconclusive"]
#: The a-priori (invariant-ball) conditions: the paper's corrected (m_f, Sbar(r)) or the sharpened.
AprioriCondition: TypeAlias = Literal["paper", "sharpened"]

ROLES: tuple[str, ...] = get_args(Role)
INTEGRATORS: tuple[str, ...] = get_args(Integrator)
NEWTON_SCHEMES: tuple[str, ...] = get_args(Newton)
JIT_POLICIES: tuple[str, ...] = get_args(JitPolicy)
OBJECTIVES: tuple[str, ...] = get_args(Objective)
VERDICTS: tuple[str, ...] = get_args(Verdict)
CHECK_STATUSES: tuple[str, ...] = get_args(CheckStatus)
RIGIDITY_STATUSES: tuple[str, ...] = get_args(RigidityStatus)
APRIORI_CONDITIONS: tuple[str, ...] = get_args(AprioriCondition)

FloatArray: TypeAlias = npt.NDArray[np.float64]
IntArray: TypeAlias = npt.NDArray[np.int64]

#: Outcome of one campaign sample (:mod:`bearingcert.campaigns`).
NextStepKind: TypeAlias = Literal["start", "law3", "eps", "gains", "transient", "edges", "leaders"]
CampaignOutcome: TypeAlias = Literal["converged", "bounded", "diverged", "collision", "inconclusive"]
#: How a campaign draws the followers' initial errors at a radius: on the sphere or in the ball.
StartSampling: TypeAlias = Literal["sphere", "ball"]
#: How a campaign samples the spec's dynamics parameters: the nominal values, a grid, random points.
ParameterSampling: TypeAlias = Literal["nominal", "grid", "random"]

CAMPAIGN_OUTCOMES: tuple[str, ...] = get_args(CampaignOutcome)
START_SAMPLINGS: tuple[str, ...] = get_args(StartSampling)
PARAMETER_SAMPLINGS: tuple[str, ...] = get_args(ParameterSampling)

#: How ``bearingcert simulate`` runs the law: in continuous time (law (3)) or as the
#: sampled-data controller of the spec's ``implementation:`` section.
ImplementationMode: TypeAlias = Literal["continuous", "sampled"]
#: How the sampled-data loop moves the robots between samples: fixed-step RK4 under
#: ``psi_i + u_i(held)``, or the exact flow ``x + (t - t_k) u`` when every ``psi_i = 0``.
SampledIntegrator: TypeAlias = Literal["sampled-zoh(rk4)", "exact-flow"]
#: The sampled-data loop's per-edge kernels: compiled with numba, or vectorised NumPy.
KernelBackend: TypeAlias = Literal["numba", "numpy"]

IMPLEMENTATION_MODES: tuple[str, ...] = get_args(ImplementationMode)
SAMPLED_INTEGRATORS: tuple[str, ...] = get_args(SampledIntegrator)
KERNEL_BACKENDS: tuple[str, ...] = get_args(KernelBackend)

#: How :func:`bearingcert.design.leaders.select_leaders` searches: every set, greedy, or by size.
LeaderMethod: TypeAlias = Literal["auto", "exact", "greedy"]
LEADER_METHODS: tuple[str, ...] = get_args(LeaderMethod)

#: Which bound of the regularised law gave a practical radius (docs/theory.md): 15.3, the
#: near-sliding edges' compensation dropped, or 15.5, their linear gain ``b psitilde^2 / eps`` kept.
PracticalBound: TypeAlias = Literal["dropped", "linear"]
PRACTICAL_BOUNDS: tuple[str, ...] = get_args(PracticalBound)

#: A report format written by ``certify`` (the keys of ``reports.writer.REPORT_FILES``).
ReportFormat: TypeAlias = Literal["html", "pdf", "json"]
REPORT_FORMATS: tuple[str, ...] = get_args(ReportFormat)
