"""Driving modes M(r*, theta*) and control adaptation A(s_ego, m): the paper's adaptive policy.

The paper selects one of three driving styles (aggressive, neutral, conservative) each decision
from the aggregated and directional CRI, and adapts the controls of an unchanged policy. It gives
no thresholds and no control rules; these are the project's, all parameters of
:class:`ShieldParams` (loaded from ``configs/shield.yaml``):

Directions. With n sectors, *front* are the sectors whose centre is within ``front_angle`` of
straight ahead (sectors 7, 0, 1 for eight), *rear* within ``front_angle`` of straight behind
(3, 4, 5), *positive side* the sectors with sin(centre) > 0 (1, 2, 3: the right in highway-env),
*negative side* those with sin(centre) < 0 (5, 6, 7: the left in highway-env). A lane change is
checked against the side it moves to.

Mode with memory. Each decision keeps a sector memory ``mem = max(R_now, decay * mem_before)``,
so risk lingers after a hazard has passed (the paper's case study: the ego resumes
conservatively). The mode is ``conservative`` if the remembered front risk is at least
``conservative_front`` or the remembered CRI_final at least ``conservative_cri``; else
``neutral`` if they reach ``neutral_front`` / ``neutral_cri``; else ``aggressive``. Hysteresis:
once conservative, the mode stays conservative until both fall below the neutral thresholds.

Discrete meta-actions (gating; names read from the env's action type, never indices):

* An action the env cannot carry out (a lane change with no lane there) is taken as IDLE.
* Emergency, any mode: the front TTC of an in-envelope front object is below
  ``emergency_ttc`` -> SLOWER, braking target ``speed - emergency_step`` (at least 0).
* Conservative, the front at risk *now* (current front risk >= ``conservative_front``, or
  >= ``neutral_front`` with the front object still closing in): SLOWER,
  braking target = min(front object's speed along the ego heading - ``brake_margin``,
  speed - ``brake_step``), never below ``speed - emergency_step`` (braking authority beyond the
  policy's own speeds, if the env grants it). The steps bound the deceleration: highway-env's
  speed controller does not clip it (a = (target - speed) / 0.6 s).
* Conservative otherwise: FASTER -> IDLE (no acceleration while risk lingers).
* Neutral: FASTER -> IDLE while the remembered front risk is >= ``neutral_front``.
* Caution, any mode: no speeding up (FASTER -> IDLE, no resume ramp) while a front object is
  less than ``caution_ttc`` from contact. At 1 Hz decisions the CRI of a slow car ahead stays
  near its co-directional floor (~0.02) until the time to contact is about 3 s, too late to
  resume toward it.
* After the shield braked (the braking authority), it keeps the speed target itself until it
  has brought the ego back to the speed it had before, since the policy's meta-actions are
  relative to its own speed grid (from below the grid SLOWER would jump up to the grid's lowest
  speed, and IDLE would keep the ego stopped): IDLE / FASTER hold the speed while the front
  risk is >= ``neutral_front``, and once it is clear ramp it up by ``resume_step`` a decision;
  the policy's own SLOWER hands control back to the policy. So the ego never freezes and never
  jumps back to speed.
* Every mode: a lane change toward a side whose risk is >= ``side_block`` -> IDLE. The side's
  risk is the larger of its current risk and its *prospective* risk: the same CRI assessed
  with the ego moving sideways at ``lane_change_speed`` toward that side (a car alongside at the
  same speed has no approach now, and scores only f_orientation ~ 0.02, until the ego moves).
* Rear risk alone never brakes (braking into a follower is the hazard there): the shield only
  brakes for the front.

Continuous actions ([acceleration, steering] normalised to the action space, either may be
absent): per mode a cap on throttle (``throttle_cap``), a gain on braking (``brake_gain``) and a
gain on steering toward the dominant risk side (``steer_gain``); conservative with the front at
risk adds at least ``conservative_brake`` of braking; emergency (front TTC < ``emergency_ttc``)
brakes fully. The result is clipped to the action space.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .assess import Assessment, assess, contact_interval
from .params import CRIParams
from .scene import Objects, Scene

MODES = ("aggressive", "neutral", "conservative")
MODE_INDEX = {m: i for i, m in enumerate(MODES)}


def _per_mode(name: str, value: Any, lo: float, hi: float) -> dict[str, float]:
    if not isinstance(value, Mapping):
        raise TypeError(f"ShieldParams.{name} must map each mode to a number, got {value!r}")
    unknown = sorted(set(value) - set(MODES))
    missing = sorted(set(MODES) - set(value))
    if unknown or missing:
        raise ValueError(
            f"ShieldParams.{name} must have exactly the keys {MODES}; unknown {unknown}, missing {missing}"
        )
    out = {}
    for m in MODES:
        v = value[m]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"ShieldParams.{name}.{m} must be a finite number, got {v!r}")
        if not lo <= v <= hi:
            raise ValueError(f"ShieldParams.{name}.{m} must be in [{lo}, {hi}], got {v!r}")
        out[m] = float(v)
    return out


@dataclass(frozen=True)
class ShieldParams:
    """Thresholds and control rules of the CRI shield (see the module docstring).

    Attributes:
        neutral_front: Remembered front-sector risk that makes the mode neutral [-].
        conservative_front: Front-sector risk for conservative mode, and (current) for braking.
        neutral_cri: Remembered CRI_final that makes the mode neutral [-].
        conservative_cri: Remembered CRI_final that makes the mode conservative [-].
        side_block: Risk of the target side that blocks a lane change [-].
        lane_change_speed: Lateral speed of the ego assumed by the prospective lane-change
            assessment [m/s], >= 0 (0: current risk only).
        decay: Per-decision decay of the sector memory, in [0, 1) (0: no memory).
        front_angle: Half-width of the front (and rear) direction cone [deg], in (0, 90].
        emergency_ttc: Front time to contact below which the shield brakes [s]; 0 disables.
        caution_ttc: Front time to contact below which the shield never lets the ego speed up
            (FASTER -> IDLE, no resume after braking) [s]; 0 disables. The CRI itself is
            nearly blind there: exp(-TTC) is below 0.02 beyond 4 s.
        brake_margin: Braking target below the front object's speed [m/s], >= 0.
        brake_step: Smallest speed drop of a conservative braking target [m/s], >= 0.
        resume_step: Speed increase per decision when resuming below the policy's speed
            grid [m/s], > 0.
        emergency_step: Speed drop of an emergency braking target, and the largest drop of
            any braking target [m/s], >= 0.
        braking_authority: Whether the shield may set braking targets below the policy's own
            speed range (discrete actions; the env adapter must support it).
        ramp_targets: Let the env adapter approach a non-emergency speed target gradually over
            the step instead of at once (smoother; highway-env's controller is a plain P-law).
        conservative_brake: Minimum normalised braking in conservative mode with the front at
            risk (continuous actions), in [0, 1].
        throttle_cap: Per-mode cap on normalised throttle, in [0, 1].
        brake_gain: Per-mode gain on normalised braking, in [1, 5].
        steer_gain: Per-mode gain on steering toward the dominant risk side, in [0, 1].
    """

    neutral_front: float = 0.05
    conservative_front: float = 0.10
    neutral_cri: float = 0.30
    conservative_cri: float = 0.60
    side_block: float = 0.08
    lane_change_speed: float = 3.0
    decay: float = 0.7
    front_angle: float = 67.5
    emergency_ttc: float = 2.5
    caution_ttc: float = 4.0
    brake_margin: float = 2.0
    brake_step: float = 5.0
    resume_step: float = 3.0
    emergency_step: float = 6.0
    braking_authority: bool = True
    ramp_targets: bool = True
    conservative_brake: float = 0.5
    throttle_cap: dict = field(
        default_factory=lambda: {"aggressive": 1.0, "neutral": 0.5, "conservative": 0.0}
    )
    brake_gain: dict = field(default_factory=lambda: {"aggressive": 1.0, "neutral": 1.2, "conservative": 1.5})
    steer_gain: dict = field(default_factory=lambda: {"aggressive": 1.0, "neutral": 0.6, "conservative": 0.3})

    def __post_init__(self) -> None:
        for name in ("neutral_front", "conservative_front", "neutral_cri", "conservative_cri",
                     "side_block", "lane_change_speed", "emergency_ttc", "caution_ttc", "brake_margin",
                     "brake_step", "emergency_step", "resume_step"):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"ShieldParams.{name} must be a finite number, got {v!r}")
            if v < 0:
                raise ValueError(f"ShieldParams.{name} must be >= 0, got {v!r}")
        if self.conservative_front < self.neutral_front:
            raise ValueError(
                f"ShieldParams.conservative_front ({self.conservative_front}) must be >= "
                f"neutral_front ({self.neutral_front})"
            )
        if self.conservative_cri < self.neutral_cri:
            raise ValueError(
                f"ShieldParams.conservative_cri ({self.conservative_cri}) must be >= "
                f"neutral_cri ({self.neutral_cri})"
            )
        if not (isinstance(self.decay, int | float) and 0.0 <= self.decay < 1.0):
            raise ValueError(f"ShieldParams.decay must be in [0, 1), got {self.decay!r}")
        if not (isinstance(self.front_angle, int | float) and 0.0 < self.front_angle <= 90.0):
            raise ValueError(f"ShieldParams.front_angle must be in (0, 90], got {self.front_angle!r}")
        if not (isinstance(self.conservative_brake, int | float) and 0 <= self.conservative_brake <= 1):
            raise ValueError(
                f"ShieldParams.conservative_brake must be in [0, 1], got {self.conservative_brake!r}"
            )
        if not isinstance(self.braking_authority, bool):
            raise TypeError(f"ShieldParams.braking_authority must be a bool, got {self.braking_authority!r}")
        object.__setattr__(self, "throttle_cap", _per_mode("throttle_cap", self.throttle_cap, 0, 1))
        object.__setattr__(self, "brake_gain", _per_mode("brake_gain", self.brake_gain, 1, 5))
        object.__setattr__(self, "steer_gain", _per_mode("steer_gain", self.steer_gain, 0, 1))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None) -> ShieldParams:
        """Build from a mapping of field names; unknown names are an error."""
        values = dict(values or {})
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown ShieldParams field(s): {', '.join(unknown)}")
        return cls(**values)


@dataclass(frozen=True)
class Directions:
    """Which sectors are front, rear and on each side, for n sectors."""

    front: np.ndarray
    rear: np.ndarray
    positive: np.ndarray  # sin(centre) > 0: the right in highway-env
    negative: np.ndarray  # sin(centre) < 0: the left in highway-env

    @classmethod
    def for_sectors(cls, n: int, front_angle_deg: float) -> Directions:
        """Direction masks for n sectors centred on k * 360 / n degrees."""
        c = 2.0 * np.pi * np.arange(n) / n
        cosang = np.cos(c)
        lim = math.cos(math.radians(front_angle_deg)) - 1e-9
        return cls(
            front=cosang >= lim,
            rear=cosang <= -lim,
            positive=np.sin(c) > 1e-9,
            negative=np.sin(c) < -1e-9,
        )


@dataclass(frozen=True)
class ActionContext:
    """What the shield needs to know about the env's action space.

    Attributes:
        kind: ``"discrete"`` (meta-actions) or ``"continuous"``.
        names: Discrete: index -> meta-action name (``LANE_LEFT``, ``IDLE``, ...).
        available: Discrete: indices the env can carry out now (None: all).
        lane_change_side: Discrete: name -> +1 (toward positive lateral) / -1, for lane changes.
            In highway-env LANE_RIGHT goes toward +y, which is the positive lateral side.
        accel_index: Continuous: position of the acceleration in the action vector (or None).
        steer_index: Continuous: position of the steering (or None); positive steering turns
            toward positive lateral.
        low: Continuous: action-space lower bounds.
        high: Continuous: action-space upper bounds.
        min_speed: Discrete: the lowest speed the policy's own actions track [m/s], or None.
    """

    kind: str
    names: Mapping[int, str] | None = None
    available: frozenset | None = None
    lane_change_side: Mapping[str, int] = field(default_factory=lambda: {"LANE_LEFT": -1, "LANE_RIGHT": +1})
    accel_index: int | None = None
    steer_index: int | None = None
    low: np.ndarray | None = None
    high: np.ndarray | None = None
    min_speed: float | None = None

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

    def index_of(self, name: str) -> int | None:
        """The index of a meta-action name, or None if the env has no such action."""
        for i, n in (self.names or {}).items():
            if n == name:
                return i
        return None


@dataclass(frozen=True)
class Decision:
    """One shield decision.

    Attributes:
        action: The action to apply (always inside the action space).
        mode: The driving mode chosen.
        intervened: Whether the applied action differs from the policy's (after taking an
            unavailable lane change as IDLE).
        reason: Why, in a few words ("" when not intervening).
        brake_speed: Braking target [m/s] for the env's braking authority, or None.
        ramp: Whether the env adapter may approach ``brake_speed`` gradually over the step
            (``ShieldParams.ramp_targets``, never for an emergency).
    """

    action: Any
    mode: str
    intervened: bool
    reason: str
    brake_speed: float | None = None
    ramp: bool = False


class ModeSelector:
    """M(r*, theta*): the mode from the sector risks, with a decaying sector memory."""

    def __init__(self, params: ShieldParams, n_sectors: int) -> None:
        self.params = params
        self.dirs = Directions.for_sectors(n_sectors, params.front_angle)
        self.memory = np.zeros(n_sectors)
        self.cri_memory = 0.0
        self.mode = "aggressive"

    def reset(self) -> None:
        """Forget the memory (new episode)."""
        self.memory[:] = 0.0
        self.cri_memory = 0.0
        self.mode = "aggressive"

    def update(self, a: Assessment) -> str:
        """Fold one assessment into the memory and return the mode."""
        p = self.params
        np.maximum(a.sectors, p.decay * self.memory, out=self.memory)
        self.cri_memory = max(float(a.cri), p.decay * self.cri_memory)
        front = float(self.memory[self.dirs.front].max(initial=0.0))
        neutral = front >= p.neutral_front or self.cri_memory >= p.neutral_cri
        if (
            front >= p.conservative_front
            or self.cri_memory >= p.conservative_cri
            or (self.mode == "conservative" and neutral)
        ):
            self.mode = "conservative"
        elif neutral:
            self.mode = "neutral"
        else:
            self.mode = "aggressive"
        return self.mode


def front_threat(a: Assessment, dirs: Directions) -> tuple[float, float, float | None]:
    """Front risk now, the time to contact with a front object, and that object's speed.

    The time to contact is the shield's own emergency criterion, not a CRI factor: the two
    bodies (boxes in the ego frame) moved at constant relative velocity, first contact time, for
    in-envelope objects ahead in the front sectors. For a lead car in the ego's lane it is the
    bumper gap over the closing speed; a car crossing well ahead or behind the ego's path has no
    contact (centre-to-centre TTC, as in the CRI, ignores both the cars' lengths and whether the
    paths meet, which matters most at the short gaps where emergencies happen).

    Returns:
        (front sector risk [-], time to contact [s] (inf if none), the relative longitudinal
        speed of that object (or of the riskiest front object) [m/s], or None).
    """
    risk_now = float(a.sectors[dirs.front].max(initial=0.0))
    sel = a.in_envelope & dirs.front[a.sector] & (a.lon > 0.0)
    if not sel.any():
        return risk_now, math.inf, None
    en_lon, ex_lon = contact_interval(a.lon, a.v_lon, np.abs(a.lon) - a.gap_lon)
    en_lat, ex_lat = contact_interval(a.lat, a.v_lat, np.abs(a.lat) - a.gap_lat)
    enter = np.maximum(en_lon, en_lat)
    hit = sel & (enter <= np.minimum(ex_lon, ex_lat)) & (np.minimum(ex_lon, ex_lat) >= 0.0)
    ttc = np.where(hit, np.maximum(enter, 0.0), np.inf)
    i = int(np.argmin(ttc)) if hit.any() else int(np.argmax(np.where(sel, a.cri_objects, -1)))
    return risk_now, float(ttc[i]), float(a.v_lon[i])


class ShieldDecider:
    """The decision: ``(action, assessment, context) -> Decision``; no gymnasium here.

    Args:
        params: Shield thresholds and rules.
        n_sectors: Number of sectors of the assessments it will see.
    """

    def __init__(self, params: ShieldParams | None = None, n_sectors: int = 8) -> None:
        self.params = params or ShieldParams()
        self.selector = ModeSelector(self.params, n_sectors)
        self.dirs = self.selector.dirs
        self.restore_speed: float | None = None

    def reset(self) -> None:
        """Start a new episode."""
        self.selector.reset()
        self.restore_speed = None

    def decide(
        self,
        action: Any,
        a: Assessment,
        ctx: ActionContext,
        ego_speed: float = 0.0,
        scene: Scene | None = None,
        cri_params: CRIParams | None = None,
    ) -> Decision:
        """Adapt one action.

        Args:
            action: The policy's action (an int for discrete, an array for continuous).
            a: The assessment of the current scene.
            ctx: The action space's description.
            ego_speed: The ego's speed [m/s] (for braking targets).
            scene: The scene behind ``a``; enables the prospective lane-change check.
            cri_params: The parameters ``a`` was assessed with (for that check).
        """
        mode = self.selector.update(a)
        if ctx.kind == "discrete":
            return self._discrete(int(action), a, ctx, mode, ego_speed, scene, cri_params)
        return self._continuous(np.asarray(action, dtype=float), a, ctx, mode)

    # -- discrete meta-actions ------------------------------------------------------------
    def _side_risk(
        self, a: Assessment, side: int, scene: Scene | None, cri_params: CRIParams | None
    ) -> float:
        m = self.dirs.positive if side > 0 else self.dirs.negative
        r = float(a.sectors[m].max(initial=0.0))
        v = self.params.lane_change_speed
        if scene is not None and v > 0 and len(scene.objects):
            r = max(r, float(prospective(scene, side * v, cri_params).sectors[m].max(initial=0.0)))
        return r

    def _discrete(
        self,
        action: int,
        a: Assessment,
        ctx: ActionContext,
        mode: str,
        speed: float,
        scene: Scene | None,
        cri_params: CRIParams | None,
    ) -> Decision:
        p = self.params
        policy = ctx.effective(action)
        name = ctx.names[policy]
        idle, slower = ctx.index_of("IDLE"), ctx.index_of("SLOWER")
        front_now, ttc_front, v_front = front_threat(a, self.dirs)
        v_front_abs = None if v_front is None else max(speed + v_front, 0.0)

        def out(act: int, reason: str, brake: float | None = None) -> Decision:
            return Decision(
                act,
                mode,
                act != policy or brake is not None,
                reason if (act != policy or brake is not None) else "",
                brake,
                p.ramp_targets and brake is not None,
            )

        floor = max(speed - p.emergency_step, 0.0)
        authority = p.braking_authority and slower is not None

        def brake(reason: str, target: float) -> Decision:
            if authority:  # remember where to come back to once the hazard has passed
                self.restore_speed = max(self.restore_speed or 0.0, speed)
            return out(slower, reason, target if authority else None)

        if slower is not None and p.emergency_ttc > 0 and ttc_front < p.emergency_ttc:
            return replace(brake(f"emergency: contact in {ttc_front:.2f} s", floor), ramp=False)
        closing = v_front is not None and v_front < 0.0
        front_at_risk = front_now >= p.conservative_front or (closing and front_now >= p.neutral_front)
        if mode == "conservative" and front_at_risk and slower is not None:
            ref = v_front_abs - p.brake_margin if v_front_abs is not None else speed
            return brake(
                f"conservative: front risk {front_now:.3f}", max(min(ref, speed - p.brake_step), floor)
            )
        side = ctx.lane_change_side.get(name)
        if side is not None:
            r = self._side_risk(a, side, scene, cri_params)
            if r >= p.side_block and idle is not None:
                return out(idle, f"{name} blocked: side risk {r:.3f}")
        if authority and self.restore_speed is not None:
            # the shield braked the ego below where the policy had it: the shield keeps the speed
            # target until it has brought the ego back (the policy's meta-actions are relative
            # to its own speed grid, and SLOWER or IDLE from here would freeze or jump)
            if name == "SLOWER":
                self.restore_speed = None  # the policy itself wants to be slower
                below_grid = ctx.min_speed is not None and speed < ctx.min_speed - 0.5
                if below_grid:
                    return out(slower, "braked: policy SLOWER below its grid", max(speed - p.brake_step, 0.0))
                return out(policy, "")
            if name in ("IDLE", "FASTER"):
                if front_now >= p.neutral_front or ttc_front < p.caution_ttc:
                    return out(slower, "braked: hold speed", speed)
                target, restore = speed + p.resume_step, self.restore_speed
                if target >= restore:
                    self.restore_speed = None
                    if name == "FASTER":
                        return out(policy, "")
                    return out(slower, f"resume: back to {restore:.1f} m/s", restore)
                return out(slower, f"resume: ramp to {target:.1f} m/s", target)
        if name == "FASTER" and idle is not None:
            if ttc_front < p.caution_ttc:
                return out(idle, f"no acceleration: contact in {ttc_front:.1f} s")
            if mode == "conservative":
                return out(idle, "conservative: no acceleration")
            if mode == "neutral":
                return out(idle, "neutral: front risk remembered")
        return out(policy, "")

    # -- continuous actions ---------------------------------------------------------------
    def _continuous(self, action: np.ndarray, a: Assessment, ctx: ActionContext, mode: str) -> Decision:
        p = self.params
        low = np.asarray(ctx.low, dtype=float) if ctx.low is not None else -np.ones_like(action)
        high = np.asarray(ctx.high, dtype=float) if ctx.high is not None else np.ones_like(action)
        if action.shape != low.shape:
            raise ValueError(f"action shape {action.shape} does not match the space {low.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action {action!r} is not finite")
        out = np.clip(action, low, high)
        reasons = []
        front_now, ttc_front, _ = front_threat(a, self.dirs)
        if ctx.accel_index is not None:
            i = ctx.accel_index
            acc = out[i] / high[i] if out[i] > 0 else out[i] / -low[i] if out[i] < 0 else 0.0
            new = acc
            if acc > 0:
                new = min(acc, p.throttle_cap[mode])
            elif acc < 0:
                new = max(acc * p.brake_gain[mode], -1.0)
            if mode == "conservative" and front_now >= p.conservative_front:
                new = min(new, -p.conservative_brake)
            if p.emergency_ttc > 0 and ttc_front < p.emergency_ttc:
                new = -1.0
                reasons.append(f"emergency: front TTC {ttc_front:.2f} s")
            if new != acc:
                out[i] = new * high[i] if new > 0 else -new * low[i] if new < 0 else 0.0
                if not reasons:
                    reasons.append(f"{mode}: acceleration {acc:+.2f} -> {new:+.2f}")
        if ctx.steer_index is not None and a.dominant_sector >= 0:
            j = ctx.steer_index
            side = math.sin(float(a.dominant_angle))
            gain = p.steer_gain[mode]
            if abs(side) > 1e-9 and out[j] * side > 0 and gain < 1.0:
                out[j] *= gain
                reasons.append(f"{mode}: steering toward risk x{gain:g}")
        out = np.clip(out, low, high).astype(
            np.asarray(action).dtype if np.asarray(action).dtype.kind == "f" else float
        )
        changed = not np.allclose(out, np.clip(action, low, high))
        return Decision(out, mode, changed, "; ".join(reasons) if changed else "")


def prospective(scene: Scene, lateral_speed: float, params: CRIParams | None = None) -> Assessment:
    """Assess ``scene`` as if the ego also moved sideways at ``lateral_speed`` [m/s].

    Positive is toward the positive lateral side (the ego's heading + 90 degrees). The ego's
    extra velocity is subtracted from every object's velocity, which gives the same relative
    motion.
    """
    o, h = scene.objects, scene.ego.heading
    dvx, dvy = -lateral_speed * math.sin(h), lateral_speed * math.cos(h)
    moved = Objects(o.x, o.y, o.heading, o.vx - dvx, o.vy - dvy, o.length, o.width, o.ids)
    return assess(Scene(scene.ego, scene.road, moved), params or CRIParams())


def discrete_context(names: Mapping[int, str], available: Sequence[int] | None = None) -> ActionContext:
    """An :class:`ActionContext` for meta-actions."""
    return ActionContext(
        kind="discrete",
        names=dict(names),
        available=None if available is None else frozenset(available),
    )
