"""The report section: the assumptions along the run (evidence)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from bearingcert.reports.content import (
    Section,
    Table,
    _Methods,
    _n,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _psi_counterexamples(c: Certificate) -> list[tuple[str, ...]]:
    """Per follower, the worst sampled point where ||psi_i|| exceeds psitilde (if any)."""
    tr = c.trajectory_report
    if tr is None or tr.assumption1_holds is not False or c.trajectory is None:
        return []
    from bearingcert.checks.trajectory import psi_along_trajectory
    from bearingcert.certificate.promise import psitilde_on

    traj = c.trajectory
    f = c.formation
    t = np.asarray(traj.t, dtype=float)
    try:
        psi = np.asarray(psi_along_trajectory(f, t, np.asarray(traj.x)), dtype=float)
    except Exception:  # pragma: no cover - evaluation problems were reported by the check
        return []
    bound = psitilde_on(f, t)
    rows = []
    for k, rid in enumerate(f.follower_ids):
        excess = psi[:, k] - bound
        j = int(np.nanargmax(excess))
        if excess[j] > 0:
            rows.append((str(rid), _n(t[j]), _n(psi[j, k]), _n(bound[j]), _n(excess[j])))
    return rows


def _assumptions(c: Certificate, methods: _Methods) -> Section:
    rows = []
    for key in ("assumption1", "assumption2", "assumption4"):
        chk = c.check(key)
        if chk is not None:
            rows.append((chk.title, chk.status, chk.message, methods.ref(chk.method, chk.tolerance)))
    tables = [Table(("assumption", "status", "finding", "method"), tuple(rows),
                    "Sampled along one run up to the horizon.", wrap=(0, 2))]
    cx = _psi_counterexamples(c)
    if cx:
        tables.append(Table(("robot", "t", "||psi_i||", "psitilde(t)", "excess"), tuple(cx),
                            "Assumption 1 along the run: each follower's worst point where "
                            "||psi_i(x_i(t), t)|| exceeds psitilde(t)."))
    return Section("assumptions", "Distances and scale (Assumptions 2 and 4, evidence)",
                   ("Sampled along one simulated run: evidence shown beside the proof, never a "
                    "part of it.",), tuple(tables), ("distances",))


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
    if ctx.certificate.trajectory is None:
        return None
    return ctx.only_available(_assumptions(ctx.certificate, ctx.methods))
