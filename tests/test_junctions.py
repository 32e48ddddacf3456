"""shield.filter.junctions and the crossing rule's yield at a junction's entry, by hand.

The map: a plain crossing. Approaches ``s`` (north-bound, x = 0, y from -100 to -10) and ``w``
(east-bound, y = 0, x from -100 to -10); inside the junction ``n`` (x = 0, y from -10 to 10)
and ``e`` (y = 0, x from -10 to 10), which cross at (0, 0), 10 m from every end; exits ``north``
and ``east``. A ramp ``r`` merges into ``s`` at its end (touching it only there).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from shield import Ego, Objects, Road, Scene, assess
from shield.cri.lanes import Lane, LaneMap
from shield.filter.contracts import ActionKind, ActionSpec, RuleCode, Tick
from shield.filter.deciders import FloorDecider
from shield.filter.junctions import junction_lanes, route_entries
from shield.filter.kinematics import ego_path
from shield.filter.params import ShieldParams
from shield.filter.prediction import map_geometry

SPEC = ActionSpec(ActionKind.CONTINUOUS, accel_index=0, low=np.array([-1.0]), high=np.array([1.0]))
#: the floor and the crossing rule alone (comfort never reached, no headway)
FLOOR_ONLY = ShieldParams(
    comfort_onset=100.0, headway={"aggressive": 0.0, "neutral": 0.0, "conservative": 0.0}
)
ROUTE = ("s", "n", "north")


def crossing() -> LaneMap:
    def lane(lid, a, b, succ=()):
        return Lane(lid, np.array([a, b], dtype=float), 4.0, succ)

    return LaneMap.of(
        [
            lane("s", (0, -100), (0, -10), ("n",)),
            lane("w", (-100, 0), (-10, 0), ("e",)),
            lane("n", (0, -10), (0, 10), ("north",)),
            lane("e", (-10, 0), (10, 0), ("east",)),
            lane("north", (0, 10), (0, 100)),
            lane("east", (10, 0), (100, 0)),
            lane("r", (-30, -60), (0, -10), ("n",)),
        ],
        ROUTE,
    )


def test_junction_lanes_are_the_ones_that_cross_inside():
    # n and e cross 10 m from their ends; s, w, the exits and the ramp only touch at their ends
    assert junction_lanes(crossing()) == frozenset({"n", "e"})


def test_route_entries_by_hand():
    m = crossing()
    assert route_entries(m, ROUTE).tolist() == [90.0]  # the start of n: the end of s, 90 m on
    assert route_entries(m, ("n", "north")).tolist() == []  # already inside: entered
    assert route_entries(m, ("w", "e", "east")).tolist() == [90.0]
    # the decision reads them through the map's cached geometry: the same values, computed once
    g = map_geometry(m)
    assert g.route_entries(ROUTE).tolist() == [90.0]
    assert g.route_entries(ROUTE) is g.route_entries(ROUTE)


def scene(objs, v=10.0, y=-60.0):
    return Scene(
        Ego(0.0, y, math.pi / 2, v),
        Road(15.0, 1, 4.0),
        Objects.from_records(objs),
        lane_map=crossing(),
    )


def test_the_path_carries_the_entry_only_when_switched_on():
    on = ShieldParams(entry_yield_decel=3.0)
    assert ego_path(scene([]), 0.0, on, 8.0).entries.tolist() == [50.0]  # y = -10, 50 m ahead
    assert ego_path(scene([]), 0.0, ShieldParams(), 8.0).entries.size == 0


#: a slow crossing car 6 m left of the ego's path, on ``e``, 60 m ahead: in the path from
#: (6 - 3.8) / 1 = 2.2 s until after the horizon (exit unknown), so a yield means stopping
SLOW_CROSSER = [{"x": -6.0, "y": 0.0, "vx": 1.0, "vy": 0.0, "heading": 0.0, "width": 2.0, "length": 5.0}]


def decide(params, objs=SLOW_CROSSER, v=10.0, y=-60.0):
    s = scene(objs, v, y)
    return FloorDecider(params).decide(Tick(s, assess(s), SPEC, 0.1, 0, None, None))


def test_a_yield_stops_the_ego_at_the_junction_entry_instead_of_inside():
    # the zone's front 60 - 3.5 = 56.5 m ahead: stopping yield_gap 2 m before it needs
    # 10^2 / (2 * 54.5) = 0.917 m/s^2; the ego's front at the entry (50 - 2.5 = 47.5 m) needs
    # 10^2 / (2 * 47.5) = 1.053 m/s^2
    zone = decide(replace(FLOOR_ONLY, entry_yield_decel=0.0))
    assert zone.code == RuleCode.YIELD and zone.a_high == pytest.approx(-100.0 / 109.0)
    line = decide(replace(FLOOR_ONLY, entry_yield_decel=3.0))
    assert line.code == RuleCode.YIELD and line.a_high == pytest.approx(-100.0 / 95.0)
    assert "junction's entry" in line.reason
    # more than entry_yield_decel allows (1.0 < 1.053): too late for the entry, the zone's yield
    late = decide(replace(FLOOR_ONLY, entry_yield_decel=1.0))
    assert late.a_high == pytest.approx(-100.0 / 109.0)


def test_a_slow_ego_at_the_entry_holds_there():
    # stopped with its front 0.5 m before the entry (centre at y = -12.5 - 0.5 = -13): the zone
    # (3.5 m before the crossing car's centre line) is 9.5 m ahead, but the ego holds at the
    # entry: no acceleration (the zone's yield alone: nothing binds at standstill)
    p = replace(FLOOR_ONLY, entry_yield_decel=3.0)
    e = decide(p, v=0.0, y=-13.0)
    assert e.code == RuleCode.YIELD and e.a_high == 0.0
    off = decide(replace(FLOOR_ONLY, entry_yield_decel=0.0), v=0.0, y=-13.0)
    assert off.a_high > 0.0
    # past the entry by more than 1 m (its front 1.5 m past): the zone's yield, as without
    past = decide(p, v=0.0, y=-11.0)
    assert past == decide(replace(FLOOR_ONLY, entry_yield_decel=0.0), v=0.0, y=-11.0)
