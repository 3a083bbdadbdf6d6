"""A campaign worker's own CPU account, and the work it keeps out of its samples.

No timing is compared with a threshold here (the figures are benchmarks/campaign.py's): the
tests check what is counted where, and that the per-model work is done once.
"""

import json
from fractions import Fraction

import sympy as sp

from bearingcert import campaign
from bearingcert.campaigns import worker
from bearingcert.campaigns.api import TIMING_FILE
from bearingcert.campaigns.plan import plan_campaign
from bearingcert.campaigns.spec import resolve_campaign
from bearingcert.campaigns.store import CPU_FIELD, SIMULATION_CPU_FIELD, TIMING_FIELD
from bearingcert.model import load_formation
from bearingcert.symbolic.intervals import arithmetic

SMALL = {"samples": 6, "radii": [0.3, 0.9], "horizon": 1.0, "batch_size": 3}


def _plan():
    f = load_formation("square")
    return plan_campaign(f, resolve_campaign(f, **SMALL))


def _count(monkeypatch, module, name):
    """Replace ``module.name`` by a wrapper that lists each call's first argument."""
    calls = []
    fn = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(args[0] if name == "compile_interval" else args[1])
        return fn(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_run_batch_splits_each_sample_cpu_time():
    """Each record of a task carries its thread's CPU time and, within it, the run's: the
    run's part is positive and never more than the sample's (a split that leaked from one
    sample into the next would exceed it)."""
    plan = _plan()
    for b in plan.batches:
        for rec in worker.run_batch(plan.job(b), plan.spec):
            assert {TIMING_FIELD, CPU_FIELD, SIMULATION_CPU_FIELD} <= set(rec)
            assert 0.0 < rec[SIMULATION_CPU_FIELD] <= rec[CPU_FIELD]


def test_cpu_times_go_to_timing_json_not_to_the_records(tmp_path):
    r = campaign("square", scheduler="none", out=tmp_path, report=False, **SMALL)
    ids = {rec["id"] for rec in r.records}
    for rec in r.records:
        assert not {TIMING_FIELD, CPU_FIELD, SIMULATION_CPU_FIELD} & set(rec)
    timing = json.loads((tmp_path / "square" / TIMING_FILE).read_text())
    cpu, sim = timing["sample_cpu_s"], timing["sample_simulation_cpu_s"]
    assert set(cpu) == set(sim) == set(timing["sample_wall_time_s"]) == ids
    assert all(0.0 < sim[i] <= cpu[i] for i in ids)
    ex = timing["execution"]
    assert ex["sample_cpu_s"] == sum(cpu.values())
    assert ex["simulation_cpu_s"] == sum(sim.values())
    assert ex["write_cpu_s"] > 0.0  # the batch files were written by this process
    samples = (tmp_path / "square" / "samples.parquet").read_bytes()
    assert CPU_FIELD.encode() not in samples and SIMULATION_CPU_FIELD.encode() not in samples


def test_the_floor_is_solved_with_the_runtime_not_in_a_sample(monkeypatch):
    """The regularisation floor at the horizon: one solve when the model's runtime is built,
    none in the samples (the first sample used to pay for it)."""
    calls = _count(monkeypatch, worker, "regularisation_floor")  # (formation, horizon, ...)
    monkeypatch.setattr(worker, "_RUNTIMES", type(worker._RUNTIMES)())
    plan = _plan()
    job = plan.job(plan.batches[0])
    rt = worker.model_runtime(plan.spec, job)
    assert calls == [plan.settings.horizon]
    records = worker.run_batch(job, plan.spec)
    assert worker.model_runtime(plan.spec, job) is rt
    assert all(rec["t_end"] == plan.settings.horizon for rec in records)
    assert calls == [plan.settings.horizon]


def test_a_constant_enclosure_is_compiled_once(monkeypatch):
    """``interval_of`` keeps the enclosure of a constant: the second call compiles nothing
    and returns the same rationals, which enclose the value (checked exactly)."""
    compiled = _count(monkeypatch, arithmetic, "compile_interval")
    arithmetic._enclosure.cache_clear()
    expr = 1 + sp.sqrt(3) / 7
    first = arithmetic.interval_of(expr)
    second = arithmetic.interval_of(expr)
    assert first == second and len(compiled) == 1
    lo, hi = first
    # (7 (x - 1))^2 = 3 at the value: lo below it, hi above it
    assert (7 * (lo - 1)) ** 2 <= 3 <= (7 * (hi - 1)) ** 2 and lo <= hi
    assert isinstance(lo, Fraction) and hi - lo < Fraction(1, 2 ** 150)
