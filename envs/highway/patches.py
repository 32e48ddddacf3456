"""Every patch cri-shield puts on highway-env's objects, each with its install and its removal.

Nothing else in the project assigns to a highway-env object's attributes (or class attributes);
the modules that need a patch call these:

==========================  ================================  ===================================
patch                       install                           remove
==========================  ================================  ===================================
the ego's ``act``           :func:`install_ego_act`           :func:`remove_ego_act`
  (the per-frame hook of ``envs.highway.actions.HighwayActions``, see
  :mod:`shield.wrappers.shield` for the per-frame control path)
the road's ``step``         :func:`install_road_recorder`     :func:`remove_road_recorder`
  (``envs.factory.SimRecorder``: the ego's speed and position after every simulation step)
the ego's target speeds     :meth:`ExtendedSpeeds.install`    :meth:`ExtendedSpeeds.remove`
  (``envs.factory.ExtendedSpeedsWrapper``: the braking-authority ablation)
vehicle class constants     :func:`snapshot_vehicle_classes`  :func:`restore_vehicle_classes`
  (undoes what creating ``intersection-v0`` writes into the vehicle classes)
a road user's tracking id   :func:`track_id`                  (lives and dies with the object)
  (``envs.highway.provider``: ids that follow objects from one tick to the next)
==========================  ================================  ===================================

Episodes that do not depend on what ran before them in the same process: highway-env keeps one
piece of process-wide state. Creating ``intersection-v0`` writes class attributes of the other
vehicles' class (``IDMVehicle.DISTANCE_WANTED = 7``, ``COMFORT_ACC_MAX = 6``,
``COMFORT_ACC_MIN = -3``), so every later env of *any* family in that process drives with them.
Instead of a fresh process per family, a worker restores the vehicle classes' upper-case class
attributes (highway-env's constants) to their import-time values before every episode
(:func:`restore_vehicle_classes`). Worker processes can then be reused by any family, in any
order, and an episode's row is the same whatever ran before it (tested).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

# ---- the ego's act: the per-frame hook -----------------------------------------------------------


def install_ego_act(vehicle: Any, hook: Any) -> None:
    """Make ``hook`` the vehicle's ``act`` (an instance attribute over the class's method)."""
    vehicle.act = hook


def remove_ego_act(vehicle: Any, hook: Any) -> None:
    """Give the vehicle its own ``act`` back, if ``hook`` is still the installed one."""
    if vehicle.__dict__.get("act") is hook:
        del vehicle.act


# ---- the road's step: the ego recorder -----------------------------------------------------------


class RecordingStep:
    """Replaces ``road.step``: the road's own step, then the ego's speed and position.

    After each record it calls every callable of ``observers`` (no argument), in order. A plain
    class (not a closure), so a recording env pickles.
    """

    def __init__(
        self, road: Any, ego: Any, speeds: list, positions: list, observers: list | None = None
    ) -> None:
        self.road, self.ego, self.speeds, self.positions = road, ego, speeds, positions
        self.observers = [] if observers is None else observers

    def __call__(self, dt: float) -> None:
        """One simulation step of the road, then one record, then the observers."""
        type(self.road).step(self.road, dt)
        self.speeds.append(float(self.ego.speed))
        self.positions.append((float(self.ego.position[0]), float(self.ego.position[1])))
        for observe in self.observers:
            observe()


def install_road_recorder(
    road: Any, ego: Any, speeds: list, positions: list, observers: list | None = None
) -> RecordingStep:
    """Record ``ego``'s speed [m/s] and position [m] into the lists after every ``road.step``.

    ``observers`` (a list the caller may fill later) are called after every record.
    """
    step = RecordingStep(road, ego, speeds, positions, observers)
    road.step = step
    return step


def remove_road_recorder(road: Any) -> None:
    """Give the road its own ``step`` back (nothing if no recorder is installed)."""
    if isinstance(road.__dict__.get("step"), RecordingStep):
        del road.step


# ---- the ego's target speeds: the braking-authority ablation -----------------------------------


class ExtendedSpeeds:
    """Braking authority without CRI (the study's ablation): the ego's speed grid extended down.

    ``target_speeds`` [20, 25, 30] with step 5 becomes [0, 5, ..., 30], so the policy's own
    SLOWER can take the ego below 20 m/s. Installed at every reset (a new ego vehicle).

    Args:
        floor: The lowest target speed [m/s].
    """

    def __init__(self, floor: float = 0.0) -> None:
        self.floor = float(floor)
        self._saved: tuple[Any, Any] | None = None

    def install(self, env: Any) -> None:
        """Extend the ego's target speeds (highway-env MDPVehicle)."""
        ego: Any = getattr(env.unwrapped, "vehicle", None)  # highway-env's MDPVehicle (untyped)
        speeds = getattr(ego, "target_speeds", None)
        if speeds is None or len(speeds) < 2:
            return
        s = np.asarray(speeds, dtype=float)
        step = float(s[1] - s[0])
        if step <= 0 or s[0] <= self.floor:
            return
        self._saved = (ego, speeds)
        low = np.arange(s[0] - step, self.floor - 1e-9, -step)[::-1]
        ego.target_speeds = np.concatenate([low, s])
        ego.speed_index = int(ego.speed_to_index(ego.target_speed))

    def remove(self) -> None:
        """Give the extended vehicle its own target speeds back (the speed index re-read)."""
        if self._saved is None:
            return
        ego, speeds = self._saved
        ego.target_speeds = speeds
        ego.speed_index = int(ego.speed_to_index(ego.target_speed))
        self._saved = None


# ---- vehicle class constants: episodes independent of what ran before ---------------------------

_MISSING = object()
_SAVED: dict[type, dict[str, object]] = {}


def _vehicle_classes() -> list[type]:
    """Every class derived from highway-env's RoadObject (vehicles, obstacles), depth first."""
    from highway_env.vehicle.objects import RoadObject

    out, todo = [], [RoadObject]
    while todo:
        cls = todo.pop()
        out.append(cls)
        todo.extend(cls.__subclasses__())
    return out


def _constants(cls: type) -> dict[str, object]:
    return {k: v for k, v in vars(cls).items() if k.isupper()}


def snapshot_vehicle_classes() -> int:
    """Record the constants of every vehicle class not recorded yet; returns how many classes."""
    import highway_env.vehicle.behavior  # noqa: F401 - the IDM / linear classes are subclasses
    import highway_env.vehicle.controller  # noqa: F401

    for cls in _vehicle_classes():
        if cls not in _SAVED:
            _SAVED[cls] = _constants(cls)
    return len(_SAVED)


def restore_vehicle_classes() -> int:
    """Put every recorded class constant back, drop any added since; returns how many changed.

    The first call in a process records them (call it before the process creates any env: a
    worker calls it before every episode, the first time in a fresh process).
    """
    snapshot_vehicle_classes()
    changed = 0
    for cls, saved in _SAVED.items():
        for k, v in saved.items():
            if vars(cls).get(k, _MISSING) is not v:
                setattr(cls, k, v)
                changed += 1
        for k in [k for k in vars(cls) if k.isupper() and k not in saved]:
            delattr(cls, k)
            changed += 1
    return changed


# ---- a road user's tracking id --------------------------------------------------------------------

_NEXT_ID = itertools.count(1)


def track_id(obj: Any) -> int:
    """The road user's tracking id: a number given the first time it is seen, kept on it.

    One per road user, never reused (a perceived copy carries its original's), so that the
    shield follows objects from one control tick to the next; not ``id()``, which a new vehicle
    may inherit from a removed one depending on what the process ran before.
    """
    tid = obj.__dict__.get("_cri_track_id")
    if tid is None:
        tid = obj._cri_track_id = next(_NEXT_ID)
    return tid
