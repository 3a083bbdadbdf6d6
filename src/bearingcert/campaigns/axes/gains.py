"""The gains axis: the ``(a, b)`` points of ``campaign: gains:`` (``--gains``,
``--gain-points``)."""

from __future__ import annotations

from typing import Any

from bearingcert.campaigns.axes.base import Axis, CliOption, Column, parse_floats
from bearingcert.campaigns.sampling import gain_points
from bearingcert.errors import ArgumentError

__all__ = ["GainsAxis", "parse_gains"]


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


class GainsAxis(Axis):
    """The gain points (:func:`bearingcert.campaigns.sampling.gain_points`); the spec's gains
    without a sweep."""

    name = "gains"
    spec_field = "gains"
    kind = "model"
    columns = (Column("a", "float64"), Column("b", "float64"))
    fields = ("a", "b")
    cli_options = (
        CliOption("gains", str | None, "Gain grid a1:a2:k,b1:b2:k (or a box a1:a2,b1:b2 with "
                  "--gain-points)."),
        CliOption("gain_points", int | None, "Random gain points in the --gains box."))

    def from_cli(self, values: dict[str, Any], options: Any) -> tuple[Any, dict[str, Any]]:
        # ``gains`` from --gains (and --gain-points).
        gains, points = values["gains"], values["gain_points"]
        if points is not None and gains is None:
            raise ArgumentError("--gain-points needs --gains a1:a2,b1:b2 (the box)")
        return options, {"gains": None if gains is None else parse_gains(gains, points)}

    def nominal(self, formation: Any) -> dict[str, Any]:
        a, b = formation.gains
        return {"a": a, "b": b}

    def model_values(self, formation: Any, options: Any) -> list[dict[str, Any]]:
        points = gain_points(None if options.gains is None else options.gains.model_dump(),
                             options.seed, formation.gains)
        return [{"a": float(a), "b": float(b)} for a, b in points]

    def simulator_part(self, model: dict[str, Any], law: Any, runtime_parameters: bool) -> str:
        # Of the gains only whether ``b = 0`` (both gains for a law without runtime gains).
        a, b = law.effective_gains(float(model["a"]), float(model["b"]))
        return ("b=0" if b == 0.0 else "b!=0") if law.runtime_gains else f"a={a!r},b={b!r}"

    def apply(self, spec: dict[str, Any], model: dict[str, Any]) -> None:
        spec["gains"] = {"a": float(model["a"]), "b": float(model["b"])}

    def record(self, job: dict[str, Any], sample: dict[str, Any]) -> dict[str, Any]:
        return {"a": float(job["model"]["a"]), "b": float(job["model"]["b"])}

    def point_parts(self, plan: Any, point: Any, verbose: bool) -> list[str]:
        # ``a = 1, b = 2`` or ``a=1 b=2``.
        return [f"a = {point.a:g}, b = {point.b:g}" if verbose else
                f"a={point.a:g} b={point.b:g}"]

    def varies(self, plan: Any) -> bool:
        return len({(m.a, m.b) for m in plan.models}) > 1
