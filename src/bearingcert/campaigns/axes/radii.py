"""The radii axis: the start's distance ``||e(0)||`` of each level (``campaign: radii:``,
``levels``, ``max_radius_factor``; ``--radii``, ``--radius``); a model's samples are spread
over the radii (:func:`~bearingcert.campaigns.sampling.samples_per_radius`)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from bearingcert.campaigns.axes.base import Axis, CliOption, Column, parse_floats
from bearingcert.campaigns.sampling import default_radii, samples_per_radius
from bearingcert.errors import ArgumentError
from bearingcert.model.spec import CampaignField, PositiveFloat

__all__ = ["RadiiAxis"]


class RadiiAxis(Axis):
    """The radii: given, or spread up to ``max_radius_factor`` times the reference radius."""

    name = "radii"
    spec_fields = (
        CampaignField("radii", Annotated[list[PositiveFloat], Field(min_length=1,
                                                                    max_length=1000)] | None,
                      Field(default=None, description="Radii ||e(0)||; default: 'levels' radii "
                            "evenly spaced up to max_radius_factor times the certified "
                            "radius."), after="samples"),
        CampaignField("levels", Annotated[int, Field(ge=1, le=1000)], Field(
            default=8, description="Number of automatic radii."), after="radii"),
        CampaignField("max_radius_factor", PositiveFloat, Field(
            default=2.0, description="The automatic radii reach this multiple of the certified "
            "radius (the geometric limit when nothing is certified)."), after="levels"))
    kind = "level"
    fields = ("radius_index", "radius")
    level_slot = "start"
    columns = (Column("radius_index", "int32", "start"), Column("radius", "float64", "start"))
    cli_options = (
        CliOption("radii", str | None, "Radii ||e(0)||, comma separated (default: 8 up to twice "
                  "the certified radius)."),
        CliOption("radius", float | None, "One radius."))

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``radii`` from --radii or --radius (not both).
        radii, radius = values["radii"], values["radius"]
        if radius is not None and radii is not None:
            raise ArgumentError("give --radii or --radius, not both")
        return options, {"radii": ([radius] if radius is not None else
                                   parse_floats(radii, "radius") if radii is not None
                                   else None)}

    def radii(self, options: Any, reference: float) -> tuple[float, ...]:
        """The radii of every model.

        Parameters
        ----------
        options : CampaignSpec
            The resolved options.
        reference : float
            The radius the automatic radii are scaled to.

        Returns
        -------
        tuple of float

        Raises
        ------
        ArgumentError
            When fewer samples than radii are asked for.
        """
        if options.radii is not None:
            radii = tuple(float(r) for r in options.radii)
            if options.samples < len(radii):
                raise ArgumentError(f"samples: {options.samples} samples cannot cover "
                                    f"{len(radii)} radii (give at least one sample per "
                                    "radius, or fewer radii)")
            return radii
        # at most one automatic radius per sample
        return tuple(default_radii(reference, min(options.levels, options.samples),
                                   options.max_radius_factor))

    def plan_levels(self, formation: Any, options: Any, settings: Any,
                    reference: float) -> tuple[float, ...]:
        # The radii (:meth:`radii`).
        return self.radii(options, reference)

    def level_values(self, options: Any, levels: Any) -> list[dict[str, Any]]:
        # ``radius_index`` and ``radius`` of every radius.
        return [{"radius_index": k, "radius": r} for k, r in enumerate(levels)]

    def share(self, samples: int, index: int, count: int) -> int:
        # ``samples`` spread over the radii, the first getting one more.
        return samples_per_radius(samples, count)[index]

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        level = job["level"]
        return {"radius_index": int(level["radius_index"]), "radius": float(level["radius"])}
