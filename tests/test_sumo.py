"""The SUMO env (envs/sumo), its scene provider and adapter under the shield (issue 16 groundwork)."""

import math

import numpy as np
import pytest

pytest.importorskip("libsumo", reason="install the [sumo] extra: pip install -e '.[sumo]'")

import gymnasium as gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from envs.sumo import SumoEnv, sumo_actions, sumo_scene, vehicle_state  # noqa: E402
from envs.sumo.env import heading_of  # noqa: E402
from shield.wrappers import CRIShield  # noqa: E402


@pytest.fixture
def make():
    made = []

    def _make(**kw):
        env = SumoEnv(**kw)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


@pytest.mark.parametrize("discrete", [False, True], ids=["box", "discrete"])
def test_check_env(make, discrete):
    env = make(discrete=discrete, duration=3.0)
    check_env(env, skip_render_check=True)
    env.close()


def _rollout(env, seed, steps=40):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    rows = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (1,)).astype(np.float32))
        rows.append(obs)
        if terminated or truncated:
            break
    return np.array(rows), sumo_scene(env).to_dict() if env.sim is not None else None


def test_same_seed_same_episode(make):
    env = make(duration=10.0)
    a, scene_a = _rollout(env, 7)
    b, scene_b = _rollout(env, 7)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert scene_a == scene_b
    c, _ = _rollout(env, 8, steps=0)
    assert not np.array_equal(a[:1], c)


def test_one_simulation_per_process(make):
    first = make()
    first.reset(seed=0)
    with pytest.raises(RuntimeError, match="one SUMO simulation per process"):
        make().reset(seed=1)
    first.close()
    second = make()
    second.reset(seed=1)  # free again once the first is closed


def test_sumo_angles_and_front_bumpers():
    assert heading_of(90.0) == 0.0  # east
    assert heading_of(0.0) == pytest.approx(math.pi / 2)  # north
    assert heading_of(180.0) == pytest.approx(-math.pi / 2)  # south
    assert abs(heading_of(270.0)) == pytest.approx(math.pi)  # west
    # a 4 m car heading north-east (45 degrees clockwise from north), front bumper at (10, 10)
    x, y, h, vx, vy = vehicle_state(10.0, 10.0, 45.0, 2.0, 4.0)
    r = 2.0 / math.sqrt(2.0)
    assert (x, y) == pytest.approx((10.0 - r, 10.0 - r))
    assert h == pytest.approx(math.pi / 4)
    assert (vx, vy) == pytest.approx((math.sqrt(2.0), math.sqrt(2.0)))
    # heading south-west (225 degrees): the centre lies north-east of the front bumper
    x, y, h, _, _ = vehicle_state(0.0, 0.0, 225.0, 0.0, 4.0)
    assert (x, y) == pytest.approx((r, r)) and h == pytest.approx(-3 * math.pi / 4)


def test_the_provider_reads_the_live_simulation(make):
    env = make(duration=5.0)
    env.reset(seed=3)
    veh = env.sim.vehicle
    scene = sumo_scene(env)
    fx, fy = veh.getPosition("ego")
    # eastbound motorway, the ego on lane 1 of 3 (3.5 m lanes, centre line y = -5.25)
    assert (scene.ego.x, scene.ego.y) == pytest.approx((fx - 2.5, -5.25))
    assert scene.ego.heading == pytest.approx(0.0) and scene.ego.speed == pytest.approx(25.0)
    assert (scene.ego.length, scene.ego.width) == (5.0, 2.0)
    assert scene.time == pytest.approx(env.sim.simulation.getTime())
    assert scene.road.lanes == 3 and scene.road.lane_width == 3.5
    assert scene.road.speed_limit == pytest.approx(33.33)
    assert len(scene.objects) > 0 and "ego" not in scene.objects.ids
    vid = scene.objects.ids[0]
    i = 0
    ox, oy = veh.getPosition(vid)
    h = math.radians(90.0 - veh.getAngle(vid))
    half = veh.getLength(vid) / 2
    assert scene.objects.x[i] == pytest.approx(ox - half * math.cos(h))
    assert scene.objects.y[i] == pytest.approx(oy - half * math.sin(h))
    env.step(np.zeros(1, np.float32))
    later = sumo_scene(env)
    assert later.time == pytest.approx(scene.time + 0.1)
    assert set(later.objects.ids) & set(scene.objects.ids)  # stable ids


def test_gym_make():
    env = gym.make("SumoMotorway-v0", duration=1.0)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
    finally:
        env.close()


@pytest.mark.parametrize("discrete", [False, True], ids=["box", "discrete"])
def test_shielded_episode(make, discrete):
    base = make(discrete=discrete, duration=8.0)
    env = CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))
    obs, info = env.reset(seed=11)
    env.action_space.seed(11)
    done, steps, changed = False, 0, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
        steps += 1
        applied = info["action_applied"]
        assert env.action_space.contains(
            int(applied) if discrete else np.asarray(applied, np.float32).reshape(1)
        ), applied
        assert np.isfinite(obs).all() and math.isfinite(reward) and math.isfinite(info["cri"])
        assert math.isfinite(info["shield_a_low"]) and math.isfinite(info["shield_a_high"])
        changed += bool(info["shield_intervened"])
    assert steps > 1 and 0.0 <= info["intervention_rate"] <= 1.0


@pytest.mark.parametrize("discrete", [False, True], ids=["box", "discrete"])
def test_the_shield_stops_a_full_throttle_rear_end(make, discrete):
    # seed 1: full throttle (FASTER) hits the vehicle ahead within a few seconds unshielded
    throttle = 3 if discrete else np.ones(1, np.float32)
    crashed = {}
    for shielded in (False, True):
        base = make(discrete=discrete, duration=12.0)
        env = (
            CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))
            if shielded
            else base
        )
        env.reset(seed=1)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(throttle)
            done = terminated or truncated
        crashed[shielded] = info["crashed"]
        base.close()
    assert crashed == {False: True, True: False}


FAMILIES = ["motorway", "merge", "junction", "roundabout", "grid"]


@pytest.mark.parametrize("family", FAMILIES[1:])
def test_check_env_per_family(make, family):
    check_env(make(family=family, discrete=True, duration=3.0), skip_render_check=True)


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_episode_per_family(make, family):
    env = make(family=family, duration=6.0)
    a, scene_a = _rollout(env, 5, steps=60)
    b, scene_b = _rollout(env, 5, steps=60)
    assert np.array_equal(a, b) and scene_a == scene_b


@pytest.mark.parametrize("family", FAMILIES)
def test_check_env_with_the_rgb_array_render(make, family):
    check_env(make(family=family, discrete=True, duration=2.0, render_mode="rgb_array"))


def test_the_top_down_view_draws_the_ego_at_the_centre(make):
    from envs.sumo.render import COLOURS, GRASS, ROAD

    env = make(duration=3.0, render_mode="rgb_array")
    blank = env.render()  # before reset: grass only
    assert blank.shape == (300, 600, 3) and blank.dtype == np.uint8 and (blank == GRASS).all()
    env.reset(seed=3)
    frame = env.render()
    assert frame.shape == (300, 600, 3) and frame.dtype == np.uint8
    # the ego (5 m, front bumper at the centre, heading east at 4 px/m) is red, its lane grey
    assert tuple(frame[150, 290]) == COLOURS["ego"]
    assert tuple(frame[150, 330]) in (ROAD, *COLOURS.values(), (40, 90, 220))
    assert tuple(frame[10, 300]) == GRASS  # 35 m north of a 3-lane motorway
    assert make(duration=1.0).render() is None  # no render mode
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        make(render_mode="human")


def test_record_video_on_a_sumo_policy(tmp_path):
    from helpers import run_ok

    gif = tmp_path / "sumo.gif"
    args = ["--model", "models/ppo_sumo_merge", "--max-steps", "3", "--out", str(gif)]
    out = run_ok("scripts/record_video.py", *args, timeout=300)
    assert "3 frames (SumoMerge-v0)" in out and gif.stat().st_size > 0


def test_the_roundabout_runs_counter_clockwise_and_gives_way_to_the_ring(make):
    sumolib = pytest.importorskip("sumolib")
    from envs.sumo.network import ring_path

    assert ring_path("W", "E") == ("rWS", "rSE") and len(ring_path("N", "N")) == 4
    env = make(family="roundabout", duration=2.0)
    env.reset(seed=0)
    assert env.layout.ego_route == ("WR", "rWS", "rSE", "RE")
    net = sumolib.net.readNet(str(env.network()))
    (ring,) = net.getRoundabouts()
    assert sorted(ring.getEdges()) == ["rEN", "rNW", "rSE", "rWS"]
    # entering from the west arm, a car turns right (south): counter-clockwise, right-hand traffic
    assert [e.getID() for e in net.getEdge("WR").getOutgoing()] == ["rWS"]
    types = {env.sim.vehicle.getTypeID(v) for v in env.sim.vehicle.getIDList()}
    assert "ego" in types and types <= {"ego", "car", "impatient"}


def test_bad_settings_are_named(make):
    with pytest.raises(ValueError, match="family must be one of"):
        make(family="maze")
    with pytest.raises(ValueError, match="config: unknown key"):
        make(config={"lane": 2})
    with pytest.raises(ValueError, match="duration must be a number > 0"):
        make(duration=-1.0)
    assert make(config={"family": "junction"}).family == "junction"


def test_the_gym_ids_make_each_family():
    for env_id, family in (
        ("SumoMerge-v0", "merge"),
        ("SumoJunction-v0", "junction"),
        ("SumoRoundabout-v0", "roundabout"),
    ):
        env = gym.make(env_id, duration=1.0)
        try:
            env.reset(seed=0)
            assert env.unwrapped.family == family
        finally:
            env.close()


def _sumo_ego_collisions(path):
    """SUMO's own collision list (--collision-output): the distinct times the ego collided."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return len(
        {c.get("time") for c in root.iter("collision") if "ego" in (c.get("collider"), c.get("victim"))}
    )


def test_sumo_and_our_collision_counts_agree_on_every_episode(make, tmp_path):
    # full throttle unshielded (collides) and shielded, every family, a few seeds each
    ours, sumo = [], []
    for family in FAMILIES:
        for seed in range(3):
            for shielded in (False, True):
                out = tmp_path / f"{family}-{seed}-{shielded}.xml"
                base = make(family=family, discrete=True, collision_output=str(out))
                env = (
                    CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))
                    if shielded
                    else base
                )
                env.reset(seed=seed)
                done, crashed_steps, cost = False, 0, 0.0
                while not done:
                    _, _, terminated, truncated, info = env.step(3)  # FASTER
                    done = terminated or truncated
                    crashed_steps += bool(info["crashed"])
                    cost += info.get("cost_collision", 0.0)
                base.close()  # SUMO completes its collision file on close
                ours.append(crashed_steps)
                sumo.append(_sumo_ego_collisions(out))
                if shielded:
                    assert cost == crashed_steps and info["episode_cost_collision"] == crashed_steps
                assert info["crashed"] == (terminated and crashed_steps == 1)
    assert ours == sumo
    assert sum(sumo) >= 3  # the set has collisions to agree on


def test_make_env_gives_sumo_its_own_glue():
    from envs.factory import StackSpec, make_env

    env = make_env("SumoJunction-v0", StackSpec(info=True), env_config={"discrete": True, "duration": 1.0})
    try:
        env.reset(seed=0)
        _, _, _, _, info = env.step(1)
        assert math.isfinite(info["cri"]) and info["cost_collision"] == 0.0
    finally:
        env.close()


@pytest.mark.parametrize("family", ["merge", "junction", "roundabout", "grid"])
def test_the_map_has_the_nets_lanes_and_connections(make, family):
    sumolib = pytest.importorskip("sumolib")
    env = make(family=family, duration=2.0)
    env.reset(seed=0)
    lane_map = sumo_scene(env).lane_map
    net = sumolib.net.readNet(str(env.network()), withInternal=True)
    for edge in net.getEdges():
        for lane in edge.getLanes():
            got = lane_map.lanes[lane.getID()]
            want = {c.getViaLaneID() or c.getToLane().getID() for c in lane.getOutgoing()}
            assert set(got.successors) == want, lane.getID()
            assert got.width == pytest.approx(lane.getWidth())
            assert np.allclose(got.centre[[0, -1]], np.array(lane.getShape())[[0, -1]])
    route = lane_map.ego_route
    assert route[0] == env.sim.vehicle.getLaneID("ego")
    assert all(b in lane_map.lanes[a].successors for a, b in zip(route, route[1:]))
    last = {"merge": "m3_0", "junction": "CE_0", "roundabout": "RE_0", "grid": "g12_N1_0"}
    assert route[-1] == last[family]


def test_grid_paths_are_connected_with_at_most_one_turn():
    from envs.sumo.network import GRID_SIDES, GRID_SIZE, grid_path

    arms = [(side, k) for side in GRID_SIDES for k in range(GRID_SIZE)]
    paths = 0
    for entry in arms:
        for exit_ in arms:
            try:
                path = grid_path(entry, exit_)
            except ValueError:
                assert exit_[0] == entry[0] or {exit_[0], entry[0]} in ({"W", "E"}, {"S", "N"})
                continue
            paths += 1
            nodes = [e.split("_") for e in path]
            assert nodes[0][0] == f"{entry[0]}{entry[1]}" and nodes[-1][1] == f"{exit_[0]}{exit_[1]}"
            # each edge starts where the last one ended
            assert all(a[1] == b[0] for a, b in zip(nodes, nodes[1:]))
            # the grid nodes g<i><j> it passes: one block at a time, turning at most once
            cells = [(int(b[1]), int(b[2])) for _, b in nodes[:-1]]
            steps = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:])]
            assert all(abs(dx) + abs(dy) == 1 for dx, dy in steps)
            assert sum(a != b for a, b in zip(steps, steps[1:])) <= 1
    # from each of the 12 arms: the 3 + 3 arms on the two sides, and the one straight across
    assert paths == 12 * 7
    assert grid_path(("W", 1), ("N", 1)) == ("W1_g01", "g01_g11", "g11_g12", "g12_N1")


# --- the cost benchmark (the study on SUMO: tests/test_sumo_study.py) ----------------------------


def test_bench_sumo_smoke_and_bad_input():
    from helpers import one_error_line, run_ok, run_python

    out = run_ok("scripts/bench_sumo.py", "--seeds", "1", "--families", "merge", timeout=600)
    assert "| merge | 1 |" in out
    one_error_line(run_python("scripts/bench_sumo.py", "--families", "moon", timeout=120), "moon")
    one_error_line(run_python("scripts/bench_sumo.py", "--seeds", "0", timeout=120), "--seeds")


# --- perception degradation on SUMO -------------------------------------------------------------


def test_perception_at_good_visibility_is_ground_truth_within_its_range(make):
    from envs.sumo.perception import SumoPerception

    base = make(family="junction", discrete=True, duration=3.0)
    env = SumoPerception(base, "good", seed=1)
    obs, _ = env.reset(seed=4)
    scene, plain = sumo_scene(env), sumo_scene(base)  # the plain provider's radius is 200 m too
    assert scene.sight == plain.sight == 200.0
    assert scene.objects.ids == plain.objects.ids and np.array_equal(scene.objects.state, plain.objects.state)
    within = set(plain.objects.ids)
    assert env.ghosts == tuple(o for o in base.vehicles() if o.vid in within)  # exact copies
    assert len(within) < len(base.vehicles())  # the junction's arms reach beyond 200 m
    assert np.array_equal(obs, base.observe(env.ghosts))


def test_perception_drops_far_vehicles_adds_noise_and_repeats_with_the_seed(make):
    from envs.sumo.perception import SumoPerception

    def run(seed):
        base = make(discrete=True, duration=3.0)  # the motorway: neighbours within 35 m
        env = SumoPerception(base, "very_poor", seed=seed)
        env.reset(seed=2)
        seen = []
        for _ in range(10):
            obs, *_ = env.step(1)
            scene = sumo_scene(env)
            truth = {o.vid: o for o in base.vehicles()}
            ego = scene.ego
            for g in env.ghosts:  # the range applies to the true centre
                t = truth[g.vid]
                cx, cy = vehicle_state(t.front_x, t.front_y, t.angle, t.speed, t.length)[:2]
                assert math.hypot(cx - ego.x, cy - ego.y) <= 35.0
            assert scene.sight == 35.0 and scene.objects.ids == tuple(g.vid for g in env.ghosts)
            assert np.array_equal(obs, base.observe(env.ghosts))
            seen.append(env.ghosts)
        env.close()
        return seen, truth

    a, truth = run(7)
    assert a == run(7)[0]  # same seeds, same perception
    moved = [g for tick in a for g in tick if g.vid in truth]
    assert moved and any(g != truth[g.vid] for g in a[-1])  # noisy copies, not the truth
    assert a != run(8)[0]


def test_perception_rejects_bad_input(make):
    from envs.sumo.perception import SumoPerception

    with pytest.raises(ValueError, match="unknown visibility 'foggy'"):
        SumoPerception(make(duration=1.0), "foggy")
    with pytest.raises(TypeError, match="SumoPerception.seed must be an int"):
        SumoPerception(make(duration=1.0), "poor", seed=1.5)
    with pytest.raises(TypeError, match="needs a SumoEnv"):
        SumoPerception(gym.make("CartPole-v1"), "poor")


def test_check_env_with_perception(make):
    from envs.sumo.perception import SumoPerception

    check_env(SumoPerception(make(family="roundabout", discrete=True, duration=2.0), "poor", seed=3))


# --- the lane-change component of the Box action ------------------------------------------------


def test_box_lane_action_changes_lanes_and_the_shield_refuses_a_blocked_one(make):
    from envs.sumo.env import LANE_REQUEST

    env = make(lane_action=True, duration=4.0)
    assert env.action_space.shape == (2,)
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    lane = env.sim.vehicle.getLaneIndex("ego")
    for _ in range(15):  # hold the speed, ask for the left lane
        env.step(np.array([0.0, 1.0], np.float32))
    assert env.sim.vehicle.getLaneIndex("ego") == lane + 1
    env.step(np.array([0.0, -LANE_REQUEST + 0.01], np.float32))  # below the threshold: no change
    assert env.sim.vehicle.getLaneIndex("ego") == lane + 1

    spec = sumo_actions(env).spec(env)
    assert spec.lane_index == 1 and spec.lane_threshold == LANE_REQUEST
    assert [spec.lane_request(np.array([0.0, x])) for x in (0.5, 0.49, -0.5, -1.0)] == [1, 0, -1, -1]


def test_the_lane_component_of_a_refused_change_is_set_to_zero():
    from shield.filter.apply import apply_continuous
    from shield.filter.contracts import ActionKind, ActionSpec, Envelope

    spec = ActionSpec(
        kind=ActionKind.CONTINUOUS,
        accel_index=0,
        lane_index=1,
        low=np.array([-1.0, -1.0]),
        high=np.array([1.0, 1.0]),
        accel_limits=(-6.0, 3.0),
    )
    blocked_left = Envelope(a_low=-6.0, a_high=3.0, lane_change_positive=False)
    out, changed = apply_continuous(np.array([0.2, 0.9], np.float32), blocked_left, spec)
    assert changed and out.dtype == np.float32 and out[1] == 0.0 and out[0] == pytest.approx(0.2)
    out, changed = apply_continuous(np.array([0.2, -0.9], np.float32), blocked_left, spec)
    assert not changed and out[1] == pytest.approx(-0.9)  # the right side is open


def test_lane_action_bad_settings_are_named(make):
    from envs.generic import ActionAdapterError, GenericActions

    with pytest.raises(ValueError, match="lane_action is for the Box action"):
        make(discrete=True, lane_action=True)
    with pytest.raises(ValueError, match="lane_index 0 is already"):
        GenericActions(accel_index=0, lane_index=0)
    with pytest.raises(ValueError, match="lane_threshold"):
        GenericActions(steer_index=None, lane_index=1, lane_threshold=0.0)
    env = make(duration=1.0)  # a one-component Box
    with pytest.raises(ActionAdapterError, match="lane_index 1 is outside"):
        GenericActions(accel_index=0, steer_index=None, lane_index=1).spec(env)


def test_shielded_box_lane_action_stays_in_the_space(make):
    base = make(lane_action=True, duration=3.0)
    env = CRIShield(base, scene_provider=sumo_scene, action_adapter=sumo_actions(base))
    env.reset(seed=1)
    for k in range(30):
        _, _, terminated, truncated, info = env.step(np.array([1.0, (-1.0) ** k], np.float32))
        applied = np.asarray(info["action_applied"])
        assert applied.dtype == np.float32 and base.action_space.contains(applied)
        if terminated or truncated:
            break


@pytest.mark.slow
def test_the_shield_passes_a_left_turner_that_waits_for_the_ego_at_the_junction():
    """SUMO's junction, evaluation scenario 2005 (``docs/filter.md``, squeezing past).

    A left turner from the other direction waits at SUMO's waiting point for the ego, which has
    the right of way; its corner is 0.22 m from the ego's corridor. Held behind it (squeeze off)
    the ego stands inside the junction until the episode ends, 201 m along its 408 m route;
    passing it at ``squeeze_speed`` it leaves the junction, with no collision.
    """
    from dataclasses import replace

    from agents.study.conditions import CONDITIONS, DEFAULT_MODELS
    from agents.study.sumo import run_sumo_episode, sumo_policy
    from agents.train.ppo import load_policy
    from envs.suite import Scenario
    from shield.wrappers.config import load_shield_config

    scn = Scenario("sumo_junction", "good", 2005)
    policy = load_policy(DEFAULT_MODELS / sumo_policy(scn.family))
    cfg = load_shield_config("configs/shield.yaml")
    held = replace(cfg, shield=replace(cfg.shield, squeeze_speed=0.0))
    rows = {
        name: run_sumo_episode(scn, CONDITIONS["cri_paper"], policy, c)[0]
        for name, c in (("squeeze", cfg), ("held", held))
    }
    assert rows["held"].distance_m < 210.0 and rows["held"].rt == 1.0
    assert rows["squeeze"].distance_m > 300.0 and rows["squeeze"].collisions == 0
