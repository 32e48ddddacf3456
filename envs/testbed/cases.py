"""What one battery case is: its scripted road users (:class:`Actor`) and :class:`BatteryCase`.

A battery case is one scenario of the behaviour battery on the testbed (a Euro NCAP-like
car-to-car rear test, a stop-and-go, a no-threat pass or a crossing); the catalogue of cases is
in :mod:`envs.testbed.catalogue`. (The highway-env study's scenarios are
``envs.suite.Scenario``: another thing.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import SpeedProfile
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


REAR_END_GROUPS = (Group.CCRS, Group.CCRM, Group.CCRB, Group.STOP_AND_GO)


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
                f"BatteryCase {self.name}: lanes={self.lanes!r}, ego_lane={self.ego_lane!r} invalid"
            )
        finite_number(f"BatteryCase {self.name}: ego_speed", self.ego_speed, low=0.0)
        for name in ("max_time", "lane_width", "speed_limit"):
            finite_number(f"BatteryCase {self.name}: {name}", getattr(self, name), low=0.0, low_open=True)

    @property
    def ego_y(self) -> float:
        """The ego's lane centre [m]."""
        return self.ego_lane * self.lane_width
