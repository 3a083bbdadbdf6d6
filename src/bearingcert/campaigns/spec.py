"""A campaign's options: the spec's ``campaign`` section updated by overrides, validated.

The options are the spec model :class:`bearingcert.model.spec.CampaignSpec`
itself (declared, defaulted and validated once, like the simulation's
settings). :func:`resolve_campaign` combines a formation's ``campaign``
section (or the defaults), an optional options object and keyword overrides
(keywords win); an unknown keyword or a bad value is an
:class:`~bearingcert.errors.ArgumentError` naming the option. The command
line's strings (``--gains a1:a2:k,b1:b2:k``, ``--radii 0.1,0.2``,
``--impl period=0.01,0.02``) are parsed by :func:`parse_gains`,
:func:`parse_floats` and :func:`parse_implementation_axis`.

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

import math
from collections.abc import Sequence
from typing import Any

import pydantic
import yaml

from bearingcert.campaigns.axes import AXES
from bearingcert.errors import ArgumentError, SpecError
from bearingcert.simulation.settings import split_overrides
from bearingcert.model.formation import Formation, check_campaign
from bearingcert.model.spec import CampaignSpec

__all__ = ["CampaignOptions", "OPTION_NAMES", "resolve_campaign", "parse_gains", "parse_floats",
           "parse_implementation_axis"]

#: The one options object of a campaign (the spec's ``campaign`` model).
CampaignOptions = CampaignSpec

#: Every campaign option's name.
OPTION_NAMES: tuple[str, ...] = tuple(CampaignSpec.model_fields)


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
        Any field of :class:`~bearingcert.model.spec.CampaignSpec` (``samples``,
        ``radii``, ``gains``, ``seed`` ...); ``None`` keeps the base value.
        ``gains`` may be a dict or a :class:`~bearingcert.model.spec.CampaignGainsSpec`,
        ``implementation`` a dict or a
        :class:`~bearingcert.model.spec.CampaignImplementationSpec` (it replaces
        the base's axis as a whole).

    Returns
    -------
    CampaignSpec
        Validated, with the checks that need the rest of the spec (speed
        factors need moving leaders; parameter sampling needs parameters; then
        every axis's :meth:`~bearingcert.campaigns.axes.base.Axis.check`: the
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
    updates = split_overrides(overrides, OPTION_NAMES, "campaign option")
    for key in ("gains", "implementation"):
        if key in updates and isinstance(updates[key], pydantic.BaseModel):
            updates[key] = updates[key].model_dump()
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
