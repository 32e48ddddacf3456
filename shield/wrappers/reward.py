"""``CRIReward``: reward shaping from the CRI of the state reached."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

from shield.filter.contracts import SceneProvider
from shield.wrappers.base import (
    ConfigLike,
    CRIParamsLike,
    _CRIWrapper,
    _put,
)
from shield.wrappers.config import RewardForm, RewardParams, resolve_config


class CRIReward(_CRIWrapper):
    """Reward shaping from the CRI of the state reached.

    Forms (``form``, a :class:`~shield.wrappers.config.RewardForm` or its value):

    * ``PENALTY``: r + (-k * CRI(s')).
    * ``POTENTIAL``: r + gamma * Phi(s') - Phi(s), Phi = -k * CRI (Ng et al. 1999; leaves the
      optimal policy unchanged; Phi of a terminal state is taken as 0).
    * ``BONUS`` (recommended for highway-env, whose docs warn that negative rewards teach
      agents to end episodes early): r + k * (1 - min(CRI(s'), 1)), never negative.

    ``k``, ``form`` and ``gamma`` given here override ``reward_params``, which overrides the
    config's ``reward`` section (default :class:`~shield.wrappers.config.RewardParams`: 0.5, bonus, 0.99).

    Args:
        env: The env.
        k: Shaping weight, >= 0.
        form: A ``RewardForm`` (or ``"penalty"``, ``"potential"``, ``"bonus"``).
        gamma: Discount of the potential form, in [0, 1].
        scene_provider: Callable env -> Scene.
        cri_params: CRI parameters (``CRIParams`` or a mapping of its fields).
        config: A ``ShieldConfig``, a YAML path or a mapping (``cri`` and ``reward`` are used).
        reward_params: ``RewardParams`` or a mapping of its fields.
    """

    def __init__(
        self,
        env: gym.Env,
        k: float | None = None,
        form: RewardForm | str | None = None,
        gamma: float | None = None,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        config: ConfigLike = None,
        reward_params: RewardParams | Mapping[str, Any] | None = None,
    ) -> None:
        explicit = {n: v for n, v in (("k", k), ("form", form), ("gamma", gamma)) if v is not None}
        reward = resolve_config(resolve_config(config, reward_params=reward_params), reward_params=explicit)
        gym.utils.RecordConstructorArgs.__init__(
            self,
            k=k,
            form=form,
            gamma=gamma,
            scene_provider=scene_provider,
            cri_params=cri_params,
            config=config,
            reward_params=reward_params,
        )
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
        if self.form is RewardForm.PENALTY:
            shaping = -self.k * cri
        elif self.form is RewardForm.BONUS:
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
