"""A rule-based comparison shield: RSS / TTC emergency braking and safe-gap lane-change checks.

This is the usual highway-env safety shield, kept beside the CRI shield so the study can tell
what CRI's decisions add. It uses only geometry of the assessment (offsets, gaps, relative
speeds), none of the CRI factors:

* Lead: the nearest in-lane object ahead (|lateral| < half a lane width).
* Emergency: the lead's gap TTC < ``ttc_brake`` -> SLOWER with a braking target
  ``speed - emergency_step``.
* RSS: the lead's bumper gap < d_rss(ego speed, lead speed) -> FASTER becomes IDLE, and below
  ``rss_brake_fraction`` of it -> SLOWER with braking target (lead speed - margin).
* Lane change: blocked (IDLE) unless, in the target lane, the gap to the nearest object ahead
  is >= d_rss(ego, it) and the gap to the nearest one behind is >= d_rss(it, ego), both at least
  ``min_gap``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .assess import Assessment
from .modes import ActionContext, Decision
from .params import CRIParams
from .risk import d_rss
from .scene import Scene


@dataclass(frozen=True)
class RuleParams:
    """Thresholds of the rule shield."""

    ttc_brake: float = 2.0
    rss_brake_fraction: float = 0.5
    min_gap: float = 5.0
    brake_margin: float = 2.0
    emergency_step: float = 10.0
    braking_authority: bool = True

    def __post_init__(self) -> None:
        for name in (
            "ttc_brake",
            "rss_brake_fraction",
            "min_gap",
            "brake_margin",
            "emergency_step",
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"RuleParams.{name} must be a finite number >= 0, got {v!r}")


class RuleShield:
    """Decision with the same interface as :class:`shield.modes.ShieldDecider`."""

    def __init__(self, params: RuleParams | None = None, n_sectors: int = 8) -> None:
        self.params = params or RuleParams()

    def reset(self) -> None:
        """No memory."""

    def decide(
        self,
        action: Any,
        a: Assessment,
        ctx: ActionContext,
        ego_speed: float = 0.0,
        scene: Scene | None = None,
        cri_params: CRIParams | None = None,
    ) -> Decision:
        """Adapt one action (discrete meta-actions; continuous actions get the emergency brake)."""
        p = self.params
        cp = cri_params or CRIParams()
        lane_w = scene.road.lane_width if scene is not None else 4.0
        speed = max(ego_speed, 0.0)
        v_abs = speed + a.v_lon  # objects' speeds along the ego heading
        ahead_in_lane = (np.abs(a.lat) < lane_w / 2) & (a.lon > 0)
        lead = int(np.argmin(np.where(ahead_in_lane, a.gap_lon, np.inf))) if ahead_in_lane.any() else -1
        emergency = brake = slow_down = False
        target = None
        if lead >= 0:
            gap = max(float(a.gap_lon[lead]), 0.0)
            closing = -float(a.v_lon[lead])
            ttc = gap / closing if closing > 1e-9 else math.inf
            need = max(
                float(d_rss(speed, max(float(v_abs[lead]), 0.0), cp.t_reaction, cp.a_max, cp.a_min)),
                p.min_gap,
            )
            emergency = ttc < p.ttc_brake
            brake = gap < p.rss_brake_fraction * need
            slow_down = gap < need
            floor = max(speed - p.emergency_step, 0.0)
            if emergency:
                target = floor
            elif brake:
                target = max(min(float(v_abs[lead]) - p.brake_margin, speed - 1.0), floor)
        if ctx.kind != "discrete":
            out = np.clip(np.asarray(action, dtype=float), ctx.low, ctx.high)
            if emergency and ctx.accel_index is not None:
                out[ctx.accel_index] = ctx.low[ctx.accel_index]
                return Decision(out, "rule", True, "rule: emergency brake")
            return Decision(out, "rule", False, "")
        policy = ctx.effective(int(action))
        name = ctx.names[policy]
        idle, slower = ctx.index_of("IDLE"), ctx.index_of("SLOWER")
        if (emergency or brake) and slower is not None:
            why = "rule: emergency TTC" if emergency else "rule: RSS gap violated"
            return Decision(slower, "rule", True, why, target if p.braking_authority else None)
        side = ctx.lane_change_side.get(name)
        if side is not None and idle is not None and not self._lane_free(a, side, lane_w, speed, v_abs, cp):
            return Decision(idle, "rule", True, f"rule: {name} gap too small")
        if name == "FASTER" and slow_down and idle is not None:
            return Decision(idle, "rule", True, "rule: RSS gap")
        return Decision(policy, "rule", False, "")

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
