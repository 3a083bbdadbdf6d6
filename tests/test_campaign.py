"""Monte Carlo campaigns: determinism, resumption, statistics, proofs held against runs, CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from scipy.stats import beta
from typer.testing import CliRunner

from bearingcert.campaigns import campaign, replay
from bearingcert.campaigns import plan as plan_mod
from bearingcert.campaigns import store as store_mod
from bearingcert.campaigns.certified import start_certified
from bearingcert.campaigns.plan import level_formation, plan_campaign
from bearingcert.campaigns.store import batch_path, read_batch
from bearingcert.campaigns.worker import model_runtime, runtime_cache_info, simulate_sample
from bearingcert.campaigns.sampling import gain_points, parameter_points, sample_start
from bearingcert.campaigns.spec import parse_gains, resolve_campaign
from bearingcert.campaigns.stats import clopper_pearson
from bearingcert.cli.app import app
from bearingcert.errors import ArgumentError, NumericalApproximationWarning
from bearingcert.fileio import read_positions
from bearingcert.proofs.ball import compensation_free_certificate
from bearingcert.simulation import Simulator
from bearingcert.model import formation_from_dict, load_formation, loads_formation
from bearingcert.dynamics.laws import LAWS, ControlLaw, register_law, user_laws

#: A small, fast campaign on the shipped square (certified ball: ||e(0)|| < 0.7071).
SMALL = {"samples": 12, "radii": [0.3, 0.9], "horizon": 2.0, "batch_size": 5}


def _strip(records):
    """Records without the wall time (the only field that is not deterministic)."""
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in records]


def _square_text(**changes) -> str:
    return yaml.safe_dump(_square_dict(**changes))


def _square_dict(**changes):
    data = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    data.update(changes)
    return data


# --------------------------------------------------------------------------- statistics


@pytest.mark.parametrize("n", [1, 5, 20, 137, 1000])
def test_clopper_pearson_zero_failures_closed_form(n):
    alpha = 0.05
    low, high = clopper_pearson(n, n)          # n successes, 0 failures
    assert high == 1.0
    assert low == pytest.approx((alpha / 2) ** (1 / n), rel=1e-10)
    low0, high0 = clopper_pearson(0, n)        # the failure probability's interval
    assert low0 == 0.0
    assert high0 == pytest.approx(1 - (alpha / 2) ** (1 / n), rel=1e-10)


@pytest.mark.parametrize("k,n", [(1, 10), (7, 10), (50, 200), (199, 200)])
def test_clopper_pearson_against_beta_quantiles(k, n):
    low, high = clopper_pearson(k, n)
    assert low == pytest.approx(beta.ppf(0.025, k, n - k + 1), rel=1e-8)
    assert high == pytest.approx(beta.ppf(0.975, k + 1, n - k), rel=1e-8)


# --------------------------------------------------------------------------- sampling


def test_starts_on_spheres_and_in_balls_are_seeded():
    f = load_formation("paper-case1")
    nl = f.n_leaders
    for sampling in ("sphere", "ball"):
        starts = [sample_start(f.targets, nl, 0.7, sampling, 3, 2, j) for j in range(50)]
        norms = np.array([np.linalg.norm(x - f.targets[nl:]) for x in starts])
        if sampling == "sphere":
            assert np.allclose(norms, 0.7, rtol=1e-14)
        else:
            assert np.all(norms <= 0.7) and norms.min() < 0.7
        again = sample_start(f.targets, nl, 0.7, sampling, 3, 2, 17)
        assert np.array_equal(again, starts[17])                # independent of order
    assert not np.array_equal(sample_start(f.targets, nl, 0.7, "sphere", 4, 2, 0),
                              sample_start(f.targets, nl, 0.7, "sphere", 3, 2, 0))


def test_gain_and_parameter_points():
    assert gain_points(parse_gains("5:15:3,2"), 0, (1, 1)) == [(5.0, 2.0), (10.0, 2.0),
                                                                (15.0, 2.0)]
    box = gain_points(parse_gains("5:15,1:2", random=40), 9, (1, 1))
    assert len(box) == 40 and all(5 <= a <= 15 and 1 <= b <= 2 for a, b in box)
    assert box == gain_points(parse_gains("5:15,1:2", random=40), 9, (1, 1))
    pts = parameter_points({"k": (0.0, 1.0), "c": (2.0, 3.0)}, {"k": 0.5, "c": 2.5}, "grid", 2, 0)
    assert pts == [{"k": 0.0, "c": 2.0}, {"k": 0.0, "c": 3.0}, {"k": 1.0, "c": 2.0},
                   {"k": 1.0, "c": 3.0}]


def test_float_shortcut_agrees_with_the_exact_certificate():
    """The campaign's 'certified' is compensation_free_certificate(..., x0).holds."""
    f = load_formation("square")
    plan = plan_campaign(f, resolve_campaign(f, samples=1, radii=[0.5]))
    cert = plan.certificates[0]
    nl = f.n_leaders
    for r in (0.1, 0.5, 0.7, cert.limit, cert.limit * (1 + 1e-12), cert.limit * (1 - 1e-12),
              0.70711, 0.9):
        for j in range(5):
            x = f.targets.copy()
            x[nl:] = sample_start(f.targets, nl, r, "sphere", 0, 0, j)
            exact = compensation_free_certificate(
                f, plan.lambda_lower, psitilde_sup=cert.psitilde_sup, vtilde=cert.vtilde,
                a=cert.a, x0=x)
            expected = exact.holds and exact.r <= cert.assumption1_radius
            assert start_certified(cert, f, x) == expected, (r, j)


# --------------------------------------------------------------------------- determinism


def test_deterministic_in_process_one_and_two_workers():
    """The same records in-process, on a 1-worker LocalCluster and on a 2-worker scheduler."""
    from distributed import Client, LocalCluster

    base = campaign("square", scheduler="none", **SMALL)
    assert base.n_samples == 12 and len(base.plan.batches) == 4
    other_batching = campaign("square", scheduler="none", **{**SMALL, "batch_size": 6})
    assert _strip(other_batching.records) == _strip(base.records)
    one = campaign("square", scheduler="local", workers=1, **SMALL)
    assert one.execution["workers"] == 1
    assert _strip(one.records) == _strip(base.records)
    longer = {**SMALL, "samples": 24, "batch_size": 2, "horizon": 4.0}
    base_longer = campaign("square", scheduler="none", **longer)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        # the test's own client only asks for the workers' pids and is closed before the
        # campaigns run: two clients of one scheduler in one process may mix event loops
        with Client(cluster) as client:
            pids = client.run(os.getpid)
        two = campaign("square", scheduler=cluster.scheduler_address, **SMALL)
        assert two.execution["workers"] == 2
        assert _strip(two.records) == _strip(base.records)
        assert [lv.to_dict() for lv in two.levels] == [lv.to_dict() for lv in base.levels]
        # a worker that dies mid-campaign has its batches rerun: nothing lost, nothing changed
        killed = []

        def kill_a_worker(done, total):
            if done and not killed:
                victim = sorted(pids)[0]
                killed.append(victim)
                os.kill(pids[victim], signal.SIGKILL)

        survived = campaign("square", scheduler=cluster.scheduler_address,
                            progress=kill_a_worker, **longer)
        assert killed and survived.n_samples == 24
        with Client(cluster) as client:
            assert killed[0] not in client.scheduler_info()["workers"]    # it did die
        assert _strip(survived.records) == _strip(base_longer.records)


def test_local_cluster_beside_another_on_port_8787():
    """No 'port in use' warning (an error here) when another cluster holds 8787."""
    import socket

    from distributed import Client

    from bearingcert.campaigns.execution import local_cluster

    holder = socket.socket()
    try:
        try:
            holder.bind(("", 8787))
            holder.listen(1)
        except OSError:
            pass                     # already taken by someone else: the same situation
        with local_cluster(1) as cluster, Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 1
            env = client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
            assert list(env.values()) == [None]
    finally:
        holder.close()


def test_one_build_per_model_and_process():
    f = load_formation("square")
    before = runtime_cache_info()["builds"]
    r = campaign(f, scheduler="none", samples=20, radii=[0.2, 0.4], horizon=1.0, batch_size=3,
                 gains={"a": [10, 20, 2], "b": [2.0], "random": None})
    assert len(r.plan.models) == 2 and len(r.plan.batches) == 16
    assert runtime_cache_info()["builds"] - before == 2


def test_gain_points_share_one_simulator_and_keep_their_numbers():
    """The gains are runtime parameters: two gain points, one simulator built, and each
    record is the run of a simulator built on that gain point's own formation."""
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.simulation import Simulator

    f = load_formation("square")
    before = runtime_cache_info()
    r = campaign(f, scheduler="none", samples=4, radii=[0.3], horizon=1.0, batch_size=2,
                 gains={"a": [10, 20, 2], "b": [2.0], "random": None})
    after = runtime_cache_info()
    assert after["builds"] - before["builds"] == 2
    assert after["simulators"] - before["simulators"] == 1
    assert after["build_s"] >= before["build_s"]
    plan = r.plan
    for model in plan.models:
        own = Simulator(level_formation(plan.spec, model.to_dict(), plan.settings.model_dump(),
                                        plan.source))
        for rec in (x for x in r.records if x["model"] == model.index):
            traj = own.run(np.asarray(rec["x0"]).reshape(-1, 2))
            assert rec["final_error"] == float(traj.error_norm[-1])
            assert rec["peak_control"] == float(traj.control[:, f.n_leaders:].max())


def test_parameter_points_share_one_simulator_and_keep_their_numbers():
    """The dynamics parameters are runtime parameters: three parameter points x two gain
    points, one simulator built, and each record is the run of a simulator built on its
    model's own formation (built here, independently)."""
    from bearingcert.simulation import Simulator

    f = load_formation("square-class")
    before = runtime_cache_info()
    r = campaign(f, scheduler="none", samples=2, radii=[0.3], horizon=1.0, batch_size=2,
                 parameter_sampling="grid", parameter_points=3,
                 gains={"a": [10, 20, 2], "b": [2.0], "random": None})
    after = runtime_cache_info()
    plan = r.plan
    assert len(plan.models) == 6 and len({m.parameters["k"] for m in plan.models}) == 3
    assert after["builds"] - before["builds"] == 6
    assert after["simulators"] - before["simulators"] == 1
    for model in plan.models:
        own = Simulator(level_formation(plan.spec, model.to_dict(), plan.settings.model_dump(),
                                        plan.source))
        for rec in (x for x in r.records if x["model"] == model.index):
            traj = own.run(np.asarray(rec["x0"]).reshape(-1, 2))
            assert rec["parameters"] == model.parameters
            assert rec["final_error"] == float(traj.error_norm[-1])
            assert rec["peak_error"] == float(traj.error_norm.max())
            assert rec["peak_control"] == float(traj.control[:, f.n_leaders:].max())
            assert rec["steps"] == traj.stats.steps


# --------------------------------------------------------------------------- resumption


class _Stop(Exception):
    pass


def test_resume_after_an_interrupted_campaign(tmp_path):
    full = campaign("square", scheduler="none", out=tmp_path / "full", report=False, **SMALL)
    calls = []

    def stop_after_two(done, total):
        calls.append(done)
        if len(calls) == 3:            # the start, then two batches
            raise _Stop()

    with pytest.raises(_Stop):
        campaign("square", scheduler="none", out=tmp_path / "cut", progress=stop_after_two,
                 **SMALL)
    cdir = tmp_path / "cut" / "square"
    assert len(list((cdir / "samples").glob("batch-*.parquet"))) == 2
    assert not (cdir / "campaign.json").exists()
    resumed = campaign("square", scheduler="none", out=tmp_path / "cut", report=False, **SMALL)
    assert resumed.execution["batches_reused"] == 2
    assert resumed.execution["batches_computed"] == len(resumed.plan.batches) - 2
    assert _strip(resumed.records) == _strip(full.records)
    a = json.loads((cdir / "campaign.json").read_text())
    b = json.loads((tmp_path / "full" / "square" / "campaign.json").read_text())
    assert a["levels"] == b["levels"] and a["certified_radius"] == b["certified_radius"]
    again = campaign("square", scheduler="none", out=tmp_path / "cut", report=False, **SMALL)
    assert again.execution["batches_computed"] == 0
    with pytest.raises(ArgumentError, match="another campaign"):
        campaign("square", scheduler="none", out=tmp_path / "cut", report=False,
                 **{**SMALL, "seed": 1})
    fresh = campaign("square", scheduler="none", out=tmp_path / "cut", report=False, fresh=True,
                     **{**SMALL, "seed": 1})
    assert fresh.execution["batches_reused"] == 0


def test_resume_after_the_process_is_killed(tmp_path):
    """SIGKILL a CLI campaign after its first batch file; the same command finishes it."""
    args = ["campaign", "paper-case1", "--samples", "60", "--radii", "0.5,1.0", "--horizon",
            "10", "--batch-size", "5", "--scheduler", "none", "--out", str(tmp_path / "c"),
            "--no-report"]
    cdir = tmp_path / "c" / "paper-case1"
    proc = subprocess.Popen([sys.executable, "-m", "bearingcert", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if list((cdir / "samples").glob("batch-*.parquet")):
                break
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    written = len(list((cdir / "samples").glob("batch-*.parquet")))
    assert 1 <= written < 12
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["execution"]["batches_reused"] == written
    reference = campaign("paper-case1", scheduler="none", samples=60, radii=[0.5, 1.0],
                         horizon=10, batch_size=5)
    stored = [r for b in reference.plan.batches
              for r in read_batch(batch_path(cdir, b.index), reference.plan.config_hash)]
    assert _strip(stored) == _strip(reference.records)


# --------------------------------------------------------------------------- proofs and runs


def test_square_every_certified_start_converges(tmp_path):
    r = campaign("square", scheduler="none", samples=60, radii=[0.2, 0.45, 0.65, 0.7, 1.0],
                 horizon=10, out=tmp_path)
    limit = r.certified_radius["ball"]["radius"]
    assert r.certified_radius["ball"]["holds"] and limit == pytest.approx(0.7071, abs=1e-4)
    certified = [x for x in r.records if x["certified"]]
    assert len(certified) == 48                    # every start at the four radii below 0.7071
    assert all(x["e0"] < limit for x in certified)
    assert not any(x["certified"] for x in r.records if x["e0"] > limit)
    assert all(x["outcome"] == "converged" and x["proof_check"] == "consistent"
               for x in certified)
    sharpened = [x for x in r.records if x["inside_sharpened"]]
    assert sharpened and all(x["outcome"] == "converged" for x in sharpened)
    assert r.exit_code == 0 and not r.violations
    for lv in r.levels:
        assert lv.ci[0] <= lv.p <= lv.ci[1]
        assert lv.min_pair_distance is not None and lv.min_pair_distance > 0
    doc = json.loads((tmp_path / "square" / "campaign.json").read_text())
    assert {"levels", "certified_radius", "worst", "samples"} <= set(doc)
    assert {"radius", "n", "converged", "p", "ci"} <= set(doc["levels"][0])
    assert set(doc["certified_radius"]) == {"ball", "pattern", "paper", "sharpened"}
    assert all(w["replay"] for w in doc["worst"])
    html = (tmp_path / "square" / "campaign.html").read_text()
    assert "<svg" in html and "http" not in html.split("<svg", 1)[0].replace(
        "http://www.w3.org", "")
    run = html.split("<h2>Run</h2>", 1)[1]  # the options as key = value lines, not a dict
    assert "\n  samples = 60\n" in run and "\n  radii = 0.2, 0.45, 0.65, 0.7, 1\n" in run
    assert "{&#39;" not in run and "{'" not in run
    assert (tmp_path / "square" / "campaign.pdf").read_bytes().startswith(b"%PDF")


def test_all_pairs_distance_and_records(tmp_path):
    f = load_formation("paper-case1")
    plan = plan_campaign(f, resolve_campaign(f, samples=2, radii=[1.5], horizon=3))
    job = plan.job(plan.batches[0])
    rec, traj = simulate_sample(model_runtime(plan.spec, job), job, 1)
    x = traj.x
    i, j = np.triu_indices(f.n, 1)
    brute = float(np.linalg.norm(x[:, i] - x[:, j], axis=-1).min())
    assert rec["min_pair_distance"] == pytest.approx(brute, rel=1e-12)
    assert rec["min_pair_distance"] <= traj.min_edge_length.min() + 1e-12
    assert rec["peak_control"] == pytest.approx(float(traj.control[:, f.n_leaders:].max()))
    assert rec["peak_error"] == pytest.approx(float(traj.error_norm.max()))
    assert rec["steps"] == traj.stats.steps and len(rec["x0"]) == f.n_followers * 2
    assert set(rec) == set(store_mod.RECORD_FIELDS)
    # the record is a SampleRecord: its fields are the Arrow schema's columns, and a record
    # that lacks one (or carries another) is refused rather than written with a null column
    store_mod.SampleRecord(**rec)
    path = store_mod.write_batch(tmp_path / "b.parquet", [rec], [], "h", 0)
    assert store_mod.read_batch(path, "h")[0]["outcome"] == rec["outcome"]
    with pytest.raises(ValueError, match=r"missing \['outcome'\]"):
        store_mod.write_batch(tmp_path / "c.parquet",
                              [{k: v for k, v in rec.items() if k != "outcome"}], [], "h", 0)


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "bipyramid-3d"])
def test_psi_along_runs_equals_the_checks_evaluator(name):
    from bearingcert.certificate.promise import psitilde_on
    from bearingcert.checks.trajectory import psi_along_trajectory

    f = load_formation(name)
    plan = plan_campaign(f, resolve_campaign(f, samples=1, radii=[0.3], horizon=1.0))
    job = plan.job(plan.batches[0])
    rt = model_runtime(plan.spec, job)
    rec, traj = simulate_sample(rt, job, 0)
    assert np.array_equal(rt.psi(traj.t, traj.x), psi_along_trajectory(rt.formation, traj.t, traj.x))
    assert np.array_equal(rt.bound(traj.t), psitilde_on(rt.formation, traj.t))
    psi = psi_along_trajectory(rt.formation, traj.t, traj.x)
    assert rec["psi_ratio"] == pytest.approx(float((psi / psitilde_on(rt.formation, traj.t)[:, None]).max()))


def test_a_failing_integration_is_recorded_not_raised():
    text = _square_text(simulation={"horizon": 5, "max_steps": 10})
    f = loads_formation(text, "yaml", "tiny-steps.yaml")
    r = campaign(f, scheduler="none", samples=4, radii=[0.3, 0.9])
    assert r.n_samples == 4
    assert all(x["outcome"] == "inconclusive" and "too much work" in x["reason"]
               for x in r.records)
    # certified starts whose integration failed cannot be held against the proof
    assert {x["proof_check"] for x in r.records if x["certified"]} == {"unverified"}
    assert r.exit_code == 3


def test_an_inaccurate_run_is_inconclusive():
    # fixed-step rk with a step far too coarse for its tolerance: the step-doubling
    # estimate exceeds it, so the runs are recorded as inconclusive, whatever they show
    text = _square_text(simulation={"horizon": 2, "integrator": "rk"})
    f = loads_formation(text, "yaml", "coarse-rk.yaml")
    with pytest.warns(NumericalApproximationWarning, match="no error control"):
        r = campaign(f, scheduler="none", samples=3, radii=[0.3])
    assert r.n_samples == 3
    assert all(x["outcome"] == "inconclusive" and x["reason"].startswith("not accurate: ")
               for x in r.records)
    assert {x["proof_check"] for x in r.records if x["certified"]} == {"unverified"}


def test_any_exception_in_a_sample_is_recorded(monkeypatch):
    real = Simulator.run
    state = {"n": 0}

    def flaky(self, x0=None, **kw):
        state["n"] += 1
        if state["n"] == 2:
            raise RuntimeError("a solver blew up")
        return real(self, x0, **kw)

    monkeypatch.setattr(Simulator, "run", flaky)
    f = load_formation("square")
    r = campaign(f, scheduler="none", samples=3, radii=[0.95], horizon=1.0)
    outcomes = [x["outcome"] for x in r.records]
    assert outcomes.count("inconclusive") == 1 and outcomes.count("converged") == 2
    bad = next(x for x in r.records if x["outcome"] == "inconclusive")
    assert "RuntimeError: a solver blew up" in bad["reason"]


def test_a_contradicted_proof_is_a_loud_failure(monkeypatch, tmp_path):
    """A certificate that promises too much (a 1000 times larger gain a) is caught."""
    real = plan_mod.level_certificate

    def overclaiming(*args, **kw):
        cert = real(*args, **kw)
        return dataclasses.replace(cert, a=cert.a * 1000)

    monkeypatch.setattr(plan_mod, "level_certificate", overclaiming)
    result = CliRunner().invoke(app, ["campaign", "square", "--samples", "4", "--radius", "0.5",
                                      "--horizon", "2", "--scheduler", "none", "--out",
                                      str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert "PROOF CONTRADICTED" in result.stderr
    doc = json.loads((tmp_path / "square" / "campaign.json").read_text())
    assert len(doc["violations"]) == 4 and doc["exit_code"] == 1
    assert doc["worst"][0]["why"].startswith("contradicts the proof")
    assert "Proof contradicted" in (tmp_path / "square" / "campaign.html").read_text()


def test_parameters_are_sampled_and_the_bound_checked():
    base = _square_dict(parameters={"k": [0.02, 0.07]},
                        dynamics={"default": ["k*sin(i*x1)/(t+1)", "k*sin(i*x2)/(t+1)"]})
    f = loads_formation(json.dumps(base), "json", "square-k.json")
    assert f.parameters == {"k": pytest.approx(0.045)}
    r = campaign(f, scheduler="none", samples=2, radii=[0.4], horizon=1.0,
                 parameter_sampling="grid", parameter_points=3)
    assert [m.parameters["k"] for m in r.plan.models] == pytest.approx([0.02, 0.045, 0.07])
    assert [x["parameters"]["k"] for x in r.records] == pytest.approx([0.02] * 2 + [0.045] * 2
                                                                       + [0.07] * 2)
    assert all(x["bound_respected"] for x in r.records)
    assert all(p.holds for p in r.plan.model_proofs)
    # a class wider than the bound claims: its members exceed psitilde, and nothing is certified
    wide = {**base, "parameters": {"k": [0.02, 0.2]}}
    g = loads_formation(json.dumps(wide), "json", "square-wide.json")
    r2 = campaign(g, scheduler="none", samples=3, radii=[0.4], horizon=1.0,
                  parameter_sampling="grid", parameter_points=2)
    top = [x for x in r2.records if x["parameters"]["k"] == 0.2]
    assert top and not any(x["bound_respected"] for x in top)
    assert not any(x["certified"] for x in top)
    assert not r2.plan.model_proofs[-1].holds
    assert "Assumption 1" in r2.plan.model_proofs[-1].reason


def test_gain_sweep_speed_factors_and_options():
    r = campaign("square", scheduler="none", samples=2, radii=[0.3, 0.6], horizon=1.0,
                 gains=parse_gains("10:20:2,1:2:2"))
    assert [(m.a, m.b) for m in r.plan.models] == [(10, 1), (10, 2), (20, 1), (20, 2)]
    assert {(x["a"], x["b"]) for x in r.records} == {(10, 1), (10, 2), (20, 1), (20, 2)}
    assert r.gain_boundaries and r.gain_boundaries[0]["a_ball"] is not None
    from bearingcert.campaigns.report import campaign_figures

    assert "gains" in campaign_figures(r)
    f2 = load_formation("paper-case2")
    g = level_formation(f2.spec.model_dump(), {"a": 15, "b": 1, "speed": 0.5, "parameters": {}},
                        f2.simulation.model_dump())
    assert str(g.leader_velocity[0]) == "1/20"
    r2 = campaign(f2, scheduler="none", samples=1, radii=[0.3], horizon=1.0,
                  speed_factors=[0.0, 2.0])
    assert [x["speed"] for x in r2.records] == [0.0, 2.0]
    assert {m.speed for m in r2.plan.models} == {0.0, 2.0}
    with pytest.raises(ArgumentError, match="fixed"):
        campaign("square", scheduler="none", samples=1, radii=[0.3], speed_factors=[2.0])
    with pytest.raises(ArgumentError, match="horizn"):
        campaign("square", scheduler="none", horizn=1.0)
    with pytest.raises(ArgumentError, match="samples"):
        resolve_campaign(load_formation("square"), samples=0)


def test_default_radii_reach_twice_the_certified_radius():
    f = load_formation("square")
    plan = plan_campaign(f, resolve_campaign(f, samples=200))
    assert len(plan.radii) == 8 and plan.n_samples == 200
    assert plan.radii[-1] == pytest.approx(2 * plan.nominal.limit)
    assert "proof" in plan.reference_kind
    p1 = plan_campaign(load_formation("paper-case1"),
                       resolve_campaign(load_formation("paper-case1")))
    # no compensation-free ball on paper-case1, but the sliding-pattern certificate covers
    # its whole geometric limit r_sigma = 3/sqrt(2) at the spec's eps = 1e-6 (the practical
    # radius of docs/theory.md 15.5): the radii reach twice that
    assert p1.nominal.holds and "sliding-pattern" in p1.nominal.reason
    assert p1.nominal.limit == pytest.approx(3 / 2**0.5, rel=1e-5)
    assert p1.nominal.limit <= 3 / 2**0.5
    assert p1.radii[-1] == pytest.approx(2 * p1.nominal.limit)
    assert "proof" in p1.reference_kind


# --------------------------------------------------------------------------- replay and CLI


def test_worst_cases_replay_exactly(tmp_path):
    r = campaign("square", scheduler="none", samples=6, radii=[0.4, 1.2], horizon=3.0,
                 out=tmp_path)
    assert r.worst
    for w in r.worst:
        rep = replay(w.id, tmp_path, "square")
        assert rep.reproduced, rep.differences
        assert rep.files["trajectory"].is_file()
        x0 = read_positions(w.x0_file)
        stored = next(x for x in r.records if x["id"] == w.id)
        assert np.array_equal(x0.ravel(), np.asarray(stored["x0"]))
        spec_f = load_formation(w.spec_file)
        traj = Simulator(spec_f).run(x0)
        assert traj.final_error == pytest.approx(stored["final_error"], rel=1e-9)
    cli = CliRunner().invoke(app, ["campaign", "square", "--out", str(tmp_path), "--replay",
                                   r.worst[0].id, "--json"])
    assert cli.exit_code == 0, cli.output
    assert json.loads(cli.stdout)["reproduced"] is True
    sim = CliRunner().invoke(app, ["simulate", r.worst[0].spec_file, "--x0", r.worst[0].x0_file,
                                   "--json"])
    assert json.loads(sim.stdout)["final_error"] == pytest.approx(
        r.worst[0].record["final_error"], rel=1e-2)
    bad = CliRunner().invoke(app, ["campaign", "square", "--out", str(tmp_path), "--replay",
                                   "L99-0"])
    assert bad.exit_code == 2


def test_campaign_cli_json_and_summary(tmp_path):
    args = ["campaign", "square", "--samples", "4", "--radii", "0.3,0.8", "--horizon", "1",
            "--scheduler", "none", "--out", str(tmp_path)]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["n_samples"] == 4 and len(doc["levels"]) == 2
    text = CliRunner().invoke(app, args)
    assert text.exit_code == 0 and "certified radius" in text.stdout


@pytest.mark.parametrize("section,message", [
    ({"samples": 0}, "campaign.samples"),
    ({"sampling": "cube"}, "campaign.sampling"),
    ({"radii": [0.1, -1]}, "campaign.radii"),
    ({"gains": {"a": [1, 2], "b": 1}}, "campaign.gains"),
    ({"speed_factors": [2.0]}, "campaign.speed_factors"),
    ({"bogus": 1}, "campaign.bogus"),
])
def test_a_bad_campaign_section_is_rejected(tmp_path, section, message):
    path = tmp_path / "bad.yaml"
    path.write_text(_square_text(campaign=section))
    result = CliRunner().invoke(app, ["campaign", str(path), "--scheduler", "none", "--out",
                                      str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "bad.yaml" in lines[0]


def test_a_good_campaign_section_is_used(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(_square_text(campaign={"samples": 4, "radii": [0.25], "horizon": 1.0,
                                           "seed": 5, "batch_size": 2}))
    r = campaign(load_formation(path), scheduler="none")
    assert r.n_samples == 4 and len(r.plan.batches) == 2 and r.plan.options.seed == 5
    r2 = campaign(load_formation(path), scheduler="none", samples=2)     # keywords win
    assert r2.n_samples == 2
    assert math.isclose(r2.records[0]["e0"], 0.25, rel_tol=1e-12)


class _HalfLaw(ControlLaw):
    """A law defined in this test module: the plain law at half the gain (issue 21, plugins)."""

    name = "test-half-plain"
    title = "a xi / 2"
    uses_b = False
    uses_eps = False

    def _casadi_term(self, xi, a, b, psitilde, eps):
        return 0.5 * a * xi

    def _numpy_term(self, xi, a, b, psitilde, eps):
        return 0.5 * a * xi


def test_a_law_registered_in_a_test_module_runs_on_dask_workers():
    """Dask workers are spawned processes that never imported this module: the campaign ships
    the laws registered beyond the built-in ones with every batch, and the records on a
    LocalCluster are the in-process ones (a law the workers missed would fail every sample)."""
    law = register_law(_HalfLaw(), replace=True)
    try:
        assert law in user_laws()
        d = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
        d["simulation"] = {**d.get("simulation", {}), "law": law.name}
        f = formation_from_dict(d)
        small = {"samples": 4, "radii": [0.3], "horizon": 1.0, "batch_size": 2}
        here = campaign(f, scheduler="none", **small)
        there = campaign(f, scheduler="local", workers=1, **small)
        assert {r["outcome"] for r in here.records} <= {"converged", "bounded"}
        assert _strip(there.records) == _strip(here.records)
    finally:
        LAWS.pop(law.name, None)


def _closest_by_hand(x, I, J):
    """Every (time, pair) in time order, then pair order; the first strictly smaller wins."""
    best, at = math.inf, (0, 0)
    for k in range(x.shape[0]):
        for q in range(I.size):
            d = math.sqrt(sum((float(x[k, I[q], c]) - float(x[k, J[q], c])) ** 2
                              for c in range(x.shape[2])))
            if d < best:
                best, at = d, (k, q)
    return best, at


@pytest.mark.parametrize("block", [None, 7])
def test_closest_pair_against_every_pair_by_hand(monkeypatch, block):
    from bearingcert.campaigns import worker

    if block is not None:   # the large-formation path: blocks of times, the norm per time
        monkeypatch.setattr(worker, "PAIR_BLOCK", block)
    rng = np.random.default_rng(5)
    for trial in range(60):
        n, p, T = int(rng.integers(2, 9)), int(rng.integers(1, 4)), int(rng.integers(1, 12))
        I, J = np.triu_indices(n, 1)
        # integer coordinates: exact squares and sums (ties, decided by time, then pair order)
        x = rng.integers(-3, 4, size=(T, n, p)).astype(float) if trial % 2 else \
            rng.normal(size=(T, n, p)) * 10.0 ** rng.uniform(-3, 3)
        if trial % 5 == 0:
            x[rng.random(x.shape) < 0.3] = np.nan      # a NaN distance is never the smallest
        d, k, q = worker.closest_pair(x, I, J)
        want, (wk, wq) = _closest_by_hand(x, I, J)
        assert (k, q) == (wk, wq)
        if math.isfinite(want):
            assert d == pytest.approx(want, rel=1e-15, abs=0.0)
        else:
            assert d == math.inf
