"""A validated formation: the spec resolved to arrays and sympy expressions.

Robots are reordered leaders first (as in the paper: ``n_l`` leaders, then
``n_f`` followers), keeping the spec's order within each group; ``ids``
maps internal indices back to the spec's ids. Edges keep the spec's
orientation ``i -> j``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError, SpecError
from bearingcert.spec.expressions import (
    ROBOT_ID,
    TIME,
    parse_expression,
    parse_number,
    position_symbols,
)
from bearingcert.spec.model import FormationSpec, SimulationSpec
from bearingcert.types import FloatArray, IntArray, RobotId

__all__ = ["DynamicsGroups", "Formation", "build_formation"]


@dataclass(frozen=True, eq=False)
class DynamicsGroups:
    """The followers split into those on ``dynamics.default`` and those with overrides.

    Computed once when the spec is resolved, so the simulation and the checks
    can evaluate the shared default vectorised over robots (the robot id ``i``
    as a row vector) without parsing the spec again.

    Attributes
    ----------
    default : tuple of sympy.Expr or None
        The default ``psi`` with the robot id ``i`` still symbolic, or None.
    default_followers : ndarray of int
        Follower positions (0 .. n_f-1) that use the default.
    default_ids : ndarray of float
        The value of ``i`` for each of them (the integer id, or the 1-based
        position in the spec for named robots).
    override_followers : ndarray of int
        Follower positions with their own expressions (or no dynamics).

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> g = load_formation("paper-case1").dynamics_groups
    >>> g.default[0], g.default_ids.tolist(), g.override_followers.tolist()
    (sin(i*x1)/(2*(t + 1)), [3.0, 4.0, 5.0, 6.0, 7.0, 8.0], [])
    """

    default: tuple[sp.Expr, ...] | None
    default_followers: IntArray
    default_ids: FloatArray
    override_followers: IntArray


@dataclass(frozen=True, eq=False)
class Formation:
    """A formation spec resolved for analysis and simulation.

    Attributes
    ----------
    spec : FormationSpec
        The validated spec it came from.
    source : str
        The file it was read from, or ``<string>``.
    sha256 : str
        SHA-256 of the source bytes (of the canonical JSON when built in memory).
    ids : tuple
        Spec ids in internal order (leaders first).
    n_leaders : int
        Number of leaders; robots ``0 .. n_leaders-1`` are the leaders.
    targets : ndarray, shape (n, p)
        Target positions x* as floats.
    initial : ndarray, shape (n, p)
        Initial positions x(0).
    edges : ndarray, shape (m, 2)
        Edges as internal indices, oriented tail -> head.
    dynamics : tuple of tuple of sympy.Expr
        psi_i for each follower (length n_f), in t and x1..xp, with i substituted.
    bound : sympy.Expr
        psitilde(t).
    leader_velocity : tuple of sympy.Expr or None
        v(t) of the moving leaders, or None for fixed leaders.
    dynamics_groups : DynamicsGroups
        The followers grouped by shared default dynamics (for vectorised evaluation).
    """

    spec: FormationSpec
    source: str
    sha256: str
    ids: tuple[RobotId, ...]
    n_leaders: int
    targets: FloatArray
    initial: FloatArray
    edges: IntArray
    dynamics: tuple[tuple[sp.Expr, ...], ...]
    bound: sp.Expr
    leader_velocity: tuple[sp.Expr, ...] | None
    dynamics_groups: DynamicsGroups
    _target_text: tuple[tuple[object, ...], ...] = field(repr=False)

    @property
    def name(self) -> str:
        """The spec's name."""
        return self.spec.name

    @property
    def dimension(self) -> int:
        """The dimension p."""
        return self.spec.dimension

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.ids)

    @property
    def m(self) -> int:
        """Number of edges."""
        return int(self.edges.shape[0])

    @property
    def n_followers(self) -> int:
        """Number of followers."""
        return self.n - self.n_leaders

    @property
    def leader_ids(self) -> tuple[RobotId, ...]:
        """Spec ids of the leaders."""
        return self.ids[: self.n_leaders]

    @property
    def follower_ids(self) -> tuple[RobotId, ...]:
        """Spec ids of the followers."""
        return self.ids[self.n_leaders :]

    @property
    def moving_leaders(self) -> bool:
        """True when the leaders move (Theorem 2 applies)."""
        return self.leader_velocity is not None

    @property
    def gains(self) -> tuple[float, float]:
        """The spec's gains ``(a, b)``."""
        return (self.spec.gains.a, self.spec.gains.b)

    @property
    def simulation(self) -> SimulationSpec:
        """The simulation settings."""
        return self.spec.simulation

    @cached_property
    def targets_exact(self) -> sp.Matrix:
        """Target positions as an exact sympy matrix (n x p)."""
        rows = [[parse_number(c)[0] for c in row] for row in self._target_text]
        return sp.Matrix(rows)

    @cached_property
    def psi_is_zero(self) -> bool:
        """True when every follower's psi_i is identically zero."""
        return all(e == 0 for row in self.dynamics for e in row)

    def index_of(self, robot_id: RobotId) -> int:
        """Internal index of a spec id.

        Parameters
        ----------
        robot_id : int or str
            The id used in the spec.

        Returns
        -------
        int
        """
        return self.ids.index(robot_id)


def _vector(values: list, p: int, where: str, symbols=(), numeric: bool = False):
    if len(values) != p:
        raise SpecError(
            f"expected {p} components for dimension {p}, got {len(values)}", field=where
        )
    out = []
    for k, v in enumerate(values):
        try:
            out.append(parse_number(v) if numeric else parse_expression(v, symbols))
        except ExpressionError as err:
            raise err.with_context(field=f"{where}[{k}]") from None
    return out


def _canonical_sha(spec: FormationSpec) -> str:
    return hashlib.sha256(spec.model_dump_json().encode()).hexdigest()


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
        coincident targets on an edge, or a bad expression; the message names
        the field.
    """
    try:
        return _build(spec, source, sha256 or _canonical_sha(spec))
    except SpecError as err:
        raise err.with_context(file=source) from None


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

    targets = np.empty((len(order), p))
    initial = np.empty((len(order), p))
    target_text = []
    for internal, k in enumerate(order):
        robot = spec.robots[k]
        tvals = _vector(robot.target, p, f"robots[{k}].target", numeric=True)
        targets[internal] = [v for _, v in tvals]
        target_text.append(tuple(robot.target))
        if robot.initial is None:
            if robot.role == "follower":
                raise SpecError("a follower needs an initial position", field=f"robots[{k}].initial")
            initial[internal] = targets[internal]
        else:
            ivals = _vector(robot.initial, p, f"robots[{k}].initial", numeric=True)
            initial[internal] = [v for _, v in ivals]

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
    if len(spec.edges):
        lengths = np.linalg.norm(targets[edges[:, 1]] - targets[edges[:, 0]], axis=1)
        scale = max(1.0, float(np.abs(targets).max()))
        bad = np.flatnonzero(lengths <= 1e-12 * scale)
        if bad.size:
            e = int(bad[0])
            u, v = spec.edges[e]
            raise SpecError(
                f"robots {u!r} and {v!r} have the same target: bearing undefined",
                field=f"edges[{e}]",
            )

    xs = position_symbols(p)
    field_symbols = (TIME, ROBOT_ID, *xs)
    dyn_spec = dict(spec.dynamics or {})
    default = dyn_spec.pop("default", None)
    default_expr = (
        _vector(default, p, "dynamics.default", field_symbols) if default is not None else None
    )
    overrides = {}
    for key, values in dyn_spec.items():
        skey = str(key)
        if skey not in seen:
            raise SpecError(f"unknown robot id {key!r}", field=f"dynamics.{key}")
        if spec.robots[seen[skey]].role != "follower":
            raise SpecError(
                f"robot {key!r} is a leader: dynamics apply to followers", field=f"dynamics.{key}"
            )
        overrides[skey] = _vector(values, p, f"dynamics.{key}", field_symbols)
    dynamics = []
    cols, ids, rest = [], [], []
    for pos, k in enumerate(followers):
        robot = spec.robots[k]
        id_value = robot.id if isinstance(robot.id, int) else k + 1
        if default_expr is not None and str(robot.id) not in overrides:
            cols.append(pos)
            ids.append(float(id_value))
        else:
            rest.append(pos)
        exprs = overrides.get(str(robot.id), default_expr)
        if exprs is None:
            dynamics.append(tuple(sp.Integer(0) for _ in range(p)))
            continue
        dynamics.append(tuple(sp.sympify(e).subs(ROBOT_ID, id_value) for e in exprs))
    groups = DynamicsGroups(
        default=None if default_expr is None else tuple(default_expr),
        default_followers=np.asarray(cols, dtype=np.int64),
        default_ids=np.asarray(ids, dtype=float),
        override_followers=np.asarray(rest, dtype=np.int64),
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
        dynamics=tuple(dynamics),
        bound=bound,
        leader_velocity=velocity,
        dynamics_groups=groups,
        _target_text=tuple(target_text),
    )
