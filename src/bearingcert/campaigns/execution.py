"""A campaign's execution: in-process, on a local Dask cluster or on a running scheduler.

:func:`execute` runs the missing batches in-process
(``scheduler="none"``), on a Dask ``LocalCluster`` of single-threaded
processes sized to the machine (``"local"``, the default: CasADi's symbolic
construction is not thread-safe) or on a running Dask scheduler (its
address). Each batch's records are written atomically to
``samples/batch-NNNNNN.parquet`` as soon as it finishes; a campaign that is
killed resumes with the same plan and computes only the batches without a
file. Results depend only on the plan: a sample's start comes from the seed
and its (radius, index) (:mod:`bearingcert.campaigns.sampling`), so neither
the batching, the number of workers nor the completion order changes them
(the wall times are kept apart from the records, in ``timing.json``). Dask
reruns a batch whose worker died (:data:`RETRIES`).
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bearingcert.campaigns.axes import user_axes
from bearingcert.campaigns.plan import PLAN_FILE, Batch, CampaignPlan
from bearingcert.campaigns.store import (
    CPU_FIELD,
    SAMPLES_DIR,
    SIMULATION_CPU_FIELD,
    TIMING_FIELD,
    batch_path,
    read_batch,
    write_batch,
)
from bearingcert.campaigns.worker import run_batch
from bearingcert.dynamics.laws import user_laws
from bearingcert.errors import ArgumentError
from bearingcert.fileio import atomic_write
from bearingcert.jsonutil import dumps

__all__ = [
    "RETRIES",
    "ExecutionReport",
    "execute",
    "default_workers",
    "local_cluster",
]

#: Dask retries of a batch whose task failed (a worker that dies has its tasks rerun by
#: the scheduler as well, up to its ``allowed-failures``).
RETRIES = 3


@dataclass(frozen=True)
class ExecutionReport:
    """What :func:`execute` did.

    Attributes
    ----------
    records : tuple of dict
        Every sample's record, in (level, index) order.
    computed : int
        Batches computed by this call.
    reused : int
        Batches read back from earlier runs (resumed).
    scheduler : str
        ``none``, ``local`` or the scheduler's address.
    workers : int
        Worker processes (1 in-process).
    wall_time_s : float
        Wall time of the execution (cluster start-up included).
    sample_times : dict of str to float
        Wall time of each sample computed by this call, by id (not in the records).
    sample_cpu_s : dict of str to float
        CPU time of each sample computed by this call in its worker's thread (the run, its
        checks and its record), by id.
    simulation_cpu_s : dict of str to float
        Of ``sample_cpu_s``, the CPU time in the run itself (``Simulator.run``), by id.
    write_cpu_s : float
        CPU time of this process's thread writing the batch files (Arrow and Parquet).
    """

    records: tuple[dict[str, Any], ...]
    computed: int
    reused: int
    scheduler: str
    workers: int
    wall_time_s: float
    sample_times: dict[str, float] = field(default_factory=dict)
    sample_cpu_s: dict[str, float] = field(default_factory=dict)
    simulation_cpu_s: dict[str, float] = field(default_factory=dict)
    write_cpu_s: float = 0.0


def default_workers() -> int:
    """The number of CPUs this process may use (the local cluster's default size).

    Returns
    -------
    int

    Examples
    --------
    >>> default_workers() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _prepare_dir(plan: CampaignPlan, campaign_dir: Path, fresh: bool) -> set[int]:
    plan_file = campaign_dir / PLAN_FILE
    if fresh:
        for old in sorted((campaign_dir / SAMPLES_DIR).glob("batch-*.parquet")):
            old.unlink()
        if plan_file.exists():
            plan_file.unlink()
    if plan_file.exists():
        import json

        try:
            old_hash = json.loads(plan_file.read_text(encoding="utf-8")).get("config_hash")
        except (OSError, ValueError):
            old_hash = None
        if old_hash != plan.config_hash:
            raise ArgumentError(f"{campaign_dir} holds another campaign (a different spec or "
                                "options): use --fresh (fresh=True) to discard it, or another "
                                "--out directory")
    atomic_write(plan_file, dumps(plan.to_dict()) + "\n")
    done = set()
    for b in plan.batches:
        if read_batch(batch_path(campaign_dir, b.index), plan.config_hash) is not None:
            done.add(b.index)
    return done


def execute(
    plan: CampaignPlan,
    *,
    campaign_dir: str | os.PathLike[str] | None = None,
    scheduler: str = "local",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    fresh: bool = False,
) -> ExecutionReport:
    """Run a plan's missing batches and return every record.

    Parameters
    ----------
    plan : CampaignPlan
        The plan.
    campaign_dir : str or path-like, optional
        Where the batches are streamed (and read back when resuming); None
        keeps everything in memory.
    scheduler : str
        ``"none"`` (in-process), ``"local"`` (a Dask ``LocalCluster`` of
        single-threaded processes) or a Dask scheduler's address.
    workers : int, optional
        Size of the local cluster; default :func:`default_workers`.
    progress : callable, optional
        Called as ``progress(samples_done, samples_total)`` once at the start
        and after every batch; an exception it raises stops the campaign
        (the batches written so far are kept).
    fresh : bool
        Discard an earlier campaign in ``campaign_dir`` instead of resuming it.

    Returns
    -------
    ExecutionReport

    Raises
    ------
    ArgumentError
        When ``campaign_dir`` holds a different campaign (and not ``fresh``),
        or for a bad ``scheduler`` / ``workers``.
    """
    clock = time.perf_counter()
    if workers is not None and int(workers) < 1:
        raise ArgumentError(f"workers must be at least 1, got {workers}")
    cdir = None if campaign_dir is None else Path(campaign_dir)
    done: set[int] = set() if cdir is None else _prepare_dir(plan, cdir, fresh)
    sizes = {b.index: b.stop - b.start for b in plan.batches}
    total = plan.n_samples
    results: dict[int, list[dict[str, Any]]] = {}
    count = {"samples": sum(sizes[i] for i in done)}
    if progress is not None:
        progress(count["samples"], total)

    sample_times: dict[str, float] = {}
    sample_cpu: dict[str, float] = {}
    simulation_cpu: dict[str, float] = {}
    writing = {"cpu": 0.0}

    def finished(index: int, records: list[dict[str, Any]]) -> None:
        for rec in records:
            sample_times[rec["id"]] = float(rec.pop(TIMING_FIELD))
            sample_cpu[rec["id"]] = float(rec.pop(CPU_FIELD))
            simulation_cpu[rec["id"]] = float(rec.pop(SIMULATION_CPU_FIELD))
        if cdir is not None:
            cpu = time.thread_time()
            write_batch(batch_path(cdir, index), records, plan.parameter_names,
                        plan.config_hash, index)
            writing["cpu"] += time.thread_time() - cpu
        results[index] = records
        count["samples"] += sizes[index]
        if progress is not None:
            progress(count["samples"], total)

    pending = [b for b in plan.batches if b.index not in done]
    name = str(scheduler).strip()
    n_workers = 1
    if pending:
        if name.lower() in ("none", "in-process", "inprocess"):
            name = "none"
            for b in pending:
                finished(b.index, run_batch(plan.job(b), plan.spec))
        else:
            n_workers = _run_dask(plan, pending, name, workers, finished)
    records: list[dict[str, Any]] = []
    for b in plan.batches:
        recs = results.get(b.index)
        if recs is None:
            recs = read_batch(batch_path(cdir, b.index), plan.config_hash) if cdir else None
            if recs is None:  # pragma: no cover - a file removed while running
                raise ArgumentError(f"batch {b.index} is missing from {cdir}")
        records.extend(recs)
    records.sort(key=lambda r: (r["level"], r["index"]))
    return ExecutionReport(records=tuple(records), computed=len(pending), reused=len(done),
                           scheduler=name if pending else "none (all batches on disk)",
                           workers=n_workers, wall_time_s=time.perf_counter() - clock,
                           sample_times=sample_times, sample_cpu_s=sample_cpu,
                           simulation_cpu_s=simulation_cpu, write_cpu_s=writing["cpu"])


def _warm() -> bool:
    """Import the worker's modules (run once on every worker of a fresh cluster)."""
    import bearingcert.campaigns.worker  # noqa: F401
    import bearingcert.simulation.integrate  # noqa: F401

    return True


_TRIM = "MALLOC_TRIM_THRESHOLD_"


def local_cluster(workers: int | None = None) -> Any:
    """A Dask ``LocalCluster`` for campaigns: ``workers`` single-threaded processes.

    Processes with one thread each (CasADi's symbolic construction is not
    thread-safe), no dashboard, and without the ``MALLOC_TRIM_THRESHOLD_=65536``
    that Dask's nannies set for their workers by default: with it, glibc
    returns memory to the system so eagerly that every CasADi integration runs
    about 25 % slower (measured on paper-case1; any explicit value also turns off
    glibc's dynamic mmap threshold), so the workers are spawned with the
    variable unset, even when this process has it. The scheduler's HTTP routes
    listen on a free local port. A real cluster (``scheduler=ADDRESS``) keeps
    its own configuration.

    Parameters
    ----------
    workers : int, optional
        Worker processes; default :func:`default_workers`.

    Returns
    -------
    distributed.LocalCluster
        Started; close it (or use it as a context manager).
    """
    import dask
    from distributed import LocalCluster

    n = int(workers) if workers is not None else default_workers()
    if n < 1:
        raise ArgumentError(f"workers must be at least 1, got {workers}")
    # the workers inherit this process's environment: an earlier Dask cluster in it may
    # have left the variable there (nannies write their pre-spawn environment into it)
    saved = os.environ.pop(_TRIM, None)
    try:
        with dask.config.set({f"distributed.nanny.pre-spawn-environ.{_TRIM}": None}):
            # the scheduler serves its health routes over HTTP even without a dashboard, on
            # port 8787 by default: a free port instead (no "port in use" warning beside
            # another cluster)
            return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                dashboard_address=None,
                                scheduler_kwargs={"dashboard": False,
                                                  "dashboard_address": "127.0.0.1:0"})
    finally:
        if saved is not None:
            os.environ[_TRIM] = saved


def _run_dask(plan: CampaignPlan, pending: Sequence[Batch], scheduler: str,
              workers: int | None, finished: Callable[[int, list[dict[str, Any]]], None]) -> int:
    from distributed import Client, as_completed

    cluster = None
    if scheduler.lower() == "local":
        cluster = local_cluster(workers)
        client = Client(cluster)
    else:
        if workers is not None:
            raise ArgumentError("workers sizes the local cluster only: a running scheduler "
                                f"({scheduler}) has its own workers")
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, ValueError, TimeoutError) as err:
            raise ArgumentError(f"cannot connect to the Dask scheduler {scheduler!r}: "
                                f"{' '.join(str(err).split())[:200]}") from None
    futures: list[Any] = []
    try:
        client.run(_warm)
        n_workers = len(client.scheduler_info().get("workers", {})) or 1
        spec = client.scatter(plan.spec, broadcast=True)
        laws = user_laws()  # a law registered in a script or a test module: ship it
        axes = user_axes()  # and so an axis
        tag = uuid.uuid4().hex[:8]
        index = {}
        for b in pending:
            fut = client.submit(run_batch, plan.job(b), spec, laws, axes, pure=False,
                                retries=RETRIES,
                                key=f"bearingcert-campaign-{plan.config_hash[:12]}-{tag}-{b.index}")
            index[fut.key] = b.index
            futures.append(fut)
        for fut in as_completed(futures):
            finished(index[fut.key], fut.result())
        return n_workers
    finally:
        if futures:
            client.cancel(futures)
        client.close()
        if cluster is not None:
            cluster.close()
