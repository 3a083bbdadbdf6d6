"""The speeds axis: the factors on the leaders' velocity (``campaign: speed_factors:``,
``--speeds``; moving leaders only)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from bearingcert.campaigns.axes.base import Axis, CliOption, Column, parse_floats
from bearingcert.model.spec import CampaignField, NonNegativeFloat

__all__ = ["SpeedsAxis"]


def _check_speeds(spec: Any, factors: list[float]) -> str | None:
    """Factors other than 1 need moving leaders (they scale ``v(t)``)."""
    if spec.leaders.velocity is None and list(factors) != [1.0]:
        return ("speed factors scale the leaders' velocity: this spec's leaders are fixed "
                "(leaders.velocity is null), so the only factor is 1")
    return None


class SpeedsAxis(Axis):
    """The leader-speed factors (1 alone without a sweep)."""

    name = "speeds"
    spec_fields = (CampaignField(
        "speed_factors", Annotated[list[NonNegativeFloat], Field(min_length=1, max_length=1000)],
        Field(default_factory=lambda: [1.0], description="Factors on the leaders' velocity "
              "v(t) (moving leaders only)."), after="gains", check=_check_speeds),)
    kind = "model"
    columns = (Column("speed", "float64"),)
    fields = ("speed",)
    cli_options = (CliOption("speeds", str | None,
                             "Factors on the leaders' velocity, comma separated."),)

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``speed_factors`` from --speeds.
        speeds = values["speeds"]
        return options, {"speed_factors": None if speeds is None
                         else parse_floats(speeds, "speed factor")}
    affects_proof = True

    def nominal(self, formation: Any) -> dict[str, Any]:
        return {"speed": 1.0}

    def model_values(self, formation: Any, options: Any) -> list[dict[str, Any]]:
        return [{"speed": float(s)} for s in options.speed_factors]

    def simulator_part(self, model: dict[str, Any], law: Any, runtime_parameters: bool) -> str:
        # A speed point gets its own simulator (the factor is folded into the velocity).
        return repr(float(model.get("speed", 1.0)))

    def apply(self, spec: dict[str, Any], model: dict[str, Any]) -> None:
        # Scale the leaders' velocity by the model's factor (moving leaders only).
        speed = float(model.get("speed", 1.0))
        velocity = (spec.get("leaders") or {}).get("velocity")
        if velocity is not None and speed != 1.0:
            spec["leaders"] = {**spec["leaders"],
                               "velocity": [f"({v})*({speed!r})" for v in velocity]}

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        return {"speed": float(job["model"]["speed"])}

    def point_parts(self, plan: Any, point: Any, verbose: bool) -> list[str]:
        # ``speed x2`` or ``x2`` (moving leaders only).
        if not plan.moving_leaders:
            return []
        return [f"speed x{point.speed:g}" if verbose else f"x{point.speed:g}"]

    def varies(self, plan: Any) -> bool:
        return len({m.speed for m in plan.models}) > 1

    def proof_parts(self, plan: Any, point: Any) -> list[str]:
        # ``speed x2``, or ``fixed leaders``.
        return [f"speed x{point.speed:g}" if plan.moving_leaders else "fixed leaders"]
