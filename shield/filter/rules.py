"""The envelope's rules: small named objects, applied in order of priority.

Each rule narrows an :class:`EnvelopeBuilder` that starts at the ego's physical limits
``[-max_brake, max_accel]`` (declared by the action adapter). A later rule can narrow only within
what the earlier ones left (``cap`` never goes below the current lower bound, ``floor`` never
above the upper one), so the order is the priority:

1. :class:`KinematicFloor` (safety, every decider): brake for objects in the path or entering
   it when the required deceleration (``shield.filter.kinematics.required_decel``) reaches
   ``floor_trigger`` of the braking capability; fully, without a jerk bound, from
   ``emergency_fraction``; no acceleration from ``floor_caution`` of the trigger (so that a
   driver who always asks for speed does not oscillate against the floor). A stopped ego behind
   a stopped object holds (no creeping). An object pulling away only stops acceleration.
   :class:`SqueezeRule` (safety): a stopped object the ego can pass beside, its body outside the
   ego's corridor by ``squeeze_margin`` though within ``path_margin``
   (:func:`shield.filter.kinematics.squeeze_past`), is passed at ``squeeze_speed`` at most.
2. :class:`CrossingRule` (safety): inside another car's path never brake below 0 (and pull
   away from standstill); a conflict that cannot be cleared: yield, the least deceleration
   that lets the other car pass first or stops ``yield_gap`` before the zone (when even full
   braking cannot, clear it: braking would stop the ego inside the other car's path; unless
   the other car reaches the zone first, then brake fully; a yield needing
   ``emergency_fraction`` of the braking capability brakes fully at once, as the floor's
   emergency, with ``yield_emergency``); one that can be cleared by accelerating: accelerate
   with ``clear_accel``. A decision to clear because it was too late to yield holds (the
   :class:`CrossingMemory`) while the ego, accelerating with all it has, can still leave the
   zone before that car arrives (then at least with what that takes), for ``commit_time``
   after it was last confirmed.
3. :class:`HeadwayRule` (comfort, per mode): approach an object in the path so as to match its
   speed at the mode's headway, braking at most ``comfort_decel``; no acceleration while the
   gap is below ``standstill_gap + headway * v``.
4. :class:`SpeedCapRule` (per mode): risk the CRI sees that is not in the path only caps the
   speed at ``(1 - speed_cap_drop) * v_entry`` (v_entry: the speed when the mode began).
5. :class:`ComfortRule` (per mode): the mode's acceleration cap. Neither cap applies while the
   crossing rule has the ego clear a conflict zone (:func:`clearing`).
6. Lane changes: :class:`CRILaneRule` (the side's CRI, current and, for the side asked for,
   prospective with the ego moving sideways) and :class:`LaneGapRule` (kinematic: gap and time
   to contact in the target lane; with a sight distance, also for a car unseen just beyond it
   behind, and for a pass into the oncoming lane).
7. :class:`SteerRule`: steering toward the dominant risk side limited by the mode's gain.

:class:`RateLimit` then bounds how fast the upper bound may fall (``jerk_brake``) and rise
(``jerk_release``), except in an emergency; below ``pull_away_speed`` the rise and the mode's
jerk bound are at least ``pull_away_jerk`` (a start from a hold is not ramped into a crawl).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from shield.cri.assess import assess
from shield.cri.params import CRIParams
from shield.cri.risk import relative_heading, wrap_angle
from shield.cri.scene import Objects, Scene
from shield.filter.contracts import Envelope, Mode, RuleCode, Tick
from shield.filter.kinematics import (
    Conflicts,
    Kinematics,
    arrival_spread,
    crossing_conflicts,
    describe,
    leave_time,
    required_decel,
    stop_or_let_pass,
)
from shield.filter.modes import Directions
from shield.filter.params import ShieldParams
from shield.filter.prediction import map_geometry, project


class Rule(Protocol):
    """One rule of the envelope: narrows the builder of a tick."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b`` from what ``c`` holds."""
        ...


class EnvelopeBuilder:
    """An envelope under construction; rules narrow it (earlier rules keep priority)."""

    def __init__(self, a_low: float, a_high: float, mode: Mode) -> None:
        self.lo, self.hi, self.mode = float(a_low), float(a_high), mode
        self.lane = {+1: True, -1: True}
        self.steer_limit, self.risk_side = 1.0, 0
        self.codes: list[RuleCode] = []
        self.reasons: list[str] = []
        self.emergency = False
        self.high_code = self.low_code = self.lane_code = RuleCode.NONE

    def _mark(self, code: RuleCode, reason: str) -> None:
        self.codes.append(code)
        self.reasons.append(reason)

    def cap(self, a_high: float, code: RuleCode, reason: str) -> None:
        """Lower the upper bound to ``a_high`` (not below the current lower bound)."""
        new = max(min(self.hi, float(a_high)), self.lo)
        if new < self.hi - 1e-9:
            self.hi = new
            self.high_code = code
            self._mark(code, reason)

    def brake_fully(self, max_brake: float, code: RuleCode, reason: str) -> None:
        """Cap at full braking ``-max_brake``, an emergency: no jerk bound, no rate limit."""
        self.cap(-max_brake, code, reason)
        self.emergency = True

    def floor(self, a_low: float, code: RuleCode, reason: str) -> None:
        """Raise the lower bound to ``a_low`` (not above the current upper bound)."""
        new = min(max(self.lo, float(a_low)), self.hi)
        if new > self.lo + 1e-9:
            self.lo = new
            self.low_code = code
            self._mark(code, reason)

    def block_lane(self, side: int, code: RuleCode, reason: str) -> None:
        """Refuse lane changes toward ``side``."""
        if self.lane[side]:
            self.lane[side] = False
            if self.lane_code is RuleCode.NONE:
                self.lane_code = code
            self._mark(code, reason)

    def build(self, jerk_limit: float | None = None) -> Envelope:
        """The finished envelope; its code is the first (highest-priority) rule that bound.

        Args:
            jerk_limit: The mode's jerk bound on the applied acceleration [m/s^3]; dropped in an
                emergency.
        """
        return Envelope(
            jerk_limit=None if self.emergency else jerk_limit,
            a_low=self.lo,
            a_high=self.hi,
            lane_change_positive=self.lane[+1],
            lane_change_negative=self.lane[-1],
            steer_limit=self.steer_limit,
            risk_side=self.risk_side,
            mode=self.mode,
            code=self.codes[0] if self.codes else RuleCode.NONE,
            reason="; ".join(self.reasons),
            codes=tuple(self.codes),
            high_code=self.high_code,
            low_code=self.low_code,
            lane_code=self.lane_code,
        )


@dataclass
class CrossingMemory:
    """The crossing rule's memory across ticks: the object it committed to clear ahead of.

    Attributes:
        obj_id: The object's id (``Objects.ids``), or None: no commitment.
        at: When the commitment was made or last confirmed [s] (the decider's clock).
    """

    obj_id: Hashable | None = None
    at: float = -math.inf

    def commit(self, obj_id: Hashable | None, now: float) -> None:
        """Commit to (or confirm) clearing the zone ahead of ``obj_id`` at ``now`` [s]."""
        self.obj_id, self.at = obj_id, float(now)

    def holds(self, obj_id: Hashable | None, now: float, commit_time: float) -> bool:
        """Whether a commitment to ``obj_id`` was made or confirmed within ``commit_time`` [s].

        Never for an object without an id (a scene without ``Objects.ids``): it cannot be
        followed from tick to tick.
        """
        return obj_id is not None and self.obj_id == obj_id and now - self.at <= commit_time

    def reset(self) -> None:
        """Forget (a new episode)."""
        self.obj_id, self.at = None, -math.inf


@dataclass
class RuleContext:
    """What the rules of one tick read.

    Attributes:
        tick: The tick.
        kin: Its kinematics.
        params: Shield parameters.
        dirs: Sector directions.
        mode: The mode of the tick.
        comfort: The mode whose comfort values apply (FIXED deciders pick one).
        accel: Observed acceleration per object [m/s^2] (0 where unknown).
        v_entry: Ego speed when the current cautious mode began [m/s], or None.
        now: The decider's clock [s] (the scene's time where it has one).
        memory: The crossing rule's memory (the decider's, kept across ticks).
        conflicts: The crossing conflicts of the tick's hypotheses (computed once).
        conflicting: Whether some plausible hypothesis may come into the ego's path: entering it
            within ``predict_horizon`` of travel, or a crossing conflict (a lead already in the
            path is the floor's and the headway rule's business, not the caps').
    """

    tick: Tick
    kin: Kinematics
    params: ShieldParams
    dirs: Directions
    mode: Mode
    comfort: Mode
    accel: np.ndarray
    v_entry: float | None = None
    now: float = 0.0
    memory: CrossingMemory = field(default_factory=CrossingMemory)
    lane_width: float = field(init=False)
    conflicts: Conflicts = field(init=False)
    conflicting: bool = field(init=False)

    def __post_init__(self) -> None:
        self.lane_width = float(self.tick.scene.road.lane_width)
        p, k = self.params, self.kin
        cap = min(p.clear_accel, self.tick.spec.max_accel)
        o = self.tick.scene.objects
        spread = arrival_spread(np.hypot(o.vx, o.vy), self.tick.object_velocity_std, p)
        self.conflicts = crossing_conflicts(k, p, cap, spread)
        reach = k.v * p.predict_horizon + p.standstill_gap + 5.0
        # a lead already in the path is the floor's and the headway rule's; the caps are for what
        # may come into the path: an object entering it, or a crossing conflict
        self.conflicting = bool((k.entering & (k.gap_lon < reach)).any() or self.conflicts.conflict.any())

    @property
    def max_brake(self) -> float:
        """The ego's braking capability [m/s^2]."""
        return self.tick.spec.max_brake


class KinematicFloor:
    """Rule 1: brake for what is in or entering the path (see the module docstring)."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        p, k = c.params, c.kin
        need = required_decel(k, p, c.max_brake, c.accel)
        if not need.size:
            return
        # inside another car's path the crossing rule decides (keep moving): braking for that
        # car would stop the ego where it will arrive
        need = np.where(c.conflicts.inside, 0.0, need)
        # an object pulling away (faster than the ego) only stops acceleration: the room grows
        # every tick, and if it brakes it stops pulling away and the floor brakes for it then
        opening = k.u_lon > k.v + _opening_margin(c)
        worst_open = float(need[opening].max(initial=0.0))
        need = np.where(opening, 0.0, need)
        i = int(np.argmax(need))
        worst, who = float(need[i]), describe(k, c.tick.scene, i) if need.size else ""
        if worst_open >= p.floor_caution * p.floor_trigger * c.max_brake:
            b.cap(0.0, RuleCode.FOLLOW, f"no acceleration: {worst_open:.1f} m/s^2 if the car ahead braked")
        if worst >= p.emergency_fraction * c.max_brake:
            b.brake_fully(c.max_brake, RuleCode.EMERGENCY, f"emergency: {worst:.1f} m/s^2 needed, {who}")
        elif worst >= p.floor_trigger * c.max_brake:
            b.cap(-min(1.1 * worst, c.max_brake), RuleCode.FOLLOW, f"follow {who}: {worst:.1f} m/s^2 needed")
        elif worst >= p.floor_caution * p.floor_trigger * c.max_brake:
            b.cap(0.0, RuleCode.FOLLOW, f"no acceleration: {worst:.1f} m/s^2 would be needed")
        stopped_close = (k.in_path | k.entering) & ~opening & (k.u_lon < 0.5)
        stopped_close &= k.gap_lon <= p.standstill_gap + 1.0
        if stopped_close.any():
            b.cap(0.0, RuleCode.FOLLOW, "hold behind a stopped object")


class SqueezeRule:
    """Rule 1b: pass a stopped object beside the path at ``squeeze_speed`` at most.

    Reads the hypotheses :func:`~shield.filter.kinematics.squeeze_past` took out of the path.
    At the nearest one's bumper gap ``g`` [m] the ego may go as fast as it can still brake from,
    at the mode's ``comfort_decel`` ``b_c``, to ``v_s`` on reaching it::

        v_allow = sqrt(v_s^2 + 2 b_c g)                   [m/s]
        a = -(v^2 - v_s^2) / (2 max(g, 0.5))              [m/s^2]   above v_allow

    and no faster: no acceleration from ``v_allow - 0.2`` m/s (alongside, ``g <= 0``: ``v_s``).
    """

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        k, p = c.kin, c.params
        if k.squeeze is None or not k.squeeze.any():
            return
        rows = np.flatnonzero(k.squeeze)
        i = int(rows[np.argmin(k.gap_lon[rows])])
        g, v_s = max(float(k.gap_lon[i]), 0.0), p.squeeze_speed
        v_allow = math.sqrt(v_s**2 + 2.0 * p.comfort_decel[c.comfort] * g)
        if k.v > v_allow:
            need = (k.v**2 - v_s**2) / (2.0 * max(g, 0.5))
            why = f"squeeze past {describe(k, c.tick.scene, i)} at {v_s:g} m/s: {need:.1f} m/s^2"
            b.cap(-min(need, c.max_brake), RuleCode.SQUEEZE, why)
        elif k.v > v_allow - 0.2:
            b.cap(0.0, RuleCode.SQUEEZE, f"squeeze past {describe(k, c.tick.scene, i)} at {v_s:g} m/s")


def _opening_margin(c: RuleContext) -> float | np.ndarray:
    """How much faster than the ego a hypothesis must be to count as pulling away [m/s].

        0.5 + opening_std_k * sigma_v        [m/s]   (a lead: heading within crossing_angle)
        0.5                                   [m/s]   (any other object)

    ``sigma_v`` [m/s] the object's velocity uncertainty (the tracks' fit residuals): a lead
    seen 0.5 m/s faster under 0.35 m/s of velocity noise may be no faster at all, and at a short
    headway the braking it would then need must not wait for its track to show it. Objects
    moving across the ego's heading are the crossing rule's, whose occupancy windows carry
    their own uncertainty (``conflict_std_k``).
    """
    std, p, o = c.tick.object_velocity_std, c.params, c.tick.scene.objects
    if std is None or p.opening_std_k == 0.0 or len(std) != len(o):
        return 0.5
    theta = relative_heading(np.asarray(o.heading, dtype=float), c.tick.scene.ego.heading)
    lead = theta < math.radians(p.crossing_angle)
    return 0.5 + p.opening_std_k * np.where(lead, np.asarray(std, dtype=float), 0.0)[c.kin.obj]


class CrossingRule:
    """Rule 2: yield to or clear crossing traffic; never stop inside another car's path."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        p, k = c.params, c.kin
        cap = min(p.clear_accel, c.tick.spec.max_accel)
        cf = c.conflicts
        behind = int(np.argmin(cf.a_behind)) if p.stay_behind and len(cf.a_behind) else -1
        if behind >= 0 and math.isfinite(cf.a_behind[behind]):
            a_b = float(cf.a_behind[behind])
            b.cap(a_b, RuleCode.YIELD, f"stay behind {describe(k, c.tick.scene, behind)}: {a_b:.1f} m/s^2")
        if not cf.conflict.any():
            return
        if cf.inside.any():
            b.floor(cap if k.v < 2.0 else 0.0, RuleCode.CLEAR, "inside a crossing path: keep moving")
        yielding = cf.conflict & ~cf.inside & ~cf.clear
        if yielding.any():
            worst = int(np.argmax(np.where(yielding, cf.a_yield, -np.inf)))
            a_y, who = float(cf.a_yield[worst]), describe(k, c.tick.scene, worst)
            a_c = self._committed(c, worst, cap)
            if a_c is not None:
                b.floor(a_c, RuleCode.CLEAR, f"committed: clear the zone ahead of {who}: {a_c:.1f} m/s^2")
                return
            if self._gap_lost_brake(c, worst, a_y, cap):
                b.brake_fully(c.max_brake, RuleCode.YIELD, f"yield to {who}: gap lost, brake")
                return
            too_late = not math.isfinite(a_y) or a_y > c.max_brake
            if too_late and cf.t_object[worst] < cf.t_ego[worst]:
                # too close to yield, and the other car gets to the zone first: accelerating would
                # drive into its side; braking fully keeps the ego out for longest
                b.brake_fully(c.max_brake, RuleCode.YIELD, f"crossing conflict: {who} arrives first: brake")
            elif too_late:
                # stopping before the zone is no longer possible: braking would stop the ego in the
                # other car's path; commit and clear it instead
                b.floor(cap, RuleCode.CLEAR, "crossing conflict: too late to yield, clear the zone")
                c.memory.commit(self._object_id(c, worst), c.now)
            elif p.yield_emergency and a_y >= p.emergency_fraction * c.max_brake:
                # as the floor's emergency: a yield this hard cannot wait for the jerk bound's ramp
                b.brake_fully(c.max_brake, RuleCode.YIELD, f"yield to {who}: {a_y:.1f} m/s^2, brake fully")
            elif (a_e := self._entry_yield(c, worst, a_y)) is not None:
                b.cap(-a_e, RuleCode.YIELD, f"yield to {who} at the junction's entry: {a_e:.1f} m/s^2")
            elif a_y >= 0.3:
                b.cap(-a_y, RuleCode.YIELD, f"yield to {who}: {a_y:.1f} m/s^2")
            return
        if cf.clear.any():
            b.floor(cap, RuleCode.CLEAR, "clear the crossing ahead of the other car")

    @staticmethod
    def _object_id(c: RuleContext, i: int) -> Hashable | None:
        """The id of hypothesis ``i``'s object (None where the scene's objects have none)."""
        ids = c.tick.scene.objects.ids
        j = int(c.kin.obj[i])
        return ids[j] if j < len(ids) else None

    @classmethod
    def _committed(cls, c: RuleContext, i: int, cap: float) -> float | None:
        """The least acceleration of a commitment to clear ahead of hypothesis ``i``'s object.

        A decision to clear because it was too late to yield (:class:`CrossingMemory`) holds,
        and is confirmed, while ``commit_time`` > 0, it was made or last confirmed within
        ``commit_time`` for that object, and the ego, accelerating with all it has
        (``max_accel``), still leaves the zone before the object arrives (its arrival widened,
        ``Conflicts.t_object``); then the ego accelerates at least with what that takes:

            a = max(cap, min(2 (back - v t) / t^2, max_accel))        [m/s^2]

        (``back`` the zone's far end [m], ``t`` the object's arrival [s], ``cap`` =
        ``clear_accel``). None: no commitment holds. Without it, the conflict test run anew
        every tick under noisy estimates turns a clear into a yield and back (a yield that comes
        too late, then a clear from a lower speed: the dithering the falsifier's threat
        searches find).
        """
        p, k = c.params, c.kin
        a_max = float(c.tick.spec.max_accel)
        if p.commit_time <= 0.0 or a_max <= 0.0:
            return None
        oid = cls._object_id(c, i)
        if not c.memory.holds(oid, c.now, p.commit_time):
            return None
        back, t = float(k.zone[i, 1]), float(c.conflicts.t_object[i])
        if float(leave_time(k.v, a_max, back)) > t:
            return None
        c.memory.commit(oid, c.now)
        t = max(t, 1e-3)
        return max(cap, min(2.0 * (back - k.v * t) / (t * t), a_max))

    @staticmethod
    def _entry_yield(c: RuleContext, i: int, a_y: float) -> float | None:
        """The deceleration of a yield to hypothesis ``i`` kept behind the junction's entry.

        With ``entry_yield_decel`` on and the route entering a junction before the zone
        (``EgoPath.entries``): the least deceleration that keeps the ego's front behind the
        entry until the object has left the path (``kinematics.stop_or_let_pass``), when that
        needs at most ``entry_yield_decel``; within 1 m of the entry (or up to 1 m past it)
        below 2 m/s the ego stops there (0: no acceleration). At least ``a_y``. None where it
        does not apply: no entry before the zone, the entry passed, too late for it, or a yield
        below 0.3 m/s^2 (the zone's yield then applies, as before).
        """
        p, k = c.params, c.kin
        lines = k.path.entries
        if p.entry_yield_decel <= 0.0 or not lines.size:
            return None
        room = lines - 0.5 * c.tick.scene.ego.length  # the ego's front to each entry [m]
        ok = (room > -1.0) & (lines < float(k.zone[i, 0]))
        if not ok.any():
            return None
        r = float(room[ok][-1])  # the junction the zone is in: its entry, the last one before it
        if r <= 1.0:  # at the entry (up to 1 m past it): hold there, or leave it to the zone
            if k.v > 2.0:
                return None
            return max(a_y, min(k.v * k.v / (2.0 * max(r, 0.25)), c.max_brake))
        t_pass = np.array([float(c.conflicts.t_exit[i]) + p.conflict_margin])
        a_line = float(stop_or_let_pass(k.v, np.array([r]), t_pass)[0])
        if a_line > p.entry_yield_decel or max(a_y, a_line) < 0.3:
            return None
        return max(a_y, a_line)

    @staticmethod
    def _gap_lost_brake(c: RuleContext, i: int, a_y: float, cap: float) -> bool:
        """Whether a slow ego that lost its yield gap to object ``i`` should brake fully.

        The gap is lost when the ego is within ``yield_gap`` of the zone or stopping there needs
        more than full braking (noise, a late sighting). Below ``creep_speed``, if full braking
        still stops the ego short of the zone and accelerating with ``cap`` would not leave it
        before the object arrives, stopping as far from the zone as the brakes allow is the
        safe choice: the least deceleration to the zone's edge would creep into its path.
        """
        p, k = c.params, c.kin
        if k.v >= p.creep_speed:
            return False
        front, back = float(k.zone[i, 0]), float(k.zone[i, 1])
        if front - p.yield_gap > 0.05 and math.isfinite(a_y) and a_y <= c.max_brake:
            return False  # the gap is kept
        if front - k.v * k.v / (2.0 * c.max_brake) <= 0.05:
            return False  # too late to stop short of the zone
        e_out = float(leave_time(k.v, cap, back)) if cap > 0 else math.inf
        return e_out > float(c.conflicts.t_object[i])


class SightRule:
    """Rule 2b (safety): stop within what can be seen (assured clear distance ahead).

    With a sight distance ``D`` in the scene (the perception range), a stopped object just
    beyond it must still be avoidable: ``v^2 / (2 (D - L_e/2 - standstill_gap))`` may not exceed
    ``sight_decel`` of the braking capability (brake when it does, no acceleration from
    ``floor_caution`` of it).
    """

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        sight = c.tick.scene.sight
        if sight is None:
            return
        p, v = c.params, c.kin.v
        room = max(sight - 0.5 * c.tick.scene.ego.length - p.standstill_gap, 0.5)
        need, ok = v * v / (2.0 * room), p.sight_decel * c.max_brake
        if need > ok:
            b.cap(-min(need - ok + 0.5, c.max_brake), RuleCode.SIGHT, f"sight {sight:.0f} m: slow down")
        elif need > p.floor_caution * ok:
            b.cap(0.0, RuleCode.SIGHT, f"sight {sight:.0f} m: no acceleration")


class HeadwayRule:
    """Rule 3: comfortable following at the mode's headway."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        p, k = c.params, c.kin
        sel = (k.in_path | k.entering) & (k.gap_lon > 0.0)
        if not sel.any():
            return
        th, b_comf = p.headway[c.comfort], p.comfort_decel[c.comfort]
        v_o = np.maximum(k.u_lon, 0.0)
        dv = k.v - v_o
        room = k.gap_lon - p.standstill_gap - th * v_o
        need = np.where(sel & (dv > 0), dv**2 / (2.0 * np.maximum(room, 0.5)), 0.0)
        worst = float(need.max())
        if worst >= p.comfort_onset:
            b.cap(-min(worst, b_comf), RuleCode.HEADWAY, f"{c.comfort}: approach at {worst:.1f} m/s^2")
        close = sel & (k.gap_lon < p.standstill_gap + th * k.v) & (dv > -0.5)
        if close.any():
            b.cap(0.0, RuleCode.HEADWAY, f"{c.comfort}: below {th:g} s headway")


def clearing(b: EnvelopeBuilder) -> bool:
    """Whether the crossing rule has the ego clear a conflict zone this tick.

    The mode's caps (speed and acceleration) then stand aside: capping the acceleration of an
    ego crossing another car's path holds it there longer, the opposite of caution.
    """
    return b.low_code is RuleCode.CLEAR


class SpeedCapRule:
    """Rule 4: risk out of the path only caps the speed (CRI modes)."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        drop = c.params.speed_cap_drop.get(c.comfort, 0.0)
        if drop <= 0.0 or c.v_entry is None or (c.params.caps_need_conflict and not c.conflicting):
            return
        if clearing(b):
            return
        v_cap = (1.0 - drop) * c.v_entry
        if c.kin.v > v_cap:
            b.cap(-c.params.speed_cap_decel, RuleCode.SPEED_CAP, f"{c.mode}: speed cap {v_cap:.1f} m/s")
        elif c.kin.v > v_cap - 0.2:
            b.cap(0.0, RuleCode.SPEED_CAP, f"{c.mode}: at the speed cap {v_cap:.1f} m/s")


class ComfortRule:
    """Rule 5: the mode's acceleration cap."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b`` (only while something conflicts, with ``caps_need_conflict``)."""
        if c.params.caps_need_conflict and not c.conflicting and c.mode is not Mode.FIXED:
            return
        if clearing(b):
            return
        b.cap(c.params.accel_cap[c.comfort], RuleCode.COMFORT, f"{c.comfort}: acceleration cap")


def _shifted(scene: Scene, lateral_speed: float) -> Scene:
    """``scene`` as if the ego also moved sideways at ``lateral_speed`` [m/s]."""
    o, h = scene.objects, scene.ego.heading
    dvx, dvy = -lateral_speed * math.sin(h), lateral_speed * math.cos(h)
    moved = Objects(o.x, o.y, o.heading, o.vx - dvx, o.vy - dvy, o.length, o.width, o.ids)
    return scene.replace_objects(moved)


def prospective(scene: Scene, lateral_speed: float, params: CRIParams | None = None):
    """Assess ``scene`` as if the ego also moved sideways at ``lateral_speed`` [m/s] (+: positive)."""
    return assess(_shifted(scene, lateral_speed), params or CRIParams())


class CRILaneRule:
    """Rule 6a: a lane change toward a side whose CRI is at least ``side_block`` is refused.

    The side's risk is its current sector risk; for the side a lane change is asked for this
    tick, also its prospective risk (the CRI with the ego moving sideways at
    ``lane_change_speed``), computed only then.
    """

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        p, a = c.params, c.tick.assessment
        for side in c.tick.lane_sides:
            r = float(a.sectors[c.dirs.side(side)].max(initial=0.0))
            asked = c.tick.lane_change == side
            if asked and r < p.side_block and p.lane_change_speed > 0 and len(c.tick.scene.objects):
                pa = prospective(c.tick.scene, side * p.lane_change_speed, c.tick.cri_params)
                r = max(r, float(pa.sectors[c.dirs.side(side)].max(initial=0.0)))
            if r >= p.side_block:
                b.block_lane(side, RuleCode.LANE_RISK, f"lane change {side:+d} blocked: side risk {r:.3f}")


class LaneGapRule:
    """Rule 6b: a lane change needs a gap and no near contact in the target lane (kinematic)."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        p, k, w = c.params, c.kin, c.lane_width
        if not c.tick.lane_sides:
            return
        gap = k.gap_lon
        short = gap < p.standstill_gap + p.lane_gap_time * k.v
        rel = k.u_lon - k.v  # object minus ego along the heading
        closing = np.where(k.lon > 0, -rel, rel)
        ttc = np.where(closing > 0.1, np.maximum(gap, 0.0) / np.maximum(closing, 0.1), np.inf)
        risky = short | (ttc < p.lane_ttc)
        # an oncoming object that meets the ego within the pass time blocks a pass into its lane
        oncoming = (k.u_lon < -1.0) & k.ahead
        meet = np.maximum(gap, 0.0) / np.maximum(k.v - k.u_lon, 0.1)
        risky |= oncoming & (meet < p.pass_time)
        for side in c.tick.lane_sides:
            target = np.abs(k.lat_p - side * w) < 0.5 * w + 0.5 * (k.half_lat - 2.0)
            target |= _enters_band(k, side * w, 0.5 * w, p.pass_time) & oncoming
            if (target & risky).any():
                b.block_lane(side, RuleCode.LANE_BLOCKED, f"lane change {side:+d} blocked: target lane gap")
            elif _blind_pass(c, side):
                b.block_lane(side, RuleCode.SIGHT, f"lane change {side:+d} blocked: pass beyond sight")
            elif _blind_behind(c):
                why = f"lane change {side:+d} blocked: traffic behind beyond sight"
                b.block_lane(side, RuleCode.SIGHT, why)


def _enters_band(k: Kinematics, centre: float, half: float, horizon: float) -> np.ndarray:
    """Hypotheses whose body is within ``half`` of the offset ``centre`` before ``horizon`` [s]."""
    within = k.t <= horizon
    inside = np.abs(k.d[:, within] - centre) < half + 0.5 * (k.half_lat[:, None] - 2.0)
    return np.asarray(inside.any(axis=1), dtype=bool)


def _blind_behind(c: RuleContext) -> bool:
    """A lane change that a car unseen just beyond the sight behind could run into.

    Such a car, in the target lane at ``unseen_speed`` times the speed limit, needs
    ``(D - L_e/2 - standstill_gap) / (v_unseen - v)`` to reach the ego (``D`` the sight); below
    ``lane_ttc`` the lane change is refused, as for a seen car.
    """
    scene, p = c.tick.scene, c.params
    if scene.sight is None or p.unseen_speed <= 0.0:
        return False
    closing = p.unseen_speed * scene.road.speed_limit - c.kin.v
    if closing <= 0.0:
        return False
    room = max(scene.sight - 0.5 * scene.ego.length - p.standstill_gap, 0.0)
    return room / closing < p.lane_ttc


def _blind_pass(c: RuleContext, side: int) -> bool:
    """A lane change toward ``side`` into a lane of oncoming traffic the sight does not cover.

    The pass needs ``(v + v_limit) * pass_time`` of clear road (the ego and an unseen oncoming
    car at the speed limit closing during the pass); the target lane is oncoming when some lane
    of the map within half a lane width of a point one lane width to that side points the other
    way (highway-env's two-way road lays its oncoming lane on top of a forward one).
    """
    scene, p = c.tick.scene, c.params
    if scene.sight is None or scene.lane_map is None or not p.use_map:
        return False
    need = (c.kin.v + scene.road.speed_limit) * p.pass_time
    if scene.sight >= need:
        return False
    e = scene.ego
    px = e.x - side * c.lane_width * math.sin(e.heading)
    py = e.y + side * c.lane_width * math.cos(e.heading)
    g = map_geometry(scene.lane_map)
    _, _, dist2 = project(np.array([px]), np.array([py]), g.a, g.u, g.length)
    near = dist2[0] <= (0.5 * c.lane_width) ** 2
    opposite = np.abs(wrap_angle(g.heading - e.heading)) > math.radians(150.0)
    return bool((near & opposite).any())


class SteerRule:
    """Rule 7: steering toward the dominant risk side is limited by the mode's gain."""

    def apply(self, c: RuleContext, b: EnvelopeBuilder) -> None:
        """Narrow ``b``."""
        a = c.tick.assessment
        if a.dominant_sector < 0:
            return
        s = math.sin(float(a.dominant_angle))
        gain = c.params.steer_gain.get(c.comfort, 1.0)
        if abs(s) > 1e-9 and gain < 1.0:
            b.steer_limit, b.risk_side = gain, (1 if s > 0 else -1)
            b._mark(RuleCode.STEER_BOUND, f"{c.comfort}: steering toward risk x{gain:g}")


class RateLimit:
    """Bounds how fast the upper acceleration bound changes between ticks (a jerk bound).

    The bound may fall by at most ``jerk_brake * dt`` and rise by ``jerk_release * dt`` per
    tick; an emergency takes effect at once. A falling bound starts from at most 0.5 m/s^2, so
    the ramp does not spend time above what the ego is doing anyway; a rising one is free below
    0 (releasing the brake is never held back: that would be braking for nothing) and limited
    above it (re-acceleration).
    """

    def __init__(self, params: ShieldParams) -> None:
        self.params = params
        self.prev: float | None = None

    def reset(self) -> None:
        """Forget the previous bound."""
        self.prev = None

    def apply(self, env: Envelope, dt: float, emergency: bool, release: float | None = None) -> Envelope:
        """The rate-limited envelope.

        Args:
            env: The tick's envelope.
            dt: The tick's period [s].
            emergency: An emergency: the bound takes effect at once.
            release: The rate of rise [m/s^3] this tick (None: ``jerk_release``).
        """
        p, hi = self.params, env.a_high
        up = p.jerk_release if release is None else float(release)
        if self.prev is not None and not emergency and dt > 0:
            prev = self.prev
            if hi < prev:
                hi = max(hi, min(prev, 0.5) - p.jerk_brake * dt)
            else:
                hi = min(hi, max(prev, 0.0) + up * dt)
            hi = max(hi, env.a_low)
        self.prev = hi
        if hi == env.a_high:
            return env
        code = RuleCode.RATE if hi < env.a_high else env.high_code
        return replace(env, a_high=hi, codes=env.codes + (RuleCode.RATE,), high_code=code)
