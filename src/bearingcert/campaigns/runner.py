"""A campaign's plan, its batches, the worker that runs them and their execution.

**Plan.** :func:`plan_campaign` turns a formation and the options into plain
data: the *models* (every parameter point x speed factor x gain point, in
that nesting), the *implementation levels* (the sampled-data controllers of
the ``implementation`` axis, :mod:`bearingcert.campaigns.implemented`;
none without it), the radii, the *levels* (a model at one implementation
level at one radius; ``samples`` starts each) and the *batches*
(consecutive samples of one level, ``batch_size`` at most). It also
decides, once, what the proof covers at every model
(:mod:`bearingcert.campaigns.certified`). The plan's ``config_hash``
(SHA-256 of the spec, the options, the simulation settings, the radii, the
models and the implementation levels) names the campaign on disk.

**Worker.** A batch is shipped as plain data — the spec as a dict, the
model, the settings, the level's certificate, the seed and the sample
indices — to :func:`run_batch`. A worker process builds the model's
formation and its :class:`~bearingcert.simulation.Simulator` (the CasADi
closed loop) once and keeps it for every later batch of that model
(:func:`runtime_cache_info`); each sample is one ``Simulator.run(x0)``. At
an implementation level the worker builds a
:class:`~bearingcert.implementation.SampledSimulator` instead, once per
model and level, and each sample is one ``SampledSimulator.run(x0,
implementation=...)`` with the sample's noise seed
(:func:`bearingcert.campaigns.sampling.noise_seed`).
Every sample is a record (:data:`RECORD_FIELDS`): an integration that fails,
a start that is refused, any exception, is recorded with its reason and
never stops the campaign.

**Execution.** :func:`execute` runs the missing batches in-process
(``scheduler="none"``), on a Dask ``LocalCluster`` of single-threaded
processes sized to the machine (``"local"``, the default: CasADi's symbolic
construction is not thread-safe) or on a running Dask scheduler (its
address). Each batch's records are written atomically to
``samples/batch-NNNNNN.parquet`` as soon as it finishes; a campaign that is
killed resumes with the same plan and computes only the batches without a
file. Results depend only on the plan: a sample's start comes from the seed
and its (radius, index) (:mod:`bearingcert.campaigns.sampling`), so neither
the batching, the number of workers nor the completion order changes them
(wall times excepted). Dask reruns a batch whose worker died
(:data:`RETRIES`).

Outcomes (``||e||`` the stacked error, ``e0 = ||e(0)||``, on the output grid):

* ``collision``: the integrator stopped at a collision of neighbours, or two
  robots of *any* pair came within the collision distance
  (:func:`bearingcert.rigidity.graph.collision_distance`);
* ``diverged``: the state became NaN, or ``max ||e|| > DIVERGENCE_FACTOR max(e0, 1)``;
* ``inconclusive``: any other integration failure (too much work ...), a
  refused start, or an error that grew over the second half of the run
  without diverging (horizon too short); the reason says which;
* ``converged``: ``||e(T)|| <= CONVERGENCE_RTOL e0`` (the ``certify`` motion check);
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

import copy
import hashlib
import math
import os
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bearingcert.campaigns.certified import (
    LevelCertificate,
    ModelProof,
    level_certificate,
    proven_envelope,
    prove_model,
    start_certified,
)
from bearingcert.campaigns.implemented import (
    NOT_APPLICABLE,
    SAMPLED_NOTE,
    ImplementationLevel,
    implementation_levels,
)
from bearingcert.campaigns.sampling import (
    default_radii,
    gain_points,
    noise_seed,
    parameter_points,
    sample_start,
)
from bearingcert.checks.trajectory import SETTLING_FRACTION, PsiEvaluator
from bearingcert.dynamics.laws import get_law
from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.fileio import atomic_write
from bearingcert.gains.apriori import ball_edge_data
from bearingcert.proofs.pattern import pattern_data
from bearingcert.implementation.compare import ultimate_error
from bearingcert.jsonutil import dumps
from bearingcert.rigidity.graph import collision_distance
from bearingcert.simulation.integrate import Simulator
from bearingcert.simulation.settings import SimulationSettings, resolve_settings
from bearingcert.symbolic.backends import NUMPY_OPS, compile_expression
from bearingcert.spec.expressions import TIME
from bearingcert.spec.formation import Formation
from bearingcert.spec.loader import formation_from_dict
from bearingcert.spec.model import CampaignSpec
from bearingcert.tolerances import (
    CONVERGENCE_RTOL,
    CORROBORATION_MAX_RTOL,
    DIVERGENCE_FACTOR,
    ENVELOPE_SAFETY,
    PSI_BOUND_RTOL,
)

__all__ = [
    "PLAN_FORMAT",
    "PLAN_FILE",
    "SAMPLES_DIR",
    "RETRIES",
    "RECORD_FIELDS",
    "IMPLEMENTATION_RECORD_FIELDS",
    "ModelPoint",
    "Level",
    "Batch",
    "CampaignPlan",
    "plan_campaign",
    "level_formation",
    "run_batch",
    "simulate_sample",
    "model_runtime",
    "runtime_cache_info",
    "batch_path",
    "write_batch",
    "read_batch",
    "ExecutionReport",
    "execute",
    "default_workers",
    "local_cluster",
]

#: Format tag of ``campaign-plan.json``.
PLAN_FORMAT = "bearingcert-campaign-plan-2"
#: The plan's file name in a campaign's directory.
PLAN_FILE = "campaign-plan.json"
#: The raw samples' directory (one Parquet file per batch).
SAMPLES_DIR = "samples"
#: Dask retries of a batch whose task failed (a worker that dies has its tasks rerun by
#: the scheduler as well, up to its ``allowed-failures``).
RETRIES = 3
#: Models whose simulator a worker keeps (least recently used dropped first).
_RUNTIME_CACHE_SIZE = 16

#: Every field of a sample record, in order (``parameters`` is stored as one
#: ``param_<name>`` column per parameter).
RECORD_FIELDS: tuple[str, ...] = (
    "id", "level", "index", "model", "seed", "radius_index", "radius", "e0", "sampling",
    "a", "b", "speed", "parameters", "implementation", "period", "noise", "bias", "delay",
    "saturation", "noise_seed", "x0",
    "outcome", "reason", "certified", "inside_paper", "inside_sharpened", "proof_check",
    "proof_note", "final_error", "ultimate_error", "peak_error", "settling_time",
    "min_pair_distance", "closest_pair", "min_edge_length", "peak_control", "psi_ratio",
    "bound_respected", "saturation_duty_cycle", "rk4_stable", "intersample_excess",
    "steps", "t_end", "wall_time_s",
)
#: The record fields of a sampled-data level (null for the continuous law's samples).
IMPLEMENTATION_RECORD_FIELDS: tuple[str, ...] = (
    "implementation", "period", "noise", "bias", "delay", "saturation", "noise_seed",
    "saturation_duty_cycle", "rk4_stable", "intersample_excess",
)


@dataclass(frozen=True)
class ModelPoint:
    """One point of the non-radius sweep: gains, speed factor, dynamics parameters.

    Attributes
    ----------
    index : int
        Its index in the plan.
    a, b : float
        The gains.
    speed : float
        The factor on the leaders' velocity.
    parameters : dict of str to float
        The dynamics parameters' values.
    """

    index: int
    a: float
    b: float
    speed: float
    parameters: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the point as plain data.

        Returns
        -------
        dict
        """
        return {"index": self.index, "a": self.a, "b": self.b, "speed": self.speed,
                "parameters": dict(self.parameters)}


@dataclass(frozen=True)
class Level:
    """One radius at one model (and implementation level): the unit of the statistics.

    Attributes
    ----------
    index : int
        Its index in the plan.
    model : int
        The model's index.
    radius_index : int
        The radius's index.
    radius : float
        The radius ``||e(0)||`` (sphere) or its bound (ball).
    samples : int
        Starts drawn.
    implementation : int or None
        The implementation level's index (sampled-data runs); None: the continuous law.
    """

    index: int
    model: int
    radius_index: int
    radius: float
    samples: int
    implementation: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the level as plain data.

        Returns
        -------
        dict
        """
        return {"index": self.index, "model": self.model, "radius_index": self.radius_index,
                "radius": self.radius, "samples": self.samples,
                "implementation": self.implementation}


@dataclass(frozen=True)
class Batch:
    """Consecutive samples ``start .. stop-1`` of one level: one task, one file.

    Attributes
    ----------
    index : int
        Its index in the plan (the file's number).
    level : int
        The level.
    start, stop : int
        The sample indices.
    """

    index: int
    level: int
    start: int
    stop: int


@dataclass(frozen=True)
class CampaignPlan:
    """Everything a campaign computes, decided before the first simulation.

    Attributes
    ----------
    name : str
        The formation's name.
    source : str
        Where the spec came from.
    sha256 : str
        The spec's hash.
    spec : dict
        The spec as plain data (``FormationSpec.model_dump()``).
    options : CampaignSpec
        The resolved options.
    settings : SimulationSettings
        The simulation settings of every sample.
    law : str
        The control law simulated.
    lambda_lower : float or None
        The proven lower bound of ``lambda_min(B_ff)`` (None: none).
    lambda_method : str
        How it was obtained.
    radii : tuple of float
        The radii.
    reference_radius : float
        The radius the automatic radii are scaled to.
    reference_kind : str
        What it is (certified ball, paper-style radius, geometric limit).
    models : tuple of ModelPoint
        The gain / speed / parameter points.
    model_proofs : tuple of ModelProof
        The start-independent parts of the proof, per model.
    certificates : tuple of LevelCertificate
        What the proof covers, per model.
    nominal : LevelCertificate
        The certificate at the spec's gains, speed 1 and nominal parameters.
    levels : tuple of Level
        Model x implementation level x radius.
    batches : tuple of Batch
        The tasks.
    parameter_names : tuple of str
        The declared dynamics parameters.
    config_hash : str
        SHA-256 of what determines the results.
    implementations : tuple of ImplementationLevel
        The sampled-data controllers of the implementation axis (empty without one).
    """

    name: str
    source: str
    sha256: str
    spec: dict[str, Any]
    options: CampaignSpec
    settings: SimulationSettings
    law: str
    lambda_lower: float | None
    lambda_method: str
    radii: tuple[float, ...]
    reference_radius: float
    reference_kind: str
    models: tuple[ModelPoint, ...]
    model_proofs: tuple[ModelProof, ...]
    certificates: tuple[LevelCertificate, ...]
    nominal: LevelCertificate
    levels: tuple[Level, ...]
    batches: tuple[Batch, ...]
    parameter_names: tuple[str, ...]
    config_hash: str
    implementations: tuple[ImplementationLevel, ...] = ()

    @property
    def n_samples(self) -> int:
        """Total number of samples."""
        return sum(lv.samples for lv in self.levels)

    @property
    def moving_leaders(self) -> bool:
        """True when the leaders move."""
        return self.spec.get("leaders", {}).get("velocity") is not None

    def job(self, batch: Batch) -> dict[str, Any]:
        """The plain data of one batch's task (the spec is shipped separately, once).

        Parameters
        ----------
        batch : Batch
            The batch.

        Returns
        -------
        dict
        """
        level = self.levels[batch.level]
        model = self.models[level.model]
        impl = None if level.implementation is None else \
            self.implementations[level.implementation].to_dict()
        key = f"{self.config_hash}:{model.index}" + (
            "" if impl is None else f":sampled-{impl['index']}")
        return {"batch": batch.index, "level": level.to_dict(), "model": model.to_dict(),
                "implementation": impl,
                "start": batch.start, "stop": batch.stop, "seed": self.options.seed,
                "sampling": self.options.sampling, "settings": self.settings.model_dump(),
                "cert": self.certificates[level.model].to_dict(), "source": self.source,
                "runtime_key": key}

    def to_dict(self) -> dict[str, Any]:
        """Return the plan as plain data (``campaign-plan.json``).

        Returns
        -------
        dict
        """
        return {"format": PLAN_FORMAT, "config_hash": self.config_hash, "name": self.name,
                "source": self.source, "sha256": self.sha256, "spec": self.spec,
                "options": self.options.model_dump(), "settings": self.settings.model_dump(),
                "law": self.law, "lambda_lower": self.lambda_lower,
                "lambda_method": self.lambda_method, "radii": list(self.radii),
                "reference_radius": self.reference_radius, "reference_kind": self.reference_kind,
                "models": [m.to_dict() for m in self.models],
                "model_proofs": [p.to_dict() for p in self.model_proofs],
                "certificates": [c.to_dict() for c in self.certificates],
                "nominal": self.nominal.to_dict(),
                "levels": [lv.to_dict() for lv in self.levels],
                "batches": [[b.index, b.level, b.start, b.stop] for b in self.batches],
                "parameter_names": list(self.parameter_names),
                "implementations": [lv.to_dict() for lv in self.implementations]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CampaignPlan:
        """Rebuild a plan from :meth:`to_dict`'s data (a campaign's ``campaign-plan.json``).

        Parameters
        ----------
        data : dict
            The plain data.

        Returns
        -------
        CampaignPlan

        Raises
        ------
        ArgumentError
            When the data are not a campaign plan of this format.
        """
        if not isinstance(data, dict) or data.get("format") != PLAN_FORMAT:
            raise ArgumentError(f"not a campaign plan of format {PLAN_FORMAT!r}")
        return cls(
            name=data["name"], source=data["source"], sha256=data["sha256"], spec=data["spec"],
            options=CampaignSpec.model_validate(data["options"]),
            settings=SimulationSettings.model_validate(data["settings"]), law=data["law"],
            lambda_lower=data["lambda_lower"], lambda_method=data["lambda_method"],
            radii=tuple(data["radii"]), reference_radius=data["reference_radius"],
            reference_kind=data["reference_kind"],
            models=tuple(ModelPoint(**m) for m in data["models"]),
            model_proofs=tuple(ModelProof(**p) for p in data["model_proofs"]),
            certificates=tuple(LevelCertificate.from_dict(c) for c in data["certificates"]),
            nominal=LevelCertificate.from_dict(data["nominal"]),
            levels=tuple(Level(**lv) for lv in data["levels"]),
            batches=tuple(Batch(*b) for b in data["batches"]),
            parameter_names=tuple(data["parameter_names"]), config_hash=data["config_hash"],
            implementations=tuple(ImplementationLevel(**lv)
                                  for lv in data.get("implementations", ())))


def level_formation(spec: dict[str, Any], model: dict[str, Any], settings: dict[str, Any],
                    source: str = "<campaign>") -> Formation:
    """The formation of one model: the spec with its gains, leader speed and parameters set.

    The spec's ``simulation`` section becomes the campaign's settings and its
    ``campaign`` section is dropped, so the formation's own spec is a replay
    spec for ``bearingcert simulate``.

    Parameters
    ----------
    spec : dict
        The spec as plain data.
    model : dict
        :meth:`ModelPoint.to_dict`'s data (``a``, ``b``, ``speed``, ``parameters``).
    settings : dict
        The simulation settings as plain data.
    source : str
        The spec's source (error messages).

    Returns
    -------
    Formation

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> f = load_formation("paper-case2")
    >>> g = level_formation(f.spec.model_dump(), {"a": 3.0, "b": 0.5, "speed": 2.0,
    ...                     "parameters": {}}, f.simulation.model_dump())
    >>> g.gains, g.leader_velocity[0]
    ((3.0, 0.5), 1/5)
    """
    data = copy.deepcopy(spec)
    data["gains"] = {"a": float(model["a"]), "b": float(model["b"])}
    speed = float(model.get("speed", 1.0))
    velocity = (data.get("leaders") or {}).get("velocity")
    if velocity is not None and speed != 1.0:
        data["leaders"] = {**data["leaders"],
                           "velocity": [f"({v})*({speed!r})" for v in velocity]}
    params = model.get("parameters") or {}
    if params:
        declared = data.get("parameters") or {}
        data["parameters"] = {k: {"range": list(declared[k]["range"]), "value": float(v)}
                              for k, v in params.items()}
    data["simulation"] = dict(settings)
    data["campaign"] = None
    return formation_from_dict(data, source)


def _hash(obj: Any) -> str:
    return hashlib.sha256(dumps(obj, indent=None).encode()).hexdigest()


def plan_campaign(formation: Formation, options: CampaignSpec,
                  lambda_lower: float | None = None, lambda_method: str | None = None,
                  ) -> CampaignPlan:
    """Decide the campaign's models, radii, levels, batches and certificates.

    Parameters
    ----------
    formation : Formation
        The formation.
    options : CampaignSpec
        The resolved options (:func:`bearingcert.campaigns.spec.resolve_campaign`).
    lambda_lower : float, optional
        A proven lower bound of ``lambda_min(B_ff)``; default from
        :func:`bearingcert.rigidity.analyze_rigidity`.
    lambda_method : str, optional
        How ``lambda_lower`` was obtained.

    Returns
    -------
    CampaignPlan

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> from bearingcert.spec.model import CampaignSpec
    >>> plan = plan_campaign(load_formation("square"), CampaignSpec(samples=30, levels=3))
    >>> [round(r, 4) for r in plan.radii], plan.n_samples, len(plan.batches)
    ([0.4714, 0.9428, 1.4142], 30, 3)
    """
    settings = resolve_settings(formation, horizon=options.horizon)
    law = get_law(settings.law)
    if lambda_method is None:
        if lambda_lower is None:
            from bearingcert.rigidity import analyze_rigidity

            rig = analyze_rigidity(formation)
            lambda_lower = rig.lambda_min_lower_bound
            lambda_method = "proven lower bound (bearingcert.rigidity.analyze_rigidity)"
        else:
            lambda_method = "given"
    spec = formation.spec.model_dump()
    sdict = settings.model_dump()
    ranges = {k: (float(p.range[0]), float(p.range[1]))
              for k, p in (formation.spec.parameters or {}).items()}
    params = parameter_points(ranges, formation.parameters, options.parameter_sampling,
                              options.parameter_points, options.seed)
    gains = gain_points(None if options.gains is None else options.gains.model_dump(),
                        options.seed, formation.gains)
    models: list[ModelPoint] = []
    for par in params:
        for speed in options.speed_factors:
            for a, b in gains:
                models.append(ModelPoint(len(models), float(a), float(b), float(speed), dict(par)))
    data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                          targets_exact=formation.targets_exact)
    # the sliding patterns depend on the targets and the graph only: one search per campaign
    patterns = (pattern_data(formation, lambda_lower) if law.pattern_certifiable
                and not formation.moving_leaders else None)
    proofs_by_key: dict[str, ModelProof] = {}
    proofs, certs = [], []
    eps = settings.regularization

    def certify_model(m: ModelPoint) -> tuple[ModelProof, LevelCertificate]:
        key = dumps([m.speed, m.parameters], indent=None)
        f_m = level_formation(spec, m.to_dict(), sdict, formation.source)
        if key not in proofs_by_key:
            proofs_by_key[key] = prove_model(f_m, lambda_lower, law, eps)
        proof = proofs_by_key[key]
        return proof, level_certificate(f_m, lambda_lower, law, proof, data, patterns)

    for m in models:
        proof, cert = certify_model(m)
        proofs.append(proof)
        certs.append(cert)
    nominal_point = ModelPoint(-1, *formation.gains, 1.0, dict(formation.parameters))
    same = [k for k, m in enumerate(models) if (m.a, m.b, m.speed, m.parameters)
            == (nominal_point.a, nominal_point.b, 1.0, nominal_point.parameters)]
    nominal = certs[same[0]] if same else certify_model(nominal_point)[1]

    if nominal.holds:
        reference, kind = nominal.limit, "the compensation-free certified radius (proof)"
    elif max(nominal.radius_paper, nominal.radius_sharpened) > 0:
        reference = max(nominal.radius_paper, nominal.radius_sharpened)
        kind = "the largest paper-style certified radius (conditional on no sliding)"
    else:
        reference, kind = nominal.radius, "the invariant ball's geometric limit r_sigma"
    if options.radii is not None:
        radii = tuple(float(r) for r in options.radii)
    else:
        radii = tuple(default_radii(reference, options.levels, options.max_radius_factor))
    per = math.ceil(options.samples / len(radii))
    impls = implementation_levels(formation, options, settings)
    levels: list[Level] = []
    batches: list[Batch] = []
    for m in models:
        with_continuous = not impls or bool(options.implementation.continuous)
        for impl in ((None,) if with_continuous else ()) + impls:
            for ri, r in enumerate(radii):
                lv = Level(len(levels), m.index, ri, r, per,
                           None if impl is None else impl.index)
                levels.append(lv)
                for start in range(0, per, options.batch_size):
                    batches.append(Batch(len(batches), lv.index, start,
                                         min(per, start + options.batch_size)))
    config = {"format": PLAN_FORMAT, "spec": spec, "options": options.model_dump(),
              "settings": sdict, "radii": list(radii), "models": [m.to_dict() for m in models],
              "implementations": [lv.to_dict() for lv in impls],
              "lambda_lower": lambda_lower}
    return CampaignPlan(
        name=formation.name, source=formation.source, sha256=formation.sha256, spec=spec,
        options=options, settings=settings, law=law.name, lambda_lower=lambda_lower,
        lambda_method=lambda_method, radii=radii, reference_radius=float(reference),
        reference_kind=kind, models=tuple(models), model_proofs=tuple(proofs),
        certificates=tuple(certs), nominal=nominal, levels=tuple(levels),
        batches=tuple(batches), parameter_names=tuple(ranges), config_hash=_hash(config),
        implementations=impls)


# --------------------------------------------------------------------------- the worker


class _Runtime:
    """A model's formation and simulator (continuous, or sampled-data at an implementation
    level), built once per worker process."""

    def __init__(self, spec: dict[str, Any], job: dict[str, Any]) -> None:
        self.formation = level_formation(spec, job["model"], job["settings"], job["source"])
        impl = job.get("implementation")
        self.level = None if impl is None else ImplementationLevel(**impl)
        if self.level is None:
            self.sim: Any = Simulator(self.formation)
            self.sampled: Any = None
        else:
            from bearingcert.implementation.sampled import SampledSimulator

            self.sim = None
            self.sampled = SampledSimulator(self.formation, self.level.implementation(0))
        self.settings = (self.sim or self.sampled).settings
        self.cert = LevelCertificate.from_dict(job["cert"])
        f = self.formation
        self.collide = collision_distance(f.targets, f.edges)
        self.pairs = np.triu_indices(f.n, 1)
        self._compile()

    def _compile(self) -> None:
        """Compile psi (:class:`bearingcert.checks.trajectory.PsiEvaluator`) and psitilde
        once per model, not per sample."""
        self.psi = PsiEvaluator(self.formation)
        self._bound = compile_expression(self.formation.bound, (TIME,), NUMPY_OPS)

    def bound(self, t: np.ndarray) -> np.ndarray:
        """``|psitilde(t)|`` on the output grid, shape (T,)."""
        with np.errstate(all="ignore"):
            values = self._bound(t)
        return np.abs(np.broadcast_to(np.asarray(values, dtype=float), t.shape)).copy()

    def psi_ratio(self, t: np.ndarray, x: np.ndarray) -> tuple[float, np.ndarray]:
        """``max ||psi_i(x_i(t), t)|| / psitilde(t)`` over the grid and the followers, and
        ``|psitilde(t)|`` on the grid (shape (T,))."""
        psi = self.psi(t, x)
        bound = self.bound(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(psi == 0.0, 0.0, psi / bound[:, None])
        return (float(ratio.max()) if ratio.size else 0.0), bound


_RUNTIMES: OrderedDict[str, _Runtime] = OrderedDict()
_BUILDS = {"count": 0}


def runtime_cache_info() -> dict[str, int]:
    """How many models this process has built simulators for, and keeps.

    Returns
    -------
    dict
        ``builds`` (simulators built so far in this process) and ``cached``.

    Examples
    --------
    >>> sorted(runtime_cache_info())
    ['builds', 'cached']
    """
    return {"builds": _BUILDS["count"], "cached": len(_RUNTIMES)}


def _runtime(spec: dict[str, Any], job: dict[str, Any]) -> _Runtime:
    key = job["runtime_key"]
    rt = _RUNTIMES.get(key)
    if rt is None:
        rt = _Runtime(spec, job)
        _BUILDS["count"] += 1
        _RUNTIMES[key] = rt
        while len(_RUNTIMES) > _RUNTIME_CACHE_SIZE:
            _RUNTIMES.popitem(last=False)
    else:
        _RUNTIMES.move_to_end(key)
    return rt


def run_batch(job: dict[str, Any], spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Run one batch: every sample ``start .. stop-1`` of its level (the worker's task).

    Parameters
    ----------
    job : dict
        The batch's plain data (:meth:`CampaignPlan.job`).
    spec : dict
        The spec as plain data.

    Returns
    -------
    list of dict
        One record per sample (:data:`RECORD_FIELDS`).
    """
    rt = _runtime(spec, job)
    return [simulate_sample(rt, job, j)[0] for j in range(int(job["start"]), int(job["stop"]))]


def _finite_or_none(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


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
        out["final_error"] = _finite_or_none(e[-1])
        out["peak_error"] = _finite_or_none(np.nanmax(e)) if np.isfinite(e).any() else None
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
            if I.size * t.size <= 2_000_000:
                diff = x[:, I, :] - x[:, J, :]
                d2 = np.einsum("tkp,tkp->tk", diff, diff)
                flat = int(np.nanargmin(d2)) if np.isfinite(d2).any() else 0
                k, q = divmod(flat, I.size)
                dmin = math.sqrt(float(d2[k, q]))
            else:
                dmin, k, q = math.inf, 0, 0
                for kk in range(t.size):
                    dk = np.linalg.norm(x[kk, I, :] - x[kk, J, :], axis=-1)
                    qq = int(np.nanargmin(dk)) if np.isfinite(dk).any() else 0
                    if dk[qq] < dmin:
                        dmin, k, q = float(dk[qq]), kk, qq
            out["min_pair_distance"] = _finite_or_none(dmin)
            out["closest_pair"] = f"{f.ids[int(I[q])]}-{f.ids[int(J[q])]}"
            out["closest_time"] = float(t[k])
        sm = np.asarray(traj.step_min_edge_length, dtype=float)
        out["min_edge_length"] = _finite_or_none(np.nanmin(sm)) if np.isfinite(sm).any() else None
        u = np.asarray(traj.control, dtype=float)[:, f.n_leaders:]
        out["peak_control"] = _finite_or_none(np.nanmax(u)) if np.isfinite(u).any() else None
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
    threshold = CONVERGENCE_RTOL * e0
    if final is not None and final <= threshold:
        return "converged", f"||e(T)|| = {final:.3g} <= {CONVERGENCE_RTOL:g} ||e(0)||"
    if m["bounded"]:
        return "bounded", (f"||e(T)|| = {final:.3g} > {CONVERGENCE_RTOL:g} ||e(0)|| = "
                           f"{threshold:.3g}, not growing over the second half")
    return "inconclusive", ("||e|| grew over the second half of the run without diverging: "
                            "the horizon is too short to tell")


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
        threshold = CONVERGENCE_RTOL * e0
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
    trajectory : Trajectory or None
    """
    clock = time.perf_counter()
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
    try:
        if lvl is None:
            traj = rt.sim.run(x0f)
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
            ultimate = _finite_or_none(ultimate_error(m["t"], m["e"], rt.settings.horizon)[0])
    record = {
        "id": f"L{level['index']}-{index}", "level": int(level["index"]), "index": int(index),
        "model": int(model["index"]), "seed": int(job["seed"]),
        "radius_index": int(level["radius_index"]), "radius": float(level["radius"]),
        "e0": e0, "sampling": job["sampling"], "a": float(model["a"]), "b": float(model["b"]),
        "speed": float(model["speed"]), "parameters": dict(model.get("parameters") or {}),
        "implementation": None if lvl is None else int(lvl.index),
        "period": None if lvl is None else lvl.period,
        "noise": None if lvl is None else lvl.noise, "bias": None if lvl is None else lvl.bias,
        "delay": None if lvl is None else lvl.delay,
        "saturation": None if lvl is None else lvl.saturation, "noise_seed": seed_n,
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
        "saturation_duty_cycle": None if run is None else float(run.saturation_duty_cycle),
        "rk4_stable": None if run is None else run.rk4_stable,
        "intersample_excess": None if run is None else _finite_or_none(run.intersample_excess),
        "steps": int(m["steps"]),
        "t_end": float(m["t_end"]), "wall_time_s": time.perf_counter() - clock,
    }
    return record, traj


# --------------------------------------------------------------------------- storage


def batch_path(campaign_dir: str | os.PathLike[str], index: int) -> Path:
    """The file of one batch's records.

    Parameters
    ----------
    campaign_dir : str or path-like
        The campaign's directory.
    index : int
        The batch.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> batch_path("out/square", 12).as_posix()
    'out/square/samples/batch-000012.parquet'
    """
    return Path(campaign_dir) / SAMPLES_DIR / f"batch-{int(index):06d}.parquet"


def _schema(parameter_names: Sequence[str]) -> Any:
    import pyarrow as pa

    cols = []
    types = {"id": pa.string(), "level": pa.int32(), "index": pa.int32(), "model": pa.int32(),
             "seed": pa.int64(), "radius_index": pa.int32(), "sampling": pa.string(),
             "x0": pa.list_(pa.float64()), "outcome": pa.string(), "reason": pa.string(),
             "certified": pa.bool_(), "inside_paper": pa.bool_(), "inside_sharpened": pa.bool_(),
             "proof_check": pa.string(), "proof_note": pa.string(), "closest_pair": pa.string(),
             "bound_respected": pa.bool_(), "steps": pa.int64(), "implementation": pa.int32(),
             "delay": pa.int32(), "noise_seed": pa.int64(), "rk4_stable": pa.bool_()}
    for name in RECORD_FIELDS:
        if name == "parameters":
            cols.extend(pa.field(f"param_{p}", pa.float64()) for p in parameter_names)
        else:
            cols.append(pa.field(name, types.get(name, pa.float64())))
    return pa.schema(cols)


def write_batch(path: str | os.PathLike[str], records: Sequence[dict[str, Any]],
                parameter_names: Sequence[str], config_hash: str, index: int) -> Path:
    """Write one batch's records atomically as Parquet (the plan's hash in the metadata).

    Parameters
    ----------
    path : str or path-like
        The file (:func:`batch_path`).
    records : sequence of dict
        The records.
    parameter_names : sequence of str
        The dynamics parameters (one column each).
    config_hash : str
        The plan's hash.
    index : int
        The batch.

    Returns
    -------
    pathlib.Path
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = []
    for rec in records:
        row = {k: v for k, v in rec.items() if k != "parameters"}
        for p in parameter_names:
            row[f"param_{p}"] = rec["parameters"].get(p)
        rows.append(row)
    schema = _schema(parameter_names).with_metadata(
        {"bearingcert.campaign": config_hash, "bearingcert.batch": str(int(index))})
    table = pa.Table.from_pylist(rows, schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return atomic_write(path, sink.getvalue().to_pybytes())


def read_batch(path: str | os.PathLike[str], config_hash: str | None = None,
               ) -> list[dict[str, Any]] | None:
    """Read one batch's records; None when the file is missing, unreadable or of another plan.

    Parameters
    ----------
    path : str or path-like
        The file.
    config_hash : str, optional
        The plan's hash the file must carry.

    Returns
    -------
    list of dict or None
    """
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        return None
    try:
        table = pq.read_table(p)
    except Exception:  # noqa: BLE001 - a damaged file is recomputed
        return None
    meta = table.schema.metadata or {}
    if config_hash is not None and meta.get(b"bearingcert.campaign", b"").decode() != config_hash:
        return None
    out = []
    for row in table.to_pylist():
        params = {k[len("param_"):]: row.pop(k) for k in list(row) if k.startswith("param_")}
        rec = {k: row[k] for k in RECORD_FIELDS if k != "parameters" and k in row}
        rec["parameters"] = params
        out.append({k: rec[k] for k in RECORD_FIELDS})
    return out


# --------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class ExecutionReport:
    """What :func:`execute` did.

    Attributes
    ----------
    records : tuple of dict
        Every sample's record, in (level, index) order.
    computed : int
        Batches computed by this call.
    reused : int
        Batches read back from earlier runs (resumed).
    scheduler : str
        ``none``, ``local`` or the scheduler's address.
    workers : int
        Worker processes (1 in-process).
    wall_time_s : float
        Wall time of the execution (cluster start-up included).
    """

    records: tuple[dict[str, Any], ...]
    computed: int
    reused: int
    scheduler: str
    workers: int
    wall_time_s: float


def default_workers() -> int:
    """The number of CPUs this process may use (the local cluster's default size).

    Returns
    -------
    int

    Examples
    --------
    >>> default_workers() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _prepare_dir(plan: CampaignPlan, campaign_dir: Path, fresh: bool) -> set[int]:
    plan_file = campaign_dir / PLAN_FILE
    if fresh:
        for old in sorted((campaign_dir / SAMPLES_DIR).glob("batch-*.parquet")):
            old.unlink()
        if plan_file.exists():
            plan_file.unlink()
    if plan_file.exists():
        import json

        try:
            old_hash = json.loads(plan_file.read_text(encoding="utf-8")).get("config_hash")
        except (OSError, ValueError):
            old_hash = None
        if old_hash != plan.config_hash:
            raise ArgumentError(f"{campaign_dir} holds another campaign (a different spec or "
                                "options): use --fresh (fresh=True) to discard it, or another "
                                "--out directory")
    atomic_write(plan_file, dumps(plan.to_dict()) + "\n")
    done = set()
    for b in plan.batches:
        if read_batch(batch_path(campaign_dir, b.index), plan.config_hash) is not None:
            done.add(b.index)
    return done


def execute(
    plan: CampaignPlan,
    *,
    campaign_dir: str | os.PathLike[str] | None = None,
    scheduler: str = "local",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    fresh: bool = False,
) -> ExecutionReport:
    """Run a plan's missing batches and return every record.

    Parameters
    ----------
    plan : CampaignPlan
        The plan.
    campaign_dir : str or path-like, optional
        Where the batches are streamed (and read back when resuming); None
        keeps everything in memory.
    scheduler : str
        ``"none"`` (in-process), ``"local"`` (a Dask ``LocalCluster`` of
        single-threaded processes) or a Dask scheduler's address.
    workers : int, optional
        Size of the local cluster; default :func:`default_workers`.
    progress : callable, optional
        Called as ``progress(samples_done, samples_total)`` once at the start
        and after every batch; an exception it raises stops the campaign
        (the batches written so far are kept).
    fresh : bool
        Discard an earlier campaign in ``campaign_dir`` instead of resuming it.

    Returns
    -------
    ExecutionReport

    Raises
    ------
    ArgumentError
        When ``campaign_dir`` holds a different campaign (and not ``fresh``),
        or for a bad ``scheduler`` / ``workers``.
    """
    clock = time.perf_counter()
    if workers is not None and int(workers) < 1:
        raise ArgumentError(f"workers must be at least 1, got {workers}")
    cdir = None if campaign_dir is None else Path(campaign_dir)
    done: set[int] = set() if cdir is None else _prepare_dir(plan, cdir, fresh)
    sizes = {b.index: b.stop - b.start for b in plan.batches}
    total = plan.n_samples
    results: dict[int, list[dict[str, Any]]] = {}
    count = {"samples": sum(sizes[i] for i in done)}
    if progress is not None:
        progress(count["samples"], total)

    def finished(index: int, records: list[dict[str, Any]]) -> None:
        if cdir is not None:
            write_batch(batch_path(cdir, index), records, plan.parameter_names,
                        plan.config_hash, index)
        results[index] = records
        count["samples"] += sizes[index]
        if progress is not None:
            progress(count["samples"], total)

    pending = [b for b in plan.batches if b.index not in done]
    name = str(scheduler).strip()
    n_workers = 1
    if pending:
        if name.lower() in ("none", "in-process", "inprocess"):
            name = "none"
            for b in pending:
                finished(b.index, run_batch(plan.job(b), plan.spec))
        else:
            n_workers = _run_dask(plan, pending, name, workers, finished)
    records: list[dict[str, Any]] = []
    for b in plan.batches:
        recs = results.get(b.index)
        if recs is None:
            recs = read_batch(batch_path(cdir, b.index), plan.config_hash) if cdir else None
            if recs is None:  # pragma: no cover - a file removed while running
                raise ArgumentError(f"batch {b.index} is missing from {cdir}")
        records.extend(recs)
    records.sort(key=lambda r: (r["level"], r["index"]))
    return ExecutionReport(records=tuple(records), computed=len(pending), reused=len(done),
                           scheduler=name if pending else "none (all batches on disk)",
                           workers=n_workers, wall_time_s=time.perf_counter() - clock)


def _warm() -> bool:
    """Import the worker's modules (run once on every worker of a fresh cluster)."""
    import bearingcert.campaigns.runner  # noqa: F401
    import bearingcert.simulation.integrate  # noqa: F401

    return True


_TRIM = "MALLOC_TRIM_THRESHOLD_"


def local_cluster(workers: int | None = None) -> Any:
    """A Dask ``LocalCluster`` for campaigns: ``workers`` single-threaded processes.

    Processes with one thread each (CasADi's symbolic construction is not
    thread-safe), no dashboard, and without the ``MALLOC_TRIM_THRESHOLD_=65536``
    that Dask's nannies set for their workers by default: with it, glibc
    returns memory to the system so eagerly that every CasADi integration runs
    about 25 % slower (measured on paper-case1; any explicit value also turns off
    glibc's dynamic mmap threshold), so the workers are spawned with the
    variable unset, even when this process has it. The scheduler's HTTP routes
    listen on a free local port. A real cluster (``scheduler=ADDRESS``) keeps
    its own configuration.

    Parameters
    ----------
    workers : int, optional
        Worker processes; default :func:`default_workers`.

    Returns
    -------
    distributed.LocalCluster
        Started; close it (or use it as a context manager).
    """
    import dask
    from distributed import LocalCluster

    n = int(workers) if workers is not None else default_workers()
    if n < 1:
        raise ArgumentError(f"workers must be at least 1, got {workers}")
    # the workers inherit this process's environment: an earlier Dask cluster in it may
    # have left the variable there (nannies write their pre-spawn environment into it)
    saved = os.environ.pop(_TRIM, None)
    try:
        with dask.config.set({f"distributed.nanny.pre-spawn-environ.{_TRIM}": None}):
            # the scheduler serves its health routes over HTTP even without a dashboard, on
            # port 8787 by default: a free port instead (no "port in use" warning beside
            # another cluster)
            return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                dashboard_address=None,
                                scheduler_kwargs={"dashboard": False,
                                                  "dashboard_address": "127.0.0.1:0"})
    finally:
        if saved is not None:
            os.environ[_TRIM] = saved


def _run_dask(plan: CampaignPlan, pending: Sequence[Batch], scheduler: str,
              workers: int | None, finished: Callable[[int, list[dict[str, Any]]], None]) -> int:
    from distributed import Client, as_completed

    cluster = None
    if scheduler.lower() == "local":
        cluster = local_cluster(workers)
        client = Client(cluster)
    else:
        if workers is not None:
            raise ArgumentError("workers sizes the local cluster only: a running scheduler "
                                f"({scheduler}) has its own workers")
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, ValueError, TimeoutError) as err:
            raise ArgumentError(f"cannot connect to the Dask scheduler {scheduler!r}: "
                                f"{' '.join(str(err).split())[:200]}") from None
    futures: list[Any] = []
    try:
        client.run(_warm)
        n_workers = len(client.scheduler_info().get("workers", {})) or 1
        spec = client.scatter(plan.spec, broadcast=True)
        tag = uuid.uuid4().hex[:8]
        index = {}
        for b in pending:
            fut = client.submit(run_batch, plan.job(b), spec, pure=False, retries=RETRIES,
                                key=f"bearingcert-campaign-{plan.config_hash[:12]}-{tag}-{b.index}")
            index[fut.key] = b.index
            futures.append(fut)
        for fut in as_completed(futures):
            finished(index[fut.key], fut.result())
        return n_workers
    finally:
        if futures:
            client.cancel(futures)
        client.close()
        if cluster is not None:
            cluster.close()
