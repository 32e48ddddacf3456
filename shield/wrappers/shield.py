"""``CRIShield``: the control-rate CRI shield (an envelope every control tick, applied by an adapter).

The per-frame control path (the one place it is explained)
----------------------------------------------------------
A *control tick* is one scene, one assessment and one envelope. For most envs one env step is
one tick; highway-env runs several simulation frames per env step and the shield bounds the
ego's controller in each, so there every frame is a tick. The calls always go one way, from the
outside in, and every object is owned by one wrapper:

1. At construction the shield registers with the stack's shared
   :class:`~shield.wrappers.state.CRIState` (:meth:`CRIState.attach_shield`): its track memory
   and its adapter's :meth:`~shield.filter.contracts.ActionAdapter.frame_key`. From then on the
   state tells a new tick itself (a new key: read and assess anew); nothing writes into it.
2. At reset the shield asks its adapter to :meth:`~shield.filter.contracts.ActionAdapter.attach`
   a per-frame control, handing it :meth:`CRIShield._frame_tick` (lane sides -> envelope). The
   highway-env adapter installs it as the ego's ``act`` (``envs.highway.patches``); adapters of
   envs without frames return None.
3. At ``step`` the shield decides the step's first tick (:meth:`CRIShield._envelope` with the
   lane change the action asks for), the adapter applies the envelope to the policy's action,
   and the env steps.
4. Inside the env step, every simulation frame runs the ego's ``act``: the vehicle's own
   controller, then ``_frame_tick``, which asks the state for the frame's scene and assessment
   (the provider and the assessment run once per frame key) and the decider for the frame's
   envelope (once per tick time), and clips the controller's acceleration into it. The frame
   control counts the frames it bounded (:attr:`~shield.filter.contracts.FrameControl.frames_bounded`).
5. After the step the owner wrapper invalidates the state, and the shield reports the step in
   ``info``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shield.cri.assess import Assessment
from shield.filter.apply import decision_intervention, is_finite_action
from shield.filter.contracts import (
    ActionAdapter,
    ActionSpec,
    Decider,
    Envelope,
    FrameControl,
    InterventionKind,
    RuleCode,
    SceneProvider,
    Tick,
)
from shield.filter.deciders import CRIDecider
from shield.filter.params import ShieldParams, TrackParams
from shield.filter.tracks import TrackMemory
from shield.wrappers.base import (
    ConfigLike,
    CRIParamsLike,
    _CRIWrapper,
    _default_actions,
    _put,
)
from shield.wrappers.episode import EpisodeStats


class CRIShield(_CRIWrapper):
    """The control-rate CRI shield: an action envelope every control tick, applied by an adapter.

    Every control tick (one env step for most envs; every simulation frame in highway-env, whose
    adapter bounds the ego's controller frame by frame) the decider turns the tick's scene and
    assessment into an :class:`~shield.filter.contracts.Envelope` (acceleration bounds, steering bound,
    allowed lane changes, a rule code and a reason); the adapter applies it to the policy's
    action. The shield installs object permanence (a track memory) in the stack's shared state.

    Args:
        env: The env (Discrete or 1-D Box actions).
        shield_params: Thresholds and rules (``ShieldParams`` or a mapping of its fields).
        scene_provider: Callable env -> Scene (default: highway-env's).
        cri_params: CRI parameters (``CRIParams`` or a mapping).
        action_adapter: Describes the actions and applies envelopes (default: the highway-env
            adapter ``envs.highway.actions.HighwayActions``; ``envs.generic.GenericActions`` for other
            envs).
        decider: The decider (default: ``shield.filter.deciders.CRIDecider``); anything with ``reset()``
            and ``decide(tick) -> Envelope``: ``shield.filter.deciders.FloorDecider``,
            ``shield.filter.rule_shield.RuleShield``.
        config: A ``ShieldConfig``, a YAML path or a mapping (sections ``cri``, ``shield``).
    """

    def __init__(
        self,
        env: gym.Env,
        shield_params: ShieldParams | Mapping[str, Any] | None = None,
        scene_provider: SceneProvider | None = None,
        cri_params: CRIParamsLike = None,
        action_adapter: ActionAdapter | None = None,
        decider: Decider | None = None,
        config: ConfigLike = None,
    ) -> None:
        if not isinstance(env.action_space, spaces.Discrete | spaces.Box):
            raise TypeError(f"CRIShield supports Discrete and Box actions, got {env.action_space}")
        if decider is not None and not isinstance(decider, Decider):
            raise TypeError(f"decider must have reset() and decide(tick), got {type(decider).__name__}")
        if action_adapter is not None and not isinstance(action_adapter, ActionAdapter):
            raise TypeError(
                "action_adapter must have every method of shield.filter.contracts.ActionAdapter "
                f"(spec, lane_change_of, apply, frame_key, control_dt, attach), got "
                f"{type(action_adapter).__name__}"
            )
        gym.utils.RecordConstructorArgs.__init__(
            self,
            shield_params=shield_params,
            scene_provider=scene_provider,
            cri_params=cri_params,
            action_adapter=action_adapter,
            decider=decider,
            config=config,
        )
        super().__init__(env, scene_provider, cri_params, config=config, shield_params=shield_params)
        sp = self.config.shield
        self.actions: ActionAdapter = action_adapter or _default_actions()
        self.decider: Decider = decider or CRIDecider(sp, self.cri_state.params.n_sectors)
        self.tracker = TrackMemory(
            TrackParams(
                horizon=sp.track_horizon,
                window=sp.track_window,
                fallback_dt=sp.control_dt,
                coast_accel=sp.track_coast_accel,
                noise_k=sp.track_noise_k,
                smooth_coast=sp.track_smooth_coast,
                smooth_seen=sp.track_smooth_seen,
                coast_brake=sp.track_coast_brake,
                lead_angle=sp.crossing_angle,
                coast_others=sp.track_coast_others,
            )
        )
        self.cri_state.attach_shield(self.tracker, self.actions.frame_key)  # step 1 (module docstring)
        self._control: FrameControl | None = None
        self._spec: ActionSpec | None = None
        self._last: tuple[float | None, Envelope] | None = None  # (tick time, its envelope)
        self._last_time: float | None = None
        self._control_dt: float | None = None
        self._step_codes: set[RuleCode] = set()
        self._step_a_high = float("inf")
        self._stats = EpisodeStats()

    def _envelope(self, lane_change: int = 0, lane_sides: tuple[int, ...] = (1, -1)) -> Envelope:
        """The current tick's envelope (decided once per tick)."""
        scene, a = self.cri_state.get(self.env)
        if scene.time is None:
            self._control_period()  # warns once if nothing declares the period
        t = self.cri_state.time  # the scene's time, or the track memory's clock
        if self._last is not None and t is not None and t == self._last[0]:
            return self._last[1]
        if t is not None and self._last_time is not None and t > self._last_time:
            dt = t - self._last_time
        else:  # the first tick of an episode: no period yet, and none needed
            dt = self._control_dt or self.config.shield.control_dt
        self._last_time = t
        accel = self.cri_state.object_accel()
        if self._spec is None:
            raise RuntimeError("CRIShield: no action spec before reset")
        yaw, vstd = self.cri_state.object_yaw_rate(), self.cri_state.object_velocity_std()
        tick = Tick(
            scene, a, self._spec, dt, lane_change, self.cri_state.params, accel, lane_sides, yaw, vstd
        )
        env = self.decider.decide(tick)
        self._last = (t, env)
        self._step_codes.update(env.codes)
        self._step_a_high = min(self._step_a_high, env.a_high)
        return env

    def _frame_tick(self, lane_sides: tuple[int, ...] = ()) -> Envelope:
        """One simulation frame's envelope (step 4 of the module docstring)."""
        return self._envelope(0, lane_sides)

    def reset(self, **kwargs):
        """Reset the env, the decider, the track memory; attach the per-frame control."""
        if self._control is not None:
            self._control.detach()
        out = self._inner_reset(**kwargs)
        self.cri_state.reset()
        self.decider.reset()
        self._last, self._last_time = None, None
        self._stats = EpisodeStats()
        self._spec = self.actions.spec(self.env)
        self._control = self.actions.attach(self.env, self._frame_tick)  # step 2 (module docstring)
        # the track memory's clock for scenes without time: the declared period (or control_dt)
        declared = self.actions.control_dt(self.env)
        fallback = float(declared) if declared is not None else self.config.shield.control_dt
        self.tracker.params = replace(self.tracker.params, fallback_dt=fallback)
        scene, _ = self.cri_state.get(self.env)  # the first tick (shared with the other wrappers)
        if scene.time is None:
            self._control_period()  # warns once if nothing declares the period
        return out

    def _control_period(self) -> float:
        """The control period [s] when scenes carry no time; warns once when nothing declares it."""
        if self._control_dt is None:
            dt = self.actions.control_dt(self.env)
            if dt is None:
                dt = self.config.shield.control_dt
                warnings.warn(
                    f"CRIShield: the scenes carry no time and the env declares no dt; assuming "
                    f"{dt} s per step (pass GenericActions(dt=...) or stamp Scene.time)",
                    stacklevel=3,
                )
            self._control_dt = float(dt)
        return self._control_dt

    def _check_action(self, action: Any) -> None:
        if isinstance(self.action_space, spaces.Discrete):
            a = np.asarray(action)
            if a.size != 1 or not self.action_space.contains(np.int64(a.reshape(-1)[0])):
                raise ValueError(f"action {action!r} is outside the action space {self.action_space}")
        elif not is_finite_action(action) or np.size(action) != int(np.prod(self.action_space.shape or ())):
            raise ValueError(f"action {action!r} does not fit the action space {self.action_space}")

    def step(self, action):
        """Decide this tick's envelope, apply it, step (per-frame control inside), report."""
        self._check_action(action)
        if self._spec is None:
            raise RuntimeError("CRIShield.step called before reset")
        self._spec = self.actions.spec(self.env)  # step 3 (module docstring)
        lane = self.actions.lane_change_of(action, self._spec)
        _, a = self.cri_state.get(self.env)
        self._step_codes, self._step_a_high = set(), float("inf")
        env = self._envelope(lane)
        applied, changed = self.actions.apply(self.env, action, env, self._spec)
        applied = self._like(action, applied)
        refused = lane != 0 and self.actions.lane_change_of(applied, self._spec) != lane
        kind = decision_intervention(action, applied, env, self._spec, refused) if changed else None
        before, before_safety = self._frames_bounded()
        obs, reward, terminated, truncated, info = self._inner_step(applied)  # step 4 inside
        after, after_safety = self._frames_bounded()
        bounded = after - before
        intervened = bool(changed or bounded > 0)
        safety = kind is InterventionKind.SAFETY or after_safety > before_safety
        info = dict(info)
        self._report(info, a, env, intervened, bounded)
        _put(info, "shield_intervention", str(self._kind(intervened, safety)))
        _put(info, "action_original", action)
        _put(info, "action_applied", applied)
        self._write_safety_info(info, terminated or truncated)
        self._stats.add(float(a.cri), intervened, str(env.mode), safety=intervened and safety)
        if terminated or truncated:
            for k, v in self._stats.summary().items():
                _put(info, k, v)
        return obs, reward, terminated, truncated, info

    def _like(self, action: Any, applied: Any) -> Any:
        """A discrete ``applied`` action with the type of the policy's ``action``."""
        if not isinstance(self.action_space, spaces.Discrete):
            return applied
        if isinstance(action, bool):  # a bool is an int to gymnasium; keep the index, not its truth
            return int(applied)
        return type(action)(applied) if isinstance(action, int | np.integer) else np.int64(applied)

    def _report(self, info: dict, a: Assessment, env: Envelope, intervened: bool, bounded: int) -> None:
        """The decision tick's CRI and envelope, and the step's ticks, into ``info``."""
        _put(info, "cri", float(a.cri))
        _put(info, "cri_sectors", np.array(a.sectors, dtype=float))
        _put(info, "cri_dominant_sector", int(a.dominant_sector))
        _put(info, "cri_mode", str(env.mode))
        _put(info, "shield_intervened", intervened)
        _put(info, "shield_code", str(env.code))
        _put(info, "shield_reason", env.reason)
        _put(info, "shield_a_low", float(env.a_low))
        _put(info, "shield_a_high", float(env.a_high))
        _put(info, "shield_frames_bounded", int(bounded))
        _put(info, "shield_codes_step", sorted(str(c) for c in self._step_codes))
        _put(info, "shield_a_high_min", float(self._step_a_high))

    @staticmethod
    def _kind(intervened: bool, safety: bool) -> InterventionKind:
        if not intervened:
            return InterventionKind.NONE
        return InterventionKind.SAFETY if safety else InterventionKind.COMFORT

    @property
    def frame_control(self) -> FrameControl | None:
        """The per-frame control the action adapter attached at the last reset (None: none)."""
        return self._control

    def _frames_bounded(self) -> tuple[int, int]:
        """Frames the per-frame control has bounded so far, and those for safety (0 without one)."""
        if self._control is None:
            return 0, 0
        return self._control.frames_bounded, self._control.frames_bounded_safety

    def close(self):
        """Detach the per-frame control and close the env."""
        if self._control is not None:
            self._control.detach()
            self._control = None
        return super().close()
