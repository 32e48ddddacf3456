"""SUMO's network as a :class:`shield.cri.lanes.LaneMap` (built once per network) and the ego's route.

Every lane of the running network (libsumo's ``lane.getIDList()``, the lanes inside junctions,
``":node_i_j"``, included) becomes a :class:`~shield.cri.lanes.Lane` with SUMO's lane id: its
centreline is SUMO's lane shape (x east, y north [m], in the direction of travel: already the
map's frame), its width, its speed limit, and as successors the lanes its links lead to (a
link's internal lane through the junction where it has one, else the lane it approaches), so
a normal lane's successors are exactly the connections of the ``.net.xml``.

The ego's route is the ego's own (its best lanes along its route, ``vehicle.getBestLanes``,
from its current lane, with the junctions' internal lanes between them). Other vehicles'
routes are never read.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shield.cri.lanes import Lane, LaneMap

__all__ = ["ego_route", "network_map"]

# one map per network file (libsumo runs one network at a time; the key is its path)
_CACHE: dict[str, LaneMap] = {}


def _next(sim: Any, lane: str) -> list[tuple[str, str]]:
    """(approached lane, internal lane or '') of each of the lane's links."""
    return [(str(k[0]), str(k[4])) for k in sim.lane.getLinks(lane)]


def _centre(sim: Any, lane: str) -> np.ndarray:
    pts = np.asarray(sim.lane.getShape(lane), dtype=float).reshape(-1, 2)
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6])
    return pts[keep]


def _build(sim: Any) -> LaneMap:
    centres = {lid: _centre(sim, lid) for lid in sim.lane.getIDList()}
    centres = {lid: c for lid, c in centres.items() if c.shape[0] >= 2}
    lanes = []
    for lid, c in centres.items():
        succ = dict.fromkeys(via or to for to, via in _next(sim, lid))
        lanes.append(
            Lane(
                id=lid,
                centre=c,
                width=float(sim.lane.getWidth(lid)),
                successors=tuple(s for s in succ if s in centres),
                speed_limit=float(sim.lane.getMaxSpeed(lid)),
            )
        )
    return LaneMap.of(lanes)


def network_map(sim: Any, net: str) -> LaneMap:
    """The lanes of the running network (cached per network file ``net``; no ego route).

    Args:
        sim: The libsumo module, with the simulation of ``net`` running.
        net: The path of the network file (the cache key).
    """
    lm = _CACHE.get(net)
    if lm is None:
        lm = _CACHE[net] = _build(sim)
    return lm


def _between(sim: Any, a: str, b: str) -> list[str]:
    """The internal lanes from lane ``a`` to lane ``b`` (empty if a link goes straight to it)."""
    out: list[str] = []
    cur = a
    for _ in range(8):  # a junction has at most a few internal stretches
        via = next((v for to, v in _next(sim, cur) if to == b), "")
        if not via:
            return out
        out.append(via)
        cur = via
    return out


def ego_route(sim: Any, ego: str, lane_map: LaneMap) -> tuple[str, ...]:
    """The ego's planned lanes from its current lane (its own route), each a lane of ``lane_map``.

    Args:
        sim: The libsumo module.
        ego: The ego's vehicle id.
        lane_map: The network's map.
    """
    lane = str(sim.vehicle.getLaneID(ego))
    if lane.startswith(":"):  # inside a junction: its lane and where it leads
        normal = [lane, *(to for to, _ in _next(sim, lane)[:1])]
    else:
        best = next((b for b in sim.vehicle.getBestLanes(ego) if b[0] == lane), None)
        normal = [lane, *(str(x) for x in best[5] if x != lane)] if best is not None else [lane]
    route = [normal[0]]
    for a, b in zip(normal, normal[1:]):
        route += [*_between(sim, a, b), b]
    out = []
    for lid in route:
        if lid not in lane_map.lanes:
            break
        out.append(lid)
    return tuple(out)
