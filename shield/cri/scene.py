"""The scene a CRI assessment reads: the ego, the objects around it, and the road.

Conventions (the project's JSON contract):

* World frame in metres [m] and metres per second [m/s]; headings in radians [rad], measured in
  the rotational sense of ``atan2(y, x)``.
* The ego frame's longitudinal axis is the ego heading, its lateral axis the heading plus 90
  degrees in that same sense. Relative position and velocity are object minus ego, the ego's
  velocity being ``speed * (cos h, sin h)``.
* In highway-env the y axis points to the right of a car driving along +x, so there a positive
  lateral offset (and a positive bearing) is on the ego's *right*.

A :class:`Scene` is validated once when it is built (finite numbers, positive speed limit,
``lanes >= 1``, positive sizes); the risk functions then trust it. A :class:`SceneBatch` holds
B scenes of up to N objects each, padded, with a boolean mask.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shield.cri.checks import SceneError, is_finite_number
from shield.cri.lanes import Lane, LaneMap

OBJECT_FIELDS = ("x", "y", "heading", "vx", "vy", "length", "width")


def _finite(name: str, value: Any) -> float:
    if not is_finite_number(value):
        raise SceneError(name, f"must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Ego:
    """The ego vehicle.

    Attributes:
        x: Position along the world x axis [m].
        y: Position along the world y axis [m].
        heading: Heading [rad], atan2 sense.
        speed: Speed along the heading [m/s].
        length: Body length [m].
        width: Body width [m].
    """

    x: float
    y: float
    heading: float
    speed: float
    length: float = 5.0
    width: float = 2.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "heading", "speed", "length", "width"):
            object.__setattr__(self, name, _finite(f"ego.{name}", getattr(self, name)))
        for name in ("length", "width"):
            if getattr(self, name) <= 0:
                raise SceneError(f"ego.{name}", f"must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Road:
    """The road at the ego.

    Attributes:
        speed_limit: Speed limit of the ego's lane [m/s], > 0.
        lanes: Number of lanes of the ego's road (all lanes of its carriageway), >= 1.
        lane_width: Lane width [m], > 0.
    """

    speed_limit: float
    lanes: int
    lane_width: float = 4.0

    def __post_init__(self) -> None:
        limit = _finite("road.speed_limit", self.speed_limit)
        if limit <= 0:
            raise SceneError("road.speed_limit", f"must be > 0, got {limit!r}")
        object.__setattr__(self, "speed_limit", limit)
        lanes = _finite("road.lanes", self.lanes)
        if lanes < 1 or lanes != int(lanes):
            raise SceneError("road.lanes", f"must be an integer >= 1, got {self.lanes!r}")
        object.__setattr__(self, "lanes", int(lanes))
        width = _finite("road.lane_width", self.lane_width)
        if width <= 0:
            raise SceneError("road.lane_width", f"must be > 0, got {width!r}")
        object.__setattr__(self, "lane_width", width)


def _as_column(name: str, values: Any, n: int | None) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if n is not None and arr.shape[0] != n:
        raise SceneError(f"objects.{name}", f"has {arr.shape[0]} values, expected {n}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SceneError(f"objects[{i}].{name}", f"must be a finite number, got {arr[i]!r}")
    return arr


@dataclass(frozen=True)
class Objects:
    """N surrounding objects as arrays of shape (N,), world frame.

    Attributes:
        x: Positions along x [m].
        y: Positions along y [m].
        heading: Headings [rad].
        vx: Velocities along x [m/s].
        vy: Velocities along y [m/s].
        length: Body lengths [m], > 0.
        width: Body widths [m], > 0.
        ids: One identifier per object (any JSON-able value), for reporting.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    length: np.ndarray
    width: np.ndarray
    ids: tuple = field(default=())
    state: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.x).reshape(-1).shape[0]
        try:
            state = np.array([getattr(self, k) for k in OBJECT_FIELDS], dtype=float).reshape(7, n)
        except (ValueError, TypeError):
            state = None
        if state is None or not np.isfinite(state).all():
            # slow path, only to name the bad field
            state = np.empty((len(OBJECT_FIELDS), n))
            for k, name in enumerate(OBJECT_FIELDS):
                state[k] = _as_column(name, getattr(self, name), n)
        self._adopt(state, self.ids)

    @classmethod
    def from_state(cls, state: np.ndarray, ids: Sequence[Any] = ()) -> Objects:
        """Build from one (7, N) array whose rows are :data:`OBJECT_FIELDS` (copied, validated).

        The same objects as ``Objects(*state, ids=ids)``, without stacking the rows again.
        """
        arr = np.array(state, dtype=float)
        if arr.ndim != 2 or arr.shape[0] != len(OBJECT_FIELDS):
            raise SceneError("objects.state", f"must have shape (7, N), got {arr.shape}")
        if not np.isfinite(arr).all():
            x, y, heading, vx, vy, length, width = arr
            return cls(x, y, heading, vx, vy, length, width, tuple(ids))  # it names the bad field
        obj = object.__new__(cls)
        obj._adopt(arr, ids)
        return obj

    def _adopt(self, state: np.ndarray, ids: Sequence[Any]) -> None:
        """Take a finite (7, N) array as the objects' state: views, sizes and ids checked."""
        n = state.shape[1]
        state.setflags(write=False)
        # one (7, N) array; the named fields are read-only views of its rows
        object.__setattr__(self, "state", state)
        for k, name in enumerate(OBJECT_FIELDS):
            object.__setattr__(self, name, state[k])
        if (state[5:] <= 0).any():  # rows 5, 6: length, width; one test, then name the bad one
            for name in ("length", "width"):
                arr = getattr(self, name)
                bad = arr <= 0
                if bad.any():
                    i = int(np.flatnonzero(bad)[0])
                    raise SceneError(f"objects[{i}].{name}", f"must be > 0, got {arr[i]!r}")
        ids = tuple(ids) if len(ids) else tuple(range(n))
        if len(ids) != n:
            raise SceneError("objects.id", f"has {len(ids)} ids for {n} objects")
        object.__setattr__(self, "ids", ids)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @classmethod
    def empty(cls) -> Objects:
        """No objects."""
        z = np.zeros(0)
        return cls(z, z, z, z, z, z, z, ())

    @classmethod
    def from_records(cls, records: Sequence[dict[str, Any]]) -> Objects:
        """Build from dicts with the JSON contract's keys; length/width default to 5 m / 2 m."""
        cols: dict[str, list[float]] = {k: [] for k in OBJECT_FIELDS}
        ids = []
        for i, rec in enumerate(records):
            if not isinstance(rec, dict):
                raise SceneError(f"objects[{i}]", f"must be an object, got {rec!r}")
            for k in OBJECT_FIELDS:
                if k in ("length", "width") and k not in rec:
                    v = 5.0 if k == "length" else 2.0
                elif k not in rec:
                    raise SceneError(f"objects[{i}].{k}", "is missing")
                else:
                    v = _finite(f"objects[{i}].{k}", rec[k])
                cols[k].append(v)
            ids.append(rec.get("id", i))
        if not records:
            return cls.empty()
        return cls(**{k: np.array(v) for k, v in cols.items()}, ids=tuple(ids))


@dataclass(frozen=True)
class Scene:
    """One scene: the ego, its objects and its road; optionally the map and the sight distance.

    Attributes:
        ego: The ego vehicle.
        road: The road at the ego.
        objects: The other road users.
        time: When the scene was observed [s] (any fixed origin), or None when the provider
            does not know; the shield's object permanence and rate limits use it.
        lane_map: The lanes around the ego and the ego's own route (:mod:`shield.cri.lanes`),
            or None; the shield's prediction follows lanes where it is given. The CRI does not
            read it.
        sight: The perception range [m] (how far the provider can see objects), > 0, or None
            for unlimited; the shield keeps its stopping distance within it.
    """

    ego: Ego
    road: Road
    objects: Objects = field(default_factory=Objects.empty)
    time: float | None = None
    lane_map: LaneMap | None = None
    sight: float | None = None

    def __post_init__(self) -> None:
        if self.time is not None:
            object.__setattr__(self, "time", _finite("time", self.time))
        if self.sight is not None:
            sight = _finite("sight", self.sight)
            if sight <= 0:
                raise SceneError("sight", f"must be > 0 [m] or None, got {sight!r}")
            object.__setattr__(self, "sight", sight)
        if self.lane_map is not None and not isinstance(self.lane_map, LaneMap):
            raise SceneError("lane_map", f"must be a LaneMap or None, got {type(self.lane_map).__name__}")
        if not isinstance(self.ego, Ego):
            raise SceneError("ego", f"must be an Ego, got {type(self.ego).__name__}")
        if not isinstance(self.road, Road):
            raise SceneError("road", f"must be a Road, got {type(self.road).__name__}")
        if not isinstance(self.objects, Objects):
            raise SceneError("objects", f"must be Objects, got {type(self.objects).__name__}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scene:
        """Build a scene from the JSON contract (``params`` is ignored here)."""
        if not isinstance(data, dict):
            raise SceneError("scene", f"must be a JSON object, got {type(data).__name__}")
        for key in ("ego", "road"):
            if key not in data:
                raise SceneError(key, "is missing")
            if not isinstance(data[key], dict):
                raise SceneError(key, f"must be an object, got {data[key]!r}")
        e, r = data["ego"], data["road"]
        for k in ("x", "y", "heading", "speed"):
            if k not in e:
                raise SceneError(f"ego.{k}", "is missing")
        if "speed_limit" not in r:
            raise SceneError("road.speed_limit", "is missing")
        if "lanes" not in r:
            raise SceneError("road.lanes", "is missing")
        ego = Ego(
            x=e["x"],
            y=e["y"],
            heading=e["heading"],
            speed=e["speed"],
            length=e.get("length", 5.0),
            width=e.get("width", 2.0),
        )
        road = Road(speed_limit=r["speed_limit"], lanes=r["lanes"], lane_width=r.get("lane_width", 4.0))
        objs = data.get("objects", [])
        if not isinstance(objs, list):
            raise SceneError("objects", f"must be a list, got {type(objs).__name__}")
        sight = data.get("sight")
        return cls(
            ego=ego,
            road=road,
            objects=Objects.from_records(objs),
            time=data.get("time"),
            lane_map=_map_from_dict(data["lane_map"]) if data.get("lane_map") is not None else None,
            sight=sight,
        )

    def to_dict(self) -> dict[str, Any]:
        """The scene in the JSON contract."""
        o = self.objects
        return {
            "ego": {
                "x": self.ego.x,
                "y": self.ego.y,
                "heading": self.ego.heading,
                "speed": self.ego.speed,
                "length": self.ego.length,
                "width": self.ego.width,
            },
            "road": {
                "speed_limit": self.road.speed_limit,
                "lanes": self.road.lanes,
                "lane_width": self.road.lane_width,
            },
            "objects": [
                {"id": o.ids[i], **{k: float(getattr(o, k)[i]) for k in OBJECT_FIELDS}} for i in range(len(o))
            ],
            **({"time": self.time} if self.time is not None else {}),
            **({"sight": self.sight} if self.sight is not None else {}),
            **({"lane_map": _map_to_dict(self.lane_map)} if self.lane_map is not None else {}),
        }

    def replace_objects(self, objects: Objects) -> Scene:
        """The same scene (ego, road, time, map, sight) with other objects."""
        return Scene(self.ego, self.road, objects, self.time, self.lane_map, self.sight)


def _map_from_dict(data: Any) -> LaneMap:
    """A :class:`LaneMap` from the JSON contract.

    The contract: ``{"lanes": [{id, centre, width, successors, speed_limit}], "ego_route": [ids]}``.
    """
    if not isinstance(data, dict) or not isinstance(data.get("lanes"), list):
        raise SceneError("lane_map", "must be an object with a list 'lanes'")
    lanes = []
    for i, rec in enumerate(data["lanes"]):
        if not isinstance(rec, dict) or "id" not in rec or "centre" not in rec:
            raise SceneError(f"lane_map.lanes[{i}]", "must be an object with 'id' and 'centre'")
        lanes.append(
            Lane(
                id=str(rec["id"]),
                centre=np.asarray(rec["centre"], dtype=float),
                width=rec.get("width", 4.0),
                successors=tuple(rec.get("successors", ())),
                speed_limit=rec.get("speed_limit"),
            )
        )
    return LaneMap.of(lanes, tuple(data.get("ego_route", ())))


def _map_to_dict(m: LaneMap) -> dict[str, Any]:
    """The JSON contract of a :class:`LaneMap`."""
    return {
        "lanes": [
            {
                "id": ln.id,
                "centre": ln.centre.tolist(),
                "width": ln.width,
                "successors": list(ln.successors),
                "speed_limit": ln.speed_limit,
            }
            for ln in m.lanes.values()
        ],
        "ego_route": list(m.ego_route),
    }


@dataclass(frozen=True)
class SceneBatch:
    """B scenes of up to N objects, padded: (B,) arrays for ego and road, (B, N) for objects.

    Padded slots have ``mask == False`` and harmless finite values (zeros, unit sizes).
    """

    ego_x: np.ndarray
    ego_y: np.ndarray
    ego_heading: np.ndarray
    ego_speed: np.ndarray
    ego_length: np.ndarray
    ego_width: np.ndarray
    speed_limit: np.ndarray
    lanes: np.ndarray
    lane_width: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    length: np.ndarray
    width: np.ndarray
    mask: np.ndarray
    state: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = np.asarray(self.ego_x).shape[0]
        for name in (
            "ego_x",
            "ego_y",
            "ego_heading",
            "ego_speed",
            "ego_length",
            "ego_width",
            "speed_limit",
            "lanes",
            "lane_width",
        ):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (b,):
                raise SceneError(name, f"must have shape ({b},), got {arr.shape}")
            if not np.isfinite(arr).all():
                i = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise SceneError(f"{name}[{i}]", f"must be a finite number, got {arr[i]!r}")
            object.__setattr__(self, name, arr)
        mask = np.asarray(self.mask, dtype=bool)
        if mask.ndim != 2 or mask.shape[0] != b:
            raise SceneError("mask", f"must have shape ({b}, N), got {mask.shape}")
        object.__setattr__(self, "mask", mask)
        for name in ("x", "y", "heading", "vx", "vy", "length", "width"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != mask.shape:
                raise SceneError(name, f"must have shape {mask.shape}, got {arr.shape}")
            bad = ~np.isfinite(arr) & mask
            if bad.any():
                i, j = (int(k) for k in np.argwhere(bad)[0])
                raise SceneError(f"{name}[{i}, {j}]", f"must be a finite number, got {arr[i, j]!r}")
            # padded slots: replace whatever is there by harmless finite values
            fill = 1.0 if name in ("length", "width") else 0.0
            object.__setattr__(self, name, np.where(mask, arr, fill))
        if (self.speed_limit <= 0).any():
            i = int(np.flatnonzero(self.speed_limit <= 0)[0])
            raise SceneError(f"speed_limit[{i}]", f"must be > 0, got {self.speed_limit[i]!r}")
        if (self.lanes < 1).any():
            i = int(np.flatnonzero(self.lanes < 1)[0])
            raise SceneError(f"lanes[{i}]", f"must be >= 1, got {self.lanes[i]!r}")
        if (self.lane_width <= 0).any():
            i = int(np.flatnonzero(self.lane_width <= 0)[0])
            raise SceneError(f"lane_width[{i}]", f"must be > 0, got {self.lane_width[i]!r}")
        for name in ("length", "width", "ego_length", "ego_width"):
            arr = getattr(self, name)
            if (arr <= 0).any():
                raise SceneError(name, "must be > 0")
        state = np.stack([getattr(self, k) for k in OBJECT_FIELDS])  # (7, B, N)
        state.setflags(write=False)
        object.__setattr__(self, "state", state)

    @property
    def shape(self) -> tuple[int, int]:
        """(B, N)."""
        return self.mask.shape

    @classmethod
    def from_scenes(cls, scenes: Sequence[Scene], n_max: int | None = None) -> SceneBatch:
        """Pad a list of scenes into one batch (N = the largest object count, or ``n_max``)."""
        b = len(scenes)
        n = max((len(s.objects) for s in scenes), default=0) if n_max is None else n_max
        cols = {k: np.zeros((b, n)) for k in OBJECT_FIELDS}
        cols["length"][:] = 1.0
        cols["width"][:] = 1.0
        mask = np.zeros((b, n), dtype=bool)
        for i, s in enumerate(scenes):
            m = len(s.objects)
            if m > n:
                raise SceneError(f"scenes[{i}].objects", f"has {m} objects, more than N = {n}")
            for k in OBJECT_FIELDS:
                cols[k][i, :m] = getattr(s.objects, k)
            mask[i, :m] = True
        return cls(
            ego_x=np.array([s.ego.x for s in scenes]),
            ego_y=np.array([s.ego.y for s in scenes]),
            ego_heading=np.array([s.ego.heading for s in scenes]),
            ego_speed=np.array([s.ego.speed for s in scenes]),
            ego_length=np.array([s.ego.length for s in scenes]),
            ego_width=np.array([s.ego.width for s in scenes]),
            speed_limit=np.array([s.road.speed_limit for s in scenes]),
            lanes=np.array([float(s.road.lanes) for s in scenes]),
            lane_width=np.array([s.road.lane_width for s in scenes]),
            mask=mask,
            **cols,
        )
