"""Checks along a simulated trajectory: Assumptions 1, 2 and 4, convergence figures."""

from __future__ import annotations

from bearingcert.checks.trajectory import (
    SETTLING_FRACTION,
    TRANSIENT_FRACTION,
    TrajectoryReport,
    analyze_trajectory,
    convergence_metrics,
    psi_along_trajectory,
)

__all__ = [
    "TrajectoryReport",
    "analyze_trajectory",
    "psi_along_trajectory",
    "convergence_metrics",
    "TRANSIENT_FRACTION",
    "SETTLING_FRACTION",
]
