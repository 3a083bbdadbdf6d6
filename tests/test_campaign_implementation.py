"""Campaigns over the implemented controller: sampled-data levels as a campaign dimension."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from bearingcert.campaigns import campaign
from bearingcert.campaigns.report import campaign_figures
from bearingcert.campaigns.result import IMPLEMENTATION_EVIDENCE
from bearingcert.campaigns.plan import plan_campaign
from bearingcert.campaigns.store import IMPLEMENTATION_RECORD_FIELDS, batch_path, read_batch
from bearingcert.campaigns.worker import runtime_cache_info
from bearingcert.campaigns.sampling import noise_seed, sample_start
from bearingcert.campaigns.spec import parse_implementation_axis, resolve_campaign
from bearingcert.cli.app import app
from bearingcert.errors import ArgumentError
from bearingcert.implementation import simulate_sampled
from bearingcert.model import load_formation

#: 2 x 2 levels (h x noise), one saturation value for all of them, on the shipped square.
AXIS = {"period": [0.01, 0.02], "noise": [0.0, 0.0175], "saturation": [0.3]}
SMALL = {"samples": 4, "radii": [0.3, 0.9], "horizon": 2.0, "batch_size": 2}


def _strip(records):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in records]


def _square_text(**changes) -> str:
    data = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    data.update(changes)
    return yaml.safe_dump(data)


def test_sampled_levels_match_simulate_sampled_directly():
    """Every record of a sampled-data level is the run simulate_sampled gives from the same
    start, controller and noise seed (computed here from the sampling functions)."""
    f = load_formation("square")
    before = runtime_cache_info()["builds"]
    r = campaign(f, scheduler="none", implementation=AXIS, **SMALL)
    assert runtime_cache_info()["builds"] - before == 4            # one per level and process
    plan = r.plan
    assert [(lv.period, lv.noise, lv.saturation) for lv in plan.implementations] == [
        (0.01, 0.0, 0.3), (0.01, 0.0175, 0.3), (0.02, 0.0, 0.3), (0.02, 0.0175, 0.3)]
    assert len(plan.levels) == 8 and r.n_samples == 16
    nl = f.n_leaders
    for rec in r.records:
        lvl = plan.implementations[rec["implementation"]]
        assert (rec["period"], rec["noise"], rec["saturation"], rec["delay"]) == (
            lvl.period, lvl.noise, 0.3, 0)
        x0 = sample_start(f.targets, nl, rec["radius"], "sphere", 0, rec["radius_index"],
                          rec["index"])
        assert rec["x0"] == x0.ravel().tolist()
        seed = noise_seed(0, rec["radius_index"], rec["index"])
        assert rec["noise_seed"] == seed
        run = simulate_sampled(f, x0=x0, period=lvl.period, noise=lvl.noise, saturation=0.3,
                               seed=seed, horizon=2.0)
        e = run.trajectory.error_norm
        window = run.trajectory.t >= 0.9 * 2.0 - 1e-12
        assert rec["final_error"] == float(e[-1])
        assert rec["ultimate_error"] == float(e[window].max())
        assert rec["peak_error"] == float(e.max())
        assert rec["steps"] == run.samples == round(2.0 / lvl.period)
        assert rec["saturation_duty_cycle"] == run.saturation_duty_cycle
        assert rec["rk4_stable"] is run.rk4_stable is True
        assert rec["intersample_excess"] == run.intersample_excess
        assert rec["proof_check"] == "not-applicable"
    # the same noise seed at every level (common random numbers), different per sample
    seeds = {(x["radius_index"], x["index"]): set() for x in r.records}
    for x in r.records:
        seeds[(x["radius_index"], x["index"])].add(x["noise_seed"])
    assert all(len(v) == 1 for v in seeds.values()) and len(
        {next(iter(v)) for v in seeds.values()}) == len(seeds)
    # saturation at 0.3 is active; the summaries pool the level's records
    assert all(x["saturation_duty_cycle"] > 0 for x in r.records)
    for s in r.implementation:
        recs = [x for x in r.records if x["implementation"] == s.implementation]
        assert s.n == 4 and s.ultimate_error["max"] == max(x["ultimate_error"] for x in recs)
        assert s.saturation_duty_cycle == pytest.approx(
            np.mean([x["saturation_duty_cycle"] for x in recs]), rel=1e-15)
    assert r.exit_code == 0 and not r.violations
    # one worker process of a local cluster gives the same records
    one = campaign(f, scheduler="local", workers=1, implementation=AXIS, **SMALL)
    assert _strip(one.records) == _strip(r.records)


def test_without_the_axis_nothing_changes():
    """A spec with an implementation: section but no campaign axis runs the continuous law."""
    from bearingcert.model import loads_formation

    f = loads_formation(_square_text(implementation={"period": 0.02, "noise": 0.01}), "yaml",
                        "square-impl.yaml")
    r = campaign(f, scheduler="none", samples=2, radii=[0.3], horizon=1.0)
    assert not r.plan.implementations and not r.implementation
    assert all(x[k] is None for x in r.records for k in IMPLEMENTATION_RECORD_FIELDS)
    assert all(x["proof_check"] == "consistent" and x["outcome"] == "converged"
               for x in r.records)
    assert r.records[0]["ultimate_error"] < 1e-3
    # an empty axis is the spec's section as one level; its seed is not used
    r2 = campaign(f, scheduler="none", samples=2, radii=[0.3], horizon=1.0, implementation={})
    assert [(lv.period, lv.noise) for lv in r2.plan.implementations] == [(0.02, 0.01)]
    assert all(x["period"] == 0.02 and x["noise"] == 0.01 for x in r2.records)


def test_the_config_hash_covers_the_axis(tmp_path):
    f = load_formation("square")
    base = plan_campaign(f, resolve_campaign(f, **SMALL)).config_hash
    hashes = {base}
    for axis in ({"period": [0.01]}, {"period": [0.02]}, {"period": [0.01], "noise": [0.0]},
                 {"period": [0.01], "delay": [1]}, {"period": [0.01], "continuous": True}):
        hashes.add(plan_campaign(f, resolve_campaign(f, implementation=axis, **SMALL)).config_hash)
    assert len(hashes) == 6
    small = {**SMALL, "samples": 2, "radii": [0.3], "horizon": 0.5}
    r = campaign(f, scheduler="none", out=tmp_path, report=False,
                 implementation={"period": [0.01]}, **small)
    other = plan_campaign(f, resolve_campaign(f, implementation={"period": [0.02]}, **small))
    path = batch_path(tmp_path / "square", 0)
    assert read_batch(path, r.plan.config_hash) is not None
    assert read_batch(path, other.config_hash) is None              # not resumable across axes
    with pytest.raises(ArgumentError, match="another campaign"):
        campaign(f, scheduler="none", out=tmp_path, report=False,
                 implementation={"period": [0.02]}, **small)
    again = campaign(f, scheduler="none", out=tmp_path, report=False,
                     implementation={"period": [0.01]}, **small)
    assert again.execution["batches_computed"] == 0
    assert _strip(again.records) == _strip(r.records)


def test_parse_implementation_axis():
    assert parse_implementation_axis(["period=0.005,0.01", "noise=0,0.0087", "delay=0,1",
                                      "saturation=null,5", "continuous=true"]) == {
        "period": [0.005, 0.01], "noise": [0, 0.0087], "delay": [0, 1],
        "saturation": [None, 5], "continuous": True}
    for bad, message in (("period", "KEY=V1,V2"), ("perod=1", "did you mean 'period'"),
                         ("noise=0,,1", "number"), ("substeps=1,2", "one value")):
        with pytest.raises(ArgumentError, match=message):
            parse_implementation_axis([bad])
    with pytest.raises(ArgumentError, match="twice"):
        parse_implementation_axis(["period=0.1", "period=0.2"])


@pytest.mark.parametrize("flags,message", [
    (["--impl", "period=-0.01"], "implementation.period"),
    (["--impl", "period=0.01", "--impl", "delay=1.5"], "implementation.delay"),
    (["--impl", "period=0.01,0.01"], "distinct"),
    (["--impl", "noise=0.01"], "no sample period"),
    (["--impl", "period=1e-7"], "max_steps"),
    (["--impl", "period=0.01", "--implementation", "continuous"], "cannot be combined"),
    (["--implementation", "digital"], "must be one of"),
])
def test_bad_implementation_values_are_rejected(tmp_path, flags, message):
    result = CliRunner().invoke(app, ["campaign", "square", "--samples", "1", "--scheduler",
                                      "none", "--out", str(tmp_path), *flags])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.output


def test_a_bad_campaign_implementation_section_is_rejected(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(_square_text(campaign={"implementation": {"period": [0.01],
                                                              "delay": [0.5]}}))
    result = CliRunner().invoke(app, ["campaign", str(path), "--scheduler", "none", "--out",
                                      str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "campaign.implementation.delay" in lines[0] and "bad.yaml" in lines[0]


def test_cli_axis_report_and_the_continuous_reference(tmp_path):
    """--impl on the command line; the report's table, figure and statement; continuous=true
    runs the continuous law from the same starts as its own levels."""
    path = tmp_path / "square-axis.yaml"
    path.write_text(_square_text(name="square-axis", campaign={
        "samples": 2, "radii": [0.3, 0.9], "horizon": 1.0,
        "implementation": {"period": [0.01], "continuous": True}}))
    args = ["campaign", str(path), "--scheduler", "none", "--out", str(tmp_path / "out"),
            "--impl", "noise=0,0.0175"]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert [(x["period"], x["noise"]) for x in doc["implementation_levels"]] == [
        (0.01, 0.0), (0.01, 0.0175)]
    assert doc["implementation"]["evidence"] == IMPLEMENTATION_EVIDENCE
    assert len(doc["implementation"]["levels"]) == 2 and doc["n_samples"] == 6
    assert doc["options"]["implementation"]["continuous"] is True
    cdir = tmp_path / "out" / "square-axis"
    html = (cdir / "campaign.html").read_text()
    assert "Implemented controller (sampled-data levels)" in html
    assert "not part of the continuous law&#39;s certificate" in html
    assert html.count("<svg") == 3                    # convergence, implementation, histograms
    assert (cdir / "campaign.pdf").read_bytes().startswith(b"%PDF")
    text = CliRunner().invoke(app, args)
    assert text.exit_code == 0 and "implementation levels (sampled-data" in text.stdout
    # the continuous levels are the plain campaign's samples
    f = load_formation(path)
    plain = campaign(f, f.spec.campaign.model_copy(update={"implementation": None}),
                     scheduler="none")
    from bearingcert.campaigns.api import replay

    cont = [x for x in _strip(replay_records(cdir)) if x["implementation"] is None]
    assert [x["final_error"] for x in cont] == [x["final_error"] for x in plain.records]
    assert [x["proof_check"] for x in cont] == ["consistent", "not-certified"]
    w = json.loads((cdir / "campaign.json").read_text())["worst"][0]
    rep = replay(w["id"], tmp_path / "out", f)
    assert rep.reproduced, rep.differences
    # --implementation continuous drops the section's axis
    off = CliRunner().invoke(app, ["campaign", str(path), "--scheduler", "none", "--out",
                                   str(tmp_path / "off"), "--implementation", "continuous",
                                   "--json", "--no-report"])
    assert off.exit_code == 0, off.output
    assert json.loads(off.stdout)["implementation"] is None
    figures = campaign_figures(plain)
    assert "implementation" not in figures


def replay_records(cdir):
    """Every stored record of a campaign directory (samples.parquet)."""
    import pyarrow.parquet as pq

    rows = pq.read_table(cdir / "samples.parquet").to_pylist()
    return sorted(rows, key=lambda r: (r["level"], r["index"]))


def test_the_implementation_figure_pools_levels():
    r = campaign("square", scheduler="none", samples=2, radii=[0.5], horizon=1.0,
                 implementation={"period": [0.01, 0.02], "delay": [0, 1]})
    fig, caption = campaign_figures(r)["implementation"]
    assert IMPLEMENTATION_EVIDENCE in caption
    panels = fig.axes
    assert [a.get_title() for a in panels] == ["Error floor against noise", "Error floor against h",
                                               "Convergence against h"]
    labels = [t.get_text() for t in panels[1].get_legend().get_texts()]
    assert "noise 0°" in labels and "noise 0°, delay 1" in labels
    assert any("certified radius" in t for t in labels)
    assert {x["delay"] for x in r.records} == {0, 1}
    np.testing.assert_array_equal(sorted({x["steps"] for x in r.records}), [50, 100])


def test_duty_cycle_without_saturation_is_not_applicable():
    """A level without saturation has no duty cycle (n/a), one with it has its mean."""
    f = load_formation("square")
    r = campaign(f, scheduler="none", samples=2, radii=[0.3], horizon=1.0,
                 implementation={"period": [0.02], "saturation": [None, 0.3]})
    by_sat = {s.saturation: s for s in r.implementation}
    assert by_sat[None].saturation_duty_cycle is None
    recs = [x for x in r.records if x["saturation"] == 0.3]
    assert by_sat[0.3].saturation_duty_cycle == pytest.approx(
        np.mean([x["saturation_duty_cycle"] for x in recs]), rel=1e-15)


def test_the_plan_counts_steps_as_the_loop_does(tmp_path):
    """psi = 0 but leaders on a path sympy cannot integrate: the loop takes RK4 substeps,
    so the plan must count them too (it used to count one step per sample, then every
    sample was refused by the loop)."""
    from bearingcert.implementation.sampled import flow_is_exact

    path = tmp_path / "moving.yaml"
    path.write_text(_square_text(leaders={"velocity": ["0.01/(2 + sin(t**2))", "0"]},
                                 dynamics={"default": ["0", "0"]}, bound="0",
                                 simulation={"horizon": 10, "max_steps": 2500}))
    f = load_formation(str(path))
    assert f.psi_is_zero and not flow_is_exact(f)
    # 1000 samples of 4 substeps: 4000 steps > 2500, although 1000 samples < 2500
    result = CliRunner().invoke(app, ["campaign", str(path), "--samples", "1", "--scheduler",
                                      "none", "--out", str(tmp_path / "out"),
                                      "--impl", "period=0.01", "--impl", "substeps=4"])
    assert result.exit_code == 2, result.output
    line, = result.stderr.strip().splitlines()
    assert "1000 samples x 4 substeps = 4000 steps" in line and "max_steps = 2500" in line
    # within the limit the plan passes and the loop runs the samples (none refused)
    ok = CliRunner().invoke(app, ["campaign", str(path), "--samples", "2", "--radii", "0.2",
                                  "--scheduler", "none", "--out", str(tmp_path / "ok"),
                                  "--impl", "period=0.01", "--impl", "substeps=2", "--json"])
    assert ok.exit_code in (0, 1), ok.output
    assert "refused" not in ok.output


def test_a_campaign_of_refused_samples_reports_them(tmp_path, monkeypatch):
    """Every sample refused by the loop (here: the plan is made to miscount the steps):
    the campaign still finishes, records each refusal and draws its figures without a
    warning (filterwarnings = error)."""
    import bearingcert.implementation.sampled as sampled

    path = tmp_path / "moving.yaml"
    path.write_text(_square_text(leaders={"velocity": ["0.01/(2 + sin(t**2))", "0"]},
                                 dynamics={"default": ["0", "0"]}, bound="0",
                                 simulation={"horizon": 10, "max_steps": 2500}))
    monkeypatch.setattr(sampled, "flow_is_exact", lambda f: True)
    r = campaign(load_formation(str(path)), scheduler="none", samples=2, radii=[0.2],
                 implementation={"period": [0.01], "substeps": 4, "continuous": False},
                 out=tmp_path / "out")
    recs = r.records
    assert len(recs) == 2 and all("refused" in x["reason"] for x in recs), recs[0]["reason"]
    figs = campaign_figures(r)
    assert figs
