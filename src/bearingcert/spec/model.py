"""The formation spec as pydantic v2 models (``extra="forbid"`` throughout).

These models check types and ranges only; the checks that need the whole
spec (ids, edges, vector lengths, expressions) are in
:mod:`bearingcert.spec.formation`, which turns a validated spec into a
:class:`~bearingcert.spec.formation.Formation`.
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
    WithJsonSchema,
    field_validator,
)

from bearingcert.errors import ArgumentError
from bearingcert.types import Integrator, Newton

__all__ = [
    "RobotSpec",
    "LeadersSpec",
    "GainsSpec",
    "GainLimitsSpec",
    "SimulationSpec",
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
    from bearingcert.dynamics.laws import get_law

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
