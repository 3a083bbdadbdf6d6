"""The report section: the formation errors against the proven bound."""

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


def _errors(c: Certificate, methods: _Methods) -> Section:
    paras = []
    for key in ("corroboration", "convergence", "boundedness"):
        chk = c.check(key)
        if chk is not None:
            paras.append(f"{chk.title}: {chk.status} — {chk.message}")
    tr = c.trajectory_report
    tables = []
    if tr is not None:
        window = tr.empirical_rate_window
        rows = [("||e(0)||", tr.initial_error), ("||e(T)||", tr.final_error),
                ("End of the transient (||e|| <= 0.1 ||e(0)||)", tr.transient_end),
                ("Settling time (||e|| <= 0.02 ||e(0)|| from then on)", tr.settling_time),
                ("Empirical rate of ||e||", None if tr.empirical_rate is None else
                 f"{_n(tr.empirical_rate)} (fit on [{_n(window[0])}, {_n(window[1])}])"
                 if window else _n(tr.empirical_rate)),
                ("max ||e||^2 over the last half", tr.max_sq_error_last_half)]
        corr = c.corroboration
        if corr is not None and corr.max_ratio is not None:
            rows.append(("Largest ||e(t)|| / bound(t)", f"{_n(corr.max_ratio)} at t = "
                                                      f"{_n(corr.worst_time)}"))
        tables.append(_kv([(k, "n/a" if v is None else v if isinstance(v, str) else _n(v))
                           for k, v in rows], "Convergence figures of the run (||e||: all robots "
                                              "stacked)."))
    return Section("errors", "Formation errors", tuple(paras), tuple(tables), ("errors",))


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
    return ctx.only_available(_errors(ctx.certificate, ctx.methods))
