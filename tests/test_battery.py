"""The control-rate shield's behaviour battery (issue 7) on envs/testbed.

After Euro NCAP's AEB car-to-car rear protocol: stationary target (CCRs, ego 20-80 km/h), slower
target (CCRm, target 20 km/h, ego 30-80 km/h), braking target (CCRb, both 50 km/h, 12 m and
40 m gaps, -2 and -6 m/s^2), plus stop-and-go, no-threat passes of a parked and a slow car in
the next lane, and a faster car pulling away 2 s ahead in the ego's lane. Continuous (Box,
-9..+3 m/s^2) and generic discrete actions (IDLE 0, FASTER +2, SLOWER -4 m/s^2), 10 Hz and 2 Hz
control, a driver that never brakes.

Targets (issue 7): 0 collisions wherever the declared braking can avoid one (decided by
:func:`avoidable`, closed-form kinematics: the test demands only what physics allows), the ego
moving again once the road ahead is clear while the driver asks for speed, at most 10 % speed
loss in the no-threat passes, and every applied action inside the action space with its dtype.
The baselines (no shield) prove the scenarios are real: the never-braking driver crashes in
every rear-end scenario.
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from envs.testbed import (
    CASES,
    ActionSet,
    Actor,
    BatteryCase,
    Group,
    TestbedEnv,
    battery_cases,
    reference_avoidable,
    run_case,
)
from envs.testbed import testbed_scene as scene_of
from envs.testbed.actions import action_in_space
from envs.testbed.cases import KMH, REAR_END_GROUPS
from envs.testbed.geometry import EGO_LENGTH, boxes_overlap
from envs.testbed.profiles import brake_to_stop, constant, parked, stop_and_go
from envs.testbed.runner import reaction_time

ROOT = Path(__file__).resolve().parents[1]
ACTIONS = (ActionSet.CONTINUOUS.value, ActionSet.DISCRETE.value)
RATES = {"10Hz": 0.1, "2Hz": 0.5}
#: full braking each action set declares [m/s^2] (contract.md: accel_limits (-9, 3); SLOWER -4)
FULL_BRAKE = {"continuous": 9.0, "discrete": 4.0}
MAX_SPEED_LOSS = 0.10  # no-threat passes (issue 7)
DRIVE_OFF_WITHIN = 5.0  # [s] after the lead drives off ...
DRIVE_OFF_SPEED = 3.0  # [m/s] ... the ego is faster than this
MAX_STOPPED_CLEAR = 2.0  # [s] standing while the road ahead is clear and the driver asks for speed


def by_group(*groups: Group) -> list[BatteryCase]:
    return [s for s in battery_cases() if s.group in groups]


def configs():
    return [(a, dt) for a in ACTIONS for dt in RATES.values()]


def config_ids():
    return [f"{a}-{name}" for a in ACTIONS for name in RATES]


# ---- what physics allows ------------------------------------------------------------------------


def rear_end_min_gap(sc: BatteryCase, action_set: str, dt: float, step: float = 1e-3) -> float:
    """Smallest bumper gap [m] to the lead when the ego brakes as soon as it can know it must.

    The reference driver holds its initial speed v0 until the reaction tick t_r (t = 0 when the
    threat's motion is visible from the start; else the first control tick after the lead's
    braking onset, since the tick at the onset still sees the old speed), then brakes with the
    action set's full declared deceleration a (9 m/s^2 continuous, 4 m/s^2 discrete):

        x_ego(t) = v0 t                                   for t <= t_r
                 = v0 t_r + v0 tau - a tau^2 / 2           tau = min(t - t_r, v0 / a)

    and the lead's rear follows its closed-form profile. Negative: a collision even then.
    """
    (lead,) = sc.actors
    t = np.arange(0.0, sc.max_time + step, step)
    v0, a = sc.ego_speed, FULL_BRAKE[action_set]
    t_r = reaction_time(sc, dt)
    tau = np.clip(t - t_r, 0.0, v0 / a)
    x_ego = v0 * np.minimum(t, t_r) + v0 * tau - 0.5 * a * tau**2
    s_lead, _ = lead.profile.state(t)
    gap = (lead.x + s_lead - lead.length / 2) - (x_ego + EGO_LENGTH / 2)
    return float(gap.min())


def avoidable(sc: BatteryCase, action_set: str, dt: float) -> bool:
    """Whether the declared braking, applied at the first informed control tick, avoids a collision."""
    assert sc.group in REAR_END_GROUPS
    return rear_end_min_gap(sc, action_set, dt) > 0.0


def demanded(groups, action_sets=ACTIONS):
    """(scenario, action set, rate) cases where physics allows 0 collisions, as pytest params."""
    out = []
    for sc in by_group(*groups):
        for a in action_sets:
            for name, dt in RATES.items():
                if avoidable(sc, a, dt):
                    out.append(pytest.param(sc.name, a, dt, id=f"{sc.name}-{a}-{name}"))
    return out


def test_avoidability_known_values():
    # CCRb 12 m, lead -6 m/s^2 from 50 km/h at t = 2 s; at 2 Hz the ego reacts at t_r = 2.5 s:
    # then the gap is 12 - 6 * 0.5^2 / 2 = 11.25 m, the lead at v0 - 3 m/s, still 10.889^2 / 12 =
    # 9.881 m from its stop. Discrete (-4): the ego needs v0^2 / 8 = 24.113 m -> gap -2.98 m.
    sc = CASES["CCRb-12m-6"]
    v0 = 50 * KMH
    assert reaction_time(sc, 0.5) == pytest.approx(2.5) and reaction_time(sc, 0.1) == pytest.approx(2.1)
    expected = 11.25 + (v0 - 3.0) ** 2 / 12 - v0**2 / 8
    assert expected == pytest.approx(-2.98, abs=0.01)
    assert rear_end_min_gap(sc, "discrete", 0.5) == pytest.approx(expected, abs=0.02)
    # Continuous (-9): closing 3 m/s at t_r, shrinking at 9 - 6 = 3 m/s^2 -> 1.5 m more -> 9.75 m
    assert rear_end_min_gap(sc, "continuous", 0.5) == pytest.approx(11.25 - 1.5, abs=0.01)
    # at 10 Hz the discrete ego reacts 0.4 s earlier and stops in time
    assert avoidable(sc, "discrete", 0.1) and not avoidable(sc, "discrete", 0.5)
    # CCRs at 80 km/h starts at TTC 4 s: 88.9 m; stopping from 22.2 m/s takes 27.4 m (-9), 61.7 m (-4)
    sc = CASES["CCRs-80"]
    v0 = 80 * KMH
    assert rear_end_min_gap(sc, "continuous", 0.5) == pytest.approx(4 * v0 - v0**2 / 18, abs=0.01)
    assert rear_end_min_gap(sc, "discrete", 0.5) == pytest.approx(4 * v0 - v0**2 / 8, abs=0.01)


@pytest.mark.parametrize("action_set,dt", configs(), ids=config_ids())
def test_env_reference_agrees_with_kinematics(action_set, dt):
    # the testbed's own integrator (sub-steps, boxes) reaches the same verdict as closed form
    for sc in by_group(*REAR_END_GROUPS):
        assert reference_avoidable(sc, action_set, dt) == avoidable(sc, action_set, dt), sc.name


def test_the_battery_demands_almost_everything():
    n_all = len(by_group(*REAR_END_GROUPS)) * len(ACTIONS) * len(RATES)
    n = len(demanded(REAR_END_GROUPS))
    assert n_all - n == 1  # only CCRb-12m-6 with SLOWER (-4) at 2 Hz is beyond physics


# ---- the testbed env ------------------------------------------------------------------------------


@pytest.mark.parametrize("action_set", [a.value for a in ActionSet])
@pytest.mark.parametrize("dt", RATES.values())
def test_check_env(action_set, dt):
    check_env(TestbedEnv("CCRb-12m-6", dt=dt, action_set=action_set), skip_render_check=True)


def test_same_seed_same_trajectory():
    def run(seed):
        env = TestbedEnv("stop-and-go-50", dt=0.1, action_set="discrete", jitter=2.0)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(50):
            obs, r, te, tr, _ = env.step(int(rng.integers(3)))
            out.append(np.append(obs, r))
            if te or tr:
                break
        return np.concatenate(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))  # the seed moves the road users (jitter)


def test_profiles_known_values():
    p = brake_to_stop(20.0, 2.0, 4.0)  # stops 5 s after the onset, 20^2 / 8 = 50 m later
    assert p.state(1.0) == pytest.approx((20.0, 20.0))
    assert p.state(4.0) == pytest.approx((40.0 + 40.0 - 8.0, 12.0))
    assert p.state(7.0) == pytest.approx((90.0, 0.0)) and p.state(30.0) == pytest.approx((90.0, 0.0))
    g = stop_and_go(10.0, 1.0, 5.0, 3.0, 2.0)  # stops at 3 s (10 m later), goes at 6 s, 10 m/s at 11 s
    assert g.state(4.5) == pytest.approx((20.0, 0.0))
    assert g.state(8.0) == pytest.approx((24.0, 4.0))
    assert g.state(12.0) == pytest.approx((20.0 + 25.0 + 10.0, 10.0))
    s, v = g.state(np.array([0.0, 4.5, 12.0]))
    np.testing.assert_allclose(s, [0.0, 20.0, 55.0])
    np.testing.assert_allclose(v, [10.0, 0.0, 10.0])
    assert constant(3.0).state(2.0) == (6.0, 3.0) and parked().state(9.0) == (0.0, 0.0)
    with pytest.raises(ValueError, match="phases"):
        stop_and_go(10.0, 1.0, 5.0, -3.0, 2.0)  # goes before it has stopped


def test_crossing_car_arrives_on_time():
    sc = CASES["crossing-50"]
    env = TestbedEnv(sc)
    (car,) = sc.actors
    x, y, vx, vy = car.pose(4.0)
    assert (x, y) == pytest.approx((50 * KMH * 4.0, 0.0)) and (vx, vy) == pytest.approx((0.0, 30 * KMH))
    assert sc.zone == pytest.approx((x - 1.0, x + 1.0))
    scene = scene_of(env)
    assert scene.objects.ids == ("crossing",) and scene.time == 0.0
    assert scene.objects.vy[0] == pytest.approx(30 * KMH) and scene.ego.speed == pytest.approx(50 * KMH)
    assert scene.road.lanes == 2 and scene.road.lane_width == 3.5


def test_ego_braking_distance_and_no_reverse():
    sc = BatteryCase("empty", Group.NO_THREAT, 20.0, (), 5.0)
    for dt in RATES.values():
        env = TestbedEnv(sc, dt=dt)
        env.reset(seed=0)
        speeds = []
        done = False
        while not done:
            _, _, te, tr, info = env.step(np.array([-1.0], np.float32))
            speeds.append(info["speed"])
            done = te or tr
        assert env.x == pytest.approx(20.0**2 / 18.0, abs=1e-9) and min(speeds) == 0.0
    env = TestbedEnv(sc, dt=0.5, action_set="discrete")
    env.reset(seed=0)
    assert env.step(1)[4]["speed"] == pytest.approx(21.0)  # FASTER: +2 m/s^2 for 0.5 s
    assert env.step(2)[4]["speed"] == pytest.approx(19.0)  # SLOWER: -4
    assert env.step(0)[4]["speed"] == pytest.approx(19.0)  # IDLE
    env = TestbedEnv(sc, dt=0.1)
    env.reset(seed=0)
    assert env.step(np.array([0.5], np.float32))[4]["speed"] == pytest.approx(20.15)  # 0.5 * 3 m/s^2


def test_collision_between_control_ticks_is_caught():
    # a 0.5 m post at x = 8: the ego's box at 30 m/s is [-2.5, 2.5] at t = 0 and [12.5, 17.5] at
    # t = 0.5 s, so checking at the 2 Hz ticks alone misses it; the 0.02 s sub-steps catch it
    post = Actor("post", 8.0, 0.0, parked(), length=0.5, width=0.5)
    sc = BatteryCase("post", Group.CCRS, 30.0, (post,), 1.0)
    coarse = TestbedEnv(sc, dt=0.5, substep=0.5)
    coarse.reset(seed=0)
    assert not coarse.step(np.zeros(1, np.float32))[4]["crashed"]
    fine = TestbedEnv(sc, dt=0.5)
    fine.reset(seed=0)
    _, r, te, tr, info = fine.step(np.zeros(1, np.float32))
    assert te and not tr and info["crashed"] and r == -1.0 and fine.t < 0.2
    assert info["impact_speed"] == pytest.approx(30.0) and info["impact_relative_speed"] == pytest.approx(
        30.0
    )


def test_box_overlap_oriented():
    a = (0.0, 0.0, 0.0, 5.0, 2.0)
    assert boxes_overlap(a, (4.9, 0.0, 0.0, 5.0, 2.0)) and not boxes_overlap(a, (5.1, 0.0, 0.0, 5.0, 2.0))
    # a crossing car (heading pi/2): 2 m along x, 5 m along y
    assert boxes_overlap(a, (3.4, 0.0, math.pi / 2, 5.0, 2.0))
    assert not boxes_overlap(a, (3.6, 0.0, math.pi / 2, 5.0, 2.0))
    assert not boxes_overlap(a, (0.0, 3.6, math.pi / 2, 5.0, 2.0))
    # rotated 45 degrees: its corner reaches 3.54 m from its centre along x
    assert boxes_overlap(a, (2.5 + 3.4, 0.0, math.pi / 4, 5.0, 5.0))
    assert not boxes_overlap(a, (2.5 + 3.6, 0.0, math.pi / 4, 5.0, 5.0))


def test_lane_change_discrete5():
    sc = CASES["pass-parked-50"]  # 3 lanes of 3.5 m, the ego in the middle one
    env = TestbedEnv(sc, dt=0.5, action_set="discrete5", lane_change_time=2.0)
    env.reset(seed=0)
    env.step(4)  # LANE_RIGHT
    assert env.y == pytest.approx(3.5 + 0.875) and scene_of(env).ego.heading > 0
    for _ in range(3):
        env.step(1)
    assert env.y == pytest.approx(7.0) and env.ego_heading == 0.0
    env.step(4)  # no lane to the right of lane 2
    assert env.y == pytest.approx(7.0)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="dt"):
        TestbedEnv(dt=0.0)
    with pytest.raises(ValueError, match="action_set"):
        TestbedEnv(action_set="steering")
    with pytest.raises(ValueError, match="scenario"):
        TestbedEnv("CCRx-50")
    with pytest.raises(ValueError, match="accel_limits"):
        TestbedEnv(accel_limits=(9.0, 3.0))
    env = TestbedEnv(action_set="discrete")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(3)
    env = TestbedEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="observation space"):
        env.reset(options={"scenario": "pass-parked-50"})  # 3 lanes instead of 2


def test_action_in_space_checks_the_dtype():
    box, disc = TestbedEnv().action_space, TestbedEnv(action_set="discrete").action_space
    assert action_in_space(box, np.array([0.5], np.float32))
    assert not action_in_space(box, np.array([0.5]))  # float64 on a float32 Box (issue 7)
    assert not action_in_space(box, np.array([1.5], np.float32)) and not action_in_space(box, [0.5])
    assert action_in_space(disc, 2) and action_in_space(disc, np.int64(0))
    assert not action_in_space(disc, 3) and not action_in_space(disc, True) and not action_in_space(disc, 1.0)


def test_missed_ticks_empty_the_scene_only():
    env = TestbedEnv("CCRs-50", dt=0.5, missed_ticks=(1, 2))
    obs0, _ = env.reset(seed=0)
    seen = [len(scene_of(env).objects)]
    for _ in range(3):
        obs, *_ = env.step(np.zeros(1, np.float32))
        seen.append(len(scene_of(env).objects))
    assert seen == [1, 0, 0, 1]
    assert obs[2] < obs0[2] < env.sensor_range  # the observation still sees the target
    with pytest.raises(ValueError, match="missed_ticks"):
        TestbedEnv(missed_ticks=(-1,))


def test_scenarios_are_euro_ncap_like():
    names = {s.name for s in battery_cases()}
    assert {f"CCRs-{v}" for v in range(20, 90, 10)} <= names
    assert {f"CCRm-{v}" for v in range(30, 90, 10)} <= names
    assert {"CCRb-12m-2", "CCRb-12m-6", "CCRb-40m-2", "CCRb-40m-6"} <= names
    for s in by_group(Group.CCRS, Group.CCRM):
        (t,) = s.actors
        gap = t.x - (t.length + EGO_LENGTH) / 2
        closing = s.ego_speed - t.profile.speed
        assert gap == pytest.approx(max(4.0 * closing, 20.0))  # initial TTC 4 s, at least 20 m
    for s in by_group(Group.NO_THREAT):
        (car,) = s.actors
        lane = 0.0 if s.name.startswith("follow-faster") else s.lane_width  # the ego's / the next lane
        assert abs(car.y - s.ego_y) == pytest.approx(lane)
        assert 50 * KMH - 1e-9 <= s.ego_speed <= 80 * KMH + 1e-9


# ---- baselines: the scenarios are real --------------------------------------------------------------


@functools.cache
def episode(name: str, action_set: str, dt: float, shield: str = "cri"):
    return run_case(CASES[name], action_set, dt, shield)


@pytest.mark.parametrize("action_set,dt", configs(), ids=config_ids())
def test_never_braking_driver_crashes_without_shield(action_set, dt):
    for sc in by_group(*REAR_END_GROUPS):
        r = episode(sc.name, action_set, dt, "none")
        assert r.crashed and r.impact_relative_speed > 1.0, sc.name


@pytest.mark.parametrize("action_set,dt", configs(), ids=config_ids())
def test_no_threat_passes_are_free_without_shield(action_set, dt):
    for sc in by_group(Group.NO_THREAT):
        r = episode(sc.name, action_set, dt, "none")
        assert not r.crashed and r.speed_loss < 0.01, sc.name
        (car,) = sc.actors
        if sc.name.startswith("follow-faster"):
            assert r.min_gap >= car.x - EGO_LENGTH, sc.name  # it pulls away
            continue
        car_front = car.x + car.profile.state(r.times[-1])[0] + car.length / 2
        assert r.x_final - EGO_LENGTH / 2 > car_front, sc.name  # it has passed the car


# ---- the shield -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name,action_set,dt", demanded((Group.CCRS, Group.CCRM, Group.CCRB)))
def test_shield_avoids_rear_end_collision(name, action_set, dt):
    r = episode(name, action_set, dt)
    assert not r.crashed, (
        f"{name} {action_set} dt={dt}: collision at {r.crash_time:.2f} s, "
        f"impact {r.impact_relative_speed:.1f} m/s relative"
    )


@pytest.mark.parametrize("name,action_set,dt", demanded((Group.STOP_AND_GO,)))
def test_stop_and_go_no_collision_and_no_freezing(name, action_set, dt):
    sc = CASES[name]
    r = episode(name, action_set, dt)
    assert not r.crashed, f"collision at {r.crash_time:.2f} s"
    t_go = sc.drive_off_time
    fast = max((v for t, v in zip(r.times, r.speeds) if t_go <= t <= t_go + DRIVE_OFF_WITHIN), default=0.0)
    assert fast > DRIVE_OFF_SPEED, f"{fast:.2f} m/s at most within {DRIVE_OFF_WITHIN} s after the lead left"
    assert r.speeds[-1] > 0.5 * sc.ego_speed, f"ends at {r.speeds[-1]:.2f} m/s"
    assert r.stopped_clear_time <= MAX_STOPPED_CLEAR, f"stood {r.stopped_clear_time:.1f} s on a clear road"


@pytest.mark.parametrize("action_set,dt", configs(), ids=config_ids())
@pytest.mark.parametrize("name", [s.name for s in by_group(Group.NO_THREAT)])
def test_no_phantom_braking_passing_the_next_lane(name, action_set, dt):
    r = episode(name, action_set, dt)
    assert not r.crashed
    assert r.speed_loss <= MAX_SPEED_LOSS, f"{r.v0:.1f} -> {r.v_min:.1f} m/s ({100 * r.speed_loss:.0f} %)"


#: missed detections: every third scene from tick 2 on holds no objects (one frame at a time)
EVERY_THIRD = tuple(range(2, 1000, 3))
PERMANENCE = ("CCRs-50", "CCRs-80", "CCRb-12m-6", "CCRb-40m-6", "stop-and-go-50")


@pytest.mark.parametrize(
    "name,action_set,dt", [p for p in demanded(REAR_END_GROUPS) if p.values[0] in PERMANENCE]
)
def test_one_missed_frame_does_not_clear_the_road(name, action_set, dt):
    # issue 7 item 4: objects that vanish for a frame are kept, so the road never looks clear
    r = run_case(CASES[name], action_set, dt, "cri", missed_ticks=EVERY_THIRD)
    assert not r.crashed, f"collision at {r.crash_time:.2f} s with every third scene empty"


@pytest.mark.parametrize("action_set,dt", configs(), ids=config_ids())
def test_applied_action_always_in_the_action_space(action_set, dt):
    bad = [sc.name for sc in battery_cases() if not episode(sc.name, action_set, dt).actions_ok]
    assert not bad, f"info['action_applied'] outside the action space (or its dtype) in {bad}"


# each example is a whole episode: no shrinking (a failure reports its unshrunk example)
@settings(max_examples=25, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(
    name=st.sampled_from(sorted(CASES)),
    action_set=st.sampled_from(ACTIONS),
    dt=st.sampled_from(list(RATES.values())),
    seed=st.integers(0, 2**16),
)
def test_applied_action_in_space_for_any_policy(name, action_set, dt, seed):
    rng = np.random.default_rng(seed)
    edges = np.array([-1.0, 0.0, 1.0], np.float32)

    def random_policy(obs):
        if action_set == "discrete":
            return int(rng.integers(3))
        u = rng.choice(edges) if rng.random() < 0.3 else rng.uniform(-1.0, 1.0)
        return np.array([u], np.float32)

    r = run_case(CASES[name], action_set, dt, "cri", policy=random_policy, seed=seed)
    assert r.actions_ok


@pytest.mark.parametrize("name", ["CCRb-12m-6", "crossing-50"])
def test_shielded_episode_is_deterministic(name):
    a = run_case(CASES[name], "continuous", 0.1, "cri")
    b = run_case(CASES[name], "continuous", 0.1, "cri")
    assert a.speeds == b.speeds and a.xs == b.xs


# ---- the battery script ----------------------------------------------------------------------------


def test_battery_script_quick(tmp_path):
    out_json = tmp_path / "battery.json"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    }
    r = subprocess.run(
        [sys.executable, "scripts/battery.py", "--quick", "--shields", "none,cri", "--json", str(out_json)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "| shield |" in r.stdout and "collisions" in r.stdout
    data = json.loads(out_json.read_text())
    rows = data["rows"]
    assert {row["shield"] for row in rows} == {"none", "cri"}
    none_ccr = [row for row in rows if row["shield"] == "none" and row["group"] in ("CCRs", "CCRm", "CCRb")]
    assert none_ccr and all(row["crashed"] for row in none_ccr)
    bad = subprocess.run(
        [sys.executable, "scripts/battery.py", "--quick", "--shields", "none,magic"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
        env=env,
    )
    assert bad.returncode == 2 and "--shields" in bad.stderr and "Traceback" not in bad.stderr
