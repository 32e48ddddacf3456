"""``make_env``: gym.make -> CRI wrappers -> Monitor, and vectorised envs for SB3."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from shield.config import ShieldConfig, load_shield_config
from shield.wrappers import CRIInfo, CRIObservation, CRIReward, CRIShield

#: Info keys that SB3's Monitor copies into each episode's record (the shield writes them at the
#: end of every episode).
MONITOR_KEYS = (
    "cri_mean",
    "intervention_rate",
    "mode_share_aggressive",
    "mode_share_neutral",
    "mode_share_conservative",
)


def _register() -> None:
    import highway_env  # noqa: F401  (registers highway-env's envs)

    warnings.filterwarnings("ignore", message=".*is out of date.*")


def make_env(
    env_id: str,
    *,
    observation: bool = False,
    shield: bool = False,
    reward: bool = False,
    config: ShieldConfig | str | Path | None = None,
    seed: int | None = None,
    env_config: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    scene_provider: Callable | None = None,
    action_adapter: Any = None,
    decider: Any = None,
    extended_speeds: bool = False,
    monitor: bool = True,
    cri_info: bool = False,
    record: bool = False,
    render_mode: str | None = None,
    wrappers: Sequence[Callable[[gym.Env], gym.Env]] = (),
) -> gym.Env:
    """Make one env: gym.make -> [wrappers] -> CRIShield -> CRIReward -> CRIObservation -> Monitor.

    Args:
        env_id: A registered gymnasium id (highway-env's are registered on import).
        observation: Append the CRI features to the observation.
        shield: Apply the CRI shield to every action.
        reward: Shape the reward with the CRI.
        config: A :class:`ShieldConfig`, a YAML path, or None for the defaults.
        seed: Seeds the first reset and the action space.
        env_config: highway-env config overrides (``gym.make(id, config=...)``).
        max_episode_steps: Time limit in env steps (None: the registered one).
        scene_provider: Callable env -> Scene (default: highway-env's).
        action_adapter: The shield's action adapter (default: highway-env's).
        decider: The shield's decision object (default: the CRI ``ShieldDecider``; e.g.
            ``shield.rules.RuleShield()`` for the rule-based comparison).
        extended_speeds: Give the ego's speed grid lower speeds at every reset (the braking
            authority ablation, no CRI decision).
        monitor: Wrap in SB3's Monitor with the shield's episode keys.
        cri_info: Without the shield, report the CRI in ``info`` anyway (``CRIInfo``), so
            episode statistics include ``cri_mean``.
        record: Record the ego's speed and position after every simulation step
            (``SimRecorder``, for jerk and distance).
        render_mode: Passed to ``gym.make``.
        wrappers: Callables applied right after ``gym.make`` (for example perception noise).
    """
    _register()
    cfg = (
        config
        if isinstance(config, ShieldConfig)
        else (load_shield_config(config) if config is not None else ShieldConfig())
    )
    kwargs: dict[str, Any] = {}
    if env_config:
        kwargs["config"] = dict(env_config)
    if render_mode:
        kwargs["render_mode"] = render_mode
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    env = gym.make(env_id, **kwargs)
    for w in wrappers:
        env = w(env)
    if extended_speeds:
        env = ExtendedSpeedsWrapper(env)
    # stacked CRI wrappers share the innermost one's state; passing the same provider and
    # parameters to each is accepted (only a different one is an error)
    if shield:
        env = CRIShield(env, cfg.shield, scene_provider, cfg.cri, action_adapter, decider)
    if reward:
        env = CRIReward(env, cfg.reward.k, cfg.reward.form, cfg.reward.gamma, scene_provider, cfg.cri)
    if observation:
        env = CRIObservation(env, scene_provider, cfg.cri)
    if cri_info and not shield:
        env = CRIInfo(env, scene_provider, cfg.cri)
    if record:
        env = SimRecorder(env)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        keys = MONITOR_KEYS if shield else (("cri_mean",) if cri_info else ())
        env = Monitor(env, info_keywords=keys)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


class SimRecorder(gym.Wrapper):
    """Record the ego's speed [m/s] and position [m] after every highway-env simulation step.

    highway-env runs ``simulation_frequency / policy_frequency`` simulation steps per env step;
    the recorder hooks the road's ``step`` (re-hooked after every reset, which rebuilds the
    road). ``speeds``, ``positions`` and ``dt`` [s] hold the episode so far.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.speeds: list[float] = []
        self.positions: list[tuple[float, float]] = []
        self.dt = 1.0 / float(env.unwrapped.config.get("simulation_frequency", 15))

    def _hook(self) -> None:
        u = self.env.unwrapped
        road, ego = u.road, u.vehicle
        original = type(road).step.__get__(road)
        speeds, positions = self.speeds, self.positions

        def step(dt: float) -> None:
            original(dt)
            speeds.append(float(ego.speed))
            positions.append((float(ego.position[0]), float(ego.position[1])))

        road.step = step

    def reset(self, **kwargs):
        """Reset, start a new record, hook the new road."""
        out = self.env.reset(**kwargs)
        u = self.env.unwrapped
        self.dt = 1.0 / float(u.config.get("simulation_frequency", 15))
        self.speeds.clear()
        self.positions.clear()
        self.speeds.append(float(u.vehicle.speed))
        self.positions.append((float(u.vehicle.position[0]), float(u.vehicle.position[1])))
        self._hook()
        return out


class ExtendedSpeedsWrapper(gym.Wrapper):
    """Extend the ego's target speeds down to 0 at every reset (``envs.actions.ExtendedSpeeds``)."""

    def __init__(self, env: gym.Env, floor: float = 0.0) -> None:
        from .actions import ExtendedSpeeds

        super().__init__(env)
        self._ext = ExtendedSpeeds(floor)

    def reset(self, **kwargs):
        """Reset, then extend the speed grid."""
        out = self.env.reset(**kwargs)
        self._ext.apply(self.env)
        return out


def make_vec_env(
    env_id: str,
    n_envs: int = 1,
    *,
    seed: int = 0,
    subproc: bool = False,
    **kwargs: Any,
):
    """SB3 vectorised env of ``n_envs`` copies of :func:`make_env` (seeds seed, seed+1, ...).

    Args:
        env_id: The env id.
        n_envs: Number of envs.
        seed: Base seed.
        subproc: SubprocVecEnv (one process per env) instead of DummyVecEnv.
        **kwargs: Passed to :func:`make_env`.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def thunk(i: int):
        def _make():
            return make_env(env_id, seed=seed + i, **kwargs)

        return _make

    fns = [thunk(i) for i in range(n_envs)]
    return SubprocVecEnv(fns, start_method="spawn") if subproc else DummyVecEnv(fns)
