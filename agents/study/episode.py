"""One study episode: a (scenario, condition) run through its stack, to its row and trace.

The stack is the family's env under the scenario's perception degradation, wrapped as the
condition says (:meth:`envs.factory.StackSpec.from_condition`); the policy acts
deterministically; the passive CRI (paper-exact) is assessed before every policy step, on what
the degraded perception sees. Metrics: :mod:`agents.study.metrics`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from agents.study.conditions import Condition
from agents.study.ego_driver import EnvBound
from agents.study.rows import EpisodeRow, EpisodeTrace
from shield.filter.contracts import InterventionKind

if TYPE_CHECKING:
    from envs.suite import Family, Scenario
    from shield import Scene
    from shield.wrappers.config import ShieldConfig
    from shield.wrappers.episode import EpisodeStats

MAX_STEPS = 500  # an episode that has not ended by then is an error (a family's limit is lower)
_SUMMARY_KEYS = (
    "cri_mean",
    "cri_max",
    "intervention_rate",
    "safety_intervention_rate",
    "comfort_intervention_rate",
    "mode_share_aggressive",
    "mode_share_neutral",
    "mode_share_conservative",
)


def completion(
    env: Any, family: Family, start_x: float, dist: float, terminated: bool, crashed: bool
) -> float:
    """Route completion in [0, 1]: by x on straight roads, by arrival or distance elsewhere."""
    u = env.unwrapped
    if family.end_x is not None:
        x = float(u.vehicle.position[0])
        if terminated and not crashed and x >= family.end_x:
            return 1.0
        return float(min(max((x - start_x) / (family.end_x - start_x), 0.0), 1.0))
    if hasattr(u, "has_arrived"):
        try:
            if u.has_arrived(u.vehicle):
                return 1.0
        except Exception:  # noqa: BLE001 - arrival is a bonus; distance still counts
            pass
        return float(min(dist / family.route_m, 0.99))
    return float(min(dist / family.route_m, 1.0))


def _collision_kind(env: Any) -> tuple[int, int]:
    """(vehicle collisions, static collisions) of the ego in this episode (0 or 1 each)."""
    u = env.unwrapped
    ego = u.vehicle
    if not ego.crashed:
        return 0, 0
    from highway_env.vehicle.kinematics import Vehicle

    partners = [o for o in list(u.road.vehicles) + list(u.road.objects) if o is not ego and o.crashed]
    if not partners:
        return 1, 0
    near = min(partners, key=lambda o: float(((o.position - ego.position) ** 2).sum()))
    return (1, 0) if isinstance(near, Vehicle) else (0, 1)


def scenario_env(
    scn: Scenario,
    cond: Condition,
    cfg: ShieldConfig,
    env_config: Mapping[str, Any] | None = None,
    perception_seed: int | None = None,
) -> Any:
    """The condition's stack on the scenario's family, under the scenario's perception.

    Args:
        scn: The scenario (family, visibility, seed).
        cond: The condition.
        cfg: The episode's shield config.
        env_config: highway-env config overrides over the family's own (the falsifier's
            traffic settings; the study uses none).
        perception_seed: The perception noise's seed (default: the scenario's seed).
    """
    from envs.factory import StackSpec, make_env
    from envs.perception import DegradedPerception, perceived_scene
    from envs.suite import FAMILIES

    fam = FAMILIES[scn.family]
    noise_seed = scn.seed if perception_seed is None else perception_seed
    return make_env(
        fam.env_id,
        StackSpec.from_condition(cond),
        config=cfg,
        env_config={**fam.env_config, **(env_config or {})} or None,
        max_episode_steps=fam.max_episode_steps,
        scene_provider=perceived_scene,
        wrappers=[lambda e: DegradedPerception(e, scn.visibility, seed=noise_seed)],
    )


@dataclass
class Drive:
    """What one episode's loop records."""

    cris: list[float] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    steps: int = 0
    terminated: bool = False
    truncated: bool = False
    info: dict[str, Any] = field(default_factory=dict)


def drive(
    env: Any,
    obs: Any,
    policy: Any,
    cfg: ShieldConfig,
    stats: Any,
    scene: Callable[[Any], Scene] | None = None,
    max_steps: int = MAX_STEPS,
) -> Drive:
    """Step the env with the policy until the episode ends; the passive CRI before every step.

    Args:
        env: The condition's stack.
        obs: The observation after ``reset``.
        policy: Anything with SB3's ``predict``.
        cfg: The episode's shield config (its CRI parameters, paper-exact TTC, for the passive CRI).
        stats: The episode's :class:`~shield.wrappers.episode.EpisodeStats`.
        scene: The scene the passive CRI is assessed on (default: highway-env's, as perceived:
            :func:`envs.perception.perceived_scene`).
        max_steps: Steps after which an episode that has not ended is an error.
    """
    import numpy as np

    from envs.perception import perceived_scene
    from shield import assess

    provider = perceived_scene if scene is None else scene
    passive_params = cfg.cri.replace(ttc_mode="paper")
    d = Drive()
    while not (d.terminated or d.truncated):
        d.cris.append(float(assess(provider(env), passive_params).cri))
        action, _ = policy.predict(np.asarray(obs), deterministic=True)
        action = (
            int(np.asarray(action).reshape(-1)[0]) if np.asarray(action).size == 1 else np.asarray(action)
        )
        obs, _, d.terminated, d.truncated, info = env.step(action)
        d.steps += 1
        safety = info.get("shield_intervention") == str(InterventionKind.SAFETY)
        stats.add(d.cris[-1], info.get("shield_intervened"), info.get("cri_mode"), safety=safety)
        if "cri_mode" in info:
            d.modes.append(info["cri_mode"])
        if d.steps > max_steps:
            raise RuntimeError(f"episode did not end within {max_steps} steps")
    d.info = info
    return d


def _metrics(
    env: Any, recorder: Any, fam: Family, start_x: float, d: Drive, veh: int, static: int
) -> dict[str, float]:
    """The episode's metrics (:func:`agents.study.metrics.episode_metrics`) from the ego's record."""
    from agents.study.metrics import episode_metrics, path_length

    dist = path_length(recorder.positions)
    return episode_metrics(
        speeds=recorder.speeds,
        positions=recorder.positions,
        dt=recorder.dt,
        vehicle_collisions=veh,
        static_collisions=static,
        completion=completion(env, fam, start_x, dist, d.terminated, bool(veh or static)),
        truncated=d.truncated,
    )


def episode_trace(
    scn: Scenario, cond: Condition, policy_dt: float, recorder: Any, d: Drive, collision: bool
) -> EpisodeTrace:
    """The episode's trace (speeds per simulation step, CRI and modes per policy step)."""
    return EpisodeTrace(
        scenario_id=scn.id,
        condition=cond.name,
        dt=recorder.dt,
        policy_dt=policy_dt,
        speeds=[round(v, 3) for v in recorder.speeds],
        cri=[round(c, 5) for c in d.cris],
        modes=d.modes,
        collision=collision,
    )


def condition_config(shield_cfg: ShieldConfig, cond: Condition) -> ShieldConfig:
    """The run's (or the condition's own) shield config with the condition's TTC variant."""
    from shield.wrappers.config import ShieldConfig

    return ShieldConfig(
        cri=shield_cfg.cri.replace(ttc_mode=cond.ttc_mode), shield=shield_cfg.shield, reward=shield_cfg.reward
    )


def episode_row(
    scn: Scenario,
    cond: Condition,
    d: Drive,
    collisions: tuple[int, int],
    m: dict[str, float],
    stats: EpisodeStats,
    t0: float,
) -> EpisodeRow:
    """The episode's row: the scenario, the condition, its collisions, metrics and shield summary."""
    summary = stats.summary()
    return EpisodeRow(
        scenario_id=scn.id,
        family=scn.family,
        visibility=scn.visibility,
        seed=scn.seed,
        condition=cond.name,
        steps=d.steps,
        vehicle_collisions=collisions[0],
        static_collisions=collisions[1],
        # the float fields by name (mypy cannot tell a dict's keys from the row's str fields)
        **m,  # type: ignore[arg-type]
        **{k: summary.get(k, 0.0) for k in _SUMMARY_KEYS},  # type: ignore[arg-type]
        wall_s=round(time.time() - t0, 3),
    )


def run_episode(
    scn: Scenario,
    cond: Condition,
    policy: Any,
    shield_cfg: ShieldConfig,
    trace: bool = False,
    on_env: Callable[[Any], None] | None = None,
) -> tuple[EpisodeRow, EpisodeTrace | None]:
    """Run one (scenario, condition) episode of a highway-env family.

    Args:
        scn: The scenario (family, visibility, seed).
        cond: The condition (its TTC variant replaces the config's).
        policy: Anything with SB3's ``predict(obs, deterministic=True)``; one that is also
            :class:`~agents.study.ego_driver.EnvBound` is bound to the env after ``reset``.
        shield_cfg: The shield config of the run (or of the condition).
        trace: Whether to return the episode's trace too.
        on_env: Called with the stack once it is built, before its reset (an analysis attaches
            its observers there, :mod:`agents.study.stops`); None: nothing.

    Returns:
        The episode's row and, if asked, its trace (else None).
    """
    from envs.factory import SimRecorder
    from envs.suite import FAMILIES
    from shield.wrappers.chain import find_wrapper
    from shield.wrappers.episode import EpisodeStats

    cfg = condition_config(shield_cfg, cond)
    t0 = time.time()
    env = scenario_env(scn, cond, cfg)
    recorder = find_wrapper(env, SimRecorder)
    if on_env is not None:
        on_env(env)
    obs, _ = env.reset(seed=scn.seed)
    if isinstance(policy, EnvBound):  # a driver that decides on the env itself (IDM/MOBIL)
        policy.bind(env)
    start_x = float(env.unwrapped.vehicle.position[0])
    stats = EpisodeStats()
    d = drive(env, obs, policy, cfg, stats)
    veh, static = _collision_kind(env)
    m = _metrics(env, recorder, FAMILIES[scn.family], start_x, d, veh, static)
    row = episode_row(scn, cond, d, (veh, static), m, stats, t0)
    policy_dt = 1.0 / float(env.unwrapped.config.get("policy_frequency", 1))
    tr = episode_trace(scn, cond, policy_dt, recorder, d, bool(veh or static)) if trace else None
    env.close()
    return row, tr
