"""The report section: the simulated trajectories (or why there are none)."""

from __future__ import annotations

from bearingcert.reports.content import Section, _n
from bearingcert.reports.sections.registry import Context

__all__ = ["build"]


def build(ctx: Context) -> Section | None:
    """The section, or None when it does not apply.

    Parameters
    ----------
    ctx : Context
        The certificate, the figures available and the methods collected so far.

    Returns
    -------
    Section or None
    """
    c = ctx.certificate
    if c.trajectory is None:
        return Section("trajectories", "Trajectories", (
            f"The simulation did not produce a trajectory: {c.simulation.failure}.",))
    partial = () if c.trajectory_complete else (
        f"PARTIAL: the run up to the integration failure at t = "
        f"{_n(c.simulation.failure_time)} ({c.simulation.failure}).",)
    return Section("trajectories", "Trajectories", partial,
                   figures=ctx.figures(("trajectories",)))
