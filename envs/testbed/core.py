"""A small driving testbed for the control-rate shield: straight road, point-mass ego, scripted road users.

The battery in ``tests/test_battery.py``, ``tests/test_crossing.py`` and ``scripts/battery.py``
tests the shield the way the field tests a safety layer (after Euro NCAP's AEB car-to-car rear
protocol, plus stop-and-go, no-threat passes and crossings), on an env the project writes
itself, so every number can be checked against hand-computed kinematics.

Frame (highway-env's convention, as in :mod:`shield.cri.scene`):

* x along the road [m], the ego drives toward +x; y across the road [m], **positive to the
  ego's right**. Headings [rad] are measured in the atan2 sense of this frame, so a car with
  heading +pi/2 moves toward +y, i.e. from the ego's left to its right.
* Lane ``i`` has its centre at ``y = i * lane_width``; lane 0 is the leftmost. The ego starts
  at ``x = 0`` on the centre of its lane.

Ego: a point mass with a 5 m x 2 m box. Longitudinal kinematics only (``dv/dt = a``, the speed
never below 0 nor above ``v_max``); with ``Discrete(5)`` actions LANE_LEFT / LANE_RIGHT move
it to the neighbour lane at a constant lateral speed (``lane_width / lane_change_time``).

Actions (``action_set``):

* ``"continuous"``: ``Box(-1, 1, (1,), float32)``, a normalised acceleration ``u``:
  ``u * accel_limits[1]`` for ``u >= 0`` and ``u * -accel_limits[0]`` for ``u < 0``
  (``accel_limits = (-9, 3)`` [m/s^2]: -9 at -1, +3 at +1), held for one control period.
* ``"discrete"``: ``Discrete(3)``, ``{0: IDLE, 1: FASTER, 2: SLOWER}``, each a constant
  acceleration for one control period (``{IDLE: 0, FASTER: +2, SLOWER: -4}`` [m/s^2]).
* ``"discrete5"``: ``Discrete(5)`` in highway-env's order ``{0: LANE_LEFT, 1: IDLE, 2: FASTER,
  3: SLOWER, 4: LANE_RIGHT}``; lane changes have acceleration 0.

One env step is one control tick of ``dt`` seconds (0.1 s = 10 Hz, 0.5 s = 2 Hz); inside it the
ego and the road users are integrated in sub-steps of at most ``substep`` seconds (exact
constant-acceleration motion; the road users follow closed-form profiles), and the boxes are
checked for overlap after every sub-step, so a collision between two control ticks is caught.

A collision (overlap of the oriented boxes) terminates the episode with ``info["crashed"] =
True``; the episode is truncated at the scenario's ``max_time``.

Observation (``Box`` float32, 4 values): ego speed [m/s], ego y [m], bumper gap to the
nearest object ahead in the ego's corridor [m] (``sensor_range`` if none), and its closing
speed (ego speed minus its x velocity) [m/s]. Reward: speed progress, the distance travelled in
the step over ``speed_limit * dt`` (0 when stopped, 1 at the speed limit), and -1 on a crash.

Road users follow scripted :class:`SpeedProfile` s along a fixed heading: constant speed,
parked, braking at ``t_brake`` with deceleration ``d`` to a stop, stop-and-go, and crossing
(moving along y across the ego's lane, timed to reach it at a given time).

:func:`testbed_scene` is the scene provider (``Scene(..., time=t)``, objects with stable ids),
:func:`testbed_actions` the action adapter, :func:`battery_scenarios` the scenario list,
:func:`run_episode` one measured episode (with or without a shield).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shield import Ego, Objects, Road, Scene

KMH = 1.0 / 3.6  # [m/s] per [km/h]
EGO_LENGTH, EGO_WIDTH = 5.0, 2.0  # [m]
STOPPED = 0.1  # [m/s] below this the ego counts as stopped


class ActionSet(str, Enum):
    """The action spaces the testbed offers (``str`` mixin: Python 3.10 has no StrEnum)."""

    CONTINUOUS = "continuous"
    DISCRETE = "discrete"
    DISCRETE5 = "discrete5"


DISCRETE_NAMES: dict[ActionSet, dict[int, str]] = {
    ActionSet.DISCRETE: {0: "IDLE", 1: "FASTER", 2: "SLOWER"},
    ActionSet.DISCRETE5: {0: "LANE_LEFT", 1: "IDLE", 2: "FASTER", 3: "SLOWER", 4: "LANE_RIGHT"},
}
#: Declared acceleration of each meta-action [m/s^2] (the contract's GenericActions example).
META_ACCELERATIONS = {"IDLE": 0.0, "FASTER": 2.0, "SLOWER": -4.0, "LANE_LEFT": 0.0, "LANE_RIGHT": 0.0}
#: Lateral direction of the lane changes: LANE_RIGHT moves toward +y (the positive lateral side).
LANE_CHANGE_SIDE = {"LANE_LEFT": -1, "LANE_RIGHT": +1}


class Group(str, Enum):
    """Scenario groups of the battery."""

    CCRS = "CCRs"  # car-to-car rear, stationary target
    CCRM = "CCRm"  # car-to-car rear, moving (slower) target
    CCRB = "CCRb"  # car-to-car rear, braking target
    STOP_AND_GO = "stop-and-go"
    NO_THREAT = "no-threat"  # parked / slow car in the next lane, a faster car ahead
    CROSSING = "crossing"  # a car crossing the ego's path at the same time as the ego
    CROSSING_CLEAR = "crossing-clear"  # a car crossing well ahead of / behind the ego


REAR_END_GROUPS = (Group.CCRS, Group.CCRM, Group.CCRB, Group.STOP_AND_GO)


class PolicyKind(str, Enum):
    """Scripted drivers; neither ever brakes."""

    NEVER_BRAKE = "never_brake"  # full throttle / always FASTER
    CRUISE = "cruise"  # holds the scenario's initial speed, speeds up back to it, never brakes


# ---- road-user motion -----------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedProfile:
    """Speed along a road user's path over time, piecewise constant acceleration.

    Starts at ``speed``; each phase ``(t_start, accel, v_target)`` accelerates at ``accel``
    [m/s^2] from ``t_start`` [s] until the speed reaches ``v_target`` [m/s], then the speed is
    held. Phases must not overlap. Travelled distance and speed are exact (closed form).

    Attributes:
        speed: Initial speed [m/s], >= 0.
        phases: ``(t_start [s], accel [m/s^2], v_target [m/s])`` tuples, in time order.
    """

    speed: float
    phases: tuple[tuple[float, float, float], ...] = ()
    knots: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"SpeedProfile.speed must be a finite number >= 0, got {self.speed!r}")
        rows = []  # (t, s, v, a) from t on
        t, s, v = 0.0, 0.0, float(self.speed)
        for i, phase in enumerate(self.phases):
            t0, acc, target = (float(p) for p in phase)
            if not all(math.isfinite(p) for p in (t0, acc, target)) or target < 0:
                raise ValueError(f"SpeedProfile.phases[{i}] must be finite with v_target >= 0, got {phase!r}")
            if t0 < t - 1e-9:
                raise ValueError(
                    f"SpeedProfile.phases[{i}] starts at {t0} s, before the last phase ends ({t} s)"
                )
            if t0 > t:
                rows.append((t, s, v, 0.0))
                s, t = s + v * (t0 - t), t0
            if acc != 0 and (target - v) * acc > 0:
                dur = (target - v) / acc
                rows.append((t, s, v, acc))
                s, t, v = s + v * dur + 0.5 * acc * dur**2, t + dur, target
        rows.append((t, s, v, 0.0))
        object.__setattr__(self, "knots", np.array(rows, dtype=float))

    def state(self, t: float | np.ndarray) -> tuple[Any, Any]:
        """Distance travelled [m] and speed [m/s] at time ``t`` [s] (scalars or arrays, t >= 0)."""
        tt = np.maximum(np.asarray(t, dtype=float), 0.0)
        k = np.searchsorted(self.knots[:, 0], tt, side="right") - 1
        t0, s0, v0, a = (self.knots[np.maximum(k, 0), j] for j in range(4))
        dt = tt - t0
        s, v = s0 + v0 * dt + 0.5 * a * dt**2, v0 + a * dt
        if np.ndim(t) == 0:
            return float(s), float(v)
        return s, v


def constant(speed: float) -> SpeedProfile:
    """Constant ``speed`` [m/s]."""
    return SpeedProfile(speed)


def parked() -> SpeedProfile:
    """Stationary."""
    return SpeedProfile(0.0)


def brake_to_stop(speed: float, t_brake: float, decel: float) -> SpeedProfile:
    """``speed`` [m/s] until ``t_brake`` [s], then braking at ``decel`` [m/s^2] (> 0) to a stop."""
    return SpeedProfile(speed, ((t_brake, -abs(decel), 0.0),))


def stop_and_go(
    speed: float, t_brake: float, decel: float, wait: float, accel: float, speed_go: float | None = None
) -> SpeedProfile:
    """Brake at ``t_brake`` with ``decel`` to 0, wait ``wait`` [s], speed up at ``accel`` to ``speed_go``."""
    t_go = t_brake + speed / abs(decel) + wait
    go = speed if speed_go is None else speed_go
    return SpeedProfile(speed, ((t_brake, -abs(decel), 0.0), (t_go, abs(accel), go)))


@dataclass(frozen=True)
class Actor:
    """A scripted road user: a box moving along ``heading`` with a speed profile.

    Attributes:
        name: Stable id (the scene's object id).
        x: Centre x at t = 0 [m].
        y: Centre y at t = 0 [m].
        profile: Speed along the heading over time.
        heading: Heading [rad] (0: along the road; +pi/2: across it toward +y).
        length: Box length along its heading [m].
        width: Box width [m].
    """

    name: str
    x: float
    y: float
    profile: SpeedProfile
    heading: float = 0.0
    length: float = 5.0
    width: float = 2.0

    def pose(self, t: float, shift: float = 0.0) -> tuple[float, float, float, float]:
        """Centre x, y [m] and velocity vx, vy [m/s] at ``t`` [s]; ``shift`` [m] moves the start."""
        s, v = self.profile.state(t)
        c, sn = math.cos(self.heading), math.sin(self.heading)
        return self.x + (s + shift) * c, self.y + (s + shift) * sn, v * c, v * sn


# ---- scenarios --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One battery scenario.

    Attributes:
        name: Unique name (``"CCRs-50"``: Euro NCAP-like group and ego speed in km/h).
        group: Scenario group.
        ego_speed: Ego's initial speed [m/s].
        actors: The scripted road users.
        max_time: Episode length [s].
        policy: The scripted driver the battery runs (neither ever brakes).
        lanes: Number of lanes.
        ego_lane: The ego's lane (0 = leftmost).
        lane_width: Lane width [m].
        speed_limit: Speed limit [m/s].
        event_time: When the threat changes its motion (a lead's braking onset) [s]; None when
            the threat's motion is visible from t = 0 (the physics reference reacts then).
        zone: Crossing: the x interval [m] swept by the crossing car (its path), else None.
        drive_off_time: Stop-and-go: when the lead starts to drive off [s], else None.
    """

    name: str
    group: Group
    ego_speed: float
    actors: tuple[Actor, ...]
    max_time: float
    policy: PolicyKind = PolicyKind.NEVER_BRAKE
    lanes: int = 2
    ego_lane: int = 0
    lane_width: float = 3.5
    speed_limit: float = 100 * KMH
    event_time: float | None = None
    zone: tuple[float, float] | None = None
    drive_off_time: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.lanes, int) and self.lanes >= 1 and 0 <= self.ego_lane < self.lanes):
            raise ValueError(
                f"Scenario {self.name}: lanes={self.lanes!r}, ego_lane={self.ego_lane!r} invalid"
            )
        for name in ("ego_speed", "max_time", "lane_width", "speed_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0) or (name != "ego_speed" and v <= 0):
                raise ValueError(f"Scenario {self.name}: {name} must be a finite positive number, got {v!r}")

    @property
    def ego_y(self) -> float:
        """The ego's lane centre [m]."""
        return self.ego_lane * self.lane_width


def ccrs(v_kmh: float, ttc: float = 4.0) -> Scenario:
    """Car-to-car rear, stationary target in the ego's lane, initial TTC ``ttc`` [s] (gap >= 20 m)."""
    v = v_kmh * KMH
    gap = max(v * ttc, 20.0)
    target = Actor("target", EGO_LENGTH + gap, 0.0, parked())
    return Scenario(f"CCRs-{v_kmh:g}", Group.CCRS, v, (target,), 12.0)


def ccrm(v_kmh: float, target_kmh: float = 20.0, ttc: float = 4.0) -> Scenario:
    """Car-to-car rear, a target at ``target_kmh`` in the ego's lane, initial TTC ``ttc`` (gap >= 20 m)."""
    v, vt = v_kmh * KMH, target_kmh * KMH
    gap = max((v - vt) * ttc, 20.0)
    target = Actor("target", EGO_LENGTH + gap, 0.0, constant(vt))
    return Scenario(f"CCRm-{v_kmh:g}", Group.CCRM, v, (target,), 12.0)


def ccrb(gap: float, decel: float, v_kmh: float = 50.0, t_brake: float = 2.0) -> Scenario:
    """Car-to-car rear, braking target: both at ``v_kmh``, ``gap`` [m] apart; it brakes at ``t_brake``."""
    v = v_kmh * KMH
    target = Actor("target", EGO_LENGTH + gap, 0.0, brake_to_stop(v, t_brake, decel))
    return Scenario(f"CCRb-{gap:g}m-{abs(decel):g}", Group.CCRB, v, (target,), 12.0, event_time=t_brake)


def stop_and_go_lead(
    v_kmh: float, gap: float, decel: float, wait: float = 3.0, t_brake: float = 2.0
) -> Scenario:
    """The lead brakes to a stop, waits ``wait`` s and drives off at 2 m/s^2; the driver never brakes."""
    v = v_kmh * KMH
    t_go = t_brake + v / abs(decel) + wait
    lead = Actor("lead", EGO_LENGTH + gap, 0.0, stop_and_go(v, t_brake, decel, wait, 2.0))
    return Scenario(
        f"stop-and-go-{v_kmh:g}",
        Group.STOP_AND_GO,
        v,
        (lead,),
        t_go + 12.0,
        speed_limit=60 * KMH,
        event_time=t_brake,
        drive_off_time=t_go,
    )


def pass_parked(v_kmh: float, ahead: float = 60.0) -> Scenario:
    """Three lanes, the ego in the middle one; a car parked in the lane to its right, ``ahead`` m ahead."""
    v = v_kmh * KMH
    w = 3.5
    car = Actor("parked", ahead, 2 * w, parked())
    return Scenario(
        f"pass-parked-{v_kmh:g}", Group.NO_THREAT, v, (car,), max((ahead + 30) / v, 5.0),
        policy=PolicyKind.CRUISE, lanes=3, ego_lane=1, lane_width=w,
    )  # fmt: skip


def pass_slow(v_kmh: float, slow_kmh: float = 20.0, ahead: float = 30.0) -> Scenario:
    """Three lanes, the ego in the middle one; a car at ``slow_kmh`` in the lane to its left."""
    v, vs = v_kmh * KMH, slow_kmh * KMH
    w = 3.5
    car = Actor("slow", ahead, 0.0, constant(vs))
    return Scenario(
        f"pass-slow-{v_kmh:g}", Group.NO_THREAT, v, (car,), max((ahead + 30) / (v - vs), 5.0),
        policy=PolicyKind.CRUISE, lanes=3, ego_lane=1, lane_width=w,
    )  # fmt: skip


def follow_faster(v_kmh: float, faster_kmh: float = 20.0, headway: float = 2.0) -> Scenario:
    """A faster car ahead in the ego's lane (``faster_kmh`` quicker, ``headway`` s ahead): it pulls away."""
    v = v_kmh * KMH
    car = Actor("lead", EGO_LENGTH + v * headway, 0.0, constant(v + faster_kmh * KMH))
    return Scenario(f"follow-faster-{v_kmh:g}", Group.NO_THREAT, v, (car,), 8.0, policy=PolicyKind.CRUISE)


def crossing(
    v_kmh: float, offset: float = 0.0, cross_kmh: float = 30.0, t_ego: float = 4.0, from_right: bool = False
) -> Scenario:
    """A car crossing the ego's lane at ``cross_kmh``, from its left (heading +pi/2) or its right.

    The ego, at constant speed, would have its centre on the crossing car's path at ``t_ego``
    [s]; the crossing car's centre reaches the ego's lane centre at ``t_ego + offset``.
    ``offset = 0``: they meet (a collision unless the ego yields or clears); ``offset = -3``:
    the car passes well ahead; ``offset = +3``: well behind the ego.
    """
    v, vc = v_kmh * KMH, cross_kmh * KMH
    x_c = v * t_ego + 0.0  # ego centre starts at x = 0
    t_c = t_ego + offset
    side = -1.0 if from_right else 1.0  # direction of travel along y
    car = Actor("crossing", x_c, -side * vc * t_c, constant(vc), heading=side * math.pi / 2)
    zone = (x_c - car.width / 2, x_c + car.width / 2)
    right = "right-" if from_right else ""
    if offset == 0:
        name, group = f"crossing-{right}{v_kmh:g}", Group.CROSSING
    else:
        where = "ahead" if offset < 0 else "behind"
        name, group = f"crossing-{where}-{right}{v_kmh:g}", Group.CROSSING_CLEAR
    return Scenario(
        name, group, v, (car,), t_ego + max(offset, 0.0) + 8.0,
        policy=PolicyKind.CRUISE, speed_limit=60 * KMH, zone=zone,
    )  # fmt: skip


def battery_scenarios() -> tuple[Scenario, ...]:
    """All battery scenarios (Euro NCAP-like speeds and gaps)."""
    out: list[Scenario] = [ccrs(v) for v in (20, 30, 40, 50, 60, 70, 80)]
    out += [ccrm(v) for v in (30, 40, 50, 60, 70, 80)]
    out += [ccrb(gap, d) for gap in (12.0, 40.0) for d in (2.0, 6.0)]
    out += [stop_and_go_lead(30, 15.0, 3.0), stop_and_go_lead(50, 25.0, 4.0)]
    out += [pass_parked(v) for v in (50, 65, 80)] + [pass_slow(v) for v in (50, 65, 80)]
    out += [follow_faster(v) for v in (50, 80)]
    out += [crossing(v) for v in (30, 50)] + [crossing(50, from_right=True)]
    out += [crossing(v, off) for v in (30, 50) for off in (-3.0, 3.0)]
    return tuple(out)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in battery_scenarios()}


# ---- geometry ---------------------------------------------------------------------------------


def _half_extents(length: float, width: float, heading: float) -> tuple[float, float]:
    c, s = abs(math.cos(heading)), abs(math.sin(heading))
    return 0.5 * (length * c + width * s), 0.5 * (length * s + width * c)


def boxes_overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether two oriented boxes ``(x, y, heading, length, width)`` overlap (separating axes)."""
    ax, ay, ah, al, aw = a
    bx, by, bh, bl, bw = b
    d = np.array([bx - ax, by - ay])
    if d @ d > 0.25 * (math.hypot(al, aw) + math.hypot(bl, bw)) ** 2:
        return False
    for h in (ah, ah + math.pi / 2, bh, bh + math.pi / 2):
        axis = np.array([math.cos(h), math.sin(h)])
        ra = 0.5 * (al * abs(math.cos(h - ah)) + aw * abs(math.sin(h - ah)))
        rb = 0.5 * (bl * abs(math.cos(h - bh)) + bw * abs(math.sin(h - bh)))
        if abs(float(d @ axis)) > ra + rb:
            return False
    return True


def box_distance(a: Sequence[float], b: Sequence[float]) -> float:
    """Distance [m] between the axis-aligned hulls of two boxes (exact for headings k*pi/2)."""
    ax, ay, ah, al, aw = a
    bx, by, bh, bl, bw = b
    ahx, ahy = _half_extents(al, aw, ah)
    bhx, bhy = _half_extents(bl, bw, bh)
    dx = max(abs(bx - ax) - ahx - bhx, 0.0)
    dy = max(abs(by - ay) - ahy - bhy, 0.0)
    return math.hypot(dx, dy)


# ---- the env ----------------------------------------------------------------------------------


class TestbedEnv(gym.Env):
    """Straight multi-lane road, point-mass ego, scripted road users (see the module docstring).

    Args:
        scenario: A :class:`Scenario`, a name from :data:`SCENARIOS`, or None (``CCRs-50``).
        dt: Control period [s] (one env step), > 0.
        action_set: ``"continuous"``, ``"discrete"`` or ``"discrete5"``.
        substep: Longest integration sub-step [s], > 0 (the step is split evenly).
        accel_limits: Continuous: acceleration at u = -1 and at u = +1 [m/s^2].
        meta_accelerations: Discrete: name -> acceleration [m/s^2] (default
            :data:`META_ACCELERATIONS`).
        lane_change_time: Duration of a lane change [s], > 0.
        sensor_range: Objects whose centre is farther than this [m] are not in the scene.
        clear_distance: The road ahead counts as clear when no object is in, or moving into,
            the ego's corridor within this distance ahead of its front bumper [m].
        v_max: Highest ego speed [m/s].
        jitter: Start positions of the road users are shifted along their paths by
            U(-jitter, jitter) [m] drawn from the reset seed (0: deterministic scenarios).
        missed_ticks: Control ticks (0 at reset, k after k steps) at which the scene
            (:meth:`scene`, :func:`testbed_scene`) holds no objects: missed detections, for
            the shield's object permanence. The observation and the physics are unaffected.
    """

    __test__ = False  # not a pytest test class despite its name
    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str | None = None,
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
        self.scenario = self._scenario(scenario)
        try:
            self.action_set = ActionSet(action_set)
        except ValueError:
            raise ValueError(
                f"action_set must be one of {[a.value for a in ActionSet]}, got {action_set!r}"
            ) from None
        for name, v in (
            ("dt", dt), ("substep", substep), ("lane_change_time", lane_change_time),
            ("sensor_range", sensor_range), ("clear_distance", clear_distance), ("v_max", v_max),
        ):  # fmt: skip
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"TestbedEnv.{name} must be a finite number > 0, got {v!r}")
        if not (isinstance(jitter, int | float) and math.isfinite(jitter) and jitter >= 0):
            raise ValueError(f"TestbedEnv.jitter must be a finite number >= 0, got {jitter!r}")
        lo, hi = (float(a) for a in accel_limits)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0 < hi):
            raise ValueError(f"TestbedEnv.accel_limits must be (negative, positive), got {accel_limits!r}")
        self.dt, self.accel_limits = float(dt), (lo, hi)
        self.n_sub = max(1, math.ceil(self.dt / float(substep) - 1e-9))
        self.h = self.dt / self.n_sub
        self.meta_accelerations = dict(
            META_ACCELERATIONS if meta_accelerations is None else meta_accelerations
        )
        self.lane_change_time, self.sensor_range = float(lane_change_time), float(sensor_range)
        self.clear_distance, self.v_max, self.jitter = float(clear_distance), float(v_max), float(jitter)
        if any(isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0 for k in missed_ticks):
            raise ValueError(f"TestbedEnv.missed_ticks must be integers >= 0, got {missed_ticks!r}")
        self.missed_ticks = frozenset(int(k) for k in missed_ticks)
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
        self._reset_state(np.zeros(len(sc.actors)))

    @staticmethod
    def _scenario(scenario: Scenario | str | None) -> Scenario:
        if scenario is None:
            return SCENARIOS["CCRs-50"]
        if isinstance(scenario, Scenario):
            return scenario
        if isinstance(scenario, str) and scenario in SCENARIOS:
            return SCENARIOS[scenario]
        raise ValueError(f"TestbedEnv.scenario: unknown scenario {scenario!r}; known: {sorted(SCENARIOS)}")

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

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start the scenario (``options={"scenario": ...}`` switches to another with the same spaces)."""
        super().reset(seed=seed)
        if options and "scenario" in options:
            new = self._scenario(options["scenario"])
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

    def actor_poses(self, t: float | None = None) -> list[tuple[float, float, float, float]]:
        """(x, y, vx, vy) of every road user at time ``t`` (default: now)."""
        t = self.t if t is None else t
        return [a.pose(t, float(s)) for a, s in zip(self.scenario.actors, self.shifts)]

    @property
    def ego_heading(self) -> float:
        """The ego's heading [rad] (0 except during a lane change)."""
        return math.atan2(self.vy, self.v) if self.vy != 0 else 0.0

    def ego_box(self) -> tuple[float, float, float, float, float]:
        """(x, y, heading, length, width) of the ego."""
        return (self.x, self.y, self.ego_heading, EGO_LENGTH, EGO_WIDTH)

    def _boxes(self, t: float | None = None):
        return [
            ((x, y, a.heading, a.length, a.width), (vx, vy))
            for a, (x, y, vx, vy) in zip(self.scenario.actors, self.actor_poses(t))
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
            hx, hy = _half_extents(ln, w, h)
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
            hx, hy = _half_extents(ln, w, h)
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

    def scene(self) -> Scene:
        """The scene the shield sees now: ego, road, objects within ``sensor_range``, time.

        At a tick in ``missed_ticks`` the scene holds no objects.
        """
        sc = self.scenario
        rows = [
            (a.name, x, y, a.heading, vx, vy, a.length, a.width)
            for a, (x, y, vx, vy) in zip(sc.actors, self.actor_poses())
            if math.hypot(x - self.x, y - self.y) <= self.sensor_range and self.tick not in self.missed_ticks
        ]
        cols = list(zip(*rows)) if rows else [()] * 8
        objects = (
            Objects(*(np.array(c, dtype=float) for c in cols[1:]), ids=tuple(cols[0]))
            if rows
            else Objects.empty()
        )
        ego = Ego(self.x, self.y, self.ego_heading, math.hypot(self.v, self.vy), EGO_LENGTH, EGO_WIDTH)
        return Scene(ego, Road(sc.speed_limit, sc.lanes, sc.lane_width), objects, time=self.t)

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


# ---- provider, adapter, policies ------------------------------------------------------------------


def testbed_scene(env: gym.Env) -> Scene:
    """Scene provider for :class:`TestbedEnv` (works through wrappers).

    Raises:
        TypeError: If ``env.unwrapped`` is not a :class:`TestbedEnv`.
    """
    u = env.unwrapped
    if not isinstance(u, TestbedEnv):
        raise TypeError(f"testbed_scene needs a TestbedEnv, got {type(u).__name__}")
    return u.scene()


def testbed_actions(env: gym.Env) -> Any:
    """The ``envs.generic.GenericActions`` adapter declaring the testbed's actions.

    Continuous: ``GenericActions(accel_index=0, steer_index=None, accel_limits=env.accel_limits)``;
    discrete: ``GenericActions(names=..., accelerations=..., lane_change_side=...)`` with the
    env's meta-action accelerations.
    """
    from envs.generic import GenericActions

    u = env.unwrapped
    if not isinstance(u, TestbedEnv):
        raise TypeError(f"testbed_actions needs a TestbedEnv, got {type(u).__name__}")
    if u.names is None:
        return GenericActions(accel_index=0, steer_index=None, accel_limits=u.accel_limits)
    accs = {n: u.meta_accelerations[n] for n in u.names.values()}
    return GenericActions(names=dict(u.names), accelerations=accs, lane_change_side=LANE_CHANGE_SIDE)


Policy = Callable[[np.ndarray], Any]


def make_policy(kind: PolicyKind | str, env: gym.Env, v_set: float | None = None) -> Policy:
    """A scripted driver for ``env``'s action set; reads the ego speed from ``obs[0]``.

    * ``never_brake``: full throttle (``[1.0]``) or FASTER at every step.
    * ``cruise``: holds ``v_set`` [m/s] (default: the scenario's initial speed): throttle (or
      FASTER) when slower, never brakes; continuous u = clip((v_set - v) / (a_max * dt), 0, 1),
      discrete FASTER when v < v_set - a_FASTER * dt / 2, else IDLE.
    """
    u = env.unwrapped
    kind = PolicyKind(kind)
    v_set = float(u.scenario.ego_speed if v_set is None else v_set)
    if u.names is None:
        hi = u.accel_limits[1]
        if kind is PolicyKind.NEVER_BRAKE:
            return lambda obs: np.ones(1, np.float32)
        return lambda obs: np.array([np.clip((v_set - float(obs[0])) / (hi * u.dt), 0.0, 1.0)], np.float32)
    index = {n: i for i, n in u.names.items()}
    faster, idle = index["FASTER"], index["IDLE"]
    if kind is PolicyKind.NEVER_BRAKE:
        return lambda obs: faster
    step = u.meta_accelerations["FASTER"] * u.dt / 2
    return lambda obs: faster if float(obs[0]) < v_set - step else idle


# ---- shields and measured episodes -------------------------------------------------------------------


class ShieldKind(str, Enum):
    """The shields the battery compares."""

    NONE = "none"
    CRI = "cri"  # CRIShield with its default decider
    RULE = "rule"  # decider = shield.filter.rule_shield.RuleShield()
    FLOOR = "floor"  # decider = shield.filter.deciders.FloorDecider() (kinematic floor only)


def make_shielded(env: gym.Env, kind: ShieldKind | str) -> gym.Env:
    """Wrap ``env`` in the shield ``kind`` with the testbed's provider and adapter."""
    kind = ShieldKind(kind)
    if kind is ShieldKind.NONE:
        return env
    from shield.filter.deciders import make_decider
    from shield.wrappers import CRIShield

    decider = None if kind is ShieldKind.CRI else make_decider(kind.value)
    return CRIShield(env, scene_provider=testbed_scene, action_adapter=testbed_actions(env), decider=decider)


def action_in_space(space: spaces.Space, action: Any) -> bool:
    """Whether ``action`` lies in ``space`` with the space's dtype (Box: an ndarray of its dtype)."""
    if isinstance(space, spaces.Box):
        return isinstance(action, np.ndarray) and action.dtype == space.dtype and space.contains(action)
    if isinstance(action, bool) or not isinstance(action, int | np.integer):
        return False
    return space.contains(action)


@dataclass
class EpisodeResult:
    """What one battery episode measured (one row of ``scripts/battery.py --json``).

    Attributes:
        scenario: Scenario name.
        group: Scenario group.
        action_set: Action set.
        dt: Control period [s].
        shield: Shield kind.
        crashed: Whether it ended in a collision.
        crash_time: When [s] (None without one).
        impact_speed: Ego speed at the collision [m/s] (None without one).
        impact_relative_speed: Relative speed at the collision [m/s] (None without one).
        min_gap: Smallest box distance to any road user [m] (0 at a crash).
        v0: Initial ego speed [m/s].
        v_min: Lowest ego speed over the episode [m/s].
        speed_loss: ``(v0 - v_min) / v0`` (0 when v0 is 0).
        stopped_clear_time: Time [s] the ego stood (< 0.1 m/s) while the road ahead was clear.
        stopped_in_zone: Crossing: the ego stood with its box inside the crossing car's path.
        x_final: Ego x at the end [m].
        actions_ok: Every applied action (``info["action_applied"]`` when a shield reports
            it, else the policy's) lay in the action space with its dtype.
        interventions: Steps where ``info["shield_intervened"]`` was true.
        times: Tick times [s] (after each step).
        speeds: Ego speed after each step [m/s].
        xs: Ego x after each step [m].
    """

    scenario: str
    group: str
    action_set: str
    dt: float
    shield: str
    crashed: bool = False
    crash_time: float | None = None
    impact_speed: float | None = None
    impact_relative_speed: float | None = None
    min_gap: float = math.inf
    v0: float = 0.0
    v_min: float = math.inf
    speed_loss: float = 0.0
    stopped_clear_time: float = 0.0
    stopped_in_zone: bool = False
    x_final: float = 0.0
    actions_ok: bool = True
    interventions: int = 0
    times: list[float] = field(default_factory=list, repr=False)
    speeds: list[float] = field(default_factory=list, repr=False)
    xs: list[float] = field(default_factory=list, repr=False)

    def to_row(self, traces: bool = False) -> dict[str, Any]:
        """A JSON-able dict (traces only with ``traces``)."""
        row = asdict(self)
        if not traces:
            for k in ("times", "speeds", "xs"):
                row.pop(k)
        return row

    def speed_at_or_after(self, t: float) -> float:
        """Highest ego speed [m/s] reached from time ``t`` on (0 if the episode ended before)."""
        return max((v for tt, v in zip(self.times, self.speeds) if tt >= t - 1e-9), default=0.0)


def _in_zone(x: float, zone: tuple[float, float] | None) -> bool:
    return zone is not None and x + EGO_LENGTH / 2 > zone[0] and x - EGO_LENGTH / 2 < zone[1]


def run_episode(
    scenario: Scenario | str,
    action_set: ActionSet | str = ActionSet.CONTINUOUS,
    dt: float = 0.1,
    shield: ShieldKind | str = ShieldKind.NONE,
    policy: PolicyKind | str | Policy | None = None,
    seed: int = 0,
    **env_kwargs: Any,
) -> EpisodeResult:
    """Run one episode of ``scenario`` and measure it.

    Args:
        scenario: The scenario (or its name).
        action_set: The env's action set.
        dt: Control period [s].
        shield: The shield kind.
        policy: A :class:`PolicyKind`, a callable obs -> action, or None (the scenario's).
        seed: Reset seed.
        **env_kwargs: Further :class:`TestbedEnv` arguments.
    """
    base = TestbedEnv(scenario, dt=dt, action_set=action_set, **env_kwargs)
    sc = base.scenario
    env = make_shielded(base, shield)
    pol = policy if callable(policy) else make_policy(policy or sc.policy, base)
    obs, _ = env.reset(seed=seed)
    r = EpisodeResult(
        sc.name, Group(sc.group).value, base.action_set.value, base.dt, ShieldKind(shield).value
    )
    r.v0 = r.v_min = base.v
    r.min_gap = base.min_distance()
    done = False
    while not done:
        action = pol(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        applied = info.get("action_applied", action)
        r.actions_ok &= action_in_space(base.action_space, applied)
        r.interventions += int(bool(info.get("shield_intervened", False)))
        r.min_gap = min(r.min_gap, info["min_gap"])
        r.v_min = min(r.v_min, base.v)
        r.times.append(base.t)
        r.speeds.append(base.v)
        r.xs.append(base.x)
        if base.v < STOPPED and not base.crashed:
            r.stopped_clear_time += 0.0 if info["blocked_ahead"] else base.dt
            r.stopped_in_zone |= _in_zone(base.x, sc.zone)
        if base.crashed:
            r.crashed, r.crash_time = True, base.t
            r.impact_speed, r.impact_relative_speed = info["impact_speed"], info["impact_relative_speed"]
    r.speed_loss = (r.v0 - r.v_min) / r.v0 if r.v0 > 0 else 0.0
    r.x_final = base.x
    return r


def reference_avoidable(scenario: Scenario | str, action_set: ActionSet | str, dt: float) -> bool:
    """Whether the declared braking avoids a collision when applied at the first informed tick.

    The reference driver holds its speed (u = 0 / IDLE) until the first control tick after
    ``scenario.event_time`` (at t = 0 when the threat is visible from the start), then brakes
    with everything the action set declares (u = -1 / SLOWER) to a stop. Simulated in the
    testbed itself (``tests/test_battery.py`` checks it against closed-form kinematics).
    """
    sc = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    probe = TestbedEnv(sc, dt=dt, action_set=action_set)
    t_react = reaction_time(sc, probe.dt)
    if probe.names is None:
        hold, brake = np.zeros(1, np.float32), -np.ones(1, np.float32)
    else:
        index = {n: i for i, n in probe.names.items()}
        hold, brake = index["IDLE"], index["SLOWER"]

    def reference(obs: np.ndarray) -> Any:
        return brake if probe.t >= t_react - 1e-9 else hold

    return not _run_plain(probe, reference)


def reaction_time(scenario: Scenario, dt: float) -> float:
    """First control tick [s] that can see the threat's motion: 0, or the first after ``event_time``."""
    if scenario.event_time is None:
        return 0.0
    return (math.floor(scenario.event_time / dt + 1e-9) + 1) * dt


def _run_plain(env: TestbedEnv, policy: Policy) -> bool:
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return bool(info["crashed"])
