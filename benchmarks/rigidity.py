"""Benchmark: bearing-Laplacian assembly and lambda_min(B_ff) on 2-D Delaunay formations.

Prints, for n = 1,000 / 10,000 / 100,000 robots (2 leaders, about 3n edges):
generation, assembly of sparse B and B_ff, nested-dissection ordering, and
lambda_min by sparse shift-invert eigsh; then the rigorous-bound time
(Rump's verified Cholesky test) at n = 2,000. Goal: n = 100,000 in under
10 s for assembly + lambda_min on a 2-core machine.

With ``--end-to-end N`` it also times what ``bearingcert rigidity SPEC`` does on a
generated N-robot Delaunay spec file (``bearingcert generate delaunay --n N``):
``load_formation`` (goal: 5 s at N = 100,000) and ``analyze_rigidity`` in
this process, then the command itself in a fresh process (goal for the whole
command: 12 s).

Run: ``python benchmarks/rigidity.py [--sizes 1000 10000 100000] [--end-to-end 100000]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bearingcert.design.generators import delaunay_layout
from bearingcert.rigidity import smallest_eigenpairs
from bearingcert.rigidity.laplacian import (
    bearing_laplacian,
    follower_block,
    follower_ordering,
)
from bearingcert.rigidity.verified import lower_bound_lambda_min

__all__ = ["run", "main"]


def run(n: int, seed: int = 0) -> dict[str, float]:
    """Time one size.

    Parameters
    ----------
    n : int
        Number of robots.
    seed : int
        Generator seed.

    Returns
    -------
    dict
        Timings in seconds and the results.
    """
    t0 = time.perf_counter()
    lay = delaunay_layout(n, 2, seed=seed)
    t1 = time.perf_counter()
    B = bearing_laplacian(lay.positions, lay.edges, sparse=True)
    Bff = follower_block(B, lay.n_leaders, 2)
    t2 = time.perf_counter()
    order = follower_ordering(lay.positions, lay.edges, lay.n_leaders)
    t3 = time.perf_counter()
    eig = smallest_eigenpairs(Bff, 1, dense_max=0, ordering=order)
    t4 = time.perf_counter()
    return {"n": n, "m": lay.m, "generate": t1 - t0, "assemble": t2 - t1, "ordering": t3 - t2,
            "eigsh": t4 - t3, "lambda_min": eig.value, "residual": float(eig.residuals[0]),
            "layout": lay, "B_ff": Bff}


def end_to_end(n: int, seed: int = 0) -> dict[str, float]:
    """Time the ``rigidity`` command's steps on a generated Delaunay spec file of ``n`` robots.

    Parameters
    ----------
    n : int
        Number of robots.
    seed : int
        Generator seed.

    Returns
    -------
    dict
        Seconds: ``write`` (generate and write the YAML), ``load``
        (``load_formation``), ``analyze`` (``analyze_rigidity``), ``command``
        (``bearingcert rigidity FILE`` in a fresh process, imports included),
        its exit code ``rc``, and the file's size in MB.
    """
    import subprocess
    import sys
    import tempfile
    import warnings
    from pathlib import Path

    from bearingcert.design.generators import generate_spec, spec_to_yaml
    from bearingcert.rigidity import analyze_rigidity
    from bearingcert.model import load_formation

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"delaunay-{n}.yaml"
        t0 = time.perf_counter()
        path.write_text(spec_to_yaml(generate_spec("delaunay", n, 2, seed=seed)))
        t1 = time.perf_counter()
        f = load_formation(path)
        t2 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            analyze_rigidity(f)
        t3 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "bearingcert", "rigidity", str(path)],
                              capture_output=True, text=True)
        t4 = time.perf_counter()
        size = path.stat().st_size / 1e6
    return {"write": t1 - t0, "load": t2 - t1, "analyze": t3 - t2, "command": t4 - t3,
            "rc": proc.returncode, "mb": size}


def main() -> None:
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[1_000, 10_000, 100_000])
    ap.add_argument("--rigorous-n", type=int, default=2_000)
    ap.add_argument("--end-to-end", type=int, nargs="*", default=[],
                    help="also time loading + analysing a generated spec file of these sizes")
    args = ap.parse_args()
    for n in args.end_to_end:
        r = end_to_end(n)
        print(f"end to end, n = {n} ({r['mb']:.1f} MB of YAML): load_formation {r['load']:.2f} s, "
              f"analyze_rigidity {r['analyze']:.2f} s (sum {r['load'] + r['analyze']:.2f} s); "
              f"`bearingcert rigidity FILE` in a fresh process {r['command']:.2f} s "
              f"(exit {r['rc']}; goal 12 s); writing the file {r['write']:.2f} s, not counted")
    print(f"{'n':>8} {'m':>8} {'gen s':>7} {'asm s':>7} {'order s':>7} {'eigsh s':>7} "
          f"{'asm+lam s':>9}  lambda_min (residual)")
    for n in args.sizes:
        r = run(n)
        total = r["assemble"] + r["ordering"] + r["eigsh"]
        print(f"{n:>8} {r['m']:>8} {r['generate']:7.2f} {r['assemble']:7.2f} {r['ordering']:7.2f} "
              f"{r['eigsh']:7.2f} {total:9.2f}  {r['lambda_min']:.6g} ({r['residual']:.1e})")
    if args.rigorous_n:
        r = run(args.rigorous_n)
        lay = r["layout"]
        t0 = time.perf_counter()
        lb = lower_bound_lambda_min(lay.positions, lay.edges, lay.n_leaders, r["lambda_min"],
                                    B_ff=r["B_ff"])
        t1 = time.perf_counter()
        print(f"rigorous bound at n = {args.rigorous_n} (p n_f = {r['B_ff'].shape[0]}): "
              f"{t1 - t0:.2f} s, proven = {lb.proven}, bound = {lb.value:.6g} <= "
              f"lambda_min = {r['lambda_min']:.6g} (gap {100 * (lb.relative_gap or np.nan):.2f}%)")
        print(f"  {lb.description}")


if __name__ == "__main__":
    main()
