"""``CRIInfo``: the CRI reported in ``info`` without acting on it."""

from __future__ import annotations

import gymnasium as gym

from shield.filter.contracts import SceneProvider
from shield.wrappers.base import (
    ConfigLike,
    CRIParamsLike,
    _CRIWrapper,
    _put,
)
from shield.wrappers.episode import EpisodeStats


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
