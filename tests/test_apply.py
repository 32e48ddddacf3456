"""Applying an envelope: shield.filter.apply (continuous and discrete) and the CRIShield wrapper.

The continuous mapping (shield.filter.apply docstring): an acceleration action ``x`` means
``u = x / high`` (x > 0) or ``u = x / -low`` (x < 0), and ``u`` means ``u * max_accel`` or
``u * max_brake`` m/s^2. With ``accel_limits = (-9, 3)``: u = 0.5 is 1.5 m/s^2, u = -0.5 is
-4.5 m/s^2.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from envs.generic import GenericActions
from shield import Ego, Objects, Road, Scene
from shield.filter.apply import accel_of, action_of, apply_continuous, apply_discrete, is_finite_action
from shield.filter.contracts import ActionKind, ActionSpec, Envelope, RuleCode
from shield.filter.deciders import CRIDecider
from shield.wrappers import CRIShield

WIDE = Envelope(a_low=-9.0, a_high=3.0)


def box_spec(low, high, accel_index=0, steer_index=1, dtype=np.float32, limits=(-9.0, 3.0)):
    return ActionSpec(
        ActionKind.CONTINUOUS,
        accel_index=accel_index,
        steer_index=steer_index,
        dtype=dtype,
        low=np.asarray(low, dtype=float),
        high=np.asarray(high, dtype=float),
        accel_limits=limits,
    )


SYM = box_spec([-1.0, -1.0], [1.0, 1.0])


# --- continuous ----------------------------------------------------------------------------


def test_accel_of_and_action_of_known_values():
    assert accel_of(0.5, SYM) == 1.5  # 0.5 * 3
    assert accel_of(-0.5, SYM) == -4.5  # -0.5 * 9
    assert accel_of(1.0, SYM) == 3.0 and accel_of(-1.0, SYM) == -9.0 and accel_of(0.0, SYM) == 0.0
    assert action_of(1.5, SYM) == 0.5 and action_of(-4.5, SYM) == -0.5
    assert action_of(5.0, SYM) == 1.0 and action_of(-20.0, SYM) == -1.0  # beyond: the bound


def test_accel_action_round_trip():
    for u in np.linspace(-1.0, 1.0, 41):
        assert action_of(accel_of(float(u), SYM), SYM) == pytest.approx(u, abs=1e-15)
    for a in np.linspace(-9.0, 3.0, 49):
        assert accel_of(action_of(float(a), SYM), SYM) == pytest.approx(a, abs=1e-12)


def test_clipping_into_the_envelope():
    # u = 0.5 asks 1.5 m/s^2; a_high -3: u = -3 / 9 = -1/3
    out, changed = apply_continuous([0.5, 0.2], Envelope(a_low=-9.0, a_high=-3.0), SYM)
    assert changed and out.dtype == np.float32
    assert out[0] == np.float32(-1.0 / 3.0) and out[1] == np.float32(0.2)
    # u = -1 asks -9 m/s^2; a_low -4.5 (at most that hard): u = -0.5
    out, changed = apply_continuous(np.array([-1.0, 0.0]), Envelope(a_low=-4.5, a_high=3.0), SYM)
    assert changed and out[0] == -0.5
    # a_low 1.5 (clear a zone): u = 0.5
    out, _ = apply_continuous([0.0, 0.0], Envelope(a_low=1.5, a_high=3.0), SYM)
    assert out[0] == 0.5
    # inside the envelope: unchanged
    out, changed = apply_continuous([0.3, -0.7], WIDE, SYM)
    assert not changed and out.tolist() == pytest.approx([0.3, -0.7])


def test_asymmetric_bounds_keep_the_space_and_its_dtype():
    # low = [-2, -1], high = [0.5, 1]; accel at 0: x = 0.25 -> u = 0.25 / 0.5 = 0.5 -> 1.5 m/s^2
    space = spaces.Box(low=np.array([-2.0, -1.0], np.float32), high=np.array([0.5, 1.0], np.float32))
    spec = box_spec(space.low, space.high)
    out, changed = apply_continuous(
        np.array([0.25, 0.0], np.float32), Envelope(a_low=-9.0, a_high=0.75), spec
    )
    # 0.75 m/s^2 is u = 0.25, x = 0.25 * 0.5 = 0.125
    assert changed and out[0] == pytest.approx(0.125) and space.contains(out)
    # x = -1 -> u = -1 / 2 = -0.5 -> -4.5 m/s^2; a_low -3: u = -1/3, x = -1/3 * 2 = -0.667
    out, _ = apply_continuous(np.array([-1.0, 0.0], np.float32), Envelope(a_low=-3.0, a_high=3.0), spec)
    assert out[0] == pytest.approx(-2.0 / 3.0, abs=1e-6) and space.contains(out)
    # full braking demanded: x = low = -2; full throttle allowed: x = high = 0.5
    out, _ = apply_continuous([0.5, 0.0], Envelope(a_low=-9.0, a_high=-9.0), spec)
    assert out[0] == -2.0 and out.dtype == np.float32 and space.contains(out)
    # float64 spaces get float64
    out, _ = apply_continuous([0.5, 0.0], WIDE, box_spec(space.low, space.high, dtype=np.float64))
    assert out.dtype == np.float64


def test_steering_bounded_toward_the_risk_side_only():
    right = Envelope(a_low=-9.0, a_high=3.0, steer_limit=0.3, risk_side=+1)
    out, changed = apply_continuous([0.0, 0.8], right, SYM)
    assert changed and out[1] == np.float32(0.3)  # 0.3 * high
    out, changed = apply_continuous([0.0, -0.8], right, SYM)
    assert not changed and out[1] == np.float32(-0.8)  # away from the risk: free
    left = Envelope(a_low=-9.0, a_high=3.0, steer_limit=0.3, risk_side=-1)
    out, _ = apply_continuous([0.0, -0.8], left, SYM)
    assert out[1] == np.float32(-0.3)  # 0.3 * low
    # no steering index: nothing to bound
    out, changed = apply_continuous([0.0], right, box_spec([-1.0], [1.0], steer_index=None))
    assert not changed and out.tolist() == [0.0]


def test_continuous_bad_input():
    with pytest.raises(ValueError, match="shape"):
        apply_continuous([0.0, 0.0, 0.0], WIDE, SYM)
    with pytest.raises(ValueError, match="not finite"):
        apply_continuous([math.nan, 0.0], WIDE, SYM)
    assert not is_finite_action([math.inf]) and not is_finite_action("x") and is_finite_action([1, 2])


# --- discrete ------------------------------------------------------------------------------

NAMES = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
ACC = {"LANE_LEFT": 0.0, "IDLE": 0.0, "LANE_RIGHT": 0.0, "FASTER": 2.0, "SLOWER": -4.0}


def dspec(available=None, accelerations=ACC):
    return ActionSpec(
        ActionKind.DISCRETE,
        names=NAMES,
        accelerations=accelerations,
        accel_limits=(-4.0, 2.0),
        available=None if available is None else frozenset(available),
    )


def test_allowed_policy_action_is_kept():
    for a in NAMES:
        assert apply_discrete(a, WIDE, dspec()) == (a, False)


def test_tolerance_a_mild_cap_does_not_become_slower():
    # a_high -1 m/s^2 (a speed cap): IDLE's 0 is within -1 + 1 (tolerance): kept
    cap = Envelope(a_low=-9.0, a_high=-1.0)
    assert apply_discrete(1, cap, dspec()) == (1, False)
    # FASTER (2) is not allowed: the allowed action closest to clip(2) = -1 is IDLE (|0 + 1| =
    # 1) not SLOWER (|-4 + 1| = 3); among IDLE and the lane changes (all 0) IDLE: no lane change
    assert apply_discrete(3, cap, dspec()) == (1, True)
    # without tolerance IDLE is outside: SLOWER is the only allowed action
    assert apply_discrete(1, cap, dspec(), tolerance=0.0) == (4, True)


def test_a_real_braking_demand_becomes_slower():
    # a_high -3: IDLE's 0 > -3 + 1; SLOWER's -4 is in [-10, -2]: SLOWER
    demand = Envelope(a_low=-9.0, a_high=-3.0)
    for a in (0, 1, 2, 3):
        assert apply_discrete(a, demand, dspec()) == (4, True)
    assert apply_discrete(4, demand, dspec()) == (4, False)


def test_positive_floor_takes_the_closest_allowed():
    # a_low 1 (clear a zone): SLOWER -4 < 1 - 1 is out; clip(-4) = 1; IDLE (|0 - 1|) and
    # FASTER (|2 - 1|) tie; IDLE: the same lane side (none) as SLOWER and the lower index
    assert apply_discrete(4, Envelope(a_low=1.0, a_high=3.0), dspec()) == (1, True)
    # a_low 2.5: IDLE 0 < 1.5 is out; FASTER 2 is in [1.5, 4]
    assert apply_discrete(1, Envelope(a_low=2.5, a_high=3.0), dspec()) == (3, True)


def test_lane_change_refused_by_the_envelope():
    no_right = Envelope(a_low=-9.0, a_high=3.0, lane_change_positive=False)
    assert apply_discrete(2, no_right, dspec()) == (1, True)  # LANE_RIGHT -> IDLE, not LANE_LEFT
    assert apply_discrete(0, no_right, dspec()) == (0, False)  # the other side is allowed
    no_left = Envelope(a_low=-9.0, a_high=3.0, lane_change_negative=False)
    assert apply_discrete(0, no_left, dspec()) == (1, True)
    # refused lane change and braking demanded: SLOWER
    both = Envelope(a_low=-9.0, a_high=-3.0, lane_change_positive=False)
    assert apply_discrete(2, both, dspec()) == (4, True)


def test_unavailable_actions():
    # LANE_LEFT unavailable: the env carries it out as IDLE, which is allowed: not ours
    spec = dspec(available={1, 2, 3, 4})
    assert apply_discrete(0, WIDE, spec) == (1, False)
    # braking demanded but SLOWER unavailable: nothing is allowed; the nearest to the
    # envelope: IDLE and the lane changes are 0 - (-3) - 1 = 2 m/s^2 outside, FASTER 4: IDLE
    spec = dspec(available={0, 1, 2, 3})
    assert apply_discrete(3, Envelope(a_low=-9.0, a_high=-3.0), spec) == (1, True)
    # only refused lane changes available: nothing permitted, IDLE
    spec = dspec(available={0, 2})
    shut = Envelope(a_low=-9.0, a_high=3.0, lane_change_positive=False, lane_change_negative=False)
    assert apply_discrete(2, shut, spec)[0] == 1
    with pytest.raises(ValueError, match="not one of the env's actions"):
        apply_discrete(7, WIDE, dspec())


# --- properties ----------------------------------------------------------------------------


@st.composite
def box_and_spec(draw):
    n = draw(st.integers(1, 3))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    lo = np.array([draw(st.floats(-10, 0.5)) for _ in range(n)])
    hi = lo + np.array([draw(st.floats(0.01, 10)) for _ in range(n)])
    space = spaces.Box(lo.astype(dtype), hi.astype(dtype), dtype=dtype)
    acc = draw(st.one_of(st.none(), st.integers(0, n - 1)))
    steer = draw(st.one_of(st.none(), st.integers(0, n - 1)))
    limits = (draw(st.floats(-15, -0.1)), draw(st.floats(0.1, 8)))
    spec = box_spec(space.low, space.high, acc, steer, dtype, limits)
    return space, spec


@st.composite
def envelopes(draw):
    a, b = sorted([draw(st.floats(-20, 20)), draw(st.floats(-20, 20))])
    return Envelope(
        a_low=a,
        a_high=b,
        lane_change_positive=draw(st.booleans()),
        lane_change_negative=draw(st.booleans()),
        steer_limit=draw(st.floats(0, 1)),
        risk_side=draw(st.sampled_from([-1, 0, 1])),
    )


@settings(max_examples=200, deadline=None)
@given(bs=box_and_spec(), env=envelopes(), raw=st.lists(st.floats(-50, 50), min_size=3, max_size=3))
def test_continuous_output_always_inside_the_space(bs, env, raw):
    space, spec = bs
    action = np.array(raw[: space.shape[0]])
    out, changed = apply_continuous(action, env, spec)
    assert out.dtype == space.dtype and out.shape == space.shape
    assert space.contains(out), (out, space)
    assert isinstance(changed, bool)


@settings(max_examples=200, deadline=None)
@given(
    names=st.lists(
        st.sampled_from(["IDLE", "FASTER", "SLOWER", "LANE_LEFT", "LANE_RIGHT", "HONK"]),
        min_size=1,
        max_size=6,
        unique=True,
    ),
    accs=st.lists(st.floats(-10, 10), min_size=6, max_size=6),
    avail=st.lists(st.booleans(), min_size=6, max_size=6),
    env=envelopes(),
    pick=st.integers(0, 5),
    tol=st.floats(0, 2),
)
def test_discrete_output_always_inside_the_space(names, accs, avail, env, pick, tol):
    table = dict(enumerate(names))
    accelerations = {n: a for n, a in zip(names, accs, strict=False)}
    available = frozenset(i for i in table if avail[i]) or None
    spec = ActionSpec(ActionKind.DISCRETE, names=table, accelerations=accelerations, available=available)
    space = spaces.Discrete(len(names))
    action = pick % len(names)
    out, changed = apply_discrete(action, env, spec, tolerance=tol)
    assert isinstance(out, int) and space.contains(out)
    assert changed == (out != spec.effective(action))


# --- the CRIShield wrapper on a custom env -------------------------------------------------

DT = 0.1


class Follow(gym.Env):
    """One lane: the ego at 20 m/s behind a lead ``gap`` m ahead (bumper gap) at ``lead_speed``."""

    metadata = {"render_modes": []}

    def __init__(self, continuous=True, gap=60.0, lead_speed=0.0, stamp_time=False, with_dt=False):
        self.continuous, self.gap0, self.lead_speed, self.stamp_time = continuous, gap, lead_speed, stamp_time
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32) if continuous else spaces.Discrete(3)
        self.observation_space = spaces.Box(-np.inf, np.inf, (4,), np.float64)
        if with_dt:
            self.dt = DT

    def _obs(self):
        return np.array([self.x, self.v, self.lead_x, self.lead_speed])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.x, self.v, self.lead_x = 0.0, 0.0, 20.0, self.gap0 + 5.0
        return self._obs(), {}

    def step(self, action):
        if self.continuous:
            u = float(np.asarray(action).reshape(-1)[0])
            a = 3.0 * u if u >= 0 else 9.0 * u
        else:
            a = {0: 0.0, 1: 2.0, 2: -4.0}[int(action)]
        self.v = max(self.v + a * DT, 0.0)
        self.x += self.v * DT
        self.lead_x += self.lead_speed * DT
        self.t += DT
        crashed = self.lead_x - self.x < 5.0
        return self._obs(), 0.0, crashed, self.t >= 5.0 - 1e-9, {"crashed": crashed}


def provider(env):
    u = env.unwrapped
    lead = {"x": u.lead_x, "y": 0.0, "heading": 0.0, "vx": u.lead_speed, "vy": 0.0, "id": "lead"}
    return Scene(
        Ego(u.x, 0.0, 0.0, u.v),
        Road(30.0, 1, 4.0),
        Objects.from_records([lead]),
        time=round(u.t, 9) if u.stamp_time else None,
    )


class Counting:
    """A decider that counts its calls and records each tick's dt."""

    def __init__(self):
        self.inner, self.calls, self.dts = CRIDecider(), 0, []

    def reset(self):
        self.inner.reset()

    def decide(self, tick):
        self.calls += 1
        self.dts.append(tick.dt)
        return self.inner.decide(tick)


CONT = dict(accel_index=0, steer_index=None, accel_limits=(-9.0, 3.0))
DISC = dict(
    names={0: "IDLE", 1: "FASTER", 2: "SLOWER"}, accelerations={"IDLE": 0.0, "FASTER": 2.0, "SLOWER": -4.0}
)


def shielded(env, adapter, decider=None):
    return CRIShield(env, scene_provider=provider, action_adapter=adapter, decider=decider)


def test_decider_called_once_per_control_tick_and_info_keys():
    dec = Counting()
    env = shielded(Follow(gap=40.0, with_dt=True), GenericActions(**CONT), dec)
    env.reset(seed=0)
    assert dec.calls == 0
    codes, highs = [], []
    for k in range(1, 11):
        _, _, term, trunc, info = env.step(np.array([1.0], np.float32))  # always full throttle
        assert dec.calls == k
        assert info["shield_code"] in {c.value for c in RuleCode}
        lo, hi = info["shield_a_low"], info["shield_a_high"]
        assert isinstance(lo, float) and isinstance(hi, float) and lo <= hi
        applied = info["action_applied"]
        assert applied.dtype == np.float32 and env.action_space.contains(applied)
        # the applied action is the policy's clipped into the envelope: u = hi / 3 or hi / 9
        assert applied[0] == pytest.approx(min(1.0, hi / 3.0) if hi >= 0 else max(hi / 9.0, -1.0), abs=1e-6)
        codes.append(info["shield_code"])
        highs.append(hi)
        if term or trunc:
            break
    # a stopped car 40 m ahead at 20 m/s: 5.26 m/s^2 needed from the first tick: the floor brakes
    assert codes[0] == "follow" and min(highs) < -4.5
    assert dec.dts == pytest.approx([DT] * len(dec.dts))  # env.unwrapped.dt


def test_discrete_custom_env_info_and_action_type():
    dec = Counting()
    env = shielded(Follow(continuous=False, gap=27.0, with_dt=True), GenericActions(**DISC), dec)
    env.reset(seed=0)
    _, _, _, _, info = env.step(1)  # FASTER toward a stopped car 27 m ahead
    # GenericActions' discrete capability is SLOWER's 4 m/s^2: 400 / 50 = 8 needed: emergency
    assert info["shield_code"] == "emergency" and info["shield_a_high"] == -4.0
    assert info["action_applied"] == 2 and type(info["action_applied"]) is int
    assert env.action_space.contains(info["action_applied"])
    _, _, _, _, info = env.step(np.int64(1))
    assert type(info["action_applied"]) is np.int64 and dec.calls == 2


def test_warning_when_neither_scene_time_nor_dt():
    env = shielded(Follow(), GenericActions(**CONT))
    with pytest.warns(UserWarning, match="carry no time"):
        env.reset(seed=0)
    # the assumed period is the shield's control_dt and reaches the decider
    dec = Counting()
    env = shielded(Follow(), GenericActions(**CONT), dec)
    with pytest.warns(UserWarning, match="carry no time"):
        env.reset(seed=0)
    env.step(np.array([0.0], np.float32))
    assert dec.dts == [env.config.shield.control_dt]


@pytest.mark.parametrize(
    ("env_kw", "adapter_kw"),
    [({}, {"dt": 0.25}), ({"with_dt": True}, {})],
    ids=["GenericActions-dt", "env-dt"],
)
def test_declared_dt_silences_the_warning(env_kw, adapter_kw):
    dec = Counting()
    env = shielded(Follow(**env_kw), GenericActions(**CONT, **adapter_kw), dec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.array([0.0], np.float32))
    assert dec.dts == pytest.approx([adapter_kw.get("dt", DT)] * 3)


def test_scene_time_silences_the_warning_and_gives_the_period():
    # the scenes carry time (0, 0.1, 0.2 s): the period comes from them, nothing to warn about
    # (the shield's control_dt 0.5 s is not the env's 0.1 s, so the two can be told apart)
    dec = Counting()
    env = CRIShield(
        Follow(stamp_time=True),
        scene_provider=provider,
        action_adapter=GenericActions(**CONT),
        decider=dec,
        shield_params={"control_dt": 0.5},
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.array([0.0], np.float32))
    assert dec.dts[1:] == pytest.approx([DT, DT])


def test_generic_actions_rejects_bad_dt():
    with pytest.raises(ValueError, match="dt"):
        GenericActions(dt=0.0)
    with pytest.raises(ValueError, match="dt"):
        GenericActions(dt=True)
