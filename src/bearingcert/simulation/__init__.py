"""Closed-loop simulation: the right-hand side (CasADi), integrators, trajectories."""

from __future__ import annotations

from bearingcert.simulation.closedloop import ClosedLoop, build_closed_loop
from bearingcert.simulation.integrate import INTEGRATORS, resolve_settings, simulate
from bearingcert.simulation.trajectory import SolverStats, Trajectory

__all__ = [
    "ClosedLoop",
    "INTEGRATORS",
    "SolverStats",
    "Trajectory",
    "build_closed_loop",
    "resolve_settings",
    "simulate",
]
