"""Action adapters: what the shield must know about an env's actions, and braking authority.

An action adapter has two methods:

* ``context(env) -> shield.modes.ActionContext``: the action kind, meta-action names and which
  are available now (discrete), or where acceleration and steering sit (continuous).
* ``brake(env, target_speed) -> restore``: give the ego a braking target below the policy's
  own speed range for the coming step; returns a callable that restores the env afterwards,
  or None when the env grants no such authority.

:class:`HighwayActions` reads highway-env's action types; :class:`GenericActions` serves other
gymnasium envs from the action space alone (meta-action names must then be given).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from shield.modes import ActionContext


class ActionAdapterError(TypeError):
    """The adapter cannot describe this env's actions."""


class GenericActions:
    """Action adapter for any gymnasium env.

    Args:
        names: For Discrete spaces: index -> meta-action name (``IDLE``, ``FASTER``,
            ``SLOWER``, ``LANE_LEFT``, ``LANE_RIGHT``); required for gating.
        accel_index: For Box spaces: position of the acceleration (None: absent).
        steer_index: For Box spaces: position of the steering (None: absent).
        lane_change_side: Name -> +1 if that lane change moves toward positive lateral.
    """

    def __init__(
        self,
        names: Mapping[int, str] | None = None,
        accel_index: int | None = 0,
        steer_index: int | None = 1,
        lane_change_side: Mapping[str, int] | None = None,
    ) -> None:
        self.names = dict(names) if names is not None else None
        self.accel_index = accel_index
        self.steer_index = steer_index
        self.lane_change_side = dict(lane_change_side or {"LANE_LEFT": -1, "LANE_RIGHT": +1})

    def context(self, env: Any) -> ActionContext:
        """Describe ``env.action_space``."""
        space = env.action_space
        if isinstance(space, spaces.Discrete):
            if self.names is None:
                raise ActionAdapterError(
                    f"{type(env.unwrapped).__name__}: a Discrete action space needs meta-action "
                    "names; pass GenericActions(names={0: 'IDLE', ...})"
                )
            if set(self.names) != set(range(int(space.start), int(space.start) + int(space.n))):
                raise ActionAdapterError(f"names {self.names} do not cover the space {space}")
            return ActionContext(kind="discrete", names=self.names, lane_change_side=self.lane_change_side)
        if isinstance(space, spaces.Box) and space.shape is not None and len(space.shape) == 1:
            size = space.shape[0]
            acc = self.accel_index if self.accel_index is not None and self.accel_index < size else None
            steer = self.steer_index if self.steer_index is not None and self.steer_index < size else None
            return ActionContext(
                kind="continuous",
                accel_index=acc,
                steer_index=steer,
                low=np.asarray(space.low, dtype=float),
                high=np.asarray(space.high, dtype=float),
            )
        raise ActionAdapterError(
            f"{type(env.unwrapped).__name__}: the shield supports Discrete and 1-D Box action "
            f"spaces, got {space}"
        )

    def brake(self, env: Any, target_speed: float, ramp: bool = False) -> Callable[[], None] | None:
        """No braking authority for a generic env."""
        return None


class HighwayActions(GenericActions):
    """Action adapter for highway-env: meta-action names from the action type, braking authority.

    Braking authority: for the coming step the ego's ``target_speeds`` become
    ``[target, top speed]``, so the SLOWER the shield issues sets exactly ``target`` as the
    speed to track (the shield also uses it to hold and to ramp the speed back up); afterwards
    the original speeds are restored (the vehicle keeps tracking the target until its next
    FASTER or SLOWER).
    """

    def __init__(self) -> None:
        super().__init__()

    def context(self, env: Any) -> ActionContext:
        """Read the action type of a highway-env env."""
        u = env.unwrapped
        at = getattr(u, "action_type", None)
        if at is None:
            raise ActionAdapterError(f"{type(u).__name__} has no highway-env action_type")
        actions = getattr(at, "actions", None)
        if actions is not None:  # DiscreteMetaAction
            try:
                available = frozenset(int(i) for i in at.get_available_actions())
            except Exception:  # noqa: BLE001 - some action types cannot tell; then all count
                available = None
            speeds = getattr(getattr(u, "vehicle", None), "target_speeds", None)
            return ActionContext(
                kind="discrete",
                names=dict(actions),
                available=available,
                lane_change_side=self.lane_change_side,
                min_speed=float(np.min(speeds)) if speeds is not None else None,
            )
        if hasattr(at, "acceleration_range"):  # ContinuousAction
            lon, lat = bool(getattr(at, "longitudinal", True)), bool(getattr(at, "lateral", True))
            space = env.action_space
            return ActionContext(
                kind="continuous",
                accel_index=0 if lon else None,
                steer_index=(1 if lon else 0) if lat else None,
                low=np.asarray(space.low, dtype=float),
                high=np.asarray(space.high, dtype=float),
            )
        raise ActionAdapterError(f"unsupported highway-env action type {type(at).__name__}")

    def brake(self, env: Any, target_speed: float, ramp: bool = False) -> Callable[[], None] | None:
        """Let the shield's SLOWER track ``target_speed`` for the coming step.

        With ``ramp`` the tracked target moves from the ego's current speed to ``target_speed``
        in equal parts over the step's simulation frames (the road's ``act`` is hooked for the
        step), so the acceleration builds up instead of jumping.
        """
        u = env.unwrapped
        ego = getattr(u, "vehicle", None)
        speeds = getattr(ego, "target_speeds", None)
        if speeds is None or not hasattr(ego, "speed_to_index"):
            return None
        original = np.array(speeds, dtype=float)
        target = max(float(target_speed), 0.0)
        ego.target_speeds = np.array([target, max(float(original.max()), target + 1.0)])
        road = u.road
        hooked = False
        if ramp:
            cfg = getattr(u, "config", {})
            frames = max(int(cfg.get("simulation_frequency", 15) // cfg.get("policy_frequency", 1)), 1)
            start = float(ego.speed)
            road_act = type(road).act.__get__(road)
            count = [0]

            def act() -> None:
                count[0] = min(count[0] + 1, frames)
                ego.target_speed = start + (target - start) * count[0] / frames
                road_act()

            road.act = act
            hooked = True

        def restore() -> None:
            if hooked and "act" in road.__dict__:
                del road.act
            ego.target_speed = target
            ego.target_speeds = original
            ego.speed_index = int(ego.speed_to_index(ego.target_speed))

        return restore


class ExtendedSpeeds:
    """Braking authority without CRI (the study's ablation): the ego's speed grid extended down.

    ``target_speeds`` [20, 25, 30] with step 5 becomes [0, 5, ..., 30], so the policy's own
    SLOWER can take the ego below 20 m/s. Applied at every reset.
    """

    def __init__(self, floor: float = 0.0) -> None:
        self.floor = float(floor)

    def apply(self, env: Any) -> None:
        """Extend the ego's target speeds (highway-env MDPVehicle)."""
        ego = getattr(env.unwrapped, "vehicle", None)
        speeds = getattr(ego, "target_speeds", None)
        if speeds is None or len(speeds) < 2:
            return
        s = np.asarray(speeds, dtype=float)
        step = float(s[1] - s[0])
        if step <= 0 or s[0] <= self.floor:
            return
        low = np.arange(s[0] - step, self.floor - 1e-9, -step)[::-1]
        ego.target_speeds = np.concatenate([low, s])
        ego.speed_index = int(ego.speed_to_index(ego.target_speed))
