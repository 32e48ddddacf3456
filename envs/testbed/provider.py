"""The testbed's scene provider and action adapter, what ``CRIShield`` is given for it."""

from __future__ import annotations

import gymnasium as gym

from envs.generic import GenericActions
from envs.testbed.actions import LANE_CHANGE_SIDE
from envs.testbed.env import TestbedEnv
from shield import Scene


def _testbed(env: gym.Env, who: str) -> TestbedEnv:
    u = env.unwrapped
    if not isinstance(u, TestbedEnv):
        raise TypeError(f"{who} needs a TestbedEnv, got {type(u).__name__}")
    return u


def testbed_scene(env: gym.Env) -> Scene:
    """Scene provider for :class:`~envs.testbed.env.TestbedEnv` (works through wrappers).

    Raises:
        TypeError: If ``env.unwrapped`` is not a ``TestbedEnv``.
    """
    return _testbed(env, "testbed_scene").scene()


def testbed_actions(env: gym.Env) -> GenericActions:
    """The ``envs.generic.GenericActions`` adapter declaring the testbed's actions.

    Continuous: ``GenericActions(accel_index=0, steer_index=None, accel_limits=env.accel_limits)``;
    discrete: ``GenericActions(names=..., accelerations=..., lane_change_side=...)`` with the
    env's meta-action accelerations.

    Raises:
        TypeError: If ``env.unwrapped`` is not a ``TestbedEnv``.
    """
    u = _testbed(env, "testbed_actions")
    if u.names is None:
        return GenericActions(accel_index=0, steer_index=None, accel_limits=u.accel_limits)
    accs = {n: u.meta_accelerations[n] for n in u.names.values()}
    return GenericActions(names=dict(u.names), accelerations=accs, lane_change_side=LANE_CHANGE_SIDE)
