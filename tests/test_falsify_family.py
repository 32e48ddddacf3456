"""The falsifier's highway-env family targets: their space, episode, robustness, oracle and CLI."""

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.falsify import family
from agents.falsify.counterexample import Counterexample, load, replay, reproduces
from agents.falsify.episode import EPS, evaluate
from agents.falsify.search import Sampler, settings_for
from agents.falsify.space import (
    BATTERY_TARGETS,
    FALSIFY_SEED_OFFSET,
    FAMILY_TARGETS,
    SPACES,
    Target,
    ThreatCar,
    build,
    check_params,
    family_point,
)
from envs.suite import FAMILIES
from envs.testbed.geometry import box_distance, box_gap
from shield.filter.contracts import ShieldKind

ROOT = Path(__file__).resolve().parents[1]


def test_box_gap_by_hand():
    a = (0.0, 0.0, 0.0, 5.0, 2.0)
    assert box_gap(a, (10.0, 0.0, 0.0, 5.0, 2.0)) == pytest.approx(5.0)  # 10 - 2.5 - 2.5
    assert box_gap(a, (10.0, 0.0, math.pi / 2, 5.0, 2.0)) == pytest.approx(6.5)  # 10 - 2.5 - 1
    assert box_gap(a, (0.0, 4.0, 0.0, 5.0, 2.0)) == pytest.approx(2.0)  # side by side, next lane
    # a 2 m square turned 45 deg at (3, 3): its corner (3, 3 - sqrt 2) against a's corner (2.5, 1)
    assert box_gap(a, (3.0, 3.0, math.pi / 4, 2.0, 2.0)) == pytest.approx(math.hypot(0.5, 2 - math.sqrt(2)))
    assert box_gap(a, (4.9, 0.0, 0.0, 5.0, 2.0)) == 0.0  # overlapping


_box = st.tuples(
    st.floats(-20, 20), st.floats(-20, 20), st.floats(-math.pi, math.pi), st.floats(1, 6), st.floats(1, 3)
)


@settings(max_examples=200, deadline=None)
@given(_box, _box)
def test_box_gap_is_symmetric_and_at_least_the_hulls_distance(a, b):
    g = box_gap(a, b)
    assert g == pytest.approx(box_gap(b, a), abs=1e-9)
    assert g >= box_distance(a, b) - 1e-9  # the axis-aligned hulls contain the boxes
    assert g <= math.hypot(a[0] - b[0], a[1] - b[1]) + 1e-9  # never more than the centres' distance


def test_family_targets_are_the_suites_families():
    assert [t.value for t in FAMILY_TARGETS if t is not Target.INTERSECTION_THREAT] == list(FAMILIES)
    assert [t.family for t in FAMILY_TARGETS] == [*FAMILIES, "intersection"]
    assert all(t.is_family for t in FAMILY_TARGETS) and not any(t.is_family for t in BATTERY_TARGETS)
    assert [p.name for p in SPACES[Target.MERGE]] == ["visibility", "scenario"]
    assert [p.name for p in SPACES[Target.INTERSECTION]][2:] == ["initial_vehicle_count", "spawn_probability"]


def test_a_family_point_is_its_scenario():
    p = {"visibility": 3, "scenario": 41, "vehicles_density": 1.5, "vehicles_count": 30}
    point = family_point(Target.HIGHWAY, p)
    assert (point.family, point.visibility, point.env_seed) == (
        "highway",
        "very_poor",
        FALSIFY_SEED_OFFSET + 41,
    )
    assert point.env_config == {"vehicles_density": 1.5, "vehicles_count": 30}
    assert isinstance(point.env_config["vehicles_count"], int)
    assert family_point(Target.TWO_WAY, {"visibility": 0, "scenario": 0}).env_config == {}
    with pytest.raises(ValueError, match=r"params\.visibility must be .*got 4"):
        family_point(Target.TWO_WAY, {"visibility": 4, "scenario": 0})
    with pytest.raises(ValueError, match=r"params\.vehicles_count must be an integer, got 30\.5"):
        check_params(
            Target.EXIT, {"visibility": 0, "scenario": 0, "vehicles_density": 1.5, "vehicles_count": 30.5}
        )
    with pytest.raises(ValueError, match="highway-env family, not a battery target"):
        build(Target.MERGE, {"visibility": 0, "scenario": 0})
    with pytest.raises(ValueError, match="battery target, not a highway-env family"):
        family_point(Target.REAR, {})


THREAT_POINT = {
    "visibility": 1,
    "scenario": 7,
    "initial_vehicle_count": 10,
    "spawn_probability": 0.6,
    "threat_from": 3,
    "threat_exit": 2,
    "threat_speed": 10.0,
    "threat_arrival": 1.5,
}


def test_a_threat_point_is_the_intersection_with_its_scripted_car():
    point = family_point(Target.INTERSECTION_THREAT, THREAT_POINT)
    want = ("intersection", "moderate", FALSIFY_SEED_OFFSET + 7)
    assert (point.family, point.visibility, point.env_seed) == want
    assert point.env_config == {"initial_vehicle_count": 10, "spawn_probability": 0.6}
    # from the east (3), straight on (3 + 2 = 5 -> 1, the west), 10 m/s, 1.5 s out: 100 - 15 = 85 m
    assert point.threat == ThreatCar(approach=3, exit=1, start=85.0, speed=10.0)
    plain = {k: THREAT_POINT[k] for k in list(THREAT_POINT)[:4]}
    assert family_point(Target.INTERSECTION, plain).threat is None
    with pytest.raises(ValueError, match=r"params\.threat_from must be .*got 0"):
        family_point(Target.INTERSECTION_THREAT, {**THREAT_POINT, "threat_from": 0})


def test_the_threat_is_placed_at_every_reset_with_room_around_it():
    import gymnasium as gym
    import highway_env  # noqa: F401
    import numpy as np

    from envs.highway.patches import restore_vehicle_classes

    restore_vehicle_classes()
    car = ThreatCar(approach=1, exit=3, start=40.0, speed=7.0)
    env = family.place_threat(gym.make("intersection-v0"), car)
    for seed in (5, 6):
        env.reset(seed=seed)
        u = env.unwrapped
        lane = u.road.network.get_lane(("o1", "ir1", 0))
        found = [v for v in u.road.vehicles if np.allclose(v.position, lane.position(40.0, 0.0))]
        assert len(found) == 1 and found[0].speed == 7.0 and found[0].lane_index == ("o1", "ir1", 0)
        assert found[0].route[-1][1] == "o3"
        others = [v for v in u.road.vehicles if v is not found[0] and v is not u.vehicle]
        assert all(np.linalg.norm(v.position - found[0].position) >= family.THREAT_ROOM for v in others)
    env.close()


def test_a_threat_episode_repeats_exactly():
    a = evaluate(Target.INTERSECTION_THREAT, ShieldKind.CRI, THREAT_POINT, 3)
    assert a == evaluate(Target.INTERSECTION_THREAT, ShieldKind.CRI, THREAT_POINT, 3)
    # the same point without its car is another scenario
    plain = {k: THREAT_POINT[k] for k in list(THREAT_POINT)[:4]}
    assert evaluate(Target.INTERSECTION, ShieldKind.CRI, plain, 3).robustness != a.robustness


def test_a_family_searchs_settings_depend_on_its_policy_and_config():
    a = settings_for(Target.MERGE, ShieldKind.CRI, Sampler.TPE, 0)
    assert a == settings_for(Target.MERGE, ShieldKind.CRI, Sampler.TPE, 0)
    assert a.space != settings_for(Target.ROUNDABOUT, ShieldKind.CRI, Sampler.TPE, 0).space
    ctx = family.context(Target.MERGE)
    assert len(ctx["policy_sha256"]) == 64 and ctx["shield_config"]


def test_family_robustness_is_negative_exactly_on_a_collision():
    assert family.robustness(family.FamilyTrace(min_gap=2.0)) == 2.0
    hit = family.FamilyTrace(min_gap=0.0, crashed=True, impact_relative_speed=4.0)
    assert family.robustness(hit) == pytest.approx(-(16 / 16 + EPS))  # v^2 / (2 * 8 m/s^2) + EPS


def test_a_family_episode_is_recorded_every_simulation_step_and_repeats_exactly():
    point = family_point(Target.ROUNDABOUT, {"visibility": 1, "scenario": 3})
    tr = family.rollout(point, ShieldKind.CRI, seed=7)
    dt = 1 / 15  # roundabout-v0 simulates at 15 Hz, decides at 1 Hz
    assert len(tr.times) == len(tr.ego) == 15 * tr.steps + 1
    assert tr.times[1] == pytest.approx(dt, abs=1e-6) and tr.others  # times kept to the microsecond
    again = family.rollout(point, ShieldKind.CRI, seed=7)
    assert (again.min_gap, again.ego[-1], again.crashed) == (tr.min_gap, tr.ego[-1], tr.crashed)
    ev = evaluate(Target.ROUNDABOUT, ShieldKind.CRI, {"visibility": 1, "scenario": 3}, 7)
    assert ev.robustness == (family.robustness(tr)) and (ev.robustness > 0) == (not ev.crashed)


def test_a_family_collision_is_judged_by_the_reference_drivers():
    """The unshielded two-way ego's collision: feasible exactly when IDM/MOBIL avoids it there.

    (The policy unshielded is the episode itself, so it cannot be the plan that avoids it.)
    """
    p = {"visibility": 3, "scenario": 5}
    ev = evaluate(Target.TWO_WAY, ShieldKind.NONE, p, 7)
    assert ev.crashed and ev.robustness < -1.0
    point = family_point(Target.TWO_WAY, p)
    idm = family.rollout(point, ShieldKind.NONE, 7, driver="idm")
    assert ev.feasible == (not idm.crashed)
    assert ev.oracle_plan == ("idm" if not idm.crashed else None)


def test_cli_falsifies_a_family_and_replays_its_collision_with_a_figure(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "agents.cli", "falsify", "--target", "two_way", "--shield", "cri"]
    r = subprocess.run(
        [*cmd, "--sampler", "random", "--budget", "3", "--run-dir", str(run)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "# 3 trials" in r.stdout and (run / "evaluations.csv").read_text().count("\n") == 4
    # a collision of the unshielded driver, as a counterexample file, replayed with its figure
    p = {"visibility": 3.0, "scenario": 5.0}
    ev = evaluate(Target.TWO_WAY, ShieldKind.NONE, p, 7)
    cx = Counterexample(Target.TWO_WAY, ShieldKind.NONE, p, 7, ev.robustness, ev.feasible, ev.oracle_plan)
    path = tmp_path / "cx.yaml"
    path.write_text(cx.to_yaml())
    assert yaml.safe_load(path.read_text())["target"] == "two_way"
    assert reproduces(load(path), replay(load(path)))
    r = subprocess.run(
        [sys.executable, "-m", "agents.cli", "rollout", "--scenario", str(path), "--record"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert (
        "collision" in r.stdout and "reproduced" in r.stdout and path.with_suffix(".png").stat().st_size > 0
    )
    from PIL import Image

    with Image.open(path.with_suffix(".gif")) as gif:  # the animation: one frame per moment shown
        assert gif.n_frames > 10


def test_a_road_users_position_at_a_time_is_its_last_record_if_recent():
    from agents.falsify.counterexample import position_at

    path = [(0.0, 1.0, 2.0), (0.5, 3.0, 4.0), (1.0, 5.0, 6.0)]
    assert position_at(path, 0.7) == (3.0, 4.0) and position_at(path, 1.0) == (5.0, 6.0)
    assert position_at(path, -0.1) is None  # not on the road yet
    assert position_at(path, 2.0) is None and position_at(path, 1.4) == (5.0, 6.0)  # gone after tol 0.5 s
