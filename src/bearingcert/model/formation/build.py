"""A validated spec resolved into a :class:`~bearingcert.model.formation.Formation`.

The checks that need the spec as a whole (ids, edges, roles, coincident
targets, the claims at ``t = 0``, the campaign section), the positions in
internal order (plain numbers in bulk), the dynamics with their parameters.
"""

from __future__ import annotations

import hashlib

import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError, SpecError
from bearingcert.graph import coincident_edges
from bearingcert.symbolic.expressions import (
    ROBOT_ID,
    TIME,
    parameter_symbols,
    parse_expression,
    position_symbols,
)
from bearingcert.model.formation.claims import check_campaign, check_initial_claims
from bearingcert.model.formation.resolved import (
    EXACT_ID_LIMIT,
    DynamicsClass,
    DynamicsGroups,
    FollowerDynamics,
    Formation,
)
from bearingcert.model.formation.values import _numbers, _plain, _vector
from bearingcert.model.spec import FormationSpec
from bearingcert.types import FloatArray, IntArray

__all__ = ["build_formation", "parameter_values"]


def parameter_values(spec: FormationSpec) -> dict[str, sp.Rational]:
    """The nominal value of each declared dynamics parameter, exactly.

    The nominal value is the explicit ``value`` when the spec gives one, else
    the midpoint of the range; numbers are taken as written (a float by its
    shortest decimal, as the expression parser does).

    Parameters
    ----------
    spec : FormationSpec
        A validated spec.

    Returns
    -------
    dict of str to sympy.Rational
        In the spec's order; empty without ``parameters``.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> spec = load_formation("square").spec.model_copy(update={"parameters": {
    ...     "k": {"range": [0.2, 0.8]}, "c": {"range": [0, 1], "value": 0.25}}})
    >>> parameter_values(FormationSpec.model_validate(spec.model_dump()))
    {'k': 1/2, 'c': 1/4}
    """
    out: dict[str, sp.Rational] = {}
    for name, par in (spec.parameters or {}).items():
        lo, hi = (sp.Rational(repr(float(v))) for v in par.range)
        out[name] = sp.Rational(repr(float(par.value))) if par.value is not None else (lo + hi) / 2
    return out


def build_formation(
    spec: FormationSpec, source: str = "<string>", sha256: str | None = None
) -> Formation:
    """Check a validated spec as a whole and resolve it into a :class:`Formation`.

    Parameters
    ----------
    spec : FormationSpec
        A spec that passed pydantic validation.
    source : str
        File name used in error messages.
    sha256 : str, optional
        Hash of the source bytes; computed from the canonical JSON if omitted.

    Returns
    -------
    Formation

    Raises
    ------
    SpecError
        For duplicate ids, bad edges, wrong vector lengths, a missing role,
        coincident targets on an edge, a bad expression, or a claim that the
        initial state refutes (a leader off its target, ``S0 < S(0)``, ``sigma``
        above an initial edge length: :func:`check_initial_claims`); the
        message names the field.
    """
    try:
        return _build(spec, source, sha256 or _canonical_sha(spec))
    except SpecError as err:
        raise err.with_context(file=source) from None


def _canonical_sha(spec: FormationSpec) -> str:
    return hashlib.sha256(spec.model_dump_json().encode()).hexdigest()


def _edge_indices(spec: FormationSpec, seen: dict[str, int], position: dict[int, int]) -> IntArray:
    """The edges as internal indices; the first bad edge raises (unknown id, self-loop, duplicate).

    Vectorised for the valid case (a 300k-edge spec in a fraction of a second);
    any fault reruns the edge-by-edge check, which names the first bad edge.
    """
    internal = np.array([position[k] for k in range(len(spec.robots))], dtype=np.int64)
    try:
        idx = np.array([(seen[str(u)], seen[str(v)]) for u, v in spec.edges],
                       dtype=np.int64).reshape(-1, 2)
    except KeyError:
        idx = None
    if idx is not None:
        pairs = np.sort(idx, axis=1)
        distinct = np.unique(pairs, axis=0).shape[0] == pairs.shape[0]
        if distinct and not np.any(pairs[:, 0] == pairs[:, 1]):
            return internal[idx]
    edges = np.empty((len(spec.edges), 2), dtype=np.int64)
    first: dict[frozenset, int] = {}
    for e, (u, v) in enumerate(spec.edges):
        for end in (u, v):
            if str(end) not in seen:
                raise SpecError(f"unknown robot id {end!r}", field=f"edges[{e}]")
        if str(u) == str(v):
            raise SpecError(f"self-loop on robot {u!r}", field=f"edges[{e}]")
        pair = frozenset((str(u), str(v)))
        if pair in first:
            raise SpecError(
                f"duplicate edge {u!r}-{v!r} (also edges[{first[pair]}])", field=f"edges[{e}]"
            )
        first[pair] = e
        edges[e] = (position[seen[str(u)]], position[seen[str(v)]])
    return edges


def _positions(spec: FormationSpec, order: list[int], p: int
               ) -> tuple[FloatArray, FloatArray, list[tuple], list[tuple] | None]:
    """Targets and initial positions in internal order, and the targets and starts as written.

    Plain numbers in bulk (a 100,000-robot spec in a few hundredths of a second);
    anything else (an expression, a missing follower start) robot by robot, which
    names the first bad field.
    """
    robots = [spec.robots[k] for k in order]
    target_text = [tuple(r.target) for r in robots]
    targets = _plain(target_text, p)
    starts = [r.initial if r.initial is not None else (None if r.role == "follower" else r.target)
              for r in robots]
    initial = None if any(x is None for x in starts) else _plain(starts, p)
    start_text = None if any(x is None for x in starts) else [tuple(x) for x in starts]
    if targets is not None and initial is not None:
        return targets, initial, target_text, start_text
    targets = np.empty((len(order), p))
    initial = np.empty((len(order), p))
    for internal, k in enumerate(order):
        robot = spec.robots[k]
        targets[internal] = _numbers(robot.target, p, f"robots[{k}].target")
        if robot.initial is None:
            if robot.role == "follower":
                raise SpecError("a follower needs an initial position", field=f"robots[{k}].initial")
            initial[internal] = targets[internal]
        else:
            initial[internal] = _numbers(robot.initial, p, f"robots[{k}].initial")
    return targets, initial, target_text, start_text


def _build(spec: FormationSpec, source: str, sha256: str) -> Formation:
    p = spec.dimension
    seen: dict[str, int] = {}
    for k, robot in enumerate(spec.robots):
        key = str(robot.id)
        if key in seen:
            raise SpecError(
                f"duplicate robot id {robot.id!r} (also robots[{seen[key]}])", field=f"robots[{k}].id"
            )
        seen[key] = k
    leaders = [k for k, r in enumerate(spec.robots) if r.role == "leader"]
    followers = [k for k, r in enumerate(spec.robots) if r.role == "follower"]
    if not leaders:
        raise SpecError("no leader: at least one robot needs role 'leader'", field="robots")
    if not followers:
        raise SpecError("no follower: at least one robot needs role 'follower'", field="robots")
    order = leaders + followers
    position = {spec_k: internal for internal, spec_k in enumerate(order)}

    targets, initial, target_text, start_text = _positions(spec, order, p)

    edges = _edge_indices(spec, seen, position)
    if len(spec.edges):
        bad = coincident_edges(targets, edges)
        if bad.size:
            e = int(bad[0])
            u, v = spec.edges[e]
            raise SpecError(
                f"robots {u!r} and {v!r} have the same target: bearing undefined",
                field=f"edges[{e}]",
            )
    check_initial_claims(spec)
    check_campaign(spec)

    xs = position_symbols(p)
    names = list(spec.parameters or {})
    for name in names:
        try:
            parameter_symbols([name])
        except ExpressionError as err:
            raise err.with_context(field=f"parameters.{name}") from None
    par_syms = parameter_symbols(names)
    nominal = parameter_values(spec)
    par_subs = {sym: nominal[sym.name] for sym in par_syms}
    field_symbols = (TIME, ROBOT_ID, *xs, *par_syms)
    dyn_spec = dict(spec.dynamics or {})
    default = dyn_spec.pop("default", None)
    default_expr = (
        _vector(default, p, "dynamics.default", field_symbols) if default is not None else None
    )
    default_raw = default_expr
    if default_expr is not None and par_subs:
        default_expr = [sp.sympify(e).subs(par_subs) for e in default_expr]
    overrides_raw: dict[str, list] = {}
    overrides = {}
    for key, values in dyn_spec.items():
        skey = str(key)
        if skey not in seen:
            raise SpecError(f"unknown robot id {key!r}", field=f"dynamics.{key}")
        if spec.robots[seen[skey]].role != "follower":
            raise SpecError(
                f"robot {key!r} is a leader: dynamics apply to followers", field=f"dynamics.{key}"
            )
        overrides_raw[skey] = _vector(values, p, f"dynamics.{key}", field_symbols)
        overrides[skey] = [sp.sympify(e).subs(par_subs) if par_subs else e
                           for e in overrides_raw[skey]]
    rows: list[tuple | None] = []
    id_values: list[int] = []
    cols, ids, rest = [], [], []
    for pos, k in enumerate(followers):
        robot = spec.robots[k]
        id_value = int(robot.id) if isinstance(robot.id, int) else k + 1
        if (default_expr is not None and str(robot.id) not in overrides
                and abs(id_value) <= EXACT_ID_LIMIT):
            cols.append(pos)
            ids.append(id_value)
        else:  # own expressions, or an id no double holds: substituted exactly, robot by robot
            rest.append(pos)
        exprs = overrides.get(str(robot.id), default_expr)
        rows.append(None if exprs is None else tuple(exprs))
        id_values.append(id_value)
    # each follower's psi_i with its id substituted, computed when first read (a sympy
    # substitution per robot is the cost of a large spec; the simulation and the checks
    # evaluate the shared default vectorised from ``dynamics_groups``)
    dynamics = FollowerDynamics(rows, id_values, p)
    ranges = {sym: tuple(float(v) for v in spec.parameters[sym.name].range)
              for sym in par_syms if spec.parameters[sym.name].range[0]
              < spec.parameters[sym.name].range[1]}
    dynamics_class = None
    if ranges:
        raw_rows: list[tuple | None] = []
        for k in followers:
            exprs = overrides_raw.get(str(spec.robots[k].id), default_raw)
            raw_rows.append(None if exprs is None else tuple(exprs))
        dynamics_class = DynamicsClass(
            default=None if default_raw is None else tuple(default_raw),
            rows=FollowerDynamics(raw_rows, id_values, p), ranges=ranges)
    groups = DynamicsGroups(
        default=None if default_expr is None else tuple(default_expr),
        default_followers=np.asarray(cols, dtype=np.int64),
        default_ids=np.asarray(ids, dtype=float),
        override_followers=np.asarray(rest, dtype=np.int64),
        default_id_values=tuple(ids),
    )

    try:
        bound = sp.Integer(0) if spec.bound is None else parse_expression(spec.bound, (TIME,))
    except ExpressionError as err:
        raise err.with_context(field="bound") from None

    velocity = None
    if spec.leaders.velocity is not None:
        velocity = tuple(_vector(spec.leaders.velocity, p, "leaders.velocity", (TIME,)))

    return Formation(
        spec=spec,
        source=source,
        sha256=sha256,
        ids=tuple(spec.robots[k].id for k in order),
        n_leaders=len(leaders),
        targets=targets,
        initial=initial,
        edges=edges,
        dynamics=dynamics,
        bound=bound,
        leader_velocity=velocity,
        dynamics_groups=groups,
        _target_text=tuple(target_text),
        parameters={name: float(v) for name, v in nominal.items()},
        dynamics_class=dynamics_class,
        _initial_text=None if start_text is None else tuple(start_text),
        _initial_float=initial,
    )
