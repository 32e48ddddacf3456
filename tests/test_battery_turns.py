"""The battery on mapped roads (issue 15, item 9): turns at a junction, a roundabout, oncoming cars.

The testbed's scene carries the road's lane map (``Scene.lane_map``) and the ego's route; the
road users of these cases drive along the map's lanes. Checked here: the map is the road (every
approach offers every turn; the ring is closed; the ego's route is its own lane), the road
users really drive on the lanes, the threat cases are real (the cruising driver, who never
brakes, is hit) and the others are free without a shield. The shield's outcomes on them wait
for the map-aware prediction (one ``xfail`` test below).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from envs.testbed import CASES, Actor, TestbedEnv, reference_avoidable, run_case
from envs.testbed import testbed_scene as scene_of
from envs.testbed.cases import MAP_GROUPS, MAP_NO_CONFLICT_GROUPS, Group
from envs.testbed.catalogue import map_cases
from envs.testbed.paths import Path, arc, connector, straight
from envs.testbed.profiles import constant
from envs.testbed.roads import TestbedRoad, junction_road, roundabout_road
from envs.testbed.turns import EGO_Y, LANE_WIDTH
from shield.cri.lanes import Lane

ACTIONS = ("continuous", "discrete")
RATES = {"10Hz": 0.1, "2Hz": 0.5}
CONFIGS = [(a, dt) for a in ACTIONS for dt in RATES.values()]
CONFIG_IDS = [f"{a}-{r}" for a in ACTIONS for r in RATES]
MAP = map_cases()
THREATS = [c.name for c in MAP if c.group not in MAP_NO_CONFLICT_GROUPS]
FREE = [c.name for c in MAP if c.group in MAP_NO_CONFLICT_GROUPS]
MAX_PROGRESS_LOSS = 0.02  # issue 15: where nothing conflicts, both rates
#: (case, action set, dt) where braking fully from the first tick after the turn onset is too late
INFEASIBLE = {
    ("turn-across-30-15", "discrete", 0.5),
    ("turn-across-30-20", "discrete", 0.1),
    ("turn-across-30-20", "discrete", 0.5),
    ("turn-across-45-15", "discrete", 0.1),
    ("turn-across-45-15", "discrete", 0.5),
    ("turn-across-45-20", "continuous", 0.5),
    ("turn-across-45-20", "discrete", 0.1),
    ("turn-across-45-20", "discrete", 0.5),
    ("turn-across-60-15", "discrete", 0.1),
    ("turn-across-60-15", "discrete", 0.5),
    ("turn-across-60-20", "continuous", 0.5),
    ("turn-across-60-20", "discrete", 0.1),
    ("turn-across-60-20", "discrete", 0.5),
}


@functools.cache
def episode(name: str, action_set: str, dt: float, shield: str = "none"):
    return run_case(CASES[name], action_set, dt, shield)


def distance_to_polyline(p: np.ndarray, line: np.ndarray) -> float:
    a, b = line[:-1], line[1:]
    ab = b - a
    f = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + f[:, None] * ab - p).T)))


# ---- the map is the road ------------------------------------------------------------------------


def test_the_cases_and_their_groups():
    names = {c.name for c in MAP}
    assert {f"turn-across-{v}-{vt}" for v in (30, 45, 60) for vt in (10, 15, 20)} <= names  # CCFtap grid
    assert {
        "turn-into-30",
        "roundabout-enter-50",
        "roundabout-exit-50",
        "oncoming-30",
        "oncoming-70",
    } <= names
    assert {c.group for c in MAP} == set(MAP_GROUPS)
    assert all(CASES[n] is not None for n in names) and len(names) == len(MAP) == 22


def test_junction_offers_every_turn():
    road = junction_road(50.0, LANE_WIDTH, 300.0, 20.0)
    lanes = road.lane_map.lanes
    for arm in ("near", "far", "left", "right"):
        assert set(lanes[f"{arm}-in"].successors) == {f"{arm}-in:{t}" for t in ("straight", "left", "right")}
    # the oncoming lane's left turn and the side road's right turn lead into the ego's side
    assert lanes["far-in:left"].successors == ("right-out",)
    assert lanes["right-in:right"].successors == ("far-out",)
    assert lanes["far-in:straight"].successors == ("near-out",)
    # left turns: quarter circles of radius 1.5 w + 4 around (x + w + 4, 9.25); within 0.03 %
    c = np.array([50.0 + LANE_WIDTH + 4.0, 1.5 * LANE_WIDTH + 4.0])
    r = np.hypot(*(lanes["far-in:left"].centre - c).T)
    np.testing.assert_allclose(r, 1.5 * LANE_WIDTH + 4.0, rtol=3e-4)
    assert road.routes == ((), ("near-in", "near-in:straight", "far-out"))
    assert road.route_from(1, 0.0) == road.routes[1] and road.route_from(1, 45.0) == (
        "near-in:straight",
        "far-out",
    )
    assert road.route_from(1, 70.0) == ("far-out",) and road.route_from(0, 0.0) == ()
    # traffic keeps right: the ego's lane runs toward +x at y = w, the oncoming one toward -x at 0
    assert (
        lanes["near-in"].centre[:, 1] == pytest.approx(LANE_WIDTH)
        and np.diff(lanes["near-in"].centre[:, 0]) > 0
    )
    assert lanes["far-in"].centre[:, 1] == pytest.approx(0.0) and np.diff(lanes["far-in"].centre[:, 0]) < 0


def test_roundabout_ring_is_closed_with_entries_and_exits():
    road = roundabout_road(100.0, LANE_WIDTH, 20.0)
    lanes = road.lane_map.lanes
    lid, seen = "ring:near>right", []
    for _ in range(8):  # four stretches between arms, four past them
        seen.append(lid)
        lid = next(s for s in lanes[lid].successors if not s.endswith(":exit"))
    assert lid == "ring:near>right" and len(set(seen)) == 8
    for arm in ("near", "right", "far", "left"):
        assert lanes[f"{arm}-in"].successors == (f"{arm}-in:enter",)
        assert f"ring:{arm}:exit" in next(ln.successors for i, ln in lanes.items() if i.endswith(f">{arm}"))
    ring = [lanes[i].centre for i in seen]
    for pts in ring:
        np.testing.assert_allclose(np.hypot(pts[:, 0] - 100.0, pts[:, 1] - LANE_WIDTH / 2), 14.0)
    assert road.routes[1] == ("near-in",)  # the ego's route ends at the yield line (it cannot steer)
    # the heading falls along the ring (anticlockwise with the ego's left up: right-hand traffic)
    assert (
        Path(lanes["ring:near>right"].centre).pose(1.0)[2]
        < Path(lanes["ring:near>right"].centre).pose(0.0)[2]
    )


def test_scene_carries_the_map_route_and_sight():
    env = TestbedEnv("turn-across-behind-30", dt=0.5)  # junction at 33.3 m, near-in ends at 25.8 m
    env.reset(seed=0)
    scene = scene_of(env)
    assert scene.lane_map is not None and scene.sight == env.sensor_range
    assert scene.lane_map.ego_route == ("near-in", "near-in:straight", "far-out")
    assert len(scene.lane_map.lanes["far-in"].successors) == 3  # the map does not know the car turns
    for _ in range(7):  # 29.2 m on
        env.step(np.zeros(1, np.float32))
    later = scene_of(env).lane_map
    assert later is not None and later.ego_route == (
        "near-in:straight",
        "far-out",
    )  # lanes left behind drop out
    plain = scene_of(TestbedEnv("CCRs-50")).lane_map
    assert plain is not None and plain.ego_route == ("lane-0",) and set(plain.lanes) == {"lane-0", "lane-1"}
    crossing = scene_of(TestbedEnv("crossing-50")).lane_map
    assert crossing is not None and {"crossing", "crossing-back"} <= set(crossing.lanes)


@pytest.mark.parametrize("name", [c.name for c in MAP])
def test_road_users_drive_on_the_lanes(name):
    sc = CASES[name]
    env = TestbedEnv(sc)
    lines = [ln.centre for ln in sc.the_road().lane_map.lanes.values()]
    prev = None
    for t in np.arange(0.0, sc.max_time, 0.02):
        ((x, y, h, vx, vy),) = env.actor_states(float(t))
        assert min(distance_to_polyline(np.array([x, y]), ln) for ln in lines) < 1e-6, t
        v = math.hypot(vx, vy)
        assert (
            v < 1e-9 or abs(math.remainder(math.atan2(vy, vx) - h, math.tau)) < 1e-9
        )  # moves along its heading
        if prev is not None:
            assert abs(math.remainder(h - prev, math.tau)) < 0.05  # its heading turns smoothly
        prev = h


# ---- paths and bad input ------------------------------------------------------------------------


def test_path_known_values():
    p = arc(0.0, 0.0, 10.0, -math.pi / 2, 0.0)  # from (0, -10) heading 0 to (10, 0) heading pi/2
    x, y, h = p.pose(p.length / 2)
    assert math.hypot(x, y) == pytest.approx(10.0, rel=1e-3) and h == pytest.approx(math.pi / 4, abs=1e-3)
    assert p.length == pytest.approx(5 * math.pi, rel=1e-3)
    x, y, h = p.pose(p.length + 2.0)  # straight on along the last segment, 2 m past the end
    assert math.hypot(x - 10.0, y) == pytest.approx(2.0) and h == pytest.approx(math.pi / 2, abs=0.03)
    s = straight(0.0, 0.0, 4.0, 0.0)
    assert s.pose(1.0) == (1.0, 0.0, 0.0) and s.pose(-1.0) == (-1.0, 0.0, 0.0) and s.s_where(0.0) == 0.0
    q = connector((0.0, 0.0, 0.0), (5.0, 5.0, math.pi / 2))  # a quarter circle around (0, 5)
    np.testing.assert_allclose(np.hypot(q.points[:, 0], q.points[:, 1] - 5.0), 5.0, rtol=3e-4)
    assert q.s_where(2.5) == pytest.approx(5.0 * math.pi / 3, rel=1e-3)  # 60 degrees round


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="Path.points"):
        Path(np.array([[0.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="Actor car"):
        Actor("car", 1.0, 0.0, constant(1.0), path=straight(0.0, 0.0, 5.0, 0.0), s0=0.0)
    with pytest.raises(ValueError, match="routes"):
        TestbedRoad((Lane("a", np.array([[0.0, 0.0], [1.0, 0.0]])),), (("a", "b"),))
    with pytest.raises(ValueError, match="does not follow"):
        junction_road(50.0, LANE_WIDTH, 300.0, 20.0).path(("far-in", "near-out"))
    with pytest.raises(ValueError, match="never reaches"):
        straight(0.0, 0.0, 4.0, 0.0).s_where(3.0)


# ---- the cases are real --------------------------------------------------------------------------


@pytest.mark.parametrize("action_set,dt", CONFIGS, ids=CONFIG_IDS)
def test_threats_hit_the_never_braking_driver(action_set, dt):
    for name in THREATS:
        r = episode(name, action_set, dt)
        assert r.crashed and r.speed_loss < 0.01 and r.impact_relative_speed > 1.0, name


@pytest.mark.parametrize("action_set,dt", CONFIGS, ids=CONFIG_IDS)
def test_no_conflict_cases_are_free_and_run_to_the_end(action_set, dt):
    for name in FREE:
        sc, r = CASES[name], episode(name, action_set, dt)
        assert not r.crashed and r.speed_loss < 0.01 and r.min_gap > 0.9, name
        assert r.times[-1] == pytest.approx(sc.max_time, abs=dt), name


def test_which_threats_physics_allows_to_avoid():
    # the reference brakes fully from the first tick after the turn onset (or the lead's braking)
    bad = {(c, a, dt) for c in THREATS for a, dt in CONFIGS if not reference_avoidable(CASES[c], a, dt)}
    assert bad == INFEASIBLE
    assert all(CASES[c].group is Group.TURN_ACROSS for c, _, _ in bad)


# ---- the shield (waits for the map-aware prediction) ------------------------------------------------


@pytest.mark.xfail(
    strict=False,
    reason="issue 15 target missed: turns across that clear early cost 6-24 % speed (results/battery)",
)
@pytest.mark.parametrize("action_set,dt", CONFIGS, ids=CONFIG_IDS)
def test_cri_shield_on_the_mapped_roads(action_set, dt):
    crashes = [
        n
        for n in THREATS
        if (n, action_set, dt) not in INFEASIBLE and episode(n, action_set, dt, "cri").crashed
    ]
    slow = {
        n: r.speed_loss
        for n in FREE
        if (r := episode(n, action_set, dt, "cri")).speed_loss > MAX_PROGRESS_LOSS
    }
    assert not crashes and not slow, (crashes, slow)


def test_ego_lane_is_the_mapped_ego_lane():
    for c in MAP:
        assert c.ego_y == EGO_Y and c.lanes == 2
