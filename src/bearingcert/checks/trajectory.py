"""What a simulated trajectory says: Assumptions 1, 2, 4 and convergence.

Assumptions 2 and 4 are properties of the trajectory, so they are checked
along it (and hold only for the simulated run, with the integrator's
tolerances). Assumption 1 is checked twice: sampled at every output grid
point along the trajectory, and over the region the trajectory visits
(each follower's bounding box, for ``t`` in ``[0, horizon]``) by
:func:`bearingcert.symbolic.intervals.verify_psi_bound` (interval
arithmetic where it can, else dense sampling — its ``method`` says which).

Definitions used by :func:`analyze_trajectory` (``||e||`` is the stacked
2-norm over all robots):

- transient: it ends at the first output time with ``||e|| <= 0.1 ||e(0)||``;
- empirical rate: ``-slope`` of a least-squares line through
  ``log ||e(t)||`` from ``t = 0`` until ``||e||`` first falls below the floor
  ``10 min ||e||`` over the last 10 % of the run (the regularisation or
  tolerance floor), so ``||e(t)|| ~ C exp(-rate t)``; the rate of
  ``V = ||e||^2 / 2``, comparable with Theorem 1's ``atilde``, is twice that;
- settling time: the first output time after which ``||e|| <= 0.02 ||e(0)||``
  holds to the end of the run;
- converged (fixed leaders): ``||e(T)|| <= max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR
  floor(T))`` with the regularisation floor where it is known
  (:func:`bearingcert.checks.convergence.convergence`: the one definition, used by
  ``simulate``, ``certify`` and the campaigns);
  bounded (moving leaders): ``max ||e||`` over the second half of the run does
  not exceed ``max(||e(0)||, max ||e||`` over the first half``)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bearingcert.checks.convergence import Floor, convergence, regularisation_floor
from bearingcert.jsonutil import to_jsonable
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.model.formation import Formation
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.symbolic.backends import NUMPY_OPS, compile_expression, sympy_to_backend
from bearingcert.types import FloatArray

__all__ = [
    "TrajectoryReport",
    "analyze_trajectory",
    "psi_along_trajectory",
    "convergence_metrics",
    "TRANSIENT_FRACTION",
    "SETTLING_FRACTION",
    "transient_end",
    "PsiEvaluator",
    "trajectory_floor",
]

#: The transient ends when ``||e||`` first drops to this fraction of ``||e(0)||``.
TRANSIENT_FRACTION = 0.1
#: Settling band, as a fraction of ``||e(0)||``.
SETTLING_FRACTION = 0.02


@dataclass(frozen=True)
class TrajectoryReport:
    """Assumptions and convergence figures of one simulated trajectory.

    Attributes
    ----------
    final_error : float
        ``||e(T)||``.
    initial_error : float
        ``||e(0)||``.
    max_error_after_transient : float or None
        Largest ``||e||`` after the transient (None if it never ends).
    transient_end : float or None
        End of the transient (see the module docstring).
    empirical_rate : float or None
        Least-squares exponential rate of ``||e||`` (None if too few points).
    empirical_rate_window : tuple of float or None
        The time window of the fit.
    settling_time : float or None
        Settling time to ``SETTLING_FRACTION * ||e(0)||``.
    max_sq_error_last_half : float
        ``max ||e||^2`` over the second half of the run (Theorem 2's quantity).
    converged : bool
        By :func:`bearingcert.checks.convergence.convergence` (fixed leaders).
    convergence_threshold : float
        The threshold ``||e(T)||`` was held against.
    convergence_time : float or None
        First output time from which ``||e||`` stays under the threshold.
    regularisation_floor : float or None
        The regularisation floor at ``T`` (None when not known).
    convergence_method : str
        What was compared, and how the floor was computed.
    floor : Floor or None
        The regularisation floor sampled over the run (None when not known).
    bounded : bool
        Did not grow in the second half.
    moving_leaders : bool
        The leaders move.
    assumption1_holds : bool or None
        Along the trajectory and on the visited boxes; None if inconclusive.
    assumption1_method : str
        Both methods and their settings.
    assumption1_grid_holds : bool
        The sampled check along the trajectory.
    assumption1_grid_worst : float
        ``max(||psi_i|| - psitilde)`` over robots and grid points.
    assumption1_box : dict
        The :class:`~bearingcert.symbolic.intervals.BoundCheck` as data.
    assumption2_holds : bool
        ``S(t) <= S0 (1 + tol)`` at every grid point and check point.
    assumption2_first_violation : float or None
        First time it fails.
    assumption2_max_excess : float
        ``max(S(t) - S0)`` (negative: a margin).
    assumption2_tolerance : float
        The relative tolerance ``tol``.
    assumption2_method : str
        Where it was checked.
    S0 : float
        The ``S0`` checked against.
    S0_source : str
        Where it comes from.
    max_scale : float
        ``max S(t)``.
    assumption4_holds : bool
        ``min ||y_k|| > sigma`` (with ``sigma: auto``: ``> 0``).
    min_edge_length : float
        Smallest ``||y_k(t)||`` over edges, grid points and check points.
    min_edge_time : float
        When it occurs.
    min_edge : tuple
        The edge (spec ids) at the grid point of the minimum.
    sigma : float
        The sigma checked (posterior for ``auto``).
    sigma_source : str
        Where sigma comes from.
    integration_status : str
        The solver's status of the run.
    regularization : float
        ``eps`` of the run.
    """

    final_error: float
    initial_error: float
    max_error_after_transient: float | None
    transient_end: float | None
    empirical_rate: float | None
    empirical_rate_window: tuple[float, float] | None
    settling_time: float | None
    max_sq_error_last_half: float
    converged: bool
    convergence_threshold: float
    convergence_time: float | None
    regularisation_floor: float | None
    convergence_method: str
    floor: Floor | None
    bounded: bool
    moving_leaders: bool
    assumption1_holds: bool | None
    assumption1_method: str
    assumption1_grid_holds: bool
    assumption1_grid_worst: float
    assumption1_box: dict[str, Any]
    assumption2_holds: bool
    assumption2_first_violation: float | None
    assumption2_max_excess: float
    assumption2_tolerance: float
    assumption2_method: str
    S0: float
    S0_source: str
    max_scale: float
    assumption4_holds: bool
    min_edge_length: float
    min_edge_time: float
    min_edge: tuple[Any, Any] | None
    sigma: float
    sigma_source: str
    integration_status: str
    regularization: float

    @property
    def assumptions_hold(self) -> bool | None:
        """Assumptions 1, 2 and 4 together (None if Assumption 1 is inconclusive)."""
        if not (self.assumption2_holds and self.assumption4_holds):
            return False
        return self.assumption1_holds

    def to_dict(self) -> dict[str, Any]:
        """Return the report as JSON-ready data.

        Returns
        -------
        dict
        """
        out = dataclasses.asdict(self)
        out["definitions"] = {
            "error": "stacked 2-norm ||e|| = sqrt(sum_i ||e_i||^2) over all robots",
            "transient": f"ends at the first time ||e|| <= {TRANSIENT_FRACTION} ||e(0)||",
            "empirical_rate": "-slope of least-squares log||e|| until ||e|| first falls below "
                              "10 x min ||e|| over the last 10% of the run; ||e|| ~ exp(-rate t)"
                              " (the rate of V = ||e||^2/2 is twice this)",
            "settling_time": f"||e|| <= {SETTLING_FRACTION} ||e(0)|| from then on",
            "converged": "||e(T)|| <= max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR floor(T)), "
                         "floor = distance of the frozen-time equilibrium from the target",
        }
        return to_jsonable(out)


def psi_along_trajectory(formation: Formation, t: FloatArray, x: FloatArray) -> FloatArray:
    """Evaluate ``||psi_i(x_i(t), t)||`` of every follower along a trajectory.

    The expressions are evaluated with NumPy by a walk of the sympy tree; the
    followers on ``dynamics.default`` are evaluated in one vectorised walk.

    Parameters
    ----------
    formation : Formation
        The formation.
    t : ndarray, shape (T,)
        Times.
    x : ndarray, shape (T, n, p)
        Positions (internal order).

    Returns
    -------
    ndarray, shape (T, n_f)

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("paper-case1")
    >>> v = psi_along_trajectory(f, np.array([0.0]), f.initial[None])
    >>> bool(np.isclose(v[0, 0], 0.5 * np.hypot(np.sin(3 * 15.9), np.sin(3 * 2.0))))
    True
    """
    return PsiEvaluator(formation)(t, x)


class PsiEvaluator:
    """``||psi_i(x_i(t), t)||`` of every follower, compiled once for many trajectories.

    The followers on ``dynamics.default`` are evaluated in one vectorised call, each
    override on its own; the expressions are compiled once by the one sympy walker
    (:func:`bearingcert.symbolic.backends.compile_expression`). Used by
    :func:`psi_along_trajectory` and by the campaign workers (one per model).

    Parameters
    ----------
    formation : Formation
        The formation.
    """

    def __init__(self, formation: Formation) -> None:
        self.formation = formation
        xs = position_symbols(formation.dimension)
        g = formation.dynamics_groups
        self._default = None
        if not formation.psi_is_zero and g.default_followers.size:
            args = (TIME, ROBOT_ID, *xs)
            self._default = [compile_expression(e, args, NUMPY_OPS) for e in g.default]
        self._overrides = []
        if not formation.psi_is_zero:
            args = (TIME, *xs)
            self._overrides = [(pos, [compile_expression(e, args, NUMPY_OPS)
                                      for e in formation.dynamics[pos]])
                               for pos in g.override_followers.tolist()]

    def __call__(self, t: FloatArray, x: FloatArray) -> FloatArray:
        """Evaluate along ``(t, x)``: ``t`` shape (T,), ``x`` shape (T, n, p) -> (T, n_f).

        Parameters
        ----------
        t : ndarray, shape (T,)
        x : ndarray, shape (T, n, p)

        Returns
        -------
        ndarray, shape (T, n_f)
        """
        f = self.formation
        t = np.asarray(t, dtype=float)
        nl, p = f.n_leaders, f.dimension
        out = np.zeros((t.size, f.n_followers))
        g = f.dynamics_groups
        xf = np.asarray(x, dtype=float)[:, nl:, :]
        with np.errstate(all="ignore"):
            if self._default is not None:
                cols = g.default_followers
                tt, ids = t[:, None], g.default_ids[None, :]
                sq = np.zeros((t.size, cols.size))
                for fn in self._default:
                    v = fn(tt, ids, *(xf[:, cols, k] for k in range(p)))
                    sq += np.broadcast_to(v, sq.shape) ** 2
                out[:, cols] = np.sqrt(sq)
            for pos, fns in self._overrides:
                sq = np.zeros(t.size)
                for fn in fns:
                    sq += np.broadcast_to(fn(t, *(xf[:, pos, k] for k in range(p))),
                                          sq.shape) ** 2
                out[:, pos] = np.sqrt(sq)
        return out


def transient_end(t, error_norm) -> float | None:
    """The end of the transient: the first time ``||e|| <= TRANSIENT_FRACTION ||e(0)||``.

    The one definition the checks, the report's text and its figures use.

    Parameters
    ----------
    t : array_like
        Times.
    error_norm : array_like
        ``||e(t)||`` at those times.

    Returns
    -------
    float or None
        None when it never falls that far, or when ``||e(0)||`` is not positive.

    Examples
    --------
    >>> t = np.linspace(0, 10, 101)
    >>> transient_end(t, np.exp(-t))   # e^-2.4 = 0.0907 <= 0.1
    2.4
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error_norm, dtype=float)
    if e.size < 1 or not e[0] > 0:
        return None
    below = np.flatnonzero(e <= TRANSIENT_FRACTION * e[0])
    return float(t[below[0]]) if below.size else None


def convergence_metrics(t: FloatArray, error_norm: FloatArray,
                        floor: Floor | None = None) -> dict[str, Any]:
    """Convergence figures of an error history (definitions in the module docstring).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times.
    error_norm : ndarray, shape (T,)
        ``||e(t)||``.
    floor : Floor, optional
        The regularisation floor (:func:`bearingcert.checks.convergence.regularisation_floor`);
        None: the relative test alone.

    Returns
    -------
    dict
        ``final_error``, ``initial_error``, ``transient_end``,
        ``max_error_after_transient``, ``empirical_rate``,
        ``empirical_rate_window``, ``settling_time``,
        ``max_sq_error_last_half``, ``converged``, ``bounded`` and ``convergence``
        (the :class:`~bearingcert.checks.convergence.Convergence`).

    Examples
    --------
    >>> t = np.linspace(0, 10, 101)
    >>> m = convergence_metrics(t, 2 * np.exp(-0.5 * t) + 1e-9)
    >>> round(m["empirical_rate"], 3), round(m["settling_time"], 1)
    (0.5, 7.9)
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error_norm, dtype=float)
    e0, final = float(e[0]), float(e[-1])
    below = np.flatnonzero(e <= TRANSIENT_FRACTION * e0)
    end = transient_end(t, e)
    after = float(e[below[0]:].max()) if below.size else None
    tail = e[t >= t[0] + 0.9 * (t[-1] - t[0])]
    rate_floor = 10.0 * float(tail.min()) if tail.size else 0.0
    under = np.flatnonzero(e <= rate_floor)
    stop = int(under[0]) if under.size else e.size
    rate, window = None, None
    seg_t, seg_e = t[:stop], e[:stop]
    if stop >= 3 and np.all(seg_e > 0) and np.all(np.isfinite(seg_e)):
        slope = np.polyfit(seg_t, np.log(seg_e), 1)[0]
        rate, window = float(-slope), (float(seg_t[0]), float(seg_t[-1]))
    outside = np.flatnonzero(e > SETTLING_FRACTION * e0)
    if e0 == 0.0 or not outside.size:
        settling = float(t[0])
    elif outside[-1] + 1 < e.size:
        settling = float(t[outside[-1] + 1])
    else:
        settling = None
    test = convergence(t, e, floor)
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    first = ~half
    last_max = float(e[half].max())
    first_max = float(e[first].max()) if first.any() else e0
    return {
        "final_error": final,
        "initial_error": e0,
        "transient_end": end,
        "max_error_after_transient": after,
        "empirical_rate": rate,
        "empirical_rate_window": window,
        "settling_time": settling,
        "max_sq_error_last_half": last_max**2,
        "converged": test.converged,
        "convergence": test,
        "bounded": bool(np.isfinite(last_max) and last_max <= max(e0, first_max)),
    }


def trajectory_floor(traj: Any, formation: Formation) -> Floor | None:
    """The regularisation floor over a run, for the law and ``eps`` it was simulated with.

    Parameters
    ----------
    traj : Trajectory
        The run (its ``stats`` name the law and ``eps``).
    formation : Formation
        The formation it was simulated from.

    Returns
    -------
    Floor or None
        None where the floor is not defined (:mod:`bearingcert.checks.convergence`), or when
        the run's law is not registered.
    """
    from bearingcert.errors import ArgumentError

    try:
        return regularisation_floor(formation, np.asarray(traj.t, dtype=float),
                                    law=traj.stats.law, eps=float(traj.stats.regularization))
    except ArgumentError:
        return None


def _s0(formation: Formation, traj: Any) -> tuple[float, str]:
    given = formation.spec.S0
    if given is None:
        return float(traj.scale[0]), "S(0) of the trajectory"
    if isinstance(given, list):
        return float(given[1]), "spec S0 interval, upper end (the value a certificate uses)"
    return float(given), "spec S0"


def _sigma(formation: Formation, dmin: float) -> tuple[float, str, bool]:
    given = formation.spec.sigma
    if given == "auto":
        return dmin, "posterior (simulated min edge length)", bool(dmin > 0)
    if isinstance(given, list):
        return float(given[0]), "spec sigma interval, lower end", bool(dmin > given[0])
    return float(given), "spec sigma", bool(dmin > float(given))


def _boxes(traj: Any, n_leaders: int) -> FloatArray:
    x = np.asarray(traj.x, dtype=float)[:, n_leaders:, :]
    lo, hi = x.min(axis=0), x.max(axis=0)
    if x.shape[0] > 1:
        pad = np.abs(np.diff(x, axis=0)).max(axis=0)
    else:
        pad = np.zeros_like(lo)
    return np.stack([lo - pad, hi + pad], axis=-1)


def analyze_trajectory(
    traj: Any,
    formation: FormationLike,
    *,
    scale_rtol: float | None = None,
    box_check: bool = True,
) -> TrajectoryReport:
    """Check Assumptions 1, 2, 4 and measure convergence along a trajectory.

    Parameters
    ----------
    traj : Trajectory
        A simulated trajectory of ``formation``.
    formation : Formation or str or path-like
        The formation it was simulated from.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
    scale_rtol : float, optional
        Relative slack of ``S(t) <= S0``; default 0: the comparison is exact on
        the sampled values (a slack scaled by the integrator's ``rtol`` would
        let a loose tolerance pass a false ``S0``). Everything here is
        evidence along one sampled trajectory, never a proof.
    box_check : bool
        Also check Assumption 1 on the visited boxes with
        :func:`~bearingcert.symbolic.intervals.verify_psi_bound`. Without
        it, ``assumption1_holds`` is None (only sampled along the trajectory).

    Returns
    -------
    TrajectoryReport

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.simulation import simulate
    >>> f = load_formation("paper-case1")
    >>> rep = analyze_trajectory(simulate(f, horizon=10, points=101), f)
    >>> rep.assumption1_holds, rep.assumption4_holds, rep.converged
    (True, True, True)
    """
    formation = as_formation(formation)
    from bearingcert.symbolic.intervals import verify_psi_bound

    t = np.asarray(traj.t, dtype=float)
    floor = trajectory_floor(traj, formation)
    conv = convergence_metrics(t, traj.error_norm, floor)
    test = conv["convergence"]

    # Assumption 1: sampled along the trajectory, then on the visited boxes
    psi_norm = psi_along_trajectory(formation, t, traj.x)
    bound = np.broadcast_to(np.asarray(_bound_values(formation, t), dtype=float), t.shape)
    excess = psi_norm - bound[:, None]
    grid_worst = float(excess.max()) if excess.size else -math.inf
    grid_tol = 1e-12 * max(1.0, float(np.abs(bound).max()))
    grid_ok = bool(grid_worst <= grid_tol) and bool(np.all(np.isfinite(excess)))
    method = f"sampled at {t.size} grid points along the trajectory (tolerance {grid_tol:.1e})"
    if box_check:
        horizon = float(traj.stats.horizon)
        check = verify_psi_bound(formation.dynamics, formation.bound,
                                 _boxes(traj, formation.n_leaders), (0.0, horizon))
        box = check.to_dict()
        method += (f"; {check.method} on each follower's bounding box of the trajectory "
                   f"(padded by its largest grid step), t in [0, {horizon:g}]")
        if not grid_ok or check.holds is False:
            a1: bool | None = False
        else:
            a1 = check.holds
    else:
        box = {"holds": None, "method": "not run"}
        a1 = False if not grid_ok else None

    # Assumption 2
    S0, S0_source = _s0(formation, traj)
    tol = 0.0 if scale_rtol is None else float(scale_rtol)
    times = np.concatenate([t, np.asarray(traj.step_times, dtype=float)])
    scales = np.concatenate([np.asarray(traj.scale), np.asarray(traj.step_scale)])
    over = scales > S0 * (1.0 + tol)
    first = float(times[over].min()) if over.any() else None

    # Assumption 4
    mins = np.concatenate([np.asarray(traj.min_edge_length),
                           np.asarray(traj.step_min_edge_length)])
    k = int(np.argmin(mins)) if mins.size else 0
    dmin = float(mins[k]) if mins.size else math.inf
    grid_k = int(np.argmin(traj.min_edge_length))
    edge = None
    if np.asarray(traj.edge_lengths).shape[1]:
        e = int(np.argmin(traj.edge_lengths[grid_k]))
        edge = tuple(traj.ids[i] for i in np.asarray(traj.edges)[e])
    sigma, sigma_source, a4 = _sigma(formation, dmin)

    return TrajectoryReport(
        final_error=conv["final_error"],
        initial_error=conv["initial_error"],
        max_error_after_transient=conv["max_error_after_transient"],
        transient_end=conv["transient_end"],
        empirical_rate=conv["empirical_rate"],
        empirical_rate_window=conv["empirical_rate_window"],
        settling_time=conv["settling_time"],
        max_sq_error_last_half=conv["max_sq_error_last_half"],
        converged=conv["converged"],
        convergence_threshold=test.threshold,
        convergence_time=test.convergence_time,
        regularisation_floor=test.floor_at_end,
        convergence_method=test.method,
        floor=floor,
        bounded=conv["bounded"],
        moving_leaders=formation.moving_leaders,
        assumption1_holds=a1,
        assumption1_method=method,
        assumption1_grid_holds=grid_ok,
        assumption1_grid_worst=grid_worst,
        assumption1_box=box,
        assumption2_holds=not bool(over.any()),
        assumption2_first_violation=first,
        assumption2_max_excess=float(scales.max() - S0),
        assumption2_tolerance=tol,
        assumption2_method=f"simulated: output grid ({t.size} points) and {traj.step_source} "
                           f"({np.size(traj.step_times)} points), relative tolerance {tol:.1e}",
        S0=S0,
        S0_source=S0_source,
        max_scale=float(scales.max()),
        assumption4_holds=a4,
        min_edge_length=dmin,
        min_edge_time=float(times[k]) if mins.size else 0.0,
        min_edge=edge,
        sigma=sigma,
        sigma_source=sigma_source,
        integration_status=str(traj.stats.status),
        regularization=float(traj.stats.regularization),
    )


def _bound_values(formation: Formation, t: FloatArray) -> Any:
    return sympy_to_backend(formation.bound, {TIME: t}, NUMPY_OPS)
