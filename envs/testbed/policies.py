"""Scripted drivers for the testbed; neither ever brakes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from shield.cri.enums import StrEnum

Policy = Callable[[np.ndarray], Any]


class PolicyKind(StrEnum):
    """Scripted drivers; neither ever brakes."""

    NEVER_BRAKE = "never_brake"  # full throttle / always FASTER
    CRUISE = "cruise"  # holds the scenario's initial speed, speeds up back to it, never brakes


def make_policy(kind: PolicyKind | str, env: gym.Env, v_set: float | None = None) -> Policy:
    """A scripted driver for ``env``'s action set; reads the ego speed from ``obs[0]``.

    * ``never_brake``: full throttle (``[1.0]``) or FASTER at every step.
    * ``cruise``: holds ``v_set`` [m/s] (default: the scenario's initial speed): throttle (or
      FASTER) when slower, never brakes; continuous u = clip((v_set - v) / (a_max * dt), 0, 1),
      discrete FASTER when v < v_set - a_FASTER * dt / 2, else IDLE.

    Args:
        kind: Which driver.
        env: A ``TestbedEnv`` (or a wrapper of one).
        v_set: Cruise speed [m/s] (None: the scenario's initial speed).

    Returns:
        A callable observation -> action.
    """
    from envs.testbed.env import TestbedEnv  # env.py imports the cases, which import this module

    u = env.unwrapped
    if not isinstance(u, TestbedEnv):
        raise TypeError(f"make_policy needs a TestbedEnv, got {type(u).__name__}")
    kind = PolicyKind(kind)
    v_set = float(u.scenario.ego_speed if v_set is None else v_set)
    if u.names is None:
        hi = u.accel_limits[1]
        if kind is PolicyKind.NEVER_BRAKE:
            return lambda obs: np.ones(1, np.float32)
        return lambda obs: np.array([np.clip((v_set - float(obs[0])) / (hi * u.dt), 0.0, 1.0)], np.float32)
    index = {n: i for i, n in u.names.items()}
    faster, idle = index["FASTER"], index["IDLE"]
    if kind is PolicyKind.NEVER_BRAKE:
        return lambda obs: faster
    step = u.meta_accelerations["FASTER"] * u.dt / 2
    return lambda obs: faster if float(obs[0]) < v_set - step else idle
