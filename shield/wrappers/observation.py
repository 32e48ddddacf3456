"""``CRIObservation``: the sector risks, CRI_final and the dominant direction in the observation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shield.cri.assess import Assessment
from shield.cri.enums import StrEnum
from shield.filter.contracts import SceneProvider
from shield.wrappers.base import (
    ConfigLike,
    CRIParamsLike,
    _CRIWrapper,
)


class Direction(StrEnum):
    """How :class:`CRIObservation` encodes the dominant direction."""

    COSSIN = "cossin"  #: (cos, sin) of the dominant sector's angle
    ONEHOT = "onehot"  #: a one-hot over the sectors


class CRIObservation(_CRIWrapper):
    """Append the sector risks, CRI_final and the dominant direction to a Box observation.

    The observation is flattened to 1-D float32 and extended by ``n_sectors`` sector risks in
    [0, 1], CRI_final in [0, bound], and the dominant direction as (cos, sin) of its angle
    (``Direction.COSSIN``, ``"cossin"``, (0, 0) when no sector has risk) or as a one-hot over
    the sectors (``Direction.ONEHOT``, ``"onehot"``, all zeros when none). Dict observations are
    not supported.

    Args:
        env: The env (Box observation space).
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters (``CRIParams`` or a mapping of its fields).
        direction: A :class:`Direction` or its value, ``"cossin"`` or ``"onehot"``.
        config: A ``ShieldConfig``, a YAML path or a mapping (its ``cri`` section is used).
    """

    def __init__(
        self,
        env: gym.Env,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        direction: Direction | str = Direction.COSSIN,
        config: ConfigLike = None,
    ) -> None:
        space = env.observation_space
        if not isinstance(space, spaces.Box):
            raise TypeError(
                f"CRIObservation needs a Box observation space, got {type(space).__name__}; "
                "flatten it first (gymnasium.wrappers.FlattenObservation)"
            )
        if direction not in tuple(Direction):
            raise ValueError(f"direction must be 'cossin' or 'onehot', got {direction!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, scene_provider=scene_provider, cri_params=cri_params, direction=direction, config=config
        )
        super().__init__(env, scene_provider, cri_params, config=config)
        self.direction = Direction(direction)
        n = self.cri_state.params.n_sectors
        k = 2 if self.direction is Direction.COSSIN else n
        bound = self.cri_state.params.cri_final_bound
        low = np.concatenate(
            [np.ravel(space.low), np.zeros(n), [0.0], -np.ones(k) if k == 2 else np.zeros(k)]
        )
        high = np.concatenate(
            [np.ravel(space.high), np.full(n, self.cri_state.params.cri_object_bound), [bound], np.ones(k)]
        )
        self._space = spaces.Box(low=low.astype(np.float32), high=high.astype(np.float32), dtype=np.float32)
        self.observation_space = self._space

    def features(self, a: Assessment) -> np.ndarray:
        """The appended features of one assessment."""
        n = self.cri_state.params.n_sectors
        if self.direction is Direction.COSSIN:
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
        return np.clip(out, self._space.low, self._space.high)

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
