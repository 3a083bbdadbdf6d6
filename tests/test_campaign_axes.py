"""Campaign axes: one object per dimension; the plan, worker, store and report iterate over them."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import re
from typing import Annotated

import numpy as np
import pytest
import yaml
from pydantic import Field

from bearingcert.campaigns import axes as axes_mod
from bearingcert.campaigns import store as store_mod
from bearingcert.campaigns.axes import AXES, GAINS, MODEL_AXES, MODEL_FIELDS, PARAMETERS, SPEEDS
from bearingcert.campaigns.axes.base import Axis, CliOption, Column, parse_floats
from bearingcert.campaigns.api import campaign as campaign_api
from bearingcert.campaigns.plan import CampaignPlan, ModelPoint, level_formation, plan_campaign
from bearingcert.campaigns.sampling import gain_points, parameter_points
from bearingcert.campaigns.spec import resolve_campaign
from bearingcert.errors import ArgumentError
from bearingcert.model import load_formation
from bearingcert.model.spec import CampaignField, CampaignSpec, PositiveFloat

#: The record's columns as they were written out by hand before the axes (the Parquet schema
#: of every stored campaign: it must not change).
STORED_COLUMNS = (
    "id", "level", "index", "model", "seed", "radius_index", "radius", "e0", "sampling", "a", "b",
    "speed", "parameters", "implementation", "period", "noise", "bias", "delay", "saturation",
    "noise_seed", "x0", "outcome", "reason", "certified", "inside_paper", "inside_sharpened",
    "proof_check", "proof_note", "final_error", "ultimate_error", "peak_error", "settling_time",
    "min_pair_distance", "closest_pair", "min_edge_length", "peak_control", "psi_ratio",
    "bound_respected", "saturation_duty_cycle", "rk4_stable", "intersample_excess", "steps",
    "t_end",
)


def test_the_record_is_the_stored_one():
    assert store_mod.RECORD_FIELDS == STORED_COLUMNS
    assert [f.name for f in dataclasses.fields(store_mod.SampleRecord)] == list(STORED_COLUMNS)
    arrow = {f.name: f.metadata["arrow"] for f in dataclasses.fields(store_mod.SampleRecord)}
    assert (arrow["delay"], arrow["noise_seed"], arrow["parameters"], arrow["x0"]) == (
        "int32", "int64", "parameters", "list<float64>")
    schema = store_mod._schema(["k"])
    assert schema.names[:14] == list(STORED_COLUMNS[:12]) + ["param_k", "implementation"]


def test_a_new_axis_adds_its_columns_in_its_slots(monkeypatch):
    class Wind(Axis):
        name = "wind"
        columns = (Column("wind", "float64"), Column("gust_peak", "float64", "run"),
                   Column("wind_seed", "int64", "start"))

    monkeypatch.setattr(store_mod, "AXES", AXES + (Wind(),))
    names = [n for n, _ in store_mod._record_columns()]
    assert names.index("wind") == names.index("noise_seed") + 1
    assert names.index("gust_peak") == names.index("intersample_excess") + 1
    assert names.index("wind_seed") == names.index("radius") + 1
    assert len(names) == len(STORED_COLUMNS) + 3


def test_every_model_field_comes_from_an_axis():
    point_fields = [k for k in ModelPoint.from_dict(
        {"index": 0, "a": 1.0, "b": 2.0, "speed": 1.0, "parameters": {}}).to_dict()
        if k != "index"]
    assert list(MODEL_FIELDS) == point_fields
    assert [a.name for a in MODEL_AXES] == ["gains", "speeds", "parameters"]
    assert {a.name for a in axes_mod.LEVEL_AXES} == {"radii", "implementation"}
    assert len({a.name for a in AXES}) == len(AXES)


def test_the_models_are_the_product_of_the_model_axes():
    f = load_formation("square-class")
    opts = CampaignSpec(samples=2, levels=1, gains={"a": [10, 20, 2], "b": [1, 2, 2]},
                        parameter_sampling="grid", parameter_points=2)
    plan = plan_campaign(f, opts)
    # the nesting the plan had before the axes: parameters, then speed, then gains
    ranges = {k: (float(p.range[0]), float(p.range[1])) for k, p in f.spec.parameters.items()}
    expected = [(float(a), float(b), float(s), dict(par))
                for par in parameter_points(ranges, f.parameters, "grid", 2, opts.seed)
                for s in opts.speed_factors
                for a, b in gain_points(opts.gains.model_dump(), opts.seed, f.gains)]
    got = [(m.a, m.b, m.speed, m.parameters) for m in plan.models]
    assert got == expected and len(got) == 8
    assert [m.index for m in plan.models] == list(range(8))
    # one start-independent proof per parameter point: the gains do not enter it
    keys = [m.proof_key() for m in plan.models]
    assert len(set(keys)) == 2 and keys[:4] == [keys[0]] * 4
    assert plan.parameter_names == ("k",)


def test_a_model_axis_sets_its_value_in_the_models_spec():
    f = load_formation("square-class")
    g = level_formation(f.spec.model_dump(), {"a": 7.0, "b": 3.0, "speed": 1.0,
                                              "parameters": {"k": 0.05}},
                        f.simulation.model_dump())
    assert g.gains == (7.0, 3.0)
    assert float(g.parameters["k"]) == 0.05
    assert g.spec.parameters["k"].range == f.spec.parameters["k"].range
    moving = load_formation("paper-case2")
    data = moving.spec.model_dump()
    SPEEDS.apply(data, {"speed": 2.0})
    assert data["leaders"]["velocity"] == [f"({v})*(2.0)"
                                           for v in moving.spec.model_dump()["leaders"]["velocity"]]
    data = moving.spec.model_dump()
    SPEEDS.apply(data, {"speed": 1.0})  # the spec's own velocity, untouched
    assert data == moving.spec.model_dump()


class _Plan:
    def __init__(self, models, moving):
        self.models = models
        self.moving_leaders = moving
        self.implementations = ()


@pytest.mark.parametrize("moving", [False, True])
def test_labels(moving):
    m = ModelPoint.from_dict({"index": 0, "a": 10.0, "b": 2.5, "speed": 0.5,
                              "parameters": {"k": 0.012345}})
    plan = _Plan([m, ModelPoint.from_dict({"index": 1, "a": 10.0, "b": 2.5, "speed": 1.0,
                                           "parameters": {"k": 0.02}})], moving)
    table = " ".join(p for axis in MODEL_AXES for p in axis.point_parts(plan, m, False))
    figure = ", ".join(p for axis in MODEL_AXES for p in axis.point_parts(plan, m, True))
    proof = ", ".join(p for axis in MODEL_AXES for p in axis.proof_parts(plan, m))
    speed = " x0.5" if moving else ""
    assert table == f"a=10 b=2.5{speed} k=0.0123"
    assert figure == "a = 10, b = 2.5" + (", speed x0.5" if moving else "") + ", k = 0.0123"
    assert proof == ("speed x0.5" if moving else "fixed leaders") + ", k = 0.01235"
    # the level table names what varies: the speed (moving leaders) and the parameters
    assert not GAINS.varies(plan) and SPEEDS.varies(plan) and PARAMETERS.varies(plan)
    assert GAINS.level_parts(plan, m) == []
    assert SPEEDS.level_parts(plan, m) == (["x0.5"] if moving else [])


def test_resolve_campaign_runs_every_axis_check(monkeypatch):
    f = load_formation("square")
    with pytest.raises(ArgumentError, match="no sample period"):
        resolve_campaign(f, implementation={"noise": [0.0]})
    seen = []
    monkeypatch.setattr(type(GAINS), "check", lambda self, formation, options: seen.append(
        (formation.name, options.samples)))
    resolve_campaign(f, samples=3)
    assert seen == [("square", 3)]



def _check_bound_scales(spec, factors):
    # a toy's check against the rest of the spec: a factor other than 1 needs a bound to scale
    if spec.bound is None and list(factors) != [1.0]:
        return "bound scales scale psitilde: this spec has no bound"
    return None


class _BoundScale(Axis):
    """A toy model axis, defined here and nowhere in the package: a factor on the bound
    ``psitilde(t)``, which the compensated law (3) feeds back (``b psitilde^2 xi / ||xi||^2``).
    Its levels are its own key of the ``campaign:`` section, ``bound_scales``."""

    name = "bound_scale"
    kind = "model"
    spec_fields = (CampaignField(
        "bound_scales", Annotated[list[PositiveFloat], Field(min_length=1, max_length=10)],
        Field(default_factory=lambda: [1.0], description="Factors on psitilde."),
        check=_check_bound_scales),)
    columns = (Column("bound_scale", "float64"),)
    fields = ("bound_scale",)
    affects_proof = True
    cli_options = (CliOption("bound_scales", str | None, "Factors on psitilde."),)

    def nominal(self, formation):
        return {"bound_scale": 1.0}

    def model_values(self, formation, options):
        return [{"bound_scale": float(v)} for v in options.bound_scales]

    def apply(self, spec, model):
        spec["bound"] = f"({spec['bound']})*({float(model['bound_scale'])!r})"

    def record(self, job, sample):
        return {"bound_scale": float(job["model"]["bound_scale"])}

    def from_cli(self, values, options):
        text = values["bound_scales"]
        return options, {"bound_scales": None if text is None
                         else parse_floats(text, "bound scale")}

    def point_parts(self, plan, point, verbose):
        return [f"psitilde x{point.bound_scale:g}"]

    def varies(self, plan):
        return len({m.bound_scale for m in plan.models}) > 1


def _toy_spec(path, **campaign):
    """The shipped square with a campaign section (its toy key among them) as a YAML file."""
    data = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    data["campaign"] = campaign
    path.write_text(yaml.safe_dump(data))
    return path


@contextlib.contextmanager
def axes_mod_without(axis):
    """The registry without ``axis`` for a while."""
    axes_mod.unregister(axis)
    try:
        yield
    finally:
        axes_mod.register(axis)


@contextlib.contextmanager
def _registered(axis):
    """The registry with ``axis`` for a while."""
    axes_mod.register(axis)
    try:
        yield axis
    finally:
        axes_mod.unregister(axis)


@pytest.fixture
def bound_scale():
    with _registered(_BoundScale()) as axis:
        yield axis


def test_a_model_axis_defined_outside_the_package_runs_a_campaign(bound_scale, tmp_path):
    """A new model dimension is its Axis alone: registered from this module, it reaches the
    models, the plan's file, the worker's formation and simulator, the records, the Parquet
    schema and the labels; no source file names it."""
    import pyarrow.parquet as pq

    from bearingcert.campaigns.api import campaign
    from bearingcert.model.loader import formation_from_dict
    from bearingcert.simulation.integrate import Simulator

    f = load_formation("square")
    opts = dict(samples=2, radii=[0.6], horizon=2.0, seed=3)
    spec = load_formation(_toy_spec(tmp_path / "square.yaml", bound_scales=[1, 4], **opts))
    assert spec.spec.campaign.bound_scales == [1.0, 4.0]
    r = campaign(spec, scheduler="none", out=tmp_path)
    models = r.plan.models
    assert [m.bound_scale for m in models] == [1.0, 4.0]          # varies slowest
    assert [m.to_dict() for m in models] == [
        {"index": k, "a": 20.0, "b": 2.0, "speed": 1.0, "parameters": {}, "bound_scale": s}
        for k, s in enumerate((1.0, 4.0))]
    assert models[0].proof_key() != models[1].proof_key()
    plan_file = json.loads((tmp_path / "square" / "campaign-plan.json").read_text())
    assert [m["bound_scale"] for m in plan_file["models"]] == [1.0, 4.0]
    assert plan_file["options"]["bound_scales"] == [1.0, 4.0]
    assert list(plan_file["options"])[-1] == "bound_scales"      # a new key goes at the end
    assert [m.bound_scale for m in CampaignPlan.from_dict(plan_file).models] == [1.0, 4.0]
    assert [lv.bound_scale for lv in r.levels] == [1.0, 4.0]
    assert r.levels[1].to_dict()["bound_scale"] == 4.0
    assert [x["bound_scale"] for x in r.records] == [1.0, 1.0, 4.0, 4.0]
    table = pq.read_table(tmp_path / "square" / "samples.parquet")
    assert table.column("bound_scale").to_pylist() == [1.0, 1.0, 4.0, 4.0]
    html = (tmp_path / "square" / "campaign.html").read_text()
    assert "psitilde x4" in html
    # the same starts; the factor-1 model is the plain campaign's, the other a different run
    with axes_mod_without(bound_scale):
        plain = campaign(f, scheduler="none", **opts)
    assert [x["final_error"] for x in r.records[:2]] == [x["final_error"] for x in plain.records]
    assert r.records[2]["x0"] == r.records[0]["x0"]
    assert r.records[2]["final_error"] != r.records[0]["final_error"]
    # a second method: the spec's bound scaled by hand, simulated on its own
    data = f.spec.model_dump()
    data["bound"] = f"({data['bound']})*4"
    data["simulation"] = r.plan.settings.model_dump()
    data["campaign"] = None
    g = formation_from_dict(data, "<by hand>")
    x0 = np.asarray(r.records[2]["x0"]).reshape(-1, f.dimension)
    assert Simulator(g).run(x0).final_error == pytest.approx(r.records[2]["final_error"],
                                                             rel=1e-9)


def test_a_model_axis_defined_outside_the_package_brings_its_cli_option(bound_scale, tmp_path):
    """The command line built with the toy axis registered has its option, parsed by it."""
    import typer
    from typer.testing import CliRunner

    from bearingcert.cli import campaign_cmds

    app = typer.Typer()
    app.callback()(lambda: None)
    campaign_cmds.register(app)
    assert "--bound-scales" in CliRunner().invoke(app, ["campaign", "--help"]).stdout
    path = _toy_spec(tmp_path / "square.yaml", bound_scales=[1, 4], samples=2, horizon=2.0)
    run = ["--radius", "0.6", "--scheduler", "none", "--no-report", "--json"]
    res = CliRunner().invoke(app, ["campaign", str(path), *run, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert [m["bound_scale"] for m in doc["models"]] == [1.0, 4.0]   # the spec's key
    assert doc["options"]["bound_scales"] == [1.0, 4.0]
    res = CliRunner().invoke(app, ["campaign", str(path), *run, "--bound-scales", "2,3",
                                   "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert [m["bound_scale"] for m in doc["models"]] == [2.0, 3.0]   # the option wins
    assert [lv["bound_scale"] for lv in doc["levels"]] == [2.0, 3.0]
    bad = CliRunner().invoke(app, ["campaign", "square", "--bound-scales", "1,x",
                                   "--scheduler", "none", "--out", str(tmp_path / "bad")])
    assert bad.exit_code == 2 and "bound scale 'x' is not a number" in bad.output


@pytest.mark.parametrize("section,message", [
    ({"bound_scales": [1, -4]}, "campaign.bound_scales[1]: must be greater than 0"),
    ({"bound_scales": []}, "campaign.bound_scales: List should have at least 1 item"),
    ({"bound_scale": [2]}, "campaign.bound_scale: unknown field (did you mean bound_scales?)"),
])
def test_a_bad_key_of_a_toy_axis_is_refused_when_the_spec_is_loaded(bound_scale, tmp_path,
                                                                    section, message):
    """The toy axis's key is validated with the section's own: one line naming the file and
    the key, exit code 2, from ``validate`` (loading only) and ``campaign``."""
    from typer.testing import CliRunner

    from bearingcert.cli.app import app
    from bearingcert.errors import SpecError

    path = _toy_spec(tmp_path / "bad.yaml", **section)
    with pytest.raises(SpecError, match=re.escape(message)):
        load_formation(path)
    for args in (["validate", str(path)],
                 ["campaign", str(path), "--scheduler", "none", "--out", str(tmp_path)]):
        res = CliRunner().invoke(app, args)
        lines = res.stderr.strip().splitlines()
        assert res.exit_code == 2 and len(lines) == 1, res.output
        assert message in lines[0] and "bad.yaml" in lines[0] and "Traceback" not in res.output


def test_a_toy_axis_key_is_checked_against_the_spec_documented_and_dropped(bound_scale,
                                                                           tmp_path):
    from bearingcert.errors import SpecError
    from bearingcert.model.loader import formation_from_dict
    from bearingcert.model.spec import campaign_model, spec_json_schema

    data = load_formation("square").spec.model_dump(mode="json", exclude_none=True)
    data.pop("bound")
    data["campaign"] = {"bound_scales": [2.0]}
    with pytest.raises(SpecError, match=r"campaign\.bound_scales: bound scales scale psitilde"):
        formation_from_dict(data, "no-bound.yaml")
    data["campaign"] = {"bound_scales": [1.0]}
    assert formation_from_dict(data).spec.campaign.bound_scales == [1.0]
    # the options and resolve_campaign know the key; the JSON schema documents it
    assert CampaignSpec().bound_scales == [1.0]
    assert resolve_campaign(load_formation("square"), bound_scales=[3]).bound_scales == [3.0]
    with pytest.raises(ArgumentError, match="'bound_scales.0' = 0: must be greater than 0"):
        resolve_campaign(load_formation("square"), bound_scales=[0])
    props = spec_json_schema()["$defs"]["CampaignSpec"]["properties"]
    assert props["bound_scales"]["description"] == "Factors on psitilde."
    assert list(props)[-1] == "bound_scales"
    with axes_mod_without(bound_scale):
        assert "bound_scales" not in campaign_model().model_fields
        assert "bound_scales" not in spec_json_schema()["$defs"]["CampaignSpec"]["properties"]
        with pytest.raises(SpecError, match="campaign.bound_scales: unknown field"):
            load_formation(_toy_spec(tmp_path / "x.yaml", bound_scales=[2]))
        with pytest.raises(ArgumentError, match="unknown campaign option 'bound_scales'"):
            resolve_campaign(load_formation("square"), bound_scales=[3])


def test_a_model_axis_defined_outside_the_package_runs_on_dask_workers(bound_scale, tmp_path):
    """Dask workers are spawned processes that never imported this module: the campaign ships
    the axes registered beyond the built-in ones with every batch (as it ships the laws), and
    the records on a LocalCluster are the in-process ones (a worker that missed the axis would
    simulate the factor-1 model twice and lack its column)."""
    assert axes_mod.user_axes() == (bound_scale,)
    path = _toy_spec(tmp_path / "square.yaml", bound_scales=[1, 4], samples=2, radii=[0.6],
                     horizon=2.0, batch_size=1)
    here = campaign_api(path, scheduler="none")
    there = campaign_api(path, scheduler="local", workers=1)
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in there.records]
    assert [r["bound_scale"] for r in strip] == [1.0, 1.0, 4.0, 4.0]
    assert strip == [dict(r) for r in here.records]
    assert here.records[2]["final_error"] != here.records[0]["final_error"]


class _Replica(Axis):
    """A toy level axis, defined here and nowhere in the package: every model's samples run
    ``replicas`` times (the same seeded starts), each replica its own levels. Its levels are
    its own key of the ``campaign:`` section, ``replicas``."""

    name = "replica"
    kind = "level"
    spec_fields = (CampaignField("replicas", Annotated[int, Field(ge=1, le=10)],
                                 Field(default=1, description="Runs of every start.")),)
    columns = (Column("replica", "int32", "start"),)
    fields = ("replica",)

    def plan_levels(self, formation, options, settings, reference):
        return tuple(range(options.replicas))

    def level_values(self, options, levels):
        return [{"replica": k} for k in levels]

    def hash_part(self, values):
        return {} if len(values) == 1 else {"replicas": len(values)}

    def record(self, job, sample):
        return {"replica": int(job["level"]["replica"])}

    def level_parts(self, plan, level):
        return [f"replica {level.replica}"]


@pytest.fixture
def replica():
    with _registered(_Replica()) as axis:
        yield axis


def test_a_level_axis_defined_outside_the_package_runs_a_campaign(replica, tmp_path):
    """A new level dimension is its Axis alone: registered from this module, its values reach
    the plan's levels (the level axes' product, the radii fastest, each radius its share of
    the samples), the plan's file and hash, the job, the records, the Parquet schema, the
    summary and the level table; no source file names it, and without it the campaign is the
    plain one (a second method: the same seeded starts run again)."""
    import pyarrow.parquet as pq

    from bearingcert.campaigns.axes import LEVEL_AXES

    opts = dict(samples=3, radii=[0.3, 0.6], horizon=2.0, seed=3)
    path = _toy_spec(tmp_path / "square.yaml", replicas=2, **opts)
    r = campaign_api(path, scheduler="none", out=tmp_path)
    assert tuple(LEVEL_AXES)[-1] is replica
    assert [(lv.replica, lv.radius_index, lv.samples) for lv in r.plan.levels] == [
        (0, 0, 2), (0, 1, 1), (1, 0, 2), (1, 1, 1)]
    assert r.plan.levels[2].to_dict() == {"index": 2, "model": 0, "radius_index": 0,
                                          "radius": 0.3, "samples": 2, "implementation": None,
                                          "replica": 1}
    plan_file = json.loads((tmp_path / "square" / "campaign-plan.json").read_text())
    assert [lv["replica"] for lv in plan_file["levels"]] == [0, 0, 1, 1]
    assert CampaignPlan.from_dict(plan_file).levels == r.plan.levels
    assert r.plan.job(r.plan.batches[-1])["level"]["replica"] == 1
    assert [x["replica"] for x in r.records] == [0, 0, 0, 1, 1, 1]
    assert pq.read_table(tmp_path / "square" / "samples.parquet").column(
        "replica").to_pylist() == [0, 0, 0, 1, 1, 1]
    assert [lv.replica for lv in r.levels] == [0, 0, 1, 1]
    assert [lv.to_dict()["replica"] for lv in r.levels] == [0, 0, 1, 1]
    summary = json.loads((tmp_path / "square" / "campaign.json").read_text())
    assert [lv["replica"] for lv in summary["levels"]] == [0, 0, 1, 1]
    assert "replica 1" in (tmp_path / "square" / "campaign.html").read_text()
    # the same seeded starts: a replica repeats the run to the last bit
    first, second = r.records[:3], r.records[3:]
    assert [x["x0"] for x in first] == [x["x0"] for x in second]
    assert [x["final_error"] for x in first] == [x["final_error"] for x in second]
    # one replica adds nothing: the plain campaign's levels and records
    with axes_mod_without(replica):
        plain = campaign_api(load_formation("square"), scheduler="none", **opts)
        plain_levels = [lv.to_dict() for lv in plain.plan.levels]
    one = campaign_api(_toy_spec(tmp_path / "one.yaml", replicas=1, **opts), scheduler="none")
    assert [lv.to_dict() for lv in one.plan.levels] == [{**lv, "replica": 0}
                                                        for lv in plain_levels]
    assert [x["final_error"] for x in one.records] == [x["final_error"] for x in first] == [
        x["final_error"] for x in plain.records]


def test_a_campaign_section_loads_the_axes_alone(tmp_path):
    """A spec's ``campaign:`` section needs the axes' keys: loading it imports
    ``campaigns.axes`` and not the campaign machinery (the package re-exports lazily); every
    name of the package's ``__all__`` still imports from it, and then is the module's own."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    path = _toy_spec(tmp_path / "square.yaml", samples=4)
    code = (
        "import json, sys\n"
        "from bearingcert.model import load_formation\n"
        f"assert load_formation({str(path)!r}).spec.campaign.samples == 4\n"
        "before = sorted(m for m in sys.modules if m.startswith('bearingcert.campaigns'))\n"
        "print(json.dumps([before, 'dask' in sys.modules, 'pyarrow' in sys.modules]))\n"
        "import bearingcert.campaigns as c, bearingcert.campaigns.api as api\n"
        "from bearingcert.campaigns.result import WorstCase\n"
        "for name in c.__all__:\n"
        "    exec(f'from bearingcert.campaigns import {name}')\n"
        "assert c.campaign is api.campaign and c.WorstCase is WorstCase\n")
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    modules, dask, arrow = json.loads(out.stdout.splitlines()[0])
    assert "bearingcert.campaigns.axes" in modules
    assert not {"bearingcert.campaigns.api", "bearingcert.campaigns.plan"} & set(modules)
    assert (dask, arrow) == (False, False)
