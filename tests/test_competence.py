"""The competence study (issue 19): levels exported from checkpoints, the IDM/MOBIL ego driver,
``evaluate --ego-driver idm``, and ``scripts/study_competence.py``."""

import json
import warnings

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-env's envs)
import numpy as np
import pytest
from helpers import ROOT, one_error_line, run_cli, run_python

from agents.study import competence as cp
from agents.study.ego_driver import IDM_MODEL, EgoDriver, IDMDriver, speed_action
from agents.study.plan import plan_run
from agents.train.levels import WEIGHT_DTYPE, export_level, find_level
from envs.suite import build_suite

warnings.filterwarnings("ignore", category=DeprecationWarning)


# --- levels ----------------------------------------------------------------------------------


def test_find_level_is_the_checkpoint_at_the_fraction_of_the_budget(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    for n in (1500, 3750, 7500, 15000):
        (tmp_path / "checkpoints" / f"step_{n}.zip").write_bytes(b"x")
    levels = [find_level(tmp_path, 15000, f) for f in cp.FRACTIONS]
    assert [lv.step for lv in levels] == [1500, 3750, 7500, 15000]
    assert [lv.name for lv in levels] == ["l10", "l25", "l50", "l100"]
    with pytest.raises(ValueError, match="no checkpoint at step 3000"):
        find_level(tmp_path, 15000, 0.2)
    with pytest.raises(ValueError, match="fraction"):
        find_level(tmp_path, 15000, 1.5)


def test_an_exported_level_is_the_checkpoints_policy_in_float16(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from agents.train.ppo import load_policy

    env = gym.make("highway-fast-v0")
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]})
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    model.save(tmp_path / "run" / "checkpoints" / "step_100.zip")
    level = find_level(tmp_path / "run", 200, 0.5)
    out = export_level(level, tmp_path / "l50" / "ppo_plain_highway", {"name": "ppo_competent_highway"})
    saved = torch.load(out / "policy.pth", weights_only=False)
    assert {v.dtype for v in saved["state_dict"].values()} == {getattr(torch, WEIGHT_DTYPE)}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["name"] == "ppo_competent_highway" and manifest["steps"] == 100
    assert manifest["level"] == "l50" and len(manifest["checkpoint_sha256"]) == 64
    policy = load_policy(out)
    obs = np.random.default_rng(0).normal(size=(500, *env.observation_space.shape)).astype(np.float32)
    ours, theirs = (
        policy.predict(obs, deterministic=True)[0],
        model.policy.predict(obs, deterministic=True)[0],
    )
    agree = np.mean(ours == theirs)
    assert agree > 0.98  # float16 rounding may flip a near tie, not the policy
    assert cp._exported_from(out, level.checkpoint) and not cp._exported_from(tmp_path, level.checkpoint)


def test_export_levels_names_a_run_that_is_not_trained(tmp_path):
    with pytest.raises(ValueError, match="not trained"):
        cp.export_levels(tmp_path / "train", tmp_path / "models")


def test_level_runs_are_the_levels_then_the_replicates_and_idm(tmp_path):
    runs = cp.level_runs(tmp_path)
    names = [r.name for r in runs]
    assert names[:4] == ["l10", "l25", "l50", "l100"] and names[-1] == "idm"
    assert runs[-1].ego_driver is EgoDriver.IDM and runs[-1].models is None
    assert all(r.models == tmp_path / r.name for r in runs[:-1])
    for r in runs[4:-1]:  # replicates: only the families trained with that seed
        seed = int(r.name.split("_s")[1])
        assert r.families == tuple(f for f in cp.CONFIGS if seed in cp.REPLICATES.get(f, ()))
    assert [r.families for r in cp.restrict(runs, ["merge"])][0] == ("merge",)
    with pytest.raises(ValueError, match="--families: unknown moon"):
        cp.restrict(runs, ["moon"])


# --- the IDM/MOBIL ego driver ----------------------------------------------------------------


def _highway(seed=0, **config):
    env = gym.make("highway-fast-v0", config=config or None)
    env.reset(seed=seed)
    return env


def test_idm_speed_action_is_the_sign_of_the_acceleration_beyond_the_deadband():
    assert [speed_action(a) for a in (0.0, 0.4, 1.55, -0.6, -5.0)] == [
        "IDLE",
        "IDLE",
        "FASTER",
        "SLOWER",
        "SLOWER",
    ]
    assert speed_action(0.4, deadband=0.2) == "FASTER"
    with pytest.raises(ValueError, match="deadband must be a finite number >= 0"):
        IDMDriver(deadband=float("nan"))


def test_idm_driver_keeps_the_road_and_acts_in_the_action_space():
    env = _highway(seed=3)
    driver = IDMDriver()
    with pytest.raises(RuntimeError, match="before bind"):
        driver.predict(None)
    driver.bind(env)
    road = env.unwrapped.road
    for _ in range(10):
        before = list(road.vehicles)
        action, _ = driver.predict(None)
        assert list(road.vehicles) == before and all(a is b for a, b in zip(road.vehicles, before))
        assert env.action_space.contains(int(action))
        _, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            break


def _alone_behind(gap: float, leader_speed: float):
    """The ego alone on highway-fast's 4 lanes, in lane 1, with one IDM leader ``gap`` ahead."""
    from highway_env.vehicle.behavior import IDMVehicle

    env = _highway(seed=0, lanes_count=4)
    base = env.unwrapped
    ego = base.vehicle
    lane = base.road.network.get_lane(("0", "1", 1))
    ego.position = lane.position(100.0, 0.0)
    ego.heading, ego.speed = lane.heading_at(100.0), 25.0
    ego.lane_index = ego.target_lane_index = ("0", "1", 1)
    ego.lane = lane
    leader = IDMVehicle(base.road, lane.position(100.0 + gap, 0.0), lane.heading_at(100.0), leader_speed)
    leader.enable_lane_change = False
    base.road.vehicles[:] = [ego, leader]
    return env


def test_idm_driver_overtakes_a_slow_leader_and_follows_a_far_one():
    indexes = {v: k for k, v in _highway().unwrapped.action_type.actions_indexes.items()}
    driver = IDMDriver()
    env = _alone_behind(25.0, 15.0)
    driver.bind(env)
    assert indexes[int(driver.predict(None)[0])] in ("LANE_LEFT", "LANE_RIGHT")  # MOBIL: free lanes
    env = _alone_behind(300.0, 25.0)
    driver.bind(env)
    assert indexes[int(driver.predict(None)[0])] == "FASTER"  # IDM: free road, below 30 m/s


def test_idm_driver_keeps_its_lane_on_two_way_and_refuses_continuous_actions():
    env = gym.make("two-way-v0")
    env.reset(seed=0)
    driver = IDMDriver()
    driver.bind(env)
    lanes = {k for k in env.unwrapped.action_type.actions_indexes if k.startswith("LANE")}
    names = {v: k for k, v in env.unwrapped.action_type.actions_indexes.items()}
    for _ in range(15):
        action = int(driver.predict(None)[0])
        assert names[action] not in lanes
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    cont = gym.make("highway-fast-v0", config={"action": {"type": "ContinuousAction"}})
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="no discrete meta-actions"):
        IDMDriver().bind(cont)


def test_ego_driver_idm_is_in_the_settings_and_refuses_trained_policies(tmp_path):
    scenarios = build_suite(0, 1, ("highway",), ("good",))
    idm = plan_run(tmp_path / "r", scenarios, ["baseline", "cri_paper"], ego_driver=EgoDriver.IDM)
    ppo = plan_run(tmp_path / "r", scenarios, ["baseline", "cri_paper"])
    assert list(idm.settings.models) == [IDM_MODEL]
    assert idm.settings.models[IDM_MODEL].startswith("builtin:")
    assert all(t.ego_driver is EgoDriver.IDM for t in idm.tasks)
    assert "models" in idm.settings.difference(ppo.settings)  # one folder cannot mix them
    with pytest.raises(ValueError, match="--ego-driver idm: condition trained_obs"):
        plan_run(tmp_path / "r", scenarios, ["baseline", "trained_obs"], ego_driver=EgoDriver.IDM)


# --- the script -------------------------------------------------------------------------------


@pytest.mark.slow
def test_study_competence_script_runs_the_idm_reference_and_tabulates(tmp_path):
    out = tmp_path / "out"
    args = ["--runs", "idm", "--families", "highway", "--seeds-per-cell", "1", "--calibration-seeds", "1"]
    args += ["--skip-export", "--train-root", str(tmp_path / "none"), "--run-root", str(out)]
    r = run_python("scripts/study_competence.py", *args, "--no-progress", timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    table = (out / "competence.md").read_text()
    assert table.count("| idm | - | 4 |") == 3  # one line per shielded condition, 4 scenarios
    assert "| idm | highway | 4 |" in table and (out / "competence.png").stat().st_size > 10_000
    settings = json.loads((out / "idm" / "settings.json").read_text())
    assert list(settings["models"]) == [IDM_MODEL]
    assert (out / "idm" / "report.md").is_file()
    assert "calibration split (1 seeds per cell)" in table
    assert "| idm | " in table.split("calibration split")[-1]
    assert not (out / "learning.png").exists()  # no training runs under --train-root


def test_study_competence_script_bad_input_is_one_line(tmp_path):
    one_error_line(run_python("scripts/study_competence.py", "--runs", "l7", timeout=120), "--runs", "l7")
    one_error_line(
        run_python("scripts/study_competence.py", "--families", "moon", "--skip-export", timeout=120), "moon"
    )
    r = run_python(
        "scripts/study_competence.py",
        "--train-root",
        str(tmp_path),
        "--models-root",
        str(tmp_path / "m"),
        "--run-root",
        str(tmp_path / "o"),
        timeout=120,
    )
    one_error_line(r, "not trained")
    assert ROOT.is_dir()


def test_evaluate_ego_driver_idm_refuses_a_trained_policy_in_one_line(tmp_path):
    args = ["evaluate", "--ego-driver", "idm", "--conditions", "baseline,trained_obs"]
    r = run_cli(*args, "--run-dir", str(tmp_path / "r"), "--no-progress", timeout=120)
    one_error_line(r, "--ego-driver idm", "trained_obs")
    assert not (tmp_path / "r").exists()


def test_a_runs_summary_does_not_depend_on_the_order_of_its_rows():
    rows = cp.run_rows(ROOT / "results" / "competence" / "l10")
    shuffled = list(rows)
    np.random.default_rng(1).shuffle(shuffled)
    a, b = cp.summarize("l10", rows), cp.summarize("l10", shuffled)
    assert a.base_collided_ci == b.base_collided_ci and a.effects == b.effects
    assert a.base_collided_ci[0] < a.base_collided < a.base_collided_ci[1]
