"""The doors between the rooms: what providers, adapters, deciders and wrappers exchange.

Everything in ``shield/`` and ``envs/`` types against this module. Data flows one way per
control tick::

    env --SceneProvider--> Scene --(track memory)--> Scene --assess--> Assessment
    (Scene, Assessment) --Decider--> Envelope --ActionAdapter--> the env's control

An :class:`Envelope` bounds the ego's longitudinal acceleration [m/s^2], its steering toward the
risk side and its lane changes for one control tick; it never rewrites an action itself. The
adapter of an env applies it to that env's controls: clipping a continuous action, choosing the
allowed meta-action closest to the policy's, or bounding a simulator's controller in every
simulation frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import DTypeLike

from shield.cri.assess import Assessment
from shield.cri.checks import is_finite_number
from shield.cri.enums import StrEnum
from shield.cri.params import CRIParams
from shield.cri.scene import Scene


class Mode(StrEnum):
    """Driving mode of a decision.

    The paper's three modes, and ``FIXED`` for deciders without risk modes (the rule shield,
    the kinematic floor alone).
    """

    AGGRESSIVE = "aggressive"
    NEUTRAL = "neutral"
    CONSERVATIVE = "conservative"
    FIXED = "fixed"


#: An env's action: a discrete index, or a continuous action vector.
Action = int | np.integer | np.ndarray

#: The paper's modes, in order of caution.
CRI_MODES = (Mode.AGGRESSIVE, Mode.NEUTRAL, Mode.CONSERVATIVE)


class ShieldKind(StrEnum):
    """Which safety layer a stack runs: none, the CRI shield, the rule shield or the floor alone.

    ``CRI``: ``CRIShield`` with its default decider (:class:`~shield.filter.deciders.CRIDecider`).
    ``RULE``: the rule-based comparison shield (:class:`~shield.filter.rule_shield.RuleShield`).
    ``FLOOR``: the kinematic floor alone (:class:`~shield.filter.deciders.FloorDecider`).
    ``MODES``: the paper's modes alone, no kinematic floor, crossing rule or lane gate
    (:class:`~shield.filter.deciders.PaperModesDecider`).
    ``NONE``: unshielded.
    """

    NONE = "none"
    CRI = "cri"
    RULE = "rule"
    FLOOR = "floor"
    MODES = "modes"


class ActionKind(StrEnum):
    """What the env's actions are."""

    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


class RuleCode(StrEnum):
    """Machine-readable code of the rule that bound an envelope (beside a human reason).

    ``NONE``: nothing bound beyond the physical limits. ``COMFORT``: the mode's throttle cap.
    ``SPEED_CAP``: the mode's speed cap (risk that is not in the ego's path). ``HEADWAY``: the
    mode's comfortable following (headway, comfortable deceleration). ``FOLLOW``: the kinematic
    floor, an object in or entering the path needs braking near what is available.
    ``EMERGENCY``: the kinematic floor at full braking, without a jerk bound. ``YIELD``: a
    crossing conflict, stop or slow before the conflict zone. ``CLEAR``: a crossing conflict,
    keep going (or speed up) to clear the zone. ``LANE_BLOCKED``: a lane change refused for the
    target lane's gap or time to contact; ``LANE_RISK``: refused for the side's CRI.
    ``STEER_BOUND``: steering toward the risk side limited. ``RSS_GAP`` / ``TTC_BRAKE``: the rule
    shield's RSS gap and TTC rules. ``RATE``: the jerk bound held the envelope back.
    ``SIGHT``: the stopping distance kept within the sight distance (assured clear distance).
    ``SQUEEZE``: passing a stopped object beside the path at ``squeeze_speed``.

    :data:`SAFETY_CODES` are the safety interventions (floor, yield or clear, lane refusal,
    sight, the rule shield's rules); the others shape comfort.
    """

    NONE = "none"
    COMFORT = "comfort"
    SPEED_CAP = "speed_cap"
    HEADWAY = "headway"
    FOLLOW = "follow"
    EMERGENCY = "emergency"
    YIELD = "yield"
    CLEAR = "clear"
    LANE_BLOCKED = "lane_blocked"
    LANE_RISK = "lane_risk"
    STEER_BOUND = "steer_bound"
    RSS_GAP = "rss_gap"
    TTC_BRAKE = "ttc_brake"
    RATE = "rate"
    SIGHT = "sight"
    SQUEEZE = "squeeze"


#: The rule codes of safety interventions; every other code shapes comfort.
SAFETY_CODES = frozenset(
    {
        RuleCode.FOLLOW,
        RuleCode.EMERGENCY,
        RuleCode.YIELD,
        RuleCode.CLEAR,
        RuleCode.LANE_BLOCKED,
        RuleCode.LANE_RISK,
        RuleCode.RSS_GAP,
        RuleCode.TTC_BRAKE,
        RuleCode.SIGHT,
        RuleCode.SQUEEZE,
    }
)


class InterventionKind(StrEnum):
    """What an intervention of the shield was: for safety, or comfort shaping, or none."""

    NONE = "none"
    SAFETY = "safety"
    COMFORT = "comfort"


@dataclass(frozen=True)
class Envelope:
    """The bounds of one control tick.

    Attributes:
        a_low: Lowest allowed longitudinal acceleration [m/s^2] (above 0: the ego must speed up,
            for example to clear a crossing conflict zone).
        a_high: Highest allowed longitudinal acceleration [m/s^2] (below 0: the shield demands
            braking at least that hard).
        lane_change_positive: Whether a lane change toward positive lateral is allowed (the
            right in highway-env).
        lane_change_negative: Whether a lane change toward negative lateral is allowed.
        steer_limit: Fraction of the steering range allowed toward ``risk_side``, in [0, 1].
        risk_side: +1 / -1: the lateral side of the dominant risk; 0: none.
        mode: The driving mode.
        code: The first (highest-priority) rule that narrowed the envelope.
        reason: Human-readable reason ("" when nothing bound).
        codes: Every rule that narrowed the envelope this tick, in order.
        jerk_limit: How fast the applied acceleration may change [m/s^3] (the mode's comfort),
            for adapters whose controller would otherwise jump (highway-env's P-law); None: no
            limit (an emergency).
        high_code: The rule that set ``a_high`` (NONE: the physical limit).
        low_code: The rule that set ``a_low``.
        lane_code: The rule that refused a lane change (NONE: none refused).
    """

    a_low: float
    a_high: float
    lane_change_positive: bool = True
    lane_change_negative: bool = True
    steer_limit: float = 1.0
    risk_side: int = 0
    mode: Mode = Mode.AGGRESSIVE
    code: RuleCode = RuleCode.NONE
    reason: str = ""
    codes: tuple[RuleCode, ...] = ()
    jerk_limit: float | None = None
    high_code: RuleCode = RuleCode.NONE
    low_code: RuleCode = RuleCode.NONE
    lane_code: RuleCode = RuleCode.NONE

    def __post_init__(self) -> None:
        if self.jerk_limit is not None and not (
            isinstance(self.jerk_limit, int | float) and self.jerk_limit > 0
        ):
            raise ValueError(f"Envelope.jerk_limit must be None or a number > 0, got {self.jerk_limit!r}")
        for name in ("a_low", "a_high", "steer_limit"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or math.isnan(v):
                raise ValueError(f"Envelope.{name} must be a number, got {v!r}")
        if self.a_low > self.a_high:
            raise ValueError(f"Envelope.a_low ({self.a_low}) must be <= a_high ({self.a_high})")

    def clip(self, accel: float) -> float:
        """``accel`` [m/s^2] clipped into [a_low, a_high]."""
        return min(max(float(accel), self.a_low), self.a_high)

    def lane_change_allowed(self, side: int) -> bool:
        """Whether a lane change toward ``side`` (+1 positive lateral, -1 negative) is allowed."""
        return self.lane_change_positive if side > 0 else self.lane_change_negative

    def cause(self, lowered: bool, raised: bool, lane_refused: bool) -> InterventionKind:
        """What kind of intervention changing the policy's control this way is.

        Args:
            lowered: The applied acceleration is below the policy's (``a_high`` bound it).
            raised: It is above (``a_low`` bound it).
            lane_refused: A lane change the policy asked for was refused.
        """
        codes = []
        if lowered:
            codes.append(self.high_code)
        if raised:
            codes.append(self.low_code)
        if lane_refused:
            codes.append(self.lane_code if self.lane_code is not RuleCode.NONE else RuleCode.LANE_BLOCKED)
        if not codes:
            return InterventionKind.NONE
        return InterventionKind.SAFETY if any(c in SAFETY_CODES for c in codes) else InterventionKind.COMFORT

    @property
    def braking(self) -> bool:
        """Whether the envelope demands braking (``a_high < 0``)."""
        return self.a_high < 0.0


def lane_side(request: float, threshold: float) -> int:
    """The side a continuous lane-change request asks for (+1 / -1, else 0).

    +1 at or above ``threshold``, -1 at or below ``-threshold``: the env that carries the request
    out and the shield's adapter read the component the same way.
    """
    return 1 if request >= threshold else (-1 if request <= -threshold else 0)


@dataclass(frozen=True)
class ActionSpec:
    """What the shield must know about an env's actions (filled in by an adapter).

    Attributes:
        kind: Discrete meta-actions or a continuous Box.
        names: Discrete: index -> meta-action name (``IDLE``, ``FASTER``, ``LANE_LEFT``, ...).
        accelerations: Discrete: name -> the longitudinal acceleration the action asks for
            [m/s^2] (declared by the adapter).
        available: Discrete: indices the env can carry out now (None: all).
        lane_change_side: Discrete: name -> +1 (toward positive lateral) or -1.
        accel_index: Continuous: position of the acceleration in the action vector, or None.
        steer_index: Continuous: position of the steering, or None (positive steering turns
            toward positive lateral).
        lane_index: Continuous: position of a lane-change request, or None: at or above
            ``lane_threshold`` a lane change toward positive lateral, at or below
            ``-lane_threshold`` toward negative (a refused one is set to 0).
        lane_threshold: Continuous: the request's threshold, in the action's units, > 0.
        low: Continuous: the space's lower bounds.
        high: Continuous: the space's upper bounds.
        dtype: Continuous: the space's dtype (the applied action has it).
        accel_limits: Physical acceleration at the low and high bound of the acceleration
            action [m/s^2] (continuous), and the ego's braking and acceleration capability
            (every kind): (most negative, most positive).
    """

    kind: ActionKind
    names: Mapping[int, str] | None = None
    accelerations: Mapping[str, float] | None = None
    available: frozenset[int] | None = None
    lane_change_side: Mapping[str, int] = field(default_factory=lambda: {"LANE_LEFT": -1, "LANE_RIGHT": +1})
    accel_index: int | None = None
    steer_index: int | None = None
    lane_index: int | None = None
    lane_threshold: float = 0.5
    low: np.ndarray | None = None
    high: np.ndarray | None = None
    dtype: DTypeLike = np.float32
    accel_limits: tuple[float, float] = (-9.0, 3.0)

    def __post_init__(self) -> None:
        lo, hi = self.accel_limits
        if not (is_finite_number(lo) and is_finite_number(hi) and lo < 0.0 < hi):
            raise ValueError(
                f"ActionSpec.accel_limits must be (negative, positive), got {self.accel_limits!r}"
            )
        if not (is_finite_number(self.lane_threshold) and self.lane_threshold > 0.0):
            raise ValueError(f"ActionSpec.lane_threshold must be a number > 0, got {self.lane_threshold!r}")

    def lane_request(self, action: Any) -> int:
        """Continuous: the side (+1 / -1) the lane-change component asks for, else 0."""
        if self.lane_index is None:
            return 0
        return lane_side(
            float(np.asarray(action, dtype=float).reshape(-1)[self.lane_index]), self.lane_threshold
        )

    @property
    def max_brake(self) -> float:
        """The ego's braking capability [m/s^2], positive."""
        return -float(self.accel_limits[0])

    @property
    def max_accel(self) -> float:
        """The ego's acceleration capability [m/s^2]."""
        return float(self.accel_limits[1])

    def index_of(self, name: str) -> int | None:
        """The index of a meta-action name, or None."""
        for i, n in (self.names or {}).items():
            if n == name:
                return i
        return None

    def effective(self, action: int) -> int:
        """The meta-action the env will carry out: an unavailable one is taken as IDLE.

        Raises:
            ValueError: If ``action`` is not one of the env's actions.
        """
        names = self.names or {}
        if action not in names:
            raise ValueError(f"action {action!r} is not one of the env's actions {sorted(names)}")
        idle = self.index_of("IDLE")
        if self.available is not None and action not in self.available and idle is not None:
            return idle
        return action


@dataclass(frozen=True)
class Tick:
    """One control tick's input to a decider.

    Attributes:
        scene: The scene (with remembered objects) the assessment was made of.
        assessment: The CRI assessment of ``scene``.
        spec: The env's action description (braking capability included).
        dt: Time since the decider's previous tick [s] (the control period).
        lane_change: The lateral side a lane change is asked for this tick (+1 / -1), or 0;
            a decider checks lane changes prospectively only for that side.
        cri_params: The parameters the assessment was made with.
        object_accel: Observed acceleration of each object of ``scene`` [m/s^2] (object
            permanence's estimate), or None.
        lane_sides: The lateral sides whose lane changes are checked this tick (both at a
            decision; in a simulation frame only the side of a lane change under way, since
            nothing else reads them there); unchecked sides report allowed.
        object_yaw_rate: Observed yaw rate of each object [rad/s] (the track's estimate; NaN
            where not yet estimated), or None; the prediction's constant-turn hypotheses and
            plausibilities use it.
        object_velocity_std: Uncertainty of each object's velocity estimate [m/s] (the
            track's fit residuals, :mod:`shield.filter.tracks`), or None; it widens the
            crossing conflicts' occupancy windows (:func:`shield.filter.kinematics.arrival_window`).
    """

    scene: Scene
    assessment: Assessment
    spec: ActionSpec
    dt: float
    lane_change: int = 0
    cri_params: CRIParams | None = None
    object_accel: np.ndarray | None = None
    lane_sides: tuple[int, ...] = (1, -1)
    object_yaw_rate: np.ndarray | None = None
    object_velocity_std: np.ndarray | None = None


@runtime_checkable
class SceneProvider(Protocol):
    """Any callable ``env -> Scene``."""

    def __call__(self, env: Any) -> Scene:
        """Read the scene of the env's current state."""
        ...


@runtime_checkable
class Decider(Protocol):
    """Turns one control tick into an envelope; keeps its own memory between ticks."""

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        ...

    def decide(self, tick: Tick) -> Envelope:
        """The envelope of this tick."""
        ...


#: A function that computes the envelope of the current simulation frame, given the lateral
#: sides whose lane changes must be checked (see FrameControl).
FrameTick = Callable[[tuple[int, ...]], Envelope]


@runtime_checkable
class ActionAdapter(Protocol):
    """Describes an env's actions and applies envelopes to its controls.

    Every method the shield calls is declared here (the per-frame control path that uses
    ``frame_key``, ``control_dt`` and ``attach`` is explained in :mod:`shield.wrappers.shield`).
    """

    def spec(self, env: Any) -> ActionSpec:
        """Describe the env's action space now."""
        ...

    def lane_change_of(self, action: Action, spec: ActionSpec) -> int:
        """+1 / -1 when ``action`` asks for a lane change toward that lateral side, else 0."""
        ...

    def apply(self, env: Any, action: Action, envelope: Envelope, spec: ActionSpec) -> tuple[Action, bool]:
        """The action to send to the env this step, and whether it differs from ``action``."""
        ...

    def frame_key(self, env: Any) -> Any:
        """The key of the env's current control tick below the env step, or None.

        highway-env: the simulation frame counter, so a new frame is a new tick (its scene read
        and assessed anew); None for envs where one env step is one control tick.
        """
        ...

    def control_dt(self, env: Any) -> float | None:
        """The period of one control tick [s] the env declares, or None."""
        ...

    def attach(self, env: Any, frame_tick: FrameTick) -> FrameControl | None:
        """Bound the env's controls in every simulation frame (None: one tick per env step)."""
        ...


@runtime_checkable
class FrameControl(Protocol):
    """Per-frame control installed by an adapter (see :meth:`ActionAdapter.attach`)."""

    #: Simulation frames in which the control was changed by more than a small tolerance.
    frames_bounded: int
    #: Of those, the frames whose binding bound was set by a safety rule (:data:`SAFETY_CODES`).
    frames_bounded_safety: int

    def detach(self) -> None:
        """Remove the hook."""
        ...
