"""The campaign's axes, one object per dimension (:class:`~bearingcert.campaigns.axes.base.Axis`).

:data:`AXES` lists them in record order; the plan, the worker, the store and the report
iterate over it. Adding a dimension is a module here with its :class:`Axis` and its entry
in the registry (:func:`register`, which also declares the axis's keys of the spec's
``campaign:`` section to :mod:`bearingcert.model.spec`; a built-in axis is registered
below). :data:`AXES`, :data:`MODEL_AXES`, :data:`LEVEL_AXES` and :data:`MODEL_FIELDS` are
live views of the registry: an axis registered later (a plug-in, a test) is seen wherever
they are iterated, and a campaign ships it to its Dask workers (:func:`user_axes`,
:func:`ensure_axes`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from bearingcert.campaigns.axes.base import SLOTS, Axis, Column, finite_or_none
from bearingcert.campaigns.axes.gains import GainsAxis
from bearingcert.campaigns.axes.implementation import ImplementationAxis
from bearingcert.campaigns.axes.parameters import ParametersAxis, parameter_ranges
from bearingcert.campaigns.axes.radii import RadiiAxis
from bearingcert.campaigns.axes.speeds import SpeedsAxis
from bearingcert.errors import ArgumentError
from bearingcert.model.spec import register_campaign_field, unregister_campaign_field

__all__ = ["SLOTS", "Axis", "Column", "finite_or_none", "parameter_ranges", "RADII",
           "GAINS", "SPEEDS", "PARAMETERS", "IMPLEMENTATION", "AXES", "MODEL_AXES",
           "LEVEL_AXES", "MODEL_FIELDS", "BUILTIN_AXES", "register", "unregister", "user_axes",
           "ensure_axes"]

#: The registered axes, in record order.
_REGISTRY: list[Axis] = []


class _View(Sequence[Any]):
    """A live, read-only sequence over the registry (``select`` picks its items)."""

    def __init__(self, select: Callable[[], tuple[Any, ...]]) -> None:
        self._select = select

    def __getitem__(self, index: Any) -> Any:
        return self._select()[index]

    def __len__(self) -> int:
        return len(self._select())

    def __iter__(self) -> Iterator[Any]:
        return iter(self._select())

    def __add__(self, other: Any) -> tuple[Any, ...]:
        return self._select() + tuple(other)

    def __eq__(self, other: object) -> bool:
        return tuple(self) == (tuple(other) if isinstance(other, Sequence) else other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(self._select())


def register(axis: Axis) -> Axis:
    """Register an axis after the registered ones (its columns follow theirs in each slot; a
    model axis varies slowest of the model axes) and declare its keys of the ``campaign:``
    section (:attr:`~bearingcert.campaigns.axes.base.Axis.spec_fields`).

    Parameters
    ----------
    axis : Axis
        The axis (its :attr:`~bearingcert.campaigns.axes.base.Axis.name` not yet registered).

    Returns
    -------
    Axis
        The axis.

    Raises
    ------
    ArgumentError
        When an axis of that name is registered, or one of its keys is declared already.
    """
    if any(a.name == axis.name for a in _REGISTRY):
        raise ArgumentError(f"a campaign axis named {axis.name!r} is registered already")
    declared: list[str] = []
    try:
        for field in axis.spec_fields:
            declared.append(register_campaign_field(field).name)
    except ArgumentError:
        for name in declared:
            unregister_campaign_field(name)
        raise
    _REGISTRY.append(axis)
    return axis


def unregister(axis: Axis) -> None:
    """Remove a registered axis and its keys of the ``campaign:`` section.

    Parameters
    ----------
    axis : Axis
        The axis.
    """
    _REGISTRY.remove(axis)
    for field in axis.spec_fields:
        unregister_campaign_field(field.name)


#: The radii (the innermost level axis).
RADII = register(RadiiAxis())
#: The gain points.
GAINS = register(GainsAxis())
#: The leader-speed factors.
SPEEDS = register(SpeedsAxis())
#: The dynamics parameter points.
PARAMETERS = register(ParametersAxis())
#: The sampled-data levels.
IMPLEMENTATION = register(ImplementationAxis())
#: Every axis, in record order (the columns of one slot follow this order).
AXES: Sequence[Axis] = _View(lambda: tuple(_REGISTRY))
#: The model axes: the models are their product, the first varying fastest.
MODEL_AXES: Sequence[Axis] = _View(lambda: tuple(a for a in _REGISTRY if a.kind == "model"))
#: The :class:`~bearingcert.campaigns.plan.ModelPoint` fields the model axes set, in order.
MODEL_FIELDS: Sequence[str] = _View(lambda: tuple(f for a in MODEL_AXES for f in a.fields))
#: The level axes (the radii, the implementation levels).
LEVEL_AXES: Sequence[Axis] = _View(lambda: tuple(a for a in _REGISTRY if a.kind == "level"))
#: The names of the axes bearingcert itself registers.
BUILTIN_AXES = frozenset(a.name for a in _REGISTRY)


def user_axes() -> tuple[Axis, ...]:
    """The axes registered in this process beyond the built-in ones, in order.

    A campaign ships them with every batch to its Dask workers (spawned processes that never
    ran the script or test module that registered them).

    Returns
    -------
    tuple of Axis

    Examples
    --------
    >>> all(a.name not in BUILTIN_AXES for a in user_axes())
    True
    """
    return tuple(a for a in _REGISTRY if a.name not in BUILTIN_AXES)


def ensure_axes(axes: Sequence[Axis]) -> None:
    """Register axes shipped from another process (a campaign's client), in their order,
    replacing none.

    Parameters
    ----------
    axes : sequence of Axis
        The axes (:func:`user_axes` of the client).
    """
    names = {a.name for a in _REGISTRY}
    for axis in axes:
        if axis.name not in names:
            register(axis)
