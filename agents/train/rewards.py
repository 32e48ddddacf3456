"""Training-time reward terms that are not the CRI's: ``CollisionPenalty``.

The plain policies learn from their env's own reward. Some of highway-env's envs give a crash no
reward term at all (``two-way-v0``'s reward is its speed and lane terms only: a crash costs just
the episode's remaining reward), so a policy with a short discount barely learns to avoid one.
:class:`CollisionPenalty` subtracts a fixed amount on the step that ends in a collision; a
training config sets it as ``collision_penalty`` (0, the default: the env's reward as it is).
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym

from shield.cri.checks import finite_number


class CollisionPenalty(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """r - ``penalty`` on the step in which the ego crashes (``info["crashed"]``), else r.

    Args:
        env: The env (its ``info`` carries ``crashed``, as highway-env's and this project's do).
        penalty: The amount subtracted [reward units], finite and >= 0.

    Raises:
        ValueError: ``penalty`` negative or not finite.
    """

    def __init__(self, env: gym.Env, penalty: float) -> None:
        value = finite_number("CollisionPenalty.penalty", penalty, low=0)
        gym.utils.RecordConstructorArgs.__init__(self, penalty=penalty)
        super().__init__(env)
        self.penalty = value

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env; subtract the penalty where the step crashed."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if info.get("crashed", False):
            reward = float(reward) - self.penalty
        return obs, reward, terminated, truncated, info
