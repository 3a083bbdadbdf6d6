"""Monte Carlo campaigns on Dask: the empirical basin of attraction beside the certified one.

A campaign draws thousands of starts around ``x*`` (on spheres or in balls
of given radii), optionally over gain points, leader-speed factors and
members of the dynamics class (the spec's declared ``parameters``),
simulates each with one reusable :class:`~bearingcert.simulation.Simulator`
per worker and model, and reports the convergence probability per level with
exact Clopper–Pearson intervals beside the certified radii. Any start the
proof covers whose run contradicts it is a loud failure.

Modules: :mod:`~bearingcert.campaigns.spec` (options),
:mod:`~bearingcert.campaigns.sampling` (seeded draws),
:mod:`~bearingcert.campaigns.certified` (what the proof covers),
:mod:`~bearingcert.campaigns.plan`, :mod:`~bearingcert.campaigns.worker`,
:mod:`~bearingcert.campaigns.store`, :mod:`~bearingcert.campaigns.execution` (Dask),
:mod:`~bearingcert.campaigns.stats`, :mod:`~bearingcert.campaigns.result`,
:mod:`~bearingcert.campaigns.figures`, :mod:`~bearingcert.campaigns.report`,
:mod:`~bearingcert.campaigns.api`.
"""

from bearingcert.lazy import lazy_exports as _lazy_exports

#: The public names, re-exported lazily from their modules (importing them pulls in Dask,
#: pyarrow and the proofs, so that ``bearingcert.campaigns.axes``, which a spec's
#: ``campaign:`` section needs, loads the axes alone).
_LAZY = {
    "campaign": "bearingcert.campaigns.api",
    "campaign_dir": "bearingcert.campaigns.api",
    "replay": "bearingcert.campaigns.api",
    "resolve_campaign": "bearingcert.campaigns.spec",
    "CampaignResult": "bearingcert.campaigns.result",
    "LevelSummary": "bearingcert.campaigns.result",
    "ReplayResult": "bearingcert.campaigns.result",
    "WorstCase": "bearingcert.campaigns.result",
}


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY, globals())

__all__ = [*_LAZY]
