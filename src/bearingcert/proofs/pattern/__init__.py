"""The sliding-pattern certificate: exponential convergence under law (3) while bearing errors slide.

Law (3) drives a bearing error ``xi_k`` to zero in finite time and then slides there
(docs/theory.md section 9a); the edge's compensation is lost while it slides. Inside the
ball ``||e|| <= r < r_sigma`` the sliding set ``Z`` is exactly the set of follower edges with
``P_k (e_j - e_i) = 0`` (section 15.1), so while ``Z`` slides the error lies in
``N(Z) = ker B_ff(Z)``. On that subspace the a-term is at least ``mu_Z = lambda_min(B_ff|N(Z))
>= lambda`` and only the followers that move in ``N(Z)`` see the disturbance, so (section 15.2)

    dV/dt <= -alpha_Z(r) V,    alpha_Z(r) = a mu_Z / Yhat(r) - n_Z / (b Sigma_{E_f \\ Z}(r)),

and the certificate needs ``a b > kappa_P(r) = max_Z n_Z Yhat(r) / (mu_Z Sigma_{E_f \\ Z}(r))``.
It does not use ``psitilde`` at all (a constant or growing bound is fine), only Assumption 1
on the ball.

What is proven and how (no float is taken as exact):

- ``mu_Z >= m`` by a verified Cholesky (Rump) of ``B_ff + t B_ff(Z) - m I`` for a power of two
  ``t``, with a rigorous bound of the distance of the float matrix from the exact one
  (targets enclosed, every rounding of the assembly bounded): for ``e`` in ``N(Z)`` the
  penalty vanishes, so ``e^T B_ff e >= m ||e||^2``. No kernel, rank or eigenvector is
  decided in floats; where the check fails ``mu_Z >= lambda`` (proven) is used.
- ``n_Z`` exactly over ``QQ`` when the targets are rational (``python-flint`` ``fmpq_mat``
  row reduction of the edges' constraint rows); otherwise the bound ``n_Z <= n_f``.
- ``Yhat`` and ``Sigma`` from proven enclosures of ``||y*_k||``; every float operation of the
  final comparisons is widened by its rounding-error bound.

Every subset ``Z`` of ``E_f`` other than ``E_f`` itself is examined (``E_f`` slides only at
``e = 0``: ``B_ff`` is proven nonsingular); with more than
:data:`~bearingcert.tolerances.PATTERN_MAX_EDGES` follower edges the search is not attempted
and says so.

The regularised law (what is simulated, ``eps > 0``) gets the practical version (section
15.3): on the annulus ``R <= ||e|| <= r`` let ``Z`` be the edges with ``||xi_k||^2 < K eps``;
then ``e^T B_ff(Z) e < K eps W_Z`` and the same verified penalty gives
``e^T B_ff e >= (m_t - t K eps W_Z / R^2) ||e||^2``, the other edges keep the fraction
``K / (K + 1)`` of their compensation, and ``||e(t)|| <= max(R, ||e(0)|| exp(-alpha t / 2))``
for all ``t >= 0``. Section 15.5 (:mod:`~bearingcert.proofs.pattern.linear`) keeps the
near-sliding edges' linear gain ``b psitilde^2 / eps`` instead; the smaller ``R`` of the two
bounds is reported, with the bound that proved it (``practical_method``).

Examples
--------
>>> from bearingcert.model import load_formation
>>> from bearingcert.rigidity import analyze_rigidity
>>> f = load_formation("square")
>>> data = pattern_data(f, analyze_rigidity(f).lambda_min_lower_bound)
>>> data.attempted, data.patterns, round(data.kappa(0.0), 3)
(True, 31, 0.707)
"""

from bearingcert.proofs.pattern.certificate import PatternCertificate, pattern_certificate
from bearingcert.proofs.pattern.linear import LinearRate, linear_rate_function
from bearingcert.proofs.pattern.search import PATTERN_METHOD, PatternData, pattern_data

__all__ = [
    "PATTERN_METHOD",
    "PatternData",
    "PatternCertificate",
    "pattern_data",
    "pattern_certificate",
    "LinearRate",
    "linear_rate_function",
]
