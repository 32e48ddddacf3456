"""Mode selection and control adaptation on hand-built scenes (no gymnasium)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shield import CRIParams, Ego, Objects, Road, Scene, assess
from shield.modes import (
    ActionContext,
    Directions,
    ModeSelector,
    ShieldDecider,
    ShieldParams,
    discrete_context,
)

NAMES = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
LONGI = {0: "SLOWER", 1: "IDLE", 2: "FASTER"}
CTX = discrete_context(NAMES)


def scene(objs, speed=25.0):
    return Scene(Ego(0.0, 4.0, 0.0, speed), Road(30.0, 3, 4.0), Objects.from_records(objs))


def car(x, y, vx, vy=0.0, heading=0.0):
    return {"x": x, "y": y, "heading": heading, "vx": vx, "vy": vy}


EMPTY = scene([])
STOPPED_AHEAD = scene([car(25.0, 4.0, 0.0)])  # a stopped car 25 m ahead, TTC 1 s
SLOW_AHEAD = scene([car(30.0, 4.0, 10.0)])  # closing at 15 m/s, TTC 2 s
LEFT_CAR = scene([car(2.0, 0.0, 25.0)])  # alongside in the left lane (highway-env: y smaller)
RIGHT_CAR = scene([car(2.0, 8.0, 25.0)])
FOLLOWER = scene([car(-12.0, 4.0, 32.0)])  # closing in from behind at 7 m/s


def decide(s, action, ctx=CTX, params=None, speed=25.0, decider=None):
    d = decider or ShieldDecider(params)
    return d.decide(action, assess(s), ctx, ego_speed=speed, scene=s)


def test_directions_for_eight_sectors():
    d = Directions.for_sectors(8, 67.5)
    assert np.flatnonzero(d.front).tolist() == [0, 1, 7]
    assert np.flatnonzero(d.rear).tolist() == [3, 4, 5]
    assert np.flatnonzero(d.positive).tolist() == [1, 2, 3]  # right in highway-env
    assert np.flatnonzero(d.negative).tolist() == [5, 6, 7]  # left in highway-env


def test_no_risk_passes_everything():
    for a in NAMES:
        dec = decide(EMPTY, a)
        assert dec.action == a and not dec.intervened and dec.mode == "aggressive"


def test_stopped_car_ahead_brakes_with_authority():
    dec = decide(STOPPED_AHEAD, 3)  # FASTER toward a stopped car
    assert dec.action == 4 and dec.intervened
    assert "emergency" in dec.reason
    assert dec.brake_speed == pytest.approx(19.0)  # 25 - emergency_step 6
    no_auth = decide(STOPPED_AHEAD, 3, params=ShieldParams(braking_authority=False))
    assert no_auth.action == 4 and no_auth.brake_speed is None


def test_slow_car_ahead_conservative_brake_target():
    a = assess(SLOW_AHEAD)
    front = a.sectors[0]
    assert front >= ShieldParams().conservative_front  # ~0.128 at TTC 2 s
    dec = decide(SLOW_AHEAD, 1)
    assert dec.mode == "conservative" and dec.action == 4
    # min(front speed 10 - margin 2, 25 - brake_step 5) = 8, floored at 25 - emergency_step 6
    assert dec.brake_speed == pytest.approx(19.0)


def test_neutral_blocks_faster_only():
    p = ShieldParams(neutral_front=0.01, conservative_front=0.9, conservative_cri=2.0, emergency_ttc=1.0)
    dec = decide(SLOW_AHEAD, 3, params=p)
    assert dec.mode == "neutral" and dec.action == 1 and dec.intervened
    assert decide(SLOW_AHEAD, 4, params=p).action == 4  # SLOWER passes


def test_lane_change_toward_occupied_side_blocked():
    # the car alongside has no approach now: its CRI is f_orientation alone (~0.02)
    assert assess(LEFT_CAR).r_max < ShieldParams().side_block
    # prospective check: ego moving left at 3 m/s -> TTC_lat = 4 / 3 s
    dec = decide(LEFT_CAR, 0)  # LANE_LEFT into the car alongside
    assert dec.action == 1 and "LANE_LEFT blocked" in dec.reason
    assert decide(LEFT_CAR, 2).action == 2  # the right side is free
    assert decide(RIGHT_CAR, 2).action == 1
    assert decide(RIGHT_CAR, 0).action == 0


def test_follower_does_not_cause_braking():
    a = assess(FOLLOWER)
    assert a.dominant_sector == 4 and a.cri > 0.05
    for act in (1, 3):
        dec = decide(FOLLOWER, act)
        assert dec.action != 4, dec.reason


def test_unavailable_lane_change_is_idle():
    ctx = discrete_context(NAMES, available=[1, 2, 3, 4])  # leftmost lane: no LANE_LEFT
    dec = decide(EMPTY, 0, ctx=ctx)
    assert dec.action == 1 and not dec.intervened  # the env would do IDLE anyway


def test_longitudinal_action_set_by_name():
    ctx = discrete_context(LONGI)
    dec = decide(STOPPED_AHEAD, 2, ctx=ctx)  # FASTER is index 2 here
    assert dec.action == 0  # SLOWER is index 0


def test_memory_lingers_then_decays():
    sel = ModeSelector(ShieldParams(), 8)
    assert sel.update(assess(SLOW_AHEAD)) == "conservative"
    modes = [sel.update(assess(EMPTY)) for _ in range(12)]
    # R_0 = 0.128 decays by 0.7 a step: 0.090, 0.063, 0.044 -> conservative (hysteresis: until
    # the memory is below neutral_front = 0.05), then aggressive
    assert modes[:2] == ["conservative", "conservative"]  # risk lingers after the hazard
    assert modes[-1] == "aggressive"  # and fades
    assert modes.index("aggressive") == 2
    # without hysteresis history, the same memory level gives neutral
    sel2 = ModeSelector(ShieldParams(), 8)
    assert sel2.update(assess(scene([car(40.0, 4.0, 10.0)]))) == "neutral"


def test_resume_after_brake_when_front_clear():
    ctx = ActionContext(kind="discrete", names=NAMES, min_speed=20.0)
    d = ShieldDecider()
    dec = d.decide(1, assess(SLOW_AHEAD), ctx, ego_speed=25.0)
    assert dec.action == 4 and d.restore_speed == 25.0  # braked from 25 m/s
    # braked to 8 m/s, below the policy's grid [20, 25, 30]; front clear: ramp by resume_step,
    # realised as SLOWER with a speed target (SLOWER alone would jump to 20 m/s)
    dec = d.decide(3, assess(scene([], speed=8.0)), ctx, ego_speed=8.0)
    assert dec.action == 4 and dec.brake_speed == pytest.approx(11.0) and "resume" in dec.reason
    dec = d.decide(1, assess(scene([], speed=18.0)), ctx, ego_speed=18.0)
    assert dec.action == 4 and dec.brake_speed == pytest.approx(21.0)  # IDLE ramps too
    dec = d.decide(1, assess(scene([], speed=23.0)), ctx, ego_speed=23.0)
    assert dec.brake_speed == pytest.approx(25.0) and d.restore_speed is None  # back, done
    # the policy's SLOWER below the grid lowers the target instead of jumping up to 20 m/s
    d = ShieldDecider()
    d.decide(1, assess(SLOW_AHEAD), ctx, ego_speed=25.0)
    dec = d.decide(4, assess(scene([], speed=12.0)), ctx, ego_speed=12.0)
    assert dec.action == 4 and dec.brake_speed == pytest.approx(7.0) and d.restore_speed is None
    # while the front is still at risk, IDLE / FASTER hold the speed
    d = ShieldDecider()
    d.decide(1, assess(SLOW_AHEAD), ctx, ego_speed=25.0)
    # a car 10 m ahead, 2.5 m to the right, same speed, drifting toward the ego's lane at 1 m/s:
    # R_0 ~ 0.05, neither closing in nor on a collision course
    drifting = scene([car(10.0, 6.5, 12.0, vy=-1.0)], speed=12.0)
    assert ShieldParams().neutral_front <= assess(drifting).sectors[0] < ShieldParams().conservative_front
    dec = d.decide(3, assess(drifting), ctx, ego_speed=12.0)
    assert dec.action == 4 and dec.brake_speed == pytest.approx(12.0), dec.reason
    # in the grid, with no braking to undo: lingering risk blocks FASTER
    d2 = ShieldDecider(ShieldParams(braking_authority=False))
    d2.decide(1, assess(SLOW_AHEAD), ctx, ego_speed=25.0)
    dec = d2.decide(3, assess(EMPTY), ctx, ego_speed=25.0)
    assert dec.action == 1


def test_bad_discrete_action():
    with pytest.raises(ValueError, match="not one of the env's actions"):
        decide(EMPTY, 7)


CONT = ActionContext(
    kind="continuous",
    accel_index=0,
    steer_index=1,
    low=np.array([-1.0, -1.0]),
    high=np.array([1.0, 1.0]),
)


def test_continuous_emergency_and_caps():
    dec = decide(STOPPED_AHEAD, np.array([0.8, 0.0]), ctx=CONT)
    assert dec.action[0] == -1.0 and dec.intervened
    # no risk: untouched
    dec = decide(EMPTY, np.array([0.8, 0.3]), ctx=CONT)
    np.testing.assert_allclose(dec.action, [0.8, 0.3])
    assert not dec.intervened


def test_continuous_steering_toward_risk_damped():
    p = ShieldParams(emergency_ttc=0.0)
    # car on the left (negative lateral): steering left (negative) is damped in neutral/conservative
    s = scene([car(2.0, 1.0, 25.0, vy=1.0)])
    dec = decide(s, np.array([0.0, -0.5]), ctx=CONT, params=p)
    assert dec.mode != "aggressive"
    assert -0.5 < dec.action[1] < 0
    dec = decide(s, np.array([0.0, 0.5]), ctx=CONT, params=p)
    assert dec.action[1] == pytest.approx(0.5)


actions_cont = st.lists(st.floats(-5, 5, allow_nan=False), min_size=2, max_size=2)
obj = st.tuples(
    st.floats(-60, 60), st.floats(-12, 12), st.floats(-4, 4), st.floats(-10, 40), st.floats(-5, 5)
)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(obj, max_size=8),
    st.floats(0, 40),
    st.integers(0, 4),
    actions_cont,
    st.sampled_from(["paper", "extent", "conflict"]),
)
def test_shield_output_always_valid(objs, speed, disc, cont, mode):
    s = Scene(
        Ego(0, 4, 0, speed),
        Road(30, 3, 4),
        Objects.from_records([car(x, y, vx, vy, h) for x, y, h, vx, vy in objs]),
    )
    a = assess(s, CRIParams(ttc_mode=mode))
    d = ShieldDecider()
    dec = d.decide(disc, a, CTX, ego_speed=speed, scene=s, cri_params=CRIParams(ttc_mode=mode))
    assert dec.action in NAMES
    assert dec.brake_speed is None or (0 <= dec.brake_speed <= speed + 1e-9)
    low, high = np.array([-1.0, -0.5]), np.array([1.0, 0.5])
    ctx = ActionContext(kind="continuous", accel_index=0, steer_index=1, low=low, high=high)
    out = d.decide(np.array(cont), a, ctx, ego_speed=speed).action
    assert out.shape == (2,) and np.all(out >= low) and np.all(out <= high)
    assert not math.isnan(out.sum())


def test_shield_params_validation():
    with pytest.raises(ValueError, match="conservative_front"):
        ShieldParams(neutral_front=0.2, conservative_front=0.1)
    with pytest.raises(ValueError, match="decay"):
        ShieldParams(decay=1.0)
    with pytest.raises(ValueError, match="throttle_cap"):
        ShieldParams(throttle_cap={"aggressive": 1.0})
    with pytest.raises(ValueError, match="unknown ShieldParams"):
        ShieldParams.from_dict({"nope": 1})


# ---- the rule-based comparison shield -----------------------------------------------------------


def test_rule_shield_brakes_and_checks_gaps():
    from shield.rules import RuleShield

    r = RuleShield()

    def rdec(s, action, speed=25.0):
        return r.decide(action, assess(s), CTX, ego_speed=speed, scene=s)

    dec = rdec(STOPPED_AHEAD, 3)
    assert dec.action == 4 and "emergency" in dec.reason and dec.brake_speed == pytest.approx(15.0)
    assert rdec(LEFT_CAR, 0).action == 1  # a car alongside in the target lane: gap too small
    assert rdec(LEFT_CAR, 2).action == 2  # the right lane is free
    assert rdec(EMPTY, 3).action == 3 and not rdec(EMPTY, 3).intervened
    # 40 m ahead at the same speed: RSS gap 22.5 m is kept, FASTER passes
    assert rdec(scene([car(40.0, 4.0, 25.0)]), 3).action == 3
    # 25 m ahead at the same speed: bumper gap 20 m < d_rss(25, 25) = 22.53 m -> FASTER -> IDLE
    assert rdec(scene([car(25.0, 4.0, 25.0)]), 3).action == 1
    # 15 m ahead: gap 10 m < half of d_rss -> brake
    dec = rdec(scene([car(15.0, 4.0, 25.0)]), 1)
    assert dec.action == 4 and "RSS" in dec.reason


def test_emergency_uses_contact_time_not_axis_ttc():
    from shield.modes import front_threat

    dirs = Directions.for_sectors(8, 67.5)
    # lead 12 m ahead (bumper gap 7 m) closing at 10 m/s: contact in 0.7 s
    _, t, _ = front_threat(assess(scene([car(12.0, 4.0, 15.0)])), dirs)
    assert t == pytest.approx(0.7)
    # a car crossing 8 m ahead, already past the ego's path and moving away from it: no contact
    crossing = scene([car(8.0, 1.0, 0.0, vy=-8.0, heading=-math.pi / 2)], speed=10.0)
    a = assess(crossing)
    assert a.in_envelope[0]
    _, t, _ = front_threat(a, dirs)
    assert t == math.inf
    dec = decide(crossing, 1, speed=10.0)
    assert "emergency" not in dec.reason
