"""highway-env's road network as a :class:`shield.cri.lanes.LaneMap` (built once per network).

Every lane ``(from, to, index)`` of ``road.network.graph`` becomes a :class:`~shield.cri.lanes.Lane`
with id ``"from>to>index"``: its centreline sampled from ``lane.position(s, 0)`` (a straight
lane's two ends; every ``step_m`` metres along a curved one), its width at the start, its speed
limit, and as successors the lanes of the roads leaving ``to`` whose start lies within
``join_m`` of its end (the lanes a vehicle can geometrically continue on: the turns of a
junction, a roundabout's ring and exits, the next stretch of the road).

The ego's route is the ego's own plan (``vehicle.route``, set by the env's ``plan_route_to``),
from its current lane on; where an entry leaves the lane index open, the lane of that road
starting nearest the previous lane's end. Other vehicles' routes are never read.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from shield.cri.lanes import Lane, LaneMap

__all__ = ["ego_route", "lane_id", "network_map"]

_CACHE: weakref.WeakKeyDictionary[Any, LaneMap] = weakref.WeakKeyDictionary()


def lane_id(index: tuple[Any, Any, Any]) -> str:
    """The map id of a highway-env lane index ``(from, to, i)``."""
    return f"{index[0]}>{index[1]}>{index[2]}"


def _centre(lane: Any, step_m: float) -> np.ndarray:
    length = float(lane.length)
    n = 2 if type(lane).__name__ == "StraightLane" else max(2, math.ceil(length / step_m) + 1)
    s = np.linspace(0.0, length, n)
    pts = np.array([lane.position(float(si), 0.0) for si in s], dtype=float)
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6])
    return pts[keep]


def _build(network: Any, step_m: float, join_m: float) -> LaneMap:
    raw: dict[str, tuple[Any, np.ndarray, tuple[Any, Any, Any]]] = {}
    for a, tos in network.graph.items():
        for b, lanes in tos.items():
            for i, lane in enumerate(lanes):
                c = _centre(lane, step_m)
                if c.shape[0] >= 2:
                    raw[lane_id((a, b, i))] = (lane, c, (a, b, i))
    out = []
    for lid, (lane, c, (_, b, _)) in raw.items():
        end = c[-1]
        succ = [
            nid
            for nid, (_, nc, (na, _, _)) in raw.items()
            if na == b and float(np.hypot(*(nc[0] - end))) <= join_m
        ]
        limit = getattr(lane, "speed_limit", None)
        out.append(
            Lane(
                id=lid,
                centre=c,
                width=float(lane.width_at(0.0)),
                successors=tuple(succ),
                speed_limit=float(limit) if limit else None,
            )
        )
    return LaneMap.of(out)


def network_map(network: Any, step_m: float = 2.0, join_m: float = 1.0) -> LaneMap:
    """The lanes of a highway-env ``RoadNetwork`` (cached per network object; no ego route).

    Args:
        network: ``env.unwrapped.road.network``.
        step_m: Sampling step along curved lanes [m].
        join_m: Largest gap between a lane's end and a successor's start [m].
    """
    m = _CACHE.get(network)
    if m is None:
        m = _CACHE[network] = _build(network, step_m, join_m)
    return m


def ego_route(vehicle: Any, lane_map: LaneMap) -> tuple[str, ...]:
    """The ego's planned route as lane ids of ``lane_map``, from its current lane on."""
    current = tuple(vehicle.lane_index)
    ids = [lane_id(current)]
    prev = lane_map.lanes.get(ids[0])
    if prev is None:
        return ()
    for entry in getattr(vehicle, "route", None) or ():
        a, b, i = entry
        if (a, b) == current[:2]:
            continue
        if i is None:
            cands = [ln for lid, ln in lane_map.lanes.items() if lid.startswith(f"{a}>{b}>")]
            if not cands:
                break
            end = prev.centre[-1]
            nxt = min(cands, key=lambda ln: float(np.hypot(*(ln.centre[0] - end))))
        else:
            found = lane_map.lanes.get(lane_id((a, b, i)))
            if found is None:
                break
            nxt = found
        if nxt.id not in prev.successors:
            break
        ids.append(nxt.id)
        prev = nxt
    return tuple(ids)
