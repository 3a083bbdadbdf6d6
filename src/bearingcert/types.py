"""Type aliases shared across bearingcert (one module, as in PyRigi)."""

from __future__ import annotations

from typing import Literal, TypeAlias, Union

import numpy as np
import numpy.typing as npt

__all__ = [
    "RobotId",
    "Coordinate",
    "Role",
    "Integrator",
    "Law",
    "SigmaSetting",
    "Interval",
    "FloatArray",
    "IntArray",
    "Objective",
    "Verdict",
    "OutputFormat",
]

#: A robot's id in a spec: an integer (as in the paper) or a name.
RobotId: TypeAlias = Union[int, str]
#: A coordinate in a spec: a number or a constant expression string.
Coordinate: TypeAlias = Union[int, float, str]
#: The role of a robot.
Role: TypeAlias = Literal["leader", "follower"]
#: Integrators of the closed loop.
Integrator: TypeAlias = Literal["cvodes", "idas", "rk", "collocation"]
#: Control laws: the paper's compensated law (3) or the plain bearing law (b = 0).
Law: TypeAlias = Literal["compensated", "plain"]
#: A closed interval ``(lo, hi)``.
Interval: TypeAlias = tuple[float, float]
#: Assumption 4's sigma: ``"auto"``, a number, or an interval.
SigmaSetting: TypeAlias = Union[Literal["auto"], float, Interval]
#: Gain-design objectives.
Objective: TypeAlias = Literal["max-rate", "min-bound", "min-gain", "pareto"]
#: Certificate verdicts.
Verdict: TypeAlias = Literal["certified", "empirical", "failed", "inconclusive"]
#: Report formats.
OutputFormat: TypeAlias = Literal["html", "pdf", "json"]

FloatArray: TypeAlias = npt.NDArray[np.float64]
IntArray: TypeAlias = npt.NDArray[np.int64]
