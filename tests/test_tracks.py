"""shield.filter.tracks.TrackMemory: object permanence and the acceleration estimate, by hand.

Times are multiples of 1/4 s so that every difference is exact in binary floating point. Every
test runs on each store: the reference ``DequeStore``, and the slot arrays of
``shield.filter.fast_tracks.SlotStore`` with its kernels as plain Python and, where numba is
installed (the ``[fast]`` CI stage), compiled.
"""

from __future__ import annotations

import importlib.util
import math
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import Ego, Objects, Road, Scene
from shield.filter import fast_tracks
from shield.filter.params import TrackParams
from shield.filter.tracks import DequeStore, TrackMemory, _rates, batch_rates


@pytest.fixture(autouse=True, params=["reference", "slots", "compiled"])
def store(request, monkeypatch):
    """Each test on every store (TrackMemory's choice replaced); "compiled" where numba runs."""
    kernels = fast_tracks.PYTHON_KERNELS
    if request.param == "compiled":
        if importlib.util.find_spec("numba") is None or not fast_tracks.active():
            pytest.skip("needs the [fast] extra (numba)")
        kernels = None
    if request.param == "reference":
        monkeypatch.setattr(TrackMemory, "_new_store", lambda self: DequeStore(self.params))
    else:
        make = fast_tracks.SlotStore
        monkeypatch.setattr(TrackMemory, "_new_store", lambda self: make(self.params, kernels))
    return request.param


def obj(oid, x, y=0.0, vx=0.0, vy=0.0, heading=0.0, length=5.0, width=2.0):
    return {
        "id": oid,
        "x": x,
        "y": y,
        "vx": vx,
        "vy": vy,
        "heading": heading,
        "length": length,
        "width": width,
    }


def scene(objs, t):
    return Scene(Ego(0.0, 0.0, 0.0, 20.0), Road(30.0, 3, 4.0), Objects.from_records(objs), time=t)


def by_id(s: Scene) -> dict:
    o = s.objects
    return {oid: o.state[:, i] for i, oid in enumerate(o.ids)}


def test_missing_for_one_tick_coasts_along_its_heading():
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    m.update(
        scene([obj("a", 30.0, 1.0, vx=8.0, vy=6.0, heading=0.0, length=4.5, width=1.8), obj("b", 50.0)], 0.0)
    )
    out = m.update(scene([obj("b", 50.0)], 0.25))
    got = by_id(out)
    assert set(got) == {"a", "b"} and len(out.objects) == 2
    # along the body heading (0 rad) at the speed along it (v . u = 8 m/s): x = 30 + 8 * 0.25 = 32,
    # y stays 1; heading and size as last seen; velocity (8, 0); no acceleration estimate yet
    assert got["a"].tolist() == pytest.approx([32.0, 1.0, 0.0, 8.0, 0.0, 4.5, 1.8])
    assert out.time == 0.25 and m.accel["a"] == 0.0
    # still missing at 0.75 s: x = 30 + 8 * 0.75 = 36 (from the last sighting)
    got = by_id(m.update(scene([obj("b", 50.0)], 0.75)))
    assert got["a"][:2].tolist() == pytest.approx([36.0, 1.0])


def test_missing_object_keeps_braking_and_stops():
    # 10 m/s braking at 4 m/s^2 (exact samples 10, 9, 8 at 0, 0.25, 0.5 s), then missing:
    # at age 0.5 s v = 8 - 4 * 0.5 = 6, s = 8 * 0.5 - 2 * 0.25 = 3.5 m; it stops after 2 s,
    # 8^2 / (2 * 4) = 8 m on, and stays there (never reverses)
    m = TrackMemory(TrackParams(horizon=3.0, window=0.5, smooth_coast=False, smooth_seen=False))
    for t, v in ((0.0, 10.0), (0.25, 9.0), (0.5, 8.0)):
        m.update(scene([obj("a", 30.0, vx=v)], t))
    assert m.accel["a"] == pytest.approx(-4.0)
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([30.0 + 3.5, 6.0]) and m.accel["a"] == pytest.approx(-4.0)
    got = by_id(m.update(scene([], 3.0)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([38.0, 0.0]) and m.accel["a"] == 0.0


def test_missing_object_that_sped_up_coasts_at_constant_speed():
    # accelerating at +4 m/s^2 when it vanished: it is not assumed to speed away; it coasts at
    # the lower of its last speed (10) and its window's mean (9 m/s): x = 30 + 9 * 0.5
    m = TrackMemory(TrackParams(horizon=3.0, window=0.5, smooth_coast=False, smooth_seen=False))
    for t, v in ((0.0, 8.0), (0.25, 9.0), (0.5, 10.0)):
        m.update(scene([obj("a", 30.0, vx=v)], t))
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([34.5, 9.0])


def test_a_stopped_car_seen_with_noise_does_not_creep_on():
    # stopped, its speed along the heading seen as +0.8, -0.6, +0.4 m/s: the mean (0.2) is lower
    # than the last sample, so it coasts at 0.2 m/s (without the mean it would creep at 0.4)
    m = TrackMemory(TrackParams(horizon=3.0, window=0.5, noise_k=0.0, smooth_coast=False, smooth_seen=False))
    for t, v in ((0.0, 0.8), (0.25, -0.6), (0.5, 0.4)):
        m.update(scene([obj("a", 30.0, vx=v)], t))
    got = by_id(m.update(scene([], 1.5)))["a"]
    # its slope (0.4 - 0.8) / 0.5 = -0.8 m/s^2 stops it after 0.25 s: 0.2^2 / (2 * 0.8) = 0.025 m
    assert got[[0, 3]].tolist() == pytest.approx([30.025, 0.0])


def test_constant_velocity_coasting_when_switched_off():
    m = TrackMemory(
        TrackParams(horizon=3.0, window=0.5, coast_accel=False, smooth_coast=False, smooth_seen=False)
    )
    for t, v in ((0.0, 10.0), (0.25, 9.0), (0.5, 8.0)):
        m.update(scene([obj("a", 30.0, vx=v)], t))
    assert by_id(m.update(scene([], 1.0)))["a"][0] == pytest.approx(34.0)


def test_a_vanished_object_coasts_from_its_windows_mean_position():
    # (the tests above coast from the last sighting: smooth_coast=False, their samples' positions
    # need not match their speeds.) A lead driving at 8 m/s along x, seen at 0, 0.25 and 0.5 s at
    # x = 30, 32, 34 with lateral noise y = 0, 0.3, 1.5 m (the last frame 1.5 m to the side), then
    # missing at 1 s. Its window's positions carried to 0.5 s at 8 m/s: mean x
    # (30 + 32 + 34) / 3 + 8 * (0.5 + 0.25 + 0) / 3 = 32 + 2 = 34, mean y (0 + 0.3 + 1.5) / 3 = 0.6;
    # then 8 * 0.5 = 4 m on: (38, 0.6); from the last sighting it would be (38, 1.5)
    seen = ((0.0, 30.0, 0.0), (0.25, 32.0, 0.3), (0.5, 34.0, 1.5))
    for smooth, y_end in ((True, 0.6), (False, 1.5)):
        m = TrackMemory(TrackParams(horizon=3.0, window=0.5, smooth_coast=smooth, smooth_seen=False))
        for t, x, y in seen:
            m.update(scene([obj("a", x, y, vx=8.0)], t))
        got = by_id(m.update(scene([], 1.0)))["a"]
        assert got[[0, 1, 3]].tolist() == pytest.approx([38.0, y_end, 8.0])


def test_a_stopped_lead_seen_with_noise_coasts_from_its_mean_position():
    # stopped at x = 30 (speed 0 in every frame), its position seen as 30.4, 29.8, 30.9 m and
    # y = -0.6, 0.2, 2.2 m: it coasts nowhere, from the mean (30.3667, 0.6)
    m = TrackMemory(TrackParams(horizon=3.0, window=0.5))
    for t, x, y in ((0.0, 30.4, -0.6), (0.25, 29.8, 0.2), (0.5, 30.9, 2.2)):
        m.update(scene([obj("a", x, y)], t))
    got = by_id(m.update(scene([], 1.5)))["a"]
    assert got[[0, 1, 3, 4]].tolist() == pytest.approx([(30.4 + 29.8 + 30.9) / 3, 0.6, 0.0, 0.0])


def test_a_lead_that_vanished_coasts_braking_at_coast_brake():
    # a lead 30 m ahead of the ego (at the origin, heading 0) at a steady 10 m/s, then missing:
    # with coast_brake 6 m/s^2, at age 0.5 s v = 10 - 6 * 0.5 = 7 m/s, s = 10 * 0.5 - 3 * 0.25 =
    # 4.25 m; it stops 10^2 / 12 = 8.333 m on, after 1.667 s, and the floor's assumed stop point
    # (x + v^2 / 12) stays at 38.333 m: 34.25 + 49 / 12 = 38.333
    m = TrackMemory(TrackParams(horizon=3.0, window=0.5, coast_brake=6.0))
    for t, x in ((0.0, 25.0), (0.25, 27.5), (0.5, 30.0)):
        m.update(scene([obj("a", x, vx=10.0)], t))
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([34.25, 7.0]) and m.accel["a"] == pytest.approx(-6.0)
    assert got[0] + got[3] ** 2 / 12.0 == pytest.approx(30.0 + 100.0 / 12.0)
    got = by_id(m.update(scene([], 2.5)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([30.0 + 100.0 / 12.0, 0.0]) and m.accel["a"] == 0.0


def _raw(**kw) -> TrackParams:
    """Coasting from the last sighting, sightings as seen (hand-computable), 3 s horizon."""
    return TrackParams(horizon=3.0, window=0.5, smooth_coast=False, smooth_seen=False, **kw)


def test_a_lead_seen_braking_harder_than_coast_brake_keeps_its_own_deceleration():
    # exact samples 10, 9, 8 m/s at 0, 0.25, 0.5 s (-4 m/s^2) and coast_brake 2: it coasts at -4
    m = TrackMemory(_raw(coast_brake=2.0))
    for t, v in ((0.0, 10.0), (0.25, 9.0), (0.5, 8.0)):
        m.update(scene([obj("a", 30.0, vx=v)], t))
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([33.5, 6.0]) and m.accel["a"] == pytest.approx(-4.0)


@pytest.mark.parametrize(
    ("x", "heading", "why"),
    [
        (-30.0, 0.0, "behind the ego"),
        (30.0, math.pi, "oncoming"),
        (30.0, math.pi / 2, "crossing"),
        (30.0, math.radians(31.0), "heading just outside lead_angle 30 deg"),
    ],
)
def test_only_a_lead_ahead_moving_the_egos_way_coasts_braking(x, heading, why):
    # the same object at 10 m/s along its heading, then missing 0.5 s: at constant speed it is
    # 5 m on along its heading; braking is the worst case only for a follower
    ux, uy = math.cos(heading), math.sin(heading)
    m = TrackMemory(_raw(coast_brake=6.0))
    for t in (0.0, 0.25, 0.5):
        m.update(scene([obj("a", x, 0.0, vx=10.0 * ux, vy=10.0 * uy, heading=heading)], t))
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[0, 1]].tolist() == pytest.approx([x + 5.0 * ux, 5.0 * uy]), why
    assert m.accel["a"] == 0.0, why


def test_the_lead_decision_is_kept_while_the_object_is_missing():
    # decided at its first missing tick (ahead of the ego then); the ego passing its coasted
    # position later does not switch it back to constant speed
    m = TrackMemory(_raw(coast_brake=6.0))
    for t in (0.0, 0.25, 0.5):
        m.update(scene([obj("a", 1.0, vx=10.0)], t))
    m.update(scene([], 0.6))
    ego_ahead = Scene(Ego(20.0, 0.0, 0.0, 20.0), Road(30.0, 3, 4.0), Objects.from_records([]), time=1.0)
    got = by_id(m.update(ego_ahead))["a"]
    assert got[[0, 3]].tolist() == pytest.approx([1.0 + 10.0 * 0.5 - 3.0 * 0.25, 7.0])


@pytest.mark.parametrize(
    ("field", "value"), [("coast_brake", -1.0), ("lead_angle", 0.0), ("lead_angle", 90.0)]
)
def test_coast_brake_settings_are_validated(field, value):
    with pytest.raises(ValueError, match=f"TrackParams.{field}"):
        TrackParams(**{field: value})


@pytest.mark.parametrize("name", ["smooth_coast", "smooth_seen", "coast_others"])
def test_boolean_switches_are_validated(name):
    with pytest.raises(TypeError, match=f"TrackParams.{name} must be true or false, got 1"):
        TrackParams(**{name: 1})


def test_smooth_seen_is_exact_for_a_constant_acceleration():
    # x(t) = 30 + 10 t - t^2 (a = -2 m/s^2), vx = 10 - 2 t, seen at 0, 0.25, 0.5 s (a full
    # 0.5 s window): the fitted velocity line is exact (no residual, so no shrinkage) and the
    # positions carried to 0.5 s are too: (x, vx) = (34.75, 9), as seen
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5, smooth_seen=True))
    for t in (0.0, 0.25, 0.5):
        out = m.update(scene([obj("a", 30.0 + 10.0 * t - t * t, 1.0, vx=10.0 - 2.0 * t)], t))
    assert by_id(out)["a"].tolist() == pytest.approx([34.75, 1.0, 0.0, 9.0, 0.0, 5.0, 2.0], abs=1e-12)


def test_smooth_seen_averages_noisy_velocities():
    # a car at 10 m/s along x (x = 30 + 10 t exactly), its velocity seen with noise at 0 ... 1 s:
    # vx = 10.5, 9.5, 10.5, 9.5, 10.0 and vy = 0.6, -0.6, 0.6, -0.6, 0.6 (window 1 s).
    # vx: slope -0.25 / 0.625 = -0.4 with standard error sqrt(0.9 / 3 / 0.625) = 0.693, shrunk
    # by 2 of them to 0: vx = the mean 10.0; vy: slope 0: vy = the mean 0.12. Positions carried
    # to 1 s: x = mean(30 + 10 t_i + 10 (1 - t_i)) = 40, y = 0.12 * mean(1 - t_i) = 0.06
    vx = (10.5, 9.5, 10.5, 9.5, 10.0)
    vy = (0.6, -0.6, 0.6, -0.6, 0.6)
    for smooth, want in ((True, [40.0, 0.06, 10.0, 0.12]), (False, [40.0, 0.0, 10.0, 0.6])):
        m = TrackMemory(TrackParams(horizon=1.0, window=1.0, smooth_seen=smooth))
        for i, t in enumerate((0.0, 0.25, 0.5, 0.75, 1.0)):
            out = m.update(scene([obj("a", 30.0 + 10.0 * t, 0.0, vx=vx[i], vy=vy[i])], t))
        assert by_id(out)["a"][[0, 1, 3, 4]].tolist() == pytest.approx(want, abs=1e-12)


def test_smooth_seen_waits_for_a_full_window():
    # seen twice within a 0.5 s window: as seen (the fit needs the window's time base)
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5, smooth_seen=True))
    m.update(scene([obj("a", 30.0, vx=9.0)], 0.0))
    s = scene([obj("a", 32.0, vx=11.0)], 0.25)
    assert m.update(s) is s


def test_dropped_after_the_horizon():
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    m.update(scene([obj("a", 30.0, vx=4.0)], 0.0))
    kept = m.update(scene([], 1.0))  # age 1 s = horizon: still kept, x = 34
    assert by_id(kept)["a"][0] == pytest.approx(34.0)
    gone = m.update(scene([], 1.25))  # age 1.25 s > 1 s: dropped for good
    assert len(gone.objects) == 0
    assert len(m.update(scene([], 1.5)).objects) == 0


def test_horizon_zero_is_no_permanence():
    m = TrackMemory(TrackParams(horizon=0.0, window=0.5))
    m.update(scene([obj("a", 30.0)], 0.0))
    assert len(m.update(scene([], 0.25)).objects) == 0


def test_reappearing_object_takes_its_new_observation():
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5, smooth_seen=False))
    m.update(scene([obj("a", 30.0, vx=4.0)], 0.0))
    m.update(scene([], 0.25))
    out = m.update(scene([obj("a", 29.0, vx=0.0)], 0.5))
    assert out.objects.ids == ("a",) and out.objects.x.tolist() == [29.0]


def test_scene_without_missing_objects_is_returned_unchanged():
    m = TrackMemory()
    s = scene([obj("a", 30.0)], 0.0)
    assert m.update(s) is s


def test_acceleration_estimate_over_the_window():
    # window 0.5 s; speeds 10, 10, 10, 8, 6 m/s at 0, 0.25, 0.5, 0.75, 1 s; noise_k 0: the plain
    # least-squares slope over the samples of the last window
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5, noise_k=0.0))
    got = []
    for t, v in ((0.0, 10.0), (0.25, 10.0), (0.5, 10.0), (0.75, 8.0), (1.0, 6.0)):
        m.update(scene([obj("a", 30.0 + 10 * t, vx=v)], t))
        got.append(m.accel["a"])
    # less than a window of history: 0; at 0.5 s: 0 (10, 10, 10);
    # at 0.75 s over (0.25, 10), (0.5, 10), (0.75, 8): t_bar = 0.5, q_bar = 28/3,
    #   b = (-0.25 * 2/3 + 0.25 * -4/3) / 0.125 = -4; at 1 s over (10, 8, 6): b = -8
    assert got == pytest.approx([0.0, 0.0, 0.0, -4.0, -8.0])


def test_noisy_speeds_shrink_the_estimate():
    # speeds 10, 9.75, 9 over 0.5 s: slope b = 0.25 * (9 - 10) / 0.125 = -2; about the fit
    # (q_bar = 28.75 / 3) the residuals are (-1/12, 1/6, -1/12), sum r^2 = 1/24,
    # se = sqrt((1/24) / (3 - 2) / 0.125) = sqrt(1/3); shrunk by k * se, never past 0
    se = (1.0 / 3.0) ** 0.5
    for k, want in ((0.0, -2.0), (1.0, -2.0 + se), (2.0, -2.0 + 2 * se), (4.0, 0.0)):
        m = TrackMemory(TrackParams(horizon=1.0, window=0.5, noise_k=k))
        for t, v in ((0.0, 10.0), (0.25, 9.75), (0.5, 9.0)):
            m.update(scene([obj("a", 30.0, vx=v)], t))
        assert m.accel["a"] == pytest.approx(want)


def test_yaw_rate_from_unwrapped_headings():
    # headings 3.0, 3.2, 3.4 - 2 pi (crossing pi): a yaw rate of 0.2 / 0.25 = 0.8 rad/s
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    for t, h in ((0.0, 3.0), (0.25, 3.2), (0.5, 3.4 - 2 * np.pi)):
        m.update(scene([obj("a", 30.0, vx=5.0, heading=h)], t))
    assert m.yaw_rate["a"] == pytest.approx(0.8)


def test_no_yaw_rate_until_the_window_fills():
    # window 0.5 s: at 0 and 0.25 s the track has no yaw rate (NaN, not 0) and no acceleration
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    for t, h in ((0.0, 0.0), (0.25, 0.2)):
        m.update(scene([obj("a", 30.0, vx=5.0, heading=h)], t))
        assert math.isnan(m.yaw_rate["a"]) and m.accel["a"] == 0.0
    m.update(scene([obj("a", 30.0, vx=5.0, heading=0.4)], 0.5))
    assert m.yaw_rate["a"] == pytest.approx(0.8)


def test_acceleration_uses_the_speed_not_a_component():
    # |v| = hypot(3, 4) = 5 at 0 s, hypot(6, 8) = 10 at 0.5 s: (10 - 5) / 0.5 = 10 m/s^2
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    m.update(scene([obj("a", 30.0, vx=3.0, vy=4.0)], 0.0))
    m.update(scene([obj("a", 31.0, vx=6.0, vy=8.0)], 0.5))
    assert m.accel["a"] == pytest.approx(10.0)


def test_reset_forgets():
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    m.update(scene([obj("a", 30.0, vx=10.0)], 0.0))
    m.update(scene([obj("a", 32.5, vx=5.0)], 0.5))
    m.reset()
    assert m.time is None and m.accel == {}
    out = m.update(scene([], 0.75))
    assert len(out.objects) == 0
    # the speed history is gone too: a first sighting has no acceleration estimate
    m.update(scene([obj("a", 30.0, vx=0.0)], 1.0))
    assert m.accel["a"] == 0.0


def test_fallback_clock_without_scene_time():
    # no Scene.time: tick k is at k * fallback_dt = 0.25, 0.5, ...
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5, fallback_dt=0.25))
    m.update(scene([obj("a", 30.0, vx=8.0)], None))
    assert m.time == 0.25
    out = m.update(scene([], None))  # age 0.25 s: x = 30 + 8 * 0.25 = 32
    assert m.time == 0.5 and by_id(out)["a"][0] == pytest.approx(32.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("horizon", -1.0),
        ("window", 0.0),
        ("fallback_dt", 0.0),
        ("window", float("nan")),
        ("horizon", True),
        ("noise_k", -1.0),
    ],
)
def test_track_params_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        TrackParams(**{field: value})


def test_many_objects_mixed():
    # 3 seen, 2 missing: the output holds 5 with the missing ones appended, in a (7, 5) state
    m = TrackMemory(TrackParams(horizon=1.0, window=0.5))
    m.update(scene([obj(i, 10.0 * i, vx=float(i)) for i in range(5)], 0.0))
    out = m.update(scene([obj(i, 10.0 * i + 0.25 * i, vx=float(i)) for i in (0, 2, 4)], 0.25))
    assert out.objects.ids == (0, 2, 4, 1, 3)
    assert np.allclose(out.objects.x, [0.0, 20.5, 41.0, 10.25, 30.75])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(2, 20),
            st.sampled_from([0.05, 0.1, 1 / 15, 0.2]),
            st.floats(0.0, 50.0),
            st.integers(0, 2**31 - 1),
        ),
        min_size=1,
        max_size=25,
    ),
    st.sampled_from([0.0, 2.0]),
)
def test_batched_rates_equal_the_per_object_fit_to_the_bit(windows, noise_k):
    """The windows fitted together give exactly what each gives alone (equal lengths stack)."""
    made = []
    for n, dt, t0, seed in windows:
        rng = np.random.default_rng(seed)
        t = t0 + dt * np.arange(n)
        speed = rng.normal(10.0, 3.0, n)
        heading = np.cumsum(rng.normal(0.0, 1.0, n))  # wraps past pi: unwrapped in the fit
        made.append(deque((float(a), float(b), float(c), float(b)) for a, b, c in zip(t, speed, heading)))
    assert batch_rates(made, noise_k) == [_rates(w, noise_k) for w in made]


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(*[st.floats(-50.0, 50.0)] * 2),
    st.tuples(*[st.floats(-20.0, 20.0)] * 2),
    st.tuples(*[st.floats(-8.0, 8.0)] * 2),
    st.sampled_from([(0.1, 0.4), (0.25, 0.5), (1 / 15, 0.4)]),
)
def test_smooth_seen_reproduces_any_noise_free_constant_acceleration(p0, v0, a, timing):
    # per axis p(t) = p0 + v0 t + a t^2 / 2, v(t) = v0 + a t, sampled every dt over the window
    dt, window = timing
    m = TrackMemory(TrackParams(horizon=1.0, window=window, smooth_seen=True))
    ts = [k * dt for k in range(int(round(window / dt)) + 3)]
    for t in ts:
        pos = [p0[i] + v0[i] * t + 0.5 * a[i] * t * t for i in (0, 1)]
        vel = [v0[i] + a[i] * t for i in (0, 1)]
        out = m.update(scene([obj("a", pos[0], pos[1], vx=vel[0], vy=vel[1])], t))
    t = ts[-1]
    want = [p0[0] + v0[0] * t + 0.5 * a[0] * t * t, p0[1] + v0[1] * t + 0.5 * a[1] * t * t]
    want += [v0[0] + a[0] * t, v0[1] + a[1] * t]
    assert by_id(out)["a"][[0, 1, 3, 4]].tolist() == pytest.approx(want, abs=1e-6)


def test_velocity_uncertainty_from_the_fit_residuals_by_hand():
    # five sightings 0.25 s apart, vx = 10 + (0, 1, 0, -1, 0) m/s, vy = 0: the line through vx
    # has slope -0.8 m/s^2 (sum tc q / S = -0.5 / 0.625), residuals (-0.4, 0.8, 0, -0.8, 0.4),
    # s_r^2 = 1.6 / 3; vy's residuals are 0, so the RMS over both axes is sqrt(1.6 / 6); at the
    # last sighting (t - t_bar = 0.5 s) the line's standard error is s_r sqrt(1/5 + 0.25 / 0.625):
    # sqrt(1.6 / 6) * sqrt(0.6) = 0.4 m/s
    m = TrackMemory(TrackParams(horizon=1.0, window=1.0))
    for k, dv in enumerate((0.0, 1.0, 0.0, -1.0, 0.0)):
        m.update(scene([obj("a", 30.0 + 2.5 * k, vx=10.0 + dv)], 0.25 * k))
    assert m.velocity_std["a"] == pytest.approx(0.4)
    # missing, it keeps the last value; a new object has none until its window is full
    m.update(scene([obj("b", 60.0)], 1.25))
    assert m.velocity_std == pytest.approx({"a": 0.4, "b": 0.0})


def test_velocity_uncertainty_is_zero_for_exact_samples_of_a_constant_acceleration():
    m = TrackMemory(TrackParams(horizon=1.0, window=1.0))
    for k in range(5):
        t = 0.25 * k
        m.update(scene([obj("a", 30.0 + 10.0 * t - t * t, vx=10.0 - 2.0 * t, vy=0.5 * t)], t))
    assert m.velocity_std["a"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("coast_others", "want_y", "want_v"), [(False, 34.0, 8.0), (True, 33.5, 6.0)])
def test_a_vanished_crossing_car_coasts_at_constant_speed_unless_told(coast_others, want_y, want_v):
    # a car crossing at 30 m (heading +90 deg), exact samples 10, 9, 8 m/s (-4 m/s^2), missing
    # 0.5 s: braking is its best case for the ego, so by default it coasts at 8 m/s (y = 30 + 4);
    # with coast_others it slows as it did: 8 * 0.5 - 2 * 0.25 = 3.5 m on, at 6 m/s
    m = TrackMemory(_raw(coast_brake=6.0, coast_others=coast_others))
    for t, v in ((0.0, 10.0), (0.25, 9.0), (0.5, 8.0)):
        m.update(scene([obj("a", 30.0, 30.0, vy=v, heading=math.pi / 2)], t))
    got = by_id(m.update(scene([], 1.0)))["a"]
    assert got[[1, 4]].tolist() == pytest.approx([want_y, want_v])
    assert m.accel["a"] == pytest.approx(0.0 if not coast_others else -4.0)
