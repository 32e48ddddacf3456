"""shield.filter.prediction and the map contract: hypotheses against hand-computed trajectories.

Geometry: objects 5 m x 2 m; headings in the atan2 sense. The small map used here is a
straight approach lane ``a`` (x from -100 to 0 along y = 0) with two successors: ``straight``
(on to x = 100) and ``left`` (a quarter circle of radius 20 m to (20, 20), then north).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import Ego, Objects, Road, Scene
from shield.cri.lanes import Lane, LaneMap
from shield.cri.scene import SceneError
from shield.filter.kinematics import kinematics
from shield.filter.params import ShieldParams
from shield.filter.prediction import HypothesisKind, predict

P = ShieldParams()


def junction() -> LaneMap:
    phi = np.linspace(-math.pi / 2, 0.0, 25)
    arc = np.stack([20.0 * np.cos(phi), 20.0 + 20.0 * np.sin(phi)], axis=1)  # (0, 0) -> (20, 20)
    left = np.vstack([arc, [[20.0, 100.0]]])
    return LaneMap.of(
        [
            Lane("a", np.array([[-100.0, 0.0], [0.0, 0.0]]), 4.0, ("straight", "left")),
            Lane("straight", np.array([[0.0, 0.0], [100.0, 0.0]]), 4.0),
            Lane("left", left, 4.0),
        ]
    )


def scene_of(objs, lane_map=None, v=10.0, ego=(-60.0, 30.0, 0.0)):
    return Scene(
        Ego(ego[0], ego[1], ego[2], v),
        Road(15.0, 1, 4.0),
        Objects.from_records(objs),
        lane_map=lane_map,
    )


def test_constant_velocity_by_hand():
    s = scene_of([{"x": 1.0, "y": 2.0, "vx": 3.0, "vy": -4.0, "heading": -0.9273}])
    h = predict(s, None, P)
    assert h.kinds_of(0) == (HypothesisKind.CV,)
    assert h.t[-1] == pytest.approx(P.predict_horizon) and h.t[0] == 0.0
    assert h.x[0, -1] == pytest.approx(1.0 + 3.0 * 4.0) and h.y[0, -1] == pytest.approx(2.0 - 16.0)
    assert (h.heading[0] == pytest.approx(-0.9273)) and h.plausibility[0] == 1.0


def test_constant_turn_by_hand_and_capped_turn():
    # 10 m/s turning at 0.2 rad/s: after 4 s the heading is 0.8 rad, the position
    # (v / w) (sin 0.8, 1 - cos 0.8) = 50 * (0.7174, 0.3033)
    s = scene_of([{"x": 0.0, "y": 0.0, "vx": 10.0, "vy": 0.0, "heading": 0.0}])
    h = predict(s, np.array([0.2]), P)
    assert h.kinds_of(0) == (HypothesisKind.CV, HypothesisKind.CTRV)
    k = 1
    assert h.heading[k, -1] == pytest.approx(0.8)
    assert h.x[k, -1] == pytest.approx(50.0 * math.sin(0.8))
    assert h.y[k, -1] == pytest.approx(50.0 * (1.0 - math.cos(0.8)))
    # plausibility: CV has yaw rate 0 against the observed 0.2: exp(-0.5 (0.2 / 0.15)^2)
    assert h.plausibility[0] == pytest.approx(math.exp(-0.5 * (0.2 / P.yaw_rate_sigma) ** 2))
    assert h.plausibility[k] == 1.0
    # 1 rad/s: the turn stops at 90 degrees (max_turn), then straight on
    h = predict(s, np.array([1.0]), P)
    assert h.heading[1, -1] == pytest.approx(P.max_turn)
    t_cap = P.max_turn / 1.0
    x_cap, y_cap = 10.0 * math.sin(P.max_turn), 10.0 * (1.0 - math.cos(P.max_turn))
    assert h.x[1, -1] == pytest.approx(x_cap + 10.0 * (4.0 - t_cap) * math.cos(P.max_turn), abs=1e-6)
    assert h.y[1, -1] == pytest.approx(y_cap + 10.0 * (4.0 - t_cap) * math.sin(P.max_turn))


def test_lane_following_takes_every_successor():
    # 20 m before the junction at 10 m/s, 1 m left of the centre
    s = scene_of([{"x": -20.0, "y": 1.0, "vx": 10.0, "vy": 0.0, "heading": 0.0}], junction())
    h = predict(s, None, P)
    assert sorted(h.kinds_of(0), key=str) == sorted(
        [HypothesisKind.CV, HypothesisKind.LANE, HypothesisKind.LANE], key=str
    )
    lanes = np.flatnonzero(h.kind == 2)
    ends = sorted(((float(h.x[i, -1]), float(h.y[i, -1])) for i in lanes), key=lambda e: e[1])
    # straight on: 40 m along x from -20 -> x = 20 on y = 0 (the 1 m offset faded out in 2 s)
    assert ends[0] == pytest.approx((20.0, 0.0), abs=0.05)
    # left: 20 m to the junction, then 20 m along the arc of radius 20: angle 1 rad
    assert ends[1] == pytest.approx((20.0 * math.sin(1.0), 20.0 - 20.0 * math.cos(1.0)), abs=0.1)
    # membership: exp(-0.5 (1 / 1.5)^2), the same for both; CV explains the motion as well: 1
    assert h.plausibility[lanes] == pytest.approx(math.exp(-0.5 * (1.0 / 1.5) ** 2) / 1.0)
    assert h.plausibility[h.kind == 0] == pytest.approx(1.0)


def test_a_car_already_turning_keeps_the_turn_not_the_straight_line():
    # on the arc, 45 degrees into the left turn, turning at v / R = 0.5 rad/s
    a = math.pi / 4
    x, y = 20.0 * math.cos(a - math.pi / 2), 20.0 + 20.0 * math.sin(a - math.pi / 2)
    o = {"x": x, "y": y, "vx": 10.0 * math.cos(a), "vy": 10.0 * math.sin(a), "heading": a}
    h = predict(scene_of([o], junction()), np.array([0.5]), P)
    plausible = h.select(h.plausibility >= P.plausibility_min)
    assert HypothesisKind.CV not in plausible.kinds_of(0)  # exp(-0.5 (0.5 / 0.15)^2) ~ 0.004
    assert HypothesisKind.LANE in plausible.kinds_of(0)


def test_a_car_first_seen_in_a_turn_may_follow_its_lane_with_unknown_yaw_agrees():
    # the same car, first seen: its track has no yaw rate yet (NaN); with unknown_yaw_agrees it
    # agrees with every hypothesis: the lane (on its centreline: membership 1) and CV both 1
    a = math.pi / 4
    x, y = 20.0 * math.cos(a - math.pi / 2), 20.0 + 20.0 * math.sin(a - math.pi / 2)
    o = {"x": x, "y": y, "vx": 10.0 * math.cos(a), "vy": 10.0 * math.sin(a), "heading": a}
    on = ShieldParams(unknown_yaw_agrees=True)
    h = predict(scene_of([o], junction()), np.array([math.nan]), on)
    assert np.isfinite(h.plausibility).all()
    lanes = h.kind == 2
    assert lanes.any() and h.plausibility[lanes].max() == pytest.approx(1.0)
    assert h.plausibility[h.kind == 0] == pytest.approx(1.0)
    assert HypothesisKind.CTRV not in h.kinds_of(0)  # no turn rate to turn with
    # a yaw rate of 0 is an observation (it drives straight): the lane's 0.5 rad/s is not; and
    # so is an unknown one read as 0 (unknown_yaw_agrees off, the default)
    h = predict(scene_of([o], junction()), np.array([0.0]), on)
    assert h.plausibility[h.kind == 2].max() < 0.01  # exp(-0.5 (0.5 / 0.15)^2) ~ 0.004
    off = predict(scene_of([o], junction()), np.array([math.nan]), P)
    assert np.array_equal(off.plausibility, h.plausibility)


def test_straight_line_through_an_island_ends_off_the_road():
    # a car on lane 'a' heading 20 degrees off its lane: its CV line leaves every lane
    o = {"x": -30.0, "y": 0.0, "vx": 10.0 * math.cos(0.35), "vy": 10.0 * math.sin(0.35), "heading": 0.35}
    h = predict(scene_of([o], junction()), None, P)
    cv = int(np.flatnonzero(h.kind == 0)[0])
    assert h.x[cv, 0] == pytest.approx(-30.0)  # starts where it is
    assert h.x[cv, -1] > 1e6  # after leaving the road it has no position
    # without the map the same car keeps its straight line
    h = predict(scene_of([o]), None, P)
    assert h.x[0, -1] == pytest.approx(-30.0 + 40.0 * math.cos(0.35))


def test_oncoming_car_in_its_own_lane_does_not_conflict():
    # two-way road: the ego's lane y = 0 eastbound, the oncoming lane y = 4 westbound
    m = LaneMap.of(
        [
            Lane("east", np.array([[-200.0, 0.0], [200.0, 0.0]]), 4.0),
            Lane("west", np.array([[200.0, 4.0], [-200.0, 4.0]]), 4.0),
        ],
        ("east",),
    )
    o = {"x": 60.0, "y": 4.0, "vx": -15.0, "vy": 0.0, "heading": math.pi}
    s = scene_of([o], m, v=15.0, ego=(0.0, 0.0, 0.0))
    h = predict(s, None, P)
    k = kinematics(s, h, P, 0.0, 8.0)
    assert k.path.on_route
    assert not (k.in_path | k.entering | k.crossing).any()
    # the same car drifting into the ego's lane (1 m/s toward it) is a threat
    drift = dict(o, vy=-1.0, heading=math.atan2(-1.0, -15.0))
    s = scene_of([drift], m, v=15.0, ego=(0.0, 0.0, 0.0))
    k = kinematics(s, predict(s, None, P), P, 0.0, 8.0)
    assert (k.in_path | k.entering | k.crossing).any()


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-80, 80),
    y=st.floats(-30, 30),
    speed=st.floats(0, 30),
    heading=st.floats(-math.pi, math.pi),
    yaw=st.floats(-1.5, 1.5),
)
def test_hypotheses_are_finite_and_plausibility_in_range(x, y, speed, heading, yaw):
    o = {"x": x, "y": y, "vx": speed * math.cos(heading), "vy": speed * math.sin(heading), "heading": heading}
    h = predict(scene_of([o], junction()), np.array([yaw]), P)
    assert len(h) >= 1 and np.isfinite(h.x).all() and np.isfinite(h.y).all()
    assert ((h.plausibility > 0) & (h.plausibility <= 1.0 + 1e-12)).all()
    assert h.plausibility.max() == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Lane("a", np.array([[0.0, 0.0]])), "lane_map.lanes['a'].centre"),
        (lambda: Lane("a", np.array([[0.0, 0.0], [0.0, 0.0]])), "lane_map.lanes['a'].centre"),
        (lambda: Lane("a", np.array([[0.0, 0.0], [1.0, 0.0]]), width=0.0), "lane_map.lanes['a'].width"),
        (
            lambda: LaneMap.of([Lane("a", np.array([[0.0, 0.0], [1.0, 0.0]]), successors=("b",))]),
            "lane_map.lanes['a'].successors",
        ),
        (lambda: LaneMap.of([Lane("a", np.array([[0.0, 0.0], [1.0, 0.0]]))], ("x",)), "lane_map.ego_route"),
    ],
)
def test_bad_maps_name_the_field(build, field):
    with pytest.raises(SceneError) as e:
        build()
    assert e.value.field == field


def test_the_map_round_trips_through_json():
    s = scene_of([], junction())
    back = Scene.from_dict(s.to_dict())
    assert back.lane_map is not None and list(back.lane_map.lanes) == ["a", "straight", "left"]
    assert back.lane_map.lanes["a"].successors == ("straight", "left")
    np.testing.assert_allclose(back.lane_map.lanes["left"].centre, s.lane_map.lanes["left"].centre)
