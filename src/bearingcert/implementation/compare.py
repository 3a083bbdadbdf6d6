"""The continuous law against its implementation: evidence for ``certify``.

For a formation with an ``implementation:`` section, ``certify`` calls
:func:`compare_implementation` with the continuous run it already has; the
implemented controller (sampled, noisy, delayed, saturated) is simulated
from the same start over the same horizon, and the two are compared on the
figures a reviewer asks about: final and ultimate errors, peak inputs,
smallest distances. The verdict stays about law (3) in continuous time; the
comparison is evidence beside it, never a part of the proof.

Definitions (both runs, from their :class:`~bearingcert.simulation.trajectory.Trajectory`):

- *final error*: ``||e(T)||``;
- *ultimate error*: ``max ||e(t)||`` for ``t >= (1 - ULTIMATE_WINDOW) T``
  (:data:`~bearingcert.tolerances.ULTIMATE_WINDOW`), the floor a noisy run sits on;
- *peak input*: ``max_i ||u_i||``; on the output grid for the continuous
  run, over every sample for the implemented one (its input is piecewise constant);
- *smallest edge*: ``min_k ||y_k||`` over the output grid and the fine check points;
- *smallest distance*: ``min_{i != j} ||x_i - x_j||`` over all pairs of
  robots (neighbours or not) on the output grid (a k-d tree per instant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bearingcert.errors import IntegrationError
from bearingcert.implementation.sampled import SampledRun, simulate_sampled
from bearingcert.jsonutil import to_jsonable
from bearingcert.simulation.settings import SimulationSettings
from bearingcert.model.formation import Formation
from bearingcert.model.spec import ImplementationSpec
from bearingcert.tolerances import RK4_STABILITY_LIMIT, ULTIMATE_WINDOW

__all__ = ["RunFigures", "ImplementationComparison", "compare_implementation", "run_figures",
           "smallest_distance", "describe_implementation", "ultimate_error"]


def smallest_distance(x: Any) -> float:
    """The smallest distance between two robots over a trajectory's instants.

    Parameters
    ----------
    x : ndarray, shape (T, n, p)
        Positions.

    Returns
    -------
    float

    Examples
    --------
    >>> smallest_distance(np.array([[[0.0, 0.0], [3.0, 4.0], [0.0, 1.0]]]))
    1.0
    """
    from scipy.spatial import cKDTree

    x = np.asarray(x, dtype=float)
    if x.shape[1] < 2:
        return math.inf
    best = math.inf
    for frame in x:
        if not np.isfinite(frame).all():
            continue
        d, _ = cKDTree(frame).query(frame, k=2)
        best = min(best, float(d[:, 1].min()))
    return best


@dataclass(frozen=True)
class RunFigures:
    """The compared figures of one run.

    Attributes
    ----------
    final_error : float
        ``||e(T)||`` (at the last instant reached).
    ultimate_error : float
        ``max ||e(t)||`` over the last ``ULTIMATE_WINDOW`` of the horizon.
    ultimate_from : float
        The window's start time.
    max_error : float
        ``max ||e(t)||`` over the run.
    max_input : float
        Peak ``||u_i||``.
    max_input_method : str
        Where the peak was taken.
    min_edge_length : float
        Smallest ``||y_k||``.
    min_distance : float
        Smallest distance between any two robots (output grid).
    horizon_reached : float
        The last time simulated.
    """

    final_error: float
    ultimate_error: float
    ultimate_from: float
    max_error: float
    max_input: float
    max_input_method: str
    min_edge_length: float
    min_distance: float
    horizon_reached: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data.

        Returns
        -------
        dict
        """
        return to_jsonable(dict(vars(self)))


def ultimate_error(t: Any, e: Any, horizon: float) -> tuple[float, float]:
    """The ultimate error of a run: ``max ||e(t)||`` for ``t >= (1 - ULTIMATE_WINDOW) T``.

    Parameters
    ----------
    t : array_like, shape (T,)
        The output instants (possibly ending before the horizon).
    e : array_like, shape (T,)
        ``||e(t)||`` on them.
    horizon : float
        The horizon requested, ``T``.

    Returns
    -------
    value : float
        The ultimate error (``||e||`` at the last instant when none is in the window).
    start : float
        The window's start time.

    Examples
    --------
    >>> ultimate_error(np.linspace(0, 10, 11), np.array([5.0, 4, 3, 2, 1, 1, 1, 1, 1, 0.5, 0.2]),
    ...                10.0)
    (0.5, 9.0)
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    start = (1.0 - ULTIMATE_WINDOW) * float(horizon)
    window = t >= start - 1e-12 * max(1.0, float(horizon))
    if not window.any():
        window = t >= t[-1]
    return float(e[window].max()), start


def run_figures(traj: Any, horizon: float, max_input: float | None = None,
                max_input_method: str = "output grid") -> RunFigures:
    """The compared figures of a trajectory (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        The run (possibly partial).
    horizon : float
        The horizon requested (the ultimate window is its last part).
    max_input : float, optional
        The peak input when known more finely than on the output grid.
    max_input_method : str
        Where ``max_input`` comes from.

    Returns
    -------
    RunFigures
    """
    t = np.asarray(traj.t, dtype=float)
    e = np.asarray(traj.error_norm, dtype=float)
    ultimate, start = ultimate_error(t, e, horizon)
    edges = np.concatenate([np.asarray(traj.min_edge_length, dtype=float),
                            np.asarray(traj.step_min_edge_length, dtype=float)])
    peak = float(np.max(traj.control, initial=0.0)) if max_input is None else float(max_input)
    return RunFigures(
        final_error=float(e[-1]), ultimate_error=ultimate, ultimate_from=start,
        max_error=float(e.max()), max_input=peak, max_input_method=max_input_method,
        min_edge_length=float(edges.min()) if edges.size else math.inf,
        min_distance=smallest_distance(traj.x), horizon_reached=float(t[-1]))


def describe_implementation(impl: ImplementationSpec) -> str:
    """The controller in words: ``h = 20 ms, 1° noise, no bias, no delay, no saturation``.

    Parameters
    ----------
    impl : ImplementationSpec
        The implementation.

    Returns
    -------
    str

    Examples
    --------
    >>> describe_implementation(ImplementationSpec(period=0.02, noise=0.0174533, delay=1))
    'h = 20 ms, 1° noise, no bias, delay 1 sample (20 ms), no saturation'
    """
    h_ms = impl.period * 1000.0
    parts = [f"h = {h_ms:.4g} ms"]
    parts.append(f"{math.degrees(impl.noise):.3g}° noise" if impl.noise else "no noise")
    parts.append(f"{math.degrees(impl.bias):.3g}° bias" if impl.bias else "no bias")
    if impl.delay:
        parts.append(f"delay {impl.delay} sample{'s' if impl.delay > 1 else ''} "
                     f"({impl.delay * h_ms:.4g} ms)")
    else:
        parts.append("no delay")
    parts.append(f"||u_i|| <= {impl.saturation:g}" if impl.saturation is not None
                 else "no saturation")
    return ", ".join(parts)


@dataclass(frozen=True)
class ImplementationComparison:
    """The continuous law and its implementation from the same start (evidence).

    Attributes
    ----------
    implementation : ImplementationSpec
        The controller simulated.
    description : str
        It in words (:func:`describe_implementation`).
    law : str
        The law both runs use.
    horizon : float
        The horizon of both runs.
    continuous : RunFigures or None
        The continuous run's figures (None when it produced no trajectory).
    implemented : RunFigures or None
        The implemented run's figures (None when it failed before any output).
    sampled : dict
        What only the sampled run has: samples, integrator, kernels,
        inter-sample excess, saturation duty cycle, stiffness.
    failure : dict or None
        The implemented run's failure (``reason``, ``time``).
    statement : str
        One sentence: what the implemented run shows.
    note : str
        What the comparison is (evidence) and what the verdict is about.
    """

    implementation: ImplementationSpec
    description: str
    law: str
    horizon: float
    continuous: RunFigures | None
    implemented: RunFigures | None
    sampled: dict[str, Any]
    failure: dict[str, Any] | None
    statement: str
    note: str

    def rows(self) -> list[tuple[str, Any, Any]]:
        """The comparison as ``(quantity, continuous, implemented)`` rows, labelled for a report.

        Figures only the sampled run has are None in the continuous column.

        Returns
        -------
        list of tuple
        """
        labels = (("final_error", "final error ||e(T)||"),
                  ("ultimate_error",
                   f"ultimate error: max ||e(t)|| for t >= {1 - ULTIMATE_WINDOW:g} T"),
                  ("max_error", "largest error max ||e(t)||"),
                  ("max_input", "peak input max ||u_i||"),
                  ("min_edge_length", "shortest edge min ||y_k||"),
                  ("min_distance", "smallest distance between two robots"),
                  ("horizon_reached", "time reached"))
        out = []
        for key, label in labels:
            c = None if self.continuous is None else getattr(self.continuous, key)
            i = None if self.implemented is None else getattr(self.implemented, key)
            out.append((label, c, i))
        extra = (("intersample_excess", "rise of ||e|| between samples"),
                 ("max_intersample_motion", "farthest move of a follower in one period"),
                 ("saturation_duty_cycle", "saturation duty cycle"),
                 ("max_unsaturated_input", "peak input the law asked for"),
                 ("stiffness", f"RK4 stiffness h_sub rho (stable <= {RK4_STABILITY_LIMIT:g})"))
        for key, label in extra:
            if self.sampled.get(key) is not None:
                out.append((label, None, self.sampled[key]))
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready data (``certificate.json``'s ``implementation`` key).

        Returns
        -------
        dict
        """
        return to_jsonable({
            "implementation": self.implementation.model_dump(),
            "description": self.description, "law": self.law, "horizon": self.horizon,
            "continuous": None if self.continuous is None else self.continuous.to_dict(),
            "implemented": None if self.implemented is None else self.implemented.to_dict(),
            "sampled": dict(self.sampled), "failure": self.failure,
            "statement": self.statement, "note": self.note,
        })


_NOTE = ("Evidence, not proof: the verdict is about {law} in continuous time; the implemented "
         "controller ({what}) was simulated from the same start over the same horizon, and "
         "its figures are shown beside the continuous law's.")


def compare_implementation(formation: Formation, continuous: Any,
                           settings: SimulationSettings) -> ImplementationComparison | None:
    """Simulate the spec's implemented controller and compare it with the continuous run.

    Parameters
    ----------
    formation : Formation
        The formation; nothing is done without an ``implementation:`` section.
    continuous : Trajectory or None
        The continuous run (or the part before its failure).
    settings : SimulationSettings
        The continuous run's settings (horizon, output points, law, ``eps``).

    Returns
    -------
    ImplementationComparison or None
        None when the spec has no ``implementation:`` section.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.simulation import simulate
    >>> from dataclasses import replace
    >>> f = load_formation("square")
    >>> f = replace(f, spec=f.spec.model_copy(
    ...     update={"implementation": ImplementationSpec(period=0.02, noise=0.0175)}))
    >>> cmp = compare_implementation(f, simulate(f), f.simulation)
    >>> print(cmp.statement)  # doctest: +ELLIPSIS
    With h = 20 ms, 1° noise, ... controller's error stays below 0.0... for t >= 9 s ...
    """
    impl = formation.spec.implementation
    if impl is None:
        return None
    from bearingcert.dynamics.laws import get_law

    law = get_law(settings.law)
    horizon = float(settings.horizon)
    what = describe_implementation(impl)
    cont = None if continuous is None else run_figures(continuous, horizon)
    run: SampledRun | None = None
    failure = None
    traj = None
    try:
        run = simulate_sampled(formation, settings=settings)
        traj = run.trajectory
    except IntegrationError as err:
        failure = {"reason": err.reason, "time": err.time}
        traj = err.partial
    implemented = None if traj is None else run_figures(
        traj, horizon, None if run is None else run.max_input,
        "every sample (piecewise-constant input)" if run is not None else "output grid")
    sampled: dict[str, Any] = {}
    if run is not None:
        sampled = {k: v for k, v in run.to_dict().items()
                   if k not in ("implementation", "wall_time_s", "build_time_s")}
    if implemented is None or failure is not None:
        when = ("" if failure is None or failure["time"] is None
                else f" at t = {failure['time']:.4g} s")
        statement = (f"With {what}, the implemented controller failed{when}: "
                     f"{failure['reason'] if failure else 'no output'}.")
    else:
        statement = (f"With {what}, the implemented controller's error stays below "
                     f"{implemented.ultimate_error:.3g} for t >= {implemented.ultimate_from:.4g} s "
                     f"(final {implemented.final_error:.3g}, peak input "
                     f"{implemented.max_input:.3g})")
        if cont is not None:
            statement += (f"; the continuous law's: below {cont.ultimate_error:.3g} (final "
                          f"{cont.final_error:.3g}, peak input {cont.max_input:.3g})")
        statement += "."
    return ImplementationComparison(
        implementation=impl, description=what, law=law.describe(settings.regularization),
        horizon=horizon, continuous=cont, implemented=implemented, sampled=sampled,
        failure=failure, statement=statement, note=_NOTE.format(law=law.title, what=what))
