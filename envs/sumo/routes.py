"""Seeded traffic: the families' layouts and a route file written from a numpy Generator."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.sumo.network import GRID_SIDES, GRID_SIZE, RING, grid_path, ring_path
from shield.cri.enums import StrEnum

#: The ego's vehicle id in every scenario.
EGO_ID = "ego"

# Krauss car following with driver imperfection (sigma); LC2013 lane changing. The impatient
# drivers keep short gaps, change lanes assertively, cooperate little and, at a junction, ignore
# a foe with probability jmIgnoreFoeProb (foes slower than jmIgnoreFoeSpeed m/s) and accept ever
# shorter gaps while they wait (impatience), so conflicts happen.
VTYPES = """\
  <vType id="ego" vClass="passenger" length="5.0" width="2.0" minGap="2.0" accel="3.0" decel="6.0"
         emergencyDecel="9.0" maxSpeed="40" sigma="0" speedFactor="1" color="1,0,0"/>
  <vType id="car" vClass="passenger" length="4.5" width="1.8" minGap="2.5" accel="2.6" decel="4.5"
         emergencyDecel="9.0" sigma="0.5" tau="1.0" speedFactor="normc(1,0.1,0.7,1.3)"
         lcStrategic="1" lcCooperative="1" lcSpeedGain="1" lcKeepRight="1"/>
  <vType id="impatient" vClass="passenger" length="4.5" width="1.8" minGap="1.0" accel="3.5" decel="5.0"
         emergencyDecel="9.0" sigma="0.9" tau="0.6" speedFactor="normc(1.15,0.1,0.9,1.4)"
         lcStrategic="1" lcCooperative="0" lcSpeedGain="3" lcKeepRight="0" lcAssertive="3"
         lcImpatience="1" lcSpeedGainLookahead="2" impatience="1" jmIgnoreFoeProb="0.3"
         jmIgnoreFoeSpeed="25" jmTimegapMinor="0.5" color="1,0.5,0"/>
"""


class SumoFamily(StrEnum):
    """The SUMO scenario families."""

    MOTORWAY = "motorway"
    MERGE = "merge"
    JUNCTION = "junction"
    ROUNDABOUT = "roundabout"
    GRID = "grid"


@dataclass(frozen=True)
class Traffic:
    """The knobs of a scenario's traffic (the family's layout places it).

    Attributes:
        lanes: Lanes of the motorway (the motorway family; the merge's mainline has 2).
        ego_lane: The ego's starting lane on the motorway (0: rightmost).
        ego_pos: The ego's starting position along the motorway (front bumper) [m].
        ego_speed: The ego's starting speed on the motorway [m/s].
        density: Initial vehicles per lane per kilometre on a motorway or mainline.
        spread: On the motorway, the initial vehicles are placed in
            [ego_pos - spread, ego_pos + 2 spread] [m].
        inflow: Vehicles per second entering a motorway or mainline (all lanes).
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


@dataclass(frozen=True)
class Stream:
    """Vehicles on one entry edge: some there at the start, more flowing in.

    Attributes:
        routes: The routes (edge ids, the entry edge first) a vehicle draws from, uniformly.
        lanes: Lanes of the entry edge.
        density: Initial vehicles per lane per kilometre.
        span: The initial vehicles' range of positions on the entry edge [m].
        speeds: The initial vehicles' range of speeds [m/s].
        inflow: Vehicles per second entering at the edge's start.
    """

    routes: tuple[tuple[str, ...], ...]
    lanes: int
    density: float
    span: tuple[float, float]
    speeds: tuple[float, float]
    inflow: float


@dataclass(frozen=True)
class Layout:
    """Where a family's ego drives, and its traffic.

    Attributes:
        family: The family.
        ego_route: The ego's route (edge ids).
        ego_lane: The ego's starting lane on the first edge.
        ego_pos: The ego's starting position on the first edge (front bumper) [m].
        ego_speed: The ego's starting speed [m/s].
        end_pos: The route ends at this position on the last edge [m] (the episode terminates).
        streams: The other vehicles.
    """

    family: SumoFamily
    ego_route: tuple[str, ...]
    ego_lane: int
    ego_pos: float
    ego_speed: float
    end_pos: float
    streams: tuple[Stream, ...]


def layout(family: SumoFamily, traffic: Traffic, route_m: float) -> Layout:
    """The family's layout.

    Args:
        family: The family.
        traffic: The traffic knobs.
        route_m: The motorway family's route length from the ego's start [m].
    """
    t = traffic
    if family is SumoFamily.MOTORWAY:
        main = Stream(
            (("motorway",),),
            t.lanes,
            t.density,
            (t.ego_pos - t.spread, t.ego_pos + 2 * t.spread),
            (18, 30),
            t.inflow,
        )
        return Layout(family, ("motorway",), t.ego_lane, t.ego_pos, t.ego_speed, t.ego_pos + route_m, (main,))
    if family is SumoFamily.MERGE:
        main = Stream((("m1", "m2", "m3"),), 2, t.density, (20.0, 440.0), (18, 30), t.inflow)
        ramp = Stream((("ramp", "m2", "m3"),), 1, 10.0, (10.0, 260.0), (12, 22), 0.5)
        return Layout(family, ("m1", "m2", "m3"), 0, 200.0, t.ego_speed, 296.0, (main, ramp))
    if family is SumoFamily.JUNCTION:
        arms = {"W": "E", "E": "W", "N": "S", "S": "N"}
        streams = tuple(
            Stream(
                tuple((f"{a}C", f"C{b}") for b in arms if b != a),
                1,
                12.0,
                (10.0, 280.0),
                (6, 12),
                0.25,
            )
            for a in arms
        )
        return Layout(family, ("WC", "CE"), 0, 100.0, 12.0, 200.0, streams)
    if family is SumoFamily.ROUNDABOUT:
        return _roundabout()
    if family is SumoFamily.GRID:
        return _grid()
    raise ValueError(f"family must be one of {', '.join(SumoFamily)}, got {family!r}")


def _roundabout() -> Layout:
    """The roundabout's layout: the ego from the west arm across to the east one.

    Every arm's traffic goes to the three other exits, uniformly (the ring runs
    counter-clockwise: :func:`envs.sumo.network.ring_path`).
    """
    streams = tuple(
        Stream(
            tuple((f"{a}R", *ring_path(a, b), f"R{b}") for b in RING if b != a),
            1,
            12.0,
            (10.0, 150.0),  # far enough from the ring to stop before it (SUMO refuses closer)
            (6, 12),
            0.25,
        )
        for a in RING
    )
    ego_route = ("WR", *ring_path("W", "E"), "RE")
    return Layout(SumoFamily.ROUNDABOUT, ego_route, 0, 100.0, 10.0, 120.0, streams)


def _grid() -> Layout:
    """The urban grid's layout: the ego from the west arm of the middle row, left at the centre.

    Its route: straight through the junction where it enters (on the priority street), a left
    turn at the centre across the oncoming lane, straight across the northern priority street
    as the yielding driver, out by the north arm (:func:`envs.sumo.network.grid_net`). Every
    arm's traffic goes to each exit reachable with at most one turn, uniformly.
    """
    arms = [(side, k) for side in GRID_SIDES for k in range(GRID_SIZE)]
    streams = []
    for entry in arms:
        routes = []
        for exit_ in arms:
            try:
                routes.append(grid_path(entry, exit_))
            except ValueError:
                continue
        streams.append(Stream(tuple(routes), 1, 12.0, (10.0, 170.0), (6, 12), 0.2))
    ego_route = grid_path(("W", 1), ("N", 1))
    return Layout(SumoFamily.GRID, ego_route, 0, 190.0, 10.0, 60.0, tuple(streams))


def _vehicle(
    vid: str, vtype: str, route: tuple[str, ...], depart: str, lane: str, pos: str, speed: str
) -> str:
    return (
        f'  <vehicle id="{vid}" type="{vtype}" depart="{depart}" departLane="{lane}" '
        f'departPos="{pos}" departSpeed="{speed}">\n    <route edges="{" ".join(route)}"/>\n  </vehicle>\n'
    )


def _stream_vehicles(
    s: Stream, rng: np.random.Generator, traffic: Traffic, ego: Layout, first: int
) -> list[tuple[float, str]]:
    """The initial vehicles of one stream (clear of the ego), then its inflow; ids from ``first``."""
    out: list[tuple[float, str]] = []
    n = first
    lo, hi = max(s.span[0], 10.0), s.span[1]
    mean_gap = 1000.0 / max(s.density, 1e-6)

    def draw() -> tuple[str, tuple[str, ...]]:
        vtype = "impatient" if rng.random() < traffic.impatient_share else "car"
        return vtype, s.routes[int(rng.integers(len(s.routes)))]

    for lane in range(s.lanes):
        pos = lo + float(rng.exponential(mean_gap))
        while pos < hi:
            on_ego = s.routes[0][0] == ego.ego_route[0] and lane == ego.ego_lane
            if not on_ego or abs(pos - ego.ego_pos) > 20.0:
                vtype, route = draw()
                speed = float(rng.uniform(*s.speeds))
                out.append(
                    (0.0, _vehicle(f"v{n}", vtype, route, "0", str(lane), f"{pos:.2f}", f"{speed:.2f}"))
                )
                n += 1
            pos += 12.0 + float(rng.exponential(mean_gap))
    time = float(rng.exponential(1.0 / s.inflow)) if s.inflow > 0 else np.inf
    while time < traffic.horizon:
        vtype, route = draw()
        out.append((time, _vehicle(f"v{n}", vtype, route, f"{time:.1f}", "random", "base", "desired")))
        n += 1
        time += float(rng.exponential(1.0 / s.inflow))
    return out


def write_routes(path: Path, rng: np.random.Generator, traffic: Traffic, lay: Layout) -> int:
    """Write a ``.rou.xml`` scenario drawn from ``rng``; returns the number of other vehicles.

    Args:
        path: The route file to write.
        rng: The scenario's random stream (same seed, same file).
        traffic: The traffic knobs (impatient share, horizon).
        lay: The family's layout (the ego's route and start, the streams).
    """
    ego = _vehicle(
        EGO_ID, "ego", lay.ego_route, "0", str(lay.ego_lane), f"{lay.ego_pos:.2f}", f"{lay.ego_speed:.2f}"
    )
    vehicles: list[tuple[float, str]] = [(0.0, ego)]
    for s in lay.streams:
        vehicles += _stream_vehicles(s, rng, traffic, lay, len(vehicles) - 1)
    vehicles.sort(key=lambda v: v[0])  # stable: the ego first among the vehicles at t = 0
    path.write_text("<routes>\n" + VTYPES + "".join(v for _, v in vehicles) + "</routes>\n")
    return len(vehicles) - 1
