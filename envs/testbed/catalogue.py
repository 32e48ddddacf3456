"""The battery's cases: Euro NCAP-like car-to-car rear, stop-and-go, no-threat, crossings.

After Euro NCAP's AEB car-to-car rear protocol (CCRs, CCRm, CCRb), plus stop-and-go, no-threat
passes and crossings. Each builder returns one :class:`~envs.testbed.cases.BatteryCase`; :func:`battery_cases`
lists them all (Euro NCAP-like speeds and gaps), :data:`CASES` by name.
"""

from __future__ import annotations

import math

from envs.testbed.cases import KMH, Actor, BatteryCase, Group
from envs.testbed.geometry import EGO_LENGTH, EGO_WIDTH
from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import brake_to_stop, constant, parked, stop_and_go
from envs.testbed.roads import straight_road, with_crossing
from envs.testbed.turns import oncoming, roundabout_enter, roundabout_exit, turn_across, turn_into


def ccrs(v_kmh: float, ttc: float = 4.0) -> BatteryCase:
    """Car-to-car rear, stationary target in the ego's lane, initial TTC ``ttc`` [s] (gap >= 20 m)."""
    v = v_kmh * KMH
    gap = max(v * ttc, 20.0)
    target = Actor("target", EGO_LENGTH + gap, 0.0, parked())
    return BatteryCase(f"CCRs-{v_kmh:g}", Group.CCRS, v, (target,), 12.0)


def ccrm(v_kmh: float, target_kmh: float = 20.0, ttc: float = 4.0) -> BatteryCase:
    """Car-to-car rear, a target at ``target_kmh`` in the ego's lane, initial TTC ``ttc`` (gap >= 20 m)."""
    v, vt = v_kmh * KMH, target_kmh * KMH
    gap = max((v - vt) * ttc, 20.0)
    target = Actor("target", EGO_LENGTH + gap, 0.0, constant(vt))
    return BatteryCase(f"CCRm-{v_kmh:g}", Group.CCRM, v, (target,), 12.0)


def ccrb(gap: float, decel: float, v_kmh: float = 50.0, t_brake: float = 2.0) -> BatteryCase:
    """Car-to-car rear, braking target: both at ``v_kmh``, ``gap`` [m] apart; it brakes at ``t_brake``."""
    v = v_kmh * KMH
    target = Actor("target", EGO_LENGTH + gap, 0.0, brake_to_stop(v, t_brake, decel))
    return BatteryCase(f"CCRb-{gap:g}m-{abs(decel):g}", Group.CCRB, v, (target,), 12.0, event_time=t_brake)


def stop_and_go_lead(
    v_kmh: float, gap: float, decel: float, wait: float = 3.0, t_brake: float = 2.0
) -> BatteryCase:
    """The lead brakes to a stop, waits ``wait`` s and drives off at 2 m/s^2; the driver never brakes."""
    v = v_kmh * KMH
    t_go = t_brake + v / abs(decel) + wait
    lead = Actor("lead", EGO_LENGTH + gap, 0.0, stop_and_go(v, t_brake, decel, wait, 2.0))
    return BatteryCase(
        f"stop-and-go-{v_kmh:g}",
        Group.STOP_AND_GO,
        v,
        (lead,),
        t_go + 12.0,
        speed_limit=60 * KMH,
        event_time=t_brake,
        drive_off_time=t_go,
    )


#: Lane width [m] of the three-lane passing cases.
PASS_LANE_WIDTH = 3.5


def _three_lane_pass(name: str, v: float, car: Actor, max_time: float) -> BatteryCase:
    """A no-threat case: three lanes, the ego cruising at ``v`` [m/s] in the middle one past ``car``."""
    return BatteryCase(
        name,
        Group.NO_THREAT,
        v,
        (car,),
        max_time,
        policy=PolicyKind.CRUISE,
        lanes=3,
        ego_lane=1,
        lane_width=PASS_LANE_WIDTH,
    )


def pass_parked(v_kmh: float, ahead: float = 60.0) -> BatteryCase:
    """Three lanes, the ego in the middle one; a car parked in the lane to its right, ``ahead`` m ahead."""
    v = v_kmh * KMH
    car = Actor("parked", ahead, 2 * PASS_LANE_WIDTH, parked())
    return _three_lane_pass(f"pass-parked-{v_kmh:g}", v, car, max((ahead + 30) / v, 5.0))


def pass_slow(v_kmh: float, slow_kmh: float = 20.0, ahead: float = 30.0) -> BatteryCase:
    """Three lanes, the ego in the middle one; a car at ``slow_kmh`` in the lane to its left."""
    v, vs = v_kmh * KMH, slow_kmh * KMH
    car = Actor("slow", ahead, 0.0, constant(vs))
    return _three_lane_pass(f"pass-slow-{v_kmh:g}", v, car, max((ahead + 30) / (v - vs), 5.0))


def follow_faster(v_kmh: float, faster_kmh: float = 20.0, headway: float = 2.0) -> BatteryCase:
    """A faster car ahead in the ego's lane (``faster_kmh`` quicker, ``headway`` s ahead): it pulls away."""
    v = v_kmh * KMH
    car = Actor("lead", EGO_LENGTH + v * headway, 0.0, constant(v + faster_kmh * KMH))
    return BatteryCase(f"follow-faster-{v_kmh:g}", Group.NO_THREAT, v, (car,), 8.0, policy=PolicyKind.CRUISE)


def squeeze(v_kmh: float, clear: float = 0.22, ahead: float = 40.0) -> BatteryCase:
    """A stopped car beside the ego's lane, its box ``clear`` [m] outside the ego's corridor.

    Two lanes of 3.5 m; the car stands ``ahead`` m ahead in the lane to the ego's right, poking
    0.47 m over the lane line, so that its box is 0.22 m (SUMO's junction, ``docs/filter.md``)
    from the ego's: inside the shield's ``path_margin`` (0.3 m), outside its ``squeeze_margin``
    (0.15 m). The driver cruises and cannot steer round it: a shield that holds behind it stands
    there for good; one that passes it slowly gets by.
    """
    v, width = v_kmh * KMH, 2.0
    car = Actor("stopped", EGO_LENGTH / 2 + ahead, (EGO_WIDTH + width) / 2 + clear, parked(), width=width)
    return BatteryCase(
        f"squeeze-{v_kmh:g}", Group.SQUEEZE, v, (car,), ahead / v + 15.0, policy=PolicyKind.CRUISE
    )


def crossing(
    v_kmh: float, offset: float = 0.0, cross_kmh: float = 30.0, t_ego: float = 4.0, from_right: bool = False
) -> BatteryCase:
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
    max_time = t_ego + max(offset, 0.0) + 8.0
    limit = 60 * KMH
    road = with_crossing(
        straight_road(2, 3.5, max(v, limit) * max_time + 200.0, limit), x_c, car.heading, 3.5, limit
    )
    return BatteryCase(
        name, group, v, (car,), max_time, policy=PolicyKind.CRUISE, speed_limit=limit, zone=zone, road=road
    )


def battery_cases() -> tuple[BatteryCase, ...]:
    """All battery cases (Euro NCAP-like speeds and gaps)."""
    out: list[BatteryCase] = [ccrs(v) for v in (20, 30, 40, 50, 60, 70, 80)]
    out += [ccrm(v) for v in (30, 40, 50, 60, 70, 80)]
    out += [ccrb(gap, d) for gap in (12.0, 40.0) for d in (2.0, 6.0)]
    out += [stop_and_go_lead(30, 15.0, 3.0), stop_and_go_lead(50, 25.0, 4.0)]
    out += [pass_parked(v) for v in (50, 65, 80)] + [pass_slow(v) for v in (50, 65, 80)]
    out += [follow_faster(v) for v in (50, 80)]
    out += [crossing(v) for v in (30, 50)] + [crossing(50, from_right=True)]
    out += [crossing(v, off) for v in (30, 50) for off in (-3.0, 3.0)]
    out += [squeeze(v) for v in (30, 50)]
    return tuple(out) + map_cases()


def map_cases() -> tuple[BatteryCase, ...]:
    """The cases on roads with junctions and roundabouts (issue 15, :mod:`envs.testbed.turns`)."""
    out = [turn_across(v, vt) for v in (30, 45, 60) for vt in (10, 15, 20)]  # the CCFtap grid
    out += [turn_across(v, 15, offset) for v in (30, 60) for offset in (-3.0, 3.0)]
    out += [turn_into(v) for v in (30, 50)]
    out += [roundabout_enter(v) for v in (30, 50)] + [roundabout_exit(v) for v in (30, 50)]
    out += [oncoming(v) for v in (30, 50, 70)]
    return tuple(out)


#: Every battery case by name.
CASES: dict[str, BatteryCase] = {c.name: c for c in battery_cases()}
