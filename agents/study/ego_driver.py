"""Who drives the ego in a study run: the PPO policies, or highway-env's IDM/MOBIL driver.

``cri-shield evaluate --ego-driver idm`` replaces every condition's learned policy with
:class:`IDMDriver`, a non-learned reference driver (issue 19): the shield then filters the
meta-actions of a driver nobody trained, through the same wrapper stack as a PPO policy's.

The driver decides as highway-env's own :class:`~highway_env.vehicle.behavior.IDMVehicle` does,
on the ground truth of the road (it is the driver, not the shield: the shield still sees only
the perceived scene):

* **lane** (MOBIL): a shadow IDMVehicle at the ego's state, put in the ego's place on the road,
  runs ``change_lane_policy`` once per decision; a target lane other than the ego's is
  ``LANE_LEFT`` / ``LANE_RIGHT`` (lane ids grow to the right in highway-env), where the env's
  action space has lane changes. Not on ``two-way-v0`` (:data:`NO_LANE_CHANGE`): MOBIL takes
  an oncoming car in the passing lane for a leader driving its way (highway-env's own
  two-way drivers do not change lanes either);
* **speed** (IDM): the shadow's IDM acceleration ``a`` [m/s^2] towards the ego's highest
  trackable speed, against the leader in the ego's lane (and in the target lane while changing),
  as a meta-action: ``FASTER`` when ``a > deadband``, ``SLOWER`` when ``a < -deadband``, else
  ``IDLE`` (``deadband`` 0.5 m/s^2 by default). The meta-actions move the target speed in steps
  of 5 m/s (highway-env's default target speeds), which the ego's speed controller tracks within
  about a second: the nearest-speed choice ``v + a T`` would never leave a step once IDM's
  comfortable acceleration (at most 3 m/s^2) is less than half a step per decision.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from shield.cri.enums import StrEnum


class EgoDriver(StrEnum):
    """The ego's driver in a study run (``--ego-driver``)."""

    PPO = "ppo"  # each condition's learned policy (models/)
    IDM = "idm"  # highway-env's IDM/MOBIL, the same for every condition


@runtime_checkable
class EnvBound(Protocol):
    """A driver that decides on the episode's env itself; bound after every ``reset``."""

    def bind(self, env: Any) -> None:
        """Drive the ego of ``env`` from now on."""


#: The IDM acceleration below which the driver keeps its target speed [m/s^2].
DEADBAND = 0.5

#: Envs on which the driver keeps its lane (see the module docstring).
NO_LANE_CHANGE = frozenset({"two-way-v0"})

#: The name under which a run's settings record the IDM driver (in place of a model name).
IDM_MODEL = "highway_env_idm_mobil"


def idm_fingerprint() -> str:
    """What the IDM driver's rows depend on: highway-env's version and its IDM/MOBIL constants."""
    import hashlib
    from importlib.metadata import version

    from highway_env.vehicle.behavior import IDMVehicle

    names = (
        "ACC_MAX",
        "COMFORT_ACC_MAX",
        "COMFORT_ACC_MIN",
        "DISTANCE_WANTED",
        "TIME_WANTED",
        "DELTA",
        "POLITENESS",
        "LANE_CHANGE_MIN_ACC_GAIN",
        "LANE_CHANGE_MAX_BRAKING_IMPOSED",
        "LANE_CHANGE_DELAY",
    )
    text = f"highway-env {version('highway-env')} " + " ".join(f"{n}={getattr(IDMVehicle, n)}" for n in names)
    return "builtin:" + hashlib.sha256(text.encode()).hexdigest()


class IDMDriver:
    """highway-env's IDM/MOBIL as a policy with SB3's ``predict`` over meta-actions.

    Call :meth:`bind` with the episode's env after each ``reset``; ``predict`` ignores the
    observation and decides on the bound env's road.
    """

    def __init__(self, deadband: float = DEADBAND) -> None:
        if not (isinstance(deadband, int | float) and np.isfinite(deadband) and deadband >= 0):
            raise ValueError(f"IDMDriver: deadband must be a finite number >= 0 [m/s^2], got {deadband!r}")
        self.deadband = float(deadband)
        self._env: Any = None
        self._lane_changes = True

    def bind(self, env: Any) -> None:
        """Drive the ego of ``env`` (any wrapper of a highway-env env with meta-actions).

        Raises:
            ValueError: The env's actions are not highway-env's discrete meta-actions.
        """
        base = env.unwrapped
        indexes = getattr(getattr(base, "action_type", None), "actions_indexes", None)
        if not isinstance(indexes, dict) or not {"FASTER", "SLOWER", "IDLE"} <= set(indexes):
            raise ValueError(
                f"IDMDriver: env {base.spec.id if base.spec else base!r} has no discrete meta-actions "
                "(FASTER / IDLE / SLOWER)"
            )
        self._env = base
        self._lane_changes = base.spec is None or base.spec.id not in NO_LANE_CHANGE

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The meta-action index IDM/MOBIL chooses now (the observation is not used)."""
        if self._env is None:
            raise RuntimeError("IDMDriver.predict before bind(env)")
        indexes = self._env.action_type.actions_indexes
        lane, accel = self._decide(self._env.vehicle, self._env.road, self._lane_changes)
        if lane is not None and lane in indexes:
            return np.array(indexes[lane]), None
        return np.array(indexes[speed_action(accel, self.deadband)]), None

    @staticmethod
    def _decide(ego: Any, road: Any, lane_changes: bool) -> tuple[str | None, float]:
        """(``LANE_LEFT`` / ``LANE_RIGHT`` or None, IDM acceleration [m/s^2]) for the ego."""
        from highway_env.vehicle.behavior import IDMVehicle

        shadow = IDMVehicle.create_from(ego)
        shadow.target_speed = float(np.max(ego.target_speeds))
        shadow.timer = 2 * IDMVehicle.LANE_CHANGE_DELAY  # past the delay: MOBIL decides at every decision
        i = road.vehicles.index(ego)
        road.vehicles[i] = shadow  # the shadow stands in for the ego: no neighbour at gap 0
        try:
            if lane_changes:
                shadow.change_lane_policy()
            accel = _idm_accel(shadow, road, shadow.lane_index)
            if shadow.target_lane_index != shadow.lane_index:
                accel = min(accel, _idm_accel(shadow, road, shadow.target_lane_index))
        finally:
            road.vehicles[i] = ego
        lane = None
        if shadow.target_lane_index != ego.lane_index:
            lane = "LANE_LEFT" if shadow.target_lane_index[2] < ego.lane_index[2] else "LANE_RIGHT"
        return lane, float(np.clip(accel, -IDMVehicle.ACC_MAX, IDMVehicle.ACC_MAX))


def _idm_accel(shadow: Any, road: Any, lane_index: Any) -> float:
    front, rear = road.neighbour_vehicles(shadow, lane_index)
    return float(shadow.acceleration(ego_vehicle=shadow, front_vehicle=front, rear_vehicle=rear))


def speed_action(accel: float, deadband: float = 0.5) -> str:
    """``FASTER`` / ``SLOWER`` / ``IDLE`` for an IDM acceleration ``accel`` [m/s^2]."""
    if accel > deadband:
        return "FASTER"
    if accel < -deadband:
        return "SLOWER"
    return "IDLE"
