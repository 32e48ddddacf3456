"""Gymnasium wrappers: CRIObservation, CRIShield, CRIReward, CRIInfo (the only gymnasium code in shield/).

They are thin: each reads the one assessment of the current step from a shared
:class:`CRIState` (the innermost CRI wrapper owns it and refreshes it after every env step or
reset), so stacking them computes the CRI once per step.

Configuration: every wrapper takes ``config=`` (a :class:`~shield.config.ShieldConfig`, a YAML
path such as ``configs/shield.yaml``, or a mapping with the YAML's sections ``cri`` /
``shield`` / ``reward``) and ``cri_params=`` as a :class:`~shield.params.CRIParams` or a plain
mapping of its fields (see :func:`shield.config.resolve_config`). A wrapper stacked on another
CRI wrapper without ``config`` or ``cri_params`` uses the inner one's CRI parameters; given
ones must agree with them. The constructor arguments are recorded
(``gymnasium.utils.RecordConstructorArgs``), so ``gym.make(env.spec)`` rebuilds a stack.

Safe-RL costs (Safety-Gymnasium / OmniSafe convention), written by the innermost CRI wrapper
of a stack once per step, never over a key the env already wrote:

* ``info["cost"]``: CRI_final of the state reached by the step (the post-step state, the one
  ``CRIReward`` shapes with) [-], in [0, ``CRIParams.cri_final_bound``] (2.13 with the
  defaults; a single risky object gives at most 1).
* ``info["cost_collision"]``: 1.0 on a step that ends in a collision, else 0.0 (the
  indicator convention). Collision: highway-env's ``env.unwrapped.vehicle.crashed``; for other
  envs ``info["crashed"]`` (the hook: an env reports its collisions there, or writes
  ``cost_collision`` itself).
* At the end of an episode ``episode_cost`` and ``episode_cost_collision``: the two summed over
  the episode.

Other info keys written by :class:`CRIShield`: ``cri`` (CRI_final of the scene the decision
saw), ``cri_sectors``, ``cri_dominant_sector``, ``cri_mode``, ``shield_intervened`` (the action
or, in some simulation frame, the controls were changed), ``shield_code`` (the binding rule of
the decision tick, a ``RuleCode`` value), ``shield_reason``, ``shield_a_low`` /
``shield_a_high`` (the decision tick's envelope [m/s^2]), ``shield_frames_bounded``,
``shield_codes_step`` (every rule code of the step's ticks), ``shield_a_high_min`` (the lowest
upper bound of the step's ticks), ``action_original``, ``action_applied``, and at the end of an episode
``cri_mean``, ``cri_max``, ``intervention_rate``, ``mode_share_<mode>``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import defaults
from .apply import is_finite_action
from .assess import Assessment
from .chain import find_wrapper
from .config import RewardParams, ShieldConfig, resolve_config
from .contracts import ActionSpec, Decider, Envelope, Tick
from .decide import CRIDecider
from .episode import EpisodeStats
from .params import CRIParams
from .scene import Scene
from .shield_params import ShieldParams
from .state import CRIState
from .tracks import TrackMemory, TrackParams

SceneProvider = Callable[[Any], Scene]
ConfigLike = ShieldConfig | str | os.PathLike | Mapping[str, Any] | None
CRIParamsLike = CRIParams | Mapping[str, Any] | None


def _default_provider() -> SceneProvider:
    return defaults.get().provider


def _default_actions():
    return defaults.get().actions()


class _CRIWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Resolves the config, finds or creates the shared :class:`CRIState`, writes the costs.

    Subclasses record their constructor arguments first, then call this ``__init__``. The
    resolved settings are in ``self.config`` (a :class:`ShieldConfig` whose ``cri`` section is
    the shared state's parameters).
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        *,
        config: ConfigLike = None,
        shield_params: ShieldParams | Mapping[str, Any] | None = None,
        reward_params: RewardParams | Mapping[str, Any] | None = None,
    ) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError(f"expected a gymnasium.Env, got {type(env).__name__}")
        if scene_provider is not None and not callable(scene_provider):
            raise TypeError(f"scene_provider must be callable env -> Scene, got {scene_provider!r}")
        cfg = resolve_config(
            config, cri_params=cri_params, shield_params=shield_params, reward_params=reward_params
        )
        explicit_cri = config is not None or cri_params is not None
        inner = _find_state(env)
        super().__init__(env)
        if inner is not None:
            if scene_provider is not None and scene_provider is not inner.provider:
                raise ValueError("stacked CRI wrappers must share one scene provider")
            if explicit_cri and cfg.cri != inner.params:
                raise ValueError("stacked CRI wrappers must share one CRIParams")
            self.cri_state, self._owner = inner, False
        else:
            self.cri_state = CRIState(scene_provider or _default_provider(), cfg.cri)
            self._owner = True
        self.config = replace(cfg, cri=self.cri_state.params)
        self._cost_sum = 0.0
        self._collision_sum = 0.0

    def _inner_step(self, action):
        out = self.env.step(action)
        if self._owner:
            self.cri_state.invalidate()
        return out

    def _inner_reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        if self._owner:
            self.cri_state.reset()  # the track memory too, before any wrapper reads the new episode
            self._cost_sum = 0.0
            self._collision_sum = 0.0
        return out

    def _collided(self, info: Mapping[str, Any]) -> bool:
        """Whether the step just taken ended in a collision.

        highway-env: ``env.unwrapped.vehicle.crashed``; any other env: ``info["crashed"]``
        (False when absent). Override in a subclass for another convention.
        """
        crashed = getattr(getattr(self.env.unwrapped, "vehicle", None), "crashed", None)
        if isinstance(crashed, bool | np.bool_):
            return bool(crashed)
        return bool(info.get("crashed", False))

    def _write_safety_info(self, info: dict, done: bool) -> None:
        """Write the safe-RL costs of the step just taken into ``info`` (in place).

        Only the innermost CRI wrapper (the state's owner) writes, so each is written once per
        step; an existing key is never overwritten. Call it after the env step, with ``info``
        already copied to a dict.

        Args:
            info: The step's info dict.
            done: Whether the episode ended (terminated or truncated) with this step.
        """
        if not self._owner:
            return
        _, a = self.cri_state.get(self.env)
        _put(info, "cost", float(a.cri))
        _put(info, "cost_collision", 1.0 if self._collided(info) else 0.0)
        self._cost_sum += float(info["cost"]) if _is_number(info["cost"]) else 0.0
        self._collision_sum += float(info["cost_collision"]) if _is_number(info["cost_collision"]) else 0.0
        if done:
            _put(info, "episode_cost", self._cost_sum)
            _put(info, "episode_cost_collision", self._collision_sum)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and np.isfinite(v)


def _find_state(env: gym.Env) -> CRIState | None:
    w = find_wrapper(env, _CRIWrapper)
    return None if w is None else w.cri_state


def _put(info: dict, key: str, value: Any) -> None:
    if key not in info:
        info[key] = value


class CRIObservation(_CRIWrapper):
    """Append the sector risks, CRI_final and the dominant direction to a Box observation.

    The observation is flattened to 1-D float32 and extended by ``n_sectors`` sector risks in
    [0, 1], CRI_final in [0, bound], and the dominant direction as (cos, sin) of its angle
    (``direction="cossin"``, (0, 0) when no sector has risk) or as a one-hot over the sectors
    (``direction="onehot"``, all zeros when none). Dict observations are not supported.

    Args:
        env: The env (Box observation space).
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters (``CRIParams`` or a mapping of its fields).
        direction: ``"cossin"`` or ``"onehot"``.
        config: A ``ShieldConfig``, a YAML path or a mapping (its ``cri`` section is used).
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        direction: str = "cossin",
        config: ConfigLike = None,
    ) -> None:
        space = env.observation_space
        if not isinstance(space, spaces.Box):
            raise TypeError(
                f"CRIObservation needs a Box observation space, got {type(space).__name__}; "
                "flatten it first (gymnasium.wrappers.FlattenObservation)"
            )
        if direction not in ("cossin", "onehot"):
            raise ValueError(f"direction must be 'cossin' or 'onehot', got {direction!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, scene_provider=scene_provider, cri_params=cri_params, direction=direction, config=config
        )
        super().__init__(env, scene_provider, cri_params, config=config)
        self.direction = direction
        n = self.cri_state.params.n_sectors
        k = 2 if direction == "cossin" else n
        bound = self.cri_state.params.cri_final_bound
        low = np.concatenate(
            [np.ravel(space.low), np.zeros(n), [0.0], -np.ones(k) if k == 2 else np.zeros(k)]
        )
        high = np.concatenate(
            [np.ravel(space.high), np.full(n, self.cri_state.params.cri_object_bound), [bound], np.ones(k)]
        )
        self.observation_space = spaces.Box(
            low=low.astype(np.float32), high=high.astype(np.float32), dtype=np.float32
        )

    def features(self, a: Assessment) -> np.ndarray:
        """The appended features of one assessment."""
        n = self.cri_state.params.n_sectors
        if self.direction == "cossin":
            d = (
                np.array([np.cos(a.dominant_angle), np.sin(a.dominant_angle)])
                if a.dominant_sector >= 0
                else np.zeros(2)
            )
        else:
            d = np.zeros(n)
            if a.dominant_sector >= 0:
                d[a.dominant_sector] = 1.0
        return np.concatenate([a.sectors, [a.cri], d])

    def _extend(self, obs) -> np.ndarray:
        _, a = self.cri_state.get(self.env)
        out = np.concatenate([np.ravel(obs).astype(np.float32), self.features(a).astype(np.float32)])
        return np.clip(out, self.observation_space.low, self.observation_space.high)

    def reset(self, **kwargs):
        """Reset and extend the observation."""
        obs, info = self._inner_reset(**kwargs)
        return self._extend(obs), info

    def step(self, action):
        """Step and extend the observation; write the safe-RL costs."""
        obs, reward, terminated, truncated, info = self._inner_step(action)
        obs = self._extend(obs)
        info = dict(info)
        self._write_safety_info(info, terminated or truncated)
        return obs, reward, terminated, truncated, info


class CRIShield(_CRIWrapper):
    """The control-rate CRI shield: an action envelope every control tick, applied by an adapter.

    Every control tick (one env step for most envs; every simulation frame in highway-env, whose
    adapter bounds the ego's controller frame by frame) the decider turns the tick's scene and
    assessment into an :class:`~shield.contracts.Envelope` (acceleration bounds, steering bound,
    allowed lane changes, a rule code and a reason); the adapter applies it to the policy's
    action. The shield installs object permanence (a track memory) in the stack's shared state.

    Args:
        env: The env (Discrete or 1-D Box actions).
        shield_params: Thresholds and rules (``ShieldParams`` or a mapping of its fields).
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters (``CRIParams`` or a mapping).
        action_adapter: Describes the actions and applies envelopes (default: the highway-env
            adapter ``envs.actions.HighwayActions``; ``envs.actions.GenericActions`` for other
            envs).
        decider: The decider (default: ``shield.decide.CRIDecider``); anything with ``reset()``
            and ``decide(tick) -> Envelope``: ``shield.decide.FloorDecider``,
            ``shield.rules.RuleShield``.
        config: A ``ShieldConfig``, a YAML path or a mapping (sections ``cri``, ``shield``).
    """

    def __init__(
        self,
        env: gym.Env,
        shield_params: ShieldParams | Mapping[str, Any] | None = None,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        action_adapter: Any = None,
        decider: Any = None,
        config: ConfigLike = None,
    ) -> None:
        if not isinstance(env.action_space, spaces.Discrete | spaces.Box):
            raise TypeError(f"CRIShield supports Discrete and Box actions, got {env.action_space}")
        if decider is not None and not isinstance(decider, Decider):
            raise TypeError(f"decider must have reset() and decide(tick), got {type(decider).__name__}")
        gym.utils.RecordConstructorArgs.__init__(
            self, shield_params=shield_params, scene_provider=scene_provider, cri_params=cri_params,
            action_adapter=action_adapter, decider=decider, config=config,
        )  # fmt: skip
        super().__init__(env, scene_provider, cri_params, config=config, shield_params=shield_params)
        sp = self.config.shield
        self.actions = action_adapter or _default_actions()
        self.decider = decider or CRIDecider(sp, self.cri_state.params.n_sectors)
        self.tracker = TrackMemory(TrackParams(sp.track_horizon, sp.track_window, sp.control_dt))
        self.cri_state.set_tracker(self.tracker)
        self.cri_state.clock = getattr(self.actions, "frame_key", None)
        self._control: Any = None
        self._spec: ActionSpec | None = None
        self._last: tuple[Any, Envelope] | None = None
        self._last_time: float | None = None
        self._control_dt: float | None = None
        self._step_codes: set = set()
        self._step_a_high = float("inf")
        self._stats = EpisodeStats()

    @property
    def shield(self):
        """The decider (older name)."""
        return self.decider

    def _envelope(self, lane_change: int = 0, lane_sides: tuple[int, ...] = (1, -1)) -> Envelope:
        """The current tick's envelope (decided once per tick)."""
        scene, a = self.cri_state.get(self.env)
        if scene.time is None:
            _ = self._dt  # warns once if nothing declares the period
        t = self.cri_state.time  # the scene's time, or the track memory's clock
        if self._last is not None and t is not None and t == self._last[0]:
            return self._last[1]
        if t is not None and self._last_time is not None and t > self._last_time:
            dt = t - self._last_time
        else:  # the first tick of an episode: no period yet, and none needed
            dt = self._control_dt or self.config.shield.control_dt
        self._last_time = t
        accel = self.cri_state.object_accel()
        tick = Tick(scene, a, self._spec, dt, lane_change, self.cri_state.params, accel, lane_sides)
        env = self.decider.decide(tick)
        self._last = (t, env)
        self._step_codes.update(env.codes)
        self._step_a_high = min(self._step_a_high, env.a_high)
        return env

    def _frame_tick(self, lane_sides: tuple[int, ...] = ()) -> Envelope:
        return self._envelope(0, lane_sides)

    def reset(self, **kwargs):
        """Reset the env, the decider, the track memory; attach the per-frame control."""
        if self._control is not None:
            self._control.detach()
        out = self._inner_reset(**kwargs)
        self.cri_state.reset()
        self.decider.reset()
        self._last, self._last_time = None, None
        self._stats = EpisodeStats()
        self._spec = self.actions.spec(self.env)
        self._control = self.actions.attach(self.env, self._frame_tick)
        # the track memory's clock for scenes without time: the declared period (or control_dt)
        declared = self._declared_dt()
        fallback = float(declared) if declared is not None else self.config.shield.control_dt
        self.tracker.params = replace(self.tracker.params, fallback_dt=fallback)
        scene, _ = self.cri_state.get(self.env)  # the first tick (shared with the other wrappers)
        if scene.time is None:
            _ = self._dt  # warns once if nothing declares the period
        return out

    def _declared_dt(self) -> float | None:
        """The control period the adapter (or the env) declares [s], or None."""
        get = getattr(self.actions, "control_dt", None)
        return get(self.env) if get is not None else None

    @property
    def _dt(self) -> float:
        """The control period [s] when scenes carry no time; warns once when nothing declares it."""
        if self._control_dt is None:
            dt = self._declared_dt()
            if dt is None:
                dt = self.config.shield.control_dt
                warnings.warn(
                    f"CRIShield: the scenes carry no time and the env declares no dt; assuming "
                    f"{dt} s per step (pass GenericActions(dt=...) or stamp Scene.time)",
                    stacklevel=3,
                )
            self._control_dt = float(dt)
        return self._control_dt

    def _check_action(self, action: Any) -> None:
        if isinstance(self.action_space, spaces.Discrete):
            a = np.asarray(action)
            if a.size != 1 or not self.action_space.contains(np.int64(a.reshape(-1)[0])):
                raise ValueError(f"action {action!r} is outside the action space {self.action_space}")
        elif not is_finite_action(action) or np.size(action) != int(np.prod(self.action_space.shape)):
            raise ValueError(f"action {action!r} does not fit the action space {self.action_space}")

    def step(self, action):
        """Decide this tick's envelope, apply it, step (per-frame control inside), report."""
        self._check_action(action)
        if self._spec is None:
            raise RuntimeError("CRIShield.step called before reset")
        self._spec = self.actions.spec(self.env)
        lane_of = getattr(self.actions, "lane_change_of", None)
        lane = lane_of(action, self._spec) if lane_of is not None else 0
        _, a = self.cri_state.get(self.env)
        self._step_codes, self._step_a_high = set(), float("inf")
        env = self._envelope(lane)
        applied, changed = self.actions.apply(self.env, action, env, self._spec)
        if isinstance(self.action_space, spaces.Discrete):
            if isinstance(action, bool):  # a bool is an int to gymnasium; keep the index, not its truth
                applied = int(applied)
            else:
                applied = type(action)(applied) if isinstance(action, int | np.integer) else np.int64(applied)
        before = getattr(self._control, "frames_bounded", 0)
        obs, reward, terminated, truncated, info = self._inner_step(applied)
        bounded = getattr(self._control, "frames_bounded", 0) - before
        intervened = bool(changed or bounded > 0)
        info = dict(info)
        _put(info, "cri", float(a.cri))
        _put(info, "cri_sectors", np.array(a.sectors, dtype=float))
        _put(info, "cri_dominant_sector", int(a.dominant_sector))
        _put(info, "cri_mode", str(env.mode))
        _put(info, "shield_intervened", intervened)
        _put(info, "shield_code", str(env.code))
        _put(info, "shield_reason", env.reason)
        _put(info, "shield_a_low", float(env.a_low))
        _put(info, "shield_a_high", float(env.a_high))
        _put(info, "shield_frames_bounded", int(bounded))
        _put(info, "shield_codes_step", sorted(str(c) for c in self._step_codes))
        _put(info, "shield_a_high_min", float(self._step_a_high))
        _put(info, "action_original", action)
        _put(info, "action_applied", applied)
        self._write_safety_info(info, terminated or truncated)
        self._stats.add(float(a.cri), intervened, str(env.mode))
        if terminated or truncated:
            for k, v in self._stats.summary().items():
                _put(info, k, v)
        return obs, reward, terminated, truncated, info

    def close(self):
        """Detach the per-frame control and close the env."""
        if self._control is not None:
            self._control.detach()
            self._control = None
        return super().close()


#: The episode accumulator (shared with the training callback and the study).
_EpisodeStats = EpisodeStats


class CRIReward(_CRIWrapper):
    """Reward shaping from the CRI of the state reached.

    Forms (``form``):

    * ``"penalty"``: r + (-k * CRI(s')).
    * ``"potential"``: r + gamma * Phi(s') - Phi(s), Phi = -k * CRI (Ng et al. 1999; leaves the
      optimal policy unchanged; Phi of a terminal state is taken as 0).
    * ``"bonus"`` (recommended for highway-env, whose docs warn that negative rewards teach
      agents to end episodes early): r + k * (1 - min(CRI(s'), 1)), never negative.

    ``k``, ``form`` and ``gamma`` given here override ``reward_params``, which overrides the
    config's ``reward`` section (default :class:`~shield.config.RewardParams`: 0.5, bonus, 0.99).

    Args:
        env: The env.
        k: Shaping weight, >= 0.
        form: ``"penalty"``, ``"potential"`` or ``"bonus"``.
        gamma: Discount of the potential form, in [0, 1].
        scene_provider: Callable env -> Scene.
        cri_params: CRI parameters (``CRIParams`` or a mapping of its fields).
        config: A ``ShieldConfig``, a YAML path or a mapping (``cri`` and ``reward`` are used).
        reward_params: ``RewardParams`` or a mapping of its fields.
    """

    FORMS = ("penalty", "potential", "bonus")

    def __init__(
        self,
        env: gym.Env,
        k: float | None = None,
        form: str | None = None,
        gamma: float | None = None,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        config: ConfigLike = None,
        reward_params: RewardParams | Mapping[str, Any] | None = None,
    ) -> None:
        explicit = {n: v for n, v in (("k", k), ("form", form), ("gamma", gamma)) if v is not None}
        reward = resolve_config(resolve_config(config, reward_params=reward_params), reward_params=explicit)
        gym.utils.RecordConstructorArgs.__init__(
            self, k=k, form=form, gamma=gamma, scene_provider=scene_provider, cri_params=cri_params,
            config=config, reward_params=reward_params,
        )  # fmt: skip
        super().__init__(env, scene_provider, cri_params, config=config, reward_params=reward.reward)
        r = self.config.reward
        self.k, self.form, self.gamma = float(r.k), r.form, float(r.gamma)
        self._phi = 0.0

    def reset(self, **kwargs):
        """Reset; remember Phi of the first state."""
        obs, info = self._inner_reset(**kwargs)
        _, a = self.cri_state.get(self.env)
        self._phi = -self.k * float(a.cri)
        return obs, info

    def step(self, action):
        """Step and shape the reward; write the safe-RL costs."""
        obs, reward, terminated, truncated, info = self._inner_step(action)
        _, a = self.cri_state.get(self.env)
        cri = float(a.cri)
        if self.form == "penalty":
            shaping = -self.k * cri
        elif self.form == "bonus":
            shaping = self.k * (1.0 - min(cri, 1.0))
        else:
            phi_next = 0.0 if terminated else -self.k * cri
            shaping = self.gamma * phi_next - self._phi
            self._phi = phi_next
        info = dict(info)
        _put(info, "cri_reward_shaping", shaping)
        _put(info, "reward_original", float(reward))
        self._write_safety_info(info, terminated or truncated)
        return obs, float(reward) + shaping, terminated, truncated, info


class CRIInfo(_CRIWrapper):
    """Report the CRI without acting on it: ``info["cri"]`` each step, ``cri_mean`` at the end.

    For monitoring unshielded runs (training logs, evaluation of a plain policy) with the same
    index the shield uses: ``info["cri"]`` is the CRI of the state the action was taken in (as
    the shield's), the episode's ``cri_mean`` and ``cri_max`` come at its end, and the safe-RL
    costs (module docstring) are written as by every CRI wrapper. Writes nothing that exists
    already.

    Args:
        env: The env.
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters (``CRIParams`` or a mapping of its fields).
        config: A ``ShieldConfig``, a YAML path or a mapping (its ``cri`` section is used).
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        config: ConfigLike = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, scene_provider=scene_provider, cri_params=cri_params, config=config
        )
        super().__init__(env, scene_provider, cri_params, config=config)
        self._stats = EpisodeStats()

    def reset(self, **kwargs):
        """Reset the episode's CRI statistics."""
        self._stats = EpisodeStats()
        return self._inner_reset(**kwargs)

    def step(self, action):
        """Step, and report the CRI of the state the action was taken in."""
        _, a = self.cri_state.get(self.env)
        cri = float(a.cri)
        obs, reward, terminated, truncated, info = self._inner_step(action)
        self._stats.add(cri)
        info = dict(info)
        _put(info, "cri", cri)
        self._write_safety_info(info, terminated or truncated)
        if terminated or truncated:
            for k, v in self._stats.summary().items():
                _put(info, k, v)
        return obs, reward, terminated, truncated, info
