"""The report section: the control inputs."""

from __future__ import annotations

from typing import TYPE_CHECKING


from bearingcert.reports.content import (
    Section,
    Table,
    _MAX_INPUT_ROWS,
    _n,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _inputs(c: Certificate) -> Section:
    from bearingcert.reports import plots

    traj = plots.figure_trajectory(c)
    st = plots.input_stats(traj)
    proof = c.proof
    paras = []
    if proof is not None:
        inp = proof.inputs
        paras.append(f"A-priori bound of the simulated law: ||u_i|| <= {_n(inp.bound)} for all t "
                     f"(max follower degree {inp.max_degree}; max_i deg_i (2 a + b sup psitilde^2"
                     " / (2 sqrt(eps))))" + ("" if inp.u_max is None else
                                             f", against u_max = {_n(inp.u_max)}") + ".")
    per = list(st["per_robot"])
    caption = "Per follower."
    if len(per) > _MAX_INPUT_ROWS:
        per = sorted(per, key=lambda r: -r[1])[:10]
        caption = (f"The 10 followers with the largest peak input, of {len(st['per_robot'])} "
                   "(Trajectory.to_csv has all the inputs).")
    rows = tuple((str(rid), _n(pk), _n(tp), _n(rms)) for rid, pk, tp, rms in per)
    tables = (Table(("follower", "peak ||u_i||", "at t", "RMS"), rows, caption,
                    collapsed=len(rows) > 8),) if rows else ()
    return Section("inputs", "Control inputs", tuple(paras), tables, ("inputs",))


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
    return ctx.only_available(_inputs(ctx.certificate))
