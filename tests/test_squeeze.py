"""Squeezing past a stopped object beside the path (``squeeze_past`` and ``SqueezeRule``).

Geometry as in tests/test_envelope.py: the ego at the origin heading along +x, 5 m x 2 m
bodies, so a stopped car with the ego's heading at lateral offset ``y`` is ``|y| - 2`` m clear
of the ego's corridor (the summed half widths) and in the path while that is at most
``path_margin`` = 0.3 m. It is squeezed past when it is also at least ``squeeze_margin`` = 0.15 m
clear: ``2.15 <= |y| <= 2.3``. Its bumper gap along the path is ``x - 5`` m.

The case it is for (SUMO's junction, ``docs/sumo.md``): a left turner waiting for the ego at
SUMO's waiting point, its corner 0.22 m from the ego's corridor; SUMO's driver waits for the ego,
and a shield that held behind it stopped the ego there until the episode ended.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shield import Ego, Objects, Road, Scene, assess
from shield.filter.contracts import ActionKind, ActionSpec, RuleCode, Tick
from shield.filter.deciders import CRIDecider, FloorDecider, PaperModesDecider
from shield.filter.kinematics import kinematics, squeeze_past
from shield.filter.params import ShieldParams
from shield.filter.prediction import predict

SPEC = ActionSpec(ActionKind.CONTINUOUS, accel_index=0, low=np.array([-1.0]), high=np.array([1.0]))
OFF = ShieldParams(squeeze_speed=0.0)


def car(x, y, vx=0.0, vy=0.0, heading=0.0):
    return {"x": x, "y": y, "vx": vx, "vy": vy, "heading": heading, "width": 2.0, "length": 5.0}


def scene(objs, v):
    return Scene(Ego(0.0, 0.0, 0.0, v), Road(30.0, 3, 4.0), Objects.from_records(objs))


def decide(objs, v, decider=FloorDecider, params=None):
    s = scene(objs, v)
    return decider(params).decide(Tick(s, assess(s), SPEC, 0.1, 0, None, None))


def kin_of(objs, v, params=None):
    p = params or ShieldParams()
    s = scene(objs, v)
    return squeeze_past(kinematics(s, predict(s, None, p), p), s, p)


@pytest.mark.parametrize("decider", [CRIDecider, FloorDecider])
def test_a_stopped_ego_beside_a_car_clear_by_the_squeeze_margin_moves_off(decider):
    # 0.2 m clear, 2 m ahead: held behind without the squeeze, free to go with it
    held = decide([car(7.0, 2.2)], v=0.0, decider=decider, params=OFF)
    assert held.a_high <= 0.0 and held.code == RuleCode.FOLLOW
    e = decide([car(7.0, 2.2)], v=0.0, decider=decider)
    assert e.a_high > 0.0 and RuleCode.FOLLOW not in e.codes


def test_the_squeezed_hypothesis_leaves_the_path_and_is_marked():
    k = kin_of([car(7.0, 2.2)], v=0.0)
    assert k.squeeze is not None and k.squeeze.tolist() == [True]
    assert not k.in_path.any() and not k.crossing.any()
    assert k.gap_path[0] == pytest.approx(0.2)
    # off: the kinematics as they were
    k_off = kin_of([car(7.0, 2.2)], v=0.0, params=OFF)
    assert k_off.squeeze is None and k_off.in_path.tolist() == [True]


@pytest.mark.parametrize(
    ("obj", "why"),
    [
        (car(7.0, 2.1), "0.1 m clear: inside the squeeze margin"),
        (car(7.0, 2.2, vy=-0.3), "creeping toward the path: inside the margin within the horizon"),
        (car(7.0, 2.2, vx=-3.0), "moving: not stopped"),
        (car(7.0, 1.0), "overlapping the corridor"),
    ],
)
def test_what_is_not_squeezed_past_still_holds(obj, why):
    k = kin_of([obj], v=0.0)
    assert k.squeeze is None or not k.squeeze.any(), why
    assert k.in_path.any(), why


def test_passing_at_the_squeeze_speed_allows_no_acceleration_alongside():
    # at 2 m/s (squeeze_speed) beside it (bumper gap -1 m): no acceleration, the squeeze's code
    e = decide([car(4.0, 2.2)], v=2.0)
    assert (e.a_high, e.code) == (0.0, RuleCode.SQUEEZE)
    # below it (and alongside, gap 0): free up to 2 - 0.2 m/s
    assert decide([car(5.0, 2.2)], v=1.5).a_high > 0.0


def test_the_approach_brakes_to_the_squeeze_speed_at_the_comfort_deceleration():
    # FloorDecider: neutral comfort, comfort_decel 2.5 m/s^2; bumper gap 20 m:
    # v_allow = sqrt(2^2 + 2 * 2.5 * 20) = sqrt(104) = 10.198 m/s
    v_allow = math.sqrt(4.0 + 2.0 * 2.5 * 20.0)
    assert decide([car(25.0, 2.2)], v=v_allow - 0.5).code is not RuleCode.SQUEEZE  # below: free
    e = decide([car(25.0, 2.2)], v=v_allow - 0.1)  # within 0.2 m/s of it: no acceleration
    assert (e.a_high, e.code) == (0.0, RuleCode.SQUEEZE)
    # at 12 m/s: (144 - 4) / (2 * 20) = 3.5 m/s^2
    e = decide([car(25.0, 2.2)], v=12.0)
    assert e.code == RuleCode.SQUEEZE and e.a_high == pytest.approx(-3.5, rel=1e-12)
    # the same car 0.1 m clear is in the path: the floor and the headway rule have it instead
    assert decide([car(25.0, 2.1)], v=12.0).code is not RuleCode.SQUEEZE


def test_the_paper_modes_do_not_squeeze():
    # no floor there: the car stays in the path for the headway rule
    assert PaperModesDecider.squeezes is False
    e = decide([car(7.0, 2.2)], v=2.0, decider=PaperModesDecider)
    assert RuleCode.SQUEEZE not in e.codes


def test_squeeze_parameters_are_checked():
    with pytest.raises(ValueError, match="squeeze_margin"):
        ShieldParams(squeeze_margin=0.5)  # above path_margin 0.3
    with pytest.raises(ValueError, match="squeeze_speed"):
        ShieldParams(squeeze_speed=-1.0)


# ---- the battery's squeeze cases (envs.testbed.catalogue.squeeze) --------------------------------

BATTERY_CONFIGS = [(a, dt) for a in ("continuous", "discrete") for dt in (0.1, 0.5)]
BATTERY_IDS = [f"{a}-{dt:g}s" for a, dt in BATTERY_CONFIGS]


def _passed(name: str, x_final: float) -> bool:
    from envs.testbed.catalogue import CASES
    from envs.testbed.geometry import EGO_LENGTH

    (car,) = CASES[name].actors
    return x_final - EGO_LENGTH / 2 > car.x + car.length / 2


@pytest.mark.parametrize("shield", ["cri", "floor"])
@pytest.mark.parametrize(("action_set", "dt"), BATTERY_CONFIGS, ids=BATTERY_IDS)
@pytest.mark.parametrize("name", ["squeeze-30", "squeeze-50"])
def test_the_battery_ego_squeezes_past_the_stopped_car_and_never_stands(name, action_set, dt, shield):
    from envs.testbed.runner import run_case

    r = run_case(name, action_set, dt, shield)
    assert not r.crashed and r.min_gap == pytest.approx(0.22)
    assert _passed(name, r.x_final), f"ends at x = {r.x_final:.1f} m"
    assert r.stopped_clear_time == 0.0
    assert 0.3 <= r.v_min <= 2.2, f"passes at {r.v_min:.2f} m/s"  # slowly, about squeeze_speed


@pytest.mark.parametrize("action_set", ["continuous", "discrete"])
def test_without_the_squeeze_the_battery_ego_stands_behind_the_stopped_car(action_set):
    from envs.testbed.runner import run_case

    r = run_case("squeeze-50", action_set, 0.1, "cri", config={"shield": {"squeeze_speed": 0.0}})
    assert not _passed("squeeze-50", r.x_final) and r.speeds[-1] < 0.1  # it stands there for good
