"""The testbed's roads as lane maps: straight roads, a four-arm junction and a roundabout.

A :class:`TestbedRoad` is what a perception stack with a map knows of the road: its lanes
(:class:`shield.cri.lanes.Lane`: centreline, width, successors, speed limit) and, for each of
the env's lanes (``y = i * lane_width``), the lanes the ego drives along it toward +x (its route).
It is the road, never a road user's plan: a turning car's turn is one of its approach lane's
successors beside going straight on and turning the other way.

Frame as in :mod:`envs.testbed.env` (x along the ego's road, y to its right; headings in the
atan2 sense of that frame, so a right turn makes the heading grow). Traffic keeps right: on the
two-way roads the ego's lane is lane 1 (``y = lane_width``), the oncoming lane is lane 0
(``y = 0``), and a roundabout is driven anticlockwise seen with the ego's left up (the heading
falls along the ring).

Lane ids. Junction and roundabout arms are named from the ego's view: ``near`` (where the ego
comes from, -x), ``far`` (+x), ``left`` (-y) and ``right`` (+y); each arm has ``<arm>-in``
(toward the junction) and ``<arm>-out``. Junction turns: ``<arm>-in:straight|left|right``.
Roundabout: ``<arm>-in:enter``, the ring's stretches ``ring:<a>><b>`` (from arm a's entry to
arm b's exit) and ``ring:<b>`` (past arm b, from its exit to its entry), exits ``ring:<b>:exit``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from envs.testbed.paths import Path, arc, connector, join, straight
from shield.cri.lanes import Lane, LaneMap

#: Arms of a junction or a roundabout: direction [rad] from its centre (toward +y: the ego's right).
ARMS = {"near": math.pi, "right": math.pi / 2, "far": 0.0, "left": -math.pi / 2}
#: Junction turns by the heading change they make [rad] (a right turn makes the heading grow).
TURNS = {"straight": 0.0, "right": math.pi / 2, "left": -math.pi / 2}
#: Length of the side arms of a junction or a roundabout [m].
SIDE_ARM = 60.0


@dataclass(frozen=True)
class TestbedRoad:
    """The lanes of a testbed road and the ego's route along each of the env's lanes.

    Attributes:
        lanes: The lanes (ids unique; successors name lanes of the road).
        routes: For env lane ``i`` (``routes[i]``), the ids of the lanes the ego drives along it
            toward +x, in order (empty: an oncoming lane, no route of the ego's).
        paths: Each lane's centreline as a :class:`~envs.testbed.paths.Path`, by id (computed).
        lane_map: The lanes as a :class:`~shield.cri.lanes.LaneMap` without a route (computed).
    """

    __test__ = False  # not a pytest test class despite its name

    lanes: tuple[Lane, ...]
    routes: tuple[tuple[str, ...], ...]
    paths: dict[str, Path] = field(init=False, repr=False, compare=False)
    lane_map: LaneMap = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = LaneMap.of(self.lanes)
        for i, route in enumerate(self.routes):
            unknown = [r for r in route if r not in m.lanes]
            if unknown:
                raise ValueError(f"TestbedRoad.routes[{i}]: unknown lanes {unknown}")
            for a, b in zip(route, route[1:]):
                if b not in m.lanes[a].successors:
                    raise ValueError(f"TestbedRoad.routes[{i}]: {b!r} does not follow {a!r}")
        object.__setattr__(self, "lane_map", m)
        object.__setattr__(self, "paths", {ln.id: Path(ln.centre) for ln in self.lanes})

    def path(self, ids: Sequence[str]) -> Path:
        """The centrelines of lanes ``ids``, one after another, as one path.

        Raises:
            ValueError: For an unknown id or a lane that does not follow the one before.
        """
        for a, b in zip(ids, ids[1:]):
            if a not in self.lane_map.lanes or b not in self.lane_map.lanes[a].successors:
                raise ValueError(f"TestbedRoad.path: {b!r} does not follow {a!r}")
        missing = [i for i in ids if i not in self.paths]
        if missing:
            raise ValueError(f"TestbedRoad.path: unknown lanes {missing}")
        return join([self.paths[i] for i in ids])

    def route_from(self, lane: int, x: float) -> tuple[str, ...]:
        """The ego's route from x [m] along env lane ``lane``: the lanes not yet left behind."""
        if not 0 <= lane < len(self.routes):
            return ()
        route = self.routes[lane]
        ends = [float(self.lane_map.lanes[i].centre[-1, 0]) for i in route]
        k = next((j for j, end in enumerate(ends) if end > x), len(route))
        return route[k:]


def _lane(lane_id: str, path: Path, width: float, limit: float, successors: Sequence[str] = ()) -> Lane:
    return Lane(lane_id, path.points, width, tuple(successors), limit)


def straight_road(
    lanes: int, lane_width: float, x_end: float, speed_limit: float, oncoming: Sequence[int] = ()
) -> TestbedRoad:
    """``lanes`` straight lanes ``lane-<i>`` from x = -50 m to ``x_end`` [m]; ``oncoming`` run toward -x."""
    out, routes = [], []
    for i in range(lanes):
        y = i * lane_width
        back = i in oncoming
        path = straight(x_end, y, -50.0, y) if back else straight(-50.0, y, x_end, y)
        out.append(_lane(f"lane-{i}", path, lane_width, speed_limit))
        routes.append(() if back else (f"lane-{i}",))
    return TestbedRoad(tuple(out), tuple(routes))


def with_crossing(
    road: TestbedRoad, x: float, heading: float, lane_width: float, limit: float
) -> TestbedRoad:
    """``road`` and a two-way road across it whose lane ``crossing`` runs along x = ``x`` [m].

    ``heading`` is ``+pi/2`` (toward +y) or ``-pi/2``; the other lane, ``crossing-back``, lies to
    the crossing lane's left. Both span y in [-60, 60] m.
    """
    side = math.copysign(1.0, heading)
    a, b = -side * SIDE_ARM, side * SIDE_ARM
    back_x = x + side * lane_width  # the lane on the crossing lane's left (traffic keeps right)
    extra = (
        _lane("crossing", straight(x, a, x, b), lane_width, limit),
        _lane("crossing-back", straight(back_x, b, back_x, a), lane_width, limit),
    )
    return TestbedRoad(road.lanes + extra, road.routes)


def _arm(arm: str, centre: tuple[float, float], mouth: float, far: float, w: float) -> tuple[Path, Path]:
    """The in and out lanes of ``arm``: from ``far`` to ``mouth`` [m] from ``centre`` and back."""
    phi = ARMS[arm]
    u = np.array([math.cos(phi), math.sin(phi)])
    c = np.array(centre)
    right_in = np.array([math.cos(phi + 1.5 * math.pi), math.sin(phi + 1.5 * math.pi)])  # of -u
    a_in, b_in = c + far * u + 0.5 * w * right_in, c + mouth * u + 0.5 * w * right_in
    a_out, b_out = c + mouth * u - 0.5 * w * right_in, c + far * u - 0.5 * w * right_in
    return straight(*a_in, *b_in), straight(*a_out, *b_out)


def junction_road(
    x: float, lane_width: float, x_end: float, speed_limit: float, corner: float = 4.0
) -> TestbedRoad:
    """A two-way road (lane 1: the ego's, lane 0: oncoming) with a four-arm junction at ``x`` [m].

    The crossing road is a two-way road too. The arms end ``lane_width + corner`` [m] from the
    junction's centre ``(x, lane_width / 2)``; every arm's in-lane has three successors, the
    turns ``straight``, ``left`` and ``right`` (circular arcs of radius ``1.5 w + corner`` and
    ``0.5 w + corner``), each leading to the out-lane of another arm.
    """
    w, centre, mouth = lane_width, (x, lane_width / 2), lane_width + corner
    reach = {"near": x + 50.0, "far": x_end - x, "left": SIDE_ARM, "right": SIDE_ARM}
    arms = {a: _arm(a, centre, mouth, reach[a], w) for a in ARMS}
    lanes = []
    for a, (p_in, p_out) in arms.items():
        turns = {}
        for turn, dh in TURNS.items():
            b = next(
                b for b in ARMS if abs(math.remainder(ARMS[b] - ARMS[a] - math.pi - dh, 2 * math.pi)) < 1e-9
            )
            turns[f"{a}-in:{turn}"] = (connector(p_in.end_pose(), arms[b][1].pose(0.0)), f"{b}-out")
        lanes.append(_lane(f"{a}-in", p_in, w, speed_limit, tuple(turns)))
        lanes.append(_lane(f"{a}-out", p_out, w, speed_limit))
        lanes += [_lane(t, p, w, speed_limit, (nxt,)) for t, (p, nxt) in turns.items()]
    return TestbedRoad(tuple(lanes), ((), ("near-in", "near-in:straight", "far-out")))


def roundabout_road(
    x: float,
    lane_width: float,
    speed_limit: float,
    radius: float = 14.0,
    approach: float = 8.0,
    split: float = 0.45,
    ring_limit: float = 30 / 3.6,
) -> TestbedRoad:
    """A two-way road (lane 1: the ego's, lane 0: oncoming) into a four-arm roundabout.

    The ring (lane centre ``radius`` [m] around ``(x, lane_width / 2)``) is driven with the
    heading falling; each arm's in-lane ends ``radius + approach`` [m] from the centre (the yield
    line) and joins the ring by a right turn at ring angle ``phi - split`` [rad]; the ring is
    left at ``phi + split`` into the arm's out-lane. The ego's route ends at the yield line
    (the testbed's ego does not steer).
    """
    w, c = lane_width, (x, lane_width / 2)
    order = list(ARMS)  # near, right, far, left: the ring's order of travel
    lanes: list[Lane] = []

    def ring_pose(theta: float) -> tuple[float, float, float]:
        return c[0] + radius * math.cos(theta), c[1] + radius * math.sin(theta), theta - math.pi / 2

    for k, a in enumerate(order):
        phi, b = ARMS[a], order[(k + 1) % 4]
        p_in, p_out = _arm(a, c, radius + approach, {"near": x + 50.0}.get(a, SIDE_ARM + radius), w)
        lanes.append(_lane(f"{a}-in", p_in, w, speed_limit, (f"{a}-in:enter",)))
        lanes.append(_lane(f"{a}-out", p_out, w, speed_limit))
        enter = connector(p_in.end_pose(), ring_pose(phi - split))
        lanes.append(_lane(f"{a}-in:enter", enter, w, ring_limit, (f"ring:{a}>{b}",)))
        leave = connector(ring_pose(phi + split), p_out.pose(0.0))
        lanes.append(_lane(f"ring:{a}:exit", leave, w, ring_limit, (f"{a}-out",)))
        past = arc(*c, radius, phi + split, phi - split)
        lanes.append(_lane(f"ring:{a}", past, w, ring_limit, (f"ring:{a}>{b}",)))
        start = phi - split
        onward = arc(*c, radius, start, start - (start - ARMS[b] - split) % (2 * math.pi))
        lanes.append(_lane(f"ring:{a}>{b}", onward, w, ring_limit, (f"ring:{b}", f"ring:{b}:exit")))
    return TestbedRoad(tuple(lanes), ((), ("near-in",)))
