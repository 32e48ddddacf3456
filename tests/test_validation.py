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
        ("beta", math.nan, "beta must be a finite number"),
        ("speed_ref", -0.1, "speed_ref must be >= 0"),
        ("speed_ref", math.inf, "speed_ref must be a finite number"),
        ("epsilon", 0.0, "epsilon must be > 0"),
        ("a_min", -1.0, "a_min must be > 0"),
        ("t_reaction", -0.5, "t_reaction must be >= 0"),
        ("n_sectors", 0, "n_sectors must be >= 1"),
        ("n_sectors", 8.0, "n_sectors must be an int"),
        ("ttc_mode", "fast", "ttc_mode must be one of"),
        ("crossing_angle", 120.0, "crossing_angle"),
        ("alpha", "0.7", "alpha must be a finite number"),
    ],
)
def test_params_rejects(field, value, match):
    with pytest.raises((ValueError, TypeError), match=match):
        CRIParams(**{field: value})


def test_speed_ref_below_half_is_accepted_and_bounded():
    # modulation exp(f_speed - 2 speed_ref) < exp(1 - 2 speed_ref) = one object's CRI bound
    assert CRIParams().cri_object_bound == 1.0
    assert CRIParams(speed_ref=0.25).cri_object_bound == pytest.approx(1.6487212707001282)  # e^0.5
    assert CRIParams(speed_ref=0).cri_object_bound == pytest.approx(2.718281828459045)  # e
    assert CRIParams(speed_ref=1.0).cri_object_bound == pytest.approx(0.36787944117144233)  # e^-1
    # CRI_final's bound scales with it: 2.1291881508 (eight sectors, beta 0.7) x e^0.5
    assert CRIParams(speed_ref=0.25).cri_final_bound == pytest.approx(2.1291881508269275 * 1.6487212707001282)
    assert CRIParams().cri_final_bound == pytest.approx(2.1291881508269275)


def test_one_object_cri_above_one_below_half():
    from shield import assess

    # a car crossing at 91.125 degrees: f_orientation = 0.5 (1 - cos(0.9 pi + 0.1 pi)) = 1, so
    # f_spatial = 1 and the bracket is 1. Ego at 60 m/s on a 30 m/s, 3-lane road:
    # z = 5 (60 - 30) / 30 + 1.5 * 3 - 2 = 7.5, f_speed = 1 / (1 + e^-7.5) = 0.99944722;
    # speed_ref 0.25: CRI = exp(0.99944722 - 0.5) = 1.64781014 > 1 (and < e^0.5 = 1.64872127)
    obj = {"x": 20, "y": 0, "heading": math.radians(91.125), "vx": 0, "vy": 10, "length": 5, "width": 2}
    scene = Scene(Ego(0, 0, 0, 60), Road(30, 3), Objects.from_records([obj]))
    p = CRIParams(speed_ref=0.25)
    a = assess(scene, p)
    assert a.f_orientation[0] == pytest.approx(1.0)
    assert a.f_speed == pytest.approx(0.9994472213630764)
    assert a.cri_objects[0] == pytest.approx(1.6478101447, rel=1e-9)
    assert 1.0 < a.cri_objects[0] < p.cri_object_bound
    # alone in sector 0 and in the envelope: R_vector = R_max = R_0, CRI_final = R_0
    assert a.in_envelope[0] and a.cri == pytest.approx(a.cri_objects[0])
    assert a.cri <= p.cri_final_bound
    # the default keeps it below 1: exp(0.99944722 - 1) = 0.99944737
    assert assess(scene, CRIParams()).cri_objects[0] == pytest.approx(0.9994473741, rel=1e-9)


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
