"""Bad input gets a clear error naming the bad value."""

import math

import numpy as np
import pytest

from shield import CRIParams, Ego, Objects, Road, Scene, SceneBatch, SceneError


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("alpha", 1.5, "alpha must be in"),
        ("alpha", -0.1, "alpha must be in"),
        ("beta", math.nan, "beta must be finite"),
        ("speed_ref", 0.2, "speed_ref must be >= 0.5"),
        ("epsilon", 0.0, "epsilon must be > 0"),
        ("a_min", -1.0, "a_min must be > 0"),
        ("t_reaction", -0.5, "t_reaction must be >= 0"),
        ("n_sectors", 0, "n_sectors must be >= 1"),
        ("n_sectors", 8.0, "n_sectors must be an int"),
        ("ttc_mode", "fast", "ttc_mode must be one of"),
        ("crossing_angle", 120.0, "crossing_angle"),
        ("alpha", "0.7", "alpha must be a number"),
    ],
)
def test_params_rejects(field, value, match):
    with pytest.raises((ValueError, TypeError), match=match):
        CRIParams(**{field: value})


def test_params_unknown_key():
    with pytest.raises(ValueError, match="unknown CRIParams field"):
        CRIParams.from_dict({"alpah": 0.7})


def test_params_frozen():
    with pytest.raises(AttributeError):
        CRIParams().alpha = 0.5  # type: ignore[misc]


@pytest.mark.parametrize(
    "build,field",
    [
        (lambda: Ego(0, 0, 0, math.nan), "ego.speed"),
        (lambda: Ego(0, math.inf, 0, 1), "ego.y"),
        (lambda: Road(0.0, 3), "road.speed_limit"),
        (lambda: Road(-5.0, 3), "road.speed_limit"),
        (lambda: Road(30.0, 0), "road.lanes"),
        (lambda: Road(30.0, 2.5), "road.lanes"),
        (lambda: Road(30.0, 2, 0.0), "road.lane_width"),
        (
            lambda: Objects.from_records([{"x": 0, "y": 0, "heading": 0, "vx": math.nan, "vy": 0}]),
            "objects[0].vx",
        ),
        (lambda: Objects.from_records([{"x": 0, "y": 0, "heading": 0, "vx": 1}]), "objects[0].vy"),
        (
            lambda: Objects.from_records([{"x": 0, "y": 0, "heading": 0, "vx": 1, "vy": 0, "length": -1}]),
            "objects[0].length",
        ),
    ],
)
def test_scene_rejects(build, field):
    with pytest.raises(SceneError) as info:
        build()
    assert info.value.field == field
    assert field in str(info.value)


def test_scene_from_dict_missing():
    with pytest.raises(SceneError, match="ego.heading: is missing"):
        Scene.from_dict({"ego": {"x": 0, "y": 0, "speed": 1}, "road": {"speed_limit": 1, "lanes": 1}})
    with pytest.raises(SceneError, match="road: is missing"):
        Scene.from_dict({"ego": {"x": 0, "y": 0, "heading": 0, "speed": 1}})


def test_batch_rejects_nan_in_real_slots_only():
    s = Scene(Ego(0, 0, 0, 10), Road(30, 3), Objects.from_records([]))
    b = SceneBatch.from_scenes([s], n_max=2)
    x = b.x.copy()
    x[0, 1] = np.nan  # padded slot: harmless
    kw = {k: getattr(b, k) for k in b.__dataclass_fields__ if k != "state"}
    SceneBatch(**{**kw, "x": x})
    mask = b.mask.copy()
    mask[0, 1] = True
    with pytest.raises(SceneError, match=r"x\[0, 1\]"):
        SceneBatch(**{**kw, "x": x, "mask": mask})
