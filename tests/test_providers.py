"""The highway-env scene provider on real highway-env environments."""

import math
import warnings

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest

from envs import HIGHWAY_TRAFFIC_ENVS, SceneProviderError, highway_scene
from envs.highway.patches import track_id
from envs.highway.provider import DEFAULT_REACH_M, HIGHWAY_MAX_SPEED, envelope_reach
from shield import CRIParams, assess

warnings.filterwarnings("ignore")


@pytest.mark.parametrize("env_id", HIGHWAY_TRAFFIC_ENVS)
def test_provider_reads_every_traffic_env(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for _ in range(2):
        s = highway_scene(env, reach_m=None)  # no spatial cut: every road user
        u = env.unwrapped
        ego = u.vehicle
        assert s.ego.x == pytest.approx(ego.position[0]) and s.ego.y == pytest.approx(ego.position[1])
        assert s.ego.heading == pytest.approx(ego.heading)
        assert s.ego.speed == pytest.approx(ego.speed)
        others = [v for v in u.road.vehicles if v is not ego]
        solid = [o for o in u.road.objects if o.solid and o.collidable]
        assert len(s.objects) == len(others) + len(solid) > 0
        lane = u.road.network.get_lane(ego.lane_index)
        assert s.road.speed_limit == pytest.approx(lane.speed_limit)
        assert s.road.lanes == len(u.road.network.all_side_lanes(ego.lane_index))
        np.testing.assert_allclose(s.objects.x[: len(others)], [v.position[0] for v in others])
        np.testing.assert_allclose(s.objects.vx[: len(others)], [v.velocity[0] for v in others])
        a = assess(s)
        assert math.isfinite(a.cri)
        env.step(env.action_space.sample())
    env.close()


def test_merge_obstacle_is_an_object():
    env = gym.make("merge-v0")
    env.reset(seed=0)
    s = highway_scene(env)
    obstacles = [o for o in env.unwrapped.road.objects if o.solid]
    assert obstacles, "merge-v0 has a static obstacle at the end of the merging lane"
    assert s.objects.vx[-1] == 0.0 and s.objects.x[-1] == pytest.approx(obstacles[-1].position[0])


def test_highway_y_axis_points_right():
    # a vehicle in the lane with the larger y is to the ego's right: sector 2 when level
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    u = env.unwrapped
    ego = u.vehicle
    other = u.road.vehicles[1] if u.road.vehicles[0] is ego else u.road.vehicles[0]
    other.position = ego.position + np.array([0.0, 4.0])
    other.heading = ego.heading
    a = assess(highway_scene(env))
    idx = [v for v in u.road.vehicles if v is not ego].index(other)
    assert a.sector[idx] == 2  # right in highway-env


def test_unreadable_env_gets_clear_error():
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    with pytest.raises(SceneProviderError, match="vehicle"):
        highway_scene(env)


def _road_users(u):
    ego = u.vehicle
    return [v for v in u.road.vehicles if v is not ego] + [
        o for o in u.road.objects if o.solid and o.collidable
    ]


@pytest.mark.parametrize("reach", [DEFAULT_REACH_M, 120.0, 30.0])
def test_spatial_cut_keeps_exactly_the_users_within_reach(reach):
    env = gym.make("highway-v0")  # 50 vehicles over about 1 km
    env.reset(seed=0)
    for _ in range(3):
        u = env.unwrapped
        users = _road_users(u)
        dist = np.array([np.linalg.norm(np.asarray(o.position) - u.vehicle.position) for o in users])
        s = highway_scene(env, reach_m=reach)
        inside = [o for o, d in zip(users, dist) if d <= reach]
        assert 0 < len(inside) < len(users)  # the cut does cut here
        # nothing inside is dropped, nothing beyond is kept, the road's order and the ids stay
        assert list(s.objects.ids) == [track_id(o) for o in inside]
        np.testing.assert_array_equal(s.objects.x, [o.position[0] for o in inside])
        np.testing.assert_array_equal(s.objects.heading, [o.heading for o in inside])
        np.testing.assert_allclose(s.objects.vx, [o.velocity[0] for o in inside])
        env.step(1)
    env.close()


def test_spatial_cut_boundary_and_perceived_objects():
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    u = env.unwrapped
    a, b = _road_users(u)[:2]
    a.position = u.vehicle.position + np.array([50.0, 0.0])  # exactly at the reach: kept
    b.position = u.vehicle.position + np.array([-50.0 - 1e-6, 0.0])  # just beyond: cut
    ids = highway_scene(env, reach_m=50.0).objects.ids
    assert track_id(a) in ids and track_id(b) not in ids
    # a caller's objects (perceived copies) go through the same cut
    assert highway_scene(env, objects=[a, b], reach_m=50.0).objects.ids == (track_id(a),)
    assert len(highway_scene(env, objects=[b], reach_m=50.0).objects) == 0


def test_default_cut_does_not_change_the_cri():
    # the default reach holds every object the default envelope can hold: same CRI, sectors
    env = gym.make("highway-v0")
    env.reset(seed=1)
    for _ in range(4):
        full, cut = highway_scene(env, reach_m=None), highway_scene(env)
        assert len(cut.objects) < len(full.objects)
        a, b = assess(full), assess(cut)  # (50 objects run the numpy path, 15 maybe the kernel)
        assert a.cri == pytest.approx(b.cri, rel=1e-12, abs=1e-12) and a.dominant_sector == b.dominant_sector
        np.testing.assert_allclose(a.sectors, b.sectors, rtol=1e-12, atol=1e-12)
        kept = {i: k for k, i in enumerate(cut.objects.ids)}
        for k, i in enumerate(full.objects.ids):
            assert (i in kept) or not a.in_envelope[k]
        env.step(1)
    env.close()


def test_envelope_reach():
    # d_rss(40, 0) = 40*0.5 + 0.375 + 41.5^2/8 = 20.375 + 215.28125 = 235.65625 m; bodies 5 x 2:
    # lon 235.65625 + (5.3851648 + 5)/2 = 240.8488 m, lat 235.65625 + (5.3851648 + 2)/2 = 239.3488 m
    assert envelope_reach() == pytest.approx(math.hypot(240.8488074, 239.3488074))
    assert DEFAULT_REACH_M >= envelope_reach(CRIParams(), HIGHWAY_MAX_SPEED)
    # without the crossing envelope only the lane-based lateral reach (1.5 lanes) remains
    assert envelope_reach(CRIParams(crossing_envelope=False)) == pytest.approx(math.hypot(240.8488074, 6.0))
    assert envelope_reach(max_speed=10.0) < envelope_reach()


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), "far", True])
def test_bad_reach_is_one_clear_error(bad):
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="reach_m must be a number > 0"):
        highway_scene(env, reach_m=bad)


def test_tracking_ids_are_never_reused():
    # id() may be inherited by a new vehicle from a freed one; a tracking id is not
    import copy

    from highway_env.vehicle.kinematics import Vehicle

    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    seen = set()
    for _ in range(50):
        v = Vehicle(road, [0.0, 0.0])
        tid = track_id(v)
        assert tid not in seen and track_id(v) == tid  # new, and kept on the object
        seen.add(tid)
        del v
    ghost = copy.copy(Vehicle(road, [1.0, 0.0]))
    assert track_id(ghost) not in seen


def test_highway_lane_map_has_the_network_and_the_ego_route():
    import gymnasium as gym

    from envs.highway.lanes import lane_id, network_map
    from envs.highway.provider import highway_scene

    env = gym.make("intersection-v0")
    env.reset(seed=0)
    u = env.unwrapped
    s = highway_scene(env)
    m = s.lane_map
    assert (
        m is not None
        and m is not network_map(u.road.network)
        and m.lanes is network_map(u.road.network).lanes
    )
    # every lane of the network, and its successors are the lanes leaving its end road
    graph = u.road.network.graph
    assert len(m) == sum(len(lanes) for tos in graph.values() for lanes in tos.values())
    for lid, lane in m.lanes.items():
        _, b, _ = lid.split(">")
        assert all(n.split(">")[0] == b for n in lane.successors)
    # a junction approach has a successor per turn (right, straight, left)
    approach = m.lanes[lane_id(("o0", "ir0", 0))]
    assert len(approach.successors) == 3
    # the ego's route starts at its lane and follows successors
    route = m.ego_route
    assert route[0] == lane_id(tuple(u.vehicle.lane_index))
    assert all(b in m.lanes[a].successors for a, b in zip(route, route[1:], strict=False))
    env.close()
