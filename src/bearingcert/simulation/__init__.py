"""Closed-loop simulation: the right-hand side (CasADi), integrators, trajectories."""

from __future__ import annotations

from bearingcert.analysis.assumptions import TrajectoryReport, analyze_trajectory
from bearingcert.simulation.closedloop import ClosedLoop, build_closed_loop, sympy_to_backend
from bearingcert.simulation.integrate import INTEGRATORS, resolve_settings, simulate
from bearingcert.simulation.trajectory import SolverStats, Trajectory

__all__ = [
    "ClosedLoop",
    "INTEGRATORS",
    "SolverStats",
    "Trajectory",
    "TrajectoryReport",
    "analyze_trajectory",
    "build_closed_loop",
    "resolve_settings",
    "simulate",
    "sympy_to_backend",
]
