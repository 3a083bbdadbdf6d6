"""A campaign's implementation axis: the sampled-data levels, resolved and checked.

The ``campaign:`` section's ``implementation:`` axis
(:class:`~bearingcert.campaigns.axes.implementation.CampaignImplementationSpec`) lists values
of the digital controller's parameters; :func:`implementation_levels` turns
it into the grid's levels (the cartesian product, ``period`` slowest, then
``noise``, ``bias``, ``delay``, ``saturation``), each completed by the
spec's ``implementation:`` section for the fields the axis does not list,
and validated as an :class:`~bearingcert.model.spec.ImplementationSpec`.

Every sample of such a level runs the sampled-data loop
(:class:`~bearingcert.implementation.SampledSimulator`, built once per
worker and level) from the sample's start, with the noise seed
:func:`~bearingcert.campaigns.sampling.noise_seed` of its (radius, index).
Its runs are evidence about the implemented controller: the proof is about
the continuous law (3), so a sampled run never confirms or contradicts it
(``proof_check = "not-applicable"``).

Examples
--------
>>> from bearingcert.model import load_formation
>>> from bearingcert.model.spec import CampaignSpec
>>> f = load_formation("square")
>>> opts = CampaignSpec(implementation={"period": [0.01, 0.02], "noise": [0.0, 0.01]})
>>> [(lv.period, lv.noise) for lv in implementation_levels(f, opts)]
[(0.01, 0.0), (0.01, 0.01), (0.02, 0.0), (0.02, 0.01)]
>>> implementation_levels(f, CampaignSpec(implementation={"noise": [0.0]}))
Traceback (most recent call last):
...
bearingcert.errors.ArgumentError: campaign option 'implementation': no sample period: ...
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import pydantic

from bearingcert.errors import ArgumentError
from bearingcert.model.formation import Formation
from bearingcert.model.spec import CampaignSpec, ImplementationSpec

__all__ = ["AXIS_FIELDS", "NOT_APPLICABLE", "SAMPLED_NOTE", "ImplementationLevel",
           "implementation_levels"]

#: The fields of the implementation axis, slowest first.
AXIS_FIELDS: tuple[str, ...] = ("period", "noise", "bias", "delay", "saturation")
#: ``proof_check`` of a sampled-data sample: the proof is about the continuous law.
NOT_APPLICABLE = "not-applicable"
#: ``proof_note`` of a sampled-data sample.
SAMPLED_NOTE = ("sampled-data run: evidence about the implemented controller, not part of the "
                "continuous law's certificate")


@dataclass(frozen=True)
class ImplementationLevel:
    """One point of the implementation grid: the digital controller of its samples.

    Attributes
    ----------
    index : int
        Its index in the plan.
    period : float
        The sample period ``h`` (seconds).
    noise, bias : float
        The bearings' angular noise (standard deviation) and bias (radians).
    delay : int
        The measurement delay (samples).
    saturation : float or None
        The input bound (None: none).
    substeps : int
        RK4 steps per period.
    """

    index: int
    period: float
    noise: float
    bias: float
    delay: int
    saturation: float | None
    substeps: int

    def implementation(self, seed: int) -> ImplementationSpec:
        """The controller of one sample (its noise seed set).

        Parameters
        ----------
        seed : int
            The sample's noise seed.

        Returns
        -------
        ImplementationSpec
        """
        data = {k: v for k, v in self.to_dict().items() if k != "index"}
        return ImplementationSpec.model_validate({**data, "seed": int(seed)})

    def label(self, omit: str | None = None) -> str:
        """The level in a few words: ``h = 10 ms, noise 0.5°, delay 1, |u| <= 5``.

        Parameters
        ----------
        omit : {'period', 'noise'}, optional
            Leave that field out (the other settings of a figure's line);
            without the period, the noise is named even when it is zero.

        Returns
        -------
        str

        Examples
        --------
        >>> ImplementationLevel(0, 0.01, 0.0087, 0.0, 1, 5.0, 1).label()
        'h = 10 ms, noise 0.498°, delay 1, |u| <= 5'
        >>> ImplementationLevel(0, 0.01, 0.0, 0.0, 0, None, 1).label(omit="period")
        'noise 0°'
        """
        parts = [] if omit == "period" else [f"h = {self.period * 1000:.4g} ms"]
        if omit != "noise" and (self.noise or omit == "period"):
            parts.append(f"noise {math.degrees(self.noise):.3g}°")
        if self.bias:
            parts.append(f"bias {math.degrees(self.bias):.3g}°")
        if self.delay:
            parts.append(f"delay {self.delay}")
        if self.saturation is not None:
            parts.append(f"|u| <= {self.saturation:g}")
        return ", ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Return the level as plain data.

        Returns
        -------
        dict
        """
        return {"index": self.index, "period": self.period, "noise": self.noise,
                "bias": self.bias, "delay": self.delay, "saturation": self.saturation,
                "substeps": self.substeps}


def implementation_levels(formation: Formation, options: CampaignSpec,
                          settings: Any = None) -> tuple[ImplementationLevel, ...]:
    """The implementation grid's levels (empty when the campaign has no implementation axis).

    Parameters
    ----------
    formation : Formation
        The formation; its ``implementation:`` section completes the levels.
    options : CampaignSpec
        The campaign's options.
    settings : SimulationSettings, optional
        The campaign's simulation settings: every level's ``samples x substeps``
        must not exceed their ``max_steps``.

    Returns
    -------
    tuple of ImplementationLevel

    Raises
    ------
    ArgumentError
        When no sample period is given anywhere, a level is not a valid
        controller, or a level would take more steps than ``max_steps``.
    """
    axis = options.implementation
    if axis is None:
        return ()
    section = formation.spec.implementation
    base = {} if section is None else section.model_dump()
    base.pop("seed", None)
    if axis.substeps is not None:
        base["substeps"] = axis.substeps
    if axis.period is None and "period" not in base:
        raise ArgumentError("campaign option 'implementation': no sample period: list "
                            "implementation.period values (--impl period=H1,H2) or give the "
                            "spec an 'implementation:' section")
    names = [n for n in AXIS_FIELDS if getattr(axis, n) is not None]
    out: list[ImplementationLevel] = []
    for values in itertools.product(*(getattr(axis, n) for n in names)):
        data = {**base, **dict(zip(names, values))}
        try:
            impl = ImplementationSpec.model_validate(data)
        except pydantic.ValidationError as err:  # pragma: no cover - the axis model checks first
            first = err.errors()[0]
            raise ArgumentError(f"campaign option 'implementation' level {data}: "
                                f"{first.get('msg', 'invalid')}") from None
        out.append(ImplementationLevel(len(out), float(impl.period), float(impl.noise),
                                       float(impl.bias), int(impl.delay),
                                       None if impl.saturation is None else float(impl.saturation),
                                       int(impl.substeps)))
    if settings is not None:
        from bearingcert.implementation.sampled import flow_is_exact, sampled_steps

        exact = flow_is_exact(formation)  # as the worker's loop will decide it
        for lv in out:
            n, sub = sampled_steps(float(settings.horizon), lv.period, lv.substeps, exact)
            if n * sub > settings.max_steps:
                raise ArgumentError(
                    f"campaign option 'implementation': period {lv.period:g} takes {n} samples "
                    f"x {sub} substeps = {n * sub} steps over the horizon {settings.horizon:g}, "
                    f"more than max_steps = {settings.max_steps} (raise simulation.max_steps, "
                    "or lengthen the period)")
    return tuple(out)
