"""Benchmark: the sampled-data loop on generated 2-D Delaunay formations of 1,000 to 100,000 robots.

Issue 13's goal: a 10,000-robot Delaunay formation (``generate_spec("delaunay",
10000)``: the paper's dynamics (24) ``0.5 sin(i x)/(t+1)`` for every follower,
gains a = 10, b = 2) over 10 s at h = 10 ms in at most 10 s, with the per-robot
dynamics from the spec, vectorised over robots. Each size is run with 1°
bearing noise (seed 0), one RK4 substep per period; the 10,000-robot case is
also run without noise and with saturation. Timed: the loop
(``SampledRun.wall_time_s``) and the whole ``simulate_sampled`` call (setup,
loop and the Trajectory's derived series); the kernels' compilation (numba,
cached on disk) is done before and printed separately.

Spec loading at these sizes is slow (``build_formation`` substitutes the robot
id into every follower's psi with sympy); 1,000 and 10,000 robots are loaded by
``formation_from_dict``, 100,000 by :func:`fast_formation`, which builds the
same Formation from the validated spec without the per-robot substitution
(checked against ``formation_from_dict`` on the 1,000-robot formation).

The stiffness figure is ``h_sub rho`` (a local Lipschitz estimate of psi from
the RK4 stages): psi's Lipschitz constant is 0.5 i / (t+1), i up to n, so
with one substep RK4 is outside its stability region (2.785) for large n and
the run says so ("use substeps >= N"); ``--substeps`` runs the accurate
integration of psi. The machine is shared: the figures are noisy.

Usage: python benchmarks/sampled.py [--sizes 1000 10000 100000] [--horizon 10] [--period 0.01]
                                    [--substeps 1] [--saturation 5]
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence

import numpy as np

from bearingcert.design.generators import generate_spec
from bearingcert.implementation import simulate_sampled
from bearingcert.implementation.kernels import get_kernels
from bearingcert.model import formation_from_dict
from bearingcert.symbolic.expressions import (
    ROBOT_ID,
    TIME,
    parse_expression,
    position_symbols,
)
from bearingcert.model.formation import DynamicsGroups, Formation
from bearingcert.model.spec import FormationSpec

GOAL_S = 10.0
GOAL_N = 10_000


class _LazyDynamics(Sequence):
    """psi_i of follower k (the default with i substituted), built only when asked for."""

    def __init__(self, default: tuple, ids: np.ndarray) -> None:
        self.default, self.ids = default, ids

    def __len__(self) -> int:
        return int(self.ids.size)

    def __getitem__(self, k):  # type: ignore[override]
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        return tuple(e.subs(ROBOT_ID, int(self.ids[k])) for e in self.default)


def fast_formation(data: dict) -> Formation:
    """The Formation of a generated spec dict without the per-robot sympy substitution.

    Valid for :func:`~bearingcert.design.generators.generate_spec` output only:
    integer ids ``1..n`` with the leaders first, every follower on
    ``dynamics.default``, no parameters, fixed leaders.
    """
    spec = FormationSpec.model_validate(data)
    p = spec.dimension
    robots = spec.robots
    n_leaders = sum(r.role == "leader" for r in robots)
    assert all(r.role == "leader" for r in robots[:n_leaders]) and spec.leaders.velocity is None
    targets = np.array([[float(v) for v in r.target] for r in robots])
    initial = np.array([[float(v) for v in (r.initial or r.target)] for r in robots])
    edges = np.asarray(spec.edges, dtype=np.int64) - 1
    symbols = (TIME, ROBOT_ID, *position_symbols(p))
    default = tuple(parse_expression(e, symbols) for e in spec.dynamics["default"])
    ids = np.array([r.id for r in robots[n_leaders:]], dtype=float)
    groups = DynamicsGroups(default=default, default_followers=np.arange(ids.size),
                            default_ids=ids, override_followers=np.zeros(0, dtype=np.int64))
    return Formation(
        spec=spec, source="<generator>", sha256="", ids=tuple(r.id for r in robots),
        n_leaders=n_leaders, targets=targets, initial=initial, edges=edges,
        dynamics=_LazyDynamics(default, ids), bound=parse_expression(spec.bound, (TIME,)),
        leader_velocity=None, dynamics_groups=groups,
        _target_text=tuple(tuple(r.target) for r in robots))


def _check_fast(data: dict, reference: Formation) -> None:
    fast = fast_formation(data)
    assert np.array_equal(fast.targets, reference.targets)
    assert np.array_equal(fast.initial, reference.initial)
    assert np.array_equal(fast.edges, reference.edges)
    g, h = fast.dynamics_groups, reference.dynamics_groups
    assert g.default == h.default and np.array_equal(g.default_ids, h.default_ids)
    assert np.array_equal(g.default_followers, h.default_followers)
    assert h.override_followers.size == 0
    for k in (0, 1, len(reference.dynamics) - 1):
        assert fast.dynamics[k] == reference.dynamics[k]


def _run(f: Formation, label: str, **kw) -> dict:
    start = time.perf_counter()
    run = simulate_sampled(f, **kw)
    total = time.perf_counter() - start
    tr = run.trajectory
    K = run.trajectory.stats
    row = {
        "case": label, "n": f.n, "m": f.m, "samples": run.samples, "substeps": run.substeps,
        "loop_s": run.wall_time_s, "total_s": total,
        "per_sample_ms": 1e3 * run.wall_time_s / run.samples,
        "ns_per_edge_sample": 1e9 * run.wall_time_s / run.samples / f.m,
        "e0": float(tr.error_norm[0]), "eT": float(tr.error_norm[-1]),
        "max_input": run.max_input, "duty": run.saturation_duty_cycle,
        "stiffness": run.stiffness, "stable": run.rk4_stable, "kernels": run.kernels,
        "psi_evals": K.rhs_evaluations,
    }
    print(f"  {label:<22} n={f.n:>7} m={f.m:>7}  {run.samples} samples x {run.substeps} "
          f"substep(s): loop {run.wall_time_s:6.2f} s ({row['per_sample_ms']:.2f} ms/sample, "
          f"{row['ns_per_edge_sample']:.0f} ns per edge-sample), whole call {total:6.2f} s",
          flush=True)
    print(f"  {'':<22} ||e|| {row['e0']:.4g} -> {row['eT']:.4g}, peak ||u_i|| "
          f"{run.max_input:.4g}, saturation duty cycle {run.saturation_duty_cycle:.3g}, "
          f"RK4 h_sub rho {run.stiffness:.3g} ({'stable' if run.rk4_stable else 'UNSTABLE'})",
          flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--period", type=float, default=0.01)
    ap.add_argument("--noise", type=float, default=math.radians(1.0))
    ap.add_argument("--substeps", type=int, default=1)
    ap.add_argument("--saturation", type=float, default=5.0)
    args = ap.parse_args()

    t0 = time.perf_counter()
    kern = get_kernels()
    print(f"kernels: {kern.backend} (compiled or loaded from cache in "
          f"{time.perf_counter() - t0:.2f} s)", flush=True)
    common = dict(period=args.period, horizon=args.horizon, points=11, seed=0,
                  substeps=args.substeps, max_steps=10**7)
    rows = []
    for n in args.sizes:
        t0 = time.perf_counter()
        data = generate_spec("delaunay", n)
        gen = time.perf_counter() - t0
        t0 = time.perf_counter()
        if n <= GOAL_N:
            f = formation_from_dict(data)
            how = "formation_from_dict"
            if n <= 1000:
                _check_fast(data, f)
                how += " (fast_formation checked against it)"
        else:
            f = fast_formation(data)
            how = "fast_formation"
        load = time.perf_counter() - t0
        print(f"delaunay-{n}: generated in {gen:.2f} s, loaded in {load:.2f} s ({how})",
              flush=True)
        rows.append(_run(f, "1° noise", noise=args.noise, **common))
        if n == GOAL_N:
            rows.append(_run(f, "no noise", **common))
            rows.append(_run(f, f"1° noise, |u| <= {args.saturation:g}", noise=args.noise,
                             saturation=args.saturation, **common))
    goal = [r for r in rows if r["n"] == GOAL_N]
    if goal:
        worst = max(r["loop_s"] for r in goal)
        print(f"goal: n = {GOAL_N}, T = {args.horizon:g} s, h = {1e3 * args.period:g} ms in "
              f"<= {GOAL_S:g} s: worst loop {worst:.2f} s -> "
              f"{'met' if worst <= GOAL_S else 'NOT met'}")


if __name__ == "__main__":
    main()
