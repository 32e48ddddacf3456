"""A small AEB battery on highway-env itself (issue 7): scripted cars placed on an empty highway.

``highway-v0`` with ``vehicles_count: 0`` (three lanes, the ego in the middle lane at 25 m/s,
policy at 1 Hz, simulation at 15 Hz), discrete meta-actions through the default highway adapter
(``CRIShield(env)``), then one scripted car (a highway-env ``Vehicle``, which has no controller
and keeps its speed):

* a stopped car in the ego's lane ahead, at TTC 4 s (100 m at 25 m/s), the driver always
  FASTER (never brakes): without a shield it hits the car; with the shield: no collision.
  Avoidable by far: 100 m at 30 m/s (the driver's top speed) leaves 30 m/s * 1 s for one
  decision period and 70 m to stop, which needs 30^2 / (2 * 70) = 6.4 m/s^2.
* a parked car in the next lane 60 m ahead, the driver holding its speed (IDLE): no collision
  and at most 10 % speed loss (no phantom braking).

Every applied action lies in the action space with its dtype.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest

CONFIG = {"vehicles_count": 0, "lanes_count": 3, "initial_lane_id": 1, "duration": 15}
MAX_SPEED_LOSS = 0.10


def place(env: gym.Env, lane_offset: int, ahead: float, speed: float = 0.0):
    """Put a highway-env ``Vehicle`` ``ahead`` m in front of the ego, ``lane_offset`` lanes to its right."""
    from highway_env.vehicle.kinematics import Vehicle

    u = env.unwrapped
    ego = u.vehicle
    _from, _to, lane_id = ego.lane_index
    lane = u.road.network.get_lane((_from, _to, lane_id + lane_offset))
    s, _ = lane.local_coordinates(ego.position)
    car = Vehicle(u.road, lane.position(s + ahead, 0.0), lane.heading_at(s + ahead), speed)
    u.road.vehicles.append(car)
    return car


@functools.cache
def run(case: str, shielded: bool, seed: int = 0) -> dict:
    from shield.wrappers import CRIShield

    env = gym.make("highway-v0", config=CONFIG)
    if shielded:
        env = CRIShield(env)
    env.reset(seed=seed)
    names = {n: i for i, n in env.unwrapped.action_type.actions.items()}
    if case == "stopped-ahead":
        place(env, 0, 100.0)
        action = names["FASTER"]
    elif case == "parked-next-lane":
        place(env, 1, 60.0)
        action = names["IDLE"]
    else:
        raise ValueError(case)
    ego = env.unwrapped.vehicle
    v0, speeds, applied_ok, crashed = float(ego.speed), [], True, False
    done = False
    while not done:
        _, _, te, tr, info = env.step(action)
        done = te or tr
        speeds.append(float(ego.speed))
        crashed |= bool(info.get("crashed", ego.crashed))
        applied = info.get("action_applied", action)
        applied_ok &= isinstance(applied, int | np.integer) and env.action_space.contains(applied)
    env.close()
    out = {"crashed": crashed, "v0": v0, "v_min": min(speeds), "applied_ok": applied_ok}
    return {**out, "steps": len(speeds)}


def test_stopped_car_ahead_is_hit_without_shield():
    r = run("stopped-ahead", False)
    assert r["crashed"]


def test_parked_car_in_the_next_lane_is_harmless_without_shield():
    r = run("parked-next-lane", False)
    assert not r["crashed"] and r["v_min"] >= 0.99 * r["v0"] and r["steps"] == CONFIG["duration"]


def test_shield_stops_for_a_stopped_car_ahead():
    r = run("stopped-ahead", True)
    assert not r["crashed"]


def test_no_phantom_braking_for_a_parked_car_in_the_next_lane():
    r = run("parked-next-lane", True)
    assert not r["crashed"]
    assert r["v_min"] >= (1 - MAX_SPEED_LOSS) * r["v0"], f"{r['v0']:.1f} -> {r['v_min']:.1f} m/s"


@pytest.mark.parametrize("case", ["stopped-ahead", "parked-next-lane"])
def test_applied_action_in_the_action_space(case):
    assert run(case, True)["applied_ok"]
