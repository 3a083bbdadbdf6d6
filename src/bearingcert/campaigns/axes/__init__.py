"""The campaign's axes, one object per dimension (:class:`~bearingcert.campaigns.axes.base.Axis`).

:data:`AXES` lists them in record order; the plan, the worker, the store and the report
iterate over it. Adding a dimension is a module here with its :class:`Axis` and its entry
in :data:`AXES` (a model axis also needs its field in
:class:`~bearingcert.campaigns.plan.ModelPoint`).
"""

from __future__ import annotations

from bearingcert.campaigns.axes.base import SLOTS, Axis, Column, finite_or_none
from bearingcert.campaigns.axes.gains import GainsAxis
from bearingcert.campaigns.axes.implementation import ImplementationAxis
from bearingcert.campaigns.axes.parameters import ParametersAxis, parameter_ranges
from bearingcert.campaigns.axes.radii import RadiiAxis
from bearingcert.campaigns.axes.speeds import SpeedsAxis

__all__ = ["SLOTS", "Axis", "Column", "finite_or_none", "parameter_ranges", "RADII",
           "GAINS", "SPEEDS", "PARAMETERS", "IMPLEMENTATION", "AXES", "MODEL_AXES",
           "LEVEL_AXES", "MODEL_FIELDS"]

#: The radii (the innermost level axis).
RADII = RadiiAxis()
#: The gain points.
GAINS = GainsAxis()
#: The leader-speed factors.
SPEEDS = SpeedsAxis()
#: The dynamics parameter points.
PARAMETERS = ParametersAxis()
#: The sampled-data levels.
IMPLEMENTATION = ImplementationAxis()
#: Every axis, in record order (the columns of one slot follow this order).
AXES: tuple[Axis, ...] = (RADII, GAINS, SPEEDS, PARAMETERS, IMPLEMENTATION)
#: The model axes: the models are their product, the first varying fastest.
MODEL_AXES: tuple[Axis, ...] = tuple(a for a in AXES if a.kind == "model")
#: The :class:`~bearingcert.campaigns.plan.ModelPoint` fields the model axes set, in order.
MODEL_FIELDS: tuple[str, ...] = tuple(f for a in MODEL_AXES for f in a.fields)
#: The level axes (the radii, the implementation levels).
LEVEL_AXES: tuple[Axis, ...] = tuple(a for a in AXES if a.kind == "level")
