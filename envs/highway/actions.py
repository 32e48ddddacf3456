"""The highway-env action adapter: bounds the ego's controller in every simulation frame.

Its hook is installed as the ego's ``act`` through ``envs.highway.patches``; the per-frame
control path it takes part in is explained in :mod:`shield.wrappers.shield`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.generic import ActionAdapterError, GenericActions
from envs.highway.patches import install_ego_act, remove_ego_act
from shield.filter.apply import apply_continuous
from shield.filter.contracts import Action, ActionKind, ActionSpec, Envelope, FrameTick, InterventionKind


def bounded_jerk(new: float, base: float, step: float) -> float:
    """``new`` changed by at most ``step`` from the last frame's ``base`` [m/s^2].

    Releasing a brake is never held back (a rise is free up to 0, then bounded from there):
    after an emergency the applied braking would otherwise fade at the mode's jerk bound and
    keep braking for seconds for nothing (from -8 m/s^2 at 3 m/s^3: 2.7 s).
    """
    if new >= base:
        return min(new, max(base, 0.0) + step)
    return max(new, base - step)


class _EgoFrameHook:
    """Bounds the ego's acceleration in every highway-env simulation frame (picklable).

    Installed as the ego vehicle's ``act``: it runs the vehicle's own ``act`` (highway-env's
    controllers recompute steering and acceleration every frame; a continuous-action vehicle
    repeats the last command, kept here so that a bound never sticks), asks the shield for the
    frame's envelope and clips ``vehicle.action["acceleration"]`` into it, changing by at most the
    envelope's ``jerk_limit`` per second from the last frame (highway-env's speed controller is an
    unclipped P-law whose output jumps; no limit in an emergency, none on releasing a brake:
    :func:`bounded_jerk`). A lane change under way toward
    a side the frame's envelope refuses is sent back to the lane the ego is in.
    """

    def __init__(self, vehicle: Any, frame_tick: FrameTick, frame_dt: float = 1.0 / 15.0) -> None:
        self.vehicle = vehicle
        self.frame_tick = frame_tick
        self.frame_dt = float(frame_dt)
        self.frames_bounded = 0
        self.frames_bounded_safety = 0
        self.lane_changes_aborted = 0
        self.last: float | None = None
        self._base: float | None = None
        self._frame_env: Envelope | None = None
        self.command: dict | None = None
        self.controlled = hasattr(vehicle, "speed_control")

    def __call__(self, action: Any = None) -> None:
        v = self.vehicle
        type(v).act(v, action)
        if not self.controlled:
            if action:
                self.command = dict(v.action)
            elif self.command is not None:
                v.action = dict(self.command)
        if getattr(v, "crashed", False):
            return
        side = self._lane_change_side()
        env = self.frame_tick((side,) if side else ())
        self._abort_lane_change(env, side)
        acc = float(v.action["acceleration"])
        new = env.clip(acc)
        if env is not self._frame_env:  # a new frame (the hook may run twice in one frame)
            self._frame_env, self._base = env, self.last
        if env.jerk_limit is not None and self._base is not None:  # the mode's comfort: bounded jerk
            new = bounded_jerk(new, self._base, env.jerk_limit * self.frame_dt)
        if new < 0.0 and new < acc:  # braking the shield asks for stops at standstill, never reverses
            stop = -max(float(v.speed), 0.0) / self.frame_dt  # stops the car within this frame
            new = max(new, min(stop, acc))
        self.last = new
        if new != acc:
            v.action["acceleration"] = new
            if abs(new - acc) > 0.1:
                self.frames_bounded += 1
                if env.cause(new < acc, new > acc, False) is InterventionKind.SAFETY:
                    self.frames_bounded_safety += 1

    def _lane_change_side(self) -> int:
        """+1 / -1 while a lane change toward that side is under way (lane ids grow toward +y)."""
        v = self.vehicle
        target, here = getattr(v, "target_lane_index", None), getattr(v, "lane_index", None)
        if target is None or here is None or target == here or target[:2] != here[:2]:
            return 0
        return 1 if target[2] > here[2] else -1

    def _abort_lane_change(self, env: Envelope, side: int) -> None:
        """A lane change under way toward a side the envelope now refuses goes back to its lane.

        highway-env's lane ids grow toward +y (LANE_RIGHT, the positive lateral side). The
        steering of this frame was computed already; the return starts from the next frame.
        """
        if side and not env.lane_change_allowed(side):
            self.vehicle.target_lane_index = self.vehicle.lane_index
            self.lane_changes_aborted += 1

    def detach(self) -> None:
        """Give the vehicle its own ``act`` back."""
        remove_ego_act(self.vehicle, self)


class HighwayActions(GenericActions):
    """Action adapter for highway-env: bounds the ego's controller in every simulation frame.

    Discrete meta-actions: the policy still picks them at its own rate; a lane change the
    envelope refuses becomes IDLE; speed changes pass (the ego's controller is bounded frame by
    frame, so there is no speed-grid trick, nothing to restore, and the ego never freezes).
    Continuous actions: clipped into the envelope at the decision, and the repeated command
    bounded again in every frame.

    Args:
        accel_limits: The ego's braking and acceleration capability [m/s^2] for meta-actions
            (highway-env's speed controller itself is unbounded). Continuous actions use the
            action type's ``acceleration_range``.
    """

    def __init__(self, accel_limits: tuple[float, float] = (-8.0, 5.0)) -> None:
        super().__init__(accel_limits=accel_limits)

    def spec(self, env: Any) -> ActionSpec:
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
            return ActionSpec(
                kind=ActionKind.DISCRETE,
                names=dict(actions),
                available=available,
                accelerations={n: 0.0 for n in actions.values()},
                lane_change_side=self.lane_change_side,
                accel_limits=self.accel_limits,
            )
        if hasattr(at, "acceleration_range"):  # ContinuousAction
            lon, lat = bool(getattr(at, "longitudinal", True)), bool(getattr(at, "lateral", True))
            space = env.action_space
            lo, hi = (float(x) for x in at.acceleration_range)
            return ActionSpec(
                kind=ActionKind.CONTINUOUS,
                accel_index=0 if lon else None,
                steer_index=(1 if lon else 0) if lat else None,
                low=np.asarray(space.low, dtype=float),
                high=np.asarray(space.high, dtype=float),
                dtype=space.dtype,
                accel_limits=(lo, hi),
            )
        raise ActionAdapterError(f"unsupported highway-env action type {type(at).__name__}")

    def apply(self, env: Any, action: Action, envelope: Envelope, spec: ActionSpec) -> tuple[Action, bool]:
        """Discrete: refuse lane changes the envelope refuses; continuous: clip."""
        if spec.kind == ActionKind.CONTINUOUS:
            return apply_continuous(action, envelope, spec)
        if spec.names is None:
            raise ActionAdapterError("a discrete ActionSpec needs its meta-action names")
        a = spec.effective(int(np.asarray(action).reshape(-1)[0]))
        side = spec.lane_change_side.get(spec.names[a])
        idle = spec.index_of("IDLE")
        if side is not None and not envelope.lane_change_allowed(side) and idle is not None:
            return idle, True
        return a, False

    def frame_key(self, env: Any) -> Any:
        """The simulation frame counter (``env.unwrapped.steps``)."""
        return getattr(env.unwrapped, "steps", None)

    def control_dt(self, env: Any) -> float | None:
        """One simulation frame [s] (highway-env's scenes are stamped with the frame time too)."""
        cfg = getattr(env.unwrapped, "config", {}) or {}
        hz = cfg.get("simulation_frequency") if isinstance(cfg, dict) else None
        return 1.0 / float(hz) if hz else None

    def attach(self, env: Any, frame_tick: FrameTick) -> _EgoFrameHook | None:
        """Install the per-frame hook on the ego vehicle (after every reset: a new vehicle)."""
        ego = getattr(env.unwrapped, "vehicle", None)
        if ego is None or not hasattr(ego, "action"):
            return None
        hook = _EgoFrameHook(ego, frame_tick, self.control_dt(env) or 1.0 / 15.0)
        install_ego_act(ego, hook)
        return hook
