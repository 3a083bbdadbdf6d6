"""Benchmark: ``bearingcert certify paper-case1`` from a cold process, end to end.

Runs the command ``--repeat`` times, each in a fresh Python process writing
HTML, PDF, JSON and the figure files to a temporary directory, and prints
the wall-clock and CPU times (user + system of the child) of each run and
their median, against the goal of 3 s. Then, in this process, the share of
each step (imports, certify, figures, HTML, PDF with the figure files) in CPU
time, one after the other. (The command renders the HTML and its SVG figures
in a forked process while it renders the PDF, on Linux: its wall time is
below the sum of the steps, its CPU time, children included, is not.)

Bytecode: a cold process normally imports bearingcert from its cached
bytecode (``__pycache__``, written by the first run or at install). When
``PYTHONDONTWRITEBYTECODE`` is set (some sandboxes and CI images set it),
every run compiles bearingcert's modules again (about 0.15 s here). The
runs are measured both ways: with a bytecode cache (in a temporary
``PYTHONPYCACHEPREFIX``, warmed by one untimed run; the source tree is not
touched) and without one; the goal is judged on the first.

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


def cold_run(spec: str, pycache: str | None) -> tuple[float, float]:
    """One ``bearingcert certify SPEC`` in a fresh process: (wall, CPU) seconds.

    With ``pycache`` (a directory), bytecode is cached there; without, not at all.
    """
    env = {k: v for k, v in os.environ.items()
           if k not in ("SOURCE_DATE_EPOCH", "PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    if pycache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    else:
        env["PYTHONPYCACHEPREFIX"] = pycache
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "bearingcert", "certify", spec, "--out", out,
                               "--quiet"], capture_output=True, text=True, cwd=out, env=env)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"certify failed (exit {proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def cold_runs(spec: str, repeat: int, pycache: str | None) -> tuple[float, float]:
    """``repeat`` cold runs, each printed: the medians (wall, CPU) in seconds."""
    walls, cpus = [], []
    for k in range(repeat):
        wall, cpu = cold_run(spec, pycache)
        walls.append(wall)
        cpus.append(cpu)
        print(f"    run {k + 1}: wall {wall:5.2f} s   CPU {cpu:5.2f} s")
    return statistics.median(walls), statistics.median(cpus)


def steps(spec: str) -> dict[str, float]:
    """CPU seconds of each step of a certification and its reports, in this process."""
    clock = time.process_time
    out: dict[str, float] = {}
    t = clock()
    from bearingcert.certificate import certify
    from bearingcert.reports import writer
    from bearingcert.reports.figures import report_figures
    from bearingcert.reports.plots import report_style
    from bearingcert.model import load_formation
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
        writer._save_pdf(cert, pages, {p.key: p.title for p in plans})
    out["PDF file and figure PDF files"] = clock() - t
    return out


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--spec", default="paper-case1")
    args = parser.parse_args()
    print(f"bearingcert certify {args.spec}, cold process, HTML + PDF + JSON + figure files")
    with tempfile.TemporaryDirectory() as pycache:
        cold_run(args.spec, pycache)  # untimed: writes the bytecode cache
        print("  with a bytecode cache (as installed):")
        wall, cpu = cold_runs(args.spec, args.repeat, pycache)
    verdict = "meets" if wall <= GOAL_S else "misses"  # the goal is end-to-end wall time
    print(f"    median: wall {wall:.2f} s, CPU {cpu:.2f} s — {verdict} the goal of {GOAL_S:g} s"
          f" (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print("  without bytecode (PYTHONDONTWRITEBYTECODE=1: bearingcert compiled in every run):")
    wall, cpu = cold_runs(args.spec, args.repeat, None)
    print(f"    median: wall {wall:.2f} s, CPU {cpu:.2f} s"
          f" (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print("CPU time by step (in-process):")
    for name, secs in steps(args.spec).items():
        print(f"  {name:<32} {secs:5.2f} s")


if __name__ == "__main__":
    main()
