"""The formation spec as pydantic v2 models (``extra="forbid"`` throughout).

These models check types and ranges only; the checks that need the whole
spec (ids, edges, vector lengths, expressions) are in
:mod:`bearingcert.model.formation`, which turns a validated spec into a
:class:`~bearingcert.model.formation.Formation`.
"""

from __future__ import annotations

import math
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
    field_validator,
    model_validator,
)

from bearingcert.dynamics.laws import get_law
from bearingcert.errors import ArgumentError
from bearingcert.symbolic.expressions import PARAMETER_NAME_PATTERN
from bearingcert.tolerances import PROOF_MAX_EVALUATIONS
from bearingcert.types import Integrator, JitPolicy, Newton, ParameterSampling, StartSampling

__all__ = [
    "RobotSpec",
    "LeadersSpec",
    "GainsSpec",
    "GainLimitsSpec",
    "SimulationSpec",
    "ParameterSpec",
    "CampaignGainsSpec",
    "CampaignImplementationSpec",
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


def _gain_axis(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError("must be a number, [lo, hi] or [lo, hi, k], not a boolean")
    if isinstance(value, (int, float)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError("must be a finite number >= 0")
        return [float(value)]
    if not isinstance(value, list) or not 1 <= len(value) <= 3:
        raise ValueError("must be a number, [lo, hi] or [lo, hi, k]")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError("entries must be finite numbers >= 0")
        out.append(float(v))
    if len(out) >= 2 and out[0] > out[1]:
        raise ValueError(f"interval [{out[0]:g}, {out[1]:g}]: lower end exceeds upper end")
    if len(out) == 3 and not (out[2] == int(out[2]) and 1 <= out[2] <= 1000):
        raise ValueError(f"the number of grid points k = {out[2]:g} must be an integer in 1..1000")
    return out


#: One gain's sweep: a value, a box side ``[lo, hi]`` (random points) or a grid ``[lo, hi, k]``.
GainAxis = Annotated[list[float], PlainValidator(_gain_axis), WithJsonSchema({"anyOf": [
    {"type": "number", "minimum": 0},
    {"type": "array", "items": {"type": "number", "minimum": 0}, "minItems": 1,
     "maxItems": 3}]})]


class CampaignGainsSpec(_Model):
    """The gains a campaign sweeps: a grid, or random points in a box.

    Each axis is a value ``v`` (held fixed), a grid ``[lo, hi, k]`` (``k``
    equally spaced values, ends included) or, with ``random``, a box side
    ``[lo, hi]``.
    """

    a: GainAxis = Field(description="Gain a: v, [lo, hi, k] (grid) or [lo, hi] (with random).")
    b: GainAxis = Field(description="Gain b: v, [lo, hi, k] (grid) or [lo, hi] (with random).")
    random: Annotated[int, Field(ge=1, le=100_000)] | None = Field(
        default=None, description="Draw this many (a, b) points uniformly in the box instead of "
        "a grid.")

    @model_validator(mode="after")
    def _consistent(self) -> CampaignGainsSpec:
        for name in ("a", "b"):
            axis = getattr(self, name)
            if self.random is None and len(axis) == 2:
                raise ValueError(f"{name} = [{axis[0]:g}, {axis[1]:g}]: give [lo, hi, k] for a "
                                 "grid, or set 'random' to draw points in the box")
            if self.random is not None and len(axis) == 3:
                raise ValueError(f"{name}: a grid [lo, hi, k] cannot be combined with 'random' "
                                 "(give [lo, hi])")
        if self.a[0] <= 0:
            raise ValueError("a must be positive (the lower end of its range is 0)")
        return self


#: The largest accepted angular noise and bias (radians): a quarter turn.
_MAX_ANGLE = math.pi / 2
#: The most values of one implementation axis, and the most levels of their grid.
_MAX_AXIS_VALUES, _MAX_IMPLEMENTATION_LEVELS = 100, 1000


class CampaignImplementationSpec(_Model):
    """The implementation parameters a campaign sweeps (``campaign: implementation:``).

    Each listed field is an axis; the levels are the cartesian product of the
    axes (``period`` slowest, then ``noise``, ``bias``, ``delay``,
    ``saturation``), and each level is combined with every radius, gain
    point, speed factor and parameter point. A field that is not listed takes
    its value from the spec's ``implementation:`` section (or that section's
    default). Every sample of a level runs the sampled-data loop
    (:mod:`bearingcert.implementation`) instead of the continuous law; its
    noise is seeded by the campaign's seed and the sample (the section's
    ``seed`` is not used). With ``continuous``, the continuous law runs from
    the same starts as well, as its own levels.
    """

    period: Annotated[list[PositiveFloat], Field(min_length=1, max_length=_MAX_AXIS_VALUES)] \
        | None = Field(default=None, description="Sample periods h (seconds).")
    noise: Annotated[list[Annotated[float, Field(ge=0, le=_MAX_ANGLE, allow_inf_nan=False)]],
                     Field(min_length=1, max_length=_MAX_AXIS_VALUES)] | None = Field(
        default=None, description="Standard deviations of the bearings' angular error (radians).")
    bias: Annotated[list[Annotated[float, Field(ge=-_MAX_ANGLE, le=_MAX_ANGLE,
                                                allow_inf_nan=False)]],
                    Field(min_length=1, max_length=_MAX_AXIS_VALUES)] | None = Field(
        default=None, description="Constant angular biases (radians).")
    delay: Annotated[list[Annotated[StrictInt, Field(ge=0, le=100_000)]],
                     Field(min_length=1, max_length=_MAX_AXIS_VALUES)] | None = Field(
        default=None, description="Measurement delays (whole samples).")
    saturation: Annotated[list[PositiveFloat | None],
                          Field(min_length=1, max_length=_MAX_AXIS_VALUES)] | None = Field(
        default=None, description="Input bounds ||u_i|| <= saturation (null: none).")
    substeps: Annotated[StrictInt, Field(ge=1, le=10_000)] | None = Field(
        default=None, description="RK4 steps per period at every level (one value, not an "
        "axis); default the implementation: section's.")
    continuous: bool = Field(
        default=False, description="Also run the continuous law from the same starts (the "
        "reference the implementation levels are compared with).")

    @model_validator(mode="after")
    def _grid(self) -> CampaignImplementationSpec:
        count = 1
        for name in ("period", "noise", "bias", "delay", "saturation"):
            values = getattr(self, name)
            if values is None:
                continue
            if len(set(values)) != len(values):
                raise ValueError(f"{name}: the values must be distinct, got {values}")
            count *= len(values)
        if count > _MAX_IMPLEMENTATION_LEVELS:
            raise ValueError(f"the grid has {count} levels, more than "
                             f"{_MAX_IMPLEMENTATION_LEVELS}")
        return self


class CampaignSpec(_Model):
    """A Monte Carlo campaign's options (``bearingcert campaign``; the flags override them).

    The campaign draws initial errors ``||e(0)|| = r`` around ``x*`` for every
    radius, and repeats them for every gain point, leader-speed factor and
    parameter point: a *level* is one radius at one such point.
    """

    samples: Annotated[int, Field(ge=1, le=10_000_000)] = Field(
        default=200, description="Starts per gain point, speed factor and parameter point, "
        "exactly: spread over the radii as evenly as possible (at most one automatic radius "
        "per start).")
    radii: Annotated[list[PositiveFloat], Field(min_length=1, max_length=1000)] | None = Field(
        default=None, description="Radii ||e(0)||; default: 'levels' radii evenly spaced up to "
        "max_radius_factor times the certified radius.")
    levels: Annotated[int, Field(ge=1, le=1000)] = Field(
        default=8, description="Number of automatic radii.")
    max_radius_factor: PositiveFloat = Field(
        default=2.0, description="The automatic radii reach this multiple of the certified "
        "radius (the geometric limit when nothing is certified).")
    sampling: StartSampling = Field(
        default="sphere", description="Initial errors uniform on the sphere ||e(0)|| = r, or in "
        "the ball ||e(0)|| <= r.")
    gains: CampaignGainsSpec | None = Field(
        default=None, description="Gain sweep; default the spec's gains only.")
    speed_factors: Annotated[list[NonNegativeFloat], Field(min_length=1, max_length=1000)] = Field(
        default_factory=lambda: [1.0], description="Factors on the leaders' velocity v(t) "
        "(moving leaders only).")
    parameter_sampling: ParameterSampling = Field(
        default="nominal", description="The dynamics parameters: the nominal values, a grid "
        "over their ranges, or random points in them.")
    parameter_points: Annotated[int, Field(ge=1, le=10_000)] = Field(
        default=3, description="Grid: values per parameter (ends included); random: points.")
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = Field(
        default=0, description="Seed of every random draw.")
    batch_size: Annotated[int, Field(ge=1, le=100_000)] = Field(
        default=50, description="Samples per task (and per file of raw samples).")
    horizon: PositiveFloat | None = Field(
        default=None, description="Simulated time of every sample; default simulation.horizon.")
    implementation: CampaignImplementationSpec | None = Field(
        default=None, description="Sweep the implemented controller (sampled-data, noisy, "
        "delayed, saturated): every level runs the sampled-data loop; null: the continuous law.")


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
    noise: Annotated[float, Field(ge=0, le=_MAX_ANGLE, allow_inf_nan=False)] = Field(
        default=0.0, description="Standard deviation (radians) of the angular error of each "
        "measured unit vector: 2-D a rotation by a normal angle, 3-D a rotation by a normal angle "
        "about a uniformly random axis orthogonal to the bearing.")
    bias: Annotated[float, Field(ge=-_MAX_ANGLE, le=_MAX_ANGLE, allow_inf_nan=False)] = Field(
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
