"""Benchmark: a 1,000-start campaign against 1,000 bare ``Simulator.run`` calls; 1 vs 2 workers.

paper-case1 over a 10 s horizon, the default radii (8 up to twice the
certified radius), seed 0, batches of 50. Measured side by side in one run:

- bare: one :class:`~bearingcert.simulation.Simulator`, the same 1,000 starts,
  the sum of the ``run(x0)`` wall times (nothing else);
- the campaign's execution (planning and report excluded, streaming of the
  Parquet batches included) in-process, on a 1-worker and on a 2-worker
  ``LocalCluster`` made as the campaign makes it (:func:`~bearingcert.campaigns.runner.local_cluster`,
  started beforehand; its start-up is printed separately);
- the whole ``bearingcert.campaign`` call (planning, 2-worker cluster start,
  execution, report) for reference.

Goals (issue 10): overhead per sample <= 20 % of the bare simulation; 2 workers
>= 1.6x the throughput of 1. The machine is shared: wall times are noisy, so the
CPU times (of this process and of every worker, ``getrusage``) are printed too;
they do not depend on what else runs.

Usage: python benchmarks/campaign.py [--samples 1000] [--horizon 10] [--spec paper-case1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bearingcert.campaigns import campaign
from bearingcert.campaigns.runner import _warm, execute, local_cluster, plan_campaign
from bearingcert.campaigns.sampling import sample_start
from bearingcert.campaigns.spec import resolve_campaign
from bearingcert.errors import IntegrationError
from bearingcert.simulation import Simulator
from bearingcert.spec import load_formation


def _cpu() -> float:
    """CPU seconds (user + system) of the calling process."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def bare(plan, formation) -> tuple[float, float, int]:
    """Sums of the wall and CPU times of ``Simulator.run`` over the plan's starts (same order)."""
    from bearingcert.campaigns.runner import level_formation

    model = plan.models[0]
    f = level_formation(plan.spec, model.to_dict(), plan.settings.model_dump(), plan.source)
    sim = Simulator(f)
    sim.run(sample_start(f.targets, f.n_leaders, plan.radii[0], plan.options.sampling,
                         plan.options.seed, 0, 0))  # build the integrator (done once per worker too)
    total, cpu, failures = 0.0, 0.0, 0
    for lv in plan.levels:
        for j in range(lv.samples):
            x0 = sample_start(f.targets, f.n_leaders, lv.radius, plan.options.sampling,
                              plan.options.seed, lv.radius_index, j)
            start, c0 = time.perf_counter(), time.process_time()
            try:
                sim.run(x0)
            except IntegrationError:
                failures += 1
            total += time.perf_counter() - start
            cpu += time.process_time() - c0
    return total, cpu, failures


def on_cluster(plan, n_workers: int, out: Path) -> tuple[float, float, float, float, float]:
    """(start-up, execution, sum of in-worker sample times, CPU seconds of the workers and of
    this process (client, scheduler, file writes)) on a fresh LocalCluster."""
    from distributed import Client

    start = time.perf_counter()
    with local_cluster(n_workers) as cluster, Client(cluster) as client:
        client.run(_warm)
        startup = time.perf_counter() - start
        before, here = client.run(_cpu), _cpu()
        start = time.perf_counter()
        ex = execute(plan, campaign_dir=out, scheduler=cluster.scheduler_address, fresh=True)
        run = time.perf_counter() - start
        here = _cpu() - here
        after = client.run(_cpu)
        workers = sum(after[w] - before[w] for w in after)
    assert ex.computed == len(plan.batches)
    return startup, run, sum(r["wall_time_s"] for r in ex.records), workers, here


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="paper-case1")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--horizon", type=float, default=10.0)
    args = ap.parse_args()
    f = load_formation(args.spec)
    opts = resolve_campaign(f, samples=args.samples, horizon=args.horizon)
    t0 = time.perf_counter()
    plan = plan_campaign(f, opts)
    t_plan = time.perf_counter() - t0
    n = plan.n_samples
    print(f"{args.spec}: {n} starts over radii {', '.join(f'{r:.3g}' for r in plan.radii)} "
          f"({plan.reference_kind}), horizon {args.horizon:g} s, {len(plan.batches)} batches; "
          f"planning {t_plan:.2f} s")
    t_bare, cpu_bare, fails = bare(plan, f)
    print(f"  bare Simulator.run x {n}: {t_bare:8.2f} s  ({1e3 * t_bare / n:.2f} ms per run, "
          f"CPU {1e3 * cpu_bare / n:.2f} ms per run; {fails} integration failures)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0, c0 = time.perf_counter(), time.process_time()
        execute(plan, campaign_dir=tmp / "none", scheduler="none")
        t_none, c_none = time.perf_counter() - t0, time.process_time() - c0
        over = (t_none - t_bare) / n
        print(f"  campaign in-process:         {t_none:8.2f} s  overhead {1e3 * over:+.3f} ms per "
              f"sample = {100 * over / (t_bare / n):+.1f} % of a bare run; CPU "
              f"{1e3 * c_none / n:.2f} ms per sample = {100 * (c_none / cpu_bare - 1):+.1f} %")
        times = {}
        for k in (1, 2):
            startup, run, inside, cpu_w, cpu_here = on_cluster(plan, k, tmp / f"w{k}")
            times[k] = run
            over = (run * k - t_bare) / n if k == 1 else None
            extra = (f"  overhead {1e3 * over:+.3f} ms per sample = "
                     f"{100 * over / (t_bare / n):+.1f} % of a bare run" if over is not None else "")
            print(f"  campaign on {k} worker(s):     {run:8.2f} s  ({n / run:6.1f} samples/s; "
                  f"cluster start-up {startup:.2f} s){extra}")
            print(f"      in the workers: {1e3 * inside / n:.2f} ms per sample (bare "
                  f"{1e3 * t_bare / n:.2f}), workers busy {100 * inside / (k * run):.0f} % of the "
                  "wall time (a per-sample time above the bare one means the CPUs were shared)")
            print(f"      CPU: workers {1e3 * cpu_w / n:.2f} ms per sample "
                  f"({100 * (cpu_w / cpu_bare - 1):+.1f} % over bare), client + scheduler + "
                  f"files {1e3 * cpu_here / n:.2f} ms per sample; total "
                  f"{100 * ((cpu_w + cpu_here) / cpu_bare - 1):+.1f} % over bare")
        print(f"  throughput 2 workers / 1 worker: {times[1] / times[2]:.2f}x")
        t0 = time.perf_counter()
        r = campaign(f, out=tmp / "full", scheduler="local", workers=2, samples=args.samples,
                     horizon=args.horizon)
        t_full = time.perf_counter() - t0
        print(f"  whole bearingcert.campaign (plan + 2-worker cluster + run + report): "
              f"{t_full:.2f} s; {r.headline}")


if __name__ == "__main__":
    main()
