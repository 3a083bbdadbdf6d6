"""The gains axis: the ``(a, b)`` points of ``campaign: gains:`` (``--gains``,
``--gain-points``)."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, PlainValidator, WithJsonSchema, model_validator

from bearingcert.campaigns.axes.base import Axis, CliOption, Column, parse_floats
from bearingcert.campaigns.sampling import gain_points
from bearingcert.errors import ArgumentError
from bearingcert.model.spec import CampaignField

__all__ = ["GainAxis", "CampaignGainsSpec", "GainsAxis", "parse_gains"]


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


class CampaignGainsSpec(BaseModel):
    """The gains a campaign sweeps: a grid, or random points in a box.

    Each axis is a value ``v`` (held fixed), a grid ``[lo, hi, k]`` (``k``
    equally spaced values, ends included) or, with ``random``, a box side
    ``[lo, hi]``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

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


def parse_gains(text: str, random: int | None = None) -> dict[str, Any]:
    """Parse the command line's gain sweep ``a1:a2:k,b1:b2:k`` (or ``a1:a2,b1:b2`` with ``random``).

    Each of the two comma-separated parts is one gain: ``v`` (held fixed),
    ``lo:hi:k`` (``k`` equally spaced values, ends included) or, with
    ``random``, ``lo:hi`` (a side of the box the points are drawn in).

    Parameters
    ----------
    text : str
        The sweep, ``a`` first.
    random : int, optional
        Draw this many points in the box instead of a grid.

    Returns
    -------
    dict
        The ``gains`` option (validated later with the rest).

    Raises
    ------
    ArgumentError
        When the text is not of that form.

    Examples
    --------
    >>> parse_gains("5:20:4,1:3:3")
    {'a': [5.0, 20.0, 4.0], 'b': [1.0, 3.0, 3.0], 'random': None}
    >>> parse_gains("5:20,2", random=10)
    {'a': [5.0, 20.0], 'b': [2.0], 'random': 10}
    """
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2:
        raise ArgumentError(f"--gains {text!r}: give two parts, a then b (a1:a2:k,b1:b2:k)")
    axes = []
    for name, part in zip(("a", "b"), parts):
        fields = part.split(":")
        if not 1 <= len(fields) <= 3:
            raise ArgumentError(f"--gains {text!r}: {name} must be v, lo:hi or lo:hi:k")
        axes.append(parse_floats(",".join(fields), f"gain {name}"))
    return {"a": axes[0], "b": axes[1], "random": random}


class GainsAxis(Axis):
    """The gain points (:func:`bearingcert.campaigns.sampling.gain_points`); the spec's gains
    without a sweep."""

    name = "gains"
    spec_fields = (CampaignField("gains", CampaignGainsSpec | None, Field(
        default=None, description="Gain sweep; default the spec's gains only."),
        after="sampling"),)
    kind = "model"
    columns = (Column("a", "float64"), Column("b", "float64"))
    fields = ("a", "b")
    cli_options = (
        CliOption("gains", str | None, "Gain grid a1:a2:k,b1:b2:k (or a box a1:a2,b1:b2 with "
                  "--gain-points)."),
        CliOption("gain_points", int | None, "Random gain points in the --gains box."))

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``gains`` from --gains (and --gain-points).
        gains, points = values["gains"], values["gain_points"]
        if points is not None and gains is None:
            raise ArgumentError("--gain-points needs --gains a1:a2,b1:b2 (the box)")
        return options, {"gains": None if gains is None else parse_gains(gains, points)}

    def nominal(self, formation: Any) -> dict[str, Any]:
        a, b = formation.gains
        return {"a": a, "b": b}

    def model_values(self, formation: Any, options: Any) -> list[dict[str, Any]]:
        points = gain_points(None if options.gains is None else options.gains.model_dump(),
                             options.seed, formation.gains)
        return [{"a": float(a), "b": float(b)} for a, b in points]

    def simulator_part(self, model: dict[str, Any], law: Any, runtime_parameters: bool) -> str:
        # Of the gains only whether ``b = 0`` (both gains for a law without runtime gains).
        a, b = law.effective_gains(float(model["a"]), float(model["b"]))
        return ("b=0" if b == 0.0 else "b!=0") if law.runtime_gains else f"a={a!r},b={b!r}"

    def apply(self, spec: dict[str, Any], model: dict[str, Any]) -> None:
        spec["gains"] = {"a": float(model["a"]), "b": float(model["b"])}

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        return {"a": float(job["model"]["a"]), "b": float(job["model"]["b"])}

    def point_parts(self, plan: Any, point: Any, verbose: bool) -> list[str]:
        # ``a = 1, b = 2`` or ``a=1 b=2``.
        return [f"a = {point.a:g}, b = {point.b:g}" if verbose else
                f"a={point.a:g} b={point.b:g}"]

    def varies(self, plan: Any) -> bool:
        return len({(m.a, m.b) for m in plan.models}) > 1
