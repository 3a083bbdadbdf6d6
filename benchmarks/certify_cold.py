"""Benchmark: ``bearingcert certify paper-case1`` from a cold process, end to end.

Runs the command ``--repeat`` times, each in a fresh Python process writing
HTML, PDF, JSON and the figure files to a temporary directory, and prints
the wall-clock and CPU times (user + system of the child) of each run and
their median, against the goal of 3 s. Then, in this process, the share of
each step (imports, certify, figures, HTML, PDF, figure files) in CPU time.

The machine may be shared: the CPU time is the steadier figure when other
work competes for the cores (the wall time then grows, the CPU time not much).

Usage: python benchmarks/certify_cold.py [--repeat 3] [--spec paper-case1]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

GOAL_S = 3.0


def cold_run(spec: str) -> tuple[float, float]:
    """One ``bearingcert certify SPEC`` in a fresh process: (wall, CPU) seconds."""
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "bearingcert", "certify", spec, "--out", out,
                               "--quiet"], capture_output=True, text=True, cwd=out,
                              env={k: v for k, v in os.environ.items()
                                   if k != "SOURCE_DATE_EPOCH"})
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"certify failed (exit {proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def steps(spec: str) -> dict[str, float]:
    """CPU seconds of each step of a certification and its reports, in this process."""
    clock = time.process_time
    out: dict[str, float] = {}
    t = clock()
    from bearingcert.certificate import certify
    from bearingcert.reports import writer
    from bearingcert.reports.figures import report_figures
    from bearingcert.reports.plots import report_style
    from bearingcert.spec import load_formation
    out["imports (after a cold run)"] = clock() - t
    t = clock()
    cert = certify(load_formation(spec))
    out["certify (incl. figure runs)"] = clock() - t
    t = clock()
    plans = report_figures(cert)
    with report_style():
        pages = writer._layout(cert, plans)
    out["PDF layout, figures drawn"] = clock() - t
    t = clock()
    svgs = {p.key: writer._crop_svg(pages.placed[p.key], p.key) for p in plans}
    out["figures: SVG"] = clock() - t
    t = clock()
    writer.render_html(cert, plans, svgs)
    out["HTML"] = clock() - t
    t = clock()
    with report_style():
        writer._save_pdf(cert, pages)
    out["PDF file"] = clock() - t
    t = clock()
    for p in plans:
        writer._crop_pdf(pages.placed[p.key], p.title, True)
    out["figure PDF files"] = clock() - t
    return out


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--spec", default="paper-case1")
    args = parser.parse_args()
    print(f"bearingcert certify {args.spec}, cold process, HTML + PDF + JSON + figure files")
    walls, cpus = [], []
    for k in range(args.repeat):
        wall, cpu = cold_run(args.spec)
        walls.append(wall)
        cpus.append(cpu)
        print(f"  run {k + 1}: wall {wall:5.2f} s   CPU {cpu:5.2f} s")
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    verdict = "meets" if min(wall, cpu) <= GOAL_S else "misses"
    print(f"  median: wall {wall:.2f} s, CPU {cpu:.2f} s — {verdict} the goal of {GOAL_S:g} s"
          f" (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print("CPU time by step (in-process):")
    for name, secs in steps(args.spec).items():
        print(f"  {name:<32} {secs:5.2f} s")


if __name__ == "__main__":
    main()
