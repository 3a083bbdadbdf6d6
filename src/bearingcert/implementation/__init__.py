"""The law as robots run it: sampled-data control with bearing noise, bias, delay, saturation.

The spec's ``implementation:`` section
(:class:`~bearingcert.model.spec.ImplementationSpec`) describes the digital
controller; :mod:`~bearingcert.implementation.model` says what its fields
mean (the measurement model), :mod:`~bearingcert.implementation.sampled`
integrates the sampled-data loop (:func:`simulate_sampled`,
:class:`SampledSimulator`; the controller in
:mod:`~bearingcert.implementation.controller`, the loop in
:mod:`~bearingcert.implementation.loop`, the run in
:mod:`~bearingcert.implementation.result`), :mod:`~bearingcert.implementation.compare` holds
it against the continuous law for ``certify`` (evidence beside the verdict,
never part of it), and :mod:`~bearingcert.implementation.command` is the
logic of ``bearingcert simulate --implementation sampled``.
"""

from __future__ import annotations

from bearingcert.implementation.model import resolve_implementation
from bearingcert.implementation.sampled import (
    SampledController,
    SampledRun,
    SampledSimulator,
    SampleRecord,
    simulate_sampled,
)

__all__ = [
    "SampledController",
    "SampledRun",
    "SampledSimulator",
    "SampleRecord",
    "resolve_implementation",
    "simulate_sampled",
]
