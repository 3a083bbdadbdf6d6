"""Closed-loop simulation: the right-hand side (CasADi), integrators, trajectories."""

from __future__ import annotations

from bearingcert.simulation.closedloop import ClosedLoop, build_closed_loop
from bearingcert.simulation.integrate import Simulator, simulate
from bearingcert.simulation.settings import SimulationSettings, resolve_settings
from bearingcert.simulation.trajectory import SolverStats, Trajectory

__all__ = [
    "ClosedLoop",
    "SimulationSettings",
    "Simulator",
    "SolverStats",
    "Trajectory",
    "build_closed_loop",
    "resolve_settings",
    "simulate",
]
