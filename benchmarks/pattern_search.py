"""Time the sliding-pattern search (issue 19 budgets) beside a plain NumPy brute force.

    python benchmarks/pattern_search.py [names...]

For each formation: the proven search (:func:`bearingcert.proofs.pattern.pattern_data`,
verified Cholesky per pattern, batched) and, side by side, what a user would write instead:
a float loop over every subset with an SVD kernel per subset (no proof). Prints the
patterns, kappa_P(0), kappa_P at r_sigma, both times and their ratio. Budgets from the
issue: paper-case1 (m_f = 14) under 2 s, a 17-edge 3-D cube under 10 s.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from bearingcert.proofs.ball import follower_edges
from bearingcert.proofs.pattern import pattern_data
from bearingcert.rigidity import analyze_rigidity
from bearingcert.model import load_formation


def brute_force(f, r: float) -> float:
    """kappa_P(r) in floats: every subset, its kernel by SVD (the NumPy way; no proof)."""
    X, p, nl = f.targets, f.dimension, f.n_leaders
    nf = f.n - nl
    N = p * nf
    idx, both = follower_edges(f)
    C, s = [], []
    for k in idx.tolist():
        t, h = f.edges[k]
        y = X[h] - X[t]
        z = y / np.linalg.norm(y)
        P = np.eye(p) - np.outer(z, z)
        Ck = np.zeros((p, N))
        if h >= nl:
            Ck[:, (h - nl) * p:(h - nl + 1) * p] += P
        if t >= nl:
            Ck[:, (t - nl) * p:(t - nl + 1) * p] -= P
        C.append(Ck)
        s.append(np.linalg.norm(y))
    s, c = np.array(s), np.where(both, math.sqrt(2), 1.0)
    B = sum(Ck.T @ Ck for Ck in C)
    yhat = max((s + c * r) ** 2 / (2 * s + c * r))
    best = 0.0
    for bits in range(2 ** len(C) - 1):
        Z = [k for k in range(len(C)) if bits >> k & 1]
        if Z:
            _, sv, vt = np.linalg.svd(np.vstack([C[k] for k in Z]))
            Q = vt[int((sv > 1e-9).sum()):].T
        else:
            Q = np.eye(N)
        if Q.shape[1] == 0:
            continue
        mu = np.linalg.eigvalsh(Q.T @ B @ Q)[0]
        nZ = sum(np.linalg.norm(Q[i * p:(i + 1) * p]) > 1e-9 for i in range(nf))
        sig = sum(2 * s[k] - c[k] * r for k in range(len(C)) if k not in Z)
        best = max(best, nZ * yhat / (mu * sig))
    return best


def main(names: list[str]) -> None:
    for name in names or ["square", "triangle-constant", "paper-case1", "cube-3d"]:
        f = load_formation(name)
        lam = analyze_rigidity(f).lambda_min_lower_bound
        t0 = time.perf_counter()
        d = pattern_data(f, lam)
        proven = time.perf_counter() - t0
        if not d.attempted:
            print(f"{name}: {d.reason}")
            continue
        t0 = time.perf_counter()
        k_float = brute_force(f, 0.0)
        plain = time.perf_counter() - t0
        print(f"{name}: m_f = {d.m_f}, {d.patterns} sliding sets; kappa_P(0) <= {d.kappa(0.0):.6g} "
              f"(NumPy float {k_float:.6g}), kappa_P(r_sigma) <= {d.kappa(d.r_sigma):.6g}; "
              f"n_Z {'exact' if d.supports_exact else 'bounded by n_f'}; proven search "
              f"{proven:.2f} s, NumPy brute force {plain:.2f} s (ratio {plain / proven:.1f}x)",
              flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
