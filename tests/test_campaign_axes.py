"""Campaign axes: one object per dimension; the plan, worker, store and report iterate over them."""

from __future__ import annotations

import dataclasses

import pytest

from bearingcert.campaigns import axes as axes_mod
from bearingcert.campaigns import store as store_mod
from bearingcert.campaigns.axes import AXES, GAINS, MODEL_AXES, MODEL_FIELDS, PARAMETERS, SPEEDS
from bearingcert.campaigns.axes.base import Axis, Column
from bearingcert.campaigns.plan import ModelPoint, level_formation, plan_campaign
from bearingcert.campaigns.sampling import gain_points, parameter_points
from bearingcert.campaigns.spec import resolve_campaign
from bearingcert.errors import ArgumentError
from bearingcert.model import load_formation
from bearingcert.model.spec import CampaignSpec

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
    point_fields = [f.name for f in dataclasses.fields(ModelPoint) if f.name != "index"]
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
    m = ModelPoint(0, 10.0, 2.5, 0.5, {"k": 0.012345})
    plan = _Plan([m, ModelPoint(1, 10.0, 2.5, 1.0, {"k": 0.02})], moving)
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

