"""The map a scene may carry: lanes (centrelines, widths, successors) and the ego's own route.

A :class:`LaneMap` is optional in a :class:`~shield.cri.scene.Scene` (``Scene.lane_map``): a
provider that knows the road network fills it (highway-env's from its road network, SUMO's from
its net); a generic env leaves it out, and the shield then predicts other road users at constant
velocity and constant turn rate only (``shield.filter.prediction``). The CRI itself never reads
the map: the paper's index is computed from the objects alone.

Conventions:

* Centrelines are polylines of M >= 2 points ``(x, y)`` in the scene's world frame [m], ordered
  in the lane's direction of travel; consecutive points are distinct.
* ``successors`` are the ids of the lanes a road user can take at the lane's end (the turns of a
  junction, a roundabout's ring and its exits, the next stretch of the same lane). Every
  successor must be a lane of the map; a lane at the map's edge has none.
* ``ego_route`` is the ego's own planned route, as lane ids from the lane it drives now, where
  the env defines one (empty: unknown). Only the ego's own route may be given: never another
  road user's route, target lane or controller state (a perception stack does not have them).

The arc length along each centreline, ``Lane.s`` [m] (from 0 at its first point), is computed
once when the lane is built.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from shield.cri.checks import SceneError, is_finite_number

__all__ = ["Lane", "LaneMap"]


@dataclass(frozen=True)
class Lane:
    """One lane of the map.

    Attributes:
        id: The lane's id (unique in its map).
        centre: Centreline, shape (M, 2), M >= 2, world frame [m], in the direction of travel.
        width: Lane width [m], > 0.
        successors: Ids of the lanes that can follow this one.
        speed_limit: The lane's speed limit [m/s], or None where unknown.
        s: Arc length of each centreline point [m], shape (M,) (computed).
        length: The lane's length [m] (computed).
    """

    id: str
    centre: np.ndarray
    width: float = 4.0
    successors: tuple[str, ...] = ()
    speed_limit: float | None = None
    s: np.ndarray = field(init=False, repr=False, compare=False)
    length: float = field(init=False, compare=False)

    def __post_init__(self) -> None:
        name = f"lane_map.lanes[{self.id!r}]"
        if not isinstance(self.id, str) or not self.id:
            raise SceneError("lane_map.lanes.id", f"must be a non-empty string, got {self.id!r}")
        c = np.asarray(self.centre, dtype=float)
        if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 2:
            raise SceneError(f"{name}.centre", f"must have shape (M >= 2, 2), got {c.shape}")
        if not np.isfinite(c).all():
            raise SceneError(f"{name}.centre", "must hold finite numbers")
        seg = np.hypot(*np.diff(c, axis=0).T)
        if (seg <= 1e-9).any():
            k = int(np.flatnonzero(seg <= 1e-9)[0]) + 1
            raise SceneError(f"{name}.centre", f"has repeated point {k}")
        if not is_finite_number(self.width) or self.width <= 0:
            raise SceneError(f"{name}.width", f"must be a number > 0, got {self.width!r}")
        if self.speed_limit is not None and (not is_finite_number(self.speed_limit) or self.speed_limit <= 0):
            raise SceneError(f"{name}.speed_limit", f"must be None or a number > 0, got {self.speed_limit!r}")
        c.setflags(write=False)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        s.setflags(write=False)
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "width", float(self.width))
        object.__setattr__(self, "successors", tuple(str(x) for x in self.successors))
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "length", float(s[-1]))


@dataclass(frozen=True)
class LaneMap:
    """The lanes around the ego and the ego's own route.

    Attributes:
        lanes: The lanes, by id (built from a sequence of :class:`Lane`).
        ego_route: Lane ids of the ego's planned route, from its current lane (empty: unknown).
    """

    lanes: Mapping[str, Lane]
    ego_route: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lanes = self.lanes
        if not isinstance(lanes, Mapping):
            lanes = _by_id(lanes)
        for lid, lane in lanes.items():
            if not isinstance(lane, Lane):
                raise SceneError(f"lane_map.lanes[{lid!r}]", f"must be a Lane, got {type(lane).__name__}")
            for nxt in lane.successors:
                if nxt not in lanes:
                    raise SceneError(f"lane_map.lanes[{lid!r}].successors", f"names unknown lane {nxt!r}")
        route = tuple(str(x) for x in self.ego_route)
        for lid in route:
            if lid not in lanes:
                raise SceneError("lane_map.ego_route", f"names unknown lane {lid!r}")
        object.__setattr__(self, "lanes", lanes if isinstance(lanes, dict) else dict(lanes))
        object.__setattr__(self, "ego_route", route)

    @classmethod
    def of(cls, lanes: Sequence[Lane], ego_route: Sequence[str] = ()) -> LaneMap:
        """A map of ``lanes`` (a sequence) and the ego's route."""
        return cls(_by_id(lanes), tuple(ego_route))

    def with_route(self, ego_route: Sequence[str]) -> LaneMap:
        """The same lanes (the same mapping, not checked again) with another ego route.

        Providers keep one map per network and give each scene the ego's route of the moment.
        """
        route = tuple(str(x) for x in ego_route)
        for lid in route:
            if lid not in self.lanes:
                raise SceneError("lane_map.ego_route", f"names unknown lane {lid!r}")
        m = object.__new__(LaneMap)
        object.__setattr__(m, "lanes", self.lanes)
        object.__setattr__(m, "ego_route", route)
        return m

    def __len__(self) -> int:
        return len(self.lanes)


def _by_id(lanes: Sequence[Lane]) -> dict[str, Lane]:
    out: dict[str, Lane] = {}
    for i, lane in enumerate(lanes):
        if not isinstance(lane, Lane):
            raise SceneError(f"lane_map.lanes[{i}]", f"must be a Lane, got {type(lane).__name__}")
        if lane.id in out:
            raise SceneError(f"lane_map.lanes[{i}].id", f"repeats lane id {lane.id!r}")
        out[lane.id] = lane
    return out
