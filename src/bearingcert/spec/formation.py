"""A validated formation: the spec resolved to arrays and sympy expressions.

Robots are reordered leaders first (as in the paper: ``n_l`` leaders, then
``n_f`` followers), keeping the spec's order within each group; ``ids``
maps internal indices back to the spec's ids. Edges keep the spec's
orientation ``i -> j``.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError, SpecError
from bearingcert.spec.expressions import (
    ROBOT_ID,
    TIME,
    parameter_symbols,
    parse_expression,
    parse_number,
    position_symbols,
)
from bearingcert.spec.model import FormationSpec, SimulationSpec
from bearingcert.types import FloatArray, IntArray, RobotId

__all__ = ["DynamicsClass", "DynamicsGroups", "Formation", "StartEnclosure", "build_formation",
           "leader_displacement", "checked_integrals", "check_initial_claims",
           "parameter_values", "check_campaign",
           "EXACT_ID_LIMIT"]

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
    >>> from bearingcert.spec import load_formation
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

        Examples
        --------
        >>> from bearingcert.spec import load_formation
        >>> box = load_formation("square").start_enclosure()
        >>> box.exact, box.problem, box.exact_lo[2], box.hi[2][0] - box.lo[2][0] < 2**-50
        (True, None, [Fraction(13, 10), Fraction(7, 5)], True)
        """
        if x0 is not None or self.initial_exact is None:
            arr = np.asarray(self.initial if x0 is None else x0, dtype=float)
            if arr.shape != (self.n, self.dimension):
                raise ValueError(f"x0 must have shape {(self.n, self.dimension)}, got {arr.shape}")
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


#: Integers up to this size are exact doubles (the fast path of :func:`_numbers`).
_EXACT_INT = 2**53


def _numbers(values: list, p: int, where: str) -> list[float]:
    """A numeric vector of a spec as floats: plain numbers directly, expressions parsed.

    A plain int or float is its own nearest double (what :func:`parse_number`
    returns for it); anything else goes through the expression parser.
    """
    if len(values) == p and all(
        (type(v) is float and math.isfinite(v)) or (type(v) is int and abs(v) < _EXACT_INT)
        for v in values
    ):
        return [float(v) for v in values]
    return [v for _, v in _vector(values, p, where, numeric=True)]


def _exact_number(value: object) -> sp.Expr:
    """The exact value of a spec coordinate (``parse_number(value)[0]``, plain numbers directly)."""
    if type(value) is int:
        return sp.Integer(value)
    if type(value) is float and math.isfinite(value):
        return sp.Rational(repr(value))  # the shortest decimal, as the expression parser reads it
    return parse_expression(value, ())  # validated by parse_number when the spec was built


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


def _canonical_sha(spec: FormationSpec) -> str:
    return hashlib.sha256(spec.model_dump_json().encode()).hexdigest()


def _enclosure(value: object) -> tuple[Fraction, Fraction]:
    """A rational enclosure ``[lo, hi]`` of a spec coordinate, exact when it is rational.

    Numbers are taken as written (a float by its shortest decimal, as the
    expression parser does); expressions are parsed and, when irrational,
    enclosed by outward-rounded interval arithmetic (200 bits, raised to
    1200 when the enclosure is wider than ``2^-100`` relative: cancellation,
    as in ``10**50*log(1 + 1/10**50)``).
    """
    if isinstance(value, bool):  # pragma: no cover - rejected by the model
        raise SpecError("a coordinate must be a number")
    if isinstance(value, int):
        q = Fraction(value)
        return q, q
    if isinstance(value, float):
        q = Fraction(repr(value))
        return q, q
    expr, _ = parse_number(value)
    if expr.is_Rational:
        q = Fraction(int(expr.p), int(expr.q))
        return q, q
    from bearingcert.rigidity.verified import interval_of

    lo, hi = interval_of(expr)
    if hi - lo > Fraction(1, 2**100) * max(abs(lo), abs(hi), Fraction(1, 2**900)):
        lo, hi = interval_of(expr, 1200)
    return lo, hi


def _square(iv: tuple[Fraction, Fraction]) -> tuple[Fraction, Fraction]:
    lo, hi = iv
    if lo >= 0:
        return lo * lo, hi * hi
    if hi <= 0:
        return hi * hi, lo * lo
    return Fraction(0), max(lo * lo, hi * hi)


def _claimed(value: float | list[float], end: int) -> tuple[Fraction, str]:
    """The value a certificate uses from a number or an interval, exactly as written."""
    if isinstance(value, list):
        return Fraction(repr(float(value[end]))), f"[{value[0]:g}, {value[1]:g}]"
    return Fraction(repr(float(value))), f"{value:g}"


def check_initial_claims(spec: FormationSpec) -> None:
    """Refuse a spec whose initial state contradicts what it claims.

    Three claims are checked against ``x(0)``, each decided exactly (rational
    arithmetic on the numbers as written; irrational expressions enclosed by
    outward-rounded interval arithmetic), so a spec is refused only when the
    claim is *definitely* false:

    * every leader starts at its target (``robots[k].initial``): a fixed
      leader never moves, and moving leaders carry their targets with them
      (``x*_i(0)`` is the target), so a leader off its target has an error
      ``e_i != 0`` for ever;
    * ``S0`` is not below ``S(0) = ||x(0) - 1 (x) xbar(0)|| / sqrt(n)``
      (Assumption 2, ``S(t) <= S0``, at ``t = 0``). For an interval
      ``[lo, hi]`` the value checked is the upper end ``hi``: the interval
      says that ``S0`` is known only to lie in it, and the gain analysis and
      the certificate use its worst case ``hi``; a lower end below ``S(0)`` is
      therefore not a false claim;
    * ``sigma`` is not above the shortest initial edge ``min_k ||y_k(0)||``
      over all edges (Assumption 4, ``||y_k(t)|| > sigma``, at ``t = 0``). For
      an interval the value checked is its lower end, the worst case used.
      Equality is accepted: the proofs need only ``||y_k|| >= sigma``.

    No tolerance is applied in either direction: the comparisons are exact,
    so a claim equal to ``S(0)`` (or to the edge length) passes and one that
    is false by any amount is refused.

    Parameters
    ----------
    spec : FormationSpec
        A spec whose ids and edges have been checked.

    Raises
    ------
    SpecError
        With the field (``robots[k].initial``, ``S0`` or ``sigma``), the
        reason and the numbers.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> spec = load_formation("square").spec
    >>> check_initial_claims(spec)
    >>> check_initial_claims(spec.model_copy(update={"S0": 0.5}))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bearingcert.errors.SpecError: S0: S0 = 0.5 is below S(0) = 0.929382, ...
    """
    p = spec.dimension
    moving = spec.leaders.velocity is not None
    index = {str(r.id): k for k, r in enumerate(spec.robots)}
    boxes: list[list[tuple[Fraction, Fraction]]] = []
    # the enclosures of every robot are needed only for the S0 and sigma claims
    everyone = spec.S0 is not None or (spec.sigma != "auto" and bool(spec.edges))
    for k, robot in enumerate(spec.robots):
        if not everyone and robot.role != "leader":
            continue
        target = [_enclosure(v) for v in robot.target]
        if robot.initial is None:
            boxes.append(target)
            continue
        start = [_enclosure(v) for v in robot.initial]
        if robot.role == "leader":
            for a in range(p):
                (ilo, ihi), (tlo, thi) = start[a], target[a]
                if ihi < tlo or thi < ilo:  # disjoint enclosures: definitely different
                    if moving:
                        kind, why = "moving", ("the targets move with the leaders (x*_i(0) is "
                                               "the target and dx*_i/dt = v = dx_i/dt), so its "
                                               "error x_i - x*_i never changes")
                    else:
                        kind, why = "fixed", "it never moves, so its error x_i - x*_i never vanishes"
                    raise SpecError(
                        f"a {kind} leader must start at its target: robot {robot.id!r} has "
                        f"initial {list(robot.initial)} but target {list(robot.target)} "
                        f"(coordinate {a + 1} differs); {why}. Omit 'initial' for leaders.",
                        field=f"robots[{k}].initial")
        boxes.append(start)
    n = len(boxes)
    if spec.S0 is not None:
        claim, text = _claimed(spec.S0, 1)
        # n S(0)^2 = sum_i ||x_i - xbar||^2, enclosed: mean, centred coordinates, squares
        q_lo = Fraction(0)
        q_hi = Fraction(0)
        for a in range(p):
            mlo = sum(b[a][0] for b in boxes) / n
            mhi = sum(b[a][1] for b in boxes) / n
            for b in boxes:
                lo, hi = _square((b[a][0] - mhi, b[a][1] - mlo))
                q_lo += lo
                q_hi += hi
        # no slack: q_lo is a rigorous lower bound on n S(0)^2 and the claim is exact,
        # so the refusal means S0 < S(0) for certain; S0 = S(0) passes
        if claim * claim * n < q_lo:
            s0 = math.sqrt(float((q_lo + q_hi) / 2) / n)
            which = ("" if not isinstance(spec.S0, list) else
                     f" (its upper end {float(claim):g}, the worst case a certificate uses)")
            raise SpecError(
                f"S0 = {text}{which} is below S(0) = {s0:.6g}, the scale "
                "||x(0) - 1 (x) xbar(0)|| / sqrt(n) of the initial positions: Assumption 2 "
                "(S(t) <= S0 for all t) is false at t = 0. Omit S0 to use S(0), or give a "
                "value at least S(0).", field="S0")
    if spec.sigma != "auto" and spec.edges:
        claim, text = _claimed(spec.sigma, 0)
        worst = None
        for e, (u, v) in enumerate(spec.edges):
            bu, bv = boxes[index[str(u)]], boxes[index[str(v)]]
            hi = sum(_square((bv[a][0] - bu[a][1], bv[a][1] - bu[a][0]))[1] for a in range(p))
            if worst is None or hi < worst[0]:
                worst = (hi, e)
        hi, e = worst
        # no slack: hi bounds ||y_k(0)||^2 from above, so the refusal means
        # ||y_k(0)|| < sigma for certain; equality passes (the proofs need only >=)
        if hi < claim * claim:
            u, v = spec.edges[e]
            which = ("" if not isinstance(spec.sigma, list) else
                     f" (its lower end {float(claim):g}, the worst case a certificate uses)")
            raise SpecError(
                f"sigma = {text}{which} is above the initial length {math.sqrt(float(hi)):.6g} "
                f"of edge {u!r}-{v!r} (edges[{e}]): Assumption 4 (||y_k(t)|| > sigma for every "
                "edge and all t) is false at t = 0. Use 'auto' or a value at most the "
                "shortest initial edge.", field="sigma")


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
    >>> from bearingcert.spec import load_formation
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


def check_campaign(spec: FormationSpec) -> None:
    """Refuse a ``campaign`` section that contradicts the rest of the spec.

    Speed factors other than 1 need moving leaders (they scale ``v(t)``), and
    sampling the dynamics parameters needs declared ``parameters``.

    Parameters
    ----------
    spec : FormationSpec
        A validated spec.

    Raises
    ------
    SpecError
        Naming ``campaign.speed_factors`` or ``campaign.parameter_sampling``.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> from bearingcert.spec.model import CampaignSpec
    >>> spec = load_formation("square").spec
    >>> check_campaign(spec.model_copy(update={"campaign": CampaignSpec(speed_factors=[2.0])}))
    Traceback (most recent call last):
    ...
    bearingcert.errors.SpecError: campaign.speed_factors: speed factors scale the leaders' ...
    """
    camp = spec.campaign
    if camp is None:
        return
    if spec.leaders.velocity is None and list(camp.speed_factors) != [1.0]:
        raise SpecError("speed factors scale the leaders' velocity: this spec's leaders are "
                        "fixed (leaders.velocity is null), so the only factor is 1",
                        field="campaign.speed_factors")
    if camp.parameter_sampling != "nominal" and not spec.parameters:
        raise SpecError(f"parameter_sampling = '{camp.parameter_sampling}' needs declared "
                        "parameters (the spec has no 'parameters' section)",
                        field="campaign.parameter_sampling")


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


def _plain(rows: list, p: int) -> FloatArray | None:
    """``rows`` as an (len, p) float array when every entry is a plain number, else None.

    The vectorised form of :func:`_numbers`' fast path (same test, same values):
    a finite float or an int below 2^53 is its own nearest double.
    """
    if any(len(r) != p for r in rows):
        return None
    flat = [v for r in rows for v in r]
    if not all(type(v) is float or (type(v) is int and abs(v) < _EXACT_INT) for v in flat):
        return None
    out = np.array(flat, dtype=float).reshape(len(rows), p)
    return out if np.isfinite(out).all() else None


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
        # imported here: the spec layer sits below rigidity (importing the rigidity package
        # at module level would run its __init__, which reaches back to symbolic and spec)
        from bearingcert.rigidity.graph import coincident_edges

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


def leader_displacement(formation: Formation) -> tuple[sp.Expr, ...] | None:
    """Return ``d(t) = integral_0^t v(s) ds`` of the moving leaders, symbolically.

    The targets move with the leaders: ``x*(t) = x*(0) + d(t)``. A closed
    form is used only when it is checked: ``sympy.integrate`` runs under the
    computer-algebra budget (:func:`bearingcert.symbolic.cas.cas_call`), and
    its answer must be real (no ``I``, no ``Integral``, ``Piecewise``,
    ``floor`` or ``ceiling``), with ``D(0) = 0`` and ``dD/dt - v = 0`` both
    exactly, by a budgeted ``sympy.simplify``. Anything else (a timeout, an
    exception, a complex or unchecked answer) gives no closed form: None.
    Where a proof needs ``d``,
    :func:`bearingcert.proofs.quadrature.leader_displacement_enclosure` encloses
    it by validated quadrature instead. Results are cached per velocity and
    budget (the integral is asked for by the proof, the simulation and the
    reports).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    tuple of sympy.Expr or None
        One expression in ``t`` per coordinate; ``()`` for fixed leaders;
        None when no checked closed form was found (the caller then uses the
        integrated leader positions instead).

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> leader_displacement(load_formation("paper-case2"))[0]
    t/10
    """
    if formation.leader_velocity is None:
        return ()
    out = checked_integrals(formation.leader_velocity)
    return None if any(d is None for d in out) else tuple(out)


_INTEGRAL_CACHE: dict[tuple, sp.Expr | None] = {}
_INTEGRAL_CACHE_SIZE = 64


def checked_integrals(velocity) -> list[sp.Expr | None]:
    """The checked closed form of ``integral_0^t v_k`` of every coordinate, cached.

    Each is :func:`leader_displacement`'s check applied to one coordinate (None where
    there is no checked closed form); cached per velocity and computer-algebra budget.

    Parameters
    ----------
    velocity : sequence of sympy.Expr
        ``v(t)`` per coordinate.

    Returns
    -------
    list of (sympy.Expr or None)
    """
    from bearingcert.symbolic.cas import current_budget

    budget = current_budget()
    out = []
    for v in velocity:
        v = sp.sympify(v)
        key = (v, budget)
        if key not in _INTEGRAL_CACHE:
            if len(_INTEGRAL_CACHE) >= _INTEGRAL_CACHE_SIZE:
                _INTEGRAL_CACHE.pop(next(iter(_INTEGRAL_CACHE)))
            _INTEGRAL_CACHE[key] = _checked_integral(v)
        out.append(_INTEGRAL_CACHE[key])
    return out


def _checked_integral(v: sp.Expr) -> sp.Expr | None:
    """``integral_0^t v``, real and checked exactly (``D(0) = 0``, ``D' = v``), or None."""
    from bearingcert.errors import CasFailure
    from bearingcert.symbolic.cas import cas_call

    if TIME not in v.free_symbols:
        return v * TIME  # exact, no computer algebra needed
    s = sp.Symbol("s_", real=True)
    try:
        d = cas_call(sp.integrate, v.subs(TIME, s), (s, 0, TIME), what="sympy.integrate")
        d = sp.sympify(d)
        if d.has(sp.Integral, sp.Piecewise, sp.I, sp.floor, sp.ceiling, sp.zoo, sp.nan,
                 sp.oo, -sp.oo) or d.free_symbols - {TIME}:
            return None
        at0 = cas_call(sp.simplify, d.subs(TIME, 0), what="sympy.simplify (D(0) = 0)")
        if at0 != 0:
            return None
        residual = cas_call(sp.simplify, sp.diff(d, TIME) - v,
                            what="sympy.simplify (dD/dt - v = 0)")
        if residual != 0:
            return None
    except CasFailure:
        return None
    return d if _every_backend_compiles(d) else None


def _every_backend_compiles(d: sp.Expr) -> bool:
    """True when NumPy, CasADi and interval code can all be made from ``d`` (e.g. no ``erf``)."""
    from bearingcert.symbolic.backends import CASADI_OPS, NUMPY_OPS, compile_expression
    from bearingcert.symbolic.intervals import IntervalUnsupported, compile_interval

    try:
        for ops in (NUMPY_OPS, CASADI_OPS):
            compile_expression(d, (TIME,), ops)
        compile_interval(d, (TIME,))
    except (ExpressionError, IntervalUnsupported):
        return False
    return True
