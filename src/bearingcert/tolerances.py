"""The named numerical thresholds of bearingcert, each defined once, with why.

None of these can turn an unproven claim into a certified one: the proofs
(:mod:`bearingcert.rigidity.verified`, :mod:`bearingcert.gains.apriori`,
:mod:`bearingcert.proofs.alltime`) use exact or outward-rounded arithmetic
and no tolerance. These thresholds classify *numerical evidence* (a
simulation, a float eigenvalue) and refuse degenerate input.

Examples
--------
>>> COINCIDENT_RTOL < COLLISION_RTOL
True
"""

from __future__ import annotations

__all__ = [
    "COINCIDENT_RTOL",
    "COLLISION_RTOL",
    "NULL_RTOL",
    "DIVERGENCE_FACTOR",
    "CONVERGENCE_RTOL",
    "FLOOR_FACTOR",
    "FLOOR_MAX_FRACTION",
    "FLOOR_MAX_STATES",
    "FLOOR_NEWTON_ITERATIONS",
    "FLOOR_SAMPLES",
    "ENVELOPE_SAFETY",
    "CORROBORATION_MAX_RTOL",
    "CAMPAIGN_CERTIFIED_RTOL",
    "PSI_BOUND_RTOL",
    "PAIR_SCREEN_RTOL",
    "RK4_STABILITY_LIMIT",
    "ULTIMATE_WINDOW",
    "CAS_BUDGET_S",
    "MULTIPRECISION_MIN_PREC",
    "MULTIPRECISION_MAX_PREC",
    "MULTIPRECISION_TIME_BUDGET_S",
    "PROOF_MAX_EVALUATIONS",
    "PROOF_SEARCH_TIME_S",
    "PROOF_TIME_BUDGET_S",
    "PATTERN_MAX_EDGES",
    "PATTERN_PENALTIES",
    "PATTERN_PRACTICAL_K",
    "PREFIX_BALL_MARGIN",
    "PREFIX_MAX_STEP",
    "PREFIX_MAX_T",
    "PREFIX_TIME_BUDGET_S",
    "PREFIX_MAX_ATTEMPTS",
    "PREFIX_INPUT_RATE",
    "PREFIX_STEP_GROWTH",
    "PREFIX_CONTROL_STEP",
    "PREFIX_CRAWL",
    "PREFIX_SLIDING_XI",
    "PREFIX_NORMAL_SPREAD",
    "LEADER_ENUMERATION_MAX",
    "LEADER_DENSE_MAX",
    "LEADER_BATCH_BYTES",
    "LEADER_BOUND_RTOL",
    "DESIGN_B_MAX_SHRINK",
]

#: Two points closer than ``COINCIDENT_RTOL * max(1, max |coordinate|)`` are the
#: same point: a bearing between them is undefined (bad input in a spec, an ``x0``
#: or a graph). Relative to the coordinates' magnitude, a few hundred ulps.
COINCIDENT_RTOL = 1e-12

#: Two neighbours closer than ``COLLISION_RTOL`` times the shortest target edge
#: have collided: the integration stops there and the run is a failure.
COLLISION_RTOL = 1e-6

#: A float ``lambda_min(B_ff) <= NULL_RTOL * ||B_ff||`` is *numerically* singular:
#: evidence only (which vectors to try, which followers look free); the verdict
#: "not unique" needs an exactly verified null vector (:mod:`bearingcert.rigidity.singular`).
NULL_RTOL = 1e-11

#: A simulation has diverged when ``||e||`` exceeds this factor times ``max(||e(0)||, 1)``.
DIVERGENCE_FACTOR = 10.0

#: Fixed leaders have converged (in simulation) when
#: ``||e(T)|| <= max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR floor(T))``
#: (:mod:`bearingcert.checks.convergence`: the one definition).
CONVERGENCE_RTOL = 1e-3
#: Allowance on the regularisation floor (the frozen-time equilibrium's distance from the
#: target) in the convergence test: the run follows the moving equilibrium with a small lag
#: (paper-case1: within 2 % at t = 30), and a sampled-data run adds its own.
FLOOR_FACTOR = 2.0
#: The floor is sought within this fraction of the shortest target edge (farther, Newton's
#: method has left the target's neighbourhood: no floor).
FLOOR_MAX_FRACTION = 0.1
#: Largest number of follower coordinates for which the floor is computed (a dense Newton step).
FLOOR_MAX_STATES = 600
#: Newton iterations allowed per sample time of the floor.
FLOOR_NEWTON_ITERATIONS = 40
#: Sample times of the floor over a run (linear in between).
FLOOR_SAMPLES = 32

#: Factor on the integrator's tolerances (``rtol ||e|| + atol sqrt(n p)``) allowed
#: when the simulation is compared with a proven envelope (corroboration only).
ENVELOPE_SAFETY = 10.0

#: Loosest integrator ``rtol`` for which a simulation can corroborate a proof: with a
#: looser one the allowed error, ``ENVELOPE_SAFETY rtol ||e||``, would be too wide for the
#: comparison to mean anything, and the corroboration is inconclusive.
CORROBORATION_MAX_RTOL = 1e-3


#: A campaign decides whether a start lies in the certified ball from floats when
#: ``||e(0)||`` is farther than this relative margin from the ball's radius, and calls
#: the exact rational certificate (:func:`bearingcert.proofs.ball.compensation_free_certificate`)
#: inside the margin; the float shortcut is then never the deciding step near the boundary.
CAMPAIGN_CERTIFIED_RTOL = 1e-9

#: A campaign sample respects the spec's bound when the sampled ``max ||psi_i|| / psitilde``
#: is at most ``1 + PSI_BOUND_RTOL`` (the float evaluation's rounding; evidence only: the
#: proof of Assumption 1 is the interval-arithmetic one).
PSI_BOUND_RTOL = 1e-9

#: A campaign record's closest pair of robots is searched on squared distances summed in
#: one fixed order, then decided on the record's own formula among the (time, pair) entries
#: within this relative margin of the smallest: two sums of the same ``p`` squares in another
#: order differ by a few ulps (1e-15), far inside it, so no entry that can be the smallest
#: is left out (speed only: the recorded value is the record's formula's).
PAIR_SCREEN_RTOL = 1e-9

#: Classical RK4 is stable for ``h lambda`` on the negative real axis down to about -2.785
#: (``|R(z)| <= 1``); the sampled-data loop estimates ``h_sub * rho`` between samples (rho a
#: local Lipschitz estimate of ``psi`` from its stages) and flags substeps above this limit
#: as too long for ``psi`` (evidence about the integration, never about the law).
RK4_STABILITY_LIMIT = 2.785

#: The *ultimate* error of a run (implemented against continuous law): ``max ||e(t)||`` over
#: the last ``ULTIMATE_WINDOW`` fraction of the horizon, where a noisy run sits on its floor.
ULTIMATE_WINDOW = 0.1

#: Wall-time budget (seconds) of one computer-algebra call a verdict depends on (sympy's
#: ``limit``, ``integrate``, ``simplify``, exact null spaces, ``nsimplify``), enforced by
#: :func:`bearingcert.symbolic.cas.cas_call`: a call that takes longer is a failed step
#: ("not proven", inconclusive), never a hang. Overridden by ``cas_budget(seconds)`` or the
#: environment variable ``BEARINGCERT_CAS_BUDGET_S``. It cannot certify anything: a step
#: that ran out of time is simply not proven.
CAS_BUDGET_S = 10.0

#: The multi-precision uniqueness test (:mod:`bearingcert.rigidity.multiprecision`: a ball
#: Cholesky of ``B_ff - delta I`` in arb) starts at ``MULTIPRECISION_MIN_PREC`` bits and
#: doubles the precision while a pivot ball still contains 0, up to
#: ``MULTIPRECISION_MAX_PREC`` bits or until ``MULTIPRECISION_TIME_BUDGET_S`` seconds are
#: spent (checked before each factorisation). Limits of effort only: a bound is proven by the
#: ball arithmetic at whatever precision it resolves, and one that does not resolve is
#: "not proven".
MULTIPRECISION_MIN_PREC = 64
MULTIPRECISION_MAX_PREC = 4096
MULTIPRECISION_TIME_BUDGET_S = 30.0

#: Budget of interval box evaluations of one all-time branch and bound
#: (:mod:`bearingcert.proofs.alltime`: Assumption 1 per follower group, and per follower
#: when a group is not proved at once). Settable per spec (``proof: {max_evaluations: N}``)
#: and per run (``bearingcert certify --proof-budget N``). A limit of effort only: a box is
#: proved by outward-rounded interval arithmetic whatever the budget, and a proof that does
#: not finish within it is "not proven" (inconclusive), never certified.
PROOF_MAX_EVALUATIONS = 4000

#: Effort (seconds of the thread's CPU time, :func:`bearingcert.symbolic.cas.search_clock`:
#: a loaded machine does not move where it binds) of one rigorous search (an all-time branch
#: and bound, a rigorous sup over t >= 0, a verified tail majorant) and of all of one
#: certificate's searches together (:func:`bearingcert.symbolic.cas.search_time_budget`). Limits of effort,
#: as PROOF_MAX_EVALUATIONS: a box is proved whatever the budget; a search cut short by
#: the clock is "not proven" (a sup is then only looser, still rigorous), never certified.
#: They bound the cost of expressions whose every interval evaluation is expensive
#: (e.g. a bound 0.1*exp(-t)*cosh(t*sin(t))), which an evaluation count cannot.
PROOF_SEARCH_TIME_S = 20.0
PROOF_TIME_BUDGET_S = 60.0

#: The sliding-pattern certificate examines every subset of the follower edges up to this
#: many edges (2^17 sets); beyond it says "not attempted" (never a partial search).
PATTERN_MAX_EDGES = 17

#: Penalties t of the verified test B_ff + t B_ff(Z) >= m I (powers of two: exact scaling).
PATTERN_PENALTIES = (2.0**6, 2.0**12, 2.0**20)

#: Near-sliding thresholds ||xi_k||^2 < K eps tried by the regularised law's practical bound.
PATTERN_PRACTICAL_K = (1.0, 4.0, 16.0, 64.0)

#: The validated transient (:mod:`bearingcert.proofs.prefix`) aims at the ball of radius
#: (1 - PREFIX_BALL_MARGIN) times the pattern-certified radius: T is the first time after which
#: the numerical trajectory stays inside it (the enclosure at T must then lie inside the
#: certified radius itself, which is what is proven).
PREFIX_BALL_MARGIN = 0.1
#: Largest validation step of the enclosure (its defect bound is of second order in the step).
PREFIX_MAX_STEP = 1e-3
#: The enclosure is not attempted past this time (a limit of effort, never of rigour).
PREFIX_MAX_T = 20.0
#: Step attempts (validated or rejected) of one enclosure: the work limit, which binds before the
#: wall-time budget below on any machine that is not heavily loaded, so where an enclosure stops
#: is the same on every run (the shipped cases stop far earlier, at their sliding onsets).
PREFIX_MAX_ATTEMPTS = 3000
#: The validation step's size follows the error it lets in: the comparison system's input bound
#: g (per unit time) is aimed at ``abs + rel * width`` (the width the enclosure carries); a
#: proven step letting in more than 8 times that is taken again shorter. A choice of the step,
#: never a proof step (every step is checked); deterministic, so where an enclosure stops on the
#: attempt budget does not depend on the machine.
PREFIX_INPUT_RATE = (1e-5, 0.05)
#: ... and a step should widen the enclosure's box by at most this fraction (more than 8 times
#: it is taken again shorter): the step follows an inherent growth (a sliding edge's approach)
#: instead of adding to it. A choice of the step, never a proof step.
PREFIX_STEP_GROWTH = 0.02
#: The two rules above shrink no step below this (only a step that cannot be proven is halved
#: further): a change of coordinates widens the box by an amount no step size removes.
PREFIX_CONTROL_STEP = 1e-6
#: The enclosure stops early (and says why) when it crawls: once the mean progress per attempt
#: over the last ``window`` attempts would need more than ``factor`` times the whole attempt
#: budget to reach T. Reads only the attempts' times, never wall time, so where it stops is the
#: same on every machine. Measured (window 300): bipyramid-3d (steps down to 1e-8) crosses 100 at
#: attempt 856, t = 0.00162 (it spent all 3000, 34 s, to reach 0.00165); passed onsets peak at
#: 39 (paper-case1's first) and 16 (the triangle from (3.5, 2.5)).
PREFIX_CRAWL = (300, 100.0)
#: An edge whose bearing error along the enclosure's centre is below this norm is carried by its
#: normal coordinate and a scalar nonlinear comparison (the sliding-aware step, docs/theory.md
#: section 16.5): a choice of coordinates, never a proof step (every choice is checked).
PREFIX_SLIDING_XI = 0.05
#: The normal coordinate's upper and lower functions (docs/theory.md 16.9) take the fewest
#: linear pieces per step (1, 4 or 16) whose estimated loss to the pieces' slopes (first
#: order in the step) is within this fraction of the bounds' spread at the step's start: a
#: choice of tightness, never a proof step.
PREFIX_NORMAL_SPREAD = 0.0001
#: Effort (seconds of the thread's CPU time, not wall time: a loaded machine does not move where
#: it binds) of one validated transient; when spent it stops and says where ("not proven"): a
#: safety net, the attempt budget and the crawl rule bind first on every shipped formation.
PREFIX_TIME_BUDGET_S = 90.0

#: Leader selection (:mod:`bearingcert.design.leaders`) is exact — every one of the
#: ``C(n, K)`` leader sets evaluated — when there are at most this many sets; beyond,
#: greedy with single swaps and a proven upper bound (the gap reported). Measured:
#: 12,650 sets of order ``p (n - K) = 42`` in 2 s (batched ``eigvalsh``).
LEADER_ENUMERATION_MAX = 20_000

#: Largest ``p n`` for leader selection: it works on the dense bearing Laplacian
#: (every candidate set is a principal submatrix, decomposed densely; the greedy
#: decomposes about ``(K + 2K) n`` of them). Measured on a loaded 2-core machine:
#: ``n = 150``, ``p = 2``, ``K = 3`` in 52 s; ``n = 300`` (``p n = 600``), ``K = 2`` took 9 minutes.
LEADER_DENSE_MAX = 400

#: Memory per batch of stacked ``B_ff`` submatrices handed to ``eigvalsh`` (bytes).
LEADER_BATCH_BYTES = 32 * 2**20

#: The leader-selection upper bound (Cauchy interlacing, a theorem) is evaluated with a
#: float ``eigvalsh`` of ``B``; it is raised by ``LEADER_BOUND_RTOL * ||B||_inf`` to
#: cover LAPACK's backward error (``O(N u ||B||)``), so it is an upper bound up to that
#: float evaluation, not a verified one; the chosen set's own ``lambda_min`` is
#: bounded below rigorously (:mod:`bearingcert.rigidity.verified`).
LEADER_BOUND_RTOL = 1e-12

#: The gain design for moving leaders caps ``b`` so that Theorem 2's set fits in the
#: ball of radius ``||e(0)||`` (``rho(||e(0)||) <= ||e(0)||``); the cap is computed in
#: floats and shrunk by this relative amount, so that designed gains on the cap still
#: pass the exact check (:func:`bearingcert.gains.apriori.check_condition`), which alone
#: decides whether they certify the start.
DESIGN_B_MAX_SHRINK = 1e-9
