"""Measure codac's validated integrator (CtcLohner) on the far-start prefix (issue 20, stage 2).

    pip install codac        # not a bearingcert dependency: a measurement only
    python benchmarks/prefix_codac.py [eps] [dt]

The one-follower triangle of ``formations/triangle-constant.yaml`` started far outside
``r_sigma = 1.8028`` (follower at (3.5, 2.5), ``||e(0)|| = 2.69``), the regularised law with the
spec's psi (time as a third state). Prints, for growing horizons, whether CtcLohner finds an
enclosure, its width and the time taken, beside a float reference (SciPy Radau, rtol 1e-10):
the first sliding onset (``min ||xi_k|| < 1e-5``) and the time the trajectory enters
``r_sigma`` (where the ball certificates take over).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

A, B, PSIT = 1.0, 10.0, 0.5
S = math.sqrt(3.25)
ZS = [(1 / S, 1.5 / S), (-1 / S, 1.5 / S)]
LEADERS = [(0.0, 0.0), (2.0, 0.0)]
X0 = (3.5, 2.5)


def reference(eps: float, horizon: float = 1.0):
    """Float reference: first sliding onset and entry into r_sigma."""
    zs = [np.array(z) for z in ZS]
    ls = [np.array(p) for p in LEADERS]

    def xis(p):
        return [(p - q) / np.linalg.norm(p - q) - z for q, z in zip(ls, zs)]

    def rhs(t, X):
        p = X[:2]
        u = np.zeros(2)
        for xi in xis(p):
            u -= A * xi + B * PSIT ** 2 * xi / (xi @ xi + eps)
        return [u[0] + 0.3 * math.sin(p[0] + t), u[1] + 0.3 * math.cos(p[1])]

    sol = solve_ivp(rhs, (0, horizon), list(X0), method="Radau", rtol=1e-10, atol=1e-12,
                    dense_output=True, max_step=1e-3)
    tt = np.linspace(0, horizon, 20001)
    m = np.array([min(np.linalg.norm(xi) for xi in xis(sol.sol(t)[:2])) for t in tt])
    e = np.array([np.linalg.norm(sol.sol(t)[:2] - np.array([1.0, 1.5])) for t in tt])
    return float(tt[np.argmax(m < 1e-5)]), float(tt[np.argmax(e < S)]), sol


def lohner(eps: float, horizon: float, dt: float):
    from codac import (AnalyticFunction, CtcLohner, IntervalVector, SlicedTube, TimePropag,
                       VectorVar, cos, create_tdomain, sin, sqrt)

    X = VectorVar(3)
    x, y, t = X[0], X[1], X[2]
    ux = uy = 0
    for (lx, ly), (zx, zy) in zip(LEADERS, ZS):
        dx, dy = x - lx, y - ly
        n = sqrt(dx * dx + dy * dy)
        xix, xiy = dx / n - zx, dy / n - zy
        q = xix * xix + xiy * xiy + eps
        ux = ux - (A * xix + B * PSIT * PSIT * xix / q)   # the follower is the edges' head
        uy = uy - (A * xiy + B * PSIT * PSIT * xiy / q)
    f = AnalyticFunction([X], [ux + 0.3 * sin(x + t), uy + 0.3 * cos(y), 1.0])
    tube = SlicedTube(create_tdomain([0.0, horizon], dt), IntervalVector(3))
    tube.set(IntervalVector([[X0[0], X0[0]], [X0[1], X0[1]], [0, 0]]), 0.0)
    t0 = time.perf_counter()
    try:
        tube = CtcLohner(f).contract(tube, TimePropag.FWD)
    except RuntimeError as err:
        return None, time.perf_counter() - t0, str(err)
    return tube(horizon), time.perf_counter() - t0, ""


def main() -> None:
    eps = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-6
    dt = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-4
    onset, entry, sol = reference(eps)
    print(f"reference (Radau): first sliding onset t = {onset:.4f}, enters r_sigma at t = "
          f"{entry:.4f}")
    for horizon in (0.04, 0.08, 0.095, 0.2):
        box, sec, err = lohner(eps, horizon, dt)
        if box is None:
            print(f"CtcLohner eps = {eps:g}, dt = {dt:g}, [0, {horizon}]: FAILED after {sec:.1f} s "
                  f"({err})")
            break
        ref = sol.sol(horizon)[:2]
        inside = all(box[i].lb() <= ref[i] <= box[i].ub() for i in range(2))
        print(f"CtcLohner eps = {eps:g}, dt = {dt:g}, [0, {horizon}]: {sec:.1f} s, box {box}, "
              f"reference inside: {inside}")


if __name__ == "__main__":
    main()
