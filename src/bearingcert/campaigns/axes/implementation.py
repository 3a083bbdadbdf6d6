"""The implementation axis: the sampled-data levels of ``campaign: implementation:``
(``--impl KEY=V1,V2``; the levels themselves: :mod:`bearingcert.campaigns.implemented`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictInt, model_validator

from bearingcert.campaigns.axes.base import Axis, CliOption, Column, finite_or_none
from bearingcert.campaigns.implemented import implementation_levels
from bearingcert.errors import ArgumentError
from bearingcert.formatting import number
from bearingcert.model.spec import MAX_ANGLE, CampaignField, PositiveFloat

__all__ = ["CampaignImplementationSpec", "ImplementationAxis", "parse_implementation_axis"]

#: The most values of one implementation axis, and the most levels of their grid.
_MAX_AXIS_VALUES, _MAX_IMPLEMENTATION_LEVELS = 100, 1000


class CampaignImplementationSpec(BaseModel):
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

    model_config = ConfigDict(extra="forbid", frozen=True)

    period: Annotated[list[PositiveFloat], Field(min_length=1, max_length=_MAX_AXIS_VALUES)] \
        | None = Field(default=None, description="Sample periods h (seconds).")
    noise: Annotated[list[Annotated[float, Field(ge=0, le=MAX_ANGLE, allow_inf_nan=False)]],
                     Field(min_length=1, max_length=_MAX_AXIS_VALUES)] | None = Field(
        default=None, description="Standard deviations of the bearings' angular error (radians).")
    bias: Annotated[list[Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE,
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


def _fmt(v: Any, digits: int = 4) -> str:
    return number(v, digits, yes_no=True, floats_only=True, nonfinite="missing")


def parse_implementation_axis(items: Sequence[str] | None) -> dict[str, Any]:
    """Parse the command line's implementation axis: ``KEY=V1,V2,...`` items (``--impl``).

    Keys are the axis fields (``period``, ``noise``, ``bias``, ``delay``,
    ``saturation``), ``substeps`` and ``continuous`` (one value each); each
    value is read as a YAML scalar (``0.01``, ``2``, ``null``, ``true``). The
    values are validated later with the rest of the options.

    Parameters
    ----------
    items : sequence of str or None
        The ``--impl`` values.

    Returns
    -------
    dict
        The ``implementation`` option's fields.

    Raises
    ------
    ArgumentError
        For an item without ``=``, an unknown or repeated key, an empty value
        or one that is not a scalar.

    Examples
    --------
    >>> parse_implementation_axis(["period=0.01,0.02", "saturation=null,5", "delay=1"])
    {'period': [0.01, 0.02], 'saturation': [None, 5], 'delay': [1]}
    >>> parse_implementation_axis(["substeps=4"])
    {'substeps': 4}
    """
    from bearingcert.campaigns.implemented import AXIS_FIELDS
    from bearingcert.implementation.command import parse_assignments, split_assignment

    keys = (*AXIS_FIELDS, "substeps", "continuous")
    out: dict[str, Any] = {}
    for item in items or ():
        key, raw = split_assignment(item, "KEY=V1,V2,...", keys)
        if key in out:
            raise ArgumentError(f"--impl {item!r}: {key} given twice (list its values once, "
                                "comma separated)")
        if key == "seed":
            raise ArgumentError(f"--impl {item!r}: a campaign seeds each sample's noise from "
                                "its own seed (--seed)")
        parts = raw.split(",")
        if any(not part.strip() for part in parts):
            raise ArgumentError(f"--impl {item!r}: each value must be a number, null or "
                                "true/false")
        if key == "continuous":
            values = [yaml.safe_load(part) for part in parts]
        else:  # one value at a time, as simulate's --impl KEY=VALUE reads it
            values = [parse_assignments([f"{key}={part}"])[key] for part in parts]
        if key in ("substeps", "continuous"):
            if len(values) != 1:
                raise ArgumentError(f"--impl {item!r}: {key} takes one value (it is not an "
                                    "axis)")
            out[key] = values[0]
        else:
            out[key] = values
    return out


class ImplementationAxis(Axis):
    """The sampled-data controllers: a level axis; its columns are null for the continuous
    law's samples."""

    name = "implementation"
    spec_fields = (CampaignField("implementation", CampaignImplementationSpec | None, Field(
        default=None, description="Sweep the implemented controller (sampled-data, noisy, "
        "delayed, saturated): every level runs the sampled-data loop; null: the continuous "
        "law.")),)
    kind = "level"
    fields = ("implementation",)
    columns = (Column("implementation", "int32"), Column("period", "float64"),
               Column("noise", "float64"), Column("bias", "float64"),
               Column("delay", "int32"), Column("saturation", "float64"),
               Column("noise_seed", "int64"),
               Column("saturation_duty_cycle", "float64", "run"),
               Column("rk4_stable", "bool", "run"),
               Column("intersample_excess", "float64", "run"))
    cli_options = (
        CliOption("implementation", str | None,
                  "sampled (sweep the campaign's implementation: axis, or run the spec's "
                  "implementation: section as one level) or continuous (law (3) only, ignoring "
                  "the axis)."),
        CliOption("impl", list[str] | None,
                  "An implementation axis, KEY=V1,V2,... (repeatable; period, noise, bias, "
                  "delay, saturation, and substeps=K, continuous=true), e.g. --impl "
                  "period=0.01,0.02 --impl noise=0,0.0175 --impl saturation=null,5: a grid of "
                  "sampled-data levels."))

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``--impl`` fields update the campaign section's axis field by field;
        # ``--implementation continuous`` drops the axis.
        from bearingcert.types import IMPLEMENTATION_MODES

        mode = values["implementation"]
        if mode is not None and mode not in IMPLEMENTATION_MODES:
            raise ArgumentError(f"--implementation {mode!r}: must be one of "
                                f"{', '.join(IMPLEMENTATION_MODES)}")
        axis = parse_implementation_axis(values["impl"])
        if mode == "continuous":
            if axis:
                raise ArgumentError("--impl sets an implementation axis: it cannot be "
                                    "combined with --implementation continuous")
            return options.model_copy(update={"implementation": None}), {"implementation": None}
        if not axis and mode is None:
            return options, {"implementation": None}
        current = {} if options.implementation is None else options.implementation.model_dump(
            exclude_defaults=True)
        return options, {"implementation": {**current, **axis}}

    #: The columns of :meth:`summary_rows`.
    summary_header: tuple[str, ...] = (
        "level", "point", "h (ms)", "noise (deg)", "bias (deg)", "delay", "saturation", "n",
        "P(converged) [95 % CI]", "P(conv. or bounded) [95 % CI]", "ultimate p50",
        "ultimate p5-p95", "final p50", "sat. duty", "RK4 unstable")

    def summary_rows(self, result: Any) -> list[list[str]]:
        """The implementation table: one row per implementation level and gain / speed /
        parameter point (:attr:`summary_header`).

        Parameters
        ----------
        result : CampaignResult
            The campaign.

        Returns
        -------
        list of list of str
        """
        from bearingcert.campaigns.axes import MODEL_AXES  # the registry imports this one

        plan = result.plan
        rows = []
        for im in result.implementation:
            m = plan.models[im.model]
            point = " ".join(p for axis in MODEL_AXES for p in axis.point_parts(plan, m, False))
            u = im.ultimate_error
            rows.append([
                f"I{im.implementation}", point if len(plan.models) > 1 else "-",
                f"{im.period * 1000:.4g}", f"{math.degrees(im.noise):.3g}",
                f"{math.degrees(im.bias):.3g}", str(im.delay),
                "none" if im.saturation is None else f"{im.saturation:g}", str(im.n),
                f"{im.p_converged:.3f} [{im.ci_converged[0]:.3f}, {im.ci_converged[1]:.3f}]",
                f"{im.p_bounded:.3f} [{im.ci_bounded[0]:.3f}, {im.ci_bounded[1]:.3f}]",
                _fmt(u.get("p50")), f"{_fmt(u.get('p5'))} - {_fmt(u.get('p95'))}",
                _fmt(im.final_error.get("p50")), _fmt(im.saturation_duty_cycle, 3),
                str(im.rk4_unstable)])
        return rows

    def check(self, formation: Any, options: Any) -> None:
        # The levels must resolve: a sample period, at most ``max_steps`` steps per run.
        if options.implementation is not None:
            from bearingcert.simulation.settings import resolve_settings

            self.levels(formation, options, resolve_settings(formation, horizon=options.horizon))

    def levels(self, formation: Any, options: Any, settings: Any) -> tuple[Any, ...]:
        """The implementation levels
        (:func:`~bearingcert.campaigns.implemented.implementation_levels`).

        Parameters
        ----------
        formation : Formation
            The formation.
        options : CampaignSpec
            The resolved options.
        settings : SimulationSettings
            The campaign's settings.

        Returns
        -------
        tuple of ImplementationLevel
        """
        return implementation_levels(formation, options, settings)

    def cells(self, options: Any, levels: tuple[Any, ...]) -> tuple[Any, ...]:
        """A model's implementation levels in the plan: None (the continuous law) first unless
        the axis drops it (``continuous: false``), then every level.

        Parameters
        ----------
        options : CampaignSpec
            The resolved options.
        levels : tuple of ImplementationLevel
            The levels (:meth:`levels`).

        Returns
        -------
        tuple of (ImplementationLevel or None)
        """
        with_continuous = not levels or bool(options.implementation.continuous)
        return ((None,) if with_continuous else ()) + tuple(levels)

    def plan_levels(self, formation: Any, options: Any, settings: Any,
                    reference: float) -> tuple[Any, ...]:
        # The implementation levels (:meth:`levels`).
        return self.levels(formation, options, settings)

    def level_values(self, options: Any, levels: Any) -> list[dict[str, Any]]:
        # ``implementation``: the level's index, or None for the continuous law (:meth:`cells`).
        return [{"implementation": None if c is None else c.index}
                for c in self.cells(options, levels)]

    def hash_part(self, values: Any) -> dict[str, Any]:
        # ``implementations``: the levels as plain data.
        return {"implementations": [lv.to_dict() for lv in values]}

    def job_fields(self, plan: Any, level: Any) -> tuple[dict[str, Any], str]:
        # ``implementation``: the level's controller (None: continuous); one simulator per
        # model and level
        index = level.value(self)["implementation"]
        if index is None:
            return {"implementation": None}, ""
        impl = plan.implementations[index].to_dict()
        return {"implementation": impl}, f":sampled-{impl['index']}"

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        # The sample's level, noise seed and sampled-data figures (null when continuous).
        lvl, run = sample["level"], sample["run"]
        out: dict[str, Any] = {"implementation": None if lvl is None else int(lvl.index)}
        for k in ("period", "noise", "bias", "delay", "saturation"):
            out[k] = None if lvl is None else getattr(lvl, k)
        out["noise_seed"] = sample["noise_seed"]
        out["saturation_duty_cycle"] = (None if run is None
                                        else float(run.saturation_duty_cycle))
        out["rk4_stable"] = None if run is None else run.rk4_stable
        out["intersample_excess"] = (None if run is None
                                     else finite_or_none(run.intersample_excess))
        return out

    def level_parts(self, plan: Any, level: Any) -> list[str]:
        # ``continuous`` or ``I1 (h = 10 ms, ...)`` when the plan has implementation levels.
        if not plan.implementations:
            return []
        i = level.implementation
        return ["continuous" if i is None
                else f"I{i} ({plan.implementations[i].label()})"]
