"""Junctions on a lane map: the lanes that cross others, and where the ego's route enters them.

A lane is a *junction lane* when its centreline crosses another lane's centreline at a point
that lies more than ``end_tol`` [m] from both lanes' ends: the turning and straight-on lanes
inside an intersection cross each other there, while lanes that merge, diverge or follow on
(a roundabout's entries and exits, a motorway's ramps, successors) only touch at their ends
and are not junction lanes. The *entry* of a junction along the ego's route is the start of a
junction lane whose predecessor on the route is not one: the stop line, where a driver waits
for crossing traffic instead of inside the junction, in the paths of the other approaches
(``ShieldParams.entry_yield_decel``, :class:`shield.filter.rules.CrossingRule`).

Only the map is read (centrelines and the ego's own route): nothing about other vehicles. The
functions compute afresh; the decision reads them through the map's cached geometry
(:meth:`shield.filter.prediction.MapGeometry.route_entries`).
"""

from __future__ import annotations

import numpy as np

from shield.cri.lanes import LaneMap

__all__ = ["junction_lanes", "route_entries"]

#: Crossing points closer than this to either lane's ends are touches (merges, diverges) [m].
END_TOL = 0.5


def _crossings(c1: np.ndarray, s1: np.ndarray, c2: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Arc lengths (along lane 1, along lane 2) of every crossing of two centrelines, (n, 2)."""
    a1, d1 = c1[:-1], np.diff(c1, axis=0)  # (m1, 2)
    a2, d2 = c2[:-1], np.diff(c2, axis=0)  # (m2, 2)
    den = d1[:, None, 0] * d2[None, :, 1] - d1[:, None, 1] * d2[None, :, 0]  # (m1, m2)
    r = a2[None, :, :] - a1[:, None, :]
    ok = np.abs(den) > 1e-12  # parallel segments never cross (they may overlap: a touch)
    safe = np.where(ok, den, 1.0)
    t = (r[..., 0] * d2[None, :, 1] - r[..., 1] * d2[None, :, 0]) / safe
    u = (r[..., 0] * d1[:, None, 1] - r[..., 1] * d1[:, None, 0]) / safe
    hit = ok & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)
    i, j = np.nonzero(hit)
    along1 = s1[i] + t[i, j] * (s1[i + 1] - s1[i])
    along2 = s2[j] + u[i, j] * (s2[j + 1] - s2[j])
    return np.stack([along1, along2], axis=1)


def junction_lanes(lane_map: LaneMap, end_tol: float = END_TOL) -> frozenset[str]:
    """The ids of the map's junction lanes (module docstring)."""
    lanes = list(lane_map.lanes.values())
    lo = np.array([ln.centre.min(axis=0) for ln in lanes])
    hi = np.array([ln.centre.max(axis=0) for ln in lanes])
    out: set[str] = set()
    for i, a in enumerate(lanes):
        # only lanes whose bounding boxes overlap can cross
        near = np.flatnonzero((lo[i + 1 :] <= hi[i]).all(axis=1) & (hi[i + 1 :] >= lo[i]).all(axis=1))
        for j in near + i + 1:
            b = lanes[j]
            x = _crossings(a.centre, a.s, b.centre, b.s)
            inner = (
                (x[:, 0] > end_tol)
                & (x[:, 0] < a.length - end_tol)
                & (x[:, 1] > end_tol)
                & (x[:, 1] < b.length - end_tol)
            )
            if inner.any():
                out.update((a.id, b.id))
    return frozenset(out)


def route_entries(
    lane_map: LaneMap, route: tuple[str, ...], junction: frozenset[str] | None = None
) -> np.ndarray:
    """Arc lengths [m] along the joined route (``MapGeometry.route``) where it enters a junction.

    The start of each junction lane of ``route`` whose predecessor on the route is not one
    (the first lane of the route counts as entered already). Ascending, read-only.

    Args:
        lane_map: The map.
        route: Lane ids of the route, in order.
        junction: The map's :func:`junction_lanes`, where already known (else computed).
    """
    junction = junction_lanes(lane_map) if junction is None else junction
    lanes = lane_map.lanes
    starts, s = [], 0.0
    for k, lid in enumerate(route):
        if k:
            prev = lanes[route[k - 1]]
            jump = float(np.hypot(*(lanes[lid].centre[0] - prev.centre[-1])))
            s += prev.length + (jump if jump >= 1e-6 else 0.0)  # as joined_polyline joins them
            if lid in junction and route[k - 1] not in junction:
                starts.append(s)
    got = np.asarray(starts, dtype=float)
    got.setflags(write=False)
    return got
