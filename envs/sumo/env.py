"""A gymnasium env over libsumo: the ego in seeded SUMO traffic (motorway, merge, junction, roundabout)."""

from __future__ import annotations

import math
import shutil
import tempfile
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.sumo.network import (
    INSTALL_HINT,
    SumoNotInstalledError,
    grid_net,
    junction_net,
    merge_net,
    motorway_net,
    roundabout_net,
    sumo_binary,
)
from envs.sumo.routes import EGO_ID, Layout, SumoFamily, Traffic, layout, write_routes
from shield.filter.contracts import lane_side

#: The discrete meta-actions, in highway-env's order.
META_ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
#: What each meta-action asks for [m/s^2].
META_ACCELERATIONS = {"LANE_LEFT": 0.0, "IDLE": 0.0, "LANE_RIGHT": 0.0, "FASTER": 2.0, "SLOWER": -4.0}
#: The continuous action's acceleration at -1 and +1 [m/s^2].
ACCEL_LIMITS = (-6.0, 3.0)
#: With ``lane_action``: the second Box component from which a lane change is asked for.
LANE_REQUEST = 0.5
#: Observation normalisation (highway-env's Kinematics style): x and y [m], velocities [m/s].
X_RANGE, Y_RANGE, V_RANGE = 100.0, 20.0, 40.0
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


@dataclass(frozen=True)
class SumoVehicle:
    """One other vehicle as SUMO reports it (ground truth), or as a perception saw it.

    Attributes:
        vid: SUMO's vehicle id.
        front_x: Front bumper x [m].
        front_y: Front bumper y [m].
        angle: Heading in SUMO's convention [deg, clockwise from north].
        speed: Speed along the heading [m/s].
        length: Body length [m].
        width: Body width [m].
    """

    vid: str
    front_x: float
    front_y: float
    angle: float
    speed: float
    length: float
    width: float


#: Each family's episode length [s] (the time its route takes at about 16 m/s on the motorways,
#: 10 m/s through the junction) and speed limit of the ego's road [m/s].
FAMILY_DURATION = {
    SumoFamily.MOTORWAY: 40.0,
    SumoFamily.MERGE: 50.0,
    SumoFamily.JUNCTION: 40.0,
    SumoFamily.ROUNDABOUT: 40.0,
    SumoFamily.GRID: 50.0,
}
FAMILY_SPEED_LIMIT = {
    SumoFamily.MOTORWAY: 33.33,
    SumoFamily.MERGE: 33.33,
    SumoFamily.JUNCTION: 13.89,
    SumoFamily.ROUNDABOUT: 13.89,
    SumoFamily.GRID: 13.89,
}


@dataclass(frozen=True)
class SumoConfig:
    """What a :class:`SumoEnv` runs (its constructor's keywords; ``config=`` overrides them).

    Attributes:
        family: The scenario family (:class:`~envs.sumo.routes.SumoFamily` or its value).
        discrete: Discrete meta-actions (:data:`META_ACTIONS`) instead of a Box acceleration
            in [-1, 1] (-1: -6 m/s^2, +1: +3 m/s^2, linear on each side of 0).
        lane_action: With the Box: a second component in [-1, 1] that asks for a lane change,
            to the left at :data:`LANE_REQUEST` or above, to the right at ``-LANE_REQUEST`` or
            below (as LANE_LEFT / LANE_RIGHT: onto a lane that continues the ego's route).
        duration: Seconds until the episode is truncated (None: :data:`FAMILY_DURATION`).
        lanes: Lanes of the motorway family.
        length: Length of the motorway family's road [m].
        route_m: The motorway family's route from the ego's start [m] (the episode terminates
            at its end); the other families' routes end at their layout's ``end_pos``.
        vehicles_count: Rows of the observation (the ego first, then the nearest vehicles).
        traffic: The scenario's traffic knobs (:class:`~envs.sumo.routes.Traffic`).
        collision_reward: Reward on a collision of the ego.
        step_length: SUMO's step [s], one env step.
        collision_output: If set, SUMO writes its own collision list there (``--collision-output``,
            complete once the simulation closes; each reset starts a new file).
    """

    family: SumoFamily = SumoFamily.MOTORWAY
    discrete: bool = False
    lane_action: bool = False
    duration: float | None = None
    lanes: int = 3
    length: float = 2000.0
    route_m: float = 640.0
    vehicles_count: int = 5
    traffic: Traffic = Traffic()
    collision_reward: float = -1.0
    step_length: float = 0.1
    collision_output: str | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "family", SumoFamily(self.family))
        except ValueError:
            raise ValueError(f"family must be one of {', '.join(SumoFamily)}, got {self.family!r}") from None
        if isinstance(self.traffic, Mapping):
            object.__setattr__(self, "traffic", Traffic(**self.traffic))
        object.__setattr__(self, "traffic", replace(self.traffic, lanes=self.lanes))
        for name in ("discrete", "lane_action"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.discrete and self.lane_action:
            raise ValueError("lane_action is for the Box action; the discrete meta-actions change lanes")
        for name, low in (("lanes", 1), ("vehicles_count", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        for name in ("length", "route_m", "step_length") + (
            ("duration",) if self.duration is not None else ()
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a number > 0, got {v!r}")
        if self.family is SumoFamily.MOTORWAY and self.traffic.ego_pos + self.route_m > self.length - 20.0:
            raise ValueError(
                f"route_m {self.route_m!r} from ego_pos {self.traffic.ego_pos!r} runs past the road "
                f"(length {self.length!r} minus 20 m)"
            )

    @property
    def episode_s(self) -> float:
        """The episode's length [s]."""
        return self.duration if self.duration is not None else FAMILY_DURATION[self.family]


class SumoEnv(gym.Env):
    """The ego in seeded SUMO traffic, driven through libsumo (see :class:`SumoConfig`).

    The ego is a SUMO vehicle with SUMO's safety checks off (speed mode 0, lane-change mode 0):
    only a shield protects it. One step is one SUMO step of ``step_length`` seconds: the action
    sets the ego's speed (v + a dt, within [0, its vType's maxSpeed]) and, for LANE_LEFT /
    LANE_RIGHT, moves it to the neighbouring lane when that lane continues along its route.

    Args:
        family: See :class:`SumoConfig` (and every keyword up to ``collision_output``).
        config: A mapping (or :class:`SumoConfig`) overriding the keywords (highway-env's
            ``config=``, so ``make_env(..., env_config=...)`` reaches it).
        render_mode: None, or ``"rgb_array"``: :meth:`render` returns a top-down view around
            the ego (:class:`~envs.sumo.render.TopDown`: north up, 150 m x 75 m at 4 px/m).

    Raises:
        ValueError: A bad setting or render mode (naming it).
        RuntimeError: On ``reset``, if another env in this process has a libsumo simulation open.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        family: SumoFamily | str = SumoFamily.MOTORWAY,
        discrete: bool = False,
        lane_action: bool = False,
        duration: float | None = None,
        lanes: int = 3,
        length: float = 2000.0,
        route_m: float = 640.0,
        vehicles_count: int = 5,
        traffic: Traffic | None = None,
        collision_reward: float = -1.0,
        step_length: float = 0.1,
        collision_output: str | None = None,
        render_mode: str | None = None,
        config: Mapping[str, Any] | SumoConfig | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        cfg = SumoConfig(
            family,  # type: ignore[arg-type]  # a str becomes a SumoFamily (or a ValueError)
            discrete, lane_action, duration, lanes, length, route_m, vehicles_count, traffic or Traffic(),
            collision_reward, step_length, collision_output,
        )  # fmt: skip
        if isinstance(config, SumoConfig):
            cfg = config
        elif config:
            unknown = sorted(set(config) - set(SumoConfig.__dataclass_fields__))
            if unknown:
                raise ValueError(f"config: unknown key(s) {', '.join(unknown)}")
            cfg = replace(cfg, **config)
        self.cfg = cfg
        self._setup(cfg)
        self.metadata = {**self.metadata, "render_fps": max(int(round(1.0 / self.dt)), 1)}

    def _setup(self, cfg: SumoConfig) -> None:
        """The env's attributes from its config (the adapter and provider read them)."""
        self.family = cfg.family
        self.discrete = cfg.discrete
        self.duration = cfg.episode_s
        self.lanes = cfg.lanes
        self.vehicles_count = cfg.vehicles_count
        self.collision_reward = float(cfg.collision_reward)
        self.dt = float(cfg.step_length)
        self.speed_limit = FAMILY_SPEED_LIMIT[cfg.family]
        self.lane_width = 3.5
        self.ego_id = EGO_ID
        self.layout: Layout = layout(cfg.family, cfg.traffic, cfg.route_m)
        self.names = dict(META_ACTIONS) if cfg.discrete else None
        self.meta_accelerations = dict(META_ACCELERATIONS)
        self.accel_limits = ACCEL_LIMITS
        if cfg.discrete:
            self.action_space: spaces.Space = spaces.Discrete(len(META_ACTIONS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (2 if cfg.lane_action else 1,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.vehicles_count, len(FEATURES)), np.float32)
        self.sim: Any = None  # the libsumo module while this env's simulation is open
        self.steps = 0
        self.scenario_seed: int | None = None
        self.route_length = 0.0  # the ego's route from its start to the route's end [m]
        self._odo0 = 0.0  # SUMO's odometer of the ego at the start [m]
        self._tmp: Path | None = None
        self.net_path: Path | None = None  # the network the running simulation loaded
        self._vehicles: tuple[int, tuple[SumoVehicle, ...]] | None = None  # (step, vehicles)
        self._last_obs = np.zeros((self.vehicles_count, len(FEATURES)), np.float32)
        self._crashed = False
        self._view: Any = None  # the TopDown renderer, made on the first render

    # -- the simulation -------------------------------------------------------------------
    def _claim(self) -> Any:
        global _OWNER
        owner = _OWNER() if _OWNER is not None else None
        if owner is not None and owner is not self and owner.sim is not None:
            raise RuntimeError(
                "libsumo runs one SUMO simulation per process, and another SumoEnv has it "
                "open; close() that env first, or run each env in its own process "
                "(gymnasium's AsyncVectorEnv, SB3's SubprocVecEnv)"
            )
        sim = _libsumo()
        if owner is None and sim.isLoaded():
            raise RuntimeError(
                "libsumo runs one SUMO simulation per process, and one is already open here "
                "(not by a SumoEnv); close it first (libsumo.close())"
            )
        _OWNER = weakref.ref(self)
        return sim

    def network(self) -> Path:
        """The family's ``.net.xml`` (built once into the cache)."""
        if self.family is SumoFamily.MERGE:
            return merge_net()
        if self.family is SumoFamily.JUNCTION:
            return junction_net()
        if self.family is SumoFamily.ROUNDABOUT:
            return roundabout_net()
        if self.family is SumoFamily.GRID:
            return grid_net()
        return motorway_net(self.lanes, self.cfg.length, self.speed_limit, self.lane_width)

    def _command(self, net: Path, routes: Path, seed: int) -> list[str]:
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
        if self.cfg.collision_output:
            cmd += ["--collision-output", str(self.cfg.collision_output)]
        return cmd

    def _start(self, seed: int) -> None:
        sim = self._claim()
        if self.sim is not None:
            sim.close()
            self.sim = None
        net = self.net_path = self.network()
        self._vehicles = None
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="cri-sumo-"))
        routes = self._tmp / "scenario.rou.xml"
        write_routes(routes, np.random.default_rng(seed), self.cfg.traffic, self.layout)
        sim.start(self._command(net, routes, seed))
        self.sim = sim
        sim.simulationStep()  # inserts the vehicles departing at t = 0
        if self.ego_id not in sim.vehicle.getIDList():
            raise RuntimeError(f"SUMO did not insert the ego (seed {seed})")
        sim.vehicle.setSpeedMode(self.ego_id, 0)
        sim.vehicle.setLaneChangeMode(self.ego_id, 0)
        self._odo0 = float(sim.vehicle.getDistance(self.ego_id))
        self.route_length = float(
            sim.vehicle.getDrivingDistance(self.ego_id, self.layout.ego_route[-1], self.layout.end_pos)
        )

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
        obs = self.observe()
        return obs, self._info()

    def acceleration_of(self, action: Any) -> float:
        """The acceleration [m/s^2] an action asks for."""
        if self.names is not None:
            return self.meta_accelerations[self.names[int(np.asarray(action).reshape(-1)[0])]]
        u = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        return ACCEL_LIMITS[1] * u if u >= 0 else -ACCEL_LIMITS[0] * u

    def _change_lane(self, side: int) -> None:
        """Move the ego one lane to the left (+1) or right (-1) if that lane continues its route."""
        sim, ego = self.sim, self.ego_id
        lane = int(sim.vehicle.getLaneIndex(ego)) + side
        if sim.vehicle.getRoadID(ego).startswith(":"):
            return  # inside a junction
        best = {int(b[0].rsplit("_", 1)[1]): bool(b[4]) for b in sim.vehicle.getBestLanes(ego)}
        if best.get(lane, False):
            sim.vehicle.changeLane(ego, lane, self.dt)

    def distance(self) -> float:
        """Distance the ego drove along its route since the start [m] (SUMO's odometer)."""
        return float(self.sim.vehicle.getDistance(self.ego_id)) - self._odo0

    def _at_end(self) -> bool:
        veh = self.sim.vehicle
        return (
            veh.getRoadID(self.ego_id) == self.layout.ego_route[-1]
            and float(veh.getLanePosition(self.ego_id)) >= self.layout.end_pos
        )

    def step(self, action: Any):
        """Set the ego's acceleration (and lane) from the action, then advance SUMO one step."""
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.names is not None and int(np.asarray(action).reshape(-1)[0]) not in self.names:
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        sim, ego = self.sim, self.ego_id
        v = float(sim.vehicle.getSpeed(ego)) + self.acceleration_of(action) * self.dt
        sim.vehicle.setSpeed(ego, min(max(v, 0.0), float(sim.vehicle.getMaxSpeed(ego))))
        if self.names is not None:
            side = {"LANE_LEFT": +1, "LANE_RIGHT": -1}.get(
                self.names[int(np.asarray(action).reshape(-1)[0])], 0
            )
        elif self.cfg.lane_action:
            side = lane_side(float(np.asarray(action, dtype=float).reshape(-1)[1]), LANE_REQUEST)
        else:
            side = 0
        if side:
            self._change_lane(side)
        d0 = self.distance()
        sim.simulationStep()
        self.steps += 1
        if ego not in sim.vehicle.getIDList():  # removed (arrived): keep the last observation
            return self._last_obs.copy(), 0.0, True, False, self._info(arrived=True)
        self._crashed = ego in sim.simulation.getCollidingVehiclesIDList()
        progress = self.distance() - d0
        reward = float(np.clip(progress / (self.speed_limit * self.dt), 0.0, 1.0))
        if self._crashed:
            reward = self.collision_reward
        at_end = self._at_end()
        terminated = bool(self._crashed or at_end)
        truncated = bool(not terminated and self.steps * self.dt >= self.duration - 1e-9)
        return self.observe(), reward, terminated, truncated, self._info(arrived=at_end)

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: the top-down view (H x W x 3 uint8); else None.

        Before ``reset`` (no simulation yet) the frame is empty.
        """
        if self.render_mode != "rgb_array":
            return None
        from envs.sumo.lanes import network_map
        from envs.sumo.render import TopDown

        if self._view is None:
            self._view = TopDown()
        if self.sim is None:
            return self._view.blank()
        lanes = network_map(self.sim, str(self.net_path)).lanes.values()
        return self._view.frame(self.sim, lanes, self.ego_id)

    # -- observation ----------------------------------------------------------------------
    def vehicles(self) -> tuple[SumoVehicle, ...]:
        """Every other vehicle of the current step (ground truth, SUMO's order), read once a step."""
        if self._vehicles is None or self._vehicles[0] != self.steps:
            veh = self.sim.vehicle
            out = []
            for vid in veh.getIDList():
                if vid != self.ego_id:
                    x, y = veh.getPosition(vid)
                    out.append(
                        SumoVehicle(
                            vid,
                            x,
                            y,
                            veh.getAngle(vid),
                            veh.getSpeed(vid),
                            veh.getLength(vid),
                            veh.getWidth(vid),
                        )
                    )
            self._vehicles = (self.steps, tuple(out))
        return self._vehicles[1]

    def observe(self, others: tuple[SumoVehicle, ...] | None = None) -> np.ndarray:
        """highway-env's Kinematics shape in the ego's frame (x forward, y left), normalised.

        Args:
            others: The other vehicles to observe (a perception's view of them,
                :class:`~envs.sumo.perception.SumoPerception`); None: every vehicle, ground truth.
        """
        sim, ego = self.sim, self.ego_id
        ex, ey = sim.vehicle.getPosition(ego)
        eh = heading_of(sim.vehicle.getAngle(ego))
        c, s = math.cos(eh), math.sin(eh)
        ev = float(sim.vehicle.getSpeed(ego))
        rows = np.zeros((self.vehicles_count, len(FEATURES)), np.float32)
        lanes = max(int(sim.edge.getLaneNumber(sim.vehicle.getRoadID(ego))), 1)
        lane_y = (2 * int(sim.vehicle.getLaneIndex(ego)) + 1) / lanes - 1.0  # (-1, 1): right to left
        rows[0] = (1.0, 0.0, lane_y, ev / V_RANGE, 0.0)
        seen = self.vehicles() if others is None else others
        near = sorted(
            (math.hypot(o.front_x - ex, o.front_y - ey), o.vid, o.front_x - ex, o.front_y - ey, k)
            for k, o in enumerate(seen)
        )
        for k, (_, _, dx, dy, i) in enumerate(near[: self.vehicles_count - 1], start=1):
            h = heading_of(seen[i].angle)
            v = float(seen[i].speed)
            dvx, dvy = v * math.cos(h) - ev * c, v * math.sin(h) - ev * s
            rows[k] = (
                1.0,
                (c * dx + s * dy) / X_RANGE,
                (-s * dx + c * dy) / Y_RANGE,
                (c * dvx + s * dvy) / V_RANGE,
                (-s * dvx + c * dvy) / V_RANGE,
            )
        obs = np.clip(rows, -1.0, 1.0).astype(np.float32)
        self._last_obs = obs
        return obs

    def _info(self, arrived: bool = False) -> dict[str, Any]:
        sim = self.sim
        present = self.ego_id in sim.vehicle.getIDList()
        dist = self.distance() if present else 0.0
        return {
            "crashed": self._crashed,
            "arrived": arrived,
            "speed": float(sim.vehicle.getSpeed(self.ego_id)) if present else 0.0,
            "distance": dist,
            "completion": 1.0 if arrived else min(max(dist / max(self.route_length, 1e-6), 0.0), 1.0),
            "time": float(sim.simulation.getTime()),
            "scenario_seed": self.scenario_seed,
        }
