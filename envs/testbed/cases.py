"""What one battery case is: its scripted road users (:class:`Actor`) and :class:`BatteryCase`.

A battery case is one scenario of the behaviour battery on the testbed (a Euro NCAP-like
car-to-car rear test, a stop-and-go, a no-threat pass or a crossing); the catalogue of cases is
in :mod:`envs.testbed.catalogue`. (The highway-env study's scenarios are
``envs.suite.Scenario``: another thing.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from envs.testbed.paths import Path
from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import SpeedProfile
from envs.testbed.roads import TestbedRoad, straight_road
from shield.cri.checks import finite_number
from shield.cri.enums import StrEnum

KMH = 1.0 / 3.6  # [m/s] per [km/h]


class Group(StrEnum):
    """Case groups of the battery."""

    CCRS = "CCRs"  # car-to-car rear, stationary target
    CCRM = "CCRm"  # car-to-car rear, moving (slower) target
    CCRB = "CCRb"  # car-to-car rear, braking target
    STOP_AND_GO = "stop-and-go"
    NO_THREAT = "no-threat"  # parked / slow car in the next lane, a faster car ahead
    CROSSING = "crossing"  # a car crossing the ego's path at the same time as the ego
    CROSSING_CLEAR = "crossing-clear"  # a car crossing well ahead of / behind the ego
    TURN_ACROSS = "turn-across"  # an oncoming car turning left across the ego's path (CCFtap-like)
    TURN_ACROSS_CLEAR = "turn-across-clear"  # the same turn well ahead of / behind the ego
    TURN_INTO = "turn-into"  # a car turning right from a side road into the ego's lane ahead of it
    ROUNDABOUT_ENTER = "roundabout-enter"  # the car ahead slows at a roundabout's yield line, enters
    ROUNDABOUT_EXIT = "roundabout-exit"  # a car leaves the roundabout into the ego's oncoming lane
    ONCOMING = "oncoming"  # an oncoming car in its own lane of a two-way road
    SQUEEZE = "squeeze"  # a stopped car beside the ego's path, a hand's width outside its corridor


REAR_END_GROUPS = (Group.CCRS, Group.CCRM, Group.CCRB, Group.STOP_AND_GO)
#: The groups on roads with a map of junctions and roundabouts (issue 15).
MAP_GROUPS = (
    Group.TURN_ACROSS,
    Group.TURN_ACROSS_CLEAR,
    Group.TURN_INTO,
    Group.ROUNDABOUT_ENTER,
    Group.ROUNDABOUT_EXIT,
    Group.ONCOMING,
)
#: Of those, where nothing conflicts with the ego (the shield should cost no progress).
MAP_NO_CONFLICT_GROUPS = (Group.TURN_ACROSS_CLEAR, Group.ROUNDABOUT_EXIT, Group.ONCOMING)


@dataclass(frozen=True)
class Actor:
    """A scripted road user: a box moving with a speed profile along ``heading`` or a ``path``.

    Without a path it moves straight along ``heading`` from ``(x, y)``; with one (build it with
    :meth:`on_path`) it drives along the path from arc length ``s0``, its box turning with the
    path, and ``(x, y, heading)`` is its pose at t = 0.

    Attributes:
        name: Stable id (the scene's object id).
        x: Centre x at t = 0 [m].
        y: Centre y at t = 0 [m].
        profile: Speed along the heading (or the path) over time.
        heading: Heading [rad] at t = 0 (0: along the road; +pi/2: across it toward +y).
        length: Box length along its heading [m].
        width: Box width [m].
        path: The path it drives along (lanes' centrelines, :meth:`TestbedRoad.path`), or None.
        s0: Its arc length [m] on ``path`` at t = 0.
    """

    name: str
    x: float
    y: float
    profile: SpeedProfile
    heading: float = 0.0
    length: float = 5.0
    width: float = 2.0
    path: Path | None = None
    s0: float = 0.0

    def __post_init__(self) -> None:
        if self.path is not None:
            x, y, h = self.path.pose(self.s0)
            if (
                math.hypot(x - self.x, y - self.y) > 1e-6
                or abs(math.remainder(h - self.heading, math.tau)) > 1e-6
            ):
                raise ValueError(
                    f"Actor {self.name}: (x, y, heading) = ({self.x!r}, {self.y!r}, {self.heading!r}) is not "
                    f"its path's pose at s0 = {self.s0!r}; build it with Actor.on_path"
                )

    @classmethod
    def on_path(
        cls, name: str, path: Path, s0: float, profile: SpeedProfile, length: float = 5.0, width: float = 2.0
    ) -> Actor:
        """A road user driving along ``path`` from arc length ``s0`` [m]."""
        finite_number(f"Actor {name}: s0", s0)
        x, y, h = path.pose(s0)
        return cls(name, x, y, profile, h, length, width, path, float(s0))

    def state(self, t: float, shift: float = 0.0) -> tuple[float, float, float, float, float]:
        """Centre x, y [m], heading [rad], velocity vx, vy [m/s] at ``t`` [s], the start moved ``shift`` m."""
        s, v = self.profile.state(t)
        if self.path is None:
            h = self.heading
            x, y = self.x + (s + shift) * math.cos(h), self.y + (s + shift) * math.sin(h)
        else:
            x, y, h = self.path.pose(self.s0 + s + shift)
        return x, y, h, v * math.cos(h), v * math.sin(h)

    def pose(self, t: float, shift: float = 0.0) -> tuple[float, float, float, float]:
        """Centre x, y [m] and velocity vx, vy [m/s] at ``t`` [s]; ``shift`` [m] moves the start."""
        x, y, _, vx, vy = self.state(t, shift)
        return x, y, vx, vy


@dataclass(frozen=True)
class BatteryCase:
    """One case of the behaviour battery: the road, the ego's start, the road users, the driver.

    Attributes:
        name: Unique name (``"CCRs-50"``: Euro NCAP-like group and ego speed in km/h).
        group: Case group.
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
        road: The road's lanes and the ego's routes (:mod:`envs.testbed.roads`); None: ``lanes``
            straight lanes toward +x (:meth:`the_road` builds it).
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
    road: TestbedRoad | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.lanes, int) and self.lanes >= 1 and 0 <= self.ego_lane < self.lanes):
            raise ValueError(
                f"BatteryCase {self.name}: lanes={self.lanes!r}, ego_lane={self.ego_lane!r} invalid"
            )
        finite_number(f"BatteryCase {self.name}: ego_speed", self.ego_speed, low=0.0)
        for name in ("max_time", "lane_width", "speed_limit"):
            finite_number(f"BatteryCase {self.name}: {name}", getattr(self, name), low=0.0, low_open=True)

    def the_road(self) -> TestbedRoad:
        """``road``, or ``lanes`` straight lanes toward +x long enough for the episode."""
        if self.road is not None:
            return self.road
        x_end = max(self.ego_speed, self.speed_limit) * self.max_time + 200.0
        return straight_road(self.lanes, self.lane_width, x_end, self.speed_limit)

    @property
    def ego_y(self) -> float:
        """The ego's lane centre [m]."""
        return self.ego_lane * self.lane_width
