"""Deciders: one control tick -> one :class:`~shield.filter.contracts.Envelope`.

* :class:`CRIDecider` -- the CRI shield: the paper's modes (from the sector risks, with memory)
  set the comfort envelope and gate lane changes; the kinematic floor and the crossing rule keep
  the ego out of what is in its path, in every mode.
* :class:`FloorDecider` -- the kinematic floor alone (the study's ablation): the same safety
  rules and a fixed comfort envelope, no CRI.
* :class:`PaperModesDecider` -- the paper's mechanism alone: the three modes adapting throttle,
  brake (the mode's comfortable following) and steering, and the CRI's lane gate by side
  risk, with no kinematic floor, no crossing rule, no sight rule and no kinematic lane gate;
  its caps apply on risk alone, as in the paper (``caps_need_conflict`` off).

Every tick a decider predicts the objects (:func:`shield.filter.prediction.predict`), keeps
the plausible hypotheses and tests them against the ego's path
(:func:`shield.filter.kinematics.kinematics`). All apply rules of :mod:`shield.filter.rules`
in order and then the jerk bound. They keep per-episode memory (the mode memory, the speed
at mode entry, the ego's heading for its path curvature, the previous bound); call
:meth:`reset` at every episode start.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np

from shield.filter.contracts import CRI_MODES, Decider, Envelope, Mode, ShieldKind, Tick
from shield.filter.kinematics import kinematics, squeeze_past
from shield.filter.modes import Directions, ModeSelector
from shield.filter.params import ShieldParams
from shield.filter.prediction import predict
from shield.filter.rules import (
    ComfortRule,
    CRILaneRule,
    CrossingMemory,
    CrossingRule,
    EnvelopeBuilder,
    HeadwayRule,
    KinematicFloor,
    LaneGapRule,
    RateLimit,
    Rule,
    RuleContext,
    SightRule,
    SpeedCapRule,
    SqueezeRule,
    SteerRule,
)

__all__ = ["CRIDecider", "FloorDecider", "PaperModesDecider", "make_decider"]

_CAUTION = {Mode.AGGRESSIVE: 0, Mode.NEUTRAL: 1, Mode.CONSERVATIVE: 2, Mode.FIXED: 0}


class _RuleDecider:
    """Shared pipeline: mode -> kinematics -> rules in order -> jerk bound."""

    rules: tuple[Rule, ...] = ()
    #: Whether stopped objects beside the path are passed (``squeeze_past``, :class:`SqueezeRule`).
    squeezes: bool = True

    def __init__(self, params: ShieldParams | None = None, n_sectors: int = 8) -> None:
        if params is not None and not isinstance(params, ShieldParams):
            raise TypeError(f"params must be ShieldParams, got {type(params).__name__}")
        self.params = params or ShieldParams()
        self.n_sectors = int(n_sectors)
        self.dirs = Directions.for_sectors(self.n_sectors, self.params.front_angle)
        self.rate = RateLimit(self.params)
        self._heading: float | None = None
        self._v_entry: float | None = None
        self._mode = Mode.AGGRESSIVE
        self._speeds: deque[tuple[float, float]] = deque()
        self._clock = 0.0
        self._crossing = CrossingMemory()

    def reset(self) -> None:
        """Start a new episode."""
        self._crossing.reset()
        self.rate.reset()
        self._heading = None
        self._v_entry = None
        self._mode = Mode.AGGRESSIVE
        self._speeds.clear()
        self._clock = 0.0

    def _select(self, tick: Tick) -> tuple[Mode, Mode]:
        """The tick's mode, and the mode whose comfort values apply."""
        raise NotImplementedError

    def _curvature(self, tick: Tick) -> float:
        """The ego's path curvature [1/m] from its heading change since the last tick."""
        e = tick.scene.ego
        prev, self._heading = self._heading, float(e.heading)
        if prev is None or tick.dt <= 0 or e.speed < 1.0:
            return 0.0
        dh = math.remainder(e.heading - prev, 2.0 * math.pi)
        return min(max(dh / (e.speed * tick.dt), -0.2), 0.2)

    def _entry_speed(self, mode: Mode, v: float, t: float) -> float | None:
        """The speed cap's reference [m/s].

        The speed when the cautious mode began, or the highest of the last ``speed_cap_memory``
        seconds if higher (a mode entered while slowed down, after a yield, does not hold the
        ego slow).
        """
        self._speeds.append((t, v))
        while self._speeds and t - self._speeds[0][0] > self.params.speed_cap_memory:
            self._speeds.popleft()
        if _CAUTION[mode] > _CAUTION[self._mode] or (self._v_entry is None and _CAUTION[mode] > 0):
            self._v_entry = v
        elif _CAUTION[mode] == 0:
            self._v_entry = None
        self._mode = mode
        if self._v_entry is None:
            return None
        return max(self._v_entry, max(s for _, s in self._speeds))

    def decide(self, tick: Tick) -> Envelope:
        """The envelope of one tick."""
        mode, comfort = self._select(tick)
        v = max(float(tick.scene.ego.speed), 0.0)
        n = len(tick.scene.objects)
        accel = (
            tick.object_accel
            if tick.object_accel is not None and len(tick.object_accel) == n
            else np.zeros(n)
        )
        hyp = predict(tick.scene, tick.object_yaw_rate, self.params, accel)
        hyp = hyp.select(hyp.plausibility >= self.params.plausibility_min)
        kin = kinematics(tick.scene, hyp, self.params, self._curvature(tick), tick.spec.max_brake)
        if self.squeezes:
            kin = squeeze_past(kin, tick.scene, self.params)
        self._clock = float(tick.scene.time) if tick.scene.time is not None else self._clock + tick.dt
        ref = self._entry_speed(mode, v, self._clock)
        ctx = RuleContext(
            tick, kin, self.params, self.dirs, mode, comfort, accel, ref, self._clock, self._crossing
        )
        b = EnvelopeBuilder(-tick.spec.max_brake, tick.spec.max_accel, mode)
        for rule in self.rules:
            rule.apply(ctx, b)
        jerk, release = self._jerk_bounds(comfort, v)
        return self.rate.apply(b.build(jerk), tick.dt, b.emergency, release)

    def _jerk_bounds(self, comfort: Mode, v: float) -> tuple[float | None, float | None]:
        """The mode's jerk bound [m/s^3] and the upper bound's rate of rise (None: ``jerk_release``).

        Below ``pull_away_speed`` both are at least ``pull_away_jerk`` (a start from a hold).
        """
        p = self.params
        jerk = p.jerk_limit.get(comfort)
        if v >= p.pull_away_speed:
            return jerk, None
        return (None if jerk is None else max(jerk, p.pull_away_jerk)), max(p.jerk_release, p.pull_away_jerk)


class CRIDecider(_RuleDecider):
    """The CRI shield's decider (see the module docstring).

    Args:
        params: Shield parameters.
        n_sectors: Number of sectors of the assessments it will see.
    """

    rules: tuple[Rule, ...] = (
        KinematicFloor(),
        SqueezeRule(),
        CrossingRule(),
        SightRule(),
        HeadwayRule(),
        SpeedCapRule(),
        ComfortRule(),
        CRILaneRule(),
        LaneGapRule(),
        SteerRule(),
    )

    def __init__(self, params: ShieldParams | None = None, n_sectors: int = 8) -> None:
        super().__init__(params, n_sectors)
        self.selector = ModeSelector(self.params, self.n_sectors)

    def reset(self) -> None:
        """Start a new episode (the mode memory too)."""
        super().reset()
        self.selector.reset()

    def _select(self, tick: Tick) -> tuple[Mode, Mode]:
        mode = self.selector.update(tick.assessment, tick.dt)
        return mode, mode


class FloorDecider(_RuleDecider):
    """The kinematic floor alone: safety rules and a fixed comfort envelope, no CRI.

    Args:
        params: Shield parameters (the comfort values of ``comfort_mode`` apply throughout).
        n_sectors: Unused (kept for a common signature).
        comfort_mode: Whose comfort values it uses (a CRI mode or its name), default ``Mode.NEUTRAL``.
    """

    rules: tuple[Rule, ...] = (
        KinematicFloor(),
        SqueezeRule(),
        CrossingRule(),
        SightRule(),
        HeadwayRule(),
        ComfortRule(),
        LaneGapRule(),
    )

    def __init__(
        self, params: ShieldParams | None = None, n_sectors: int = 8, comfort_mode: Mode | str = Mode.NEUTRAL
    ):
        super().__init__(params, n_sectors)
        if comfort_mode not in CRI_MODES:
            raise ValueError(f"comfort_mode must be a CRI mode name, got {comfort_mode!r}")
        self.comfort_mode = Mode(comfort_mode)

    def _select(self, tick: Tick) -> tuple[Mode, Mode]:
        return Mode.FIXED, self.comfort_mode


class PaperModesDecider(CRIDecider):
    """The paper's modes alone (see the module docstring): the CRI's mode adapts the controls.

    Args:
        params: Shield parameters (``caps_need_conflict`` is turned off: the paper caps on risk).
        n_sectors: Number of sectors of the assessments it will see.
    """

    rules: tuple[Rule, ...] = (HeadwayRule(), SpeedCapRule(), ComfortRule(), CRILaneRule(), SteerRule())
    squeezes = False  # no floor: every object in the path stays the headway rule's

    def __init__(self, params: ShieldParams | None = None, n_sectors: int = 8) -> None:
        super().__init__(replace(params or ShieldParams(), caps_need_conflict=False), n_sectors)


def make_decider(kind: ShieldKind, params: ShieldParams | None = None, n_sectors: int = 8) -> Decider:
    """The decider of a shield kind: CRI, FLOOR, MODES (the paper's modes alone) or RULE.

    Raises:
        TypeError: If ``kind`` is not a :class:`~shield.filter.contracts.ShieldKind`.
        ValueError: For ``ShieldKind.NONE`` (unshielded: no decider).
    """
    if not isinstance(kind, ShieldKind):
        raise TypeError(f"make_decider takes a ShieldKind, got {kind!r}")
    if kind is ShieldKind.CRI:
        return CRIDecider(params, n_sectors)
    if kind is ShieldKind.FLOOR:
        return FloorDecider(params, n_sectors)
    if kind is ShieldKind.MODES:
        return PaperModesDecider(params, n_sectors)
    if kind is ShieldKind.RULE:
        from shield.filter.rule_shield import RuleShield

        return RuleShield(shield_params=params)
    raise ValueError(f"no decider for {kind!r}: ShieldKind.NONE is unshielded")
