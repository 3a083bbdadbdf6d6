"""The report section: what was certified: the spec (robots, edges, dynamics, bound, gains)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.reports.content import (
    Section,
    Table,
    _MAX_EDGES,
    _MAX_ROBOT_ROWS,
    _abbreviated,
    _ids_text,
    _kv,
    _n,
    _point,
    format_value,
)
from bearingcert.reports.sections.registry import Context

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["build"]


def _robot_rows(f: Any) -> list[tuple[str, ...]]:
    by_id = {r.id: r for r in f.spec.robots}
    rows = []
    for k, rid in enumerate(f.ids):
        r = by_id.get(rid)
        target = _point(r.target) if r is not None else _point(f.targets[k])
        if r is not None and r.initial is not None:
            initial = _point(r.initial)
        elif k < f.n_leaders:
            initial = "= target"
        else:
            initial = _point(f.initial[k])
        rows.append((str(rid), "leader" if k < f.n_leaders else "follower", target, initial))
    return rows


def _dynamics_rows(c: Certificate) -> list[tuple[str, str]]:
    f = c.formation
    spec_dyn = c.spec.dynamics
    if not spec_dyn or f.psi_is_zero:
        return [("all followers", "0 (no disturbance)")]
    rows = []
    g = f.dynamics_groups
    followers = list(f.follower_ids)
    if "default" in spec_dyn:
        ids = [str(followers[k]) for k in np.asarray(g.default_followers, dtype=int).tolist()]
        rows.append((f"{_ids_text(ids)} (default; i = the robot id)",
                     _point(spec_dyn["default"])))
    for key, value in spec_dyn.items():
        if key != "default":
            rows.append((f"{key}", _point(value)))
    return rows


def _spec(c: Certificate) -> Section:
    f = c.formation
    s = c.spec
    spec = f.spec
    lv = s.leader_velocity
    edges = [f"{f.ids[u]}-{f.ids[v]}" for u, v in np.asarray(f.edges).tolist()]
    limits = s.gain_limits
    lim_text = "none" if not limits else "; ".join(
        f"{k} in [{_n(v[0])}, {_n(v[1])}]" for k, v in limits.items() if v)
    sigma = spec.sigma
    sigma_text = ("auto: a priori from the target and initial edge lengths (the paper's "
                  "conditions); the proof needs none" if sigma == "auto" else format_value(sigma))
    S0 = spec.S0
    params = f.parameters or {}
    rows = [("Name", s.name), ("Description", s.description or "—"),
            ("Source", f"{s.source} (sha256 {str(s.sha256)[:16]}…)"),
            ("Dimension", f"p = {f.dimension}"),
            ("Robots", f"n = {f.n}: leaders {_ids_text(f.leader_ids)}; followers "
                       f"{_ids_text(f.follower_ids)}"),
            ("Leaders", "fixed (Theorem 1)" if lv is None else
             f"moving with v(t) = {_point(lv)} (Theorem 2)"),
            ("Sensing edges", f"m = {f.m}: {_abbreviated(edges, _MAX_EDGES, 30)}"),
            ("Bound psitilde(t) (Assumption 1)", s.bound),
            ("Gains", f"a = {_n(s.a)}, b = {_n(s.b)}"),
            ("Gain limits", lim_text),
            ("Input limit u_max", "none" if s.u_max is None else _n(s.u_max)),
            ("sigma (Assumption 4)", sigma_text),
            ("S0 (Assumption 2)", "S(0) of the start (default)" if S0 is None
             else format_value(S0))]
    if params:
        rows.append(("Parameters (nominal)", ", ".join(f"{k} = {_n(v)}" for k, v in
                                                      params.items())))
    tables = [_kv(rows, "The spec, as written (robots by their spec ids)."),
              Table(("followers", "psi_i(x, t)"), tuple(_dynamics_rows(c)),
                    "Follower dynamics dx_i/dt = psi_i(x_i, t) + u_i, grouped where shared.",
                    wrap=(0, 1))]
    robots = _robot_rows(f)
    header = ("id", "role", "target x*_i", "initial x_i(0)")
    if len(robots) <= _MAX_ROBOT_ROWS:
        tables.append(Table(header, tuple(robots), "Targets and initial positions.",
                            wrap=(2, 3)))
    else:
        shown = robots[:12] + [("…", "…", "…", "…")] + robots[-4:]
        tables.append(Table(header, tuple(shown), f"Targets and initial positions: 16 of {f.n} "
                            "robots (the spec file lists all).", wrap=(2, 3)))
        if len(robots) <= 200:
            tables.append(Table(header, tuple(robots), f"All {f.n} robots.", collapsed=True,
                                wrap=(2, 3)))
    paras = [s.notes] if s.notes else []
    return Section("spec", "What was certified", tuple(paras), tuple(tables))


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
    return _spec(ctx.certificate)
