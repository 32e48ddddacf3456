"""``make_env``: gym.make -> the CRI stack a :class:`StackSpec` describes; vectorised envs for SB3.

One frozen :class:`StackSpec` says what the stack does (shield the actions, shape the reward,
extend the observation, report the CRI, record the ego, SB3's Monitor, the braking-authority
ablation); training variants and study conditions are translated to it in one place each
(:meth:`StackSpec.from_variant`, :meth:`StackSpec.from_condition`). Every wrapper
:func:`make_env` adds records its constructor arguments, so ``gym.make(env.spec)`` rebuilds the
stack, and the env pickles.

SB3's ``Monitor`` is off unless ``StackSpec(monitor=True)`` (training variants turn it on, for
SB3's ``rollout/ep_rew_mean``): Monitor and gymnasium's ``RecordEpisodeStatistics`` both write
``info["episode"]``, so a stack under ``RecordEpisodeStatistics`` must leave it off. The CRI
wrappers' episode keys (``cri_mean``, ``episode_cost``, ...) are top-level info keys, not
Monitor ``info_keywords``, so nothing downstream depends on Monitor being there.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym

from envs.highway.patches import ExtendedSpeeds, install_road_recorder, remove_road_recorder
from shield.filter.contracts import ActionAdapter, Decider, SceneProvider, ShieldKind
from shield.wrappers import CRIInfo, CRIObservation, CRIReward, CRIShield
from shield.wrappers.config import ShieldConfig, resolve_config

#: Training variants (``agents.train.ppo``): which CRI wrappers are in the training loop.
VARIANTS = ("plain", "observation", "reward", "shield")


@dataclass(frozen=True)
class StackSpec:
    """What :func:`make_env` wraps around the env, innermost first.

    Order: [``extended_speeds``] -> [``shield``] -> [``reward``] -> [``observation``] ->
    [``info``] -> [``record``] -> [``monitor``].

    Attributes:
        shield: Shield every action with this decider (None or ``ShieldKind.NONE``: unshielded,
            stored as None). A str is taken as a
            :class:`~shield.filter.contracts.ShieldKind` value.
        reward: Shape the reward with the CRI (``CRIReward``).
        observation: Append the CRI features to the observation (``CRIObservation``).
        info: Report the CRI in ``info`` without acting (``CRIInfo``): ``cri`` each step,
            ``cri_mean`` at the end. Only without a shield (which reports them itself);
            together they are an error, not a silently dropped flag.
        record: Record the ego's speed and position after every simulation step
            (``SimRecorder``, for jerk and distance).
        monitor: SB3's Monitor outermost (``info["episode"]``; off under gymnasium's
            ``RecordEpisodeStatistics``, which writes the same key).
        extended_speeds: Give the ego's speed grid lower speeds at every reset (the braking
            authority ablation, no CRI decision).
    """

    shield: ShieldKind | None = None
    reward: bool = False
    observation: bool = False
    info: bool = False
    record: bool = False
    monitor: bool = False
    extended_speeds: bool = False

    def __post_init__(self) -> None:
        if self.shield is not None and not isinstance(self.shield, ShieldKind):
            try:
                object.__setattr__(self, "shield", ShieldKind(self.shield))
            except ValueError:
                known = ", ".join(k.value for k in ShieldKind if k is not ShieldKind.NONE)
                raise ValueError(
                    f"StackSpec.shield must be None or one of {known}, got {self.shield!r}"
                ) from None
        if self.shield is ShieldKind.NONE:
            object.__setattr__(self, "shield", None)
        for f in fields(self):
            if f.name != "shield" and not isinstance(getattr(self, f.name), bool):
                raise ValueError(f"StackSpec.{f.name} must be a bool, got {getattr(self, f.name)!r}")
        if self.info and self.shield is not None:
            raise ValueError(
                f"StackSpec: info=True with shield={self.shield.value!r}: the shield reports the CRI "
                "itself; set info=False"
            )

    @property
    def any_cri(self) -> bool:
        """Whether the stack has at least one CRI wrapper."""
        return self.shield is not None or self.reward or self.observation or self.info

    @classmethod
    def from_variant(cls, variant: str) -> StackSpec:
        """The training stack of a variant (``agents.train.ppo``): SB3's Monitor, the CRI reported.

        Args:
            variant: One of :data:`VARIANTS`.
        """
        if variant not in VARIANTS:
            raise ValueError(f"unknown training variant {variant!r}; known: {', '.join(VARIANTS)}")
        if variant == "shield":
            return cls(shield=ShieldKind.CRI, monitor=True)
        return cls(observation=variant == "observation", reward=variant == "reward", info=True, monitor=True)

    @classmethod
    def from_condition(cls, cond: Any) -> StackSpec:
        """The evaluation stack of a study condition (``agents.study.conditions.Condition``).

        Reads the condition's ``shield`` (None or a :class:`ShieldKind` value),
        ``observation`` and ``extended_speeds``; the ego is recorded, no Monitor.
        """
        return cls(
            shield=getattr(cond, "shield", None),
            observation=bool(getattr(cond, "observation", False)),
            extended_speeds=bool(getattr(cond, "extended_speeds", False)),
            record=True,
        )


def _decider_for(kind: ShieldKind, cfg: ShieldConfig) -> Decider | None:
    """The decider object of a shield kind (None: CRIShield's own default, the CRI decider).

    Args:
        kind: The shield kind.
        cfg: The resolved shield config (for deciders that take parameters).
    """
    if kind is ShieldKind.CRI:
        return None
    from shield.filter.deciders import make_decider

    return make_decider(kind, cfg.shield, cfg.cri.n_sectors)


def _register() -> None:
    import highway_env  # noqa: F401  (registers highway-env's envs)

    warnings.filterwarnings("ignore", message=".*is out of date.*")


def make_env(
    env_id: str,
    stack: StackSpec | None = None,
    *,
    config: ShieldConfig | str | Path | Mapping[str, Any] | None = None,
    seed: int | None = None,
    env_config: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    scene_provider: SceneProvider | None = None,
    action_adapter: ActionAdapter | None = None,
    decider: Decider | None = None,
    render_mode: str | None = None,
    wrappers: Sequence[Callable[[gym.Env], gym.Env]] = (),
) -> gym.Env:
    """Make one env: gym.make -> [wrappers] -> the stack ``stack`` describes.

    Args:
        env_id: A registered gymnasium id (highway-env's are registered on import).
        stack: What to wrap (default ``StackSpec()``: nothing, the bare env).
        config: Shield settings: a ``ShieldConfig``, a YAML path or a mapping
            (``shield.wrappers.config.resolve_config``); None for the defaults.
        seed: Seeds the first reset and the action space.
        env_config: highway-env config overrides (``gym.make(id, config=...)``).
        max_episode_steps: Time limit in env steps (None: the registered one).
        scene_provider: Callable env -> Scene (default: highway-env's).
        action_adapter: The shield's action adapter (default: highway-env's).
        decider: A decision object replacing the one of ``stack.shield`` (needs a shield).
        render_mode: Passed to ``gym.make``.
        wrappers: Callables applied right after ``gym.make`` (for example perception noise);
            for ``gym.make(env.spec)`` they must record their arguments too.
    """
    stack = StackSpec() if stack is None else stack
    if not isinstance(stack, StackSpec):
        raise TypeError(f"make_env: stack must be a StackSpec, got {type(stack).__name__}")
    if decider is not None and stack.shield is None:
        raise ValueError("make_env: decider= needs a shielded stack (StackSpec(shield=...))")
    _register()
    cfg = resolve_config(config)
    kwargs: dict[str, Any] = {}
    if env_config:
        kwargs["config"] = dict(env_config)
    if render_mode:
        kwargs["render_mode"] = render_mode
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    if env_id.startswith("Sumo"):  # SUMO's envs and their own glue (envs/sumo), not highway-env's defaults
        from envs.sumo.provider import sumo_glue

        env = gym.make(env_id, **kwargs)
        scene_provider, action_adapter = sumo_glue(env, scene_provider, action_adapter)
    else:
        env = gym.make(env_id, **kwargs)
    for w in wrappers:
        env = w(env)
    return _wrap(env, stack, cfg, scene_provider, action_adapter, decider, seed)


def _wrap(
    env: gym.Env,
    stack: StackSpec,
    cfg: ShieldConfig,
    provider: SceneProvider | None,
    adapter: ActionAdapter | None,
    decider: Decider | None,
    seed: int | None,
) -> gym.Env:
    if stack.extended_speeds:
        env = ExtendedSpeedsWrapper(env)
    # stacked CRI wrappers share the innermost one's state; passing the same provider and
    # parameters to each is accepted (only a different one is an error)
    if stack.shield is not None:
        if decider is None:
            decider = _decider_for(stack.shield, cfg)
        env = CRIShield(env, cfg.shield, provider, cfg.cri, adapter, decider)
    if stack.reward:
        env = CRIReward(env, scene_provider=provider, cri_params=cfg.cri, reward_params=cfg.reward)
    if stack.observation:
        env = CRIObservation(env, provider, cfg.cri)
    if stack.info:
        env = CRIInfo(env, provider, cfg.cri)
    if stack.record:
        env = SimRecorder(env)
    if stack.monitor:
        env = _spec_monitor_cls()(env)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def _spec_monitor_cls() -> type:
    """``SpecMonitor``, built on first use (importing SB3 pulls in torch)."""
    global _SPEC_MONITOR
    if _SPEC_MONITOR is None:
        from stable_baselines3.common.monitor import Monitor

        class SpecMonitor(Monitor, gym.utils.RecordConstructorArgs):
            """SB3's ``Monitor`` that records its constructor arguments (``gym.make(env.spec)``).

            Args:
                env: The env.
                filename: Monitor CSV path (None: no file).
                info_keywords: Info keys copied into each episode's record (each must be
                    there at every episode end).
                allow_early_resets: As in SB3.
            """

            def __init__(
                self,
                env: gym.Env,
                filename: str | None = None,
                info_keywords: tuple[str, ...] = (),
                allow_early_resets: bool = True,
            ) -> None:
                keys = tuple(info_keywords)
                gym.utils.RecordConstructorArgs.__init__(
                    self, filename=filename, info_keywords=keys, allow_early_resets=allow_early_resets
                )
                super().__init__(
                    env, filename=filename, info_keywords=keys, allow_early_resets=allow_early_resets
                )

        SpecMonitor.__module__ = __name__
        SpecMonitor.__qualname__ = "SpecMonitor"
        _SPEC_MONITOR = SpecMonitor
    return _SPEC_MONITOR


_SPEC_MONITOR: type | None = None


def __getattr__(name: str) -> Any:
    # ``envs.factory:SpecMonitor`` is the wrapper's entry point in env specs and pickles
    if name == "SpecMonitor":
        return _spec_monitor_cls()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class SimRecorder(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Record the ego's speed [m/s] and position [m] after every highway-env simulation step.

    highway-env runs ``simulation_frequency / policy_frequency`` simulation steps per env step;
    the recorder hooks the road's ``step`` (``envs.highway.patches.install_road_recorder``,
    re-hooked after every reset, which rebuilds the road). ``speeds``, ``positions`` and
    ``dt`` [s] hold the episode so far. Callables appended to ``observers`` are called (no
    argument) after every simulation step's record, the first reset's included.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        self.speeds: list[float] = []
        self.positions: list[tuple[float, float]] = []
        self.observers: list[Callable[[], None]] = []
        u: Any = env.unwrapped  # highway-env (untyped)
        self.dt = 1.0 / float(u.config.get("simulation_frequency", 15))

    def reset(self, **kwargs):
        """Reset, start a new record, hook the new road."""
        out = self.env.reset(**kwargs)
        u: Any = self.env.unwrapped  # highway-env (untyped)
        self.dt = 1.0 / float(u.config.get("simulation_frequency", 15))
        self.speeds.clear()
        self.positions.clear()
        self.speeds.append(float(u.vehicle.speed))
        self.positions.append((float(u.vehicle.position[0]), float(u.vehicle.position[1])))
        install_road_recorder(u.road, u.vehicle, self.speeds, self.positions, self.observers)
        for observe in self.observers:
            observe()
        return out

    def close(self):
        """Give the road its own ``step`` back, then close the env."""
        road = getattr(self.env.unwrapped, "road", None)
        if road is not None:
            remove_road_recorder(road)
        return super().close()


class ExtendedSpeedsWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Extend the ego's target speeds down to ``floor`` [m/s] at every reset.

    See ``envs.highway.patches.ExtendedSpeeds``.
    """

    def __init__(self, env: gym.Env, floor: float = 0.0) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, floor=floor)
        super().__init__(env)
        self._ext = ExtendedSpeeds(floor)

    def reset(self, **kwargs):
        """Reset, then extend the speed grid."""
        out = self.env.reset(**kwargs)
        self._ext.install(self.env)
        return out

    def close(self):
        """Give the ego its own target speeds back, then close the env."""
        self._ext.remove()
        return super().close()


class _EnvThunk:
    """``make_env(env_id, seed=seed, **kwargs)`` as a picklable callable (SubprocVecEnv)."""

    def __init__(self, env_id: str, seed: int, kwargs: dict[str, Any]) -> None:
        self.env_id, self.seed, self.kwargs = env_id, seed, kwargs

    def __call__(self) -> gym.Env:
        return make_env(self.env_id, seed=self.seed, **self.kwargs)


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
        **kwargs: Passed to :func:`make_env` (``stack=StackSpec(...)``, ``config=``, ...).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns: list[Callable[[], gym.Env]] = [_EnvThunk(env_id, seed + i, kwargs) for i in range(n_envs)]
    return SubprocVecEnv(fns, start_method="spawn") if subproc else DummyVecEnv(fns)
