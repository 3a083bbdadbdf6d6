"""The formation spec as pydantic v2 models (``extra="forbid"`` throughout).

The ``campaign:`` section's keys beyond those of every campaign (:class:`CampaignSpec`) are
the campaign axes' own: each axis declares its :class:`CampaignField` (type, default,
check), registered here (:func:`register_campaign_field`), and the section is validated as
one ``extra="forbid"`` model of them all (:func:`campaign_model`).

These models check types and ranges only; the checks that need the whole
spec (ids, edges, vector lengths, expressions) are in
:mod:`bearingcert.model.formation`, which turns a validated spec into a
:class:`~bearingcert.model.formation.Formation`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    StrictInt,
    StrictStr,
    ValidationError,
    WithJsonSchema,
    create_model,
    field_validator,
    model_serializer,
    model_validator,
)

from bearingcert.dynamics.laws import get_law
from bearingcert.errors import ArgumentError
from bearingcert.symbolic.expressions import PARAMETER_NAME_PATTERN
from bearingcert.tolerances import PROOF_MAX_EVALUATIONS
from bearingcert.types import Integrator, JitPolicy, Newton, StartSampling

__all__ = [
    "RobotSpec",
    "LeadersSpec",
    "GainsSpec",
    "GainLimitsSpec",
    "SimulationSpec",
    "ParameterSpec",
    "MAX_ANGLE",
    "CampaignField",
    "register_campaign_field",
    "unregister_campaign_field",
    "campaign_fields",
    "campaign_model",
    "CampaignSpec",
    "ImplementationSpec",
    "ProofSpec",
    "FormationSpec",
    "spec_json_schema",
]


def _coordinate(value: Any) -> int | float | str:
    if isinstance(value, bool):
        raise ValueError("must be a number or an expression string, not a boolean")
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError("must be a finite number (NaN and infinity are not allowed)")
        return value
    if isinstance(value, str):
        return value
    raise ValueError(f"must be a number or an expression string, not {type(value).__name__}")


def _expression(value: Any) -> int | float | str:
    return _coordinate(value)


#: A number or an expression string (checked finite; parsed later).
Coordinate = Annotated[
    Any,
    PlainValidator(_coordinate),
    WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}]}),
]
#: An expression string in the field's symbols, or a number.
Expression = Annotated[
    Any,
    PlainValidator(_expression),
    WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}]}),
]
RobotIdField = Union[StrictInt, StrictStr]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
PositiveInterval = Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]


def _check_interval(value: Any) -> Any:
    if isinstance(value, list) and len(value) == 2 and value[0] > value[1]:
        raise ValueError(f"interval [{value[0]}, {value[1]}]: lower end exceeds upper end")
    return value


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RobotSpec(_Model):
    """One robot: its id, role, target position and (optional) initial position."""

    id: RobotIdField = Field(description="Unique id (integer, as in the paper, or a name).")
    role: Literal["leader", "follower"]
    target: list[Coordinate] = Field(description="Target position x*_i: numbers or exact expressions.")
    initial: list[Coordinate] | None = Field(
        default=None, description="Initial position x_i(0); a leader's defaults to its target."
    )


class LeadersSpec(_Model):
    """Leader motion: fixed (Theorem 1) or a common velocity v(t) (Theorem 2)."""

    velocity: list[Expression] | None = Field(
        default=None, description="p expressions in t; null for fixed leaders."
    )


class GainsSpec(_Model):
    """The gains a > 0 and b >= 0 of control law (3)."""

    a: PositiveFloat
    b: NonNegativeFloat


class GainLimitsSpec(_Model):
    """Closed intervals that the gains may take (actuator or design limits)."""

    a: PositiveInterval | None = None
    b: PositiveInterval | None = None

    _ordered = field_validator("a", "b")(_check_interval)


def _registered_law(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"must be the name of a control law, not {type(value).__name__}")
    try:
        return get_law(value).name
    except ArgumentError as err:
        raise ValueError(str(err)) from None


#: A registered control law's name (:mod:`bearingcert.dynamics.laws`).
LawName = Annotated[
    str,
    PlainValidator(_registered_law),
    WithJsonSchema({"type": "string", "description": "A registered control law: "
                    "'compensated' (law (3)), 'plain', or one registered by a plug-in."}),
]


class SimulationSpec(_Model):
    """Settings of the closed-loop simulation: the one settings object.

    The spec's ``simulation`` section; the library's and the command line's
    overrides update it (:func:`bearingcert.simulation.resolve_settings`), so
    every setting is declared, defaulted and validated here only.
    """

    horizon: PositiveFloat = 30.0
    rtol: PositiveFloat = 1.0e-6
    atol: PositiveFloat = 1.0e-8
    regularization: NonNegativeFloat = Field(
        default=1.0e-6, description="eps in xi / (||xi||^2 + eps); 0 is the paper's exact law."
    )
    points: Annotated[int, Field(ge=2, le=1_000_000)] = Field(
        default=301, description="Number of output grid points."
    )
    integrator: Integrator = "cvodes"
    law: LawName = "compensated"
    max_steps: Annotated[int, Field(ge=10)] = Field(
        default=100_000, description="Step limit of the variable-step integrators."
    )
    newton: Newton = Field(
        default="direct", description="Newton linear algebra of CVODES/IDAS: sparse direct "
        "factorisation of the exact Jacobian, or Jacobian-free GMRES."
    )
    jit: JitPolicy = Field(
        default="auto", description="Compile CasADi's right-hand side and Jacobian to C "
        "(same numbers, cached on disk): 'auto' when cached or once a process has spent "
        "0.5 s integrating the closed loop, 'always', or 'never'."
    )
    check_refine: Annotated[int, Field(ge=1, le=1000)] = Field(
        default=10, description="Dense-output check grid: this many points per output interval."
    )
    step_size: PositiveFloat | None = Field(
        default=None, description="Step of the fixed-step methods (rk, collocation); default "
        "check_refine steps per output interval."
    )

    @property
    def steps_per_interval(self) -> int:
        """Fixed-step methods: steps per output interval; others: check-grid refinement."""
        if self.integrator in ("rk", "collocation") and self.step_size is not None:
            return max(1, math.ceil(self.horizon / (self.points - 1) / self.step_size - 1e-9))
        return int(self.check_refine)


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
FiniteInterval = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2)]
#: A dynamics parameter's name (see :func:`bearingcert.symbolic.expressions.check_parameter_name`).
ParameterName = Annotated[str, Field(pattern=PARAMETER_NAME_PATTERN)]


class ParameterSpec(_Model):
    """A dynamics parameter: the range the class covers and the spec's nominal value.

    Written either as an interval ``[lo, hi]`` (the nominal value is then the
    midpoint) or as ``{range: [lo, hi], value: v}`` with an explicit nominal
    value inside the range. The nominal value is what ``certify``,
    ``simulate`` and the other commands use; a campaign samples the range.
    """

    range: FiniteInterval = Field(description="Closed interval [lo, hi] of the parameter.")
    value: FiniteFloat | None = Field(
        default=None, description="Nominal value (default: the midpoint of the range).")

    _ordered = field_validator("range")(_check_interval)

    @model_validator(mode="after")
    def _value_in_range(self) -> ParameterSpec:
        lo, hi = self.range
        if self.value is not None and not (lo <= self.value <= hi):
            raise ValueError(f"value {self.value:g} lies outside the range [{lo:g}, {hi:g}]")
        return self


def _parameter(value: Any) -> ParameterSpec:
    if isinstance(value, ParameterSpec):
        return value
    data = {"range": value} if isinstance(value, list) else value
    if not isinstance(data, dict):
        raise ValueError("must be an interval [lo, hi] or {range: [lo, hi], value: v}")
    try:
        return ParameterSpec.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first.get("loc", ()))
        msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
        if first.get("type") == "extra_forbidden":
            msg = "unknown field"
        raise ValueError(f"{where}: {msg}" if where else msg) from None


_INTERVAL_SCHEMA = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
#: ``[lo, hi]`` or ``{range: [lo, hi], value: v}`` (resolved to a :class:`ParameterSpec`).
ParameterField = Annotated[Any, PlainValidator(_parameter), WithJsonSchema({"anyOf": [
    _INTERVAL_SCHEMA,
    {"type": "object", "properties": {"range": _INTERVAL_SCHEMA, "value": {"type": "number"}},
     "required": ["range"], "additionalProperties": False}]})]


#: The largest accepted angular noise and bias (radians): a quarter turn.
MAX_ANGLE = math.pi / 2


@dataclass(frozen=True)
class CampaignField:
    """A key of the spec's ``campaign:`` section that a campaign axis declares (its levels).

    :class:`CampaignSpec` declares the keys every campaign has; the others are the axes' own
    (:attr:`bearingcert.campaigns.axes.base.Axis.spec_fields`), registered here when the axis
    is (:func:`bearingcert.campaigns.axes.register`), so that ``model/`` validates, defaults
    and documents them while the axes stay above it.

    Attributes
    ----------
    name : str
        The key (``speed_factors``): ``campaign.<name>`` in a spec file, an attribute of the
        options and a keyword of :func:`bearingcert.campaigns.spec.resolve_campaign`.
    annotation : object
        Its pydantic type (constraints in ``Annotated``).
    info : pydantic.fields.FieldInfo
        ``Field(default=..., description=...)``: its default (or ``default_factory``) and
        its description (the JSON schema's).
    after : str or None
        The key it follows in the section (None: the end). The section's order is its
        ``model_dump()``'s, which reaches a campaign's ``config_hash`` unsorted: the built-in
        keys keep the places they had before the axes declared them, so earlier campaigns
        resume.
    check : callable or None
        ``check(spec, value)``: what is wrong with the value given the rest of the spec (a
        :class:`FormationSpec`), as a sentence, or None; run when a spec is loaded
        (:func:`bearingcert.model.formation.check_campaign`, the error names
        ``campaign.<name>``).
    """

    name: str
    annotation: Any
    info: Any
    after: str | None = None
    check: Callable[[Any, Any], str | None] | None = None


#: The campaign section's keys declared by the registered axes, in registration order.
_CAMPAIGN_FIELDS: dict[str, CampaignField] = {}
#: The complete section's model and the fields it was built from (:func:`campaign_model`).
_CAMPAIGN_MODEL: list[Any] = [(), None]


def register_campaign_field(field: CampaignField) -> CampaignField:
    """Declare a key of the ``campaign:`` section (a campaign axis's; the axes' registry calls
    this for each of :attr:`~bearingcert.campaigns.axes.base.Axis.spec_fields`).

    Parameters
    ----------
    field : CampaignField
        The key, its type, default and check.

    Returns
    -------
    CampaignField
        The field.

    Raises
    ------
    ArgumentError
        When the key is declared already, or ``after`` names no declared key.
    """
    declared = (*CampaignSpec.model_fields, *_CAMPAIGN_FIELDS)
    if field.name in declared:
        raise ArgumentError(f"campaign.{field.name} is declared already")
    if field.after is not None and field.after not in declared:
        raise ArgumentError(f"campaign.{field.name}: after={field.after!r} is not a key of "
                            "the campaign section")
    _CAMPAIGN_FIELDS[field.name] = field
    return field


def unregister_campaign_field(name: str) -> None:
    """Remove a key :func:`register_campaign_field` declared.

    Parameters
    ----------
    name : str
        The key.

    Raises
    ------
    ArgumentError
        When no axis declared it.
    """
    if _CAMPAIGN_FIELDS.pop(name, None) is None:
        raise ArgumentError(f"campaign.{name} is not an axis's key")


def campaign_fields() -> tuple[CampaignField, ...]:
    """The keys of the ``campaign:`` section the registered axes declare, in order.

    The built-in axes register theirs when :mod:`bearingcert.campaigns.axes` is imported,
    which this does on first use (the one import of ``model/`` up to ``campaigns/``,
    docs/architecture.md): a spec's bad campaign key is refused when the spec is loaded.

    Returns
    -------
    tuple of CampaignField

    Examples
    --------
    >>> [f.name for f in campaign_fields()][:3]
    ['radii', 'levels', 'max_radius_factor']
    """
    if "bearingcert.campaigns.axes" not in sys.modules:
        import bearingcert.campaigns.axes  # noqa: F401  (the built-in axes register their keys)
    return tuple(_CAMPAIGN_FIELDS.values())


def campaign_model() -> type[BaseModel]:
    """The complete ``campaign:`` section as one pydantic model (``extra="forbid"``):
    :class:`CampaignSpec`'s keys and the registered axes', in the section's order.

    :class:`CampaignSpec` validates through it, and the JSON schema documents it; it is built
    again when an axis is registered or removed.

    Returns
    -------
    type
        A pydantic model named ``CampaignSpec``.

    Examples
    --------
    >>> list(campaign_model().model_fields)[:6]
    ['samples', 'radii', 'levels', 'max_radius_factor', 'sampling', 'gains']
    """
    fields = campaign_fields()
    built, model = _CAMPAIGN_MODEL
    if model is None or len(built) != len(fields) or any(a is not b for a, b in
                                                         zip(built, fields)):
        order = list(CampaignSpec.model_fields)
        for f in fields:
            order.insert(len(order) if f.after is None else order.index(f.after) + 1, f.name)
        own = {f.name: (f.annotation, f.info) for f in fields}
        common = {n: (i.annotation, i) for n, i in CampaignSpec.model_fields.items()}
        model = create_model("CampaignSpec", __config__=ConfigDict(extra="forbid", frozen=True),
                             __doc__=CampaignSpec.__doc__, __module__=__name__,
                             **{n: own.get(n) or common[n] for n in order})
        _CAMPAIGN_MODEL[:] = [fields, model]
    return model


class CampaignSpec(BaseModel):
    """A Monte Carlo campaign's options (``bearingcert campaign``; the flags override them).

    The campaign draws initial errors ``||e(0)|| = r`` around ``x*`` for every
    radius, and repeats them for every gain point, leader-speed factor and
    parameter point: a *level* is one radius at one such point.
    """

    # the keys every campaign has; the others are the registered axes' (campaign_fields),
    # validated with these through campaign_model() and kept as attributes (pydantic's extras)
    model_config = ConfigDict(extra="allow", frozen=True)

    samples: Annotated[int, Field(ge=1, le=10_000_000)] = Field(
        default=200, description="Starts per gain point, speed factor and parameter point, "
        "exactly: spread over the radii as evenly as possible (at most one automatic radius "
        "per start).")
    sampling: StartSampling = Field(
        default="sphere", description="Initial errors uniform on the sphere ||e(0)|| = r, or in "
        "the ball ||e(0)|| <= r.")
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = Field(
        default=0, description="Seed of every random draw.")
    batch_size: Annotated[int, Field(ge=1, le=100_000)] = Field(
        default=50, description="Samples per task (and per file of raw samples).")
    horizon: PositiveFloat | None = Field(
        default=None, description="Simulated time of every sample; default simulation.horizon.")

    @model_validator(mode="wrap")
    @classmethod
    def _with_the_axes_keys(cls, data: Any, handler: Any) -> Any:
        # the whole section through the complete model: its errors name the key (an unknown
        # one is extra_forbidden), its defaults fill the axes' keys
        if isinstance(data, CampaignSpec):
            return handler(data)
        return handler(dict(campaign_model().model_validate(data)))

    @model_serializer(mode="wrap")
    def _in_section_order(self, handler: Any) -> dict[str, Any]:
        # the declared keys first would reorder model_dump() (and so the config_hash)
        data = handler(self)
        order = {n: data[n] for n in campaign_model().model_fields if n in data}
        return {**order, **data}

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> Any:
        """The JSON schema of the complete section (:func:`campaign_model`)."""
        return handler(campaign_model().__pydantic_core_schema__)


class ImplementationSpec(_Model):
    """The digital controller that runs law (3) on the robots (``implementation:``).

    A camera delivers bearings every ``period`` seconds, each measured unit
    vector perturbed by a random angular error of standard deviation
    ``noise`` (radians) and a constant ``bias`` (radians); the controller uses
    the measurement taken ``delay`` samples earlier, computes ``u_i``,
    saturates it to ``||u_i|| <= saturation`` and holds it until the next
    sample (zero-order hold). The measurement model is documented in
    :mod:`bearingcert.implementation.model`; ``bearingcert simulate
    --implementation sampled`` integrates it.
    """

    period: PositiveFloat = Field(description="Sample period h in seconds (zero-order hold).")
    noise: Annotated[float, Field(ge=0, le=MAX_ANGLE, allow_inf_nan=False)] = Field(
        default=0.0, description="Standard deviation (radians) of the angular error of each "
        "measured unit vector: 2-D a rotation by a normal angle, 3-D a rotation by a normal angle "
        "about a uniformly random axis orthogonal to the bearing.")
    bias: Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE, allow_inf_nan=False)] = Field(
        default=0.0, description="Constant angular bias (radians): 2-D a counter-clockwise "
        "rotation; 3-D a rotation toward +e3 (toward +e1 for bearings within 25.8 degrees of "
        "the e3 axis).")
    delay: Annotated[StrictInt, Field(ge=0, le=100_000)] = Field(
        default=0, description="Measurement delay in samples: u at sample k uses the bearings "
        "measured at sample k - delay (the first measurement before that).")
    saturation: PositiveFloat | None = Field(
        default=None, description="Input bound ||u_i|| <= saturation (radial scaling), or null.")
    seed: Annotated[StrictInt, Field(ge=0, le=2**63 - 1)] = Field(
        default=0, description="Seed of the measurement noise.")
    substeps: Annotated[StrictInt, Field(ge=1, le=10_000)] = Field(
        default=1, description="Fixed RK4 steps per sample period (psi_i between samples).")


class ProofSpec(_Model):
    """Settings of the proof (``proof:``): limits of effort, never of rigour.

    A proof that does not finish within them is "not proven" (inconclusive);
    no setting can make an unproven claim certified.
    """

    max_evaluations: Annotated[StrictInt, Field(ge=1, le=100_000_000)] = Field(
        default=PROOF_MAX_EVALUATIONS, description="Budget of interval box evaluations of the "
        "all-time branch and bound per follower group (Assumption 1 on the ball for every "
        "t >= 0); 'bearingcert certify --proof-budget N' overrides it.")


class FormationSpec(_Model):
    """A formation spec: robots, sensing graph, dynamics, bound, leaders, gains."""

    name: Annotated[str, Field(min_length=1, max_length=200)]
    description: str = ""
    notes: str = Field(default="", description="Free text: provenance, reconstruction choices.")
    dimension: Literal[2, 3]
    robots: list[RobotSpec]
    edges: list[Annotated[list[RobotIdField], Field(min_length=2, max_length=2)]] = Field(
        description="Undirected sensing graph; edge (i, j) is oriented i -> j."
    )
    dynamics: dict[RobotIdField, list[Expression]] | None = Field(
        default=None,
        description="psi_i of the followers: 'default' and per-robot overrides by id; "
        "symbols t, x1..xp, i.",
    )
    bound: Expression | None = Field(default=None, description="psitilde(t) of Assumption 1.")
    leaders: LeadersSpec = LeadersSpec()
    gains: GainsSpec
    gain_limits: GainLimitsSpec | None = None
    u_max: PositiveFloat | None = Field(default=None, description="Control-effort limit per follower.")
    sigma: Literal["auto"] | PositiveFloat | PositiveInterval = Field(
        default="auto", description="Assumption 4's sigma: a number, an interval, or auto."
    )
    S0: PositiveFloat | PositiveInterval | None = Field(
        default=None, description="Override of S_0 (a number or an interval); default from x(0)."
    )
    simulation: SimulationSpec = SimulationSpec()
    parameters: dict[ParameterName, ParameterField] | None = Field(
        default=None, description="Named parameters of the dynamics expressions, each with its "
        "range: [lo, hi] (nominal value the midpoint) or {range: [lo, hi], value: v}.")
    campaign: CampaignSpec | None = Field(
        default=None, description="Options of 'bearingcert campaign' (Monte Carlo).")
    implementation: ImplementationSpec | None = Field(
        default=None, description="The digital controller (sample period, bearing noise and "
        "bias, delay, saturation): 'bearingcert simulate --implementation sampled'.")
    proof: ProofSpec | None = Field(
        default=None, description="Settings of the proof: the evaluation budget of the "
        "all-time branch and bound (limits of effort only).")

    _intervals = field_validator("sigma", "S0")(_check_interval)


def spec_json_schema() -> dict[str, Any]:
    """Return the JSON Schema of the formation spec.

    Returns
    -------
    dict
        The schema, as produced by pydantic, with a ``$schema`` and ``$id`` key.

    Examples
    --------
    >>> schema = spec_json_schema()
    >>> schema["title"], "robots" in schema["required"]
    ('FormationSpec', True)
    """
    schema = FormationSpec.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": "https://bearingcert.invalid/formation-spec.schema.json", **schema}
