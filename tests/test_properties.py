"""Property tests: ranges, no NaN, monotonicity, batch path == single-scene path."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import CRIParams, Ego, Objects, Road, Scene, SceneBatch, assess, assess_batch
from shield.cri import risk

coord = st.floats(-500, 500, allow_nan=False)
speed = st.floats(-40, 60, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
size = st.floats(0.5, 20, allow_nan=False)
mode = st.sampled_from(["paper", "extent", "conflict"])

obj = st.tuples(coord, coord, angle, speed, speed, size, size)


@st.composite
def scenes(draw, max_objects=12):
    objs = draw(st.lists(obj, max_size=max_objects))
    arr = np.array(objs, dtype=float).reshape(-1, 7)
    ego = Ego(draw(coord), draw(coord), draw(angle), draw(st.floats(0, 60)), draw(size), draw(size))
    road = Road(draw(st.floats(0.5, 50)), draw(st.integers(1, 8)), draw(st.floats(2, 6)))
    return Scene(ego, road, Objects(*arr.T))


FACTORS = ("f_orientation", "f_lon", "f_lat", "f_spatial", "cri_objects")


@settings(max_examples=200, deadline=None)
@given(scenes(), mode)
def test_factors_in_unit_interval_and_finite(s, m):
    p = CRIParams(ttc_mode=m)
    a = assess(s, p)
    for name in FACTORS:
        v = getattr(a, name)
        assert np.isfinite(v).all(), name
        assert ((v >= 0) & (v <= 1)).all(), name
    assert np.isfinite(a.sectors).all() and ((a.sectors >= 0) & (a.sectors <= 1)).all()
    assert 0 <= a.cri <= p.cri_final_bound + 1e-12
    assert 0 <= a.r_max <= 1
    assert math.isfinite(a.f_speed) and 0 <= a.f_speed <= 1
    assert np.isfinite(a.d_rss).all()
    assert -1 <= a.dominant_sector < p.n_sectors


@settings(max_examples=100, deadline=None)
@given(st.lists(scenes(max_objects=6), min_size=1, max_size=6), mode)
def test_batch_equals_single(scene_list, m):
    p = CRIParams(ttc_mode=m)
    b = assess_batch(SceneBatch.from_scenes(scene_list), p)
    for i, s in enumerate(scene_list):
        a = assess(s, p)
        n = len(s.objects)
        for name in FACTORS + ("in_envelope", "sector", "d_rss"):
            np.testing.assert_allclose(getattr(b, name)[i, :n], getattr(a, name), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(b.sectors[i], a.sectors, rtol=1e-12, atol=1e-15)
        assert b.cri[i] == np.float64(a.cri) or math.isclose(b.cri[i], a.cri, rel_tol=1e-12)
        assert b.dominant_sector[i] == a.dominant_sector
        assert b.f_speed[i] == np.float64(a.f_speed) or math.isclose(b.f_speed[i], a.f_speed)
        assert not b.in_envelope[i, n:].any()  # padding never counts


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 300), st.floats(0.1, 300), st.floats(-60, -0.01), st.floats(1e-6, 1))
def test_f_dir_closer_never_lower(d1, d2, v, eps):
    near, far = min(d1, d2), max(d1, d2)
    assert risk.f_dir(near, v, eps) >= risk.f_dir(far, v, eps)
    assert risk.f_dir(-near, -v, eps) >= risk.f_dir(-far, -v, eps)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 300), st.floats(0.01, 60), st.floats(0.01, 60))
def test_f_dir_faster_approach_never_lower(d, v1, v2):
    slow, fast = min(v1, v2), max(v1, v2)
    assert risk.f_dir(d, -fast, 1e-3) >= risk.f_dir(d, -slow, 1e-3)


@settings(max_examples=200, deadline=None)
@given(st.floats(-300, 300), st.floats(-1e-9, 1e-9), st.floats(1e-6, 1))
def test_f_dir_no_approach_below_v_still(dp, v, eps):
    # rounding noise of a velocity, either sign, never switches the factor on
    assert risk.f_dir(dp, v, eps) == 0.0


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.05, 0.05), st.floats(-1e-12, 1e-12), st.floats(5, 80), st.floats(0, 30))
def test_scene_risk_blind_to_lateral_rounding_noise(lat, vy, gap, v_lead):
    # a car ahead in the ego's lane: its risk is the same whatever the sign of a 1e-12 m/s lateral
    # speed (the machine-dependent rounding of a heading), through whichever path assess takes
    def cri(vy_):
        s = Scene(
            Ego(0, 0, 0, 20.0),
            Road(30, 3, 4),
            Objects.from_records([dict(x=gap, y=lat, heading=0, vx=v_lead, vy=vy_)]),
        )
        return assess(s, CRIParams()).cri

    assert cri(vy) == cri(-vy) == cri(0.0)


@settings(max_examples=150, deadline=None)
@given(st.floats(6, 150), st.floats(6, 150), st.floats(0, 40), st.floats(0, 40), st.floats(-1.5, 1.5))
def test_scene_risk_monotone_in_gap_and_closing_speed(g1, g2, ego_v, lead_v, lat):
    # a car ahead in (or near) the ego's lane, approaching: closer -> CRI never lower
    ego_v, lead_v = max(ego_v, lead_v), min(ego_v, lead_v)
    near, far = min(g1, g2), max(g1, g2)
    road = Road(30, 3, 4)
    ego = Ego(0, 0, 0, ego_v)

    def cri(x, v):
        return assess(Scene(ego, road, Objects.from_records([dict(x=x, y=lat, heading=0, vx=v, vy=0)])))

    a_near, a_far = cri(near, lead_v), cri(far, lead_v)
    assert a_near.cri_objects[0] >= a_far.cri_objects[0] - 1e-15
    assert a_near.cri >= a_far.cri - 1e-15
    # slower lead (faster approach) -> never lower
    slower = cri(near, max(lead_v - 5.0, 0.0))
    assert slower.cri_objects[0] >= a_near.cri_objects[0] - 1e-15
    assert slower.cri >= a_near.cri - 1e-15


@settings(max_examples=300, deadline=None)
@given(st.floats(0, 180), st.floats(0, 180), st.floats(0, 180))
def test_f_orientation_rises_to_its_peak_then_falls(t1, t2, t3):
    # unimodal on [0, 180] with its peak 1 at 91.125 deg: rising before, falling after, and
    # across the peak no angle between two others scores below both of them
    lo, mid, hi = sorted((t1, t2, t3))
    f = risk.f_orientation
    peak = 91.125
    assert f(peak) == pytest.approx(1.0, abs=1e-15)
    assert f(lo) <= f(peak) and f(mid) <= f(peak) and f(hi) <= f(peak)
    if hi <= peak:
        assert f(lo) <= f(mid) <= f(hi)
    if lo >= peak:
        assert f(lo) >= f(mid) >= f(hi)
    assert f(mid) >= min(f(lo), f(hi))  # holds across the peak too (lo < peak < hi)
