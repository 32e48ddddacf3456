"""Gymnasium, SB3, rl-zoo3 and safe-RL conventions (issue 9): specs, pickling, episode
statistics wrappers, the stack spec, config= on every wrapper, the cost keys, SafetyCallback."""

from __future__ import annotations

import importlib
import pickle
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env
from helpers import run_ok

from envs.factory import SimRecorder, StackSpec, _decider_for, make_env, make_vec_env
from envs.highway.provider import highway_scene
from shield import assess
from shield.filter.contracts import ShieldKind
from shield.wrappers import CRIInfo, CRIObservation, CRIReward, CRIShield
from shield.wrappers.chain import find_wrapper
from shield.wrappers.config import ConfigError, ShieldConfig, load_shield_config
from shield.wrappers.episode import EpisodeStats, mean_of

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
YAML = ROOT / "configs" / "shield.yaml"
ENV = "highway-fast-v0"
FULL = StackSpec(shield="cri", reward=True, observation=True, record=True, monitor=True, extended_speeds=True)


def names(env) -> list[str]:
    return [w.name for w in env.spec.additional_wrappers]


def rollout(env, seed, n=6, action=3):
    obs, _ = env.reset(seed=seed)
    out = [np.ravel(obs)]
    for _ in range(n):
        obs, r, te, tr, info = env.step(action)
        out.append(np.concatenate([np.ravel(obs), [r, info.get("cost", -1.0)]]))
        if te or tr:
            break
    return np.concatenate(out)


# ---- gymnasium: specs, check_env, RecordEpisodeStatistics, pickling -----------------------------


@pytest.mark.parametrize("stack", [FULL, StackSpec(info=True, observation=True, monitor=True)])
def test_gym_make_rebuilds_the_stack_from_its_spec(stack):
    env = make_env(ENV, stack, config=YAML)
    again = gym.make(env.spec)
    assert names(again) == names(env)
    assert str(again) == str(env)
    np.testing.assert_array_equal(rollout(env, 4), rollout(again, 4))


def test_wrappers_with_plain_config_rebuild_from_spec():
    env = CRIObservation(CRIInfo(gym.make(ENV), config=str(YAML)), cri_params={"n_sectors": 8})
    again = gym.make(env.spec)
    assert again.cri_state.params == load_shield_config(YAML).cri
    np.testing.assert_array_equal(rollout(env, 2), rollout(again, 2))


def test_gymnasium_check_env_on_make_env():
    check_env(make_env(ENV, StackSpec(shield="cri", observation=True, monitor=True)), skip_render_check=True)


def test_record_episode_statistics_over_the_default_stack():
    env = gym.wrappers.RecordEpisodeStatistics(
        make_env(ENV, StackSpec(shield="cri", reward=True, record=True))
    )
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        *_, te, tr, info = env.step(3)
        steps, done = steps + 1, te or tr
    assert int(info["episode"]["l"]) == steps
    assert info["cri_mean"] >= 0 and "episode_cost" in info
    assert StackSpec().monitor is False and StackSpec.from_condition(object()).monitor is False


def test_recording_env_pickles_and_keeps_recording():
    env = make_env(ENV, StackSpec(record=True, shield="cri"), seed=0)
    env.step(1)
    clone = pickle.loads(pickle.dumps(env))
    rec = find_wrapper(clone, SimRecorder)
    n = len(rec.speeds)
    clone.step(1)
    freq = clone.unwrapped.config["simulation_frequency"] // clone.unwrapped.config["policy_frequency"]
    assert len(rec.speeds) == n + freq  # the unpickled hook writes into the unpickled recorder
    assert len(find_wrapper(env, SimRecorder).speeds) == n  # not into the original's


def test_closing_a_stack_takes_its_patches_off_highway_env():
    from envs.factory import ExtendedSpeedsWrapper

    env = make_env(ENV, StackSpec(record=True, extended_speeds=True), seed=0)
    env.step(1)
    u = env.unwrapped
    road, ego, grid = u.road, u.vehicle, list(u.vehicle.target_speeds)
    assert "step" in road.__dict__ and len(grid) > 3  # recorder on the road, the grid extended
    assert find_wrapper(env, ExtendedSpeedsWrapper) is not None
    env.close()
    assert "step" not in road.__dict__  # the road's own step again
    assert list(ego.target_speeds) == grid[-3:] and ego.target_speed == ego.target_speeds[ego.speed_index]


# ---- the stack spec -----------------------------------------------------------------------------


def test_stack_spec_from_variant_and_condition():
    from agents.study.conditions import CONDITIONS
    from agents.train.ppo import VARIANTS

    assert StackSpec.from_variant("shield") == StackSpec(shield=ShieldKind.CRI, monitor=True)
    assert StackSpec.from_variant("plain") == StackSpec(info=True, monitor=True)
    assert StackSpec.from_variant("observation") == StackSpec(observation=True, info=True, monitor=True)
    assert StackSpec.from_variant("reward") == StackSpec(reward=True, info=True, monitor=True)
    assert {StackSpec.from_variant(v).any_cri for v in VARIANTS} == {True}
    with pytest.raises(ValueError, match="unknown training variant 'shielded'"):
        StackSpec.from_variant("shielded")
    for cond in CONDITIONS.values():
        s = StackSpec.from_condition(cond)
        assert s.record and not s.monitor and not s.info and not s.reward
        assert s.shield == (None if cond.shield is None else ShieldKind(cond.shield))
        assert (s.observation, s.extended_speeds) == (cond.observation, cond.extended_speeds)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"shield": "cri", "info": True}, r"info=True with shield='cri'"),
        (
            {"shield": "rules"},
            r"StackSpec.shield must be None or one of cri, rule, floor, modes, got 'rules'",
        ),
        ({"observation": 1}, r"StackSpec.observation must be a bool, got 1"),
    ],
)
def test_stack_spec_rejects_contradictions(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StackSpec(**kwargs)


def test_make_env_takes_a_stack_spec_only():
    # the former booleans are gone: a StackSpec says what the stack does
    assert not hasattr(StackSpec, "from_flags")
    with pytest.raises(TypeError, match="shield"):
        make_env(ENV, shield=True)
    with pytest.raises(TypeError, match="stack must be a StackSpec"):
        make_env(ENV, {"shield": "cri"})
    assert names(make_env(ENV, StackSpec(shield=ShieldKind.CRI))) == ["CRIShield"]
    assert StackSpec(shield=ShieldKind.NONE) == StackSpec() and StackSpec(shield="none").shield is None
    with pytest.raises(ValueError, match="info=True with shield"):
        StackSpec(shield=ShieldKind.CRI, info=True)
    with pytest.raises(ValueError, match="decider= needs a shielded stack"):
        make_env(ENV, StackSpec(), decider=object())
    assert names(make_env(ENV, FULL)) == [
        "ExtendedSpeedsWrapper",
        "CRIShield",
        "CRIReward",
        "CRIObservation",
        "SimRecorder",
        "SpecMonitor",
    ]


def test_decider_for_each_kind():
    from shield.filter.deciders import FloorDecider
    from shield.filter.rule_shield import RuleShield

    cfg = ShieldConfig()
    assert _decider_for(ShieldKind.CRI, cfg) is None
    assert isinstance(_decider_for(ShieldKind.RULE, cfg), RuleShield)
    assert isinstance(_decider_for(ShieldKind.FLOOR, cfg), FloorDecider)
    assert str(ShieldKind.FLOOR) == "floor" and ShieldKind("rule") is ShieldKind.RULE
    env = make_env(ENV, StackSpec(shield="rule"))
    assert isinstance(find_wrapper(env, CRIShield).decider, RuleShield)


# ---- config= on every wrapper ---------------------------------------------------------------------


def test_every_wrapper_takes_config_and_plain_mappings():
    four = {"cri": {"n_sectors": 4}}
    base = int(np.prod(gym.make(ENV).observation_space.shape))
    assert CRIObservation(gym.make(ENV), config=four).observation_space.shape == (base + 4 + 1 + 2,)
    assert CRIObservation(gym.make(ENV), cri_params={"n_sectors": 4}).observation_space.shape == (base + 7,)
    assert CRIInfo(gym.make(ENV), config=str(YAML)).config == load_shield_config(YAML)
    r = CRIReward(gym.make(ENV), config={"reward": {"k": 0.2, "form": "penalty"}})
    assert (r.k, r.form, r.gamma) == (0.2, "penalty", 0.99)
    r = CRIReward(
        gym.make(ENV), k=1.5, config={"reward": {"k": 0.2, "form": "penalty"}}, reward_params={"gamma": 0.5}
    )
    assert (r.k, r.form, r.gamma) == (1.5, "penalty", 0.5)
    s = CRIShield(gym.make(ENV), config=str(YAML), shield_params={"side_block": 0.2})
    assert s.config.shield == load_shield_config(YAML).shield.__class__(
        **{**load_shield_config(YAML).shield.__dict__, "side_block": 0.2}
    )
    # an outer wrapper without settings uses the inner one's CRI parameters
    outer = CRIObservation(CRIInfo(gym.make(ENV), config=four))
    assert outer.cri_state.params.n_sectors == 4 and outer.observation_space.shape == (base + 7,)
    with pytest.raises(ValueError, match="share one CRIParams"):
        CRIObservation(CRIInfo(gym.make(ENV), config=four), cri_params={"n_sectors": 8})


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda e: CRIObservation(e, cri_params={"alpah": 0.1}), r"^cri_params: unknown key\(s\) alpah"),
        (lambda e: CRIInfo(e, config={"cri": {"alpha": 7}}), r"^config: cri: .*alpha"),
        (lambda e: CRIReward(e, reward_params={"form": "nope"}), r"^reward_params: .*form"),
        (lambda e: CRIShield(e, shield_params={"decey": 0.1}), r"^shield_params: unknown key\(s\) decey"),
        (lambda e: CRIShield(e, config=42), r"^config: must be None, a ShieldConfig"),
    ],
)
def test_wrapper_config_errors_name_the_field(make, match):
    with pytest.raises(ConfigError, match=match):
        make(gym.make(ENV))


# ---- safe-RL costs ------------------------------------------------------------------------------


@pytest.mark.parametrize("wrap", [CRIInfo, CRIObservation, CRIReward, CRIShield])
def test_every_wrapper_writes_post_step_cost_and_collision(wrap):
    env = wrap(gym.make(ENV, config={"vehicles_density": 2.5}))
    env.reset(seed=7)
    costs, collisions = [], []
    for _ in range(60):
        *_, te, tr, info = env.step(3)  # always FASTER in dense traffic: it crashes
        scene = highway_scene(env)
        if wrap is CRIShield:  # the shield's CRI reads its tracks (sightings smoothed over 0.4 s)
            tracked, _ = env.cri_state.get(env)
            assert tracked.time == scene.time and set(scene.objects.ids) <= set(tracked.objects.ids)
            scene = tracked
        post = assess(scene, env.cri_state.params).cri
        assert info["cost"] == pytest.approx(post, abs=1e-12)  # the state reached, not the one left
        assert info["cost_collision"] == float(env.unwrapped.vehicle.crashed)
        costs.append(info["cost"])
        collisions.append(info["cost_collision"])
        if te or tr:
            break
    assert info["episode_cost"] == pytest.approx(sum(costs)) and len(costs) > 1
    assert info["episode_cost_collision"] == sum(collisions)
    if wrap is not CRIShield:  # (the shielded ego brakes in time)
        assert collisions[-1] == 1.0 and sum(collisions) == 1.0  # the crash step, and only it


def test_cost_written_once_by_the_innermost_and_never_over_the_env():
    class EnvCost(gym.Wrapper):
        def step(self, action):
            obs, r, te, tr, info = self.env.step(action)
            return obs, r, te, tr, {**info, "cost": "from the env"}

    stacked = CRIInfo(CRIObservation(CRIReward(gym.make(ENV))))
    stacked.reset(seed=1)
    *_, info = stacked.step(1)
    assert info["cost"] == pytest.approx(assess(highway_scene(stacked), stacked.cri_state.params).cri)
    own = CRIObservation(CRIReward(EnvCost(gym.make(ENV))))
    own.reset(seed=1)
    *_, info = own.step(1)
    assert info["cost"] == "from the env" and info["cost_collision"] == 0.0


def test_custom_env_collision_from_info_crashed():
    from test_wrappers import OneLane, one_lane_scene

    env = CRIInfo(OneLane(), scene_provider=one_lane_scene)
    env.reset(seed=0)
    for _ in range(40):
        *_, te, tr, info = env.step(2)
        assert info["cost_collision"] == float(info["crashed"])
        if te or tr:
            break
    assert info["crashed"] and info["episode_cost_collision"] == 1.0


def test_episode_costs_script_runs():
    out = run_ok("scripts/episode_costs.py", "--seeds", "2", "--model", "")
    assert re.search(r"episodes 2: steps \d+-\d+, sum\(cost\) [\d.]+-[\d.]+", out)


# ---- shared helpers ------------------------------------------------------------------------------


def test_episode_stats_known_values():
    from enum import Enum

    class M(str, Enum):
        FIXED = "fixed"

    s = EpisodeStats()
    s.add(0.1, True, "aggressive")
    s.add(0.3, False, M.FIXED)
    s.add(0.2, False, "aggressive")
    out = s.summary()
    assert out["cri_mean"] == pytest.approx(0.2) and out["cri_max"] == 0.3
    assert out["intervention_rate"] == pytest.approx(1 / 3)
    assert out["mode_share_aggressive"] == pytest.approx(2 / 3) and out["mode_share_fixed"] == pytest.approx(
        1 / 3
    )
    assert out["mode_share_neutral"] == 0.0 and out["mode_share_conservative"] == 0.0
    bare = EpisodeStats()
    bare.add(0.5)
    assert bare.summary() == {"cri_mean": 0.5, "cri_max": 0.5}  # no shield: no rate, no shares
    assert mean_of([{"a": 1.0, "b": float("nan")}, {"a": 3.0, "b": 2.0}, {}]) == {"a": 2.0, "b": 2.0}
    with pytest.raises(ValueError, match="cri must be a finite number"):
        s.add(float("nan"))


def test_cri_info_episode_mean_is_the_mean_of_its_steps():
    env = CRIInfo(gym.make(ENV))
    env.reset(seed=5)
    cris = []
    while True:
        *_, te, tr, info = env.step(1)
        cris.append(info["cri"])
        if te or tr:
            break
    assert info["cri_mean"] == pytest.approx(np.mean(cris)) and info["cri_max"] == max(cris)


def test_find_wrapper():
    from envs.perception import DegradedPerception, find_perception

    inner = DegradedPerception(gym.make(ENV), "poor")
    env = CRIObservation(CRIInfo(inner))
    assert find_wrapper(env, DegradedPerception) is inner is find_perception(env)
    assert find_wrapper(env, CRIInfo) is env.env and find_wrapper(env, CRIShield) is None
    assert find_wrapper(env, type(env.unwrapped)) is env.unwrapped
    assert find_wrapper(None, CRIInfo) is None


# ---- SB3 and rl-zoo3 -----------------------------------------------------------------------------


def _import(dotted: str):
    module, _, name = dotted.rpartition(".")
    return getattr(importlib.import_module(module), name)


def zoo_wrapper(hyperparams: dict):
    """rl_zoo3.utils.get_wrapper_class (rl-zoo3 2.9.2): each entry a dotted path or {path: kwargs}."""
    entries = hyperparams["env_wrapper"]
    entries = entries if isinstance(entries, list) else [entries]
    classes = []
    for e in entries:
        name, kwargs = next(iter(e.items())) if isinstance(e, dict) else (e, {})
        classes.append((_import(name), kwargs or {}))

    def wrap_env(env):
        for cls, kwargs in classes:
            env = cls(env, **kwargs)
        return env

    return wrap_env


def zoo_callbacks(hyperparams: dict) -> list:
    """rl_zoo3.utils.get_callback_list (rl-zoo3 2.9.2): each entry a dotted path or {path: kwargs}."""
    entries = hyperparams.get("callback") or []
    entries = entries if isinstance(entries, list) else [entries]
    out = []
    for e in entries:
        name, kwargs = next(iter(e.items())) if isinstance(e, dict) else (e, {})
        out.append(_import(name)(**(kwargs or {})))
    return out


def readme_zoo_yaml() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("### rl-zoo3", 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    return re.findall(r"```yaml\n(.*?)```", section, flags=re.S)[0]


@pytest.mark.slow
def test_rl_zoo3_yaml_from_the_readme_trains_with_safety_scalars(monkeypatch):
    """The README's rl-zoo3 file, read the way rl-zoo3 reads it, with SB3's own make_vec_env."""
    import highway_env  # noqa: F401
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    from agents.train.callbacks import SafetyCallback

    text = readme_zoo_yaml()
    assert text == (ROOT / "configs" / "rl_zoo3_ppo.yml").read_text()
    monkeypatch.chdir(ROOT)  # rl-zoo3 runs from the project root; the config path is relative
    hp = dict(yaml.safe_load(text)[ENV])
    wrapper, callbacks = zoo_wrapper(hp), zoo_callbacks(hp)
    for key in ("env_wrapper", "callback", "n_timesteps"):
        hp.pop(key)
    # as rl-zoo3's ExpManager.create_envs: SB3 puts Monitor inside the env_wrapper
    venv = sb3_make_vec_env(ENV, n_envs=1, seed=0, wrapper_class=wrapper, monitor_kwargs={})
    assert isinstance(venv.envs[0], CRIObservation) and isinstance(venv.envs[0].env, CRIShield)
    assert venv.envs[0].config == load_shield_config(YAML)
    hp.update(n_steps=64, batch_size=32, n_epochs=1)
    model = PPO(env=venv, seed=0, device="cpu", **hp)
    model.learn(total_timesteps=128, callback=callbacks)
    (cb,) = callbacks
    assert isinstance(cb, SafetyCallback)
    assert cb.last["episodes"] >= 1
    for key in ("cri_mean", "intervention_rate", "episode_cost", "collision_rate", "mode_share_conservative"):
        assert 0.0 <= cb.last[key] < np.inf
    logged = model.logger.name_to_value
    assert not logged or all(k.startswith(("safety/", "train/", "time/", "rollout/")) for k in logged)


def test_monitor_info_keywords_inside_the_wrappers_fail_so_the_callback_does_not_use_them():
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    venv = sb3_make_vec_env(
        ENV, n_envs=1, seed=0, wrapper_class=CRIShield, monitor_kwargs={"info_keywords": ("cri_mean",)}
    )
    venv.reset()
    with pytest.raises(KeyError, match="cri_mean"):
        for _ in range(100):
            venv.step(np.array([3]))


@pytest.mark.slow
def test_safety_callback_without_monitor():
    from stable_baselines3 import PPO

    from agents.train.callbacks import SafetyCallback

    venv = make_vec_env(ENV, 1, seed=0, stack=StackSpec(info=True))
    cb = SafetyCallback()
    PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu").learn(
        128, callback=cb
    )
    assert cb.last["episodes"] >= 1 and 0 <= cb.last["cri_mean"] and "intervention_rate" not in cb.last
