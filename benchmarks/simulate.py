"""Benchmark: CasADi CVODES against SciPy solve_ivp on the closed loop (11).

Runs side by side in one process, same tolerances (from the spec), same
regularisation, over 10 s:

- paper-case1: CasADi CVODES (one call) vs SciPy LSODA and BDF (BDF with
  the Jacobian's sparsity pattern; LSODA's interface cannot use it);
- grid-1000 (the shipped generated formation, n = 1,000): CasADi CVODES
  with the sparse direct solver and with Jacobian-free GMRES, and SciPy
  BDF with the sparsity pattern (skip it with --no-scipy-large).

Prints wall times (the integrator's own), steps, speed-up ratios and the
final-error agreement. Goals: paper-case1 >= 20x faster than the best SciPy
method with final errors agreeing to 1e-4; n = 1,000 over 10 s in < 30 s.

Usage: python benchmarks/simulate.py [--horizon 10] [--no-large] [--no-scipy-large]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bearingcert.simulation import simulate
from bearingcert.simulation.scipy_backend import simulate_scipy
from bearingcert.spec import load_formation, shipped_formations


def _row(label: str, traj, total: float) -> None:
    st = traj.stats
    print(f"  {label:<28} integrator {st.wall_time_s:9.4f} s  (total {total:8.3f} s)  "
          f"steps {st.steps:7d}  rhs {st.rhs_evaluations!s:>7}  jac {st.jacobian_evaluations!s:>6}"
          f"  ||e(T)|| {traj.final_error:.6e}")


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def bench_case(name: str, horizon: float, scipy_methods, casadi_variants, repeat: int = 1):
    """Run the CasADi variants and SciPy methods on one formation and print a table."""
    f = load_formation(name)
    s = f.simulation
    print(f"\n{name}: n = {f.n}, m = {f.m}, horizon {horizon:g}, rtol {s.rtol:g}, "
          f"atol {s.atol:g}, eps {s.regularization:g}")
    results = {}
    for label, kwargs in casadi_variants:
        best = None
        for _ in range(repeat):
            traj, total = _timed(simulate, f, horizon=horizon, **kwargs)
            if best is None or traj.stats.wall_time_s < best[0].stats.wall_time_s:
                best = (traj, total)
        results[label] = best
        _row(label, *best)
    for method in scipy_methods:
        traj, total = _timed(simulate_scipy, f, method, horizon=horizon)
        results[f"scipy {method}"] = (traj, total)
        _row(f"scipy {method}", traj, total)
    ref_label = casadi_variants[0][0]
    ref = results[ref_label][0]
    scipy_best = min((results[f"scipy {m}"][0].stats.wall_time_s, m) for m in scipy_methods) \
        if scipy_methods else None
    for label, (traj, _) in results.items():
        if label == ref_label:
            continue
        dx = np.abs(traj.x[-1] - ref.x[-1]).max()
        de = abs(traj.final_error - ref.final_error)
        ratio = traj.stats.wall_time_s / ref.stats.wall_time_s
        print(f"  {label:<28} vs {ref_label}: time ratio {ratio:7.1f}x, "
              f"|x(T) diff| {dx:.2e}, |final error diff| {de:.2e}")
    if scipy_best is not None:
        print(f"  speed-up of {ref_label} over the best SciPy method ({scipy_best[1]}): "
              f"{scipy_best[0] / ref.stats.wall_time_s:.1f}x")
    return results


def main() -> None:
    """Parse arguments and run the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=10.0)
    parser.add_argument("--no-large", action="store_true", help="skip the n = 1,000 formation")
    parser.add_argument("--no-scipy-large", action="store_true",
                        help="skip SciPy on the n = 1,000 formation (slow)")
    args = parser.parse_args()

    bench_case("paper-case1", args.horizon, ("LSODA", "BDF"),
               [("casadi cvodes", {}), ("casadi cvodes (20 chunks)", {"chunks": 20})], repeat=5)
    if args.no_large:
        return
    if "grid-1000" not in shipped_formations():
        print("\ngrid-1000 is not shipped; skipping the large case")
        return
    bench_case("grid-1000", args.horizon, () if args.no_scipy_large else ("BDF",),
               [("casadi cvodes gmres", {"newton": "gmres"}),
                ("casadi cvodes direct", {})])


if __name__ == "__main__":
    main()
