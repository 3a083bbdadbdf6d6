"""Benchmark: the integrator routes of bearingcert.simulate, side by side, on growing formations.

Routes (all the same system: law (3), eps, rtol and atol from the spec, 10 s):

- ``casadi-cvodes``: CasADi's CVODES, exact SX Jacobian, csparse LU in
  nested-dissection order above 400 states (the only route before ``cvode``);
- ``cvode``: scikit-sundae's CVODE on numba kernels, GMRES on the stored exact
  Jacobian preconditioned by ILU(0) (small steps) or SuperLU (large steps);
- ``cvodes`` (the default) is ``casadi-cvodes`` below
  ``integrate.CVODE_MIN_STATES`` states and ``cvode`` from there on;
- ``cvodes+vm``: the default with ``jit = "never"``: CasADi evaluates the
  right-hand side and the Jacobian in its virtual machine instead of the
  compiled C of :mod:`bearingcert.simulation.jit` (same numbers, bit for bit);
- SciPy's LSODA and BDF (NumPy right-hand side) on paper-case1, for the
  speed-up ratio.

Each cell is the whole ``simulate`` call (construction, integration, the derived
series), min and median over ``--repeat`` runs in one process after one warm-up
(numba's compiled kernels are cached on disk; the warm-up loads them), with the
steps, Jacobians and factorisations of the first run, and the final-error
difference to the first route. The load average before and after is printed:
the machine is shared, so compare min times and the CPU times.

Goals (issue 12): grid-1000 <= 8 s, grid-4000 <= 120 s, paper-case1 >= 30x faster
than SciPy LSODA, final errors agreeing to the tolerance.

Usage::

    python benchmarks/simulate.py [--sizes 250 1000 4000] [--repeat 3]
        [--routes casadi-cvodes cvode] [--horizon 10] [--no-paper] [--max-casadi 1000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from bearingcert.design.generators import generate_spec
from bearingcert.simulation import simulate
from bearingcert.simulation.scipy_backend import simulate_scipy
from bearingcert.model import formation_from_dict, load_formation, shipped_formations

__all__ = ["grid", "time_route", "main"]


def grid(n: int, horizon: float):
    """The generated grid of ``n`` robots (as ``bearingcert generate grid --perturbation 0.1``)."""
    if n == 1000 and "grid-1000" in shipped_formations():
        return load_formation("grid-1000")
    return formation_from_dict(generate_spec("grid", n, 2, seed=0, perturbation=0.1,
                                             horizon=horizon))


def time_route(f, route: str, horizon: float, repeat: int) -> dict:
    """Run one route ``repeat`` times (after a short warm-up); wall and CPU times, stats.

    ``ROUTE+vm`` is the route with ``jit = "never"`` (CasADi's virtual machine).
    """
    name, _, engine = route.partition("+")
    jit = "never" if engine == "vm" else None
    run = ((lambda: simulate_scipy(f, name.split(":")[1], horizon=horizon))
           if name.startswith("scipy:") else
           (lambda: simulate(f, horizon=horizon, integrator=name, jit=jit)))
    if not name.startswith("scipy:"):
        # warm-up: loads numba's cached kernels, and compiles CasADi's right-hand side or
        # loads it from the disk cache (jit = "auto" does so itself once 0.5 s were spent
        # on a closed loop, or in any later process; the timed runs use "auto")
        simulate(f, horizon=min(horizon, 1e-3), points=2, integrator=name,
                 jit=jit or "always")
    walls, cpus, integ, traj = [], [], [], None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = run()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        integ.append(out.stats.wall_time_s)
        traj = traj or out
    return {"route": route, "wall_min": min(walls), "wall_median": statistics.median(walls),
            "cpu_min": min(cpus), "integrator_min": min(integ), "traj": traj, "runs": repeat}


def _row(r: dict, ref) -> str:
    st = r["traj"].stats
    kinds = st.factorization_kinds
    fact = (f"{st.factorizations} ({kinds.get('ilu0', 0)} ILU0, {kinds.get('superlu', 0)} LU)"
            if st.factorizations is not None else f"{st.jacobian_evaluations} (Jacobian = LU)")
    diff = "" if ref is None else f"  |d e(T)| {abs(r['traj'].final_error - ref.final_error):.1e}"
    return (f"  {r['route']:<16} {r['wall_min']:8.2f} s min {r['wall_median']:8.2f} s median "
            f"(cpu {r['cpu_min']:7.2f} s, {r['runs']} runs)  steps {st.steps:6d}  jac "
            f"{st.jacobian_evaluations!s:>5}  factorisations {fact}  e(T) "
            f"{r['traj'].final_error:.6e}{diff}")


def main() -> None:
    """Parse arguments, run the table, print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[250, 1000, 4000])
    ap.add_argument("--routes", nargs="*", default=["casadi-cvodes", "cvode"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--no-paper", action="store_true", help="skip paper-case1 against SciPy")
    ap.add_argument("--max-casadi", type=int, default=10**9,
                    help="run casadi-cvodes only up to this n (it takes ~6 min at n = 4000)")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}, cores: {os.cpu_count()}")
    if not args.no_paper:
        f = load_formation("paper-case1")
        res = [time_route(f, r, args.horizon, max(args.repeat, 5))
               for r in ("cvodes", "cvodes+vm", "cvode")]
        res += [time_route(f, f"scipy:{m}", args.horizon, 3) for m in ("LSODA", "BDF")]
        print(f"\npaper-case1 (n = {f.n}), horizon {args.horizon:g}:")
        for r in res:
            print(_row(r, res[0]["traj"]))
            print(f"  {'':<16} evaluation: {r['traj'].stats.evaluation}")
        same = all(np.array_equal(res[0]["traj"].x, r["traj"].x) for r in res[:2])
        print(f"  cvodes compiled and in the virtual machine: trajectories bit-identical: {same}")
        lsoda = res[3]
        for r in res[:2]:
            print(f"  speed-up of {r['route']} over SciPy LSODA: integrators (min over runs) "
                  f"{lsoda['integrator_min'] / r['integrator_min']:.1f}x, whole calls "
                  f"{lsoda['wall_min'] / r['wall_min']:.1f}x")
    for n in args.sizes:
        f = grid(n, args.horizon)
        print(f"\ngrid-{n}: n = {f.n}, m = {f.m}, {f.n * f.dimension} states, horizon "
              f"{args.horizon:g}, rtol {f.simulation.rtol:g}, atol {f.simulation.atol:g}, "
              f"eps {f.simulation.regularization:g}")
        ref = None
        for route in args.routes:
            if route == "casadi-cvodes" and n > args.max_casadi:
                print(f"  {route:<16} skipped (--max-casadi {args.max_casadi})")
                continue
            r = time_route(f, route, args.horizon, args.repeat if n <= 1000 else 1)
            print(_row(r, ref), flush=True)
            if ref is None:
                ref = r["traj"]
            elif route != "casadi-cvodes":
                dx = np.abs(r["traj"].x[-1] - ref.x[-1]).max()
                print(f"  {'':<16} max |x(T) - x_ref(T)| = {dx:.2e}")
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
