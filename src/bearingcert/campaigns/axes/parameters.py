"""The parameters axis: points of the dynamics parameters' ranges (``campaign:
parameter_sampling:``, ``--parameters``, ``--parameter-points``)."""

from __future__ import annotations

import json
from typing import Annotated, Any

from pydantic import Field

from bearingcert.campaigns.axes.base import Axis, CliOption, Column
from bearingcert.campaigns.sampling import parameter_points
from bearingcert.model.spec import CampaignField
from bearingcert.types import ParameterSampling

__all__ = ["ParametersAxis", "parameter_ranges"]


def _check_sampling(spec: Any, sampling: str) -> str | None:
    """Sampling the parameters needs declared ``parameters``."""
    if sampling != "nominal" and not spec.parameters:
        return (f"parameter_sampling = '{sampling}' needs declared parameters (the spec has no "
                "'parameters' section)")
    return None


def parameter_ranges(formation: Any) -> dict[str, tuple[float, float]]:
    """The declared dynamics parameters' ranges.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    dict of str to (float, float)
    """
    return {k: (float(p.range[0]), float(p.range[1]))
            for k, p in (formation.spec.parameters or {}).items()}


class ParametersAxis(Axis):
    """The dynamics parameter points (:func:`bearingcert.campaigns.sampling.parameter_points`);
    stored as one ``param_<name>`` column per parameter."""

    name = "parameters"
    spec_fields = (
        CampaignField("parameter_sampling", ParameterSampling, Field(
            default="nominal", description="The dynamics parameters: the nominal values, a grid "
            "over their ranges, or random points in them."), after="speed_factors",
            check=_check_sampling),
        CampaignField("parameter_points", Annotated[int, Field(ge=1, le=10_000)], Field(
            default=3, description="Grid: values per parameter (ends included); random: "
            "points."), after="parameter_sampling"))
    kind = "model"
    columns = (Column("parameters", "parameters"),)
    fields = ("parameters",)
    cli_options = (
        CliOption("parameters", str | None,
                  "Dynamics parameters: nominal (default), grid or random."),
        CliOption("parameter_points", int | None,
                  "Grid values per parameter, or random points."))

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``parameter_sampling`` and ``parameter_points``.
        return options, {"parameter_sampling": values["parameters"],
                         "parameter_points": values["parameter_points"]}
    affects_proof = True

    def nominal(self, formation: Any) -> dict[str, Any]:
        return {"parameters": dict(formation.parameters)}

    def model_values(self, formation: Any, options: Any) -> list[dict[str, Any]]:
        points = parameter_points(parameter_ranges(formation), formation.parameters,
                                  options.parameter_sampling,
                                  options.parameter_points, options.seed)
        return [{"parameters": dict(p)} for p in points]

    def from_data(self, model: dict[str, Any]) -> dict[str, Any]:
        return {"parameters": dict(model.get("parameters") or {})}

    def to_data(self, value: dict[str, Any]) -> dict[str, Any]:
        return {"parameters": dict(value["parameters"])}

    def simulator_part(self, model: dict[str, Any], law: Any, runtime_parameters: bool) -> str:
        # ``runtime``, or the values for a simulator of the model's own.
        return ("runtime" if runtime_parameters
                else json.dumps(model.get("parameters") or {}, sort_keys=True))

    def apply(self, spec: dict[str, Any], model: dict[str, Any]) -> None:
        # Set the model's parameter values (their ranges kept).
        params = model.get("parameters") or {}
        if params:
            declared = spec.get("parameters") or {}
            spec["parameters"] = {k: {"range": list(declared[k]["range"]), "value": float(v)}
                                  for k, v in params.items()}

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        return {"parameters": dict(job["model"].get("parameters") or {})}

    def point_parts(self, plan: Any, point: Any, verbose: bool) -> list[str]:
        # ``k = 0.5`` or ``k=0.5`` per parameter.
        return [f"{k} = {v:.3g}" if verbose else f"{k}={v:.3g}"
                for k, v in point.parameters.items()]

    def varies(self, plan: Any) -> bool:
        # Several models (the level table names the parameters whenever there are).
        return len(plan.models) > 1

    def proof_parts(self, plan: Any, point: Any) -> list[str]:
        # ``k = 0.5`` per parameter.
        return [f"{k} = {v:.4g}" for k, v in point.parameters.items()]
