"""The highway-env scene provider on real highway-env environments."""

import math
import warnings

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest

from envs import HIGHWAY_TRAFFIC_ENVS, SceneProviderError, highway_scene
from shield import assess

warnings.filterwarnings("ignore")


@pytest.mark.parametrize("env_id", HIGHWAY_TRAFFIC_ENVS)
def test_provider_reads_every_traffic_env(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for _ in range(2):
        s = highway_scene(env)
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
