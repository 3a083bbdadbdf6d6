"""The report section: the run beside the law it is compared with."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from bearingcert.checks.trajectory import TRANSIENT_FRACTION
from bearingcert.dynamics.laws import law_label

from bearingcert.reports.content import (
    Section,
    Table,
    _n,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _comparison(c: Certificate) -> Section:
    runs = c.figure_runs
    base = runs.dense if runs.dense is not None else c.trajectory
    other = runs.other
    from bearingcert.reports import plots

    def row(label: str, traj: Any, failure: str | None) -> tuple[str, ...]:
        st = plots.input_stats(traj)
        tf = plots.transient_time(traj)
        return (label, _n(traj.error_norm[-1]), "n/a" if tf is None else _n(tf), _n(st["peak"]),
                _n(st["rms"]), failure or "—")

    this = law_label(c.simulation.settings.law)
    other_label = law_label(runs.other_law)
    mark = " (certified)" if c.verdict == "certified" else " (the spec's law)"
    rows = (row(f"{this}{mark}", base, None),
            row(other_label, other, runs.other_failure))
    table = Table(("law", "final ||e||", f"||e|| <= {TRANSIENT_FRACTION:.0%} of ||e(0)|| at t",
                   "peak input", "RMS input",
                   "stopped early"), rows, f"The same start; the {other_label}: "
                  f"{runs.other_text}.", wrap=(5,))
    return Section("comparison", "Compensated against plain", (
        "What the compensation term buys on this start: the paper's law (3) against the plain "
        "bearing law, both simulated with the same integrator and tolerances. For the figures "
        "only; the verdict is about the certified law.",), (table,), ("comparison",))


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
    runs = getattr(c, "figure_runs", None)
    if c.trajectory is None or runs is None or runs.other is None or "comparison" not in ctx.have:
        return None
    return _comparison(c)
