"""Episodes that do not depend on what ran before them in the same process.

highway-env keeps one piece of process-wide state: creating ``intersection-v0`` writes class
attributes of the other vehicles' class (``IDMVehicle.DISTANCE_WANTED = 7``,
``COMFORT_ACC_MAX = 6``, ``COMFORT_ACC_MIN = -3``), so every later env of *any* family in that
process drives with them. Instead of a fresh process per family, a worker restores the vehicle
classes' upper-case class attributes (highway-env's constants) to their import-time values before
every episode: :func:`restore_vehicle_classes`. Worker processes can then be reused by any
family, in any order, and an episode's row is the same whatever ran before it (tested).
"""

from __future__ import annotations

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
