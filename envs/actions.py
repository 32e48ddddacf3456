"""Action adapters: describe an env's actions and apply the shield's envelope to its controls.

An adapter (``shield.contracts.ActionAdapter``) has four methods:

* ``spec(env) -> ActionSpec``: the action kind, meta-action names, what each asks for
  (acceleration [m/s^2]) and which are available now (discrete), or where acceleration and
  steering sit and what acceleration the bounds mean (continuous).
* ``lane_change_of(action, spec) -> +1 / -1 / 0``: the side a lane change goes to.
* ``apply(env, action, envelope, spec) -> (action, changed)``: the action to send this step.
* ``attach(env, frame_tick) -> FrameControl | None``: bound the env's controls in every
  simulation frame (highway-env), or None when one env step is one control tick.

:class:`GenericActions` serves any gymnasium env from the action space and the declarations
the user gives; :class:`HighwayActions` reads highway-env's action types and bounds the ego's
controller in every simulation frame.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from shield.apply import apply_continuous, apply_discrete
from shield.contracts import ActionKind, ActionSpec, Envelope, FrameTick

#: What a meta-action asks for when the adapter is given no ``accelerations`` [m/s^2].
DEFAULT_ACCELERATIONS = {"IDLE": 0.0, "FASTER": 2.0, "SLOWER": -4.0, "LANE_LEFT": 0.0, "LANE_RIGHT": 0.0}


class ActionAdapterError(TypeError):
    """The adapter cannot describe this env's actions."""


def _check_limits(limits: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise ValueError(f"accel_limits must be (negative, positive) in m/s^2, got {limits!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
        raise ValueError(f"accel_limits must be (negative, positive) in m/s^2, got {limits!r}")
    return lo, hi


class GenericActions:
    """Action adapter for any gymnasium env.

    Args:
        names: For Discrete spaces: index -> meta-action name (``IDLE``, ``FASTER``,
            ``SLOWER``, ``LANE_LEFT``, ``LANE_RIGHT``, or any other name); required.
        accelerations: For Discrete spaces: name -> the longitudinal acceleration that action
            asks for [m/s^2]. Names left out use :data:`DEFAULT_ACCELERATIONS` (0 for unknown
            names); without any declaration the adapter warns once.
        accel_index: For Box spaces: position of the acceleration (None: absent).
        steer_index: For Box spaces: position of the steering (None: absent); positive
            steering turns toward positive lateral.
        accel_limits: (most negative, most positive) acceleration [m/s^2]: what the
            acceleration action means at the space's low and high bound (0 at 0, linear on each
            side). For discrete actions the capability is what the declared meta-actions ask
            for (the most negative and most positive of ``accelerations``).
        lane_change_side: Name -> +1 if that lane change moves toward positive lateral, -1 if
            toward negative (default: LANE_RIGHT +1, LANE_LEFT -1, as in highway-env).
        dt: The env's control period (one step) [s], used when the scene provider does not
            stamp ``Scene.time``; None: ``env.unwrapped.dt`` if the env has one, else the
            shield's ``control_dt`` (with a warning).
    """

    def __init__(
        self,
        names: Mapping[int, str] | None = None,
        accelerations: Mapping[str, float] | None = None,
        accel_index: int | None = 0,
        steer_index: int | None = 1,
        accel_limits: tuple[float, float] = (-9.0, 3.0),
        lane_change_side: Mapping[str, int] | None = None,
        dt: float | None = None,
    ) -> None:
        if dt is not None and (isinstance(dt, bool) or not isinstance(dt, int | float) or not dt > 0):
            raise ValueError(f"dt must be a number > 0 in seconds, got {dt!r}")
        self.dt = None if dt is None else float(dt)
        if names is not None:
            if not isinstance(names, Mapping) or not all(isinstance(v, str) for v in names.values()):
                raise ValueError(f"names must map action indices to names, got {names!r}")
            names = {int(k): str(v) for k, v in names.items()}
        self.names = names
        self.declared = accelerations is not None
        acc = dict(DEFAULT_ACCELERATIONS)
        for k, v in (accelerations or {}).items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"accelerations[{k!r}] must be a finite number in m/s^2, got {v!r}")
            acc[str(k)] = float(v)
        if names is not None and accelerations is not None:
            unknown = sorted(set(accelerations) - set(names.values()))
            if unknown:
                raise ValueError(f"accelerations name actions that are not in names: {unknown}")
        self.accelerations = acc
        for name, idx in (("accel_index", accel_index), ("steer_index", steer_index)):
            if idx is not None and (isinstance(idx, bool) or not isinstance(idx, int) or idx < 0):
                raise ValueError(f"{name} must be a non-negative int or None, got {idx!r}")
        self.accel_index = accel_index
        self.steer_index = steer_index
        self.accel_limits = _check_limits(accel_limits)
        self.lane_change_side = dict(lane_change_side or {"LANE_LEFT": -1, "LANE_RIGHT": +1})
        self._warned = False

    def _discrete_spec(self, env: Any, space: spaces.Discrete) -> ActionSpec:
        if self.names is None:
            raise ActionAdapterError(
                f"{type(env.unwrapped).__name__}: a Discrete action space needs meta-action "
                "names; pass GenericActions(names={0: 'IDLE', ...})"
            )
        if set(self.names) != set(range(int(space.start), int(space.start) + int(space.n))):
            raise ActionAdapterError(f"names {self.names} do not cover the space {space}")
        if not self.declared and not self._warned:
            warnings.warn(
                "GenericActions: no accelerations declared for the meta-actions; assuming "
                f"{ {n: self.accelerations.get(n, 0.0) for n in self.names.values()} } m/s^2",
                stacklevel=3,
            )
            self._warned = True
        accs = {n: self.accelerations.get(n, 0.0) for n in self.names.values()}
        # what the meta-actions can do is the ego's capability here (SLOWER's -4 m/s^2, say)
        limits = (min(min(accs.values()), -0.1), max(max(accs.values()), 0.1))
        return ActionSpec(
            kind=ActionKind.DISCRETE, names=self.names, accelerations=accs,
            lane_change_side=self.lane_change_side, accel_limits=limits,
        )  # fmt: skip

    def spec(self, env: Any) -> ActionSpec:
        """Describe ``env.action_space``."""
        space = env.action_space
        if isinstance(space, spaces.Discrete):
            return self._discrete_spec(env, space)
        if isinstance(space, spaces.Box) and space.shape is not None and len(space.shape) == 1:
            size = space.shape[0]
            acc = self.accel_index if self.accel_index is not None and self.accel_index < size else None
            steer = self.steer_index if self.steer_index is not None and self.steer_index < size else None
            for name, i in (("accel_index", acc), ("steer_index", steer)):
                if i is not None and not (np.isfinite(space.low[i]) and np.isfinite(space.high[i])):
                    raise ActionAdapterError(
                        f"{type(env.unwrapped).__name__}: the action at {name}={i} has infinite bounds "
                        f"[{space.low[i]}, {space.high[i]}]; the shield needs what its bounds mean"
                    )
            return ActionSpec(
                kind=ActionKind.CONTINUOUS, accel_index=acc, steer_index=steer,
                low=np.asarray(space.low, dtype=float), high=np.asarray(space.high, dtype=float),
                dtype=space.dtype, accel_limits=self.accel_limits,
            )  # fmt: skip
        raise ActionAdapterError(
            f"{type(env.unwrapped).__name__}: the shield supports Discrete and 1-D Box action "
            f"spaces, got {space}"
        )

    def lane_change_of(self, action: Any, spec: ActionSpec) -> int:
        """+1 / -1 for a lane change toward that lateral side, else 0."""
        if spec.kind != ActionKind.DISCRETE:
            return 0
        name = (spec.names or {}).get(int(np.asarray(action).reshape(-1)[0]))
        return int(spec.lane_change_side.get(name, 0)) if name is not None else 0

    def apply(self, env: Any, action: Any, envelope: Envelope, spec: ActionSpec) -> tuple[Any, bool]:
        """The action to send this step and whether the shield changed it."""
        if spec.kind == ActionKind.DISCRETE:
            return apply_discrete(int(np.asarray(action).reshape(-1)[0]), envelope, spec)
        return apply_continuous(action, envelope, spec)

    def frame_key(self, env: Any) -> Any:
        """No simulation frames below the env step."""
        return None

    def control_dt(self, env: Any) -> float | None:
        """The env's control period [s]: the declared ``dt``, else ``env.unwrapped.dt``, else None."""
        if self.dt is not None:
            return self.dt
        dt = getattr(env.unwrapped, "dt", None)
        if isinstance(dt, int | float) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0:
            return float(dt)
        return None

    def attach(self, env: Any, frame_tick: FrameTick):
        """One env step is one control tick: nothing to attach."""
        return None


class _EgoFrameHook:
    """Bounds the ego's acceleration in every highway-env simulation frame (picklable).

    Installed as the ego vehicle's ``act``: it runs the vehicle's own ``act`` (highway-env's
    controllers recompute steering and acceleration every frame; a continuous-action vehicle
    repeats the last command, kept here so that a bound never sticks), asks the shield for the
    frame's envelope and clips ``vehicle.action["acceleration"]`` into it, changing by at most the
    envelope's ``jerk_limit`` per second from the last frame (highway-env's speed controller is an
    unclipped P-law whose output jumps; no limit in an emergency). A lane change under way toward
    a side the frame's envelope refuses is sent back to the lane the ego is in.
    """

    def __init__(self, vehicle: Any, frame_tick: FrameTick, frame_dt: float = 1.0 / 15.0) -> None:
        self.vehicle = vehicle
        self.frame_tick = frame_tick
        self.frame_dt = float(frame_dt)
        self.frames_bounded = 0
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
            step = env.jerk_limit * self.frame_dt
            new = min(max(new, self._base - step), self._base + step)
        if new < 0.0 and new < acc:  # braking the shield asks for stops at standstill, never reverses
            stop = -max(float(v.speed), 0.0) / self.frame_dt  # stops the car within this frame
            new = max(new, min(stop, acc))
        self.last = new
        if new != acc:
            v.action["acceleration"] = new
            if abs(new - acc) > 0.1:
                self.frames_bounded += 1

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
        if self.vehicle.__dict__.get("act") is self:
            del self.vehicle.act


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
                kind=ActionKind.DISCRETE, names=dict(actions), available=available,
                accelerations={n: 0.0 for n in actions.values()}, lane_change_side=self.lane_change_side,
                accel_limits=self.accel_limits,
            )  # fmt: skip
        if hasattr(at, "acceleration_range"):  # ContinuousAction
            lon, lat = bool(getattr(at, "longitudinal", True)), bool(getattr(at, "lateral", True))
            space = env.action_space
            lo, hi = (float(x) for x in at.acceleration_range)
            return ActionSpec(
                kind=ActionKind.CONTINUOUS, accel_index=0 if lon else None,
                steer_index=(1 if lon else 0) if lat else None, low=np.asarray(space.low, dtype=float),
                high=np.asarray(space.high, dtype=float), dtype=space.dtype, accel_limits=(lo, hi),
            )  # fmt: skip
        raise ActionAdapterError(f"unsupported highway-env action type {type(at).__name__}")

    def apply(self, env: Any, action: Any, envelope: Envelope, spec: ActionSpec) -> tuple[Any, bool]:
        """Discrete: refuse lane changes the envelope refuses; continuous: clip."""
        if spec.kind == ActionKind.CONTINUOUS:
            return apply_continuous(action, envelope, spec)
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
        ego.act = hook
        return hook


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
