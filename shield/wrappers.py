"""Gymnasium wrappers: CRIObservation, CRIShield, CRIReward (the only gymnasium code in shield/).

They are thin: each reads the one assessment of the current step from a shared
:class:`CRIState` (the innermost CRI wrapper owns it and refreshes it after every env step or
reset), so stacking the three computes the CRI once per step.

Info keys written by :class:`CRIShield` (an existing key is never overwritten):
``cri`` (CRI_final of the scene the decision saw), ``cri_sectors``, ``cri_dominant_sector``,
``cri_mode``, ``shield_intervened``, ``shield_reason``, ``action_original``, ``action_applied``,
``cost`` (= ``cri``, for safe-RL code that reads ``info["cost"]``), and at the end of an episode
``cri_mean``, ``intervention_rate``, ``mode_share_<mode>``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .assess import Assessment, assess
from .modes import MODES, ShieldDecider, ShieldParams
from .params import CRIParams
from .scene import Scene

SceneProvider = Callable[[Any], Scene]


def _default_provider() -> SceneProvider:
    from envs.providers import highway_scene

    return highway_scene


def _default_actions():
    from envs.actions import HighwayActions

    return HighwayActions()


class CRIState:
    """One assessment per step, shared by the CRI wrappers of one env."""

    def __init__(self, provider: SceneProvider, params: CRIParams) -> None:
        self.provider = provider
        self.params = params
        self._assessment: Assessment | None = None
        self._scene: Scene | None = None

    def invalidate(self) -> None:
        """The env moved: the next request assesses anew."""
        self._assessment = None
        self._scene = None

    def get(self, env: gym.Env) -> tuple[Scene, Assessment]:
        """The scene and assessment of the env's current state (computed at most once a step)."""
        if self._assessment is None:
            self._scene = self.provider(env)
            self._assessment = assess(self._scene, self.params)
        return self._scene, self._assessment


class _CRIWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Finds or creates the shared :class:`CRIState`."""

    def __init__(
        self, env: gym.Env, scene_provider: SceneProvider | None, cri_params: CRIParams | None
    ) -> None:
        if not isinstance(env, gym.Env):
            raise TypeError(f"expected a gymnasium.Env, got {type(env).__name__}")
        if scene_provider is not None and not callable(scene_provider):
            raise TypeError(f"scene_provider must be callable env -> Scene, got {scene_provider!r}")
        if cri_params is not None and not isinstance(cri_params, CRIParams):
            raise TypeError(f"cri_params must be CRIParams, got {type(cri_params).__name__}")
        inner = _find_state(env)
        super().__init__(env)
        if inner is not None:
            if scene_provider is not None and scene_provider is not inner.provider:
                raise ValueError("stacked CRI wrappers must share one scene provider")
            if cri_params is not None and cri_params != inner.params:
                raise ValueError("stacked CRI wrappers must share one CRIParams")
            self.cri_state, self._owner = inner, False
        else:
            self.cri_state = CRIState(scene_provider or _default_provider(), cri_params or CRIParams())
            self._owner = True

    def _inner_step(self, action):
        out = self.env.step(action)
        if self._owner:
            self.cri_state.invalidate()
        return out

    def _inner_reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        if self._owner:
            self.cri_state.invalidate()
        return out


def _find_state(env: gym.Env) -> CRIState | None:
    e = env
    while isinstance(e, gym.Wrapper):
        if isinstance(e, _CRIWrapper):
            return e.cri_state
        e = e.env
    return None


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
        cri_params: CRI parameters.
        direction: ``"cossin"`` or ``"onehot"``.
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParams | None = None,
        direction: str = "cossin",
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
            self, scene_provider=scene_provider, cri_params=cri_params, direction=direction
        )
        super().__init__(env, scene_provider, cri_params)
        self.direction = direction
        n = self.cri_state.params.n_sectors
        k = 2 if direction == "cossin" else n
        bound = self.cri_state.params.cri_final_bound
        low = np.concatenate(
            [np.ravel(space.low), np.zeros(n), [0.0], -np.ones(k) if k == 2 else np.zeros(k)]
        )
        high = np.concatenate([np.ravel(space.high), np.ones(n), [bound], np.ones(k)])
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
        """Step and extend the observation."""
        obs, reward, terminated, truncated, info = self._inner_step(action)
        return self._extend(obs), reward, terminated, truncated, info


class CRIShield(_CRIWrapper):
    """Apply the CRI shield's decision to every action (gating or rescaling).

    Args:
        env: The env.
        shield_params: Thresholds and rules (default: ``ShieldParams()``).
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters.
        action_adapter: Describes the actions and grants braking authority (default: the
            highway-env adapter; see ``envs.actions``).
        decider: The decision object (default: ``ShieldDecider(shield_params)``); anything with
            ``reset()`` and ``decide(action, assessment, ctx, ego_speed, scene, cri_params)``,
            for example ``shield.rules.RuleShield``.
    """

    def __init__(
        self,
        env: gym.Env,
        shield_params: ShieldParams | None = None,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParams | None = None,
        action_adapter: Any = None,
        decider: Any = None,
    ) -> None:
        if shield_params is not None and not isinstance(shield_params, ShieldParams):
            raise TypeError(f"shield_params must be ShieldParams, got {type(shield_params).__name__}")
        if not isinstance(env.action_space, spaces.Discrete | spaces.Box):
            raise TypeError(f"CRIShield supports Discrete and Box actions, got {env.action_space}")
        gym.utils.RecordConstructorArgs.__init__(
            self, shield_params=shield_params, scene_provider=scene_provider,
            cri_params=cri_params, action_adapter=action_adapter, decider=decider,
        )  # fmt: skip
        super().__init__(env, scene_provider, cri_params)
        self.actions = action_adapter or _default_actions()
        self.shield = decider or ShieldDecider(shield_params, self.cri_state.params.n_sectors)
        self._stats = _EpisodeStats()

    def reset(self, **kwargs):
        """Reset the env and the shield's memory."""
        out = self._inner_reset(**kwargs)
        self.shield.reset()
        self._stats = _EpisodeStats()
        return out

    def step(self, action):
        """Decide, apply, and report in ``info``."""
        scene, a = self.cri_state.get(self.env)
        ctx = self.actions.context(self.env)
        if ctx.kind == "discrete" and not self.action_space.contains(np.int64(np.asarray(action).item())):
            raise ValueError(f"action {action!r} is outside the action space {self.action_space}")
        decision = self.shield.decide(
            action, a, ctx, ego_speed=scene.ego.speed, scene=scene, cri_params=self.cri_state.params
        )
        applied = decision.action
        if ctx.kind == "discrete":
            applied = type(action)(applied) if isinstance(action, int | np.integer) else np.int64(applied)
        restore = None
        if decision.brake_speed is not None:
            restore = self.actions.brake(self.env, decision.brake_speed, ramp=decision.ramp)
        try:
            obs, reward, terminated, truncated, info = self._inner_step(applied)
        finally:
            if restore is not None:
                restore()
        info = dict(info)
        _put(info, "cri", float(a.cri))
        _put(info, "cri_sectors", np.array(a.sectors, dtype=float))
        _put(info, "cri_dominant_sector", int(a.dominant_sector))
        _put(info, "cri_mode", decision.mode)
        _put(info, "shield_intervened", bool(decision.intervened))
        _put(info, "shield_reason", decision.reason)
        _put(info, "shield_brake_speed", decision.brake_speed)
        _put(info, "action_original", action)
        _put(info, "action_applied", applied)
        _put(info, "cost", float(a.cri))
        self._stats.add(float(a.cri), decision.intervened, decision.mode)
        if terminated or truncated:
            for k, v in self._stats.summary().items():
                _put(info, k, v)
        return obs, reward, terminated, truncated, info


class _EpisodeStats:
    def __init__(self) -> None:
        self.n = 0
        self.cri = 0.0
        self.interventions = 0
        self.modes = dict.fromkeys(MODES, 0)

    def add(self, cri: float, intervened: bool, mode: str) -> None:
        self.n += 1
        self.cri += cri
        self.interventions += int(intervened)
        self.modes[mode] = self.modes.get(mode, 0) + 1

    def summary(self) -> dict[str, float]:
        n = max(self.n, 1)
        out = {"cri_mean": self.cri / n, "intervention_rate": self.interventions / n}
        out.update({f"mode_share_{m}": c / n for m, c in self.modes.items()})
        return out


class CRIReward(_CRIWrapper):
    """Reward shaping from the CRI of the state reached.

    Forms (``form``):

    * ``"penalty"``: r + (-k * CRI(s')).
    * ``"potential"``: r + gamma * Phi(s') - Phi(s), Phi = -k * CRI (Ng et al. 1999; leaves the
      optimal policy unchanged; Phi of a terminal state is taken as 0).
    * ``"bonus"`` (recommended for highway-env, whose docs warn that negative rewards teach
      agents to end episodes early): r + k * (1 - min(CRI(s'), 1)), never negative.

    Args:
        env: The env.
        k: Shaping weight, >= 0.
        form: ``"penalty"``, ``"potential"`` or ``"bonus"``.
        gamma: Discount of the potential form, in [0, 1].
        scene_provider: Callable env -> Scene.
        cri_params: CRI parameters.
    """

    FORMS = ("penalty", "potential", "bonus")

    def __init__(
        self,
        env: gym.Env,
        k: float = 0.5,
        form: str = "bonus",
        gamma: float = 0.99,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParams | None = None,
    ) -> None:
        if form not in self.FORMS:
            raise ValueError(f"form must be one of {self.FORMS}, got {form!r}")
        if not (isinstance(k, int | float) and np.isfinite(k) and k >= 0):
            raise ValueError(f"k must be a finite number >= 0, got {k!r}")
        if not (isinstance(gamma, int | float) and 0.0 <= gamma <= 1.0):
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, k=k, form=form, gamma=gamma, scene_provider=scene_provider, cri_params=cri_params
        )
        super().__init__(env, scene_provider, cri_params)
        self.k, self.form, self.gamma = float(k), form, float(gamma)
        self._phi = 0.0

    def reset(self, **kwargs):
        """Reset; remember Phi of the first state."""
        obs, info = self._inner_reset(**kwargs)
        _, a = self.cri_state.get(self.env)
        self._phi = -self.k * float(a.cri)
        return obs, info

    def step(self, action):
        """Step and shape the reward."""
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
        return obs, float(reward) + shaping, terminated, truncated, info


class CRIInfo(_CRIWrapper):
    """Report the CRI without acting on it: ``info["cri"]`` each step, ``cri_mean`` at the end.

    For monitoring unshielded runs (training logs, evaluation of a plain policy) with the same
    index the shield uses. Writes nothing that exists already.

    Args:
        env: The env.
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters.
    """

    def __init__(
        self, env: gym.Env, scene_provider: SceneProvider | None = None, cri_params: CRIParams | None = None
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scene_provider=scene_provider, cri_params=cri_params)
        super().__init__(env, scene_provider, cri_params)
        self._sum, self._n = 0.0, 0

    def reset(self, **kwargs):
        """Reset the episode's CRI statistics."""
        self._sum, self._n = 0.0, 0
        return self._inner_reset(**kwargs)

    def step(self, action):
        """Step, and report the CRI of the state the action was taken in."""
        _, a = self.cri_state.get(self.env)
        cri = float(a.cri)
        obs, reward, terminated, truncated, info = self._inner_step(action)
        self._sum += cri
        self._n += 1
        info = dict(info)
        _put(info, "cri", cri)
        if terminated or truncated:
            _put(info, "cri_mean", self._sum / max(self._n, 1))
        return obs, reward, terminated, truncated, info
