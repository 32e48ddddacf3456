"""The envelope: CRIDecider, FloorDecider and RuleShield on hand-built scenes.

Geometry (as in tests/test_threats.py): the ego at the origin heading along +x, so ``lon = x``
and ``lat = y`` (positive lateral: the right in highway-env); 5 m x 2 m bodies, so an object
with the ego's heading at ``x`` has a bumper gap of ``x - 5`` m. The action spec declares
``accel_limits = (-9, 3)``: full braking 9 m/s^2, so with the default ShieldParams the floor
triggers at 0.5 * 9 = 4.5 m/s^2 needed, the emergency at 0.85 * 9 = 7.65 m/s^2 and "no
acceleration" at 0.7 * 4.5 = 3.15 m/s^2. A stopped car at gap ``g`` needs
``v^2 / (2 (g - 2))`` (tests/test_threats.py checks that formula).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shield.filter.rules as er
from shield import Ego, Objects, Road, Scene, assess
from shield.filter.contracts import ActionKind, ActionSpec, Envelope, Mode, RuleCode, ShieldKind, Tick
from shield.filter.deciders import CRIDecider, FloorDecider, make_decider
from shield.filter.modes import Directions, ModeSelector
from shield.filter.params import RuleParams, ShieldParams
from shield.filter.rule_shield import RuleShield
from shield.filter.rules import EnvelopeBuilder, RateLimit

SPEC = ActionSpec(ActionKind.CONTINUOUS, accel_index=0, low=np.array([-1.0]), high=np.array([1.0]))
#: comfort rules switched off (never reached onset, no headway), so the floor alone binds
FLOOR_ONLY = ShieldParams(
    comfort_onset=100.0, headway={"aggressive": 0.0, "neutral": 0.0, "conservative": 0.0}
)
#: every tick is conservative (thresholds 0) / neutral, whatever the risk
#: (with the modes' caps applying on risk alone, as in the paper: ``caps_need_conflict`` off)
ALWAYS_CONSERVATIVE = ShieldParams(neutral_front=0.0, conservative_front=0.0, caps_need_conflict=False)
ALWAYS_NEUTRAL = ShieldParams(
    neutral_front=0.0, conservative_front=2.0, conservative_cri=5.0, caps_need_conflict=False
)


def car(x, y, vx=0.0, vy=0.0, heading=0.0, width=2.0, length=5.0):
    return {"x": x, "y": y, "vx": vx, "vy": vy, "heading": heading, "width": width, "length": length}


def scene(objs, v=20.0, t=None, heading=0.0):
    return Scene(Ego(0.0, 0.0, heading, v), Road(30.0, 3, 4.0), Objects.from_records(objs), time=t)


def tick(s, dt=0.1, lane_change=0, spec=SPEC, accel=None):
    return Tick(s, assess(s), spec, dt, lane_change, None, accel)


def decide(objs, v=20.0, decider=CRIDecider, params=None, **kw):
    return decider(params).decide(tick(scene(objs, v), **kw))


def stopped_at(gap):
    return [car(gap + 5.0, 0.0)]


# --- the kinematic floor: a stopped car ahead at decreasing gaps ---------------------------


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_stopped_car_far_ahead_nothing_binds(decider):
    # gap 210 m at 20 m/s: 400 / (2 * 208) = 0.96 m/s^2 needed, below every trigger
    e = decide(stopped_at(210.0), decider=decider)
    assert e.a_low == -9.0
    if decider is CRIDecider:  # aggressive cap 4 m/s^2 is above the declared 3
        assert (e.code, e.a_high, e.mode, e.codes) == (RuleCode.NONE, 3.0, Mode.AGGRESSIVE, ())
    else:  # the floor's fixed (neutral) comfort cap of 2 m/s^2
        assert (e.code, e.a_high, e.mode) == (RuleCode.COMFORT, 2.0, Mode.FIXED)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_stopped_car_no_acceleration_band(decider):
    # gap 60 m: 400 / (2 * 58) = 3.448 m/s^2, in [3.15, 4.5): no acceleration (floor_caution)
    e = decide(stopped_at(60.0), decider=decider, params=FLOOR_ONLY)
    assert (e.code, e.a_high, e.a_low) == (RuleCode.FOLLOW, 0.0, -9.0)
    # with the comfort rules on, the floor still binds first; the headway rule then brakes
    # at most the comfort deceleration (2 aggressive / 2.5 neutral)
    e = decide(stopped_at(60.0), decider=decider)
    assert e.code == RuleCode.FOLLOW and RuleCode.HEADWAY in e.codes
    assert e.a_high == (-2.0 if decider is CRIDecider else -2.5)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_stopped_car_follow_braking(decider):
    # gap 40 m: 400 / 76 = 5.263 m/s^2 in [4.5, 7.65): brake with 1.1 * 5.263 = 5.789 m/s^2
    e = decide(stopped_at(40.0), decider=decider)
    assert e.code == RuleCode.FOLLOW and e.braking
    assert e.a_high == pytest.approx(-1.1 * 400.0 / 76.0, rel=1e-12)
    assert e.a_low == -9.0


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_stopped_car_emergency(decider):
    # gap 27 m: 400 / 50 = 8 m/s^2 >= 7.65: full braking, a_low = a_high = -9
    e = decide(stopped_at(27.0), decider=decider)
    assert (e.code, e.a_high, e.a_low) == (RuleCode.EMERGENCY, -9.0, -9.0)


def test_follow_braking_is_capped_at_full_braking():
    # 1.1 * a_req above 9 is not possible: gap 29 m needs 400 / 54 = 7.41 m/s^2 -> 8.15
    # (below 9); with emergency_fraction 1.0, gap 25.2 m needs 400 / 46.4 = 8.62 -> 9.0
    p = ShieldParams(emergency_fraction=1.0)
    assert decide(stopped_at(29.0), params=p).a_high == pytest.approx(-1.1 * 400.0 / 54.0)
    e = decide(stopped_at(25.2), params=p)
    assert e.code == RuleCode.FOLLOW and e.a_high == -9.0


def test_lead_pulling_away_only_stops_acceleration():
    # lead at 25 m/s (faster than the ego's 20 + 0.5), gap 10 m: if it braked at 6 m/s^2,
    # room = 10 - 2 + 25^2 / 12 = 60.08 m, 400 / 120.17 = 3.33 m/s^2 >= 3.15: no acceleration
    e = decide([car(15.0, 0.0, vx=25.0)], decider=FloorDecider, params=FLOOR_ONLY)
    assert (e.code, e.a_high) == (RuleCode.FOLLOW, 0.0)
    # at 21 m/s and gap 3 m: 400 / (2 (1 + 441 / 12)) = 5.30 m/s^2 would be follow braking, but
    # the room grows every tick: only no acceleration
    e = decide([car(8.0, 0.0, vx=21.0)], decider=FloorDecider, params=FLOOR_ONLY)
    assert (e.code, e.a_high) == (RuleCode.FOLLOW, 0.0)
    # at 30 m/s, gap 5 m: room = 3 + 900 / 12 = 78 m, 400 / 156 = 2.56 < 3.15: nothing
    e = decide([car(10.0, 0.0, vx=30.0)], decider=FloorDecider, params=FLOOR_ONLY)
    assert (e.code, e.a_high) == (RuleCode.COMFORT, 2.0)


def test_a_lead_pulls_away_only_beyond_its_velocity_uncertainty():
    # the lead at 21 m/s, gap 3 m (above): 5.30 m/s^2 if it braked. Seen with 0.35 m/s of
    # velocity uncertainty it must be faster by 0.5 + 2 * 0.35 = 1.2 m/s to pull away: 1 m/s is
    # not enough, so the floor brakes (1.1 * 400 / (2 (1 + 441 / 12)) = 5.83 m/s^2)
    s = scene([car(8.0, 0.0, vx=21.0)])
    need = 400.0 / (2.0 * (1.0 + 441.0 / 12.0))
    e = FloorDecider(FLOOR_ONLY).decide(replace(tick(s), object_velocity_std=np.array([0.35])))
    assert e.code == RuleCode.FOLLOW and e.a_high == pytest.approx(-1.1 * need, rel=1e-12)
    # 0.2 m/s of uncertainty: 0.5 + 0.4 = 0.9 < 1 m/s, it pulls away (no acceleration only)
    e = FloorDecider(FLOOR_ONLY).decide(replace(tick(s), object_velocity_std=np.array([0.2])))
    assert (e.code, e.a_high) == (RuleCode.FOLLOW, 0.0)
    # opening_std_k 0: the uncertainty is not read
    p = replace(FLOOR_ONLY, opening_std_k=0.0)
    e = FloorDecider(p).decide(replace(tick(s), object_velocity_std=np.array([0.35])))
    assert (e.code, e.a_high) == (RuleCode.FOLLOW, 0.0)


def test_stopped_ego_behind_stopped_car_holds():
    # "A stopped ego behind a stopped object holds (no creeping)" (envelope_rules docstring):
    # ego at 0 m/s, a stopped car 2.5 m ahead (0.5 m more than standstill_gap): no acceleration
    for decider in (CRIDecider, FloorDecider):
        e = decide(stopped_at(2.5), v=0.0, decider=decider)
        assert e.a_high <= 0.0, (decider.__name__, e)


def test_nearly_stopped_ego_may_pull_away_behind_a_lead_that_drives_off():
    # ego at 0.03 m/s, the lead 20 m ahead driving off at 10 m/s: nothing needs braking
    # (0.03^2 / (2 (20 - 2 + 100 / 12)) ~ 2e-5 m/s^2), the road ahead is clear: the ego
    # must be allowed to accelerate (issue 7: moving again once the road ahead is clear)
    for decider in (CRIDecider, FloorDecider):
        e = decide([car(25.0, 0.0, vx=10.0)], v=0.03, decider=decider)
        assert e.a_high > 0.0, (decider.__name__, e)


def test_nearly_stopped_ego_is_not_held_by_a_stopped_car_far_ahead():
    # ego at 0.03 m/s, a stopped car 100 m ahead: 0.03^2 / (2 * 98) ~ 5e-6 m/s^2 needed;
    # "holds" is for an ego stopped *behind* a stopped object, not 100 m from it
    for decider in (CRIDecider, FloorDecider):
        e = decide(stopped_at(100.0), v=0.03, decider=decider)
        assert e.a_high > 0.0, (decider.__name__, e)


def test_curvature_from_the_heading_change_puts_a_car_on_the_arc_in_the_path():
    # tick 1 heading 0, tick 2 heading 0.02 rad, 20 m/s, dt 0.1 s: kappa = 0.02 / (20 * 0.1)
    # = 0.01 1/m; a stopped car 40 m ahead along the new heading and 8 m to the side
    # (0.01 * 40^2 / 2 = 8 m: on the arc). gap 35 m: 400 / 66 = 6.06 m/s^2: follow.
    h = 0.02
    c, s = math.cos(h), math.sin(h)
    on_arc = car(40 * c - 8 * s, 40 * s + 8 * c, heading=h)
    d = FloorDecider(FLOOR_ONLY)
    d.decide(tick(scene([car(40.0, 8.0)], 20.0, t=0.0, heading=0.0)))
    e = d.decide(tick(scene([on_arc], 20.0, t=0.1, heading=h)))
    assert e.code == RuleCode.FOLLOW
    # driving straight the same car (two lanes over) binds nothing but the comfort cap
    d = FloorDecider(FLOOR_ONLY)
    d.decide(tick(scene([car(40.0, 8.0)], 20.0, t=0.0)))
    e = d.decide(tick(scene([car(40.0, 8.0)], 20.0, t=0.1)))
    assert e.code == RuleCode.COMFORT and e.a_high == 2.0


# --- the jerk bound -----------------------------------------------------------------------


def test_rate_limit_falling_and_rising():
    # FloorDecider, dt 0.1 s: jerk_brake 10 -> 1 m/s^2 per tick, jerk_release 5 -> 0.5
    d = FloorDecider(FLOOR_ONLY)
    his = [d.decide(tick(scene(stopped_at(210.0), 20.0, t=0.0))).a_high]  # 2.0 (comfort cap)
    follow = None
    for k in range(1, 8):  # the same car at 40 m: 5.789 m/s^2 wanted
        follow = d.decide(tick(scene(stopped_at(40.0), 20.0, t=0.1 * k)))
        his.append(follow.a_high)
    # falling: from min(prev, 0.5) down by 1 per tick: 0.5 - 1 = -0.5, -1.5, ..., -5.5, then
    # the target -5.789
    assert his == pytest.approx([2.0, -0.5, -1.5, -2.5, -3.5, -4.5, -5.5, -1.1 * 400 / 76])
    assert follow.code == RuleCode.FOLLOW and RuleCode.RATE not in follow.codes
    held = FloorDecider(FLOOR_ONLY)
    held.decide(tick(scene(stopped_at(210.0), 20.0, t=0.0)))
    e = held.decide(tick(scene(stopped_at(40.0), 20.0, t=0.1)))
    assert e.code == RuleCode.FOLLOW and e.codes[-1] == RuleCode.RATE  # held back, same code
    # rising: the road clears; releasing the brake is free up to 0, then up by 0.5 per tick
    # until the comfort cap 2.0: 0.5, 1.0, 1.5, 2.0, 2.0
    rise = [d.decide(tick(scene([], 20.0, t=0.8 + 0.1 * k))).a_high for k in range(5)]
    assert rise == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.0])


def test_emergency_is_not_rate_limited():
    d = FloorDecider(FLOOR_ONLY)
    d.decide(tick(scene(stopped_at(210.0), 20.0, t=0.0)))
    e = d.decide(tick(scene(stopped_at(27.0), 20.0, t=0.1)))
    assert (e.code, e.a_high) == (RuleCode.EMERGENCY, -9.0)


def test_rate_limit_unit():
    r = RateLimit(ShieldParams())
    env = lambda hi, lo=-9.0: Envelope(a_low=lo, a_high=hi)  # noqa: E731
    assert r.apply(env(0.4), 0.1, False).a_high == 0.4  # the first tick: as asked
    assert r.apply(env(-5.0), 0.1, False).a_high == pytest.approx(0.4 - 1.0)  # -0.6
    assert r.apply(env(-5.0), 0.2, False).a_high == pytest.approx(-0.6 - 2.0)  # dt 0.2: -2.6
    # rising from below 0: free up to 0, then 0.5 per 0.1 s: 0 + 0.5
    assert r.apply(env(3.0), 0.1, False).a_high == pytest.approx(0.5)
    assert r.apply(env(3.0), 0.1, False).a_high == pytest.approx(1.0)
    assert r.apply(env(-1.0), 0.1, False).a_high == pytest.approx(-0.5)  # min(1, 0.5) - 1
    assert r.apply(env(-0.2), 0.1, False).a_high == -0.2  # rising while below 0: at once
    assert r.apply(env(-8.0), 0.1, True).a_high == -8.0  # emergency: at once
    r.apply(env(2.0), 0.1, False)
    assert r.apply(env(-8.0), 0.0, False).a_high == -8.0  # dt 0: no bound
    # never below the envelope's lower bound: a_low 1.0 (clearing) beats the slow release
    r.reset()
    r.apply(env(-8.0), 0.1, False)
    e = r.apply(env(2.0, lo=1.0), 0.1, False)
    assert e.a_high == 1.0 and e.a_low <= e.a_high


# --- risk out of the path: only a speed cap ----------------------------------------------


def test_parked_car_in_the_next_lane_never_brakes_beyond_the_speed_cap():
    # 22 m/s past a parked car 4 m to the right, from 80 m ahead to 52 m behind, 10 Hz
    for kind in (ShieldKind.CRI, ShieldKind.FLOOR, ShieldKind.RULE):
        d = make_decider(kind)
        highs, codes = [], set()
        for i in range(60):
            e = d.decide(tick(scene([car(80.0 - 2.2 * i, 4.0)], 22.0, t=0.1 * i)))
            assert e.a_low <= e.a_high
            highs.append(e.a_high)
            codes |= set(e.codes)
        assert min(highs) >= -ShieldParams().speed_cap_decel, (kind, min(highs))
        assert not codes & {RuleCode.FOLLOW, RuleCode.EMERGENCY, RuleCode.HEADWAY}, kind
        if kind == ShieldKind.CRI:  # no hypothesis of it meets the ego's path: no cap at all
            assert not codes & {RuleCode.SPEED_CAP, RuleCode.COMFORT} and min(highs) == 3.0
    # with the paper's caps on risk alone the CRI sees it: conservative, the speed cap binds
    d = CRIDecider(ShieldParams(caps_need_conflict=False))
    highs, codes = [], set()
    for i in range(60):
        e = d.decide(tick(scene([car(80.0 - 2.2 * i, 4.0)], 22.0, t=0.1 * i)))
        highs.append(e.a_high)
        codes |= set(e.codes)
    assert RuleCode.SPEED_CAP in codes and min(highs) == -1.0


def test_caps_only_while_something_conflicts():
    # conservative whatever the risk, but nothing meets the ego's path: no cap (issue 15)
    d = CRIDecider(replace(ALWAYS_CONSERVATIVE, caps_need_conflict=True))
    e = d.decide(tick(scene([], 20.0, t=0.0), dt=1.0))
    assert e.mode == Mode.CONSERVATIVE and (e.code, e.a_high) == (RuleCode.NONE, 3.0)
    # a lead in the path is the floor's and the headway rule's: no cap for it (gap 60 m, 18 m/s)
    e = d.decide(tick(scene([car(65.0, 0.0, vx=18.0)], 20.0, t=1.0), dt=1.0))
    assert (e.code, e.a_high) == (RuleCode.NONE, 3.0)
    # a car in the next lane 60 m ahead cutting in at 1.5 m/s (in the path within 1.5 s):
    # the conservative speed cap of 0.95 * 20 = 19 m/s applies
    cut_in = car(65.0, 4.0, vx=18.0, vy=-1.5, heading=math.atan2(-1.5, 18.0))
    e = d.decide(tick(scene([cut_in], 20.0, t=1.5), dt=0.5))
    assert (e.code, e.a_high) == (RuleCode.SPEED_CAP, -1.0)
    # it is gone: the cap goes with it
    e = d.decide(tick(scene([], 20.0, t=2.0), dt=1.0))
    assert (e.code, e.a_high) == (RuleCode.NONE, 3.0)


def test_conservative_speed_cap():
    # conservative from the first tick at 20 m/s: v_cap = (1 - 0.05) * 20 = 19 m/s
    d = CRIDecider(ALWAYS_CONSERVATIVE)
    e = d.decide(tick(scene([], 20.0, t=0.0), dt=1.0))
    assert (e.mode, e.code, e.a_high) == (Mode.CONSERVATIVE, RuleCode.SPEED_CAP, -1.0)
    # 18.9 m/s: within 0.2 m/s below the cap: hold (no acceleration)
    e = d.decide(tick(scene([], 18.9, t=1.0), dt=1.0))
    assert (e.code, e.a_high) == (RuleCode.SPEED_CAP, 0.0)
    # 18 m/s: below the cap: only the conservative acceleration cap of 1 m/s^2
    e = d.decide(tick(scene([], 18.0, t=2.0), dt=1.0))
    assert (e.code, e.a_high) == (RuleCode.COMFORT, 1.0)
    # the cap is from the speed at mode entry, not the current one: 19.5 m/s > 19 again
    e = d.decide(tick(scene([], 19.5, t=3.0), dt=1.0))
    assert e.code == RuleCode.SPEED_CAP and e.a_high < 0
    # a new episode forgets the entry speed: 19.5 m/s is the new entry (cap 18.525)
    d.reset()
    assert d.decide(tick(scene([], 19.5, t=0.0), dt=1.0)).a_high == -1.0
    assert d.decide(tick(scene([], 18.6, t=1.0), dt=1.0)).code == RuleCode.SPEED_CAP  # hold
    assert d.decide(tick(scene([], 18.3, t=2.0), dt=1.0)).code == RuleCode.COMFORT


def test_no_speed_cap_in_aggressive_or_neutral_mode():
    e = decide([], v=25.0, params=ALWAYS_NEUTRAL)
    assert e.mode == Mode.NEUTRAL and (e.code, e.a_high) == (RuleCode.COMFORT, 2.0)


# --- lane changes --------------------------------------------------------------------------

#: a narrow (1 m) vehicle alongside on the right at the ego's speed: current side risk 0.018,
#: below side_block 0.08; with the ego moving toward it at 3 m/s: 0.114. Outside the gap
#: rule's target lane: |5.9 - 4| = 1.9 >= 2 + (1.5 - 2) / 2 = 1.75.
BESIDE_RIGHT = [car(4.0, 5.9, vx=20.0, width=1.0)]
BESIDE_LEFT = [car(4.0, -5.9, vx=20.0, width=1.0)]


def test_prospective_side_risk_blocks_only_the_side_asked(monkeypatch):
    calls = []
    real = er.prospective

    def spy(scene, lateral_speed, params=None):
        calls.append(lateral_speed)
        return real(scene, lateral_speed, params)

    monkeypatch.setattr(er, "prospective", spy)
    d = Directions.for_sectors(8, 67.5)
    a = assess(scene(BESIDE_RIGHT))
    assert a.sectors[d.positive].max() < ShieldParams().side_block  # current: not blocked
    e = decide(BESIDE_RIGHT, lane_change=+1)
    assert not e.lane_change_positive and e.lane_change_negative
    assert e.code == RuleCode.LANE_RISK
    assert calls == [3.0]  # one prospective assessment, toward +, at lane_change_speed
    calls.clear()
    e = decide(BESIDE_RIGHT, lane_change=0)
    assert e.lane_change_positive and e.lane_change_negative and calls == []
    e = decide(BESIDE_RIGHT, lane_change=-1)  # asked for the other side: + not checked
    assert e.lane_change_positive and e.lane_change_negative and calls == [-3.0]
    calls.clear()
    e = decide(BESIDE_LEFT, lane_change=-1)  # mirrored
    assert e.lane_change_positive and not e.lane_change_negative and calls == [-3.0]
    # the kinematic rule alone (FloorDecider) does not see it: allowed
    e = decide(BESIDE_RIGHT, decider=FloorDecider, lane_change=+1)
    assert e.lane_change_positive and e.lane_change_negative


def test_current_side_risk_blocks_without_asking():
    # closing from behind-right at +6 m/s: sector 3 risk 0.15 >= 0.08
    e = decide([car(-10.0, 5.0, vx=26.0)], lane_change=0)
    assert not e.lane_change_positive and e.lane_change_negative
    assert RuleCode.LANE_RISK in e.codes


@pytest.mark.parametrize(
    ("obj", "allowed"),
    [
        # ahead in the right lane at 10 m/s (ego 20): closing 10 m/s; gap 25 m: TTC 2.5 s < 3
        (car(30.0, 4.0, vx=10.0), False),
        # gap 35 m: TTC 3.5 s, gap >= 2 + 0.5 * 20 = 12 m: allowed
        (car(40.0, 4.0, vx=10.0), True),
        # ahead at the ego's speed, gap 10 m < 12 m: too close
        (car(15.0, 4.0, vx=20.0), False),
        # gap 13 m, same speed: allowed
        (car(18.0, 4.0, vx=20.0), True),
        # behind at 30 m/s: closing 10, gap 15 m: TTC 1.5 s
        (car(-20.0, 4.0, vx=30.0), False),
        # behind at 25 m/s: gap 25 m, TTC 5 s
        (car(-30.0, 4.0, vx=25.0), True),
        # two lanes over: not the target lane
        (car(5.0, 8.0, vx=20.0), True),
    ],
)
def test_kinematic_lane_gap_rule(obj, allowed):
    e = decide([obj], decider=FloorDecider, lane_change=+1)
    assert e.lane_change_positive is allowed
    assert e.lane_change_negative  # nothing on the left
    if not allowed:
        assert RuleCode.LANE_BLOCKED in e.codes
    # mirrored to the left lane: the same for the negative side
    m = dict(obj, y=-obj["y"])
    e = decide([m], decider=FloorDecider, lane_change=-1)
    assert e.lane_change_negative is allowed and e.lane_change_positive


# --- steering toward the risk side ---------------------------------------------------------


@pytest.mark.parametrize(
    ("params", "gain"), [(ALWAYS_CONSERVATIVE, 0.3), (ALWAYS_NEUTRAL, 0.6), (None, None)]
)
def test_steering_bound_toward_the_risk_side(params, gain):
    # the only risk: sector 1 (45 deg, right): sin > 0 -> risk side +1
    right = decide(BESIDE_RIGHT, params=params)
    left = decide(BESIDE_LEFT, params=params)
    assert assess(scene(BESIDE_RIGHT)).dominant_sector == 1
    if gain is None:  # aggressive: steer_gain 1.0, no bound
        assert (right.steer_limit, right.risk_side) == (1.0, 0)
        return
    assert (right.steer_limit, right.risk_side) == (gain, +1)
    assert (left.steer_limit, left.risk_side) == (gain, -1)
    assert RuleCode.STEER_BOUND in right.codes
    # no risk: no bound whatever the mode
    e = decide([], params=params)
    assert (e.steer_limit, e.risk_side) == (1.0, 0)


# --- crossing traffic through the decider --------------------------------------------------


def crosser(lon, lat, u_lat):
    return car(lon, lat, vy=u_lat, heading=math.copysign(math.pi / 2, u_lat))


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_yield_to_crossing_car(decider):
    # tests/test_threats.py: let pass at 2 (33.8 - 24.5) / 3.38^2 = 1.628 m/s^2 (ego 10 m/s)
    e = decide([crosser(30.0, -20.0, 10.0)], v=10.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == pytest.approx(-2 * (33.8 - 24.5) / 3.38**2)
    # stop before the zone: 100 / 29 = 3.448 m/s^2
    e = decide([crosser(20.0, -10.0, 4.0)], v=10.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == pytest.approx(-100.0 / 29.0)


def test_clear_crossing_with_acceleration_and_never_stop_inside():
    # can clear with clear_accel 1 m/s^2 (tests/test_threats.py): a_low = 1
    e = decide([crosser(10.0, -26.5, 10.0)], v=10.0, decider=FloorDecider)
    assert e.code == RuleCode.CLEAR and e.a_low == 1.0 and e.a_high >= 1.0
    # inside the crossing car's path at 10 m/s: never brake below 0
    e = decide([crosser(2.0, -10.0, 10.0)], v=10.0, decider=FloorDecider)
    assert e.code == RuleCode.CLEAR and e.a_low == 0.0
    # inside at 1 m/s (< 2 m/s): pull away with clear_accel
    e = decide([crosser(2.0, -10.0, 10.0)], v=1.0, decider=FloorDecider)
    assert e.code == RuleCode.CLEAR and e.a_low == 1.0


def test_too_late_to_yield_clears_the_zone_the_ego_reaches_first():
    # ego 20 m/s; crossing car 12 m to the left, 12 m ahead, at 10 m/s: in the path (its half
    # width 1 + the ego's 1 + path_margin 0.3 + half length... corridor edge at 3.5 + 0.3 m)
    # from (12 - 3.8) / 10 = 0.82 s; the ego reaches the zone's front (12 - 3.5 = 8.5 m) at
    # 0.425 s, first. Stopping 2 m before it (6.5 m) needs 400 / 13 = 30.8 m/s^2 > 9: braking
    # would stop the ego in its path; clear with 1 m/s^2
    e = decide([crosser(12.0, -12.0, 10.0)], v=20.0, decider=FloorDecider)
    assert e.code == RuleCode.CLEAR and e.a_low == 1.0 and RuleCode.YIELD not in e.codes


def test_too_late_to_yield_to_a_car_that_arrives_first_brakes_fully():
    # the same, the car 5 m to the left: in the path from (5 - 3.8) / 10 = 0.12 s, before the
    # ego reaches the zone (0.425 s): accelerating would drive into its side; brake fully
    e = decide([crosser(12.0, -5.0, 10.0)], v=20.0, decider=FloorDecider)
    assert e.code == RuleCode.YIELD and e.a_high == -9.0 and e.jerk_limit is None
    assert RuleCode.CLEAR not in e.codes


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_slow_ego_that_lost_its_yield_gap_brakes_fully(decider):
    # ego 2 m/s (< creep_speed 8); crossing car 5 m ahead, 10 m to the left, at 5 m/s: the
    # zone's front is 5 - 3.5 = 1.5 m ahead, inside yield_gap 2 m (the gap is lost); the car is
    # in the path from (10 - 3.8) / 5 = 1.24 s to (10 + 3.8) / 5 = 2.76 s. Accelerating with
    # clear_accel 1 m/s^2 leaves the zone (back 5 + 3.5 = 8.5 m) only at -2 + sqrt(4 + 17)
    # = 2.58 s > 1.24 s; full braking stops in 4 / 18 = 0.22 m < 1.5 m: brake fully
    objs = [crosser(5.0, -10.0, 5.0)]
    e = decide(objs, v=2.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == -9.0
    # creep_speed 0 (off): the least deceleration to the zone's edge, 2^2 / (2 * 1.5) = 1.333
    # m/s^2 (letting the car pass would need arriving at 2.76 + 1 s, still moving: impossible)
    off = decide(objs, v=2.0, decider=decider, params=ShieldParams(creep_speed=0.0))
    assert off.code == RuleCode.YIELD and off.a_high == pytest.approx(-4.0 / 3.0)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_lost_gap_brakes_fully_at_once_not_ramped(decider):
    # the case above (ego 2 m/s, the zone 1.5 m ahead, full braking stops it in 0.22 m), after a
    # tick that allowed 2 m/s^2: the brake is full at once, no jerk bound. Ramped at jerk_brake
    # (10 m/s^3 from 0.5 m/s^2) it reached only 0.5 - 1.0 = -0.5 m/s^2 this tick, and a tick
    # later stopping short was no longer possible: "too late to yield, clear" into the car
    d = decider(ShieldParams())
    d.rate.apply(Envelope(a_low=-9.0, a_high=2.0), 0.1, False)
    e = d.decide(tick(scene([crosser(5.0, -10.0, 5.0)], 2.0)))
    assert e.code == RuleCode.YIELD and e.a_high == -9.0 and e.jerk_limit is None


def test_below_creep_speed_a_lost_gap_brakes_instead_of_clearing():
    # ego 4.5 m/s (< creep_speed 8); the car 6 m ahead, 10 m to the left, at 5 m/s: the zone's
    # front 6 - 3.5 = 2.5 m; stopping 2 m before it needs 4.5^2 / 1 = 20.25 > 9 m/s^2 (lost);
    # the ego gets there first (2.5 / 4.5 = 0.56 s < 1.24 s), but accelerating with 1 m/s^2
    # leaves the zone (back 9.5 m) only at -4.5 + sqrt(20.25 + 19) = 1.765 s > 1.24 s, while full
    # braking stops it in 4.5^2 / 18 = 1.125 m < 2.5 m: brake fully. With the bound at 3 m/s (the
    # value before falsify v4) it accelerated into the car's path: "too late to yield, clear"
    objs = [crosser(6.0, -10.0, 5.0)]
    e = decide(objs, v=4.5, decider=FloorDecider)
    assert e.code == RuleCode.YIELD and e.a_high == -9.0
    old = decide(objs, v=4.5, decider=FloorDecider, params=ShieldParams(creep_speed=3.0))
    assert old.code == RuleCode.CLEAR and old.a_low == 1.0


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_creep_speed_8_brakes_for_a_gap_lost_at_6_5_m_s(decider):
    # falsify v8's class (a gap lost at 6.1 m/s): ego 6.5 m/s; the car 7 m ahead, 10 m to the
    # left, at 5 m/s (in the path from 1.24 s): the zone's front 7 - 3.5 = 3.5 m; stopping 2 m
    # before it needs 6.5^2 / 3 = 14.1 > 9 m/s^2 (lost); full braking stops in 6.5^2 / 18 =
    # 2.35 m < 3.5 m; accelerating with 1 m/s^2 leaves the zone (back 10.5 m) only at -6.5 +
    # sqrt(42.25 + 21) = 1.45 s > 1.24 s: brake fully. With creep_speed 5 (before v8) the ego,
    # first at the zone (3.5 / 6.5 = 0.54 s), was sent through it: "too late to yield, clear"
    objs = [crosser(7.0, -10.0, 5.0)]
    e = decide(objs, v=6.5, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == -9.0
    old = decide(objs, v=6.5, decider=decider, params=ShieldParams(creep_speed=5.0))
    assert old.code == RuleCode.CLEAR and old.a_low == 1.0


def test_rate_limit_release_override():
    # the upper bound rises from 0 by release * dt: 20 m/s^3 x 0.1 s = 2.0 (jerk_release 5: 0.5)
    r = RateLimit(ShieldParams())
    env = lambda hi: Envelope(a_low=-9.0, a_high=hi)  # noqa: E731
    r.apply(env(0.0), 0.1, False)
    assert r.apply(env(3.0), 0.1, False, release=20.0).a_high == pytest.approx(2.0)
    assert r.apply(env(3.0), 0.1, False).a_high == pytest.approx(2.5)  # then 5 m/s^3 again


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_pull_away_below_pull_away_speed_is_not_ramped_into_a_crawl(decider):
    # nothing around: the envelope is the ego's limits [-9, 5]. Below pull_away_speed (2 m/s)
    # the mode's jerk bound (the CRI shield aggressive: 5 m/s^3; the floor's fixed neutral: 4)
    # is raised to pull_away_jerk (20) and the upper bound rises by 20 m/s^3; at 3 m/s both
    # are the mode's / jerk_release's
    mode_jerk = 5.0 if decider is CRIDecider else 4.0
    for v, jerk, rise in ((1.0, 20.0, 2.0), (3.0, mode_jerk, 0.5)):
        d = decider(ShieldParams())
        d.rate.apply(Envelope(a_low=-9.0, a_high=0.0), 0.1, False)  # the last tick held at 0
        e = d.decide(tick(scene([], v)))
        assert e.jerk_limit == pytest.approx(jerk) and e.a_high == pytest.approx(rise)
    off = decider(ShieldParams(pull_away_speed=0.0))
    off.rate.apply(Envelope(a_low=-9.0, a_high=0.0), 0.1, False)
    e = off.decide(tick(scene([], 1.0)))
    assert e.jerk_limit == pytest.approx(mode_jerk) and e.a_high == pytest.approx(0.5)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_car_still_in_the_path_at_the_horizon_is_yielded_to_by_stopping(decider):
    # a slow car 40 m ahead, 6 m to the left, crossing at 2 m/s: in the path from
    # (6 - 3.8) / 2 = 1.1 s until (6 + 3.8) / 2 = 4.9 s, past the 4 s horizon, so its exit is
    # unknown: stop 2 m before the zone's front (40 - 3.5 = 36.5 m), 10^2 / (2 * 34.5) = 1.449
    # m/s^2. Taking the horizon's end as its exit (t_out = 4 s, off) the yield would time the
    # ego's arrival for 4 + 1 = 5 s, still moving: 2 (10 * 5 - 34.5) / 5^2 = 1.24 m/s^2
    objs = [crosser(40.0, -6.0, 2.0)]
    e = decide(objs, v=10.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == pytest.approx(-100.0 / 69.0)
    off = decide(objs, v=10.0, decider=decider, params=ShieldParams(exit_beyond_horizon=False))
    assert off.code == RuleCode.YIELD and off.a_high == pytest.approx(-1.24)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_yield_needing_emergency_braking_brakes_fully_at_once(decider):
    # a car 10 m to the left, crossing at 4 m/s: in the path from (10 - 3.8) / 4 = 1.55 s; the
    # ego (10 m/s) reaches the zone's front (11.75 - 3.5 = 8.25 m) first, and letting the car
    # pass would need arriving after 3.45 + 1 s, still moving: impossible; stopping 2 m before
    # the zone needs 10^2 / (2 * 6.25) = 8.0 m/s^2 >= emergency_fraction 0.85 * 9 = 7.65:
    # full braking (9), no jerk bound
    objs = [crosser(11.75, -10.0, 4.0)]
    e = decide(objs, v=10.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == -9.0 and e.jerk_limit is None
    # yield_emergency off: the deceleration it needs, with the jerk bound
    off = decide(objs, v=10.0, decider=decider, params=ShieldParams(yield_emergency=False))
    assert off.code == RuleCode.YIELD and off.a_high == pytest.approx(-8.0)
    assert off.jerk_limit is not None
    # below the fraction (the car 13 m ahead: 100 / 15 = 6.67 m/s^2): the need, as before
    e = decide([crosser(13.0, -10.0, 4.0)], v=10.0, decider=decider)
    assert e.code == RuleCode.YIELD and e.a_high == pytest.approx(-100.0 / 15.0)


def test_a_slow_ego_keeping_its_yield_gap_yields_as_before():
    # the car 9 m ahead: the zone's front 5.5 m, stopping 2 m before it needs 4 / 7 = 0.571
    # m/s^2: the gap is kept, the least deceleration stands (creep_speed changes nothing)
    e = decide([crosser(9.0, -10.0, 5.0)], v=2.0, decider=FloorDecider)
    assert e.code == RuleCode.YIELD and e.a_high == pytest.approx(-4.0 / 7.0)


def test_the_modes_caps_stand_aside_while_the_ego_clears_a_zone():
    # always conservative (acceleration cap 1 m/s^2, speed cap 95 % of the speed the mode began
    # at): on an empty road the caps bind (the speed cap: -1 m/s^2 above 19 m/s); clearing the
    # zone of the car above, they do not (capping would hold the ego in the car's path)
    free = decide([], v=20.0, params=ALWAYS_CONSERVATIVE)
    assert free.a_high == -1.0 and free.high_code == RuleCode.SPEED_CAP
    e = decide([crosser(12.0, -12.0, 10.0)], v=20.0, params=ALWAYS_CONSERVATIVE)
    assert e.low_code == RuleCode.CLEAR and e.a_high == SPEC.accel_limits[1] > 1.0
    assert RuleCode.COMFORT not in e.codes and RuleCode.SPEED_CAP not in e.codes


def test_a_crossing_the_ego_reaches_after_it_cleared_caps_the_acceleration():
    # ego 10 m/s; crossing car 30 m ahead, 8 m to the left, at 10 m/s: in the ego's path from
    # (8 - 3.8) / 10 = 0.42 s to (8 + 3.8) / 10 = 1.18 s; the zone's front is 30 - 3.5 = 26.5 m,
    # reached at 2.65 s > 1.18 + conflict_margin 1 = 2.18 s: no conflict at the current speed.
    # Accelerating at more than 2 (26.5 - 10 * 2.18) / 2.18^2 = 1.978 m/s^2 would make one: the
    # cap that keeps a yield that let the car pass from turning into a conflict again
    e = decide([crosser(30.0, -8.0, 10.0)], v=10.0, decider=FloorDecider)
    assert e.high_code == RuleCode.YIELD and e.a_high == pytest.approx(2 * (26.5 - 21.8) / 2.18**2)
    assert not e.braking
    # switched off (stay_behind false): nothing binds without a conflict at the current speed
    off = decide(
        [crosser(30.0, -8.0, 10.0)], v=10.0, decider=FloorDecider, params=ShieldParams(stay_behind=False)
    )
    assert RuleCode.YIELD not in off.codes and off.a_high > e.a_high


def test_crossing_well_ahead_or_behind_does_not_brake():
    for obj in (crosser(60.0, -5.0, 10.0), crosser(10.0, -60.0, 10.0)):
        e = decide([obj], v=10.0, decider=FloorDecider)
        assert not e.braking and RuleCode.YIELD not in e.codes


# --- modes with memory ---------------------------------------------------------------------


EMPTY_A = assess(scene([]))


def fake(front=0.0, cri=0.0, sector=0):
    s = np.zeros(8)
    s[sector] = front
    return replace(EMPTY_A, sectors=s, cri=float(cri))


def test_mode_memory_decays_per_second():
    # front 0.2 at once: conservative; then nothing, 1 s per tick: memory 0.2 * 0.7^k
    m = ModeSelector(ShieldParams(), 8)
    assert m.update(fake(0.2), 1.0) == Mode.CONSERVATIVE
    modes = []
    for k in range(1, 5):
        modes.append(m.update(fake(0.0), 1.0))
        assert m.memory[0] == pytest.approx(0.2 * 0.7**k)
    # 0.14 (>= 0.10), 0.098 and 0.0686 (below 0.10 but >= 0.05: hysteresis keeps it),
    # 0.048 (< 0.05): aggressive
    assert modes == [Mode.CONSERVATIVE] * 3 + [Mode.AGGRESSIVE]


def test_mode_memory_depends_on_time_not_on_tick_count():
    # ten ticks of 0.1 s decay as much as one tick of 1 s: 0.7^(10 * 0.1) = 0.7
    a, b = ModeSelector(ShieldParams(), 8), ModeSelector(ShieldParams(), 8)
    a.update(fake(0.07), 0.1)
    b.update(fake(0.07), 0.1)
    for _ in range(10):
        a.update(fake(0.0), 0.1)
    b.update(fake(0.0), 1.0)
    assert a.memory[0] == pytest.approx(b.memory[0]) == pytest.approx(0.049)
    # 0.07 -> neutral; 0.049 < 0.05 -> aggressive (no hysteresis from neutral)
    assert a.mode == b.mode == Mode.AGGRESSIVE


def test_mode_from_cri_final_and_reset():
    m = ModeSelector(ShieldParams(), 8)
    assert m.update(fake(0.0, cri=0.35), 0.1) == Mode.NEUTRAL  # >= neutral_cri 0.3
    assert m.update(fake(0.0, cri=0.65), 0.1) == Mode.CONSERVATIVE  # >= 0.6
    assert m.update(fake(0.0, cri=0.0), 1.0) == Mode.CONSERVATIVE  # 0.455: hysteresis
    m.reset()
    assert m.cri_memory == 0.0 and not m.memory.any()
    assert m.update(fake(0.0), 0.1) == Mode.AGGRESSIVE
    # side sectors do not count as front: sector 2 (90 deg) risk 0.5
    assert m.update(fake(0.5, sector=2), 0.1) == Mode.AGGRESSIVE


def test_decider_mode_follows_the_memory():
    # a stopped car 27 m ahead at 20 m/s: front risk 0.159 -> conservative; the road then
    # clears; the memory 0.159 * 0.7^t stays >= 0.05 (hysteresis) for t < ln(0.05/0.159)/ln(0.7)
    d = CRIDecider()
    a = assess(scene(stopped_at(27.0)))
    r = float(a.sectors[0])
    assert d.decide(Tick(scene(stopped_at(27.0)), a, SPEC, 0.1)).mode == Mode.CONSERVATIVE
    t_out = math.log(0.05 / r) / math.log(0.7)  # ~3.24 s
    modes = [d.decide(tick(scene([]), dt=0.5)).mode for _ in range(10)]
    n_cons = sum(m == Mode.CONSERVATIVE for m in modes)
    assert n_cons == math.floor(t_out / 0.5)
    assert modes[-1] == Mode.AGGRESSIVE


# --- the rule shield -----------------------------------------------------------------------


def test_rule_shield_codes():
    # d_rss(v_r, v_f) = 0.5 v_r + 0.375 + ((v_r + 1.5)^2 - v_f^2) / 8 (t 0.5 s, a_max 3, a_min 4)
    r = RuleShield()
    # stopped lead, gap 30 m at 20 m/s: TTC 1.5 s < 2: full braking
    e = r.decide(tick(scene(stopped_at(30.0))))
    assert (e.code, e.a_high) == (RuleCode.TTC_BRAKE, -9.0)
    # lead at 15 m/s: d_rss(20, 15) = 10.375 + (462.25 - 225) / 8 = 40.03 m
    r.reset()
    e = r.decide(tick(scene([car(20.0, 0.0, vx=15.0)])))  # gap 15 < 20.02: TTC 3 s, brake -4
    assert (e.code, e.a_high) == (RuleCode.RSS_GAP, -4.0)
    r.reset()
    e = r.decide(tick(scene([car(35.0, 0.0, vx=15.0)])))  # gap 30 < 40.03: no acceleration
    assert (e.code, e.a_high) == (RuleCode.RSS_GAP, 0.0)
    r.reset()
    e = r.decide(tick(scene([car(50.0, 0.0, vx=15.0)])))  # gap 45: nothing
    assert (e.code, e.a_high, e.mode) == (RuleCode.NONE, 3.0, Mode.FIXED)


def test_rule_shield_lane_blocked():
    # right lane, 20 m ahead at 20 m/s: gap 15 m < d_rss(20, 20) = 10.375 + 62.25 / 8 = 18.16
    e = RuleShield().decide(tick(scene([car(20.0, 4.0, vx=20.0)])))
    assert e.code == RuleCode.LANE_BLOCKED and not e.lane_change_positive and e.lane_change_negative
    # 25 m ahead: gap 20 m >= 18.16 m: free
    e = RuleShield().decide(tick(scene([car(25.0, 4.0, vx=20.0)])))
    assert e.lane_change_positive and e.code == RuleCode.NONE
    # behind in the left lane at 20 m/s, gap 10 m < d_rss(20, 20): the left is blocked
    e = RuleShield().decide(tick(scene([car(-15.0, -4.0, vx=20.0)])))
    assert e.lane_change_positive and not e.lane_change_negative
    with pytest.raises(ValueError, match="ttc_brake"):
        RuleParams(ttc_brake=-1.0)


# --- builder, factory, validation ----------------------------------------------------------


def test_builder_priority_earlier_rules_win():
    b = EnvelopeBuilder(-9.0, 3.0, Mode.FIXED)
    b.floor(1.0, RuleCode.CLEAR, "clear")
    b.cap(-5.0, RuleCode.YIELD, "later")  # cannot go below the earlier floor
    e = b.build()
    assert (e.a_low, e.a_high, e.code) == (1.0, 1.0, RuleCode.CLEAR)
    assert e.codes == (RuleCode.CLEAR, RuleCode.YIELD)


def test_make_decider_and_bad_input():
    assert isinstance(make_decider(ShieldKind.CRI), CRIDecider)
    assert isinstance(make_decider(ShieldKind.FLOOR), FloorDecider)
    assert isinstance(make_decider(ShieldKind.RULE), RuleShield)
    with pytest.raises(TypeError, match="ShieldKind"):
        make_decider("cri")  # no free strings
    with pytest.raises(ValueError, match="no decider"):
        make_decider(ShieldKind.NONE)
    with pytest.raises(TypeError, match="ShieldParams"):
        CRIDecider({"decay": 0.5})
    with pytest.raises(ValueError, match="comfort_mode"):
        FloorDecider(comfort_mode="fixed")
    with pytest.raises(ValueError, match="a_low"):
        Envelope(a_low=1.0, a_high=0.0)
    with pytest.raises(ValueError, match="a_high"):
        Envelope(a_low=-1.0, a_high=float("nan"))


# --- properties ----------------------------------------------------------------------------

obj_st = st.fixed_dictionaries(
    {
        "x": st.floats(-80, 80),
        "y": st.floats(-30, 30),
        "heading": st.floats(-math.pi, math.pi),
        "vx": st.floats(-40, 40),
        "vy": st.floats(-40, 40),
        "length": st.floats(0.3, 20),
        "width": st.floats(0.3, 5),
    }
)
spec_st = st.builds(
    lambda lo, hi: ActionSpec(
        ActionKind.CONTINUOUS,
        accel_index=0,
        low=np.array([-1.0]),
        high=np.array([1.0]),
        accel_limits=(lo, hi),
    ),
    st.floats(-15, -0.1),
    st.floats(0.1, 8),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    objs=st.lists(obj_st, min_size=0, max_size=20),
    speed=st.floats(0, 40),
    heading=st.floats(-math.pi, math.pi),
    spec=spec_st,
    dt=st.floats(0.01, 1.0),
    lane=st.sampled_from([-1, 0, 1]),
    with_accel=st.booleans(),
    shift=st.floats(-5, 5),
)
def test_envelope_is_always_finite_and_ordered(objs, speed, heading, spec, dt, lane, with_accel, shift):
    s1 = Scene(Ego(0.0, 0.0, heading, speed), Road(30.0, 3, 4.0), Objects.from_records(objs), time=0.0)
    moved = [dict(o, x=o["x"] + shift) for o in objs]
    s2 = Scene(Ego(0.0, 0.0, heading + 0.01, speed), Road(30.0, 3, 4.0), Objects.from_records(moved), time=dt)
    acc = np.linspace(-10, 3, len(objs)) if with_accel else None
    for d in (CRIDecider(), FloorDecider(), RuleShield()):
        for s in (s1, s2, s1):  # three ticks: the jerk bound and the memories act
            e = d.decide(Tick(s, assess(s), spec, dt, lane, None, acc))
            vals = (e.a_low, e.a_high, e.steer_limit)
            assert all(math.isfinite(v) for v in vals), (type(d).__name__, e)
            assert -spec.max_brake <= e.a_low <= e.a_high <= spec.max_accel, (type(d).__name__, e)
            assert 0.0 <= e.steer_limit <= 1.0 and e.risk_side in (-1, 0, 1)
            assert isinstance(e.code, RuleCode) and isinstance(e.mode, Mode)


def test_a_commitment_to_clear_holds_while_the_ego_still_leaves_first():
    # ego 10 m/s; a car 11 m ahead, 9.8 m to the right, crossing at 4 m/s: the zone 7.5 - 14.5 m
    # ahead; the car in the path from (9.8 - 3.8) / 4 = 1.5 s. Stopping 2 m before the zone needs
    # 100 / 11 = 9.09 m/s^2, more than full braking (9), and the ego gets there first (0.75 s):
    # too late to yield, clear the zone (the floor: clear_accel 1 m/s^2)
    assert SPEC.max_brake < 100.0 / 11.0 and SPEC.max_accel == 3.0
    d = FloorDecider(ShieldParams())
    car_ = crosser(11.0, -9.8, 4.0)
    first = d.decide(tick(scene([car_], v=10.0, t=0.0)))
    assert first.low_code == RuleCode.CLEAR and "too late to yield" in first.reason
    # a tick later the ego reads 9 m/s: the zone's yield alone would stop it (81 / 11 = 7.36
    # m/s^2); at full acceleration (3 m/s^2) it leaves the zone in (-9 + sqrt(81 + 87)) / 3 =
    # 1.32 s, before the car arrives (1.5 s): the commitment holds, at least 1 m/s^2
    # (2 (14.5 - 9 * 1.5) / 1.5^2 = 0.89 would do)
    held = d.decide(tick(scene([car_], v=9.0, t=0.1)))
    assert held.low_code == RuleCode.CLEAR and "committed" in held.reason and held.a_low == 1.0
    fresh = FloorDecider(ShieldParams()).decide(tick(scene([car_], v=9.0, t=0.1)))
    assert fresh.code == RuleCode.YIELD and fresh.a_high == pytest.approx(-81.0 / 11.0)
    # the car read 0.2 m closer (arriving at 1.45 s): it takes 2 (14.5 - 13.05) / 1.45^2 = 1.379
    d = FloorDecider(ShieldParams())
    d.decide(tick(scene([car_], v=10.0, t=0.0)))
    e = d.decide(tick(scene([crosser(11.0, -9.6, 4.0)], v=9.0, t=0.1)))
    assert e.low_code == RuleCode.CLEAR and e.a_low == pytest.approx(2 * (14.5 - 13.05) / 1.45**2)
    # switched off (commit_time 0): decided anew, the yield (ramped in by the jerk bound)
    off = FloorDecider(ShieldParams(commit_time=0.0))
    off.decide(tick(scene([car_], v=10.0, t=0.0)))
    e = off.decide(tick(scene([car_], v=9.0, t=0.1)))
    assert e.code == RuleCode.YIELD and RuleCode.CLEAR not in e.codes


def test_a_commitment_to_clear_ends_when_the_other_car_would_arrive_first_or_it_expires():
    car_ = crosser(11.0, -9.8, 4.0)
    d = FloorDecider(ShieldParams())
    d.decide(tick(scene([car_], v=10.0, t=0.0)))  # too late to yield: committed
    # the car now read 1.2 m closer (in the path from 1.2 s, before the ego could leave it even
    # at full acceleration, 1.32 s): the commitment does not hold, the yield
    e = d.decide(tick(scene([crosser(11.0, -8.6, 4.0)], v=9.0, t=0.1)))
    assert e.code == RuleCode.YIELD and RuleCode.CLEAR not in e.codes
    # more than commit_time (1 s) after it was made: expired, decided anew
    d = FloorDecider(ShieldParams())
    d.decide(tick(scene([car_], v=10.0, t=0.0)))
    late = d.decide(tick(scene([car_], v=9.0, t=1.2)))
    assert late.code == RuleCode.YIELD and "committed" not in late.reason
    # reset (a new episode) forgets it
    d = FloorDecider(ShieldParams())
    d.decide(tick(scene([car_], v=10.0, t=0.0)))
    d.reset()
    assert d.decide(tick(scene([car_], v=9.0, t=0.1))).code == RuleCode.YIELD
