"""Integrating the closed loop: CVODES/CVODE, IDAS, fixed-step RK4 and collocation.

The default ``cvodes`` is SUNDIALS' BDF method with the exact sparse
Jacobian, and the implementation is chosen by size (:func:`select_route`):
CasADi's CVODES below :data:`CVODE_MIN_STATES` states, where it is fastest
(on the compiled right-hand side of :mod:`bearingcert.simulation.jit` when it
pays), and the ``cvode`` back end from there on
(:mod:`bearingcert.simulation.cvode_backend`: scikit-sundae's CVODE on numba
kernels, several times faster on large formations; ``benchmarks/simulate.py``
prints the figures side by side). ``casadi-cvodes`` and
``cvode`` pin one of them; ``idas``, ``rk`` and ``collocation`` are CasADi's.
The fixed-step methods have no error control: each run is repeated with
twice the step and its error estimated (Richardson), recorded in
:class:`SolverStats` and warned about (:class:`NumericalApproximationWarning`)
when it exceeds ``rtol max(1, max |x|) + atol``.

The output grid has ``points`` times; on top of it the state is also recorded
on a grid ``check_refine`` times finer (or, for the fixed-step methods, at
every step), where the formation scale and the edge lengths are evaluated
for the checks of Assumptions 2 and 4. For CVODES and IDAS that finer grid
is *dense output* (the solver's own interpolant), not the internal step
times, which CasADi does not expose; :attr:`Trajectory.step_source` says so.

The run may be split into ``chunks`` equal pieces (for a progress bar);
one integrator object is built per chunk length and reused, with the start
time as a parameter. Each chunk restarts the BDF method, so a few more
steps are taken than in one call; the statistics are summed over chunks.
(The ``cvode`` back end steps one step at a time and only reports progress
at the chunks' ends: one run whatever ``chunks`` is.)

Failures are :class:`~bearingcert.errors.IntegrationError` with the time
(parsed from the SUNDIALS message when it gives one) and, as ``partial``,
the trajectory up to the failure when it can be recovered. The step limit
``max_steps`` is SUNDIALS' ``mxstep``, which counts steps per output
interval of the fine grid; the total is also checked after every chunk.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from bearingcert.dynamics.laws import LAWS, ControlLaw, get_law
from bearingcert.errors import ArgumentError
from bearingcert.simulation import jit
from bearingcert.simulation.assemble import assemble_trajectory, target_trajectory
from bearingcert.simulation.casadi_backend import (
    FIXED_STEP,
    VM_EVALUATION,
    _Runner,
    integrate_casadi,
    with_error_estimate,
)
from bearingcert.simulation.closedloop import ClosedLoop, build_closed_loop, initial_state
from bearingcert.simulation.settings import SimulationSettings, resolve_settings
from bearingcert.simulation.trajectory import Trajectory
from bearingcert.model.formation import Formation
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.types import FloatArray

__all__ = [
    "Simulator",
    "simulate",
    "target_trajectory",
    "assemble_trajectory",
    "VM_EVALUATION",
]

#: Smallest state dimension ``n p`` at which the default ``cvodes`` runs on the ``cvode``
#: back end (scikit-sundae's CVODE on compiled kernels) instead of CasADi's CVODES.
CVODE_MIN_STATES = 400


def select_route(s: SimulationSettings, n_states: int) -> str:
    """Which implementation integrates: ``"cvode"`` (scikit-sundae) or ``"casadi"``.

    ``cvodes`` (the default) is SUNDIALS' BDF method with the exact Jacobian and
    is run by CasADi's CVODES below :data:`CVODE_MIN_STATES` states and by the
    ``cvode`` back end from there on (when scikit-sundae and numba are installed;
    with ``newton = "gmres"`` it stays CasADi's Jacobian-free variant).
    ``casadi-cvodes`` and ``cvode`` pin one implementation at any size;
    ``idas``, ``rk`` and ``collocation`` are CasADi's.

    Parameters
    ----------
    s : SimulationSettings
        The resolved settings.
    n_states : int
        ``n p``.

    Returns
    -------
    str

    Raises
    ------
    ArgumentError
        For ``cvode`` when its packages are missing.

    Examples
    --------
    >>> from bearingcert.model.spec import SimulationSpec
    >>> select_route(SimulationSpec(), 16), select_route(SimulationSpec(integrator="cvode"), 16)
    ('casadi', 'cvode')
    """
    from bearingcert.simulation import compiled_loop

    if s.integrator == "cvode":
        if not compiled_loop.available():
            raise ArgumentError("integrator 'cvode' needs scikit-sundae and numba "
                                "(pip install scikit-sundae numba): "
                                f"{compiled_loop.missing_reason()}")
        return "cvode"
    if s.integrator == "cvodes" and s.newton == "direct" and n_states >= CVODE_MIN_STATES:
        return "cvode" if compiled_loop.available() else "casadi"
    return "casadi"


#: Closed loops of small formations built recently in this process, by (formation, law,
#: eps): building the SX expressions is a sixth of a paper-case1 ``simulate`` call, and a
#: script calling ``simulate`` again on the same formation reuses them. Formations of
#: ``jit.JIT_MAX_STATES`` states or more are not kept (their expressions are large).
_LOOPS: OrderedDict[tuple[int, int, float, bool], tuple[ClosedLoop, ControlLaw]] = OrderedDict()
#: How many closed loops :data:`_LOOPS` keeps.
LOOP_CACHE_SIZE = 4


def _closed_loop(formation: Formation, law: ControlLaw, eps: float,
                 runtime_parameters: bool = False) -> tuple[ClosedLoop, bool]:
    """The closed loop of ``formation`` under ``law`` and ``eps`` (with its dynamics
    parameters at run time or not), and whether it was reused.

    An entry is keyed by the objects' identities and checked against them (the
    cached loop holds its formation, so an identity cannot be reused while the
    entry lives); formations and loops are immutable.
    """
    key = (id(formation), id(law), float(eps), bool(runtime_parameters))
    hit = _LOOPS.get(key)
    if hit is not None and hit[0].formation is formation and hit[1] is law:
        _LOOPS.move_to_end(key)
        return hit[0], True
    loop = build_closed_loop(formation, law=law, regularization=eps,
                             runtime_parameters=runtime_parameters)
    if formation.n * formation.dimension < jit.JIT_MAX_STATES:
        _LOOPS[key] = (loop, law)
        while len(_LOOPS) > LOOP_CACHE_SIZE:
            _LOOPS.popitem(last=False)
    return loop, False


class Simulator:
    """A closed loop built once, integrated from any number of initial positions.

    Building the CasADi closed loop and its integrators is the expensive part
    of a short simulation; a :class:`Simulator` does it once, so a campaign
    of many starts reuses every CasADi function (one integrator object per
    chunk length, cached).

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
    settings : SimulationSettings, optional
        Replaces the spec's ``simulation`` section.
    law : str or ControlLaw, optional
        A registered control law; default ``settings.law``.
    runtime_parameters : bool
        Build the closed loop with the declared dynamics parameters as runtime parameters
        (:func:`~bearingcert.simulation.closedloop.build_closed_loop`), so that
        :meth:`run` takes ``dynamics_of=`` (CasADi's integrators; the ``cvode`` back end
        has no runtime parameters).
    **overrides
        Any field of :class:`~bearingcert.simulation.settings.SimulationSettings`
        (``horizon``, ``rtol``, ``regularization`` ...); keywords win over
        ``settings``. An unknown keyword is an ``ArgumentError``.

    Attributes
    ----------
    formation : Formation
    settings : SimulationSettings
        The resolved settings.
    law : ControlLaw
        The control law simulated.
    loop : ClosedLoop
        The CasADi closed loop.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("square")
    >>> sim = Simulator(f, horizon=5, points=51)
    >>> a = sim.run()
    >>> b = sim.run(f.targets[f.n_leaders:] + 0.05)
    >>> bool(b.error_norm[0] < a.error_norm[0]), sim.runs
    (True, 2)
    """

    def __init__(self, formation: FormationLike, settings: SimulationSettings | None = None, *,
                 law: str | ControlLaw | None = None, runtime_parameters: bool = False,
                 **overrides: Any) -> None:
        formation = as_formation(formation)
        control_law = None
        if law is not None:
            control_law = get_law(law)
            if LAWS.get(control_law.name) is not control_law:
                raise ArgumentError(f"law {control_law.name!r} is not registered "
                                    "(bearingcert.dynamics.laws.register_law)")
            overrides["law"] = control_law.name
        self.formation = formation
        self.settings = resolve_settings(formation, settings, **overrides)
        self.law = control_law or get_law(self.settings.law)
        s = self.settings
        self.route = select_route(s, formation.n * formation.dimension)
        self._loop: ClosedLoop | None = None
        self._runtime_parameters = bool(runtime_parameters) and self.route == "casadi"
        #: Wall time this simulator spent building its closed loop (0 when reused).
        self.loop_build_time_s = 0.0
        self._n_int = s.points - 1
        self._per = s.steps_per_interval
        self._dt = s.horizon / (self._n_int * self._per)
        self.compiled: Any = None
        self.compile_time_s = 0.0
        self._runner: _Runner | None = None
        self._check_runner: _Runner | None = None
        if self.route == "cvode":
            from bearingcert.simulation.compiled_loop import CompiledClosedLoop

            start = time.perf_counter()
            self.compiled = CompiledClosedLoop(formation, self.law, s.regularization)
            self.compile_time_s = time.perf_counter() - start
        else:
            self._runner = _Runner(self.loop, s, self._dt)
        #: What the running integration has reached (``t``, ``steps``, ``wall``), for progress.
        self.live: dict[str, float] = {"t": 0.0, "steps": 0, "wall": 0.0}
        self.runs = 0

    @property
    def build_time_s(self) -> float:
        """Seconds this simulator spent building so far: its closed loop (0 when reused),
        its integrators, the compiled kernels or the compiled right-hand side (compiling it
        on a cache miss; loading it is counted as well)."""
        runners = [r for r in (self._runner, self._check_runner) if r is not None]
        return self.loop_build_time_s + self.compile_time_s + sum(r.build_time for r in runners)

    @property
    def loop(self) -> ClosedLoop:
        """The CasADi closed loop (built on first use by the ``cvode`` route)."""
        if self._loop is None:
            start = time.perf_counter()
            self._loop, reused = _closed_loop(self.formation, self.law,
                                              self.settings.regularization,
                                              self._runtime_parameters)
            self.loop_build_time_s = 0.0 if reused else time.perf_counter() - start
        return self._loop

    def accepts(self, formation: Formation) -> bool:
        """Whether :meth:`run` can take ``formation``'s dynamics parameters
        (``dynamics_of=formation``) on this simulator's closed loop.

        Parameters
        ----------
        formation : Formation
            A formation that differs from the simulator's only in its dynamics parameters'
            values (and gains).

        Returns
        -------
        bool
        """
        if formation is self.formation:
            return True
        if not self._runtime_parameters:
            return False
        try:
            self.loop.parameter_values(formation)
        except ArgumentError:
            return False
        return True

    def run(self, x0: FloatArray | None = None, *, chunks: int = 1,
            progress: Callable[[float, float], None] | None = None,
            gains: tuple[float, float] | None = None,
            dynamics_of: Formation | None = None) -> Trajectory:
        """Integrate from ``x0`` (default: the spec's initial positions).

        Parameters
        ----------
        x0 : array_like, shape (n, p) or (n_f, p), optional
            Initial positions (see :func:`~bearingcert.simulation.closedloop.initial_state`).
        chunks : int
            Number of pieces the run is split into (progress reporting).
        progress : callable, optional
            Called as ``progress(t_reached, horizon)`` after every chunk.
        gains : tuple of float, optional
            The spec gains ``(a, b)`` of this run; default the formation's. They are
            runtime parameters of the built closed loop (nothing is rebuilt) for the
            built-in laws (:attr:`~bearingcert.dynamics.laws.ControlLaw.runtime_gains`);
            the trajectory is the same, bit for bit, as a simulator built on the
            formation with these gains.
        dynamics_of : Formation, optional
            A formation that differs from the simulator's only in its dynamics parameters'
            values (a campaign's parameter point; :meth:`accepts`): the run takes them as
            runtime parameters (``runtime_parameters=True``), bit for bit the run of a
            simulator built on it with the same gains. Default the simulator's own.

        Returns
        -------
        Trajectory

        Raises
        ------
        IntegrationError
            When the integrator gives up, the state becomes NaN, or two
            neighbours collide; ``err.partial`` holds the trajectory up to the
            failure (or None).
        ArgumentError
            For a bad ``x0``, ``gains`` the closed loop cannot take at run time
            (:meth:`~bearingcert.simulation.closedloop.ClosedLoop.gain_values`), or
            ``dynamics_of`` a formation it cannot run (:meth:`accepts`).
        """
        x_init = initial_state(self.formation, x0)
        spec_gains = self.formation.gains if gains is None else gains
        other = dynamics_of is not None and dynamics_of is not self.formation
        if other and not self._runtime_parameters:
            raise ArgumentError("dynamics_of: this simulator takes no runtime dynamics "
                                "parameters (Simulator(..., runtime_parameters=True), "
                                "CasADi's integrators)")
        if self.route == "cvode":
            self.compiled.set_gains(spec_gains)
        else:
            assert self._runner is not None
            self._runner.gains = self.loop.gain_values(spec_gains)
            self._runner.parameters = self.loop.parameter_values(dynamics_of)
        self.runs += 1
        self.live.update(t=0.0, steps=0, wall=0.0)
        if self.route == "cvode":
            from bearingcert.simulation.cvode_backend import integrate_cvode

            return integrate_cvode(self, x_init, chunks, progress)
        traj = integrate_casadi(self, x_init, chunks, progress)
        if self.settings.integrator in FIXED_STEP:
            traj = with_error_estimate(self, x_init, traj)
        return traj


def simulate(
    formation: FormationLike,
    *,
    x0: FloatArray | None = None,
    law: str | ControlLaw | None = None,
    settings: SimulationSettings | None = None,
    chunks: int = 1,
    progress: Callable[[float, float], None] | None = None,
    **overrides: Any,
) -> Trajectory:
    """Integrate the closed loop (11) of a formation.

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation.
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
    x0 : array_like, shape (n, p) or (n_f, p), optional
        Initial positions replacing the spec's (all robots, or the followers).
    law : str or ControlLaw, optional
        A registered control law; default ``simulation.law``.
    settings : SimulationSettings, optional
        Replaces the spec's ``simulation`` section.
    chunks : int
        Number of pieces the run is split into (progress reporting).
    progress : callable, optional
        Called as ``progress(t_reached, horizon)`` after every chunk.
    **overrides
        Any simulation setting (``horizon``, ``points``, ``rtol``, ``atol``,
        ``regularization``, ``integrator``, ``max_steps``, ``newton``,
        ``check_refine``, ``step_size``); keywords win over ``settings``.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        When the integrator gives up, the state becomes NaN, or two
        neighbours collide; ``err.partial`` holds the trajectory up to the
        failure (or None).
    ArgumentError
        For an unknown or out-of-range setting, or a bad ``x0``.
    SpecError
        For coincident initial neighbours in the spec.

    See Also
    --------
    Simulator : build once, run from many starts.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> traj = simulate(load_formation("paper-case1"), horizon=10, points=101)
    >>> traj.x.shape, traj.stats.integrator, traj.stats.status
    ((101, 8, 2), 'cvodes', 'success')
    >>> bool(traj.final_error < 1e-3)
    True
    """
    formation = as_formation(formation)
    sim = Simulator(formation, settings, law=law, **overrides)
    return sim.run(x0, chunks=chunks, progress=progress)
