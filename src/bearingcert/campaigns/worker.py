"""The campaign worker: one batch of samples, each a simulation and a record.

A batch is shipped as plain data — the spec as a dict, the
model, the settings, the level's certificate, the seed and the sample
indices — to :func:`run_batch`. A worker process builds the model's
formation once and keeps it for every later batch of that model
(:func:`runtime_cache_info`). The gains are runtime parameters of the closed loop
(:attr:`~bearingcert.dynamics.laws.ControlLaw.runtime_gains`): the models that differ
only in their gains share one :class:`~bearingcert.simulation.Simulator` (the CasADi
closed loop, its integrators and its compiled right-hand side) per process, and
each sample is one ``Simulator.run(x0, gains=(a, b))``, bit for bit the run of a
simulator built on the model's own formation. The dynamics parameters are runtime
parameters too (``Simulator(..., runtime_parameters=True)``): the models that differ only
in their gains and parameters share that simulator, each sample one ``Simulator.run(x0,
gains=(a, b), dynamics_of=model_formation)``, when the closed loop accepts the model's
expressions (:meth:`~bearingcert.simulation.Simulator.accepts`; else the model gets a
simulator of its own). The leaders' speed factor is not: it enters the leaders' velocity
*and* the targets along the run (their displacement, integrated from it), and sympy folds
the factor into the velocity's numbers (``(1/10 + t/5)*2.0`` becomes ``0.2 + 0.4 t``), so
a speed point gets its own simulator. At
an implementation level the worker builds a
:class:`~bearingcert.implementation.SampledSimulator` instead, once per
model and level, and each sample is one ``SampledSimulator.run(x0,
implementation=...)`` with the sample's noise seed
(:func:`bearingcert.campaigns.sampling.noise_seed`).
Every sample is a record (:data:`RECORD_FIELDS`): an integration that fails,
a start that is refused, any exception, is recorded with its reason and
never stops the campaign.

Outcomes (``||e||`` the stacked error, ``e0 = ||e(0)||``, on the output grid):

* ``collision``: the integrator stopped at a collision of neighbours, or two
  robots of *any* pair came within the collision distance
  (:func:`bearingcert.graph.collision_distance`);
* ``diverged``: the state became NaN, or ``max ||e|| > DIVERGENCE_FACTOR max(e0, 1)``;
* ``inconclusive``: any other integration failure (too much work ...), a
  refused start, or an error that grew over the second half of the run
  without diverging (horizon too short); the reason says which;
* ``converged``: ``||e(T)|| <= max(CONVERGENCE_RTOL e0, FLOOR_FACTOR floor(T))``, the one
  definition (:func:`bearingcert.checks.convergence.convergence`, with the regularisation
  floor of the continuous law; also for sampled-data samples);
* ``bounded``: not converged, but the largest ``||e||`` over the second half
  does not exceed ``max(e0, largest over the first half)``.

``settling_time`` is the first output time after which ``||e|| <=
SETTLING_FRACTION e0`` to the end (:mod:`bearingcert.checks.trajectory`).

Proof check of a certified start (``proof_check``): ``violation`` when it
collided, diverged, exceeded the proven bound beyond the integrator's
tolerance, or did not converge although the proven bound at ``T`` is below
the convergence threshold (a flaw in the proof or the code); ``unsettled``
when it is under the bound but has not converged by ``T`` and the bound
allows that; ``unverified`` when the integration failed or ``rtol`` is too
loose to compare; ``consistent`` otherwise; ``not-certified`` for the rest.
A sampled-data sample is ``not-applicable``: the proof is about the
continuous law, and the sampled run is evidence about the implemented
controller (``certified`` still says whether its start is inside the
continuous law's certified ball).

``ultimate_error`` is ``max ||e(t)||`` over the last part of the horizon
(:func:`bearingcert.implementation.compare.ultimate_error`), for every run;
the sampled-data runs also record their level (``implementation``,
``period``, ``noise``, ``bias``, ``delay``, ``saturation``), ``noise_seed``,
``saturation_duty_cycle``, ``rk4_stable`` and ``intersample_excess``
(:class:`~bearingcert.implementation.SampledRun`); these are null for the
continuous law's samples.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from bearingcert.campaigns.axes import AXES, MODEL_AXES, ensure_axes, finite_or_none
from bearingcert.campaigns.plan import level_formation
from bearingcert.dynamics.laws import ensure_laws, get_law
from bearingcert.campaigns.certified import (
    LevelCertificate,
    proven_envelope,
    start_certified,
)
from bearingcert.campaigns.implemented import (
    NOT_APPLICABLE,
    SAMPLED_NOTE,
    ImplementationLevel,
)
from bearingcert.campaigns.sampling import (
    noise_seed,
    sample_start,
)
from bearingcert.campaigns.store import (
    CPU_FIELD,
    SIMULATION_CPU_FIELD,
    TIMING_FIELD,
    record_fields,
)
from bearingcert.checks.convergence import Floor, end_test, regularisation_floor
from bearingcert.checks.trajectory import SETTLING_FRACTION, PsiEvaluator
from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.implementation.compare import ultimate_error
from bearingcert.graph import collision_distance
from bearingcert.simulation.integrate import Simulator
from bearingcert.symbolic.backends import NUMPY_OPS, compile_expression
from bearingcert.symbolic.expressions import TIME
from bearingcert.tolerances import (
    CONVERGENCE_RTOL,
    CORROBORATION_MAX_RTOL,
    FLOOR_FACTOR,
    DIVERGENCE_FACTOR,
    ENVELOPE_SAFETY,
    PAIR_SCREEN_RTOL,
    PSI_BOUND_RTOL,
)

__all__ = [
    "run_batch",
    "simulate_sample",
    "model_runtime",
    "runtime_cache_info",
    "closest_pair",
]

#: Models whose simulator a worker keeps (least recently used dropped first).
_RUNTIME_CACHE_SIZE = 16


class _Runtime:
    """A model's formation and simulator (continuous, or sampled-data at an implementation
    level), built once per worker process."""

    def __init__(self, spec: dict[str, Any], job: dict[str, Any]) -> None:
        self.formation = level_formation(spec, job["model"], job["settings"], job["source"])
        impl = job.get("implementation")
        self.level = None if impl is None else ImplementationLevel(**impl)
        #: The spec gains of this model's runs (runtime parameters of a shared simulator).
        self.gains = self.formation.gains
        if self.level is None:
            self.sim, self.dynamics_of = _simulator(job, self.formation)
            self.sampled: Any = None
        else:
            from bearingcert.implementation.sampled import SampledSimulator

            self.sim, self.dynamics_of = None, None
            self.sampled = SampledSimulator(self.formation, self.level.implementation(0))
        self.settings = (self.sim or self.sampled).settings
        self.cert = LevelCertificate.from_dict(job["cert"])
        f = self.formation
        self.collide = collision_distance(f.targets, f.edges)
        self.pairs = np.triu_indices(f.n, 1)
        # the floor at the horizon, which every run that reaches it needs: solved here, with
        # the build, not in the first sample
        horizon = float(self.settings.horizon)
        self._floors: dict[float, Floor | None] = {horizon: self._solve_floor(horizon)}
        #: This thread's CPU seconds in the runs (``Simulator.run`` / ``SampledSimulator.run``)
        #: of this runtime's samples so far (:func:`run_batch` splits a sample's CPU time).
        self.run_cpu_s = 0.0
        self._compile()

    def _compile(self) -> None:
        """Compile psi (:class:`bearingcert.checks.trajectory.PsiEvaluator`) and psitilde
        once per model, not per sample."""
        self.psi = PsiEvaluator(self.formation)
        self._bound = compile_expression(self.formation.bound, (TIME,), NUMPY_OPS)
        self._last_bound: tuple[np.ndarray, np.ndarray] | None = None

    def _solve_floor(self, horizon: float) -> Floor | None:
        s = self.settings
        return regularisation_floor(self.formation, horizon, law=s.law,
                                    eps=float(s.regularization))

    def floor(self, horizon: float) -> Floor | None:
        """The regularisation floor at the end of a run (one Newton solve per model and end
        time, kept; the horizon's solved with the runtime)."""
        if horizon not in self._floors:
            start = time.perf_counter()
            self._floors[horizon] = self._solve_floor(horizon)
            _BUILDS["seconds"] += time.perf_counter() - start
        return self._floors[horizon]

    def bound(self, t: np.ndarray) -> np.ndarray:
        """``|psitilde(t)|`` on the output grid, shape (T,) (kept for the last grid: the runs
        that reach the horizon share theirs; read only)."""
        last = self._last_bound
        if last is not None and last[0].shape == t.shape and np.array_equal(last[0], t):
            return last[1]
        with np.errstate(all="ignore"):
            values = self._bound(t)
        out = np.abs(np.broadcast_to(np.asarray(values, dtype=float), t.shape)).copy()
        out.flags.writeable = False
        self._last_bound = (t.copy(), out)
        return out

    def psi_ratio(self, t: np.ndarray, x: np.ndarray) -> tuple[float, np.ndarray]:
        """``max ||psi_i(x_i(t), t)|| / psitilde(t)`` over the grid and the followers, and
        ``|psitilde(t)|`` on the grid (shape (T,))."""
        psi = self.psi(t, x)
        bound = self.bound(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(psi == 0.0, 0.0, psi / bound[:, None])
        return (float(ratio.max()) if ratio.size else 0.0), bound


_RUNTIMES: OrderedDict[str, _Runtime] = OrderedDict()
_BUILDS: dict[str, float] = {"count": 0, "simulators": 0, "seconds": 0.0}
#: Continuous-law simulators of this process, by :func:`_simulator_key` (shared by the
#: models that differ only in their gains).
_SIMULATORS: OrderedDict[str, Simulator] = OrderedDict()


def _simulator_key(job: dict[str, Any], parameters: bool) -> str:
    """What a continuous-law simulator depends on: the campaign's configuration and every
    model axis's part (:meth:`~bearingcert.campaigns.axes.base.Axis.simulator_part`: of the
    gains only whether ``b = 0`` (or both gains, for a law without runtime gains), the
    leader speed, the dynamics parameters when ``parameters`` (else they are runtime
    parameters of the simulator))."""
    law = get_law(job["settings"]["law"])
    return "|".join((job["runtime_key"].split(":")[0],
                     *(axis.simulator_part(job["model"], law, not parameters)
                       for axis in MODEL_AXES)))


def _simulator(job: dict[str, Any], formation: Any) -> tuple[Simulator, Any]:
    """The process's simulator for the job's model (built on ``formation`` on a miss), and
    the formation whose dynamics parameters its runs take (None: the simulator's own).

    The models that differ only in their gains and dynamics parameters share one simulator
    with the parameters at run time (:meth:`~bearingcert.simulation.Simulator.accepts`);
    a model it cannot take (its expressions fold a parameter value, or the ``cvode``
    back end) gets a simulator of its own."""
    shared = _kept(_SIMULATORS, _simulator_key(job, False),
                   lambda: Simulator(formation, runtime_parameters=True), "simulators")
    if shared.accepts(formation):
        return shared, (None if formation is shared.formation else formation)
    own = _kept(_SIMULATORS, _simulator_key(job, True), lambda: Simulator(formation),
                "simulators")
    return own, None


def _kept(cache: OrderedDict[str, Any], key: str, build: Callable[[], Any], counter: str) -> Any:
    """``cache[key]``, made by ``build()`` on a miss (counted in ``_BUILDS[counter]``; the
    least recently used entry is dropped beyond :data:`_RUNTIME_CACHE_SIZE`)."""
    value = cache.get(key)
    if value is None:
        value = build()
        _BUILDS[counter] += 1
        cache[key] = value
        while len(cache) > _RUNTIME_CACHE_SIZE:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return value


def runtime_cache_info() -> dict[str, int]:
    """How many model runtimes and simulators this process has built, and keeps.

    Returns
    -------
    dict
        ``builds`` (model runtimes built so far in this process: formation, checks,
        simulator or shared simulator), ``cached`` (runtimes kept), ``simulators``
        (continuous-law simulators built: one per formation up to the gains) and
        ``build_s``: the wall seconds spent building (the runtimes, their regularisation
        floors, and the simulators' closed loops, integrators and compiled code; the
        rest of a campaign's time is the runs and their records).

    Examples
    --------
    >>> sorted(runtime_cache_info())
    ['build_s', 'builds', 'cached', 'simulators']
    """
    return {"builds": int(_BUILDS["count"]), "cached": len(_RUNTIMES),
            "simulators": int(_BUILDS["simulators"]), "build_s": float(_BUILDS["seconds"])}


def _runtime(spec: dict[str, Any], job: dict[str, Any]) -> _Runtime:
    def build() -> _Runtime:
        start = time.perf_counter()
        rt = _Runtime(spec, job)
        _BUILDS["seconds"] += time.perf_counter() - start
        return rt

    return _kept(_RUNTIMES, job["runtime_key"], build, "count")


def run_batch(job: dict[str, Any], spec: dict[str, Any],
              laws: Sequence[Any] = (), axes: Sequence[Any] = ()) -> list[dict[str, Any]]:
    """Run one batch: every sample ``start .. stop-1`` of its level (the worker's task).

    Parameters
    ----------
    job : dict
        The batch's plain data (:meth:`CampaignPlan.job`).
    spec : dict
        The spec as plain data.
    laws : sequence of ControlLaw
        Laws the client registered beyond the built-in ones
        (:func:`bearingcert.dynamics.laws.user_laws`), registered here first: a Dask worker is
        a spawned process that never ran the script or module that defined them.
    axes : sequence of Axis
        Likewise the campaign axes the client registered beyond the built-in ones
        (:func:`bearingcert.campaigns.axes.user_axes`).

    Returns
    -------
    list of dict
        One record per sample (:data:`RECORD_FIELDS` and the sample's wall time and this
        thread's CPU time, all of it and in the run itself:
        :data:`~bearingcert.campaigns.store.TIMING_FIELD`,
        :data:`~bearingcert.campaigns.store.CPU_FIELD`,
        :data:`~bearingcert.campaigns.store.SIMULATION_CPU_FIELD`).
    """
    ensure_laws(laws)
    ensure_axes(axes)
    rt = _runtime(spec, job)
    out = []
    for j in range(int(job["start"]), int(job["stop"])):
        clock, cpu, in_run = time.perf_counter(), time.thread_time(), rt.run_cpu_s
        record = simulate_sample(rt, job, j)[0]
        out.append({**record, TIMING_FIELD: time.perf_counter() - clock,
                    CPU_FIELD: time.thread_time() - cpu,
                    SIMULATION_CPU_FIELD: rt.run_cpu_s - in_run})
    return out


#: The (time, pair) entries of squared distances one block of :func:`closest_pair` holds; up
#: to it the distance is ``sqrt`` of ``einsum`` over the coordinates, beyond it (large
#: formations) ``numpy.linalg.norm`` per time.
PAIR_BLOCK = 2_000_000


def _pair_squares(x: np.ndarray, I: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Squared distances of the pairs ``(I, J)`` at every time of ``x`` (T, n, p), summed
    coordinate after coordinate: shape (T, len(I)), a few ulps from any other order."""
    d2 = None
    for c in range(x.shape[2]):
        xc = x[:, :, c]
        dc = xc[:, I] - xc[:, J]
        if d2 is None:
            d2 = dc * dc
        else:
            d2 += dc * dc
    return d2


def closest_pair(x: np.ndarray, I: np.ndarray, J: np.ndarray) -> tuple[float, int, int]:
    """The smallest distance between the robots of the pairs ``(I[q], J[q])`` over a run.

    The recorded distance is ``sqrt`` of ``einsum("tkp,tkp->tk")`` of the pair
    differences when ``T len(I) <= PAIR_BLOCK``, else ``numpy.linalg.norm`` over the
    coordinates (the formulas the records have always used); the first smallest in time
    order, then pair order, wins. The search runs on coordinate-by-coordinate sums
    (:func:`_pair_squares`, blocks of :data:`PAIR_BLOCK` entries) and evaluates the
    record's formula only on the entries within :data:`~bearingcert.tolerances.PAIR_SCREEN_RTOL`
    of their minimum, which hold every entry that can be the smallest.

    Parameters
    ----------
    x : ndarray, shape (T, n, p)
        Positions on the output grid.
    I, J : ndarray of int, shape (P,)
        The pairs (``P >= 1``).

    Returns
    -------
    distance : float
        The smallest distance (``inf`` when none is finite).
    k : int
        Its time index (0 when none is finite).
    q : int
        Its pair index (0 when none is finite).
    """
    T, P = x.shape[0], I.size
    one = T * P <= PAIR_BLOCK
    rows = max(1, PAIR_BLOCK // P)
    blocks = [(s, min(T, s + rows)) for s in range(0, T, rows)]
    kept: list[np.ndarray | None] = []
    lows = []
    for s, e in blocks:
        d2 = _pair_squares(x[s:e], I, J)
        finite = np.isfinite(d2)
        lows.append(float(d2[finite].min()) if finite.any() else math.inf)
        kept.append(d2 if len(blocks) == 1 else None)
    low = min(lows)
    if not math.isfinite(low):
        return math.inf, 0, 0
    limit = low * (1.0 + PAIR_SCREEN_RTOL) + np.finfo(float).tiny
    tk, qk = [], []
    for (s, e), d2, b_low in zip(blocks, kept, lows):
        if b_low > limit:
            continue
        if d2 is None:
            d2 = _pair_squares(x[s:e], I, J)
        kk, qq = np.nonzero(d2 <= limit)
        tk.append(kk + s)
        qk.append(qq)
    ks, qs = np.concatenate(tk), np.concatenate(qk)
    diff = x[ks, I[qs], :] - x[ks, J[qs], :]
    if one:
        keys = np.einsum("kp,kp->k", diff, diff)
        best = int(np.argmin(keys))
        return math.sqrt(float(keys[best])), int(ks[best]), int(qs[best])
    keys = np.linalg.norm(diff, axis=-1)
    best = int(np.argmin(keys))
    return float(keys[best]), int(ks[best]), int(qs[best])


def _metrics(rt: _Runtime, traj: Any) -> dict[str, Any]:
    f = rt.formation
    empty = {"final_error": None, "peak_error": None, "settling_time": None,
             "min_pair_distance": None, "closest_pair": "", "closest_time": None,
             "min_edge_length": None, "peak_control": None, "psi_ratio": None,
             "bound_respected": None, "steps": 0, "t_end": 0.0, "finite": True, "bounded": False,
             "t": None, "e": None}
    if traj is None:
        return empty
    t = np.asarray(traj.t, dtype=float)
    e = np.asarray(traj.error_norm, dtype=float)
    x = np.asarray(traj.x, dtype=float)
    out = dict(empty)
    finite = bool(np.all(np.isfinite(e)))
    out.update(t=t, e=e, finite=finite, steps=int(traj.stats.steps), t_end=float(t[-1]))
    with np.errstate(invalid="ignore"):
        out["final_error"] = finite_or_none(e[-1])
        if finite:
            out["peak_error"] = finite_or_none(e.max())
        else:
            out["peak_error"] = finite_or_none(np.nanmax(e)) if np.isfinite(e).any() else None
        e0 = float(e[0])
        outside = np.flatnonzero(~(e <= SETTLING_FRACTION * e0))
        if e0 == 0.0 or not outside.size:
            out["settling_time"] = float(t[0])
        elif outside[-1] + 1 < e.size:
            out["settling_time"] = float(t[outside[-1] + 1])
        half = t >= t[0] + 0.5 * (t[-1] - t[0])
        if finite and t.size >= 2:
            first = ~half
            late = float(e[half].max())
            early = float(e[first].max()) if first.any() else e0
            out["bounded"] = bool(late <= max(e0, early))
        I, J = rt.pairs
        if I.size:
            dmin, k, q = closest_pair(x, I, J)
            out["min_pair_distance"] = finite_or_none(dmin)
            out["closest_pair"] = f"{f.ids[int(I[q])]}-{f.ids[int(J[q])]}"
            out["closest_time"] = float(t[k])
        sm = np.asarray(traj.step_min_edge_length, dtype=float)
        out["min_edge_length"] = finite_or_none(np.nanmin(sm)) if np.isfinite(sm).any() else None
        u = np.asarray(traj.control, dtype=float)[:, f.n_leaders:]
        out["peak_control"] = finite_or_none(np.nanmax(u)) if np.isfinite(u).any() else None
        if finite and np.all(np.isfinite(x)):
            r, bound = rt.psi_ratio(t, x)
            out["psi_ratio"] = r if math.isfinite(r) else None
            out["bound_respected"] = bool(math.isfinite(r) and r <= 1.0 + PSI_BOUND_RTOL)
            out["psitilde"] = bound
    return out


#: How a run whose error estimate exceeds its tolerance (fixed-step ``rk``) is recorded.
NOT_ACCURATE = "not accurate"


def _classify(rt: _Runtime, e0: float, m: dict[str, Any], failure: str | None
              ) -> tuple[str, str]:
    diverge_at = DIVERGENCE_FACTOR * max(e0, 1.0)
    if failure is not None and failure.startswith(NOT_ACCURATE):
        # a run above its own error estimate's tolerance shows nothing, either way
        return "inconclusive", failure
    if failure is not None and failure.startswith("collision"):
        return "collision", failure
    dmin = m["min_pair_distance"]
    if dmin is not None and dmin <= rt.collide:
        return "collision", (f"robots {m['closest_pair'].replace('-', ' and ', 1)} came within "
                             f"{dmin:.3g} (collision distance {rt.collide:.3g}) at t = "
                             f"{m['closest_time']:.4g}")
    if failure is not None and "NaN" in failure:
        return "diverged", failure
    if m["e"] is not None and (not m["finite"] or (m["peak_error"] or 0.0) > diverge_at):
        peak = m["peak_error"]
        return "diverged", (f"max ||e|| = {peak:.4g} > {diverge_at:.4g} = {DIVERGENCE_FACTOR:g} "
                            f"max(||e(0)||, 1)" if peak is not None else "||e|| is not finite")
    if failure is not None:
        return "inconclusive", failure
    final = m["final_error"]
    test = _end_test(rt, m) if m["e"] is not None else None
    if test is not None and test[0]:
        return "converged", _threshold_text(final, m["e"], test, "<=")
    if m["bounded"]:
        return "bounded", (_threshold_text(final, m["e"], test, ">") if test is not None else
                           f"||e(T)|| = {final:.3g}") + ", not growing over the second half"
    return "inconclusive", ("||e|| grew over the second half of the run without diverging: "
                            "the horizon is too short to tell")


def _end_test(rt: _Runtime, m: dict[str, Any]) -> tuple[bool, float, float | None]:
    """The convergence verdict of the run (:func:`~bearingcert.checks.convergence.end_test`),
    once per sample: the classification and the proof check share it."""
    if "end_test" not in m:
        m["end_test"] = end_test(m["t"], m["e"], rt.floor(float(m["t"][-1])))
    return m["end_test"]


def _threshold_text(final: float, e: np.ndarray, test: tuple[bool, float, float | None],
                    op: str) -> str:
    _, threshold, f_end = test
    limited = f_end is not None and threshold > CONVERGENCE_RTOL * float(e[0])
    floor = f", {FLOOR_FACTOR:g} x floor {f_end:.3g})" if limited else ")"
    return (f"||e(T)|| = {final:.3g} {op} {threshold:.3g} = max({CONVERGENCE_RTOL:g} "
            f"||e(0)||{floor}")


def _proof_check(rt: _Runtime, e0: float, outcome: str, reason: str, m: dict[str, Any],
                 failure: str | None) -> tuple[str, str]:
    cert = rt.cert
    where = f"||e(0)|| = {e0:.6g} < {cert.limit:.6g}"
    if outcome in ("collision", "diverged"):
        return "violation", f"started inside the certified ball ({where}) and {outcome}: {reason}"
    if failure is not None or m["e"] is None:
        return "unverified", f"certified start ({where}), but the integration failed: {reason}"
    s = rt.settings
    if s.rtol > CORROBORATION_MAX_RTOL:
        return "unverified", (f"certified start ({where}); rtol = {s.rtol:g} is too loose to hold "
                              f"the run against the proof (at most {CORROBORATION_MAX_RTOL:g})")
    t, e = m["t"], m["e"]
    f = rt.formation
    psitilde = m.get("psitilde")
    bound = proven_envelope(cert, t, e0, rt.bound(t) if psitilde is None else psitilde)
    tol = ENVELOPE_SAFETY * (s.rtol * e + s.atol * math.sqrt(f.n * f.dimension))
    excess = e - bound - tol
    k = int(np.argmax(excess))
    if excess[k] > 0:
        return "violation", (f"started inside the certified ball ({where}), but ||e|| = "
                             f"{e[k]:.4g} at t = {t[k]:.4g} exceeds the proven bound "
                             f"{bound[k]:.4g} beyond the integrator's tolerance {tol[k]:.2g}")
    if cert.converges and outcome != "converged":
        threshold = _end_test(rt, m)[1]
        if bound[-1] + tol[-1] <= threshold:
            return "violation", (f"started inside the certified ball ({where}) and did not "
                                 f"converge ({reason}) although the proven bound at T = "
                                 f"{t[-1]:.4g} is {bound[-1]:.3g} <= the threshold "
                                 f"{threshold:.3g}")
        return "unsettled", (f"certified start ({where}) not converged by T = {t[-1]:.4g} "
                             f"({reason}); the proof allows it: its bound at T is "
                             f"{bound[-1]:.3g} > the threshold {threshold:.3g}")
    return "consistent", ""


def model_runtime(spec: dict[str, Any], job: dict[str, Any]) -> Any:
    """The model's formation, simulator and certificate, built once per process and kept.

    Parameters
    ----------
    spec : dict
        The spec as plain data.
    job : dict
        A batch's plain data (its ``runtime_key`` names the model).

    Returns
    -------
    object
        The runtime (``formation``, ``sim``, ``cert``).
    """
    return _runtime(spec, job)


def simulate_sample(rt: Any, job: dict[str, Any], index: int) -> tuple[dict[str, Any], Any]:
    """Simulate one sample: its record and its trajectory (None when none was recovered).

    Parameters
    ----------
    rt : object
        The runtime of the sample's model (:func:`model_runtime`).
    job : dict
        The batch's plain data.
    index : int
        The sample's index at its level.

    Returns
    -------
    record : dict
        The record (:data:`~bearingcert.campaigns.store.RECORD_FIELDS`).
    trajectory : Trajectory or None
    """
    f = rt.formation
    level, model = job["level"], job["model"]
    nl = f.n_leaders
    x0f = sample_start(f.targets, nl, level["radius"], job["sampling"], job["seed"],
                       level["radius_index"], index)
    x_full = f.targets.copy()
    x_full[nl:] = x0f
    e0 = float(np.linalg.norm(x0f - f.targets[nl:]))
    traj, failure, run = None, None, None
    lvl = rt.level
    seed_n = None if lvl is None else noise_seed(job["seed"], level["radius_index"], index)
    cpu = time.thread_time()
    try:
        if lvl is None:
            built = rt.sim.build_time_s
            try:
                traj = rt.sim.run(x0f, gains=rt.gains, dynamics_of=rt.dynamics_of)
            finally:  # integrators built and code compiled during the run
                _BUILDS["seconds"] += rt.sim.build_time_s - built
        else:
            run = rt.sampled.run(x0f, implementation=lvl.implementation(seed_n))
            traj = run.trajectory
    except IntegrationError as err:
        traj, failure = err.partial, str(err.reason)
        if err.time is not None and "t = " not in failure:
            failure += f" (at t = {err.time:.6g})"
    except ArgumentError as err:
        failure = f"the start was refused: {err}"
    except Exception as err:  # noqa: BLE001 - a sample is recorded, never a crash
        failure = f"{type(err).__name__}: {' '.join(str(err).split())[:300]}"
    rt.run_cpu_s += time.thread_time() - cpu
    inaccurate = getattr(getattr(traj, "stats", None), "accuracy_warning", "")
    if failure is None and inaccurate:
        failure = f"{NOT_ACCURATE}: {inaccurate}"
    m = _metrics(rt, traj)
    outcome, reason = _classify(rt, e0, m, failure)
    cert = rt.cert
    certified = start_certified(cert, f, x_full, e0)
    if lvl is not None:
        check, note = NOT_APPLICABLE, SAMPLED_NOTE
    elif certified:
        check, note = _proof_check(rt, e0, outcome, reason, m, failure)
    else:
        check, note = "not-certified", ""
    ultimate = None
    if m["t"] is not None:
        with np.errstate(invalid="ignore"):
            ultimate = finite_or_none(ultimate_error(m["t"], m["e"], rt.settings.horizon)[0])
    record = {
        "id": f"L{level['index']}-{index}", "level": int(level["index"]), "index": int(index),
        "model": int(model["index"]), "seed": int(job["seed"]),
        "e0": e0, "sampling": job["sampling"],
        "x0": [float(v) for v in x0f.ravel()],
        "outcome": outcome, "reason": reason, "certified": bool(certified),
        "inside_paper": bool(e0 < cert.radius_paper),
        "inside_sharpened": bool(e0 < cert.radius_sharpened),
        "proof_check": check, "proof_note": note,
        "final_error": m["final_error"], "ultimate_error": ultimate,
        "peak_error": m["peak_error"],
        "settling_time": m["settling_time"], "min_pair_distance": m["min_pair_distance"],
        "closest_pair": m["closest_pair"], "min_edge_length": m["min_edge_length"],
        "peak_control": m["peak_control"], "psi_ratio": m["psi_ratio"],
        "bound_respected": m["bound_respected"],
        "steps": int(m["steps"]),
        "t_end": float(m["t_end"]),
    }
    sample = {"level": lvl, "run": run, "noise_seed": seed_n}
    for axis in AXES:
        record.update(axis.record(job, sample))
    return {k: record[k] for k in record_fields()}, traj
