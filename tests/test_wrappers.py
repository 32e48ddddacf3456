"""The gymnasium wrappers on real highway-env envs and on a tiny custom driving env."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from envs import HIGHWAY_TRAFFIC_ENVS
from envs.factory import StackSpec, make_env, make_vec_env
from envs.generic import GenericActions
from shield import CRIParams, Ego, Objects, Road, Scene
from shield.wrappers import CRIObservation, CRIReward, CRIShield

warnings.filterwarnings("ignore")

CONT = {"action": {"type": "ContinuousAction"}}
# highway-env itself fails with continuous actions on these (its reward code assumes discrete
# actions, or its observation reads target_speeds): checked without any wrapper
CONTINUOUS_BROKEN_UPSTREAM = {"merge-v0", "roundabout-v0", "two-way-v0", "u-turn-v0"}


def stack(env):
    return CRIObservation(CRIReward(CRIShield(env)))


@pytest.mark.parametrize("env_id", HIGHWAY_TRAFFIC_ENVS)
def test_check_env_discrete_and_continuous(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for cfg in (None, CONT):
        if env_id == "racetrack-v0" and cfg is None:
            continue  # racetrack is continuous-only in highway-env
        if cfg is not None and env_id in CONTINUOUS_BROKEN_UPSTREAM:
            continue
        env = stack(gym.make(env_id, config=cfg) if cfg else gym.make(env_id))
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
        env.close()


class CountingProvider:
    def __init__(self):
        from envs import highway_scene

        self.calls = 0
        self.inner = highway_scene

    def __call__(self, env):
        self.calls += 1
        return self.inner(env)


def test_one_assessment_per_tick_when_stacked():
    """The shield ticks in every simulation frame; stacked wrappers add no assessment."""
    prov = CountingProvider()
    env = gym.make("highway-fast-v0")
    cfg = env.unwrapped.config
    frames = cfg["simulation_frequency"] // cfg["policy_frequency"]
    assert frames == 5
    env = CRIObservation(CRIReward(CRIShield(env, scene_provider=prov)))
    env.reset(seed=0)
    assert prov.calls == 1
    for i in range(5):
        _, _, term, trunc, _ = env.step(1)
        assert prov.calls == 1 + frames * (i + 1)
        if term or trunc:
            break


def test_info_keys_and_no_overwrite():
    class Pre(gym.Wrapper):
        def step(self, action):
            obs, r, te, tr, info = self.env.step(action)
            info["cost"] = "from the env"
            return obs, r, te, tr, info

    env = CRIShield(Pre(gym.make("highway-fast-v0")))
    env.reset(seed=1)
    _, _, _, _, info = env.step(3)
    for key in (
        "cri",
        "cri_sectors",
        "cri_mode",
        "shield_intervened",
        "shield_reason",
        "action_original",
        "action_applied",
    ):
        assert key in info
    assert info["cost"] == "from the env"
    assert info["action_original"] == 3
    assert info["cri_mode"] in ("aggressive", "neutral", "conservative")
    assert info["cri_sectors"].shape == (8,)


def test_observation_space_and_values():
    env = CRIObservation(gym.make("highway-fast-v0"))
    base = gym.make("highway-fast-v0").observation_space
    assert env.observation_space.shape == (int(np.prod(base.shape)) + 8 + 1 + 2,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    onehot = CRIObservation(gym.make("highway-fast-v0"), direction="onehot")
    assert onehot.observation_space.shape == (int(np.prod(base.shape)) + 8 + 1 + 8,)
    with pytest.raises(TypeError, match="Box observation"):
        CRIObservation(gym.make("parking-v0"))


def test_same_seed_same_trajectory():
    def run():
        env = make_env("highway-fast-v0", StackSpec(shield="cri", observation=True))
        obs, _ = env.reset(seed=11)
        traj = [obs]
        rng = np.random.default_rng(0)
        for _ in range(8):
            obs, r, te, tr, info = env.step(int(rng.integers(5)))
            traj.append(np.concatenate([obs, [r, info["cri"]]]))
            if te or tr:
                break
        return np.concatenate(traj)

    np.testing.assert_array_equal(run(), run())


def test_reward_forms():
    def shaped(form):
        env = CRIReward(gym.make("highway-fast-v0"), k=1.0, form=form, gamma=0.9)
        env.reset(seed=4)
        _, r, _, _, info = env.step(3)
        return r, info

    r, info = shaped("penalty")
    assert info["cri_reward_shaping"] <= 0 and r == pytest.approx(
        info["reward_original"] + info["cri_reward_shaping"]
    )
    r, info = shaped("bonus")
    assert 0 <= info["cri_reward_shaping"] <= 1
    r, info = shaped("potential")
    assert r == pytest.approx(info["reward_original"] + info["cri_reward_shaping"])
    with pytest.raises(ValueError, match="form"):
        CRIReward(gym.make("highway-fast-v0"), form="negative")
    with pytest.raises(ValueError, match="k must"):
        CRIReward(gym.make("highway-fast-v0"), k=-1)


def test_stacked_wrappers_must_share_params():
    env = CRIShield(gym.make("highway-fast-v0"))
    with pytest.raises(ValueError, match="share one CRIParams"):
        CRIObservation(env, cri_params=CRIParams(alpha=0.1))


def test_frame_control_bounds_the_controller_every_frame():
    """highway-env: the ego's acceleration in every simulation frame stays inside the envelope."""
    env = make_env("highway-fast-v0", StackSpec(shield="cri", record=True))
    env.reset(seed=0)
    rec = env
    while not hasattr(rec, "speeds"):
        rec = rec.env
    # the declared capability of HighwayActions (the mode's caps bind only while something may
    # come into the path: caps_need_conflict)
    cap = 5.0
    braked = False
    for _ in range(20):
        _, _, te, tr, info = env.step(3)  # always FASTER: highway-env's P-controller asks for up to 8 m/s^2
        braked |= info["shield_a_high"] < 0
        if te or tr:
            break
    acc = np.diff(np.asarray(rec.speeds)) / rec.dt
    assert acc.max() <= cap + 1e-6  # the declared acceleration capability held in every frame
    assert acc.min() >= -8.0 - 1e-6  # and the declared braking capability
    assert braked  # the always-FASTER driver meets traffic it must brake for within 20 steps


def test_vec_env_and_monitor_keys():
    venv = make_vec_env("highway-fast-v0", 2, seed=0, stack=StackSpec(shield="cri", monitor=True))
    venv.reset()
    done_infos = []
    for _ in range(60):
        _, _, dones, infos = venv.step(np.array([3, 3]))
        done_infos += [i for d, i in zip(dones, infos) if d]
        if done_infos:
            break
    venv.close()
    assert done_infos and set(done_infos[0]["episode"]) == {"r", "l", "t"}  # SB3's Monitor
    # the shield's episode statistics are top-level keys of the last step's info
    for key in ("cri_mean", "intervention_rate", "mode_share_conservative", "episode_cost"):
        assert 0.0 <= done_infos[0][key] < np.inf


# ---- the drop-in path: a tiny custom driving env with its own scene provider ------------


class OneLane(gym.Env):
    """Ego behind a braking lead car on a straight one-lane road; actions SLOWER/IDLE/FASTER."""

    metadata = {"render_modes": []}

    def __init__(self):
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)
        self.dt = 0.5

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.ego_x, self.ego_v = 0.0, 20.0
        self.lead_x, self.lead_v = 40.0 + float(self.np_random.uniform(0, 5)), 20.0
        self.t = 0
        return self._obs(), {}

    def _obs(self):
        return np.array([self.lead_x - self.ego_x, self.ego_v, self.lead_v], dtype=np.float32)

    def step(self, action):
        self.ego_v = max(self.ego_v + (-6.0, 0.0, 2.0)[int(action)] * self.dt, 0.0)
        self.lead_v = max(self.lead_v - 2.0 * self.dt, 10.0)  # the lead slows to 10 m/s
        self.ego_x += self.ego_v * self.dt
        self.lead_x += self.lead_v * self.dt
        self.t += 1
        crashed = self.lead_x - self.ego_x < 5.0
        return self._obs(), -float(crashed), crashed, self.t >= 40, {"crashed": crashed}


def one_lane_scene(env):
    u = env.unwrapped
    return Scene(
        Ego(u.ego_x, 0.0, 0.0, u.ego_v),
        Road(25.0, 2, 4.0),
        Objects.from_records([{"x": u.lead_x, "y": 0.0, "heading": 0.0, "vx": u.lead_v, "vy": 0.0}]),
    )


def test_drop_in_custom_env():
    def make(shielded):
        env = OneLane()
        if shielded:
            env = CRIShield(
                env,
                scene_provider=one_lane_scene,
                action_adapter=GenericActions(
                    names={0: "SLOWER", 1: "IDLE", 2: "FASTER"},
                    accelerations={"SLOWER": -6.0, "IDLE": 0.0, "FASTER": 2.0},
                ),
            )
            env = CRIObservation(env)
        return env

    check_env(make(True), skip_render_check=True)
    results, speeds = {}, []
    for shielded in (False, True):
        env = make(shielded)
        env.reset(seed=0)
        crashed = False
        for _ in range(40):
            _, _, te, tr, info = env.step(2)  # always FASTER
            crashed |= info["crashed"]
            if shielded:
                speeds.append(env.unwrapped.ego_v)
            if te or tr:
                break
        results[shielded] = crashed
    assert results == {False: True, True: False}
    # no freezing: the shielded ego follows the lead (10 m/s) instead of staying stopped
    assert min(speeds[-10:]) > 7.0


def test_potential_shaping_known_values():
    """F = gamma Phi(s') - Phi(s), Phi = -k CRI(s), Phi(terminal) = 0, against independent assessments."""
    from shield import assess

    k, gamma = 2.0, 0.9
    env = CRIReward(OneLane(), k=k, form="potential", gamma=gamma, scene_provider=one_lane_scene)
    env.reset(seed=0)
    phi = -k * assess(one_lane_scene(env)).cri
    seen_terminal, seen_risk = False, False
    for _ in range(40):
        _, r, te, tr, info = env.step(2)  # always FASTER: rear-ends the slowing lead car
        phi_next = 0.0 if te else -k * assess(one_lane_scene(env)).cri
        assert info["cri_reward_shaping"] == pytest.approx(gamma * phi_next - phi, abs=1e-12)
        assert r == pytest.approx(info["reward_original"] + gamma * phi_next - phi, abs=1e-12)
        seen_risk |= phi_next < -0.1
        phi = phi_next
        if te or tr:
            seen_terminal = te
            break
    assert seen_risk and seen_terminal  # the check covered risky and terminal steps


def test_custom_env_without_names_is_a_clear_error():
    env = CRIShield(OneLane(), scene_provider=one_lane_scene, action_adapter=GenericActions())
    with pytest.raises(TypeError, match="meta-action names"):
        env.reset(seed=0)


def test_default_provider_on_foreign_env_is_a_clear_error():
    from envs import SceneProviderError

    env = CRIObservation(gym.make("CartPole-v1"))
    with pytest.raises(SceneProviderError, match="scene_provider"):
        env.reset(seed=0)


def test_subproc_vec_env():
    venv = make_vec_env("highway-fast-v0", 2, seed=0, stack=StackSpec(shield="cri"), subproc=True)
    try:
        obs = venv.reset()
        assert obs.shape[0] == 2
        _, _, _, infos = venv.step(np.array([1, 3]))
        assert all("cri" in i for i in infos)
    finally:
        venv.close()


def test_cri_info_reports_without_acting():
    from shield.wrappers import CRIInfo

    env = CRIInfo(gym.make("highway-fast-v0"))
    check_env(env, skip_render_check=True)
    plain = gym.make("highway-fast-v0")
    o1, _ = env.reset(seed=3)
    o2, _ = plain.reset(seed=3)
    for _ in range(3):
        o1, r1, *_, info = env.step(3)
        o2, r2, *_ = plain.step(3)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and 0 <= info["cri"]


class _Car:
    """A stand-in controlled vehicle whose own controller always asks for ``want`` [m/s^2]."""

    speed_control = True
    crashed = False

    def __init__(self, want: float) -> None:
        self.want, self.speed = want, 10.0
        self.action = {"acceleration": 0.0, "steering": 0.0}
        self.lane_index = self.target_lane_index = None

    def act(self, action=None) -> None:
        self.action["acceleration"] = self.want


def test_frame_hook_never_holds_a_brake_the_envelope_released():
    """After an emergency the applied braking ends at once; re-acceleration keeps the jerk bound."""
    from envs.highway.actions import _EgoFrameHook, bounded_jerk
    from shield.filter.contracts import Envelope

    assert bounded_jerk(2.0, -8.0, 0.2) == pytest.approx(0.2)  # brake released, throttle ramps
    assert bounded_jerk(-3.0, -8.0, 0.2) == -3.0  # a smaller brake: released at once
    assert bounded_jerk(-3.0, 1.0, 0.2) == pytest.approx(0.8)  # braking onset keeps the bound
    car = _Car(want=4.0)
    envs = iter(
        [Envelope(a_low=-8.0, a_high=-8.0, jerk_limit=None)]  # an emergency frame
        + [Envelope(a_low=-8.0, a_high=5.0, jerk_limit=3.0, reason=str(i)) for i in range(5)]
    )
    hook = _EgoFrameHook(car, lambda sides=(): next(envs), frame_dt=1.0 / 15.0)
    applied = []
    for _ in range(6):
        hook()
        applied.append(car.action["acceleration"])
    assert applied[0] == -8.0
    assert applied[1] == pytest.approx(0.2)  # not -7.8: the brake is not faded at 3 m/s^3
    assert np.allclose(np.diff(applied[1:]), 0.2)  # the throttle's jerk bound: 3 m/s^3 * 1/15 s
