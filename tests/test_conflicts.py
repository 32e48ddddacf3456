"""Issue 15's rules on hand-built scenes: sight, passes into oncoming lanes, the paper's modes
alone, and interventions told apart (safety or comfort).

Geometry as in tests/test_envelope.py: the ego at the origin heading along +x, 5 m x 2 m
bodies, ``accel_limits = (-9, 3)`` (full braking 9 m/s^2). The two-way map: the ego's lane
``east`` along y = 0, the oncoming lane ``west`` along y = 4 (positive lateral).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shield import Ego, Objects, Road, Scene, assess
from shield.cri.lanes import Lane, LaneMap
from shield.filter.apply import decision_intervention
from shield.filter.contracts import (
    ActionKind,
    ActionSpec,
    Envelope,
    InterventionKind,
    RuleCode,
    ShieldKind,
    Tick,
)
from shield.filter.deciders import FloorDecider, PaperModesDecider, make_decider
from shield.filter.params import ShieldParams

SPEC = ActionSpec(ActionKind.CONTINUOUS, accel_index=0, low=np.array([-1.0]), high=np.array([1.0]))
TWO_WAY = LaneMap.of(
    [
        Lane("east", np.array([[-500.0, 0.0], [500.0, 0.0]]), 4.0),
        Lane("west", np.array([[500.0, 4.0], [-500.0, 4.0]]), 4.0),
    ],
    ("east",),
)


def car(x, y, vx=0.0, vy=0.0, heading=0.0):
    return {"x": x, "y": y, "vx": vx, "vy": vy, "heading": heading}


def decide(objs, v=20.0, decider=FloorDecider, lane_change=0, sight=None, lane_map=None, params=None):
    s = Scene(
        Ego(0.0, 0.0, 0.0, v),
        Road(25.0, 2, 4.0),
        Objects.from_records(objs),
        time=0.0,
        lane_map=lane_map,
        sight=sight,
    )
    return decider(params).decide(Tick(s, assess(s), SPEC, 0.1, lane_change))


# --- sight: assured clear distance ahead -----------------------------------------------------


@pytest.mark.parametrize(
    ("v", "code", "a_high"),
    [
        # sight 35 m: room 35 - 2.5 - 2 = 30.5 m. 20 m/s needs 400 / 61 = 6.557 m/s^2 > 0.7 * 9 =
        # 6.3: slow down, at 6.557 - 6.3 + 0.5 m/s^2
        (20.0, RuleCode.SIGHT, -(400.0 / 61.0 - 6.3 + 0.5)),
        # 17 m/s: 289 / 61 = 4.738 > 0.7 * 6.3 = 4.41 (floor_caution): no acceleration
        (17.0, RuleCode.SIGHT, 0.0),
        # 15 m/s: 225 / 61 = 3.689: nothing (the floor's neutral comfort cap of 2 m/s^2)
        (15.0, RuleCode.COMFORT, 2.0),
    ],
)
def test_stopping_distance_kept_within_sight(v, code, a_high):
    e = decide([], v=v, sight=35.0)
    assert e.code == code and e.a_high == pytest.approx(a_high)
    assert decide([], v=v).code == RuleCode.COMFORT  # no sight distance: no sight rule


# --- passes into the oncoming lane -------------------------------------------------------------


def test_pass_refused_while_an_oncoming_car_would_meet_the_ego():
    # oncoming at 20 m/s, 250 m ahead in the lane to pass into: they meet in about
    # (250 - 5) / 40 = 6.1 s < pass_time 8 s (its time to contact, 6.1 s, is above lane_ttc 3 s)
    near = [car(250.0, 4.0, vx=-20.0, heading=math.pi)]
    e = decide(near, lane_change=+1, lane_map=TWO_WAY)
    assert not e.lane_change_positive and e.lane_code == RuleCode.LANE_BLOCKED
    # 400 m ahead: (400 - 5) / 40 = 9.9 s: the pass is allowed
    far = [car(400.0, 4.0, vx=-20.0, heading=math.pi)]
    assert decide(far, lane_change=+1, lane_map=TWO_WAY).lane_change_positive


def test_pass_refused_beyond_sight():
    # nothing seen, but the sight distance (150 m) is short of (20 + 25) * 8 = 360 m: an unseen
    # oncoming car at the speed limit could meet the ego during the pass
    e = decide([], lane_change=+1, lane_map=TWO_WAY, sight=150.0)
    assert not e.lane_change_positive and e.lane_code == RuleCode.SIGHT
    # the same change toward a lane in the ego's own direction is not a pass: allowed
    same_way = LaneMap.of(
        [
            Lane("east", np.array([[-500.0, 0.0], [500.0, 0.0]]), 4.0),
            Lane("east2", np.array([[-500.0, 4.0], [500.0, 4.0]]), 4.0),
        ],
        ("east",),
    )
    assert decide([], lane_change=+1, lane_map=same_way, sight=150.0).lane_change_positive
    # with 400 m of sight the pass is allowed
    assert decide([], lane_change=+1, lane_map=TWO_WAY, sight=400.0).lane_change_positive


@pytest.mark.parametrize(
    "v, sight, allowed",
    [
        # an unseen car just beyond the sight behind, at the speed limit (25 m/s), needs
        # (sight - 2.5 - 2) / (25 - v): 30.5 / 15 = 2.03 s < lane_ttc 3 s: refused
        (10.0, 35.0, False),
        # 30.5 / 5 = 6.1 s: allowed; 55.5 / 15 = 3.7 s: allowed
        (20.0, 35.0, True),
        (10.0, 60.0, True),
        # no sight distance in the scene: nothing unseen to assume
        (10.0, None, True),
    ],
)
def test_lane_change_refused_when_unseen_traffic_behind_could_reach_the_ego(v, sight, allowed):
    e = decide([], v=v, lane_change=+1, sight=sight)
    assert e.lane_change_positive is allowed
    if not allowed:
        assert e.lane_code == RuleCode.SIGHT and "traffic behind beyond sight" in e.reason
    # switched off (unseen_speed 0): the gate checks only what it sees
    off = ShieldParams(unseen_speed=0.0)
    assert decide([], v=v, lane_change=+1, sight=sight, params=off).lane_change_positive


def test_pass_refused_beyond_sight_where_the_oncoming_lane_overlaps_a_forward_one():
    # highway-env's two-way road: the oncoming lane lies on top of a forward lane (listed first),
    # so the lane nearest the target point may be the forward one; the oncoming one still counts
    stacked = LaneMap.of(
        [
            Lane("east", np.array([[-500.0, 0.0], [500.0, 0.0]]), 4.0),
            Lane("east2", np.array([[-500.0, 4.0], [500.0, 4.0]]), 4.0),
            Lane("west", np.array([[500.0, 4.0], [-500.0, 4.0]]), 4.0),
        ],
        ("east",),
    )
    e = decide([], lane_change=+1, lane_map=stacked, sight=150.0)
    assert not e.lane_change_positive and e.lane_code == RuleCode.SIGHT
    assert decide([], lane_change=+1, lane_map=stacked, sight=400.0).lane_change_positive


def test_oncoming_car_in_its_own_lane_costs_nothing():
    # 60 m ahead in the oncoming lane at 20 m/s, ego 20 m/s, no lane change asked: no bound
    # beyond the fixed comfort cap (no follow, yield, headway or speed cap)
    e = decide([car(60.0, 4.0, vx=-20.0, heading=math.pi)], lane_map=TWO_WAY)
    assert (e.code, e.a_high) == (RuleCode.COMFORT, 2.0)


# --- the paper's modes alone ---------------------------------------------------------------------


def test_paper_modes_have_no_floor_and_cap_on_risk():
    # a car stopped 30 m ahead at 20 m/s: the floor would brake (400 / 46 = 8.7 m/s^2); the
    # paper's modes alone only follow at their comfortable deceleration
    e = decide([car(35.0, 0.0)], decider=PaperModesDecider)
    assert not {RuleCode.FOLLOW, RuleCode.EMERGENCY} & set(e.codes)
    assert e.a_high >= -ShieldParams().comfort_decel["conservative"]
    assert isinstance(make_decider(ShieldKind.MODES), PaperModesDecider)
    # its caps apply on risk alone (caps_need_conflict off), whatever the params given
    assert make_decider(ShieldKind.MODES, ShieldParams()).params.caps_need_conflict is False


# --- interventions: safety or comfort ---------------------------------------------------------


def test_envelope_cause_reads_the_rule_behind_the_bound():
    e = Envelope(-9.0, -3.0, high_code=RuleCode.FOLLOW, low_code=RuleCode.NONE)
    assert e.cause(lowered=True, raised=False, lane_refused=False) is InterventionKind.SAFETY
    c = Envelope(-9.0, 1.0, high_code=RuleCode.COMFORT)
    assert c.cause(True, False, False) is InterventionKind.COMFORT
    assert c.cause(False, False, True) is InterventionKind.SAFETY  # a refused lane change
    assert c.cause(False, False, False) is InterventionKind.NONE
    r = Envelope(0.0, 1.0, high_code=RuleCode.RATE, low_code=RuleCode.CLEAR)
    assert r.cause(False, True, False) is InterventionKind.SAFETY  # pushed to clear a zone
    assert r.cause(True, False, False) is InterventionKind.COMFORT  # held back by the jerk bound


def test_decision_intervention_on_continuous_actions():
    follow = Envelope(-9.0, -4.5, high_code=RuleCode.FOLLOW)
    # the policy asked +1 (3 m/s^2), got -0.5 (-4.5 m/s^2): lowered by the floor: safety
    kind = decision_intervention(np.array([1.0]), np.array([-0.5]), follow, SPEC, False)
    assert kind is InterventionKind.SAFETY
    cap = Envelope(-9.0, 1.0, high_code=RuleCode.COMFORT)
    kind = decision_intervention(np.array([1.0]), np.array([1.0 / 3.0]), cap, SPEC, False)
    assert kind is InterventionKind.COMFORT
    assert decision_intervention(np.array([0.2]), np.array([0.2]), cap, SPEC, False) is InterventionKind.NONE
