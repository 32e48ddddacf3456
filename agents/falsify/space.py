"""The declared parameter spaces of the falsifier and what each point builds.

A **battery target** is a family of testbed cases (:mod:`envs.testbed`) built from a point of its
space with the battery's own builders and constructors:

=============  ===================================================================================
``rear``       :func:`envs.testbed.catalogue.ccrb`: ego and lead at ``v_kmh``, bumper ``gap``
               apart, the lead brakes at ``decel`` from ``t_brake`` to a stop; the driver never
               brakes (full throttle)
``cut_in``     a car in the lane to the ego's left, ``dv_kmh`` slower than the ego, moves into
               the ego's lane at ``v_lat`` from ``t_cut`` (bumper ``gap`` ahead then, if the ego
               held its speed) and brakes at ``decel`` once in the lane; the driver cruises
``crossing``   :func:`envs.testbed.catalogue.crossing`: a car at ``cross_kmh`` crosses the ego's
               path; its centre reaches the ego's lane ``offset`` s after the cruising ego's
               centre reaches its path (at ``t_ego``); ``from_right`` 0 or 1
=============  ===================================================================================

Every battery space also holds the perception's faults (:class:`Faults`): a drop-out (no object
in the shield's scene) of ``dropout_len`` s from ``dropout_start`` s, and Gaussian noise of
standard deviation ``noise_pos`` [m] on the objects' x, y and ``noise_vel`` [m/s] on their
velocity. The physics and the driver see the truth; only the shield's scene is degraded.

A **highway-env family target** (``highway``, ``merge``, ``roundabout``, ``intersection``,
``exit``, ``two_way``: the study's families, :mod:`envs.suite`) is one episode of the family's
env with the family's shipped policy driving, built from a point (:class:`FamilyPoint`):

* ``visibility``: the perception level's index in ``good, moderate, poor, very_poor``
  (:data:`envs.suite.LEVELS`);
* ``scenario``: the env's seed is ``FALSIFY_SEED_OFFSET + scenario``, so a search never
  revisits a scenario of the evaluation or the calibration split (seeds below 200000);
* the traffic settings the env has, each around the suite's value: ``vehicles_density`` and
  ``vehicles_count`` on highway (suite: 1.25 and highway-fast's 20) and exit (1.5 and 20);
  ``initial_vehicle_count`` and ``spawn_probability`` at the intersection (10 and 0.6).
  merge-v0, roundabout-v0 and two-way-v0 place their traffic with no setting, so their space
  is the visibility and the seed.

``intersection_threat`` is the intersection family's point (above) with one more car, placed
when the env resets (:class:`ThreatCar`): on approach ``threat_from`` (highway-env's numbering:
0 south, the ego's own, 1 west, 2 north, 3 east), leaving by the exit ``threat_exit``
approaches on from it (2: straight on), at ``threat_speed`` [m/s], as far from the junction
as it covers in ``threat_arrival`` s at that speed (so that its arrival, not its position, is
searched: the ego, about 35 m out at about 9 m/s, arrives after about 4 s). The seed's own
traffic stays, less any car within 15 m of the threat (as highway-env's own spawns keep 15 m).
A seeded family point has no structure a sampler can learn (its variation is the seed's);
the threat's timing has.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from envs.suite import LEVELS
from envs.testbed.cases import KMH, Actor, BatteryCase, Group
from envs.testbed.catalogue import ccrb, crossing
from envs.testbed.geometry import EGO_LENGTH
from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import SpeedProfile
from shield.cri.checks import finite_number
from shield.cri.enums import StrEnum


class Target(StrEnum):
    """The targets the falsifier searches: three battery targets, then the highway-env families."""

    REAR = "rear"
    CUT_IN = "cut_in"
    CROSSING = "crossing"
    HIGHWAY = "highway"
    MERGE = "merge"
    ROUNDABOUT = "roundabout"
    INTERSECTION = "intersection"
    EXIT = "exit"
    TWO_WAY = "two_way"
    INTERSECTION_THREAT = "intersection_threat"

    @property
    def is_family(self) -> bool:
        """Whether the target is a highway-env family (else a battery target)."""
        return self not in BATTERY_TARGETS

    @property
    def family(self) -> str:
        """The suite's family a family target runs (its own name but for ``intersection_threat``)."""
        return "intersection" if self is Target.INTERSECTION_THREAT else self.value


BATTERY_TARGETS = (Target.REAR, Target.CUT_IN, Target.CROSSING)
FAMILY_TARGETS = tuple(t for t in Target if t not in BATTERY_TARGETS)
#: A family target's env seed is this plus its ``scenario`` (above both suite splits' seeds).
FALSIFY_SEED_OFFSET = 200000


@dataclass(frozen=True)
class Param:
    """One searched parameter: uniform on ``[low, high]`` (integers with ``integer``).

    Attributes:
        name: Name (a key of a counterexample's ``params``).
        low: Lowest value (unit ``unit``).
        high: Highest value.
        unit: Unit, in words (``"km/h"``, ``"m"``, ``"s"``, ``"m/s^2"``, ``"-"``).
        integer: Whether the value is an integer.
    """

    name: str
    low: float
    high: float
    unit: str
    integer: bool = False

    def check(self, value: object) -> float:
        """``value`` as a float inside ``[low, high]``, or a one-line ValueError naming it."""
        v = finite_number(f"params.{self.name}", value, low=self.low, high=self.high)
        if self.integer and v != int(v):
            raise ValueError(f"params.{self.name} must be an integer, got {value!r}")
        return float(v)


FAULTS: tuple[Param, ...] = (
    Param("dropout_start", 0.0, 6.0, "s"),
    Param("dropout_len", 0.0, 1.5, "s"),
    Param("noise_pos", 0.0, 1.0, "m"),
    Param("noise_vel", 0.0, 1.0, "m/s"),
)

SCENE: tuple[Param, ...] = (
    Param("visibility", 0.0, len(LEVELS) - 1.0, "-", integer=True),
    Param("scenario", 0.0, 99999.0, "-", integer=True),
)
#: The traffic settings of each family target (highway-env config keys), beside ``SCENE``.
TRAFFIC: dict[Target, tuple[Param, ...]] = {
    Target.HIGHWAY: (
        Param("vehicles_density", 0.75, 2.0, "-"),
        Param("vehicles_count", 10, 40, "-", integer=True),
    ),
    Target.EXIT: (
        Param("vehicles_density", 1.0, 2.5, "-"),
        Param("vehicles_count", 10, 40, "-", integer=True),
    ),
    Target.INTERSECTION: (
        Param("initial_vehicle_count", 5, 15, "-", integer=True),
        Param("spawn_probability", 0.3, 0.9, "-"),
    ),
}

TRAFFIC[Target.INTERSECTION_THREAT] = TRAFFIC[Target.INTERSECTION]
#: The scripted car of ``intersection_threat`` (module docstring).
THREAT: tuple[Param, ...] = (
    Param("threat_from", 1, 3, "-", integer=True),
    Param("threat_exit", 1, 3, "-", integer=True),
    Param("threat_speed", 4.0, 12.0, "m/s"),
    Param("threat_arrival", 0.0, 8.0, "s"),
)
#: highway-env intersection-v0's approach lanes ("o{k}" -> "ir{k}") are this long [m].
APPROACH_LENGTH = 100.0

SPACES: dict[Target, tuple[Param, ...]] = {
    Target.REAR: (
        Param("v_kmh", 20.0, 80.0, "km/h"),
        Param("gap", 6.0, 50.0, "m"),
        Param("decel", 2.0, 9.0, "m/s^2"),
        Param("t_brake", 0.5, 4.0, "s"),
        *FAULTS,
    ),
    Target.CUT_IN: (
        Param("v_kmh", 30.0, 90.0, "km/h"),
        Param("dv_kmh", 0.0, 40.0, "km/h"),
        Param("gap", 2.0, 30.0, "m"),
        Param("t_cut", 0.5, 4.0, "s"),
        Param("v_lat", 0.5, 3.0, "m/s"),
        Param("decel", 0.0, 6.0, "m/s^2"),
        *FAULTS,
    ),
    Target.CROSSING: (
        Param("v_kmh", 20.0, 60.0, "km/h"),
        Param("cross_kmh", 10.0, 50.0, "km/h"),
        Param("offset", -2.0, 2.0, "s"),
        Param("t_ego", 2.0, 6.0, "s"),
        Param("from_right", 0.0, 1.0, "-", integer=True),
        *FAULTS,
    ),
    **{t: (*SCENE, *TRAFFIC.get(t, ())) for t in FAMILY_TARGETS},
}
SPACES[Target.INTERSECTION_THREAT] = (*SPACES[Target.INTERSECTION_THREAT], *THREAT)


@dataclass(frozen=True)
class Faults:
    """The perception's faults of one point (what the shield's scene gets wrong).

    Attributes:
        dropout_start: Start of the drop-out [s].
        dropout_len: Its length [s] (0: none).
        noise_pos: Standard deviation of the noise on each object's x and y [m].
        noise_vel: Standard deviation of the noise on each object's vx and vy [m/s].
    """

    dropout_start: float = 0.0
    dropout_len: float = 0.0
    noise_pos: float = 0.0
    noise_vel: float = 0.0

    def missed_ticks(self, dt: float) -> tuple[int, ...]:
        """Control ticks ``k`` (time ``k * dt``) inside ``[dropout_start, dropout_start + dropout_len)``."""
        first = math.ceil(self.dropout_start / dt - 1e-9)
        last = math.ceil((self.dropout_start + self.dropout_len) / dt - 1e-9)
        return tuple(range(first, last))


def check_params(target: Target, params: Mapping[str, object]) -> dict[str, float]:
    """``params`` checked against ``target``'s space: every name, nothing else, each in range."""
    space = SPACES[target]
    names = {p.name for p in space}
    extra = sorted(set(params) - names)
    if extra:
        raise ValueError(f"params.{extra[0]}: not a parameter of target {target}; known: {sorted(names)}")
    missing = [p.name for p in space if p.name not in params]
    if missing:
        raise ValueError(f"params.{missing[0]}: missing (target {target})")
    return {p.name: p.check(params[p.name]) for p in space}


@dataclass(frozen=True)
class CutInActor(Actor):
    """An :class:`~envs.testbed.cases.Actor` that moves sideways from ``y`` to ``y_to`` from ``t_cut``.

    Longitudinally it follows ``profile`` along +x (``heading`` stays 0: the box does not turn);
    laterally it moves at ``v_lat`` [m/s] from ``t_cut`` [s] until it reaches ``y_to`` [m].
    """

    y_to: float = 0.0
    t_cut: float = 0.0
    v_lat: float = 1.0

    def pose(self, t: float, shift: float = 0.0) -> tuple[float, float, float, float]:
        """Centre x, y [m] and velocity vx, vy [m/s] at ``t`` [s]."""
        s, v = self.profile.state(t)
        dy = self.y_to - self.y
        dur = abs(dy) / self.v_lat
        tau = min(max(t - self.t_cut, 0.0), dur)
        moving = self.t_cut <= t < self.t_cut + dur
        return (
            self.x + s + shift,
            self.y + math.copysign(self.v_lat * tau, dy),
            v,
            (math.copysign(self.v_lat, dy) if moving else 0.0),
        )


def _rear(p: Mapping[str, float]) -> BatteryCase:
    return ccrb(p["gap"], p["decel"], v_kmh=p["v_kmh"], t_brake=p["t_brake"])


def _cut_in(p: Mapping[str, float]) -> BatteryCase:
    """Two lanes, the ego in the right one (lane 1), the cutting car from lane 0."""
    lane_width = 3.5
    v, vc = p["v_kmh"] * KMH, (p["v_kmh"] - p["dv_kmh"]) * KMH
    x0 = EGO_LENGTH + p["gap"] + (v - vc) * p["t_cut"]
    t_in = p["t_cut"] + lane_width / p["v_lat"]
    phases = ((t_in, -p["decel"], 0.0),) if p["decel"] > 0 else ()
    car = CutInActor(
        "cut_in", x0, 0.0, SpeedProfile(vc, phases), y_to=lane_width, t_cut=p["t_cut"], v_lat=p["v_lat"]
    )
    group = Group.CCRB if p["decel"] > 0 else Group.CCRM
    return BatteryCase(
        f"cut-in-{p['v_kmh']:.0f}",
        group,
        v,
        (car,),
        t_in + 10.0,
        policy=PolicyKind.CRUISE,
        lanes=2,
        ego_lane=1,
        lane_width=lane_width,
        speed_limit=100 * KMH,
        event_time=p["t_cut"],
    )


def _crossing(p: Mapping[str, float]) -> BatteryCase:
    return crossing(
        p["v_kmh"], p["offset"], cross_kmh=p["cross_kmh"], t_ego=p["t_ego"], from_right=p["from_right"] >= 0.5
    )


BUILDERS: dict[Target, Callable[[Mapping[str, float]], BatteryCase]] = {
    Target.REAR: _rear,
    Target.CUT_IN: _cut_in,
    Target.CROSSING: _crossing,
}


def build(target: Target, params: Mapping[str, object]) -> tuple[BatteryCase, Faults]:
    """The battery case and the perception's faults of one (checked) point of ``target``'s space."""
    if target.is_family:
        raise ValueError(f"target {target} is a highway-env family, not a battery target")
    p = check_params(target, params)
    faults = Faults(p["dropout_start"], p["dropout_len"], p["noise_pos"], p["noise_vel"])
    return BUILDERS[target](p), faults


@dataclass(frozen=True)
class ThreatCar:
    """The scripted car of an ``intersection_threat`` point, placed when the env resets.

    Attributes:
        approach: Its approach (highway-env's lane ``o{approach}`` -> ``ir{approach}``), 1-3.
        exit: The approach it leaves by (its route's end ``o{exit}``), 0-3, not ``approach``.
        start: How far along its approach lane it starts [m] (0: the lane's outer end).
        speed: Its initial speed [m/s].
    """

    approach: int
    exit: int
    start: float
    speed: float


@dataclass(frozen=True)
class FamilyPoint:
    """One point of a family target: the scenario it runs.

    Attributes:
        family: The suite's family (:data:`envs.suite.FAMILIES`).
        visibility: The perception level's name.
        env_seed: The env's seed (``FALSIFY_SEED_OFFSET + scenario``).
        env_config: highway-env config overrides (the traffic settings), over the family's own.
        threat: The scripted car (``intersection_threat``), or None.
    """

    family: str
    visibility: str
    env_seed: int
    env_config: Mapping[str, float | int]
    threat: ThreatCar | None = None


def family_point(target: Target, params: Mapping[str, object]) -> FamilyPoint:
    """The scenario of one (checked) point of a family target's space."""
    if not target.is_family:
        raise ValueError(f"target {target} is a battery target, not a highway-env family")
    p = check_params(target, params)
    traffic = {q.name: (int(p[q.name]) if q.integer else p[q.name]) for q in TRAFFIC.get(target, ())}
    threat = None
    if target is Target.INTERSECTION_THREAT:
        approach, speed = int(p["threat_from"]), p["threat_speed"]
        start = max(APPROACH_LENGTH - speed * p["threat_arrival"], 0.0)
        threat = ThreatCar(approach, (approach + int(p["threat_exit"])) % 4, start, speed)
    seed = FALSIFY_SEED_OFFSET + int(p["scenario"])
    return FamilyPoint(target.family, LEVELS[int(p["visibility"])], seed, traffic, threat)
