"""highway-env's scene provider: :func:`highway_scene` turns the env into a :class:`shield.Scene`.

A scene provider (:class:`shield.filter.contracts.SceneProvider`) is any callable
``env -> Scene``. This one reads highway-env's ground truth from ``env.unwrapped``; other
gymnasium driving environments supply their own callable (``OneLane`` in
``tests/test_wrappers.py`` is a tiny custom env with one).

highway-env's y axis points to the right of a car driving along +x. With the project's
convention (lateral = heading + 90 degrees in the atan2 sense) a positive lateral offset is
therefore on the ego's *right* there: sector 2 (bearing +90 degrees) is the right side, sector 6
(-90 degrees) the left, sectors 1 and 3 front-right and rear-right, 7 and 5 front-left and
rear-left, 0 ahead and 4 behind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from envs.highway.lanes import ego_route, network_map
from envs.highway.patches import track_id
from shield.cri.params import CRIParams
from shield.cri.risk import d_rss
from shield.cri.scene import Ego, Objects, Road, Scene

#: Sector names for eight sectors in highway-env, where positive bearings are on the right.
HIGHWAY_SECTOR_NAMES = (
    "front",
    "front-right",
    "right",
    "rear-right",
    "rear",
    "rear-left",
    "left",
    "front-left",
)


class SceneProviderError(TypeError):
    """The provider cannot read a scene from this env."""


#: highway-env's speed cap (``Vehicle.MAX_SPEED``) [m/s]: no road user there moves faster.
HIGHWAY_MAX_SPEED = 40.0


def envelope_reach(
    params: CRIParams | None = None,
    max_speed: float = HIGHWAY_MAX_SPEED,
    lane_width: float = 4.0,
    body_length: float = 5.0,
    body_width: float = 2.0,
) -> float:
    """Largest centre-to-centre distance [m] at which an object can be in the CRI's envelope.

    The envelope (``shield.cri.assess``) keeps an object while its bumper-to-bumper gap along the
    ego heading is at most max(d_rss, min_reach), and d_rss is largest for a rear vehicle at
    ``max_speed`` behind a stopped one: d_rss(max_speed, 0). Across the heading it keeps the
    object within ``lane_width * lateral_lanes`` of the ego's centre or, with the crossing
    envelope, while the crossing object's side gap is at most its own stopping distance
    d_rss(max_speed, 0). To the gaps come the half-extents of two bodies of ``body_length`` x
    ``body_width`` (at any relative heading at most (hypot(length, width) + length or width) / 2),
    and since a crossing object can be at both reaches at once, the radius is their hypot.

    Args:
        params: The CRI parameters (default: ``CRIParams()``).
        max_speed: Fastest speed of any road user, the ego included [m/s].
        lane_width: Lane width [m].
        body_length: Longest body [m].
        body_width: Widest body [m].

    Returns:
        The radius [m]: with the defaults (40 m/s, 5 m x 2 m bodies) 339.6 m.
    """
    p = params or CRIParams()
    stop = max(float(d_rss(max_speed, 0.0, p.t_reaction, p.a_max, p.a_min)), p.min_reach)
    diag = math.hypot(body_length, body_width)
    lon = stop + 0.5 * (diag + body_length)
    lat = max(lane_width * p.lateral_lanes, stop + 0.5 * (diag + body_width) if p.crossing_envelope else 0.0)
    return math.hypot(lon, lat)


#: Default radius of :func:`highway_scene`'s spatial cut [m]: :func:`envelope_reach` of the default
#: CRI parameters at highway-env's speed cap, so no object the default envelope can hold is cut.
DEFAULT_REACH_M = math.ceil(envelope_reach())


def highway_scene(
    env: Any,
    objects: list | None = None,
    reach_m: float | None = DEFAULT_REACH_M,
    sight: float | None = None,
    with_map: bool = True,
) -> Scene:
    """Read the ego, the other road users and the road from a highway-env environment.

    Reads ``env.unwrapped.vehicle`` (the ego), ``road.vehicles`` without the ego,
    ``road.objects`` that are solid and collidable (obstacles; landmarks such as parking goals
    are left out), the speed limit of the ego's current lane, the number of lanes of its road
    (``road.network.all_side_lanes``) and the lane width at the ego; with ``with_map`` the road
    network as a :class:`~shield.cri.lanes.LaneMap` (built once per network,
    :mod:`envs.highway.lanes`) with the ego's own planned route.

    Only road users whose centre is within ``reach_m`` of the ego's enter the scene (a spatial
    cut: one array of positions, then the other attributes of the users kept). The default,
    :data:`DEFAULT_REACH_M` (340 m), is :func:`envelope_reach` of the default CRI parameters at
    highway-env's speed cap: nothing the default envelope can hold is left out, while a long
    road is not read whole at every tick (highway-v0 starts its 50 vehicles over 1.1 km ahead of
    the ego; about 15 of them are within 340 m).
    With other CRI parameters pass ``reach_m=envelope_reach(params)``; None reads every user.

    Args:
        env: A highway-env environment, wrapped or not.
        objects: Road objects to use instead of the road's (for example perceived copies);
            None reads the road.
        reach_m: Radius of the cut around the ego's centre [m], > 0; None for no cut.
        sight: The perception range [m] to declare in the scene (``Scene.sight``), or None.
        with_map: Whether the scene carries the lane map and the ego's route.

    Returns:
        The scene, in highway-env's world frame (y to the right).

    Raises:
        SceneProviderError: If the env lacks what the provider reads; the message names it.
        shield.SceneError: If a value read is invalid (for example a NaN position).
        ValueError: If ``reach_m`` is not a positive number or None.
    """
    _check_reach(reach_m)
    u = getattr(env, "unwrapped", env)
    ego, road = _ego_and_road(u)
    speed_limit, lanes, lane_width = _ego_lane(u, ego, road)
    near = _objects_near(_road_users(road, ego, objects), ego.position, reach_m)
    time = _scene_time(u)
    lane_map = None
    if with_map:
        lane_map = network_map(road.network)
        lane_map = lane_map.with_route(ego_route(ego, lane_map))
    return Scene(
        ego=_ego(ego),
        road=Road(speed_limit=speed_limit, lanes=lanes, lane_width=lane_width),
        objects=near,
        time=time,
        lane_map=lane_map,
        sight=sight,
    )


def _check_reach(reach_m: float | None) -> None:
    """Raise ValueError unless ``reach_m`` is a number > 0 or None."""
    if reach_m is not None and (
        isinstance(reach_m, bool) or not isinstance(reach_m, int | float) or not reach_m > 0
    ):
        raise ValueError(f"highway_scene: reach_m must be a number > 0 [m] or None, got {reach_m!r}")


def _ego_and_road(u: Any) -> tuple[Any, Any]:
    """The ego vehicle and the road of the unwrapped env; SceneProviderError naming what is missing."""
    ego = getattr(u, "vehicle", None)
    road = getattr(u, "road", None)
    if ego is None or road is None:
        missing = "vehicle (the ego)" if ego is None else "road"
        raise SceneProviderError(
            f"the highway-env scene provider cannot read {type(u).__name__}: env.unwrapped has no "
            f"{missing}. Is it a highway-env env, and was it reset? For other envs pass "
            "scene_provider=<callable env -> Scene>."
        )
    return ego, road


def _ego_lane(u: Any, ego: Any, road: Any) -> tuple[float, int, float]:
    """The ego lane's speed limit [m/s], its road's lane count and the lane width at the ego [m]."""
    name = type(u).__name__
    try:
        network = road.network
        lane_index = ego.lane_index
        lane = network.get_lane(lane_index)
        lanes = len(network.all_side_lanes(lane_index))
        s_lon, _ = lane.local_coordinates(ego.position)
        lane_width = float(lane.width_at(s_lon))
        speed_limit = lane.speed_limit
    except AttributeError as exc:
        raise SceneProviderError(
            f"the highway-env scene provider cannot read the road of {name}: {exc}"
        ) from None
    if speed_limit is None:
        raise SceneProviderError(f"{name}: the ego's lane {lane_index} has no speed_limit")
    return float(speed_limit), lanes, lane_width


def _road_users(road: Any, ego: Any, objects: list | None) -> list:
    """The other vehicles and the solid, collidable road objects (or the solid ones of ``objects``)."""
    if objects is None:
        others = [v for v in road.vehicles if v is not ego]
        others += [o for o in road.objects if getattr(o, "solid", True) and getattr(o, "collidable", True)]
        return others
    return [o for o in objects if o is not ego and getattr(o, "solid", True)]


def _scene_time(u: Any) -> float | None:
    """Simulated time [s]: frames stepped over the simulation frequency; None where either is unknown."""
    cfg = getattr(u, "config", None) or {}
    frames = getattr(u, "steps", None)
    sim_hz = cfg.get("simulation_frequency") if isinstance(cfg, dict) else None
    return float(frames) / float(sim_hz) if frames is not None and sim_hz else None


def _ego(ego: Any) -> Ego:
    """The ego's state and body (highway-env's 5 m x 2 m where the vehicle declares none)."""
    return Ego(
        x=float(ego.position[0]),
        y=float(ego.position[1]),
        heading=float(ego.heading),
        speed=float(ego.speed),
        length=float(getattr(ego, "LENGTH", 5.0)),
        width=float(getattr(ego, "WIDTH", 2.0)),
    )


def _objects_near(others: list, centre: Any, reach_m: float | None) -> Objects:
    """Objects of the road users within ``reach_m`` of ``centre`` (all of them for None)."""
    if not others:
        return Objects.empty()
    # the one array read from every road user (highway-env positions are (2,) arrays)
    pos = np.concatenate([o.position for o in others], dtype=float).reshape(len(others), 2)
    if reach_m is not None:
        d = pos - centre
        d *= d
        inside = d[:, 0] + d[:, 1] <= reach_m * reach_m
        if not inside.all():
            keep = inside.nonzero()[0]
            if not keep.size:
                return Objects.empty()
            others, pos = [others[i] for i in keep], pos[keep]
    rest = np.array(
        [(o.heading, o.speed, getattr(o, "LENGTH", 5.0), getattr(o, "WIDTH", 2.0)) for o in others],
        dtype=float,
    ).reshape(len(others), 4)
    heading, speed = rest[:, 0], rest[:, 1]
    state = np.empty((7, len(others)))  # the rows of shield.cri.scene.OBJECT_FIELDS
    state[0], state[1], state[2] = pos[:, 0], pos[:, 1], heading
    # highway-env's Vehicle.velocity is speed * (cos h, sin h) (no slip); computed here at once
    np.multiply(speed, np.cos(heading), out=state[3])
    np.multiply(speed, np.sin(heading), out=state[4])
    state[5], state[6] = rest[:, 2], rest[:, 3]
    ids = tuple([track_id(getattr(o, "_real", o)) for o in others])
    return Objects.from_state(state, ids)


def highway_collision(env: Any, info: Mapping[str, Any]) -> bool:
    """Whether the env step just taken ended in a collision: highway-env's ``vehicle.crashed``.

    For an env without highway-env's ego (``env.unwrapped.vehicle``), ``info["crashed"]`` (False
    when absent), the convention of any env.
    """
    crashed = getattr(getattr(env.unwrapped, "vehicle", None), "crashed", None)
    if isinstance(crashed, bool | np.bool_):
        return bool(crashed)
    return bool(info.get("crashed", False))
