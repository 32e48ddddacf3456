"""A rule-based comparison shield: RSS / TTC braking and safe-gap lane-change checks.

This is the usual highway-env safety shield, kept beside the CRI shield so the study can tell
what CRI's decisions add. It runs through the same adapters at the same control rate as the CRI
shield and returns the same :class:`~shield.filter.contracts.Envelope`, built from the geometry of the
assessment (offsets, gaps, relative speeds), none of the CRI factors:

* Lead: the nearest in-lane object ahead (|lateral| < half a lane width).
* Emergency: the lead's gap TTC < ``ttc_brake`` -> full braking (``TTC_BRAKE``).
* RSS: the lead's bumper gap < d_rss(ego speed, lead speed) -> no acceleration, and below
  ``rss_brake_fraction`` of it -> braking at ``rss_brake`` (``RSS_GAP``).
* Lane change: refused unless, in the target lane, the gap to the nearest object ahead is
  >= d_rss(ego, it) and the gap to the nearest one behind is >= d_rss(it, ego), both at least
  ``min_gap``.
"""

from __future__ import annotations

import math

import numpy as np

from shield.cri.params import CRIParams
from shield.cri.risk import d_rss
from shield.filter.contracts import Envelope, Mode, RuleCode, Tick
from shield.filter.params import RuleParams, ShieldParams
from shield.filter.rules import EnvelopeBuilder, RateLimit


class RuleShield:
    """The rule shield's decider (same protocol as :class:`shield.filter.deciders.CRIDecider`).

    Args:
        params: Thresholds.
        n_sectors: Unused (a common signature).
        shield_params: For the shared jerk bounds (``jerk_brake``, ``jerk_release``, and the
            neutral ``jerk_limit`` on the applied acceleration).
    """

    def __init__(
        self, params: RuleParams | None = None, n_sectors: int = 8, shield_params: ShieldParams | None = None
    ) -> None:
        self.params = params or RuleParams()
        sp = shield_params or ShieldParams()
        self.rate = RateLimit(sp)
        self.jerk_limit = sp.jerk_limit[Mode.NEUTRAL]  # the same actuator comfort as the other deciders

    def reset(self) -> None:
        """No memory but the jerk bound's."""
        self.rate.reset()

    def decide(self, tick: Tick) -> Envelope:
        """The envelope of one tick."""
        p, a = self.params, tick.assessment
        cp = tick.cri_params or CRIParams()
        lane_w = tick.scene.road.lane_width
        speed = max(float(tick.scene.ego.speed), 0.0)
        v_abs = speed + a.v_lon  # objects' speeds along the ego heading
        b = EnvelopeBuilder(-tick.spec.max_brake, tick.spec.max_accel, Mode.FIXED)
        ahead_in_lane = (np.abs(a.lat) < lane_w / 2) & (a.lon > 0)
        if ahead_in_lane.any():
            lead = int(np.argmin(np.where(ahead_in_lane, a.gap_lon, np.inf)))
            gap = max(float(a.gap_lon[lead]), 0.0)
            closing = -float(a.v_lon[lead])
            ttc = gap / closing if closing > 1e-9 else math.inf
            need = max(
                float(d_rss(speed, max(float(v_abs[lead]), 0.0), cp.t_reaction, cp.a_max, cp.a_min)),
                p.min_gap,
            )
            if ttc < p.ttc_brake:
                b.brake_fully(tick.spec.max_brake, RuleCode.TTC_BRAKE, f"rule: lead TTC {ttc:.2f} s")
            elif gap < p.rss_brake_fraction * need:
                b.cap(-p.rss_brake, RuleCode.RSS_GAP, f"rule: RSS gap {gap:.1f} < {need:.1f} m")
            elif gap < need:
                b.cap(0.0, RuleCode.RSS_GAP, "rule: within the RSS distance")
        for side in tick.lane_sides:
            if not self._lane_free(a, side, lane_w, speed, v_abs, cp):
                b.block_lane(side, RuleCode.LANE_BLOCKED, f"rule: lane change {side:+d} gap too small")
        return self.rate.apply(b.build(self.jerk_limit), tick.dt, b.emergency)

    def _lane_free(self, a, side, lane_w, speed, v_abs, cp) -> bool:
        p = self.params
        in_target = np.abs(a.lat - side * lane_w) < lane_w / 2
        for sel, rear_is_ego in (
            (in_target & (a.lon >= 0), True),
            (in_target & (a.lon < 0), False),
        ):
            if not sel.any():
                continue
            i = int(np.argmin(np.where(sel, a.gap_lon, np.inf)))
            gap = max(float(a.gap_lon[i]), 0.0)
            other = max(float(v_abs[i]), 0.0)
            v_rear, v_front = (speed, other) if rear_is_ego else (other, speed)
            need = max(float(d_rss(v_rear, v_front, cp.t_reaction, cp.a_max, cp.a_min)), p.min_gap)
            if gap < need:
                return False
        return True
