"""The gains axis: the ``(a, b)`` points of ``campaign: gains:`` (``--gains``,
``--gain-points``)."""

from __future__ import annotations

from typing import Any

from bearingcert.campaigns.axes.base import Axis, Column
from bearingcert.campaigns.sampling import gain_points

__all__ = ["GainsAxis"]


class GainsAxis(Axis):
    """The gain points (:func:`bearingcert.campaigns.sampling.gain_points`); the spec's gains
    without a sweep."""

    name = "gains"
    spec_field = "gains"
    kind = "model"
    columns = (Column("a", "float64"), Column("b", "float64"))
    fields = ("a", "b")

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
