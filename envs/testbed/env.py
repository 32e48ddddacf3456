"""The testbed env: a straight road, a point-mass ego, scripted road users.

Frame (highway-env's convention, as in :mod:`shield.cri.scene`):

* x along the road [m], the ego drives toward +x; y across the road [m], **positive to the
  ego's right**. Headings [rad] are measured in the atan2 sense of this frame, so a car with
  heading +pi/2 moves toward +y, i.e. from the ego's left to its right.
* Lane ``i`` has its centre at ``y = i * lane_width``; lane 0 is the leftmost. The ego starts
  at ``x = 0`` on the centre of its lane.

Ego: a point mass with a 5 m x 2 m box. Longitudinal kinematics only (``dv/dt = a``, the speed
never below 0 nor above ``v_max``); with ``Discrete(5)`` actions LANE_LEFT / LANE_RIGHT move
it to the neighbour lane at a constant lateral speed (``lane_width / lane_change_time``).
The action sets are described in :mod:`envs.testbed.actions`.

One env step is one control tick of ``dt`` seconds (0.1 s = 10 Hz, 0.5 s = 2 Hz); inside it the
ego and the road users are integrated in sub-steps of at most ``substep`` seconds (exact
constant-acceleration motion; the road users follow closed-form profiles), and the boxes are
checked for overlap after every sub-step, so a collision between two control ticks is caught.

A collision (overlap of the oriented boxes) terminates the episode with ``info["crashed"] =
True``; the episode is truncated at the case's ``max_time``.

Observation (``Box`` float32, 4 values): ego speed [m/s], ego y [m], bumper gap to the
nearest object ahead in the ego's corridor [m] (``sensor_range`` if none), and its closing
speed (ego speed minus its x velocity) [m/s]. Reward: speed progress, the distance travelled in
the step over ``speed_limit * dt`` (0 when stopped, 1 at the speed limit), and -1 on a crash.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.generic import DEFAULT_ACCELERATIONS
from envs.testbed.actions import DISCRETE_NAMES, LANE_CHANGE_SIDE, ActionSet
from envs.testbed.cases import BatteryCase
from envs.testbed.catalogue import CASES
from envs.testbed.geometry import EGO_LENGTH, EGO_WIDTH, box_distance, boxes_overlap, half_extents
from envs.testbed.roads import TestbedRoad
from shield import Ego, Objects, Road, Scene
from shield.cri.checks import finite_number, is_finite_number
from shield.cri.lanes import LaneMap


def _accel_limits(limits: Any) -> tuple[float, float]:
    """``limits`` as (negative, positive) floats [m/s^2], or a ValueError naming the field."""
    message = f"TestbedEnv.accel_limits must be (negative, positive), got {limits!r}"
    try:
        lo, hi = limits
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if not (is_finite_number(lo) and is_finite_number(hi) and lo < 0 < hi):
        raise ValueError(message)
    return float(lo), float(hi)


def _case(scenario: BatteryCase | str | None) -> BatteryCase:
    """The battery case: given, looked up by name, or ``CCRs-50`` for None."""
    if scenario is None:
        return CASES["CCRs-50"]
    if isinstance(scenario, BatteryCase):
        return scenario
    if isinstance(scenario, str) and scenario in CASES:
        return CASES[scenario]
    raise ValueError(f"TestbedEnv.scenario: unknown scenario {scenario!r}; known: {sorted(CASES)}")


class TestbedEnv(gym.Env):
    """Straight multi-lane road, point-mass ego, scripted road users (see the module docstring).

    Args:
        scenario: A :class:`~envs.testbed.cases.BatteryCase`, a name from
            :data:`~envs.testbed.catalogue.CASES`, or None (``CCRs-50``).
        dt: Control period [s] (one env step), > 0.
        action_set: ``"continuous"``, ``"discrete"`` or ``"discrete5"``.
        substep: Longest integration sub-step [s], > 0 (the step is split evenly).
        accel_limits: Continuous: acceleration at u = -1 and at u = +1 [m/s^2].
        meta_accelerations: Discrete: name -> acceleration [m/s^2] (default
            ``envs.generic.DEFAULT_ACCELERATIONS``, what the adapter assumes).
        lane_change_time: Duration of a lane change [s], > 0.
        sensor_range: Objects whose centre is farther than this [m] are not in the scene.
        clear_distance: The road ahead counts as clear when no object is in, or moving into,
            the ego's corridor within this distance ahead of its front bumper [m].
        v_max: Highest ego speed [m/s].
        jitter: Start positions of the road users are shifted along their paths by
            U(-jitter, jitter) [m] drawn from the reset seed (0: deterministic scenarios).
        missed_ticks: Control ticks (0 at reset, k after k steps) at which the scene
            (:meth:`scene`, ``testbed_scene``) holds no objects: missed detections, for
            the shield's object permanence. The observation and the physics are unaffected.
    """

    __test__ = False  # not a pytest test class despite its name
    metadata = {"render_modes": []}

    observation_space: spaces.Box

    def __init__(
        self,
        scenario: BatteryCase | str | None = None,
        dt: float = 0.1,
        action_set: ActionSet | str = ActionSet.CONTINUOUS,
        substep: float = 0.02,
        accel_limits: tuple[float, float] = (-9.0, 3.0),
        meta_accelerations: Mapping[str, float] | None = None,
        lane_change_time: float = 2.0,
        sensor_range: float = 150.0,
        clear_distance: float = 20.0,
        v_max: float = 50.0,
        jitter: float = 0.0,
        missed_ticks: Sequence[int] = (),
    ) -> None:
        self.scenario = _case(scenario)
        try:
            self.action_set = ActionSet(action_set)
        except ValueError:
            raise ValueError(
                f"action_set must be one of {[a.value for a in ActionSet]}, got {action_set!r}"
            ) from None
        positive = {
            "dt": dt,
            "substep": substep,
            "lane_change_time": lane_change_time,
            "sensor_range": sensor_range,
            "clear_distance": clear_distance,
            "v_max": v_max,
        }
        for name, v in positive.items():
            finite_number(f"TestbedEnv.{name}", v, low=0.0, low_open=True)
        finite_number("TestbedEnv.jitter", jitter, low=0.0)
        self.dt, self.accel_limits = float(dt), _accel_limits(accel_limits)
        self.n_sub = max(1, math.ceil(self.dt / float(substep) - 1e-9))
        self.h = self.dt / self.n_sub
        self.meta_accelerations = dict(
            DEFAULT_ACCELERATIONS if meta_accelerations is None else meta_accelerations
        )
        self.lane_change_time, self.sensor_range = float(lane_change_time), float(sensor_range)
        self.clear_distance, self.v_max, self.jitter = float(clear_distance), float(v_max), float(jitter)
        if any(isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0 for k in missed_ticks):
            raise ValueError(f"TestbedEnv.missed_ticks must be integers >= 0, got {missed_ticks!r}")
        self.missed_ticks = frozenset(int(k) for k in missed_ticks)
        self._make_spaces()
        self._road_of: BatteryCase | None = None  # the case self.road was built for
        self.road: TestbedRoad
        self._maps: dict[tuple[str, ...], LaneMap] = {}
        self._reset_state(np.zeros(len(self.scenario.actors)))

    def _make_spaces(self) -> None:
        """The action space of the action set and the observation space of the road."""
        if self.action_set is ActionSet.CONTINUOUS:
            self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
            self.names: dict[int, str] | None = None
        else:
            self.names = dict(DISCRETE_NAMES[self.action_set])
            missing = [n for n in self.names.values() if n not in self.meta_accelerations]
            if missing:
                raise ValueError(f"TestbedEnv.meta_accelerations has no value for {missing}")
            self.action_space = spaces.Discrete(len(self.names))
        sc = self.scenario
        self.observation_space = spaces.Box(
            low=np.array([0.0, -sc.lane_width, 0.0, -100.0], np.float32),
            high=np.array([self.v_max, sc.lanes * sc.lane_width, self.sensor_range, 100.0], np.float32),
            dtype=np.float32,
        )

    # -- state ----------------------------------------------------------------------------------
    def _reset_state(self, shifts: np.ndarray) -> None:
        sc = self.scenario
        self.t, self.tick = 0.0, 0
        self.x, self.v = 0.0, float(sc.ego_speed)
        self.y = self.y_target = sc.ego_y
        self.vy = 0.0
        self.lane = sc.ego_lane
        self.shifts = shifts
        self.crashed = False
        if self._road_of is not sc:
            self.road, self._maps, self._road_of = sc.the_road(), {}, sc

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start the case (``options={"scenario": ...}`` switches to another with the same spaces)."""
        super().reset(seed=seed)
        if options and "scenario" in options:
            new = _case(options["scenario"])
            if (new.lanes, new.lane_width) != (self.scenario.lanes, self.scenario.lane_width):
                raise ValueError(
                    f"options['scenario']: {new.name} has another road ({new.lanes} lanes of "
                    f"{new.lane_width} m) and so another observation space; make a new env"
                )
            self.scenario = new
        n = len(self.scenario.actors)
        shifts = self.np_random.uniform(-self.jitter, self.jitter, n) if self.jitter > 0 else np.zeros(n)
        self._reset_state(shifts)
        return self._obs(), self._info()

    def actor_states(self, t: float | None = None) -> list[tuple[float, float, float, float, float]]:
        """(x, y, heading, vx, vy) of every road user at time ``t`` (default: now)."""
        t = self.t if t is None else t
        return [a.state(t, float(s)) for a, s in zip(self.scenario.actors, self.shifts)]

    def actor_poses(self, t: float | None = None) -> list[tuple[float, float, float, float]]:
        """(x, y, vx, vy) of every road user at time ``t`` (default: now)."""
        return [(x, y, vx, vy) for x, y, _, vx, vy in self.actor_states(t)]

    @property
    def ego_heading(self) -> float:
        """The ego's heading [rad] (0 except during a lane change)."""
        return math.atan2(self.vy, self.v) if self.vy != 0 else 0.0

    def ego_box(self) -> tuple[float, float, float, float, float]:
        """(x, y, heading, length, width) of the ego."""
        return (self.x, self.y, self.ego_heading, EGO_LENGTH, EGO_WIDTH)

    def _boxes(self, t: float | None = None):
        return [
            ((x, y, h, a.length, a.width), (vx, vy))
            for a, (x, y, h, vx, vy) in zip(self.scenario.actors, self.actor_states(t))
        ]

    # -- measurements -----------------------------------------------------------------------------
    def ahead(self) -> tuple[float, float]:
        """Bumper gap [m] and closing speed [m/s] to the nearest object ahead in the ego's corridor.

        The corridor is the ego's lateral extent; an object is in it when its axis-aligned hull
        overlaps it laterally. Returns ``(sensor_range, 0)`` when there is none.
        """
        best, closing = self.sensor_range, 0.0
        front = self.x + EGO_LENGTH / 2
        for (x, y, h, ln, w), (vx, _) in self._boxes():
            hx, hy = half_extents(ln, w, h)
            if abs(y - self.y) >= hy + EGO_WIDTH / 2 or x + hx <= self.x - EGO_LENGTH / 2:
                continue
            gap = max(x - hx - front, 0.0)
            if gap < best:
                best, closing = gap, self.v - vx
        return best, closing

    def blocked_ahead(self) -> bool:
        """Whether an object is in, or moving into, the ego's corridor within ``clear_distance`` ahead."""
        front = self.x + EGO_LENGTH / 2
        for (x, y, h, ln, w), (_, vy) in self._boxes():
            hx, hy = half_extents(ln, w, h)
            if x + hx <= self.x - EGO_LENGTH / 2 or x - hx > front + self.clear_distance:
                continue
            in_corridor = abs(y - self.y) < hy + EGO_WIDTH / 2
            entering = abs(vy) > 0.1 and (self.y - y) * vy > 0
            if in_corridor or entering:
                return True
        return False

    def min_distance(self) -> float:
        """Distance [m] from the ego's box to the nearest road user's (inf without any)."""
        ego = self.ego_box()
        return min((box_distance(ego, b) for b, _ in self._boxes()), default=math.inf)

    def lane_map(self) -> LaneMap:
        """The road's map with the ego's route from where it is now (:mod:`envs.testbed.roads`).

        The route follows the env lane the ego is in, or is moving to during a lane change.
        """
        route = self.road.route_from(self.lane, self.x)
        m = self._maps.get(route)
        if m is None:
            m = self._maps[route] = self.road.lane_map.with_route(route)
        return m

    def scene(self) -> Scene:
        """The scene the shield sees now: ego, road, objects within ``sensor_range``, time, map.

        At a tick in ``missed_ticks`` the scene holds no objects. The scene carries the road's
        lane map with the ego's route (:meth:`lane_map`) and ``sensor_range`` as its sight.
        """
        sc = self.scenario
        rows = [
            (a.name, x, y, h, vx, vy, a.length, a.width)
            for a, (x, y, h, vx, vy) in zip(sc.actors, self.actor_states())
            if math.hypot(x - self.x, y - self.y) <= self.sensor_range and self.tick not in self.missed_ticks
        ]
        cols = list(zip(*rows)) if rows else [()] * 8
        x, y, heading, vx, vy, length, width = (np.array(c, dtype=float) for c in cols[1:])
        objects = (
            Objects(x, y, heading, vx, vy, length, width, ids=tuple(cols[0])) if rows else Objects.empty()
        )
        ego = Ego(self.x, self.y, self.ego_heading, math.hypot(self.v, self.vy), EGO_LENGTH, EGO_WIDTH)
        road = Road(sc.speed_limit, sc.lanes, sc.lane_width)
        return Scene(ego, road, objects, time=self.t, lane_map=self.lane_map(), sight=self.sensor_range)

    # -- dynamics ---------------------------------------------------------------------------------
    def acceleration(self, action: Any) -> tuple[float, str | None]:
        """The acceleration [m/s^2] an action commands, and its meta-action name (discrete).

        Raises:
            ValueError: For an action outside the action space (continuous actions are clipped
                into [-1, 1]; a non-finite or mis-shaped one is an error).
        """
        if self.names is None:
            u = np.asarray(action, dtype=float).reshape(-1)
            if u.shape != (1,) or not np.isfinite(u).all():
                raise ValueError(f"action must be one finite number in [-1, 1], got {action!r}")
            u0 = float(np.clip(u[0], -1.0, 1.0))
            lo, hi = self.accel_limits
            return (u0 * hi if u0 >= 0 else -u0 * lo), None
        try:
            i = int(np.asarray(action).item())
        except (TypeError, ValueError):
            i = None
        if i is None or i not in self.names or float(np.asarray(action).item()) != i:
            raise ValueError(f"action must be one of {sorted(self.names)}, got {action!r}")
        name = self.names[i]
        return float(self.meta_accelerations[name]), name

    def _start_lane_change(self, name: str | None) -> None:
        if name not in LANE_CHANGE_SIDE or self.y != self.y_target:
            return
        lane = self.lane + LANE_CHANGE_SIDE[name]
        if 0 <= lane < self.scenario.lanes:
            self.lane, self.y_target = lane, lane * self.scenario.lane_width
            self.vy = math.copysign(self.scenario.lane_width / self.lane_change_time, self.y_target - self.y)

    def _advance(self, a: float, h: float) -> None:
        v1 = self.v + a * h
        if v1 < 0:  # stops within the sub-step
            self.x += self.v**2 / (-2 * a)
            v1 = 0.0
        elif v1 > self.v_max:  # reaches v_max within the sub-step
            tau = (self.v_max - self.v) / a
            self.x += self.v * tau + 0.5 * a * tau**2 + self.v_max * (h - tau)
            v1 = self.v_max
        else:
            self.x += self.v * h + 0.5 * a * h**2
        self.v = v1
        if self.vy != 0:
            y1 = self.y + self.vy * h
            if (y1 - self.y_target) * self.vy >= 0:
                y1, self.vy = self.y_target, 0.0
            self.y = y1
        self.t += h

    def step(self, action):
        """One control tick: apply the action for ``dt``, sub-stepped, stop at a collision."""
        if self.crashed:
            raise RuntimeError("TestbedEnv.step after a crash: call reset()")
        a, name = self.acceleration(action)
        self._start_lane_change(name)
        x0, min_gap = self.x, math.inf
        impact = None
        for _ in range(self.n_sub):
            self._advance(a, self.h)
            ego = self.ego_box()
            for box, (vx, vy) in self._boxes():
                if boxes_overlap(ego, box):
                    self.crashed = True
                    impact = (self.v, math.hypot(self.v - vx, self.vy - vy))
                min_gap = min(min_gap, box_distance(ego, box))
            if self.crashed:
                break
        self.tick += 1
        progress = (self.x - x0) / (self.scenario.speed_limit * self.dt)
        reward = -1.0 if self.crashed else float(progress)
        truncated = not self.crashed and self.t >= self.scenario.max_time - 1e-9
        info = self._info()
        info["min_gap"] = 0.0 if self.crashed else min_gap
        if impact is not None:
            info["impact_speed"], info["impact_relative_speed"] = impact
        return self._obs(), reward, self.crashed, truncated, info

    def _obs(self) -> np.ndarray:
        gap, closing = self.ahead()
        obs = np.array([self.v, self.y, gap, closing], dtype=np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self) -> dict[str, Any]:
        gap, closing = self.ahead()
        return {
            "crashed": self.crashed,
            "time": self.t,
            "speed": self.v,
            "ego_x": self.x,
            "ego_y": self.y,
            "gap_ahead": gap,
            "closing_speed": closing,
            "blocked_ahead": self.blocked_ahead(),
        }
