"""The resolved formation: :class:`Formation` and the parts it carries.

Robots are reordered leaders first (as in the paper: ``n_l`` leaders, then
``n_f`` followers), keeping the spec's order within each group; ``ids``
maps internal indices back to the spec's ids. Edges keep the spec's
orientation ``i -> j``. :func:`bearingcert.model.formation.build_formation`
makes one from a validated spec.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy as sp

from bearingcert.errors import ArgumentError, ExpressionError, SpecError
from bearingcert.symbolic.expressions import ROBOT_ID
from bearingcert.model.formation.values import _enclosure, _exact_number
from bearingcert.model.spec import FormationSpec, SimulationSpec
from bearingcert.types import FloatArray, IntArray, RobotId

__all__ = ["DynamicsClass", "DynamicsGroups", "EXACT_ID_LIMIT", "FollowerDynamics", "Formation",
           "StartEnclosure"]

#: Robot ids up to this magnitude are exact doubles: only they are evaluated vectorised
#: with ``i`` a float row vector; a larger id is substituted exactly, robot by robot.
EXACT_ID_LIMIT = 2**53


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
        position in the spec for named robots), for numeric evaluation: each
        is exact (``|i| <= 2^53``, :data:`EXACT_ID_LIMIT`).
    override_followers : ndarray of int
        Follower positions with their own expressions (or no dynamics), and
        those on the default whose id is not an exact double (``|i| > 2^53``):
        their ``psi`` is the default with the id substituted exactly
        (``formation.dynamics[pos]``), so numeric evaluation and the proof
        see the same function.
    default_id_values : tuple of int
        The same ids as exact integers (what every proof substitutes).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> g = load_formation("paper-case1").dynamics_groups
    >>> g.default[0], g.default_ids.tolist(), g.override_followers.tolist()
    (sin(i*x1)/(2*(t + 1)), [3.0, 4.0, 5.0, 6.0, 7.0, 8.0], [])
    """

    default: tuple[sp.Expr, ...] | None
    default_followers: IntArray
    default_ids: FloatArray
    override_followers: IntArray
    default_id_values: tuple[int, ...] = ()


@dataclass(frozen=True, eq=False)
class StartEnclosure:
    """Rigorous rational bounds of a start ``x(0)``, per robot and coordinate.

    Attributes
    ----------
    lo, hi : list of list of Fraction
        ``lo[i][c] <= x_i,c(0) <= hi[i][c]`` (internal robot order, ``n x p``),
        for the exact start and the simulated (float) one alike.
    exact : bool
        True when taken from the spec's exact start; False when floats given
        as the start were taken exactly as given.
    problem : str or None
        Why no proof may use the start (the simulated start is not the exact
        one, or an expression could not be enclosed); None when it may.
    exact_lo, exact_hi : list of list of Fraction
        The enclosure of the spec's exact start alone (without the float
        start), when ``exact``; else empty.
    """

    lo: list[list[Fraction]]
    hi: list[list[Fraction]]
    exact: bool
    problem: str | None
    exact_lo: list[list[Fraction]] = field(default_factory=list)
    exact_hi: list[list[Fraction]] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class DynamicsClass:
    """The followers' ``psi_i`` with the declared parameters kept symbolic: the class.

    Attributes
    ----------
    default : tuple of sympy.Expr or None
        ``dynamics.default`` in ``t``, ``x1..xp``, the robot id ``i`` and the parameters.
    rows : FollowerDynamics
        ``psi_i`` per follower with ``i`` substituted and the parameters symbolic.
    ranges : dict of sympy.Symbol to (float, float)
        Each parameter whose declared range is not a single point, with its range.
    """

    default: tuple[sp.Expr, ...] | None
    rows: FollowerDynamics
    ranges: dict[sp.Symbol, tuple[float, float]]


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
    parameters : dict of str to float
        The spec's dynamics parameters at their nominal values (already
        substituted in ``dynamics`` and ``dynamics_groups``); empty without any.
    dynamics_class : DynamicsClass or None
        The dynamics with the parameters kept symbolic and their ranges, when
        some declared range is not a single point (the class the spec names).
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
    parameters: dict[str, float] = field(default_factory=dict)
    dynamics_class: DynamicsClass | None = field(default=None, repr=False)
    _initial_text: tuple[tuple[object, ...], ...] | None = field(default=None, repr=False)
    _initial_float: FloatArray | None = field(default=None, repr=False)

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
        flat = [_exact_number(c) for row in self._target_text for c in row]
        return sp.Matrix(len(self._target_text), self.dimension, flat)

    @cached_property
    def initial_exact(self) -> sp.Matrix | None:
        """Initial positions as an exact sympy matrix (n x p), or None.

        The spec's start as written (leaders without ``initial`` at their
        targets). None when ``initial`` no longer is the start the spec gave
        (a formation copied with other floats, as campaigns do): those floats
        are then exact as given (:meth:`start_enclosure`).
        """
        if self._initial_text is None or self.initial is not self._initial_float:
            return None
        flat = [_exact_number(c) for row in self._initial_text for c in row]
        return sp.Matrix(len(self._initial_text), self.dimension, flat)

    def start_enclosure(self, x0: FloatArray | None = None) -> StartEnclosure:
        """A rigorous enclosure of the start a proof must cover, checked against the simulated one.

        With ``x0`` given (floats from the user: ``simulate --x0``, a
        campaign's start), or when ``initial`` is not the spec's own start,
        the floats are the start, exactly as given. Otherwise the spec's exact
        start is enclosed exactly as the targets are (rationals exactly,
        expressions by outward-rounded interval arithmetic), and the simulated
        start ``initial`` (floats) must lie in that enclosure up to one
        rounding (one ulp); the box returned is the hull of both, so a bound
        from it covers the exact start and the simulated one. When a float
        lies further away, :attr:`StartEnclosure.problem` says which.

        Parameters
        ----------
        x0 : ndarray, shape (n, p), optional
            Initial positions as floats (exact as given).

        Returns
        -------
        StartEnclosure

        Raises
        ------
        ArgumentError
            When ``x0`` does not have the shape ``(n, p)``.

        Examples
        --------
        >>> from bearingcert.model import load_formation
        >>> box = load_formation("square").start_enclosure()
        >>> box.exact, box.problem, box.exact_lo[2], box.hi[2][0] - box.lo[2][0] < 2**-50
        (True, None, [Fraction(13, 10), Fraction(7, 5)], True)
        """
        if x0 is not None or self.initial_exact is None:
            arr = np.asarray(self.initial if x0 is None else x0, dtype=float)
            if arr.shape != (self.n, self.dimension):
                raise ArgumentError(f"x0 must have shape {(self.n, self.dimension)}, got {arr.shape}")
            if not np.isfinite(arr).all():
                return StartEnclosure([], [], False, "the start x(0) is not finite")
            cells = [[Fraction(float(v)) for v in row] for row in arr.tolist()]
            return StartEnclosure(cells, cells, False, None)
        return self._spec_start

    @cached_property
    def _spec_start(self) -> StartEnclosure:
        lo_all, hi_all, problem = [], [], None
        exact_lo, exact_hi = [], []
        for i, row in enumerate(self._initial_text or ()):
            lo_row, hi_row = [], []
            exact_lo.append([])
            exact_hi.append([])
            for c, text in enumerate(row):
                try:
                    lo, hi = _enclosure(text)
                except (SpecError, ExpressionError, ValueError, TypeError, ArithmeticError,
                        RecursionError) as err:
                    return StartEnclosure([], [], True, f"the start of robot {self.ids[i]!r} "
                                          f"(coordinate {c + 1}) cannot be enclosed: {err}")
                f = float(self.initial[i, c])
                if not math.isfinite(f):
                    return StartEnclosure([], [], True, "the simulated start is not finite")
                q = Fraction(f)
                below = Fraction(math.nextafter(f, -math.inf))
                above = Fraction(math.nextafter(f, math.inf))
                if problem is None and (below > hi or above < lo):
                    problem = (f"the simulated start of robot {self.ids[i]!r} (coordinate "
                               f"{c + 1}), {f!r}, is not the spec's exact start "
                               f"{text!r}, enclosed in [{float(lo)!r}, {float(hi)!r}]")
                lo_row.append(min(lo, q))
                hi_row.append(max(hi, q))
                exact_lo[-1].append(lo)
                exact_hi[-1].append(hi)
            lo_all.append(lo_row)
            hi_all.append(hi_row)
        for i in range(self.n_leaders):  # Theorem 1 and 2 need e_i(0) = 0 for the leaders
            if problem is not None:
                break
            for c, (a, b) in enumerate(zip(self._initial_text[i], self._target_text[i])):
                if a is b or a == b or _exact_number(a) == _exact_number(b):
                    continue  # the same number, or the same exact expression (structurally)
                problem = (f"leader {self.ids[i]!r} is not proven to start at its target: "
                           f"coordinate {c + 1} is {a!r}, the target {b!r} (their enclosures "
                           "do not separate them, and they are not the same exact value)")
                break
        return StartEnclosure(lo_all, hi_all, True, problem, exact_lo, exact_hi)

    def float_target_error(self) -> FloatArray | None:
        """A proven bound per robot on ``|x*_float - x*_exact|`` per coordinate, or None.

        When every target coordinate in the spec is a plain number, its exact
        value is that decimal (``_exact_number``) and the float is its correctly
        rounded double: the distance is at most half an ulp, bounded here by
        ``2^-52 |x|`` (twice that, for safety). None when a coordinate is an
        expression (then only an enclosure of the exact value decides).

        Returns
        -------
        ndarray, shape (n,) or None
        """
        if any(type(c) not in (int, float) for row in self._target_text for c in row):
            return None
        bound = 2.0 ** -52 * np.abs(self.targets).max(axis=1)
        return np.nextafter(bound * (1 + 2.0 ** -50), np.inf)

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

    def __repr__(self) -> str:
        """One line: name, sizes, leaders, gains and source."""
        kind = "moving" if self.moving_leaders else "fixed"
        a, b = self.gains
        name = self.name if len(self.name) <= 80 else self.name[:77] + "..."
        source = self.source if len(self.source) <= 120 else "..." + self.source[-117:]
        return (f"Formation({name!r}, n={self.n} ({self.n_leaders} leaders, {kind}), "
                f"m={self.m}, p={self.dimension}, a={a:g}, b={b:g}, source={source!r})")

    def _repr_html_(self) -> str:
        """A small table for notebooks: sizes, robots, leaders, gains, bound, source."""
        import html

        def ids(values: tuple) -> str:
            items = [str(v) for v in values]
            return ", ".join(items) if len(items) <= 12 else \
                ", ".join(items[:8]) + f", ..., {items[-1]} ({len(items)} in all)"

        a, b = self.gains
        kind = "moving (Theorem 2)" if self.moving_leaders else "fixed (Theorem 1)"
        rows = [("robots", f"n = {self.n}: leaders {ids(self.leader_ids)}; followers "
                           f"{ids(self.follower_ids)}"),
                ("sensing edges", f"m = {self.m}"), ("dimension", f"p = {self.dimension}"),
                ("leaders", kind), ("gains", f"a = {a:g}, b = {b:g}"),
                ("bound psitilde(t)", str(self.bound)), ("source", self.source),
                ("sha256", self.sha256[:16] + "...")]
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in rows)
        desc = html.escape(self.spec.description or "")
        return (f"<div class='bearingcert-formation'><b>Formation {html.escape(self.name)}</b>"
                f"{' — ' + desc if desc else ''}<table>{body}</table></div>")


class FollowerDynamics(Sequence):
    """The followers' ``psi_i``, robot by robot, with the robot id ``i`` substituted.

    A read-only sequence (``formation.dynamics[pos]`` is the tuple of ``p``
    sympy expressions of follower ``pos``); each row is substituted when first
    read and kept, so a large spec does not pay one sympy substitution per
    robot up front. Equal to the tuple of its rows.
    """

    __slots__ = ("_rows", "_ids", "_p", "_done")

    def __init__(self, rows: list[tuple | None], ids: list[int], p: int) -> None:
        self._rows, self._ids, self._p = rows, ids, p
        self._done: dict[int, tuple[sp.Expr, ...]] = {}

    def __len__(self) -> int:
        return len(self._rows)

    def _row(self, pos: int) -> tuple[sp.Expr, ...]:
        done = self._done.get(pos)
        if done is None:
            exprs = self._rows[pos]
            if exprs is None:
                done = tuple(sp.Integer(0) for _ in range(self._p))
            else:
                value = self._ids[pos]
                done = tuple(e if not e.has(ROBOT_ID) else e.subs(ROBOT_ID, value)
                             for e in (sp.sympify(x) for x in exprs))
            self._done[pos] = done
        return done

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return tuple(self._row(k) for k in range(*index.indices(len(self))))
        k = range(len(self))[index]  # IndexError and negative indices as for a tuple
        return self._row(k)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, (tuple, FollowerDynamics)):
            return tuple(self) == tuple(other)
        return NotImplemented

    def __hash__(self) -> int:
        return hash(tuple(self))

    def __repr__(self) -> str:
        return repr(tuple(self))
