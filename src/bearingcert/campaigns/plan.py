"""A campaign's plan: its models, levels, radii and batches, as plain data.

:func:`plan_campaign` turns a formation and the options into plain
data: the *models* (every parameter point x speed factor x gain point, in
that nesting), the *implementation levels* (the sampled-data controllers of
the ``implementation`` axis, :mod:`bearingcert.campaigns.implemented`;
none without it), the radii, the *levels* (a model at one value of every
level axis: one implementation level, one radius; ``samples`` starts each;
:class:`Level` holds one value per level axis as :class:`ModelPoint` does per
model axis) and the *batches*
(consecutive samples of one level, ``batch_size`` at most). It also
decides, once, what the proof covers at every model
(:mod:`bearingcert.campaigns.certified`). The plan's ``config_hash``
(SHA-256 of the spec, the options, the simulation settings, the radii, the
models and the implementation levels) names the campaign on disk.
The worker (:mod:`~bearingcert.campaigns.worker`) runs its batches, the store
(:mod:`~bearingcert.campaigns.store`) keeps them, :mod:`~bearingcert.campaigns.execution`
schedules them.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any


from bearingcert.campaigns.axes import (
    AXES,
    IMPLEMENTATION,
    LEVEL_AXES,
    MODEL_AXES,
    RADII,
    parameter_ranges,
)
from bearingcert.campaigns.certified import (
    LevelCertificate,
    ModelProof,
    level_certificate,
    prove_model,
)
from bearingcert.campaigns.implemented import ImplementationLevel
from bearingcert.campaigns.sampling import samples_per_radius  # noqa: F401 (re-export)
from bearingcert.dynamics.laws import get_law
from bearingcert.errors import ArgumentError
from bearingcert.gains.apriori import ball_edge_data
from bearingcert.proofs.pattern import pattern_data
from bearingcert.jsonutil import dumps
from bearingcert.simulation.settings import SimulationSettings, resolve_settings
from bearingcert.model.formation import Formation
from bearingcert.model.loader import formation_from_dict
from bearingcert.model.spec import CampaignSpec

__all__ = [
    "PLAN_FORMAT",
    "PLAN_FILE",
    "ModelPoint",
    "Level",
    "Batch",
    "CampaignPlan",
    "plan_campaign",
    "samples_per_radius",
    "level_formation",
]

#: Format tag of ``campaign-plan.json``.
PLAN_FORMAT = "bearingcert-campaign-plan-3"
#: The plan's file name in a campaign's directory.
PLAN_FILE = "campaign-plan.json"


class _AxisValues:
    """What :class:`ModelPoint` and :class:`Level` share: one value per axis of their kind
    (``_axes``, a live view of the registry), each axis's fields read as attributes."""

    _axes: Sequence[Any] = ()

    def __getattr__(self, name: str) -> Any:
        # An axis's field (the object's own attributes are found before this is asked).
        values = self.__dict__.get("values", {})
        if not name.startswith("_"):
            for axis in self._axes:
                if name in axis.fields and axis.name in values:
                    return values[axis.name][name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def value(self, axis: Any) -> dict[str, Any]:
        """One axis's value.

        Parameters
        ----------
        axis : Axis
            The axis.

        Returns
        -------
        dict
            Its fields.
        """
        return self.values[axis.name]  # type: ignore[attr-defined]

    def _fields_data(self, axes: Sequence[Any]) -> dict[str, Any]:
        return {k: v for axis in axes for k, v in axis.to_data(self.value(axis)).items()}


@dataclass(frozen=True)
class ModelPoint(_AxisValues):
    """One point of the non-radius sweep: one value of every model axis.

    Each model axis's fields read as attributes (``point.a``, ``point.b`` of the gains,
    ``point.speed``, ``point.parameters`` ...; :data:`~bearingcert.campaigns.axes.MODEL_AXES`).

    Attributes
    ----------
    index : int
        Its index in the plan.
    values : dict of str to dict
        Per model axis (by name), its value: its
        :attr:`~bearingcert.campaigns.axes.base.Axis.fields` (``{"a": 20.0, "b": 2.0}``).
    """

    index: int
    values: dict[str, dict[str, Any]] = field(default_factory=dict)
    _axes = MODEL_AXES

    def fields_data(self) -> dict[str, Any]:
        """Every model axis's fields as plain data, in the axes' order (:meth:`to_dict`
        without ``index``).

        Returns
        -------
        dict
        """
        return self._fields_data(MODEL_AXES)

    def to_dict(self) -> dict[str, Any]:
        """Return the point as plain data: ``index``, then each model axis's fields
        (:meth:`~bearingcert.campaigns.axes.base.Axis.to_data`; ``campaign-plan.json``).

        Returns
        -------
        dict
        """
        return {"index": self.index, **self.fields_data()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelPoint:
        """Rebuild a point from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            The plain data.

        Returns
        -------
        ModelPoint
        """
        return cls(int(data["index"]), {axis.name: axis.from_data(data) for axis in MODEL_AXES})

    def proof_key(self) -> str:
        """The values of the axes that change the start-independent proof, as a key: the
        models that share it share their proof
        (:attr:`~bearingcert.campaigns.axes.base.Axis.affects_proof`).

        Returns
        -------
        str
        """
        return dumps([v for axis in MODEL_AXES if axis.affects_proof
                      for v in axis.to_data(self.value(axis)).values()], indent=None)


@dataclass(frozen=True)
class Level(_AxisValues):
    """One model at one value of every level axis (a radius, an implementation level ...): the
    unit of the statistics.

    Each level axis's fields read as attributes (``level.radius_index``, ``level.radius`` of
    the radii, ``level.implementation`` of the implementation levels, None: the continuous
    law; :data:`~bearingcert.campaigns.axes.LEVEL_AXES`).

    Attributes
    ----------
    index : int
        Its index in the plan.
    model : int
        The model's index.
    samples : int
        Starts drawn.
    values : dict of str to dict
        Per level axis (by name), its value: its
        :attr:`~bearingcert.campaigns.axes.base.Axis.fields` (``{"radius_index": 0,
        "radius": 0.5}``).
    """

    index: int
    model: int
    samples: int
    values: dict[str, dict[str, Any]] = field(default_factory=dict)
    _axes = LEVEL_AXES

    def fields_data(self, slot: str | None = None) -> dict[str, Any]:
        """The level axes' fields as plain data, in the axes' order.

        Parameters
        ----------
        slot : str, optional
            Only the axes of this :attr:`~bearingcert.campaigns.axes.base.Axis.level_slot`
            (``start`` or ``end``); default every axis.

        Returns
        -------
        dict
        """
        return self._fields_data([a for a in LEVEL_AXES if slot in (None, a.level_slot)])

    def to_dict(self) -> dict[str, Any]:
        """Return the level as plain data: ``index``, ``model``, the ``start`` axes' fields,
        ``samples``, the other axes' fields (``campaign-plan.json``, every batch's task).

        Returns
        -------
        dict
        """
        return {"index": self.index, "model": self.model, **self.fields_data("start"),
                "samples": self.samples, **self.fields_data("end")}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Level:
        """Rebuild a level from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            The plain data.

        Returns
        -------
        Level
        """
        return cls(int(data["index"]), int(data["model"]), int(data["samples"]),
                   {axis.name: axis.from_data(data) for axis in LEVEL_AXES})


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
        key = f"{self.config_hash}:{model.index}"
        job = {"batch": batch.index, "level": level.to_dict(), "model": model.to_dict()}
        for axis in AXES:
            extra, suffix = axis.job_fields(self, level)
            job.update(extra)
            key += suffix
        job.update({"start": batch.start, "stop": batch.stop, "seed": self.options.seed,
                    "sampling": self.options.sampling, "settings": self.settings.model_dump(),
                    "cert": self.certificates[level.model].to_dict(), "source": self.source,
                    "runtime_key": key})
        return job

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
            models=tuple(ModelPoint.from_dict(m) for m in data["models"]),
            model_proofs=tuple(ModelProof(**p) for p in data["model_proofs"]),
            certificates=tuple(LevelCertificate.from_dict(c) for c in data["certificates"]),
            nominal=LevelCertificate.from_dict(data["nominal"]),
            levels=tuple(Level.from_dict(lv) for lv in data["levels"]),
            batches=tuple(Batch(*b) for b in data["batches"]),
            parameter_names=tuple(data["parameter_names"]), config_hash=data["config_hash"],
            implementations=tuple(ImplementationLevel(**lv)
                                  for lv in data.get("implementations", ())))


def level_formation(spec: dict[str, Any], model: dict[str, Any], settings: dict[str, Any],
                    source: str = "<campaign>") -> Formation:
    """The formation of one model: the spec with its gains, leader speed and parameters set
    (each model axis's :meth:`~bearingcert.campaigns.axes.base.Axis.apply`).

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
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("paper-case2")
    >>> g = level_formation(f.spec.model_dump(), {"a": 3.0, "b": 0.5, "speed": 2.0,
    ...                     "parameters": {}}, f.simulation.model_dump())
    >>> g.gains, g.leader_velocity[0]
    ((3.0, 0.5), 1/5)
    """
    data = copy.deepcopy(spec)
    for axis in MODEL_AXES:
        axis.apply(data, model)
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
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.model.spec import CampaignSpec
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
    # the product of the model axes, the first one varying fastest
    axes = tuple(reversed(MODEL_AXES))
    values = [axis.model_values(formation, options) for axis in axes]
    models = [ModelPoint(k, {axis.name: copy.deepcopy(part) for axis, part
                             in reversed(list(zip(axes, combo)))})
              for k, combo in enumerate(itertools.product(*values))]
    data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                          targets_exact=formation.targets_exact)
    # the sliding patterns depend on the targets and the graph only: one search per campaign
    patterns = (pattern_data(formation, lambda_lower) if law.pattern_certifiable
                and not formation.moving_leaders else None)
    proofs_by_key: dict[str, ModelProof] = {}
    proofs, certs = [], []
    eps = settings.regularization

    def certify_model(m: ModelPoint) -> tuple[ModelProof, LevelCertificate]:
        key = m.proof_key()
        f_m = level_formation(spec, m.to_dict(), sdict, formation.source)
        if key not in proofs_by_key:
            proofs_by_key[key] = prove_model(f_m, lambda_lower, law, eps)
        proof = proofs_by_key[key]
        return proof, level_certificate(f_m, lambda_lower, law, proof, data, patterns)

    for m in models:
        proof, cert = certify_model(m)
        proofs.append(proof)
        certs.append(cert)
    nominal_point = ModelPoint(-1, {axis.name: axis.nominal(formation) for axis in MODEL_AXES})
    same = [k for k, m in enumerate(models) if m.values == nominal_point.values]
    nominal = certs[same[0]] if same else certify_model(nominal_point)[1]

    if nominal.holds:
        reference, kind = nominal.limit, "the compensation-free certified radius (proof)"
    elif max(nominal.radius_paper, nominal.radius_sharpened) > 0:
        reference = max(nominal.radius_paper, nominal.radius_sharpened)
        kind = "the largest paper-style certified radius (conditional on no sliding)"
    else:
        reference, kind = nominal.radius, "the invariant ball's geometric limit r_sigma"
    # every level axis's levels in the plan, and a model's cells: their product, the first
    # level axis varying fastest, each axis taking its share of the samples
    axis_levels = {axis.name: axis.plan_levels(formation, options, settings, reference)
                   for axis in LEVEL_AXES}
    level_axes = tuple(reversed(LEVEL_AXES))
    values = [axis.level_values(options, axis_levels[axis.name]) for axis in level_axes]
    cells: list[tuple[int, dict[str, dict[str, Any]]]] = []
    for combo in itertools.product(*(list(enumerate(v)) for v in values)):
        per = options.samples
        for axis, (k, _), vals in zip(level_axes, combo, values):
            per = axis.share(per, k, len(vals))
        cells.append((per, {axis.name: value for axis, (_, value) in zip(level_axes, combo)}))
    radii, impls = axis_levels[RADII.name], axis_levels[IMPLEMENTATION.name]
    levels: list[Level] = []
    batches: list[Batch] = []
    for m in models:
        for per, cell in cells:
            lv = Level(len(levels), m.index, per, copy.deepcopy(cell))
            levels.append(lv)
            for start in range(0, per, options.batch_size):
                batches.append(Batch(len(batches), lv.index, start,
                                     min(per, start + options.batch_size)))
    # the radii and the models first (the order of the first plans), then every level axis's
    # part
    config = {"format": PLAN_FORMAT, "spec": spec, "options": options.model_dump(),
              "settings": sdict, "radii": list(radii), "models": [m.to_dict() for m in models]}
    for axis in LEVEL_AXES:
        config.update(axis.hash_part(axis_levels[axis.name]))
    config["lambda_lower"] = lambda_lower
    return CampaignPlan(
        name=formation.name, source=formation.source, sha256=formation.sha256, spec=spec,
        options=options, settings=settings, law=law.name, lambda_lower=lambda_lower,
        lambda_method=lambda_method, radii=radii, reference_radius=float(reference),
        reference_kind=kind, models=tuple(models), model_proofs=tuple(proofs),
        certificates=tuple(certs), nominal=nominal, levels=tuple(levels),
        batches=tuple(batches), parameter_names=tuple(parameter_ranges(formation)),
        config_hash=_hash(config),
        implementations=impls)
