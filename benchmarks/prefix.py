"""The validated transient (issue 20) on the shipped far starts: how far it gets, how fast.

    python benchmarks/prefix.py

For each case: the switching time T the certificate aims at, whether the enclosure reached it
(else where it stopped), steps, the box width at the end, the wall time of the enclosure, and
beside it a plain SciPy Radau solve of the same interval (rtol 1e-11, what a user would run
for a float answer): the ratio is the price of the proof; then the enclosure's own reason.
Not a test: it prints its figures.

Measured with the sliding-aware step (docs/theory.md 16.5) and the longer steps of 16.6
(third-order defect, inputs at equal times, growth-steered step size), on the shared 2-core
machine (``PYTHONPATH=src``; wall times vary with its load, by 3x between runs):

    case                         T   reached  steps     width enclose s  verdict
    triangle-far             0.122     0.122    152  1.04e-07      0.37  CERTIFIED
    triangle (3.5, 2.5)     0.2145    0.2145   1115  1.63e-05      4.35  CERTIFIED
    paper-case1              1.366    0.2360   1589  9.40e-02     14.1   not certified
    bipyramid-3d             0.062  0.001619    889  1.17e-07      6.16  not certified

With the normal coordinate's comparison taking as many linear pieces per step as its loss
needs (docs/theory.md 16.9; was 1 first: the triangle 1212 steps, width 9.99e-05; paper-case1
stopped at 0.2197, its second onset, which it now passes, stopping at 0.2360 before its third).

Before 16.6: triangle-far 386 steps (width 9.4e-5), the triangle from (3.5, 2.5) 2225 steps
(6.3e-4), paper-case1 stopped on the attempt budget (3000) at 0.2154 (its steps followed the
Radau centre's nodes). Now paper-case1 reaches its second onset (t = 0.217: a
follower-follower edge entering its layer while the first edge still slides) well inside the
budget and stops there on a step it cannot prove (the width grows from 8e-4 at t = 0.15 to
0.11). bipyramid-3d is a space formation (the sliding-aware step is planar only); it now
crawled to the budget at 0.00165 (2998 steps, 34 s); the crawl rule (tolerances.PREFIX_CRAWL,
a function of the attempts' times only) now stops it at 0.00162 after 891 attempts.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from bearingcert.proofs.pattern.certificate import pattern_certificate
from bearingcert.proofs.prefix import closed_loop_field, enclose_transient
from bearingcert.proofs.prefix.certificate import prefix_certificate
from bearingcert.model import formation_from_dict, load_formation


def _case(name: str, start=None):
    f = load_formation(name)
    if start is not None:
        spec = f.spec.model_dump(mode="json", exclude_none=True)
        for robot, x in start.items():
            spec["robots"][robot]["initial"] = x
        f = formation_from_dict(spec)
    return f


def main() -> None:
    cases = [("triangle-far", _case("triangle-far"), 8 / 13 - 1e-9),
             ("triangle (3.5, 2.5)", _case("triangle-far", {2: [3.5, 2.5]}), 8 / 13 - 1e-9),
             ("paper-case1", _case("paper-case1"), None),
             ("bipyramid-3d", _case("bipyramid-3d"), None)]
    print(f"{'case':22s} {'T':>7s} {'reached':>9s} {'steps':>6s} {'width':>9s} "
          f"{'enclose s':>9s} {'radau s':>8s} {'ratio':>6s}  verdict")
    for label, f, lam in cases:
        if lam is None:
            from bearingcert.rigidity import analyze_rigidity
            lam = analyze_rigidity(f).lambda_min_lower_bound
        pat = pattern_certificate(f, lam)
        a, b = f.gains
        t0 = time.perf_counter()
        c = prefix_certificate(f, pat, a=a, b=b, eps=f.simulation.regularization)
        wall = time.perf_counter() - t0
        if c.T is None:
            print(f"{label:22s} not attempted: {c.reason}")
            continue
        fld = closed_loop_field(f)
        x0 = f.initial[f.n_leaders:].ravel()
        reached = c.T if c.stopped_at is None else c.stopped_at
        t1 = time.perf_counter()
        solve_ivp(fld.f, (0, reached), x0, method="Radau", rtol=1e-11, atol=1e-13,
                  jac=fld.jacobian, max_step=1e-3)
        radau = time.perf_counter() - t1
        print(f"{label:22s} {c.T:7.4g} {reached:9.4g} {c.steps:6d} {c.width_at_T:9.2e} "
              f"{c.seconds:9.2f} {radau:8.2f} {c.seconds / max(radau, 1e-9):6.1f}  "
              f"{'CERTIFIED' if c.holds else 'not certified'} (total {wall:.1f} s)")
        if c.enclosure is not None:
            print(f"{'':22s} {c.enclosure.reason}")


if __name__ == "__main__":
    main()
