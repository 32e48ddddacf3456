"""Action adapters: describe an env's actions and apply the shield's envelope to its controls.

An adapter (``shield.filter.contracts.ActionAdapter``) has six methods:

* ``spec(env) -> ActionSpec``: the action kind, meta-action names, what each asks for
  (acceleration [m/s^2]) and which are available now (discrete), or where acceleration and
  steering sit and what acceleration the bounds mean (continuous).
* ``lane_change_of(action, spec) -> +1 / -1 / 0``: the side a lane change goes to.
* ``apply(env, action, envelope, spec) -> (action, changed)``: the action to send this step.
* ``frame_key(env)``: the key of the current control tick below the env step (highway-env: the
  simulation frame), or None when one env step is one control tick.
* ``control_dt(env) -> float | None``: the period of one control tick [s], if declared.
* ``attach(env, frame_tick) -> FrameControl | None``: bound the env's controls in every
  simulation frame (highway-env), or None when one env step is one control tick.

The per-frame control path is explained in :mod:`shield.wrappers.shield`.

:class:`GenericActions` serves any gymnasium env from the action space and the declarations
the user gives; :class:`HighwayActions` reads highway-env's action types and bounds the ego's
controller in every simulation frame.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from shield.cri.checks import finite_number, integer_at_least, is_finite_number
from shield.filter.apply import apply_continuous, apply_discrete
from shield.filter.contracts import Action, ActionKind, ActionSpec, Envelope, FrameTick

#: What a meta-action asks for when the adapter is given no ``accelerations`` [m/s^2].
DEFAULT_ACCELERATIONS = {"IDLE": 0.0, "FASTER": 2.0, "SLOWER": -4.0, "LANE_LEFT": 0.0, "LANE_RIGHT": 0.0}


class ActionAdapterError(TypeError):
    """The adapter cannot describe this env's actions."""


def _check_limits(limits: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise ValueError(f"accel_limits must be (negative, positive) in m/s^2, got {limits!r}") from None
    if not (is_finite_number(lo) and is_finite_number(hi) and lo < 0.0 < hi):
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
        lane_index: For Box spaces: position of a lane-change request (None: absent): at or
            above ``lane_threshold`` a lane change toward positive lateral, at or below
            ``-lane_threshold`` toward negative; the shield sets a refused one to 0.
        lane_threshold: The request's threshold in the action's units, > 0.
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
        lane_index: int | None = None,
        lane_threshold: float = 0.5,
    ) -> None:
        self.dt = None if dt is None else finite_number("dt", dt, low=0, low_open=True)
        if names is not None:
            if not isinstance(names, Mapping) or not all(isinstance(v, str) for v in names.values()):
                raise ValueError(f"names must map action indices to names, got {names!r}")
            names = {int(k): str(v) for k, v in names.items()}
        self.names = names
        self.declared = accelerations is not None
        acc = dict(DEFAULT_ACCELERATIONS)
        for k, v in (accelerations or {}).items():
            acc[str(k)] = finite_number(f"accelerations[{k!r}]", v)
        if names is not None and accelerations is not None:
            unknown = sorted(set(accelerations) - set(names.values()))
            if unknown:
                raise ValueError(f"accelerations name actions that are not in names: {unknown}")
        self.accelerations = acc
        indices = (("accel_index", accel_index), ("steer_index", steer_index), ("lane_index", lane_index))
        for name, idx in indices:
            if idx is not None:
                integer_at_least(name, idx, 0)
        if lane_index is not None and lane_index in (accel_index, steer_index):
            raise ValueError(f"lane_index {lane_index} is already the acceleration's or the steering's")
        self.accel_index = accel_index
        self.steer_index = steer_index
        self.lane_index = lane_index
        self.lane_threshold = finite_number("lane_threshold", lane_threshold, low=0, low_open=True)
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
            kind=ActionKind.DISCRETE,
            names=self.names,
            accelerations=accs,
            lane_change_side=self.lane_change_side,
            accel_limits=limits,
        )

    def spec(self, env: Any) -> ActionSpec:
        """Describe ``env.action_space``."""
        space = env.action_space
        if isinstance(space, spaces.Discrete):
            return self._discrete_spec(env, space)
        if isinstance(space, spaces.Box) and space.shape is not None and len(space.shape) == 1:
            size = space.shape[0]
            acc = self.accel_index if self.accel_index is not None and self.accel_index < size else None
            steer = self.steer_index if self.steer_index is not None and self.steer_index < size else None
            lane = self.lane_index
            if lane is not None and lane >= size:
                raise ActionAdapterError(
                    f"{type(env.unwrapped).__name__}: lane_index {lane} is outside the action space {space}"
                )
            for name, i in (("accel_index", acc), ("steer_index", steer), ("lane_index", lane)):
                if i is not None and not (np.isfinite(space.low[i]) and np.isfinite(space.high[i])):
                    raise ActionAdapterError(
                        f"{type(env.unwrapped).__name__}: the action at {name}={i} has infinite bounds "
                        f"[{space.low[i]}, {space.high[i]}]; the shield needs what its bounds mean"
                    )
            if lane is not None and not (
                space.low[lane] <= -self.lane_threshold and space.high[lane] >= self.lane_threshold
            ):
                raise ActionAdapterError(
                    f"{type(env.unwrapped).__name__}: lane_threshold {self.lane_threshold} is outside the "
                    f"bounds [{space.low[lane]}, {space.high[lane]}] of the action at lane_index={lane}"
                )
            return ActionSpec(
                kind=ActionKind.CONTINUOUS,
                accel_index=acc,
                steer_index=steer,
                lane_index=lane,
                lane_threshold=self.lane_threshold,
                low=np.asarray(space.low, dtype=float),
                high=np.asarray(space.high, dtype=float),
                dtype=space.dtype,
                accel_limits=self.accel_limits,
            )
        raise ActionAdapterError(
            f"{type(env.unwrapped).__name__}: the shield supports Discrete and 1-D Box action "
            f"spaces, got {space}"
        )

    def lane_change_of(self, action: Action, spec: ActionSpec) -> int:
        """+1 / -1 for a lane change toward that lateral side, else 0."""
        if spec.kind != ActionKind.DISCRETE:
            return spec.lane_request(action)
        name = (spec.names or {}).get(int(np.asarray(action).reshape(-1)[0]))
        return int(spec.lane_change_side.get(name, 0)) if name is not None else 0

    def apply(self, env: Any, action: Action, envelope: Envelope, spec: ActionSpec) -> tuple[Action, bool]:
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
        if is_finite_number(dt) and dt > 0:
            return float(dt)
        return None

    def attach(self, env: Any, frame_tick: FrameTick):
        """One env step is one control tick: nothing to attach."""
        return None
