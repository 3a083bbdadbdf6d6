"""The report section: the integrator and its settings."""

from __future__ import annotations

from typing import TYPE_CHECKING


from bearingcert.reports.content import (
    Section,
    _Methods,
    _kv,
    _n,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


_STATS_LABELS = (("integrator", "Integrator"), ("linear_solver", "Newton linear solver"),
                 ("steps", "Accepted steps"), ("rejected_steps", "Rejected steps"),
                 ("rhs_evaluations", "Right-hand-side evaluations"),
                 ("jacobian_evaluations", "Jacobian evaluations"),
                 ("nonlinear_failures", "Nonlinear convergence failures"),
                 ("min_step", "Smallest step"), ("status", "Status"))


_SETTING_LABELS = (("horizon", "Horizon T"), ("points", "Output points"),
                   ("rtol", "Relative tolerance rtol"), ("atol", "Absolute tolerance atol"),
                   ("regularization", "Regularisation eps"), ("integrator", "Integrator"),
                   ("law", "Law"), ("max_steps", "Step limit"), ("newton", "Newton linear algebra"),
                   ("check_refine", "Check-grid refinement"), ("step_size", "Fixed step size"))


def _integrator(c: Certificate, methods: _Methods) -> Section:
    sim = c.simulation
    st = sim.stats
    paras = [f"Simulated: {sim.law}."]
    eps = sim.settings.regularization
    paras.append(f"Regularisation eps = {_n(eps)}" + (" (the paper's exact law)." if eps == 0 else
                 "; the simulated law differs from (3) for ||xi|| near sqrt(eps), and the "
                 "compensation-free proof covers it all the same."))
    if sim.failure is not None:
        paras.append(f"The integrator stopped at t = {_n(sim.failure_time)}: {sim.failure}.")
    tables = []
    if st is not None:
        sd = st.to_dict()
        rows = [(label, "n/a" if sd.get(k) in (None, "") else str(sd[k]) if isinstance(sd[k], str)
                 else _n(sd[k], 6)) for k, label in _STATS_LABELS if k in sd]
        if sd.get("min_step_source"):
            rows.append(("Smallest step, how", methods.ref(sd["min_step_source"])))
        tables.append(_kv(rows, "Integrator statistics (wall-clock times are left out so that "
                                "the files are reproducible; certify --json prints them)."))
    s = sim.settings.model_dump()
    tables.append(_kv([(label, "default" if s.get(k) is None else
                        s[k] if isinstance(s[k], str) else _n(s[k], 6))
                       for k, label in _SETTING_LABELS if k in s], "Simulation settings."))
    if c.trajectory is not None and getattr(c.trajectory, "step_source", ""):
        paras.append("Assumptions 2 and 4 are also checked at: "
                     f"{c.trajectory.step_source}.")
    return Section("integrator", "Integrator and regularisation", tuple(paras), tuple(tables))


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
    return _integrator(ctx.certificate, ctx.methods)
