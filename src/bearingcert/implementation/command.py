"""The logic of ``bearingcert simulate SPEC --implementation sampled``.

The command line passes its options through: ``--implementation`` (the
mode, ``continuous`` or ``sampled``), any number of ``--impl KEY=VALUE``
overrides of the ``implementation:`` section (``--impl period=0.02 --impl
noise=0.0175 --impl saturation=null``) and its simulation options. Values
are read as YAML scalars (numbers, ``null``); a bad key or value is an
``ArgumentError`` (exit 2, one line), as a bad spec is for ``validate``.

Examples
--------
>>> parse_assignments(["period=0.02", "saturation=null", "delay=2"])
{'period': 0.02, 'saturation': None, 'delay': 2}
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, get_args

import yaml

from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.implementation.model import IMPLEMENTATION_FIELDS
from bearingcert.implementation.sampled import SampledRun, simulate_sampled
from bearingcert.model.formation import Formation
from bearingcert.tolerances import RK4_STABILITY_LIMIT
from bearingcert.types import FloatArray, ImplementationMode

__all__ = [
    "SampledCommandResult",
    "parse_assignments",
    "sampled_command",
    "sampled_lines",
    "split_assignment",
]


def split_assignment(item: str, form: str, keys: Sequence[str]) -> tuple[str, str]:
    """Split one ``--impl`` item at its first ``=`` into the key (stripped) and the raw value.

    Parameters
    ----------
    item : str
        The ``--impl`` value.
    form : str
        The expected form, named in the error (``"KEY=VALUE"``).
    keys : sequence of str
        The keys the error lists.

    Returns
    -------
    tuple of str
        ``(key, raw)``.

    Raises
    ------
    ArgumentError
        For an item without ``=`` or with an empty key.

    Examples
    --------
    >>> split_assignment(" period =0.02", "KEY=VALUE", ["period"])
    ('period', '0.02')
    """
    key, sep, raw = str(item).partition("=")
    key = key.strip()
    if not sep or not key:
        raise ArgumentError(f"--impl {item!r}: expected {form} (keys: {', '.join(keys)})")
    return key, raw


def parse_assignments(items: Sequence[str] | None) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` overrides of the ``implementation:`` section.

    Parameters
    ----------
    items : sequence of str or None
        The ``--impl`` values.

    Returns
    -------
    dict
        Field name to value (YAML scalars: numbers, ``null``, strings).

    Raises
    ------
    ArgumentError
        For an item without ``=``, an unknown field or a value that is not a scalar.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, raw = split_assignment(item, "KEY=VALUE", IMPLEMENTATION_FIELDS)
        if key not in IMPLEMENTATION_FIELDS:
            import difflib

            near = difflib.get_close_matches(key, IMPLEMENTATION_FIELDS, n=1)
            hint = f"did you mean {near[0]!r}?" if near else \
                f"known: {', '.join(IMPLEMENTATION_FIELDS)}"
            raise ArgumentError(f"--impl {item!r}: unknown implementation setting {key!r} ({hint})")
        try:
            value = yaml.safe_load(raw) if raw.strip() else None
        except yaml.YAMLError:
            raise ArgumentError(f"--impl {item!r}: cannot read the value {raw!r}") from None
        if isinstance(value, (dict, list)):
            raise ArgumentError(f"--impl {item!r}: the value must be a number or null")
        out[key] = value
    return out


@dataclass(frozen=True, eq=False)
class SampledCommandResult:
    """What ``simulate --implementation sampled`` prints and decides its exit code from.

    Attributes
    ----------
    run : SampledRun
        The sampled-data run.
    report : TrajectoryReport
        The same trajectory checks as a continuous run.
    figures : dict
        The sampled run's own figures (:meth:`SampledRun.to_dict`).
    text : str
        The lines printed after the common summary.
    """

    run: SampledRun
    report: Any
    figures: dict[str, Any]
    text: str

    @property
    def trajectory(self) -> Any:
        """The run's trajectory."""
        return self.run.trajectory


def sampled_lines(run: SampledRun) -> str:
    """The sampled run's figures as the command prints them.

    Parameters
    ----------
    run : SampledRun
        The run.

    Returns
    -------
    str
        Lines ending with a newline.
    """
    from bearingcert.implementation.compare import describe_implementation

    impl = run.implementation
    between = (f"{run.substeps} RK4 substeps each" if run.integrator != "exact-flow"
               else "exact flow between samples")
    sat = (f"saturation duty cycle {run.saturation_duty_cycle:.3g} (samples with a saturated "
           f"follower: {run.saturation_any:.3g})" if impl.saturation is not None
           else "no saturation")
    lines = [
        f"  implemented: {describe_implementation(impl)}; {run.samples} samples, {between} "
        f"(kernels {run.kernels}), loop {run.wall_time_s:.3g} s",
        f"  between samples: ||e|| rises at most {run.intersample_excess:.3g} above its sample "
        f"values; a follower moves at most {run.max_intersample_motion:.3g} per period",
        f"  inputs: peak ||u_i|| {run.max_input:.4g} (the law asked "
        f"{run.max_unsaturated_input:.4g}); {sat}",
    ]
    if run.stiffness is not None:
        ok = run.rk4_stable
        lines.append(f"  RK4 between samples: max h_sub rho = {run.stiffness:.3g} "
                     + ("(stable)" if ok else
                        f"> {RK4_STABILITY_LIMIT:g}: substeps too long for psi, use substeps >= "
                        f"{math.ceil(run.substeps * run.stiffness / RK4_STABILITY_LIMIT)}"))
    return "\n".join(lines) + "\n"


def sampled_command(formation: Formation, mode: str | None, assignments: Sequence[str] | None,
                    *, x0: FloatArray | None = None, out: str | None = None,
                    simulation: dict[str, Any] | None = None) -> SampledCommandResult | None:
    """Run ``simulate --implementation MODE`` when the mode is ``sampled``.

    Parameters
    ----------
    formation : Formation
        The formation.
    mode : str or None
        ``continuous`` or ``sampled`` (None: ``continuous``).
    assignments : sequence of str or None
        ``--impl KEY=VALUE`` overrides.
    x0 : ndarray, optional
        Initial positions.
    out : str, optional
        Save the trajectory (``.npz``; the part before a failure too).
    simulation : dict, optional
        The command's simulation options (None values are not given); the
        integrator options (``integrator``, ``rtol`` ...) are refused.

    Returns
    -------
    SampledCommandResult or None
        None for the continuous mode (the command runs the continuous law).

    Raises
    ------
    ArgumentError
        For a bad mode, ``--impl`` without ``sampled``, or a bad setting.
    IntegrationError
        When the sampled run fails (the partial trajectory is saved first).
    """
    modes = get_args(ImplementationMode)
    chosen = "continuous" if mode is None else str(mode)
    if chosen not in modes:
        raise ArgumentError(f"--implementation {mode!r}: must be one of {', '.join(modes)}")
    if chosen == "continuous":
        if assignments:
            raise ArgumentError("--impl sets the implemented controller: it needs "
                                "--implementation sampled")
        return None
    impl = parse_assignments(assignments)
    sim = {k: v for k, v in (simulation or {}).items() if v is not None}
    from bearingcert.checks.trajectory import analyze_trajectory

    try:
        run = simulate_sampled(formation, x0=x0, **sim, **impl)
    except IntegrationError as err:
        if out and err.partial is not None:
            err.partial.save(out)
        raise
    if out:
        run.trajectory.save(out)
    report = analyze_trajectory(run.trajectory, formation)
    return SampledCommandResult(run=run, report=report, figures=run.to_dict(),
                                text=sampled_lines(run))
