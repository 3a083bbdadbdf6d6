"""Fuzz the proof layer: random spec expressions, every proven claim against 50-digit samples.

Usage::

    python benchmarks/proof_fuzz.py --n 10000 --seed 1 [--workers 2] [--profile full]

Generates cases (``tests/fuzzgen.py``) until ``--n`` expressions (bounds,
psi rows, leader velocities) have been fed to the proof functions
(``sup_norm_all_time``, ``vanishes_at_infinity``, ``verify_psi_bound_all_time``,
and whole formations through ``prove_start``), each case under a wall limit
(``--wall`` seconds). Prints the counts: cases and expressions tried, proven
claims checked, contradictions (each with its case), tracebacks by type,
documented errors, timeouts, time. Exit status 1 when anything failed. Not part
of the test suite (``tests/test_proof_fuzz.py`` runs a fast seeded subset).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mpr
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import fuzzgen as F  # noqa: E402

_PROFILE = F.FAST
_WALL = 60.0


def _init(profile: str, wall: float, memory_gb: float = 0.0) -> None:
    global _PROFILE, _WALL
    _PROFILE = F.FULL if profile == "full" else F.FAST
    _WALL = wall
    if memory_gb > 0:
        # a case that exhausts memory raises MemoryError here (reported as a traceback with
        # its case) instead of being killed by the kernel's OOM killer, which leaves the pool
        # waiting for a result that never comes (a 24 GB worker did, on 2cc7db4)
        import resource

        cap = int(memory_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def _one(case: F.Case) -> F.Result:
    return F.run_case(case, _PROFILE, _WALL)


def _cases(n: int, seed: int, kinds):
    total, k = 0, 0
    base = seed * 1_000_003
    while total < n:
        kind = None if kinds is None else kinds[k % len(kinds)]
        c = F.make_case(base + k, kind)
        k += 1
        total += c.expressions
        yield c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="expressions to try")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--profile", choices=["fast", "full"], default="full")
    ap.add_argument("--wall", type=float, default=60.0, help="seconds per case (then a hang)")
    ap.add_argument("--kinds", default=None,
                    help="comma-separated case kinds (sup,limit,vel,a1,formation); default mixed")
    ap.add_argument("--json", default=None, help="write the failing cases here")
    ap.add_argument("--progress", type=int, default=200, help="print a line every N cases")
    ap.add_argument("--memory-gb", type=float, default=6.0,
                    help="address-space cap per worker (GiB; 0: none)")
    args = ap.parse_args(argv)
    kinds = args.kinds.split(",") if args.kinds else None
    os.environ.setdefault("PYTHONHASHSEED", "0")
    t0 = time.perf_counter()
    summ = F.Summary()
    cases = _cases(args.n, args.seed, kinds)

    def note(r: F.Result) -> None:
        summ.add(r)
        if r.failed:
            tag = ("CONTRADICTION" if r.contradictions else "TIMEOUT" if r.timeout
                   else "ORACLE-ERROR" if r.oracle_error else "TRACEBACK")
            print(f"[{summ.tried_cases}] {tag} {r.error or r.oracle_error or ''} {r.case.describe()[:600]}",
                  flush=True)
            for c in r.contradictions:
                print(f"      {c}", flush=True)
            if r.error or r.oracle_error or r.timeout:
                print("      " + (r.error_text.strip().splitlines() or [""])[-1][:300], flush=True)
        if args.progress and summ.tried_cases % args.progress == 0:
            print(f"... {summ.tried_cases} cases, {summ.expressions} expressions, "
                  f"{sum(summ.claims.values())} claims, {len(summ.contradictions)} contradicting, "
                  f"{len(summ.errors)} tracebacks, {len(summ.timeouts)} timeouts, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)

    lost = []
    if args.workers <= 1:
        _init(args.profile, args.wall, args.memory_gb)
        for c in cases:
            note(_one(c))
    else:
        ctx = mpr.get_context("fork")
        listed = list(cases)
        with ctx.Pool(args.workers, initializer=_init,
                      initargs=(args.profile, args.wall, args.memory_gb),
                      maxtasksperchild=200) as pool:
            it = pool.imap(_one, listed, chunksize=1)
            for c in listed:
                try:
                    # a worker that dies (killed, crashed) loses its case: never wait for ever
                    note(it.next(timeout=4 * args.wall + 60))
                except mpr.TimeoutError:
                    lost.append(c)
                    print(f"LOST case {c.kind} seed {c.seed}: no result within "
                          f"{4 * args.wall + 60:g} s (its worker died?): {c.data!r}"[:2000],
                          flush=True)
                    break
    wall = time.perf_counter() - t0
    print("=" * 72)
    print(f"proof fuzz: seed {args.seed}, profile {args.profile}, wall limit {args.wall:g} s per "
          f"case, {args.workers} worker(s)")
    print(summ.report(verbose=True))
    print(f"wall time: {wall:.1f} s")
    if args.json:
        bad = [{"case": {"kind": r.case.kind, "seed": r.case.seed, "data": repr(r.case.data)},
                "contradictions": [{k: str(v) for k, v in c.items()} for c in r.contradictions],
                "error": r.error, "error_text": r.error_text, "timeout": r.timeout}
               for r in summ.contradictions + summ.errors + summ.timeouts + summ.oracle_errors]
        Path(args.json).write_text(json.dumps(bad, indent=1))
    failed = summ.contradictions or summ.errors or summ.timeouts or summ.oracle_errors or lost
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
