"""A campaign's options: the spec's ``campaign`` section updated by overrides, validated.

The options are the spec model :class:`bearingcert.model.spec.CampaignSpec`
itself (declared, defaulted and validated once, like the simulation's
settings): the keys every campaign has, and those the registered axes declare
(:attr:`~bearingcert.campaigns.axes.base.Axis.spec_fields`, validated with them
through :func:`~bearingcert.model.spec.campaign_model`). :func:`resolve_campaign`
combines a formation's ``campaign``
section (or the defaults), an optional options object and keyword overrides
(keywords win); an unknown keyword or a bad value is an
:class:`~bearingcert.errors.ArgumentError` naming the option. The command
line's strings (``--gains a1:a2:k,b1:b2:k``, ``--radii 0.1,0.2``,
``--impl period=0.01,0.02``) are parsed by the axes that declare those options
(:attr:`~bearingcert.campaigns.axes.base.Axis.cli_options`): :func:`parse_gains`,
:func:`parse_floats` and :func:`parse_implementation_axis` live with them and are
re-exported here.

Examples
--------
>>> from bearingcert.model import load_formation
>>> f = load_formation("square")
>>> opts = resolve_campaign(f, samples=40, radii=[0.2, 0.4])
>>> opts.samples, opts.radii, opts.sampling, opts.batch_size
(40, [0.2, 0.4], 'sphere', 50)
>>> resolve_campaign(f, sampels=3)
Traceback (most recent call last):
...
bearingcert.errors.ArgumentError: unknown campaign option 'sampels' (did you mean 'samples'?)
"""

from __future__ import annotations

from typing import Any

import pydantic

from bearingcert.campaigns.axes import AXES
from bearingcert.campaigns.axes.base import parse_floats
from bearingcert.campaigns.axes.gains import parse_gains
from bearingcert.campaigns.axes.implementation import parse_implementation_axis
from bearingcert.errors import ArgumentError, SpecError
from bearingcert.simulation.settings import split_overrides
from bearingcert.model.formation import Formation, check_campaign
from bearingcert.model.spec import CampaignSpec, campaign_model

__all__ = ["CampaignOptions", "option_names", "resolve_campaign", "parse_gains", "parse_floats",
           "parse_implementation_axis"]

#: The one options object of a campaign (the spec's ``campaign`` model).
CampaignOptions = CampaignSpec


def option_names() -> tuple[str, ...]:
    """Every campaign option's name: the ``campaign:`` section's keys, the registered axes'
    included, in the section's order.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> option_names()[:5]
    ('samples', 'radii', 'levels', 'max_radius_factor', 'sampling')
    """
    return tuple(campaign_model().model_fields)


def resolve_campaign(
    formation: Formation,
    options: CampaignSpec | None = None,
    **overrides: Any,
) -> CampaignSpec:
    """Combine the spec's ``campaign`` section, an options object and keyword overrides.

    Parameters
    ----------
    formation : Formation
        The formation; its ``campaign`` section (or the defaults) is the base.
    options : CampaignSpec, optional
        Replaces the spec's section as the base.
    **overrides
        Any key of the ``campaign:`` section (:func:`option_names`: ``samples``,
        ``radii``, ``gains``, ``seed`` ..., an axis's own); ``None`` keeps the base value.
        A section of its own (``gains``, ``implementation``) may be a dict or its model
        (:class:`~bearingcert.campaigns.axes.gains.CampaignGainsSpec`,
        :class:`~bearingcert.campaigns.axes.implementation.CampaignImplementationSpec`);
        it replaces the base's as a whole.

    Returns
    -------
    CampaignSpec
        Validated, with the checks that need the rest of the spec (each key's
        :attr:`~bearingcert.model.spec.CampaignField.check`: speed factors need moving
        leaders; parameter sampling needs parameters; then every axis's
        :meth:`~bearingcert.campaigns.axes.base.Axis.check`: the
        implementation axis needs a sample period and at most ``max_steps``
        steps per run).

    Raises
    ------
    ArgumentError
        For an unknown option or a value out of range.
    """
    base = formation.spec.campaign if options is None else options
    if base is None:
        base = CampaignSpec()
    if not isinstance(base, CampaignSpec):
        raise ArgumentError(f"options must be a CampaignSpec, not {type(base).__name__}")
    updates = split_overrides(overrides, option_names(), "campaign option")
    for key, value in updates.items():
        if isinstance(value, pydantic.BaseModel):
            updates[key] = value.model_dump()
    try:
        out = CampaignSpec.model_validate({**base.model_dump(), **updates})
    except pydantic.ValidationError as err:
        first = err.errors()[0]
        loc = [str(p) for p in first.get("loc", ())]
        name = ".".join(loc) or "options"
        value = (updates.get(loc[0], first.get("input")) if len(loc) == 1
                 else first.get("input"))
        msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
        if first.get("type") == "extra_forbidden":
            msg = "unknown field"
        if msg.startswith("Input should be "):
            msg = "must be " + msg[len("Input should be "):]
        raise ArgumentError(f"campaign option {name!r} = {value!r}: {msg}") from None
    try:
        check_campaign(formation.spec.model_copy(update={"campaign": out}))
    except SpecError as err:
        raise ArgumentError(f"campaign option {err.field or ''}: {err.message}") from None
    for axis in AXES:
        axis.check(formation, out)
    return out
