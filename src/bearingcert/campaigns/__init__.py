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

from __future__ import annotations

from bearingcert.campaigns.api import campaign, campaign_dir, replay
from bearingcert.campaigns.result import CampaignResult, LevelSummary, ReplayResult, WorstCase
from bearingcert.campaigns.spec import resolve_campaign

__all__ = [
    "campaign",
    "campaign_dir",
    "replay",
    "resolve_campaign",
    "CampaignResult",
    "LevelSummary",
    "ReplayResult",
    "WorstCase",
]
