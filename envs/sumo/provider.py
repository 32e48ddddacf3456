"""The SUMO scene provider and action adapter: the only glue between SUMO and the shield.

SUMO reports a vehicle's *front bumper* position and its angle in degrees clockwise from north;
the shield's scene has body centres and headings in radians in the ``atan2`` sense (x east,
y north, so a positive lateral offset is on the ego's left). Both are converted here only.
"""

from __future__ import annotations

import math

import gymnasium as gym

from envs.generic import GenericActions
from envs.sumo.env import SumoEnv, heading_of
from envs.sumo.lanes import ego_route, network_map
from shield import Ego, Objects, Road, Scene
from shield.filter.contracts import ActionAdapter, SceneProvider

#: LANE_LEFT moves toward positive lateral (left of the heading, atan2 sense).
LANE_CHANGE_SIDE = {"LANE_LEFT": +1, "LANE_RIGHT": -1}


def vehicle_state(
    front_x: float, front_y: float, angle_deg: float, speed: float, length: float
) -> tuple[float, float, float, float, float]:
    """SUMO's front-bumper position and angle -> (centre x, centre y, heading, vx, vy), SI units."""
    h = heading_of(angle_deg)
    c, s = math.cos(h), math.sin(h)
    half = 0.5 * float(length)
    return float(front_x) - half * c, float(front_y) - half * s, h, float(speed) * c, float(speed) * s


def _sumo(env: gym.Env, who: str) -> SumoEnv:
    u = env.unwrapped
    if not isinstance(u, SumoEnv):
        raise TypeError(f"{who} needs a SumoEnv, got {type(u).__name__}")
    if u.sim is None:
        raise RuntimeError(f"{who}: the SUMO simulation is not running (call reset() first)")
    return u


def sumo_scene(env: gym.Env, radius: float = 200.0) -> Scene:
    """Scene provider for :class:`~envs.sumo.env.SumoEnv` (works through wrappers).

    The ego and every vehicle whose centre is within ``radius`` metres of the ego's, with
    their SUMO ids as stable object ids, SUMO's simulation time as ``Scene.time``, ``radius``
    as ``Scene.sight``, and the network's lanes with the ego's own route as ``Scene.lane_map``
    (:mod:`envs.sumo.lanes`, built once per network). With a
    :class:`~envs.sumo.perception.SumoPerception` below it in the chain, the other vehicles are
    the ones it perceived this step (the policy's too) and the sight is its range.

    Raises:
        TypeError: If ``env.unwrapped`` is not a ``SumoEnv``.
        RuntimeError: If its simulation is not running.
    """
    from envs.sumo.perception import find_sumo_perception

    u = _sumo(env, "sumo_scene")
    veh = u.sim.vehicle
    ego_id = u.ego_id
    x, y = veh.getPosition(ego_id)
    ex, ey, eh, evx, evy = vehicle_state(
        x, y, veh.getAngle(ego_id), veh.getSpeed(ego_id), veh.getLength(ego_id)
    )
    ego = Ego(ex, ey, eh, math.hypot(evx, evy), length=veh.getLength(ego_id), width=veh.getWidth(ego_id))
    perception = find_sumo_perception(env)
    seen = u.vehicles() if perception is None else perception.ghosts
    sight = radius if perception is None else perception.visibility.range_m
    cols: dict[str, list[float]] = {k: [] for k in ("x", "y", "heading", "vx", "vy", "length", "width")}
    ids: list[str] = []
    for o in seen:
        x, y, h, vx, vy = vehicle_state(o.front_x, o.front_y, o.angle, o.speed, o.length)
        if perception is None and math.hypot(x - ex, y - ey) > radius:
            continue  # a perception has applied its range already (to the true positions)
        for k, v in zip(cols, (x, y, h, vx, vy, o.length, o.width)):
            cols[k].append(float(v))
        ids.append(o.vid)
    objects = Objects(**cols, ids=tuple(ids)) if ids else Objects.empty()  # type: ignore[arg-type]
    lane = veh.getLaneID(ego_id)
    lanes = u.sim.edge.getLaneNumber(veh.getRoadID(ego_id)) if lane else u.lanes
    limit = u.sim.lane.getMaxSpeed(lane) if lane else u.speed_limit
    width = u.sim.lane.getWidth(lane) if lane else u.lane_width
    road = Road(speed_limit=limit, lanes=lanes, lane_width=width)
    lane_map = network_map(u.sim, str(u.net_path))
    lane_map = lane_map.with_route(ego_route(u.sim, ego_id, lane_map))
    return Scene(ego, road, objects, time=float(u.sim.simulation.getTime()), lane_map=lane_map, sight=sight)


def sumo_actions(env: gym.Env) -> GenericActions:
    """The ``envs.generic.GenericActions`` adapter declaring the env's actions.

    Continuous: the acceleration at index 0, [-1, 1] meaning [-6, 3] m/s^2, no steering; with
    ``lane_action`` the lane-change request at index 1 (left, toward positive lateral, from
    ``LANE_REQUEST``); discrete: the meta-actions with their accelerations and lane-change sides.
    """
    from envs.sumo.env import LANE_REQUEST

    u = env.unwrapped
    if not isinstance(u, SumoEnv):
        raise TypeError(f"sumo_actions needs a SumoEnv, got {type(u).__name__}")
    if u.names is None:
        lane = 1 if u.cfg.lane_action else None
        return GenericActions(
            accel_index=0,
            steer_index=None,
            accel_limits=u.accel_limits,
            dt=u.dt,
            lane_index=lane,
            lane_threshold=LANE_REQUEST,
        )
    accs = {n: u.meta_accelerations[n] for n in u.names.values()}
    return GenericActions(names=dict(u.names), accelerations=accs, lane_change_side=LANE_CHANGE_SIDE, dt=u.dt)


def sumo_glue(
    env: gym.Env, provider: SceneProvider | None, adapter: ActionAdapter | None
) -> tuple[SceneProvider, ActionAdapter]:
    """The scene provider and action adapter of a SUMO env: the given ones, else SUMO's own.

    :func:`envs.factory.make_env` calls it for the ``Sumo*`` ids, so the CRI wrappers never
    fall back to highway-env's defaults on a SUMO env.
    """
    return provider or sumo_scene, adapter or sumo_actions(env)
