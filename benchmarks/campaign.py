"""Benchmark: a worker's CPU time per sample against a bare ``Simulator.run``; 1 vs 2 workers.

paper-case1 over a 10 s horizon, the default radii (8 up to twice the
certified radius), seed 0, batches of 50. Measured in CPU time, not wall time (the
machine is shared: a wall time says how busy the other users were):

- bare: one :class:`~bearingcert.simulation.Simulator` (same closed loop, settings,
  horizon and output points as the campaign's), the same starts in the same order, the
  sum of this thread's CPU time (:func:`time.thread_time`) in ``run(x0)`` alone; measured
  before and after the campaigns (the two figures say how steady the machine was);
- the campaign's execution in-process, on a 1-worker and on a 2-worker
  ``LocalCluster`` made as the campaign makes it (:func:`~bearingcert.campaigns.execution.local_cluster`,
  started beforehand). Each sample's CPU time is the worker thread's, measured by
  :func:`~bearingcert.campaigns.worker.run_batch` around the sample
  (:attr:`~bearingcert.campaigns.execution.ExecutionReport.sample_cpu_s`, also in the
  campaign's ``timing.json``), and split into the run itself (``Simulator.run``:
  ``simulation_cpu_s``), the checks and the record (the rest of the sample: outcome,
  closest pair, psi bound, proof check ...), the Arrow/Parquet writing of the batch files
  (the client's thread, ``write_cpu_s``) and the rest: the worker processes' CPU time
  outside the samples (``getrusage``: building the closed loop, Dask's own threads,
  (de)serialising the tasks).

Goal (issue 21): a worker's CPU time per sample within 10 % of the bare run's.

With ``--impl KEY=V1,V2`` (as ``bearingcert campaign --impl``) the campaign has a
sampled-data axis, and the bare runs are ``SampledSimulator.run`` with each
level's controller and each sample's noise seed.

With ``--gain-grid KA,KB`` the campaign sweeps a ``KA x KB`` grid of gains (``a`` over
``[a/2, 2a]``, ``b`` over ``[b/2, 2b]`` around the spec's), ``--samples`` starts per
gain point; the bare runs are then ``Simulator.run(x0, gains=...)`` of one simulator
(the gains are runtime parameters of the closed loop: issue 21's goal is one build per
formation and worker, building under 10 % of the campaign's time, e.g. ``--gain-grid
5,5 --samples 40``). The share of the time spent building is printed for each execution
(the workers' own account, :func:`~bearingcert.campaigns.worker.runtime_cache_info`
``build_s``, wall seconds).

``--whole`` also times the whole ``bearingcert.campaign`` call (planning, 2-worker cluster
start, execution, report), for reference.

Usage: python benchmarks/campaign.py [--samples 1000] [--horizon 10] [--spec paper-case1]
    [--impl period=0.01 --impl noise=0,0.0175 ...] [--gain-grid 5,5] [--whole]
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
    """CPU seconds (user + system) of the calling process, all its threads."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def bare(plan, batches=None, sims: dict | None = None) -> tuple[float, int]:
    """This thread's CPU seconds in the bare runs over the starts of ``batches`` (default
    all the plan's, in order), and the integration failures (``sims``: the simulators by
    implementation level, kept from call to call; built here when missing).

    ``Simulator.run`` for the continuous levels; for the sampled-data levels
    (``--impl``) ``SampledSimulator.run`` with the level's controller and the
    sample's noise seed, one simulator per level, as the workers do. Every simulator runs
    once before it is timed (its integrator built, its code loaded: the workers' building
    is not in their samples either).
    """
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.campaigns.sampling import noise_seed
    from bearingcert.implementation.sampled import SampledSimulator

    model = plan.models[0]
    f = level_formation(plan.spec, model.to_dict(), plan.settings.model_dump(), plan.source)
    seed, sampling = plan.options.seed, plan.options.sampling
    sims = {} if sims is None else sims

    def run(lv, j: int, x0) -> None:
        k = lv.implementation
        if k is None:
            m = plan.models[lv.model]
            sims[k].run(x0, gains=(m.a, m.b))
        else:
            impl = plan.implementations[k]
            sims[k].run(x0, implementation=impl.implementation(
                noise_seed(seed, lv.radius_index, j)))

    cpu, failures = 0.0, 0
    for batch in plan.batches if batches is None else batches:
        lv = plan.levels[batch.level]
        if lv.implementation not in sims:  # built once per level, then warm
            k = lv.implementation
            sims[k] = (Simulator(f) if k is None else
                        SampledSimulator(f, plan.implementations[k].implementation(0)))
            run(lv, 0, sample_start(f.targets, f.n_leaders, plan.radii[0], sampling, seed, 0, 0))
        for j in range(batch.start, batch.stop):
            x0 = sample_start(f.targets, f.n_leaders, lv.radius, sampling, seed,
                              lv.radius_index, j)
            c0 = time.thread_time()
            try:
                run(lv, j, x0)
            except IntegrationError:
                failures += 1
            cpu += time.thread_time() - c0
    return cpu, failures


def on_cluster(plan, n_workers: int, out: Path) -> dict:
    """The execution on a fresh LocalCluster (started and warmed beforehand) and, on every
    worker right after it, the bare runs of all the plan's starts (same process, same
    moment: the machine is shared)."""
    from distributed import Client

    start = time.perf_counter()
    with local_cluster(n_workers) as cluster, Client(cluster) as client:
        client.run(_warm)
        startup = time.perf_counter() - start
        before = client.run(_cpu)
        built = client.run(runtime_cache_info)
        ex = execute(plan, campaign_dir=out, scheduler=cluster.scheduler_address, fresh=True)
        after = client.run(_cpu)
        build = sum(v["build_s"] - built[w]["build_s"]
                    for w, v in client.run(runtime_cache_info).items())
        bare_cpu = client.run(bare, plan)  # per worker: (CPU seconds, failures)
    assert ex.computed == len(plan.batches)
    n = plan.n_samples
    return {"n": n, "cpu": sum(ex.sample_cpu_s.values()), "sim": sum(ex.simulation_cpu_s.values()),
            "write": ex.write_cpu_s, "build": build,
            "outside": sum(after[w] - before[w] for w in after) - sum(ex.sample_cpu_s.values()),
            "bare": sum(c for c, _ in bare_cpu.values()) / len(bare_cpu),
            "note": (f"start-up {startup:.2f} s, execution {ex.wall_time_s:.2f} s "
                     f"({n / ex.wall_time_s:.1f} samples/s); bare on each worker after it")}


def in_process(plan, out: Path) -> dict:
    """The worker's task in this process (:func:`~bearingcert.campaigns.worker.run_batch`,
    then the batch file written as ``execute`` writes it), each batch after its bare runs
    (interleaved: the machine is shared)."""
    from bearingcert.campaigns.store import (
        CPU_FIELD,
        SIMULATION_CPU_FIELD,
        batch_path,
        write_batch,
    )
    from bearingcert.campaigns.worker import run_batch

    fig = {"n": plan.n_samples, "cpu": 0.0, "sim": 0.0, "write": 0.0, "bare": 0.0}
    sims: dict = {}
    built = runtime_cache_info()
    c0 = _cpu()
    for b in plan.batches:
        c = _cpu()
        fig["bare"] += bare(plan, [b], sims)[0]
        c0 += _cpu() - c  # the bare runs are not the worker's
        records = run_batch(plan.job(b), plan.spec)
        for rec in records:
            fig["cpu"] += rec.pop(CPU_FIELD)
            fig["sim"] += rec.pop(SIMULATION_CPU_FIELD)
            rec.pop("wall_time_s")
        c = time.thread_time()
        write_batch(batch_path(out, b.index), records, plan.parameter_names, plan.config_hash,
                    b.index)
        fig["write"] += time.thread_time() - c
    fig["outside"] = _cpu() - c0 - fig["cpu"] - fig["write"]
    after = runtime_cache_info()
    fig["build"] = after["build_s"] - built["build_s"]
    fig["note"] = (f"built {after['builds'] - built['builds']} model runtimes and "
                   f"{after['simulators'] - built['simulators']} simulators; bare interleaved "
                   "per batch")
    return fig


def report(name: str, fig: dict) -> None:
    """Print one execution's CPU time per sample against the bare run's, and its split."""
    n, cpu, sim, bare_cpu = fig["n"], fig["cpu"], fig["sim"], fig["bare"]

    def ms(v: float) -> str:
        return f"{1e3 * v / n:6.3f} ms"

    print(f"  {name} ({fig['note']}):")
    print(f"      bare Simulator.run               {ms(bare_cpu)}")
    print(f"      worker, per sample               {ms(cpu)}  {100 * (cpu / bare_cpu - 1):+.1f} % "
          f"over bare (goal: within 10 %); {100 * (cpu / sim - 1):+.1f} % over its own runs")
    print(f"        simulation (Simulator.run)     {ms(sim)}  {100 * (sim / bare_cpu - 1):+.1f} % "
          "against bare")
    print(f"        checks and record              {ms(cpu - sim)}  "
          f"{100 * (cpu - sim) / bare_cpu:.1f} % of bare")
    print(f"      Arrow/Parquet writing (client)   {ms(fig['write'])}  "
          f"{100 * fig['write'] / bare_cpu:.1f} % of bare")
    print(f"      rest, outside the samples        {ms(fig['outside'])}  "
          f"{100 * fig['outside'] / bare_cpu:.1f} % of bare (building {fig['build']:.2f} s wall"
          + (", Dask's threads, (de)serialising)" if "worker" in name else ")"))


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
    ap.add_argument("--whole", action="store_true",
                    help="also time the whole bearingcert.campaign call")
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
    what = "SampledSimulator.run" if axis else "Simulator.run"
    print(f"{args.spec}: {n} starts over radii {', '.join(f'{r:.3g}' for r in plan.radii)} "
          f"({plan.reference_kind}), horizon {args.horizon:g} s, {len(plan.batches)} batches; "
          f"planning {t_plan:.2f} s; CPU times per sample (bare: {what})")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "none" / "samples").mkdir(parents=True)
        report("in-process", in_process(plan, tmp / "none"))
        for k in (1, 2):
            report(f"{k} worker(s)", on_cluster(plan, k, tmp / f"w{k}"))
        if args.whole:
            t0 = time.perf_counter()
            r = campaign(f, out=tmp / "full", scheduler="local", workers=2, samples=args.samples,
                         horizon=args.horizon, implementation=axis, gains=gains)
            t_full = time.perf_counter() - t0
            print(f"  whole bearingcert.campaign (plan + 2-worker cluster + run + report): "
                  f"{t_full:.2f} s; {r.headline}")


if __name__ == "__main__":
    main()
