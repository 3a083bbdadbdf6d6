"""The simulation's settings: the spec's ``simulation`` section updated by overrides.

:class:`SimulationSettings` is the spec model
:class:`bearingcert.model.spec.SimulationSpec` itself — one object, declared,
defaulted and validated in one place. :func:`resolve_settings` combines a
formation's settings, an optional settings object and keyword overrides
(keywords win) and validates the result; an unknown keyword is an
:class:`~bearingcert.errors.ArgumentError`, never silently ignored.

Examples
--------
>>> from bearingcert.model import load_formation
>>> f = load_formation("paper-case1")
>>> s = resolve_settings(f, horizon=10, points=101)
>>> s.integrator, s.horizon, s.points, s.regularization
('cvodes', 10.0, 101, 1e-06)
>>> resolve_settings(f, horizn=10)
Traceback (most recent call last):
...
bearingcert.errors.ArgumentError: unknown simulation setting 'horizn' (did you mean 'horizon'?)
"""

from __future__ import annotations

import difflib
from typing import Any

import pydantic

from bearingcert.errors import ArgumentError
from bearingcert.model.formation import Formation
from bearingcert.model.spec import SimulationSpec

__all__ = ["SimulationSettings", "SETTING_NAMES", "resolve_settings", "split_overrides"]

#: The one settings object of a simulation (the spec's ``simulation`` model).
SimulationSettings = SimulationSpec

#: Every simulation setting's name.
SETTING_NAMES: tuple[str, ...] = tuple(SimulationSpec.model_fields)


def _unknown(name: str, known: tuple[str, ...], what: str) -> ArgumentError:
    near = difflib.get_close_matches(name, known, n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else f" (known: {', '.join(known)})"
    return ArgumentError(f"unknown {what} {name!r}{hint}")


def split_overrides(overrides: dict[str, Any], known: tuple[str, ...] = SETTING_NAMES,
                    what: str = "simulation setting") -> dict[str, Any]:
    """Check that every keyword is a known setting; drop the ``None`` ones.

    Parameters
    ----------
    overrides : dict
        Keyword overrides as passed by a caller.
    known : tuple of str
        The accepted names.
    what : str
        What a name is, for the error message.

    Returns
    -------
    dict
        The overrides that are not None.

    Raises
    ------
    ArgumentError
        For an unknown name, with the nearest known one.
    """
    for name in overrides:
        if name not in known:
            raise _unknown(name, known, what)
    return {k: v for k, v in overrides.items() if v is not None}


def resolve_settings(
    formation: Formation,
    settings: SimulationSettings | None = None,
    **overrides: Any,
) -> SimulationSettings:
    """Combine the spec's settings, a settings object and keyword overrides, validated.

    Parameters
    ----------
    formation : Formation
        The formation; its ``simulation`` section is the base.
    settings : SimulationSettings, optional
        Replaces the spec's section as the base.
    **overrides
        Any field of :class:`SimulationSettings` (``horizon``, ``rtol``, ``law``
        ...); ``None`` keeps the base value. Keywords win over ``settings``.

    Returns
    -------
    SimulationSettings

    Raises
    ------
    ArgumentError
        For an unknown keyword, or a value out of range (naming the setting).
    """
    base = formation.simulation if settings is None else settings
    if not isinstance(base, SimulationSpec):
        raise ArgumentError(f"settings must be a SimulationSettings, not {type(base).__name__}")
    updates = split_overrides(overrides)
    if not updates:
        _check_consistent(base)
        return base
    try:
        out = SimulationSpec.model_validate({**base.model_dump(), **updates})
    except pydantic.ValidationError as err:
        first = err.errors()[0]
        name = ".".join(str(p) for p in first.get("loc", ())) or "settings"
        value = updates.get(name, first.get("input"))
        msg = first.get("msg", "invalid").removeprefix("Value error, ")
        raise ArgumentError(f"simulation setting {name!r} = {value!r}: {msg}") from None
    _check_consistent(out)
    return out


def _check_consistent(s: SimulationSettings) -> None:
    if s.integrator == "cvode" and s.newton != "direct":
        raise ArgumentError("newton = 'gmres' (Jacobian-free) is CasADi's cvodes/idas variant; "
                            "the cvode back end always uses the exact Jacobian (GMRES "
                            "preconditioned by its factors): use integrator 'casadi-cvodes'")
    if s.integrator in ("rk", "collocation"):
        total = s.steps_per_interval * (s.points - 1)
        if total > s.max_steps:
            raise ArgumentError(f"the fixed-step method would take {total} steps, more than "
                                f"max_steps = {s.max_steps}")
