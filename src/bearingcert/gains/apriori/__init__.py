"""A-priori certificates: the paper-style invariant ball (docs/theory.md, sections 6-7).

Theorems 1 and 2 need Assumptions 2 and 4 along the whole trajectory. On the
ball ``||e(t)|| <= r`` they are implied by data alone (``E_f`` = edges with
a follower, ``c_k = sqrt(2)`` between two followers, ``1`` next to a leader):

* ``||y_k|| >= sigma(r) = min_{E_f} (||y*_k|| - c_k r)`` (must be ``> 0``);
* ``||y_k|| <= Y(r) = max_{E_f} (||y*_k|| + c_k r)``;
* ``S(t) <= Sbar(r) = S* + r / sqrt(n)``.

Redoing (13)-(16) on ``E_f`` (``m_f = |E_f|``, ``n_f`` followers) gives
``dV/dt <= -(a lambda / Y - n_f / (b m_f sigma)) V`` and two sufficient
conditions, both increasing in ``r``:

* paper, corrected: ``a b > kappa_P(r) = 2 n^2 Sbar(r) / (m_f sigma(r) lambda)``
  (Theorem 2: twice that; set radius ``2 b m_f sigma vtilde / sqrt(n)``);
* sharpened: ``a b > kappa_S(r) = n_f Y(r) / (m_f sigma(r) lambda)``, rate
  ``atilde(r) = a lambda / Y(r) - n_f / (b m_f sigma(r))`` (Theorem 2:
  ``a b > 2 kappa_S(r)``, rate ``atilde - n_f / (2 b m_f sigma)``, set
  radius ``rho(r) = 2 b m_f sigma(r) vtilde / sqrt(n_f)``).

First exit: if ``||e(0)|| <= r``, the condition holds at ``r`` (and, for
moving leaders, ``rho(r) <= r``) and Assumption 1 holds on the ball for all
``t``, the ball is invariant and ``||e(t)|| <= ||e(0)|| exp(-atilde t / 2)``
(fixed leaders). The **certified radius** ``r*`` solves ``kappa(r*) = a b``.
It is found by bisection in floats and then *verified*: ``kappa(r) < a b``
is proved in exact rational arithmetic on proven enclosures (target edge
lengths from the exact targets, ``S*``, rational bounds of ``sqrt(2)``,
``sqrt(n)``, ``sqrt(n_f)``, the rigorous lower bound of ``lambda``), and the
reported ``r*`` is the verified figure (slightly below the float root).

Scope (docs/theory.md, section 9a): the proof is for law (3), on time
intervals where no ``xi_k`` on ``E_f`` is exactly 0 (law (3) is
discontinuous there and can slide); it is not a proof for the regularised
law that is simulated.

Examples
--------
>>> import numpy as np
>>> data = ball_edge_data(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]),
...                       np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]]), 2)
>>> data.m_f, data.n_followers
(5, 2)
>>> rad = certified_radius(data, 20.0, 2.0, 1 - 2 ** -0.5, condition="sharpened")
>>> round(rad.radius, 6), rad.verified
(0.657101, True)

Modules: :mod:`~bearingcert.gains.apriori.edges` (the ball's edge data and closed forms),
:mod:`~bearingcert.gains.apriori.radii` (the conditions at a radius, the certified radius),
:mod:`~bearingcert.gains.apriori.certificate` (the certificate); this package re-exports them.
"""

from __future__ import annotations

from bearingcert.gains.apriori.edges import (
    B_ZERO_REASON,
    BallEdgeData,
    ball_edge_data,
    kappa_apriori,
    rate_apriori,
    set_radius,
)
from bearingcert.gains.apriori.radii import (
    ConditionAtRadius,
    CertifiedRadius,
    check_condition,
    certified_radius,
    minimal_ball_radius,
)
from bearingcert.gains.apriori.certificate import (
    APRIORI_METHOD,
    LAW_COVERED,
    AprioriCertificate,
    apriori_certificate,
)

__all__ = [
    "APRIORI_METHOD",
    "LAW_COVERED",
    "B_ZERO_REASON",
    "BallEdgeData",
    "ConditionAtRadius",
    "CertifiedRadius",
    "AprioriCertificate",
    "ball_edge_data",
    "kappa_apriori",
    "rate_apriori",
    "set_radius",
    "check_condition",
    "certified_radius",
    "minimal_ball_radius",
    "apriori_certificate",
]
