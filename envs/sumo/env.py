"""A gymnasium env over libsumo: the ego on a seeded multi-lane motorway."""

from __future__ import annotations

import math
import shutil
import tempfile
import weakref
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.sumo.network import INSTALL_HINT, SumoNotInstalledError, motorway_net, sumo_binary
from envs.sumo.routes import EGO_ID, Traffic, write_routes

#: The discrete meta-actions, in highway-env's order.
META_ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
#: What each meta-action asks for [m/s^2].
META_ACCELERATIONS = {"LANE_LEFT": 0.0, "IDLE": 0.0, "LANE_RIGHT": 0.0, "FASTER": 2.0, "SLOWER": -4.0}
#: The continuous action's acceleration at -1 and +1 [m/s^2].
ACCEL_LIMITS = (-6.0, 3.0)
#: Observation normalisation (highway-env's Kinematics style): x [m] and velocities [m/s]; y by the
#: carriageway's width.
X_RANGE, V_RANGE = 100.0, 40.0
FEATURES = ("presence", "x", "y", "vx", "vy")

# libsumo holds one simulation per process: the env that has it open
_OWNER: weakref.ref | None = None


def _libsumo() -> Any:
    try:
        import libsumo
    except ImportError as e:
        raise SumoNotInstalledError(f"libsumo is not installed; {INSTALL_HINT}") from e
    return libsumo


def heading_of(angle_deg: float) -> float:
    """SUMO's angle (degrees, clockwise from north) -> heading [rad], atan2 sense, in (-pi, pi]."""
    h = math.radians(90.0 - float(angle_deg))
    return math.atan2(math.sin(h), math.cos(h))


class SumoMotorwayEnv(gym.Env):
    """The ego on a straight multi-lane motorway of SUMO traffic, driven through libsumo.

    The ego is a SUMO vehicle with SUMO's safety checks off (speed mode 0, lane-change mode 0):
    only a shield protects it. One step is one SUMO step of ``step_length`` seconds.

    Args:
        discrete: Discrete meta-actions (:data:`META_ACTIONS`) instead of a Box acceleration
            in [-1, 1] (-1: -6 m/s^2, +1: +3 m/s^2, linear on each side of 0).
        duration: Seconds until the episode is truncated.
        lanes: Lanes of the motorway.
        length: Length of the motorway [m]; the episode terminates 20 m before its end.
        vehicles_count: Rows of the observation (the ego first, then the nearest vehicles).
        traffic: The scenario's distribution (:class:`~envs.sumo.routes.Traffic`).
        collision_reward: Reward on a collision of the ego.
        step_length: SUMO's step [s].

    Raises (on ``reset``):
        RuntimeError: If another env in this process has a libsumo simulation open.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        discrete: bool = False,
        duration: float = 40.0,
        lanes: int = 3,
        length: float = 2000.0,
        vehicles_count: int = 5,
        traffic: Traffic | None = None,
        collision_reward: float = -1.0,
        step_length: float = 0.1,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("SumoMotorwayEnv has no render modes yet")
        self.discrete = discrete
        self.duration = float(duration)
        self.lanes = int(lanes)
        self.length = float(length)
        self.vehicles_count = int(vehicles_count)
        self.traffic = replace(traffic or Traffic(), lanes=self.lanes)
        self.collision_reward = float(collision_reward)
        self.dt = float(step_length)
        self.speed_limit = 33.33
        self.lane_width = 3.5
        self.ego_id = EGO_ID
        self.edge = "motorway"
        self.names = dict(META_ACTIONS) if discrete else None
        self.meta_accelerations = dict(META_ACCELERATIONS)
        self.accel_limits = ACCEL_LIMITS
        if discrete:
            self.action_space: spaces.Space = spaces.Discrete(len(META_ACTIONS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.vehicles_count, len(FEATURES)), np.float32)
        self.sim: Any = None  # the libsumo module while this env's simulation is open
        self.steps = 0
        self.scenario_seed: int | None = None
        self._tmp: Path | None = None
        self._last_obs = np.zeros((self.vehicles_count, len(FEATURES)), np.float32)
        self._crashed = False

    # -- the simulation -------------------------------------------------------------------
    def _claim(self) -> Any:
        global _OWNER
        owner = _OWNER() if _OWNER is not None else None
        if owner is not None and owner is not self and owner.sim is not None:
            raise RuntimeError(
                "libsumo runs one SUMO simulation per process, and another SumoMotorwayEnv has it "
                "open; close() that env first, or run each env in its own process "
                "(gymnasium's AsyncVectorEnv, SB3's SubprocVecEnv)"
            )
        sim = _libsumo()
        if owner is None and sim.isLoaded():
            raise RuntimeError(
                "libsumo runs one SUMO simulation per process, and one is already open here "
                "(not by a SumoMotorwayEnv); close it first (libsumo.close())"
            )
        _OWNER = weakref.ref(self)
        return sim

    def _start(self, seed: int) -> None:
        sim = self._claim()
        if self.sim is not None:
            sim.close()
            self.sim = None
        net = motorway_net(self.lanes, self.length, self.speed_limit, self.lane_width)
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="cri-sumo-"))
        routes = self._tmp / "scenario.rou.xml"
        write_routes(routes, np.random.default_rng(seed), self.traffic, self.edge)
        cmd = [
            sumo_binary("sumo"),
            "-n", str(net),
            "-r", str(routes),
            "--step-length", f"{self.dt:g}",
            "--seed", str(seed),
            "--collision.action", "warn",
            "--collision.check-junctions", "true",
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        sim.start(cmd)
        self.sim = sim
        sim.simulationStep()  # inserts the vehicles departing at t = 0
        if self.ego_id not in sim.vehicle.getIDList():
            raise RuntimeError(f"SUMO did not insert the ego (seed {seed})")
        sim.vehicle.setSpeedMode(self.ego_id, 0)
        sim.vehicle.setLaneChangeMode(self.ego_id, 0)

    def close(self) -> None:
        """End this env's libsumo simulation and remove its scenario files."""
        global _OWNER
        if self.sim is not None:
            self.sim.close()
            self.sim = None
            if _OWNER is not None and _OWNER() is self:
                _OWNER = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # -- gymnasium ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a scenario drawn from the seed (same seed, same episode)."""
        super().reset(seed=seed)
        self.scenario_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._start(self.scenario_seed)
        self.steps = 0
        self._crashed = False
        obs = self._observe()
        return obs, self._info()

    def _ego_x(self) -> float:
        return float(self.sim.vehicle.getLanePosition(self.ego_id))

    def acceleration_of(self, action: Any) -> float:
        """The acceleration [m/s^2] an action asks for."""
        if self.names is not None:
            return self.meta_accelerations[self.names[int(np.asarray(action).reshape(-1)[0])]]
        u = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        return ACCEL_LIMITS[1] * u if u >= 0 else -ACCEL_LIMITS[0] * u

    def step(self, action: Any):
        """Set the ego's acceleration (and lane) from the action, then advance SUMO one step."""
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.names is not None and int(np.asarray(action).reshape(-1)[0]) not in self.names:
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        sim, ego = self.sim, self.ego_id
        a = self.acceleration_of(action)
        v = float(sim.vehicle.getSpeed(ego))
        sim.vehicle.setSpeed(ego, max(v + a * self.dt, 0.0))
        if self.names is not None:
            name = self.names[int(np.asarray(action).reshape(-1)[0])]
            side = {"LANE_LEFT": +1, "LANE_RIGHT": -1}.get(name, 0)
            lane = int(sim.vehicle.getLaneIndex(ego)) + side
            if side and 0 <= lane < self.lanes:
                sim.vehicle.changeLane(ego, lane, self.dt)
        x0 = self._ego_x()
        sim.simulationStep()
        self.steps += 1
        if ego not in sim.vehicle.getIDList():  # removed (arrived): keep the last observation
            return self._last_obs.copy(), 0.0, True, False, self._info(arrived=True)
        self._crashed = ego in sim.simulation.getCollidingVehiclesIDList()
        progress = self._ego_x() - x0
        reward = float(np.clip(progress / (self.speed_limit * self.dt), 0.0, 1.0))
        if self._crashed:
            reward = self.collision_reward
        at_end = self._ego_x() >= self.length - 20.0
        terminated = bool(self._crashed or at_end)
        truncated = bool(not terminated and self.steps * self.dt >= self.duration - 1e-9)
        return self._observe(), reward, terminated, truncated, self._info(arrived=at_end)

    # -- observation ----------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        sim, ego = self.sim, self.ego_id
        ex, ey = sim.vehicle.getPosition(ego)
        eh = heading_of(sim.vehicle.getAngle(ego))
        ev = float(sim.vehicle.getSpeed(ego))
        evx, evy = ev * math.cos(eh), ev * math.sin(eh)
        rows = np.zeros((self.vehicles_count, len(FEATURES)), np.float32)
        half = self.lanes * self.lane_width / 2.0
        # the ego's row: its lateral place on the carriageway (centre 0) and its own velocity
        rows[0] = (1.0, 0.0, (ey + half) / max(half, 1e-6), evx / V_RANGE, evy / V_RANGE)
        others = []
        for vid in sim.vehicle.getIDList():
            if vid == ego:
                continue
            x, y = sim.vehicle.getPosition(vid)
            others.append((math.hypot(x - ex, y - ey), vid, x, y))
        others.sort()
        for k, (_, vid, x, y) in enumerate(others[: self.vehicles_count - 1], start=1):
            h = heading_of(sim.vehicle.getAngle(vid))
            v = float(sim.vehicle.getSpeed(vid))
            rows[k] = (
                1.0,
                (x - ex) / X_RANGE,
                (y - ey) / (2 * half),
                (v * math.cos(h) - evx) / V_RANGE,
                (v * math.sin(h) - evy) / V_RANGE,
            )
        obs = np.clip(rows, -1.0, 1.0).astype(np.float32)
        self._last_obs = obs
        return obs

    def _info(self, arrived: bool = False) -> dict[str, Any]:
        sim = self.sim
        speed = (
            float(sim.vehicle.getSpeed(self.ego_id))
            if not arrived or self.ego_id in sim.vehicle.getIDList()
            else 0.0
        )
        return {
            "crashed": self._crashed,
            "arrived": arrived,
            "speed": speed,
            "time": float(sim.simulation.getTime()),
            "scenario_seed": self.scenario_seed,
        }
