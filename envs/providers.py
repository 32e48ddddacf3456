"""Scene providers: anything that turns a gymnasium env into a :class:`shield.Scene`.

A scene provider is any callable ``env -> Scene``. The default, :func:`highway_scene`, reads
highway-env's ground truth from ``env.unwrapped``; other gymnasium driving environments supply
their own callable (see ``tests/test_dropin.py`` for a tiny custom env).

highway-env's y axis points to the right of a car driving along +x. With the project's
convention (lateral = heading + 90 degrees in the atan2 sense) a positive lateral offset is
therefore on the ego's *right* there: sector 2 (bearing +90 degrees) is the right side, sector 6
(-90 degrees) the left, sectors 1 and 3 front-right and rear-right, 7 and 5 front-left and
rear-left, 0 ahead and 4 behind.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from shield.scene import Ego, Objects, Road, Scene

SceneProvider = Callable[[Any], Scene]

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


def highway_scene(env: Any, objects: list | None = None) -> Scene:
    """Read the ego, the other road users and the road from a highway-env environment.

    Reads ``env.unwrapped.vehicle`` (the ego), ``road.vehicles`` without the ego,
    ``road.objects`` that are solid and collidable (obstacles; landmarks such as parking goals
    are left out), the speed limit of the ego's current lane, the number of lanes of its road
    (``road.network.all_side_lanes``) and the lane width at the ego.

    Args:
        env: A highway-env environment, wrapped or not.
        objects: Road objects to use instead of the road's (for example perceived copies);
            None reads the road.

    Returns:
        The scene, in highway-env's world frame (y to the right).

    Raises:
        SceneProviderError: If the env lacks what the provider reads; the message names it.
        shield.SceneError: If a value read is invalid (for example a NaN position).
    """
    u = getattr(env, "unwrapped", env)
    name = type(u).__name__
    ego = getattr(u, "vehicle", None)
    road = getattr(u, "road", None)
    if ego is None or road is None:
        missing = "vehicle (the ego)" if ego is None else "road"
        raise SceneProviderError(
            f"the highway-env scene provider cannot read {name}: env.unwrapped has no "
            f"{missing}. Is it a highway-env env, and was it reset? For other envs pass "
            "scene_provider=<callable env -> Scene>."
        )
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

    if objects is None:
        others = [v for v in road.vehicles if v is not ego]
        others += [o for o in road.objects if getattr(o, "solid", True) and getattr(o, "collidable", True)]
    else:
        others = [o for o in objects if o is not ego and getattr(o, "solid", True)]
    n = len(others)
    if n:
        pos = np.array([o.position for o in others], dtype=float).reshape(n, 2)
        heading = np.array([o.heading for o in others], dtype=float)
        speed = np.array([o.speed for o in others], dtype=float)
        # highway-env's Vehicle.velocity is speed * (cos h, sin h) (no slip); computed here at once
        vx, vy = speed * np.cos(heading), speed * np.sin(heading)
        length = np.array([getattr(o, "LENGTH", 5.0) for o in others], dtype=float)
        width = np.array([getattr(o, "WIDTH", 2.0) for o in others], dtype=float)
        # ids: stable per road user while it exists (a perceived copy carries its original's),
        # so that the shield can follow objects from one control tick to the next
        ids = tuple(id(getattr(o, "_real", o)) for o in others)
        objects = Objects(pos[:, 0], pos[:, 1], heading, vx, vy, length, width, ids)
    else:
        objects = Objects.empty()
    cfg = getattr(u, "config", None) or {}
    frames = getattr(u, "steps", None)
    sim_hz = cfg.get("simulation_frequency") if isinstance(cfg, dict) else None
    time = float(frames) / float(sim_hz) if frames is not None and sim_hz else None
    return Scene(
        ego=Ego(
            x=float(ego.position[0]),
            y=float(ego.position[1]),
            heading=float(ego.heading),
            speed=float(ego.speed),
            length=float(getattr(ego, "LENGTH", 5.0)),
            width=float(getattr(ego, "WIDTH", 2.0)),
        ),
        road=Road(speed_limit=float(speed_limit), lanes=lanes, lane_width=lane_width),
        objects=objects,
        time=time,
    )
