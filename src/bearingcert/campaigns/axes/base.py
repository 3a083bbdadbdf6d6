"""The campaign axis: one object per dimension of a campaign's grid.

An :class:`Axis` carries all a dimension adds to a campaign, so that adding one is its module
(and its test): the keys of the spec's ``campaign:`` section its levels come from
(:attr:`Axis.spec_fields`: each a :class:`~bearingcert.model.spec.CampaignField` with its
pydantic type, default, description and check against the rest of the spec; registering the
axis declares them to :mod:`bearingcert.model.spec`, which validates a spec file's section,
its options' attributes and the JSON schema with them), its command-line options
(:attr:`Axis.cli_options`, parsed by :meth:`Axis.from_cli`), its levels, its part of a
model's plain data and of the worker's simulator key, its record columns (:class:`Column`,
placed in one of the record's slots: ``start`` after ``seed``, ``point`` after ``sampling``,
``run`` after ``bound_respected``), the values it writes into a sample's record, and its
parts of a point's or a level's label in the summary, the report and the figures. A *model
axis* (``kind = "model"``: gains, speeds, parameters) sets fields of a
:class:`~bearingcert.campaigns.plan.ModelPoint`; the models are the product of the model
axes, the first registered varying fastest. A *level axis* (``kind = "level"``: the radii,
the implementation levels) sets fields of a :class:`~bearingcert.campaigns.plan.Level`: a
model's levels are the product of the level axes' values (:meth:`Axis.level_values`, the
first registered varying fastest), and each axis may split the model's samples among its
values (:meth:`Axis.share`: the radii do). An override inherits its base method's docstring
(its parameters documented once).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bearingcert.errors import ArgumentError
from bearingcert.jsonutil import dumps
from bearingcert.model.spec import CampaignField

__all__ = ["SLOTS", "Column", "CliOption", "Axis", "finite_or_none", "parse_floats"]

#: Where an axis's record columns go: after ``seed``, after ``sampling``, after
#: ``bound_respected`` (:data:`bearingcert.campaigns.store.RECORD_FIELDS`).
SLOTS: tuple[str, ...] = ("start", "point", "run")


def finite_or_none(v: Any) -> float | None:
    """A record's float: None for a missing or non-finite value.

    Parameters
    ----------
    v : float or None
        The value.

    Returns
    -------
    float or None

    Examples
    --------
    >>> finite_or_none(float("nan")), finite_or_none(2)
    (None, 2.0)
    """
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def parse_floats(text: str, what: str = "value") -> list[float]:
    """Parse a comma-separated list of finite numbers (``"0.1,0.2,0.5"``).

    Parameters
    ----------
    text : str
        The list.
    what : str
        What the numbers are, for the error message.

    Returns
    -------
    list of float

    Raises
    ------
    ArgumentError
        For an empty list or an entry that is not a finite number.

    Examples
    --------
    >>> parse_floats("0.1, 0.2,1")
    [0.1, 0.2, 1.0]
    """
    out = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            value = float(part)
        except ValueError:
            raise ArgumentError(f"{what} {part!r} is not a number (in {text!r})") from None
        if not math.isfinite(value):
            raise ArgumentError(f"{what} {part!r} is not finite (in {text!r})")
        out.append(value)
    if not out:
        raise ArgumentError(f"no {what} given")
    return out


@dataclass(frozen=True)
class CliOption:
    """One ``bearingcert campaign`` option an axis declares (the command line builds its
    options from the registered axes').

    Attributes
    ----------
    name : str
        The parameter's name (``gain_points`` is ``--gain-points``).
    annotation : object
        Its type (``str | None``, ``int | None``, ``list[str] | None`` ...; default None).
    help : str
        Its help text.
    """

    name: str
    annotation: Any
    help: str


@dataclass(frozen=True)
class Column:
    """One record column an axis adds.

    Attributes
    ----------
    name : str
        The record key (and the Parquet column, but for ``parameters``).
    arrow : str
        Its Arrow type (``string``, ``int32``, ``int64``, ``float64``, ``bool``,
        ``list<float64>``, or ``parameters``: one ``param_<name>`` column per dynamics
        parameter).
    slot : str
        Where it goes in the record (:data:`SLOTS`).
    """

    name: str
    arrow: str
    slot: str = "point"


class Axis:
    """A campaign dimension (subclass it and register the instance in
    :data:`bearingcert.campaigns.axes.AXES`).

    Attributes
    ----------
    name : str
        The axis's name.
    spec_fields : tuple of CampaignField
        The keys of the spec's ``campaign:`` section its levels come from (attributes of the
        options, keywords of :func:`~bearingcert.campaigns.spec.resolve_campaign`), declared
        when the axis is registered.
    kind : str
        ``model`` (it sets :class:`~bearingcert.campaigns.plan.ModelPoint` fields) or
        ``level`` (it sets :class:`~bearingcert.campaigns.plan.Level` fields: a model's
        levels are the level axes' product).
    columns : tuple of Column
        The record columns it adds.
    fields : tuple of str
        The :class:`~bearingcert.campaigns.plan.ModelPoint` fields a model axis sets, or the
        :class:`~bearingcert.campaigns.plan.Level` fields a level axis sets.
    level_slot : str
        Where a level axis's fields go in a level's plain data: ``start`` after the level's
        ``model``, ``end`` after its own data (the layout of the first campaigns: the radii
        ``start``, the implementation level ``end``).
    affects_proof : bool
        A model axis whose value changes the start-independent proof (the proof is
        shared by the models that agree on every such axis).
    """

    name: str = ""
    spec_fields: tuple[CampaignField, ...] = ()
    kind: str = "model"
    columns: tuple[Column, ...] = ()
    fields: tuple[str, ...] = ()
    level_slot: str = "end"
    affects_proof: bool = False
    cli_options: tuple[CliOption, ...] = ()

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        """The campaign options from this axis's command-line options
        (:attr:`cli_options`, parsed and checked here).

        Parameters
        ----------
        values : dict
            Every :attr:`cli_options` name's value (None: not given).
        options : CampaignSpec
            The options so far (the spec's ``campaign`` section).

        Returns
        -------
        options : CampaignSpec
            The options (replaced when an option drops part of the section).
        overrides : dict
            Campaign option overrides (None values keep the base's).

        Raises
        ------
        ArgumentError
            For an option's bad value, or options that do not go together.
        """
        return options, {}

    def nominal(self, formation: Any) -> dict[str, Any]:
        """The :attr:`fields` of the spec's own model (its gains, speed 1, nominal parameters).

        Parameters
        ----------
        formation : Formation
            The formation.

        Returns
        -------
        dict
        """
        return {}

    def check(self, formation: Any, options: Any) -> None:
        """Check the resolved options against the formation (beyond the checks of its
        :attr:`spec_fields`, :func:`bearingcert.model.formation.check_campaign`).

        Parameters
        ----------
        formation : Formation
            The formation.
        options : CampaignSpec
            The resolved options.

        Raises
        ------
        ArgumentError
            When the options do not fit the spec.
        """

    def model_values(self, formation: Any, options: Any) -> list[dict[str, Any]]:
        """A model axis's values: each the :class:`ModelPoint` fields it sets.

        Parameters
        ----------
        formation : Formation
            The formation.
        options : CampaignSpec
            The resolved options.

        Returns
        -------
        list of dict
        """
        return [{}]

    def plan_levels(self, formation: Any, options: Any, settings: Any,
                    reference: float) -> Any:
        """A level axis's levels in the plan (what :meth:`hash_part` and
        :meth:`level_values` receive).

        Parameters
        ----------
        formation : Formation
            The formation.
        options : CampaignSpec
            The resolved options.
        settings : SimulationSettings
            The campaign's settings.
        reference : float
            The radius the automatic radii are scaled to.

        Returns
        -------
        object
        """
        return ()

    def level_values(self, options: Any, levels: Any) -> list[dict[str, Any]]:
        """A level axis's values at every model: each the :class:`Level` fields it sets
        (:attr:`fields`).

        Parameters
        ----------
        options : CampaignSpec
            The resolved options.
        levels : object
            The axis's levels in the plan (:meth:`plan_levels`).

        Returns
        -------
        list of dict
        """
        return [{}]

    def share(self, samples: int, index: int, count: int) -> int:
        """A level axis's share of a cell's samples at its ``index``-th value (by default all
        of them: every value gets the samples).

        Parameters
        ----------
        samples : int
            The samples of the cell (per model, and per value of the axes registered later).
        index : int
            The value's index (:meth:`level_values`).
        count : int
            The number of values.

        Returns
        -------
        int
        """
        return samples

    def from_data(self, model: dict[str, Any]) -> dict[str, Any]:
        """An axis's value (its :attr:`fields`) read from a model's or a level's plain data.

        Parameters
        ----------
        model : dict
            :meth:`ModelPoint.to_dict`'s data (``campaign-plan.json``'s ``models``), or
            :meth:`Level.to_dict`'s for a level axis.

        Returns
        -------
        dict
        """
        return {f: model[f] for f in self.fields}

    def to_data(self, value: dict[str, Any]) -> dict[str, Any]:
        """An axis's value as plain data: its part of :meth:`ModelPoint.to_dict` (and so
        of ``campaign-plan.json``, the plan's ``config_hash`` and every batch's task), or of
        :meth:`Level.to_dict` for a level axis.

        Parameters
        ----------
        value : dict
            The axis's value (:meth:`from_data`).

        Returns
        -------
        dict
        """
        return {f: value[f] for f in self.fields}

    def simulator_part(self, model: dict[str, Any], law: Any, runtime_parameters: bool) -> str:
        """A model axis's part of the key of a worker's continuous-law simulator: the models
        whose keys agree share one simulator. By default each value gets its own (the safe
        choice for a value that changes the closed loop).

        Parameters
        ----------
        model : dict
            The model's plain data (:meth:`ModelPoint.to_dict`).
        law : ControlLaw
            The campaign's law.
        runtime_parameters : bool
            The dynamics parameters are runtime parameters of the simulator.

        Returns
        -------
        str
        """
        return dumps(self.to_data(self.from_data(model)), indent=None)

    def apply(self, spec: dict[str, Any], model: dict[str, Any]) -> None:
        """Set a model axis's value in the spec of one model (in place).

        Parameters
        ----------
        spec : dict
            A copy of the spec as plain data.
        model : dict
            :meth:`ModelPoint.to_dict`'s data.
        """

    def hash_part(self, values: Any) -> dict[str, Any]:
        """A level axis's part of the plan's ``config_hash`` (it decides resume).

        A new axis adds nothing at its default, so that earlier campaigns keep their hash.

        Parameters
        ----------
        values : object
            The axis's levels in the plan.

        Returns
        -------
        dict
        """
        return {}

    def job_fields(self, plan: Any, level: Any) -> tuple[dict[str, Any], str]:
        """What a level axis adds to a batch's task, and to its worker's runtime key.

        Parameters
        ----------
        plan : CampaignPlan
            The plan.
        level : Level
            The batch's level.

        Returns
        -------
        fields : dict
            Added to :meth:`CampaignPlan.job`'s data.
        key : str
            Appended to the runtime key (the worker builds one simulator per key).
        """
        return {}, ""

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        """The values of this axis's columns in one sample's record.

        Parameters
        ----------
        job : dict
            The batch's plain data (:meth:`CampaignPlan.job`).
        sample : dict
            What the worker knows of the sample: ``level`` (the implementation level or
            None), ``run`` (the sampled-data run or None), ``noise_seed``.

        Returns
        -------
        dict
            One value per :attr:`columns` name.
        """
        return {}

    def point_parts(self, plan: Any, point: Any, verbose: bool) -> list[str]:
        """This axis's part of a model point's label.

        Parameters
        ----------
        plan : CampaignPlan
            The plan.
        point : ModelPoint or LevelSummary
            The point (its axes' fields as attributes: ``a``, ``b``, ``speed``,
            ``parameters`` ...).
        verbose : bool
            ``a = 1, b = 2`` (figures) rather than ``a=1 b=2`` (tables).

        Returns
        -------
        list of str
        """
        return []

    def varies(self, plan: Any) -> bool:
        """Whether the level table names this axis's value (it takes several).

        Parameters
        ----------
        plan : CampaignPlan
            The plan.

        Returns
        -------
        bool
        """
        return False

    def level_parts(self, plan: Any, level: Any) -> list[str]:
        """This axis's part of a level's row in the level table (``point`` column).

        Parameters
        ----------
        plan : CampaignPlan
            The plan.
        level : LevelSummary
            The level's statistics.

        Returns
        -------
        list of str
        """
        return self.point_parts(plan, level, False) if self.varies(plan) else []

    def proof_parts(self, plan: Any, point: Any) -> list[str]:
        """This axis's part of the label of a start-independent proof (:attr:`affects_proof`).

        Parameters
        ----------
        plan : CampaignPlan
            The plan.
        point : ModelPoint
            The point.

        Returns
        -------
        list of str
        """
        return []
