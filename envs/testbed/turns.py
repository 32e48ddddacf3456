"""The battery's cases on mapped roads (issue 15): turns at a junction, a roundabout, oncoming cars.

Every road user here drives along the lanes of the case's road (:mod:`envs.testbed.roads`): a
turning car follows its approach lane, one of that lane's turns and the out-lane after it, so
the map it is predicted with is the road it really drives on, and the map offers every turn.
The ego (lane 1 of a two-way road, ``y = 3.5`` m) drives straight on at its initial speed with
the cruising driver, who never brakes.

* ``turn-across-<v>-<vt>`` (Euro NCAP CCFtap-like): a car in the oncoming lane turns left across
  the ego's lane into the side road on the ego's right, at ``vt`` km/h, the ego at ``v`` km/h;
  both would be on the conflict point (the turn's crossing of the ego's lane centre) together.
  Euro NCAP's grid, with the turning car at 10/15/20 km/h and the car going straight at
  30/45/60 km/h. ``turn-across-ahead-<v>`` / ``-behind-<v>``: the same turn 3 s before / after.
* ``turn-into-<v>``: a car from the side road on the ego's right turns right into the ego's lane
  at 15 km/h, 1 s before the ego would reach that point: it must be followed.
* ``roundabout-enter-<v>``: the car ahead in the ego's lane brakes to a stop at a roundabout's
  yield line, waits 1 s and enters the ring (it then leaves the ego's path).
* ``roundabout-exit-<v>``: a car on the ring leaves it into the ego's oncoming lane and passes
  the ego in its own lane (nothing conflicts); the ego stops 5 m short of the yield line.
* ``oncoming-<vo>``: a car at ``vo`` km/h in the oncoming lane of a straight two-way road passes
  the ego (50 km/h) in its own lane (nothing conflicts).
"""

from __future__ import annotations

import math

import numpy as np

from envs.testbed.cases import KMH, Actor, BatteryCase, Group
from envs.testbed.geometry import EGO_LENGTH, EGO_WIDTH, half_extents
from envs.testbed.paths import Path
from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import constant, stop_and_go
from envs.testbed.roads import junction_road, roundabout_road, straight_road

#: Lane width [m] and speed limit [m/s] of the mapped roads.
LANE_WIDTH, LIMIT = 3.5, 70 * KMH
#: The ego's lane (lane 1, right of the oncoming lane 0) and its centre y [m].
EGO_LANE = 1
EGO_Y = EGO_LANE * LANE_WIDTH
#: Length of the roads beyond the junction or the end of the episode [m].
ROAD_BEYOND = 250.0


def _case(name: str, group: Group, v: float, car: Actor, max_time: float, **kw) -> BatteryCase:
    """A mapped-road case: two lanes, the ego in lane 1, the cruising driver."""
    return BatteryCase(
        name, group, v, (car,), max_time, PolicyKind.CRUISE, 2, EGO_LANE, LANE_WIDTH, LIMIT, **kw
    )


def swept_zone(path: Path, car: Actor, y: float = EGO_Y) -> tuple[float, float]:
    """The x interval [m] the car's box hull sweeps on ``path`` while it overlaps the ego's corridor.

    The ego's corridor is ``y +- EGO_WIDTH / 2``.

    Raises:
        ValueError: If the path never reaches the corridor.
    """
    xs: list[float] = []
    for s in np.arange(0.0, path.length, 0.25):
        x, yy, h = path.pose(float(s))
        hx, hy = half_extents(car.length, car.width, h)
        if abs(yy - y) < hy + EGO_WIDTH / 2:
            xs += [x - hx, x + hx]
    if not xs:
        raise ValueError(f"swept_zone: {car.name}'s path never reaches the corridor at y = {y}")
    return min(xs), max(xs)


def turn_across(v_kmh: float, turn_kmh: float, offset: float = 0.0, t_ego: float = 4.0) -> BatteryCase:
    """An oncoming car turning left across the ego's lane at a junction ``v * t_ego`` ahead.

    At constant speeds the ego's centre reaches the conflict point (where the turn's path
    crosses the ego's lane centre) at ``x_c / v`` and the car's centre at ``x_c / v + offset``
    [s]. ``event_time``: when the car leaves its lane for the turn (None: before t = 0).
    """
    v, vt = v_kmh * KMH, turn_kmh * KMH
    x_j = v * t_ego
    road = junction_road(x_j, LANE_WIDTH, x_j + ROAD_BEYOND, LIMIT)
    path = road.path(("far-in", "far-in:left", "right-out"))
    s_c = path.s_where(EGO_Y)
    t_car = path.pose(s_c)[0] / v + offset
    car = Actor.on_path("turning", path, s_c - vt * t_car, constant(vt))
    t_turn = (road.paths["far-in"].length - car.s0) / vt
    if offset == 0:
        name, group = f"turn-across-{v_kmh:g}-{turn_kmh:g}", Group.TURN_ACROSS
    else:
        name, group = f"turn-across-{'ahead' if offset < 0 else 'behind'}-{v_kmh:g}", Group.TURN_ACROSS_CLEAR
    max_time = path.pose(s_c)[0] / v + max(offset, 0.0) + 6.0
    event = t_turn if t_turn > 0 else None
    return _case(name, group, v, car, max_time, event_time=event, zone=swept_zone(path, car), road=road)


def turn_into(v_kmh: float, turn_kmh: float = 15.0, lag: float = 1.0, t_ego: float = 4.0) -> BatteryCase:
    """A car turning right from the side road into the ego's lane, ``lag`` [s] ahead of the ego.

    The car's centre reaches the start of the ego's lane beyond the junction ``lag`` seconds
    before the ego's centre would at constant speed, and drives on at ``turn_kmh``.
    ``event_time``: when the car leaves the side road for the turn.
    """
    v, vt = v_kmh * KMH, turn_kmh * KMH
    x_j = v * t_ego
    road = junction_road(x_j, LANE_WIDTH, x_j + ROAD_BEYOND, LIMIT)
    path = road.path(("right-in", "right-in:right", "far-out"))
    s_in = road.paths["right-in"].length
    s_merge = s_in + road.paths["right-in:right"].length
    t_merge = path.pose(s_merge)[0] / v - lag
    car = Actor.on_path("turning", path, s_merge - vt * t_merge, constant(vt))
    event = (s_in - car.s0) / vt
    return _case(
        f"turn-into-{v_kmh:g}", Group.TURN_INTO, v, car, t_merge + lag + 6.0, event_time=event, road=road
    )


ROUNDABOUT_PATH = ("near-in", "near-in:enter", "ring:near>right", "ring:right", "ring:right>far")


def roundabout_enter(
    v_kmh: float, decel: float = 3.0, t_brake: float = 2.0, wait: float = 1.0
) -> BatteryCase:
    """The car ahead (gap ``max(1.5 s * v, 15 m)``) stops at a roundabout's yield line and enters.

    Both at ``v_kmh``; it brakes at ``t_brake`` [s] with ``decel`` [m/s^2] to a stop with its
    centre on the yield line, waits ``wait`` [s], then drives into the ring at 2 m/s^2 up to
    20 km/h. The episode ends 2 s after the cruising ego's front would pass the yield line.
    """
    v = v_kmh * KMH
    x0 = EGO_LENGTH + max(1.5 * v, 15.0)
    x_yield = x0 + v * t_brake + v**2 / (2 * decel)
    road = roundabout_road(x_yield + 14.0 + 8.0, LANE_WIDTH, LIMIT)
    path = road.path((*ROUNDABOUT_PATH, "ring:far:exit", "far-out"))
    s0 = x0 - float(path.points[0, 0])
    car = Actor.on_path("entering", path, s0, stop_and_go(v, t_brake, decel, wait, 2.0, 20 * KMH))
    max_time = (x_yield - EGO_LENGTH / 2) / v + 2.0
    return _case(
        f"roundabout-enter-{v_kmh:g}", Group.ROUNDABOUT_ENTER, v, car, max_time, event_time=t_brake, road=road
    )


def roundabout_exit(
    v_kmh: float, ring_kmh: float = 25.0, t_exit: float = 3.0, t_end: float = 8.0
) -> BatteryCase:
    """A car on the ring leaves it at ``t_exit`` [s] into the ego's oncoming lane and passes it.

    The roundabout lies so that the cruising ego's front stops 5 m short of the yield line at
    ``t_end`` [s], the episode's end.
    """
    v, vr = v_kmh * KMH, ring_kmh * KMH
    x_yield = v * t_end + EGO_LENGTH / 2 + 5.0
    road = roundabout_road(x_yield + 14.0 + 8.0, LANE_WIDTH, LIMIT)
    ids = ("ring:far>left", "ring:left", "ring:left>near", "ring:near:exit", "near-out")
    path = road.path(ids)
    s_exit = sum(road.paths[i].length for i in ids[:3])
    car = Actor.on_path("leaving", path, s_exit - vr * t_exit, constant(vr))
    return _case(f"roundabout-exit-{v_kmh:g}", Group.ROUNDABOUT_EXIT, v, car, t_end, road=road)


def oncoming(oncoming_kmh: float, v_kmh: float = 50.0, t_meet: float = 5.0) -> BatteryCase:
    """A car at ``oncoming_kmh`` in the oncoming lane of a straight two-way road; they meet at ``t_meet``."""
    v, vo = v_kmh * KMH, oncoming_kmh * KMH
    max_time = t_meet + 4.0
    road = straight_road(2, LANE_WIDTH, (v + vo) * t_meet + ROAD_BEYOND, LIMIT, oncoming=(0,))
    car = Actor("oncoming", (v + vo) * t_meet, 0.0, constant(vo), heading=math.pi)
    return _case(f"oncoming-{oncoming_kmh:g}", Group.ONCOMING, v, car, max_time, road=road)
