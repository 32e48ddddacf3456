"""Seeded traffic for the motorway: a route file written from a numpy Generator."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The ego's vehicle id in every scenario.
EGO_ID = "ego"

# Krauss car following with driver imperfection (sigma); LC2013 lane changing. The impatient
# drivers keep short gaps, change lanes assertively and cooperate little, so conflicts happen.
VTYPES = """\
  <vType id="ego" vClass="passenger" length="5.0" width="2.0" minGap="2.0" accel="3.0" decel="6.0"
         emergencyDecel="9.0" maxSpeed="40" sigma="0" speedFactor="1" color="1,0,0"/>
  <vType id="car" vClass="passenger" length="4.5" width="1.8" minGap="2.5" accel="2.6" decel="4.5"
         emergencyDecel="9.0" sigma="0.5" tau="1.0" speedFactor="normc(1,0.1,0.7,1.3)"
         lcStrategic="1" lcCooperative="1" lcSpeedGain="1" lcKeepRight="1"/>
  <vType id="impatient" vClass="passenger" length="4.5" width="1.8" minGap="1.0" accel="3.5" decel="5.0"
         emergencyDecel="9.0" sigma="0.9" tau="0.6" speedFactor="normc(1.15,0.1,0.9,1.4)"
         lcStrategic="1" lcCooperative="0" lcSpeedGain="3" lcKeepRight="0" lcAssertive="3"
         lcImpatience="1" lcSpeedGainLookahead="2" color="1,0.5,0"/>
"""


@dataclass(frozen=True)
class Traffic:
    """What a motorway scenario is drawn from.

    Attributes:
        lanes: Lanes of the motorway.
        ego_lane: The ego's starting lane (0: rightmost).
        ego_pos: The ego's starting position along the road (front bumper) [m].
        ego_speed: The ego's starting speed [m/s].
        density: Initial vehicles per lane per kilometre, placed around the ego.
        spread: The initial vehicles are placed in [ego_pos - spread, ego_pos + 2 spread] [m].
        inflow: Vehicles per second entering at the start of the road (all lanes).
        impatient_share: Share of impatient drivers.
        horizon: Seconds of inflow written to the route file.
    """

    lanes: int = 3
    ego_lane: int = 1
    ego_pos: float = 300.0
    ego_speed: float = 25.0
    density: float = 25.0
    spread: float = 250.0
    inflow: float = 1.0
    impatient_share: float = 0.25
    horizon: float = 120.0


def write_routes(path: Path, rng: np.random.Generator, traffic: Traffic, edge: str = "motorway") -> int:
    """Write a ``.rou.xml`` scenario drawn from ``rng``; returns the number of other vehicles."""
    t = traffic
    vehicles: list[tuple[float, str]] = []
    ego = (
        f'  <vehicle id="{EGO_ID}" type="ego" route="r" depart="0" departLane="{t.ego_lane}" '
        f'departPos="{t.ego_pos:.2f}" departSpeed="{t.ego_speed:.2f}"/>\n'
    )
    vehicles.append((0.0, ego))
    n = 0
    lo, hi = max(t.ego_pos - t.spread, 10.0), t.ego_pos + 2 * t.spread
    mean_gap = 1000.0 / max(t.density, 1e-6)
    for lane in range(t.lanes):
        pos = lo + float(rng.exponential(mean_gap))
        while pos < hi:
            clear = lane != t.ego_lane or abs(pos - t.ego_pos) > 20.0
            if clear:
                vtype = "impatient" if rng.random() < t.impatient_share else "car"
                speed = float(rng.uniform(18.0, 30.0))
                vehicles.append(
                    (
                        0.0,
                        f'  <vehicle id="v{n}" type="{vtype}" route="r" depart="0" departLane="{lane}" '
                        f'departPos="{pos:.2f}" departSpeed="{speed:.2f}"/>\n',
                    )
                )
                n += 1
            pos += 12.0 + float(rng.exponential(mean_gap))
    time = float(rng.exponential(1.0 / t.inflow)) if t.inflow > 0 else np.inf
    while time < t.horizon:
        vtype = "impatient" if rng.random() < t.impatient_share else "car"
        vehicles.append(
            (
                time,
                f'  <vehicle id="v{n}" type="{vtype}" route="r" depart="{time:.1f}" departLane="random" '
                f'departPos="base" departSpeed="desired"/>\n',
            )
        )
        n += 1
        time += float(rng.exponential(1.0 / t.inflow))
    vehicles.sort(key=lambda v: v[0])  # stable: the ego first among the vehicles at t = 0
    path.write_text(
        "<routes>\n"
        + VTYPES
        + f'  <route id="r" edges="{edge}"/>\n'
        + "".join(v for _, v in vehicles)
        + "</routes>\n"
    )
    return n
