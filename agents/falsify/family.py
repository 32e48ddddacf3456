"""A family target's episode: a highway-env scenario under a shield, its robustness and its oracle.

The episode is the study's (:func:`agents.study.episode.scenario_env`, :func:`~agents.study.episode.drive`):
the family's env with the point's traffic settings, the point's perception level (noise seeded
with the episode seed), the family's shipped plain policy driving deterministically, and the
shield as the study's condition of that shield (``cri`` -> ``cri_paper``, ``floor``, ``rule``)
with the study's default shield config (``configs/shield.yaml``).

**Robustness** [m], measured after every simulation step (:class:`GapProbe`, hooked on the
road's step through :class:`envs.factory.SimRecorder`), from the true boxes of the road:

* no collision: ``rho = min_t d(t)``, the smallest exact distance between the ego's box and any
  other vehicle's (:func:`envs.testbed.geometry.box_gap`) over the episode (> 0);
* a collision: ``rho = -(v_rel^2 / (2 * A_REF) + EPS)`` with ``v_rel`` [m/s] the norm of the
  velocity difference of the ego and its nearest crashed partner at the first simulation step
  highway-env flags the crash, ``A_REF`` = 8 m/s^2 (the braking the shield commands on
  highway-env, :class:`envs.highway.actions.HighwayActions`) and ``EPS`` = 0.01 m, as for the
  battery (:mod:`agents.falsify.episode`).

**Feasibility** (:func:`oracle`): the other vehicles of highway-env react to the ego, so there is
no fixed true future to plan against; a collision counts as the shield's failure if a reference
driver avoids it in the same seeded scenario (same env seed, traffic settings and perception):
highway-env's IDM/MOBIL driver (:class:`agents.study.ego_driver.IDMDriver`, unshielded), then
the family's policy unshielded (the shield made a collision the driver alone avoids). A
collision no reference driver avoids is *infeasible*, reported apart.

An ``intersection_threat`` point's scripted car (:class:`agents.falsify.space.ThreatCar`) is
placed by :func:`place_threat` while the env resets, after highway-env's own traffic and the
ego, so the first observation already has it; every driver (the shielded policy, the oracle's)
meets the same car.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from agents.falsify.episode import Evaluation, margin
from agents.falsify.space import FamilyPoint, Target, ThreatCar, family_point
from envs.highway.patches import track_id
from envs.testbed.geometry import box_gap
from shield.filter.contracts import ShieldKind

A_REF = 8.0  # [m/s^2] the shield's braking on highway-env (HighwayActions' accel_limits[0])
#: The study's condition that runs each shield.
CONDITION_OF = {
    ShieldKind.NONE: "baseline",
    ShieldKind.CRI: "cri_paper",
    ShieldKind.FLOOR: "floor",
    ShieldKind.RULE: "rule",
    ShieldKind.MODES: "paper_modes",
}
ORACLE_DRIVERS = ("idm", "policy")


@dataclass
class FamilyTrace:
    """What one family episode recorded, after every simulation step.

    Attributes:
        times: Time [s] of each record.
        ego: The ego's (x, y, speed) [m, m, m/s] at each record.
        others: Each other vehicle's records (time [s], x [m], y [m]), by tracking id.
        crashed: Whether the ego collided.
        crash_time: When [s] (None without a collision).
        impact_relative_speed: ``v_rel`` at the collision [m/s] (None without one).
        min_gap: Smallest box distance [m] to another vehicle (0 at a collision).
        interventions: Policy steps where the shield changed the driver's action.
        steps: Policy steps.
    """

    times: list[float] = field(default_factory=list)
    ego: list[tuple[float, float, float]] = field(default_factory=list)
    others: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    crashed: bool = False
    crash_time: float | None = None
    impact_relative_speed: float | None = None
    min_gap: float = math.inf
    interventions: int = 0
    steps: int = 0


def _box(v: Any) -> tuple[float, float, float, float, float]:
    """A highway-env road user's box ``(x, y, heading, length, width)``."""
    return (float(v.position[0]), float(v.position[1]), float(v.heading), float(v.LENGTH), float(v.WIDTH))


class GapProbe:
    """Called after every simulation step: records the others, the gap and the crash.

    Args:
        env: The episode's env (its ``unwrapped`` is highway-env's).
        trace: The trace to fill.
        dt: The simulation step [s].
    """

    def __init__(self, env: Any, trace: FamilyTrace, dt: float) -> None:
        self.env, self.trace, self.dt, self.k = env, trace, dt, 0

    def __call__(self) -> None:
        """Record one simulation step (the ego's own record is the SimRecorder's)."""
        u, tr = self.env.unwrapped, self.trace
        ego = u.vehicle
        t = round(self.k * self.dt, 6)
        self.k += 1
        others = [v for v in u.road.vehicles if v is not ego]
        for v in others:
            tr.others.setdefault(track_id(v), []).append((t, float(v.position[0]), float(v.position[1])))
        if tr.crashed:
            return
        if ego.crashed:
            tr.crashed, tr.crash_time, tr.min_gap = True, t, 0.0
            tr.impact_relative_speed = _impact_speed(ego, list(others) + list(u.road.objects))
            return
        tr.min_gap = min(tr.min_gap, _nearest_gap(_box(ego), [_box(v) for v in others], tr.min_gap))


def _nearest_gap(ego: tuple, boxes: list[tuple], best: float) -> float:
    """The smallest exact gap [m] from ``ego`` to ``boxes`` below ``best`` (else ``best``).

    A box whose centre distance less both half-diagonals (a lower bound of the gap) is not
    below ``best`` is skipped.
    """
    if not boxes:
        return best
    b = np.asarray(boxes)
    lower = np.hypot(b[:, 0] - ego[0], b[:, 1] - ego[1]) - 0.5 * (
        np.hypot(b[:, 3], b[:, 4]) + math.hypot(ego[3], ego[4])
    )
    for i in np.flatnonzero(lower < best)[np.argsort(lower[lower < best])]:
        if lower[i] >= best:
            break
        best = min(best, box_gap(ego, boxes[i]))
    return best


def _impact_speed(ego: Any, partners: list[Any]) -> float:
    """Norm [m/s] of the velocity difference of the ego and its nearest crashed partner."""
    hit = [o for o in partners if getattr(o, "crashed", False)] or partners
    if not hit:
        return float(ego.speed)
    near = min(hit, key=lambda o: float(((np.asarray(o.position) - ego.position) ** 2).sum()))
    vel = np.asarray(getattr(near, "velocity", (0.0, 0.0)), dtype=float)
    return float(np.hypot(*(np.asarray(ego.velocity, dtype=float) - vel)))


@cache
def shield_config() -> Any:
    """The study's default shield config (``configs/shield.yaml``)."""
    from agents.study.conditions import DEFAULT_SHIELD_CONFIG
    from shield.wrappers.config import load_shield_config

    return load_shield_config(DEFAULT_SHIELD_CONFIG)


def _policy_path(family: str) -> Any:
    from agents.study.conditions import DEFAULT_MODELS, plain_policy

    return DEFAULT_MODELS / plain_policy(family) / "policy.pth"


@cache
def policy(family: str) -> Any:
    """The family's shipped plain policy (loaded once per process)."""
    from agents.train.ppo import load_policy

    return load_policy(_policy_path(family))


def context(target: Target) -> dict[str, str]:
    """What a family target's episodes depend on besides the code: the policy's weights, the config."""
    from agents.study.runs import config_hash

    weights = hashlib.sha256(_policy_path(target.family).read_bytes()).hexdigest()
    return {"policy_sha256": weights, "shield_config": config_hash(shield_config())}


#: highway-env's own spawns keep this far from every vehicle [m] (IntersectionEnv._spawn_vehicle).
THREAT_ROOM = 15.0


def place_threat(env: Any, car: ThreatCar) -> Any:
    """Make ``env`` (intersection-v0, wrapped or not) place ``car`` at every reset; returns ``env``.

    The car is the env's own ``other_vehicles_type`` on lane ``o{approach}`` -> ``ir{approach}``
    at ``start`` m along it and ``speed``, its route planned to ``o{exit}``; the seed's traffic
    within :data:`THREAT_ROOM` of it (but the ego) leaves the road, as highway-env's own spawns
    keep that room.
    """
    from highway_env import utils

    u = env.unwrapped
    make_vehicles = u._make_vehicles

    def make_with_threat(*args: Any, **kwargs: Any) -> None:
        make_vehicles(*args, **kwargs)
        road = u.road
        lane = (f"o{car.approach}", f"ir{car.approach}", 0)
        threat = utils.class_from_path(u.config["other_vehicles_type"]).make_on_lane(
            road, lane, longitudinal=car.start, speed=car.speed
        )
        threat.plan_route_to(f"o{car.exit}")
        keep = [
            v
            for v in road.vehicles
            if v is u.vehicle or np.linalg.norm(v.position - threat.position) >= THREAT_ROOM
        ]
        road.vehicles = [*keep, threat]

    u._make_vehicles = make_with_threat
    return env


def rollout(point: FamilyPoint, kind: ShieldKind, seed: int, driver: str = "policy") -> FamilyTrace:
    """Run the point's scenario under shield ``kind`` (perception seed ``seed``); its trace.

    Args:
        point: The scenario.
        kind: The shield (``NONE``: unshielded).
        seed: The perception noise's seed.
        driver: ``"policy"`` (the family's plain policy) or ``"idm"`` (IDM/MOBIL).
    """
    from agents.study.conditions import CONDITIONS
    from agents.study.ego_driver import EnvBound, IDMDriver
    from agents.study.episode import condition_config, drive, scenario_env
    from envs.factory import SimRecorder
    from envs.highway.patches import restore_vehicle_classes
    from envs.suite import Scenario
    from shield.wrappers.chain import find_wrapper
    from shield.wrappers.episode import EpisodeStats

    restore_vehicle_classes()  # an earlier episode in this process may have built intersection-v0
    scn = Scenario(point.family, point.visibility, point.env_seed)
    cond = CONDITIONS[CONDITION_OF[kind]]
    cfg = condition_config(shield_config(), cond)
    env = scenario_env(scn, cond, cfg, env_config=point.env_config, perception_seed=seed)
    recorder = find_wrapper(env, SimRecorder)
    if recorder is None:  # make_env always records highway-env's simulation steps
        raise RuntimeError(f"{point.family}: the episode's env has no SimRecorder")
    tr = FamilyTrace()
    recorder.observers.append(GapProbe(env, tr, recorder.dt))
    if point.threat is not None:
        place_threat(env, point.threat)
    obs, _ = env.reset(seed=point.env_seed)
    ego_driver = IDMDriver() if driver == "idm" else policy(point.family)
    if isinstance(ego_driver, EnvBound):
        ego_driver.bind(env)
    stats = EpisodeStats()
    d = drive(env, obs, ego_driver, cfg, stats)
    # the ego's records are the recorder's (after every simulation step, as the probe's)
    tr.times = [round(k * recorder.dt, 6) for k in range(len(recorder.speeds))]
    tr.ego = [(x, y, v) for (x, y), v in zip(recorder.positions, recorder.speeds, strict=True)]
    tr.steps = d.steps
    tr.interventions = int(stats.interventions or 0)
    env.close()
    return tr


def robustness(tr: FamilyTrace) -> float:
    """The episode's robustness [m] (module docstring): > 0 without a collision, < 0 with one."""
    return margin(tr.crashed, tr.min_gap, tr.impact_relative_speed, A_REF)


def oracle(point: FamilyPoint, seed: int) -> str | None:
    """The first reference driver that avoids a collision in the scenario (``"idm"``), or None."""
    for driver in ORACLE_DRIVERS:
        if not rollout(point, ShieldKind.NONE, seed, driver=driver).crashed:
            return driver
    return None


def evaluate(target: Target, kind: ShieldKind, params: dict[str, float], seed: int) -> Evaluation:
    """Run one point of a family target under shield ``kind``; the oracle only on a collision."""
    point = family_point(target, params)
    tr = rollout(point, kind, seed)
    plan = oracle(point, seed) if tr.crashed else None
    return Evaluation.judged(robustness(tr), tr.crashed, plan, tr.crash_time, tr.min_gap, tr.interventions)
