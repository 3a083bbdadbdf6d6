"""Benchmark: a 1,000-start campaign against 1,000 bare ``Simulator.run`` calls; 1 vs 2 workers.

paper-case1 over a 10 s horizon, the default radii (8 up to twice the
certified radius), seed 0, batches of 50. Measured side by side in one run:

- bare: one :class:`~bearingcert.simulation.Simulator`, the same 1,000 starts,
  the sum of the ``run(x0)`` wall times (nothing else);
- the campaign's execution (planning and report excluded, streaming of the
  Parquet batches included) in-process, on a 1-worker and on a 2-worker
  ``LocalCluster`` made as the campaign makes it (:func:`~bearingcert.campaigns.execution.local_cluster`,
  started beforehand; its start-up is printed separately);
- the whole ``bearingcert.campaign`` call (planning, 2-worker cluster start,
  execution, report) for reference.

Goals (issue 10): overhead per sample <= 20 % of the bare simulation; 2 workers
>= 1.6x the throughput of 1. The machine is shared: wall times are noisy, so the
CPU times (of this process and of every worker, ``getrusage``) are printed too;
they do not depend on what else runs.

With ``--impl KEY=V1,V2`` (as ``bearingcert campaign --impl``) the campaign has a
sampled-data axis, and the bare runs are ``SampledSimulator.run`` with each
level's controller and each sample's noise seed.

With ``--gain-grid KA,KB`` the campaign sweeps a ``KA x KB`` grid of gains (``a`` over
``[a/2, 2a]``, ``b`` over ``[b/2, 2b]`` around the spec's), ``--samples`` starts per
gain point; the bare runs are then ``Simulator.run(x0, gains=...)`` of one simulator
(the gains are runtime parameters of the closed loop: issue 21's goal is one build per
formation and worker, building under 10 % of the campaign's time, e.g. ``--gain-grid
5,5 --samples 40``).

Printed for each execution: the share of the time spent building (the workers' own
account, :func:`~bearingcert.campaigns.worker.runtime_cache_info` ``build_s``: model
runtimes, regularisation floors, closed loops, integrators, compiled code) and the
CPU time per sample against the bare run's (issue 21: within 10 %).

Usage: python benchmarks/campaign.py [--samples 1000] [--horizon 10] [--spec paper-case1]
    [--impl period=0.01 --impl noise=0,0.0175 ...] [--gain-grid 5,5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bearingcert.campaigns import campaign
from bearingcert.campaigns.execution import _warm, execute, local_cluster
from bearingcert.campaigns.plan import plan_campaign
from bearingcert.campaigns.sampling import sample_start
from bearingcert.campaigns.spec import parse_implementation_axis, resolve_campaign
from bearingcert.campaigns.worker import runtime_cache_info
from bearingcert.errors import IntegrationError
from bearingcert.simulation import Simulator
from bearingcert.model import load_formation


def _cpu() -> float:
    """CPU seconds (user + system) of the calling process."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def bare(plan, formation) -> tuple[float, float, int]:
    """Sums of the wall and CPU times of the bare runs over the plan's starts (same order).

    ``Simulator.run`` for the continuous levels; for the sampled-data levels
    (``--impl``) ``SampledSimulator.run`` with the level's controller and the
    sample's noise seed, one simulator per level, as the workers do.
    """
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.campaigns.sampling import noise_seed
    from bearingcert.implementation.sampled import SampledSimulator

    model = plan.models[0]
    f = level_formation(plan.spec, model.to_dict(), plan.settings.model_dump(), plan.source)
    seed, sampling = plan.options.seed, plan.options.sampling
    sims: dict = {}

    def run(lv, j: int, x0) -> None:
        k = lv.implementation
        if k is None:
            m = plan.models[lv.model]
            sims[k].run(x0, gains=(m.a, m.b))
        else:
            impl = plan.implementations[k]
            sims[k].run(x0, implementation=impl.implementation(
                noise_seed(seed, lv.radius_index, j)))

    total, cpu, failures = 0.0, 0.0, 0
    for lv in plan.levels:
        if lv.implementation not in sims:  # built once per level and worker, then warm
            k = lv.implementation
            sims[k] = (Simulator(f) if k is None else
                       SampledSimulator(f, plan.implementations[k].implementation(0)))
            run(lv, 0, sample_start(f.targets, f.n_leaders, plan.radii[0], sampling, seed, 0, 0))
        for j in range(lv.samples):
            x0 = sample_start(f.targets, f.n_leaders, lv.radius, sampling, seed,
                              lv.radius_index, j)
            start, c0 = time.perf_counter(), time.process_time()
            try:
                run(lv, j, x0)
            except IntegrationError:
                failures += 1
            total += time.perf_counter() - start
            cpu += time.process_time() - c0
    return total, cpu, failures


def on_cluster(plan, n_workers: int, out: Path) -> tuple[float, float, float, float, float]:
    """(start-up, execution, sum of in-worker sample times, CPU seconds of the workers and of
    this process (client, scheduler, file writes), the workers' build seconds) on a fresh
    LocalCluster."""
    from distributed import Client

    start = time.perf_counter()
    with local_cluster(n_workers) as cluster, Client(cluster) as client:
        client.run(_warm)
        startup = time.perf_counter() - start
        before, here = client.run(_cpu), _cpu()
        built = client.run(runtime_cache_info)
        start = time.perf_counter()
        ex = execute(plan, campaign_dir=out, scheduler=cluster.scheduler_address, fresh=True)
        run = time.perf_counter() - start
        here = _cpu() - here
        after = client.run(_cpu)
        workers = sum(after[w] - before[w] for w in after)
        build = sum(v["build_s"] - built[w]["build_s"]
                    for w, v in client.run(runtime_cache_info).items())
    assert ex.computed == len(plan.batches)
    return startup, run, sum(ex.sample_times.values()), workers, here, build


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="paper-case1")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--impl", action="append", default=None, metavar="KEY=V1,V2",
                    help="a sampled-data axis, as bearingcert campaign --impl (repeatable); "
                    "e.g. --impl period=0.01 --impl noise=0.0175")
    ap.add_argument("--gain-grid", default=None, metavar="KA,KB",
                    help="sweep a KA x KB grid of gains around the spec's (a in [a/2, 2a], "
                    "b in [b/2, 2b])")
    args = ap.parse_args()
    f = load_formation(args.spec)
    axis = parse_implementation_axis(args.impl) if args.impl else None
    gains = None
    if args.gain_grid:
        ka, kb = (int(v) for v in args.gain_grid.split(","))
        a, b = f.gains
        gains = {"a": [a / 2, 2 * a, ka], "b": [b / 2, 2 * b, kb]}
    opts = resolve_campaign(f, samples=args.samples, horizon=args.horizon, implementation=axis,
                            gains=gains)
    t0 = time.perf_counter()
    plan = plan_campaign(f, opts)
    t_plan = time.perf_counter() - t0
    n = plan.n_samples
    print(f"{args.spec}: {n} starts over radii {', '.join(f'{r:.3g}' for r in plan.radii)} "
          f"({plan.reference_kind}), horizon {args.horizon:g} s, {len(plan.batches)} batches; "
          f"planning {t_plan:.2f} s")
    t_bare, cpu_bare, fails = bare(plan, f)
    what = "SampledSimulator.run" if axis else "Simulator.run"
    print(f"  bare {what} x {n}: {t_bare:8.2f} s  ({1e3 * t_bare / n:.2f} ms per run, "
          f"CPU {1e3 * cpu_bare / n:.2f} ms per run; {fails} integration failures)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        built = runtime_cache_info()
        t0, c0 = time.perf_counter(), time.process_time()
        execute(plan, campaign_dir=tmp / "none", scheduler="none")
        t_none, c_none = time.perf_counter() - t0, time.process_time() - c0
        after = runtime_cache_info()
        build = after["build_s"] - built["build_s"]
        over = (t_none - t_bare) / n
        print(f"  campaign in-process:         {t_none:8.2f} s  overhead {1e3 * over:+.3f} ms per "
              f"sample = {100 * over / (t_bare / n):+.1f} % of a bare run; CPU "
              f"{1e3 * c_none / n:.2f} ms per sample = {100 * (c_none / cpu_bare - 1):+.1f} %")
        print(f"      building: {build:.2f} s = {100 * build / t_none:.1f} % of the time "
              f"({after['builds'] - built['builds']} model runtimes, "
              f"{after['simulators'] - built['simulators']} simulators built here)")
        times = {}
        for k in (1, 2):
            startup, run, inside, cpu_w, cpu_here, build = on_cluster(plan, k, tmp / f"w{k}")
            times[k] = run
            over = (run * k - t_bare) / n if k == 1 else None
            extra = (f"  overhead {1e3 * over:+.3f} ms per sample = "
                     f"{100 * over / (t_bare / n):+.1f} % of a bare run" if over is not None else "")
            print(f"  campaign on {k} worker(s):     {run:8.2f} s  ({n / run:6.1f} samples/s; "
                  f"cluster start-up {startup:.2f} s){extra}")
            print(f"      in the workers: {1e3 * inside / n:.2f} ms per sample (bare "
                  f"{1e3 * t_bare / n:.2f}), workers busy {100 * inside / (k * run):.0f} % of the "
                  "wall time (a per-sample time above the bare one means the CPUs were shared)")
            print(f"      building in the workers: {build:.2f} s = "
                  f"{100 * build / (k * run):.1f} % of the workers' time")
            print(f"      CPU: workers {1e3 * cpu_w / n:.2f} ms per sample "
                  f"({100 * (cpu_w / cpu_bare - 1):+.1f} % over bare), client + scheduler + "
                  f"files {1e3 * cpu_here / n:.2f} ms per sample; total "
                  f"{100 * ((cpu_w + cpu_here) / cpu_bare - 1):+.1f} % over bare")
        print(f"  throughput 2 workers / 1 worker: {times[1] / times[2]:.2f}x")
        t0 = time.perf_counter()
        r = campaign(f, out=tmp / "full", scheduler="local", workers=2, samples=args.samples,
                     horizon=args.horizon, implementation=axis, gains=gains)
        t_full = time.perf_counter() - t0
        print(f"  whole bearingcert.campaign (plan + 2-worker cluster + run + report): "
              f"{t_full:.2f} s; {r.headline}")


if __name__ == "__main__":
    main()
