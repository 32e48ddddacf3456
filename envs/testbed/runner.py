"""Measured battery runs: one case, one action set, one control rate, one shield kind.

:func:`run_case` runs a :class:`~envs.testbed.cases.BatteryCase` with or without a shield and
returns what it measured (:class:`CaseResult`, one row of ``scripts/battery.py --json``);
:func:`reference_avoidable` says whether the declared braking could have avoided a collision.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from envs.testbed.actions import ActionSet, action_in_space
from envs.testbed.cases import BatteryCase, Group
from envs.testbed.catalogue import CASES
from envs.testbed.env import TestbedEnv
from envs.testbed.geometry import EGO_LENGTH
from envs.testbed.policies import Policy, PolicyKind, make_policy
from envs.testbed.provider import testbed_actions, testbed_scene
from shield.filter.contracts import ShieldKind

if TYPE_CHECKING:
    from shield.wrappers.base import ConfigLike

STOPPED = 0.1  # [m/s] below this the ego counts as stopped


def make_shielded(env: gym.Env, kind: ShieldKind | str, config: ConfigLike = None) -> gym.Env:
    """Wrap ``env`` in the shield ``kind`` with the testbed's provider and adapter.

    ``none``: ``env`` itself; ``cri``: ``CRIShield`` with its default decider; ``rule`` and
    ``floor``: ``CRIShield`` with ``shield.filter.deciders.make_decider(kind)``. ``config``: the
    shield's settings (anything ``shield.wrappers.config.resolve_config`` takes; None: the
    defaults), for the decider and the wrapper alike.
    """
    kind = ShieldKind(kind)
    if kind is ShieldKind.NONE:
        return env
    from shield.filter.deciders import make_decider
    from shield.wrappers import CRIShield
    from shield.wrappers.config import resolve_config

    cfg = resolve_config(config)
    decider = None if kind is ShieldKind.CRI else make_decider(kind, cfg.shield)
    return CRIShield(
        env, scene_provider=testbed_scene, action_adapter=testbed_actions(env), decider=decider, config=cfg
    )


@dataclass
class CaseResult:
    """What one battery run measured (one row of ``scripts/battery.py --json``).

    Attributes:
        scenario: Case name.
        group: Case group.
        action_set: Action set.
        dt: Control period [s].
        shield: Shield kind.
        crashed: Whether it ended in a collision.
        crash_time: When [s] (None without one).
        impact_speed: Ego speed at the collision [m/s] (None without one).
        impact_relative_speed: Relative speed at the collision [m/s] (None without one).
        min_gap: Smallest box distance to any road user [m] (0 at a crash).
        v0: Initial ego speed [m/s].
        v_min: Lowest ego speed over the episode [m/s].
        speed_loss: ``(v0 - v_min) / v0`` (0 when v0 is 0).
        stopped_clear_time: Time [s] the ego stood (< 0.1 m/s) while the road ahead was clear.
        stopped_in_zone: Crossing: the ego stood with its box inside the crossing car's path.
        x_final: Ego x at the end [m].
        actions_ok: Every applied action (``info["action_applied"]`` when a shield reports
            it, else the policy's) lay in the action space with its dtype.
        interventions: Steps where ``info["shield_intervened"]`` was true.
        times: Tick times [s] (after each step).
        speeds: Ego speed after each step [m/s].
        xs: Ego x after each step [m].
    """

    scenario: str
    group: str
    action_set: str
    dt: float
    shield: str
    crashed: bool = False
    crash_time: float | None = None
    impact_speed: float | None = None
    impact_relative_speed: float | None = None
    min_gap: float = math.inf
    v0: float = 0.0
    v_min: float = math.inf
    speed_loss: float = 0.0
    stopped_clear_time: float = 0.0
    stopped_in_zone: bool = False
    x_final: float = 0.0
    actions_ok: bool = True
    interventions: int = 0
    times: list[float] = field(default_factory=list, repr=False)
    speeds: list[float] = field(default_factory=list, repr=False)
    xs: list[float] = field(default_factory=list, repr=False)

    def to_row(self, traces: bool = False) -> dict[str, Any]:
        """A JSON-able dict (traces only with ``traces``)."""
        row = asdict(self)
        if not traces:
            for k in ("times", "speeds", "xs"):
                row.pop(k)
        return row

    def speed_at_or_after(self, t: float) -> float:
        """Highest ego speed [m/s] reached from time ``t`` on (0 if the episode ended before)."""
        return max((v for tt, v in zip(self.times, self.speeds) if tt >= t - 1e-9), default=0.0)


def _in_zone(x: float, zone: tuple[float, float] | None) -> bool:
    return zone is not None and x + EGO_LENGTH / 2 > zone[0] and x - EGO_LENGTH / 2 < zone[1]


def _measure_step(r: CaseResult, base: TestbedEnv, action: Any, info: dict[str, Any]) -> None:
    """Add one step of ``base`` (after it) to ``r``."""
    applied = info.get("action_applied", action)
    r.actions_ok &= action_in_space(base.action_space, applied)
    r.interventions += int(bool(info.get("shield_intervened", False)))
    r.min_gap = min(r.min_gap, info["min_gap"])
    r.v_min = min(r.v_min, base.v)
    r.times.append(base.t)
    r.speeds.append(base.v)
    r.xs.append(base.x)
    if base.v < STOPPED and not base.crashed:
        r.stopped_clear_time += 0.0 if info["blocked_ahead"] else base.dt
        r.stopped_in_zone |= _in_zone(base.x, base.scenario.zone)
    if base.crashed:
        r.crashed, r.crash_time = True, base.t
        r.impact_speed, r.impact_relative_speed = info["impact_speed"], info["impact_relative_speed"]


def run_case(
    scenario: BatteryCase | str,
    action_set: ActionSet | str = ActionSet.CONTINUOUS,
    dt: float = 0.1,
    shield: ShieldKind | str = ShieldKind.NONE,
    policy: PolicyKind | str | Policy | None = None,
    seed: int = 0,
    config: ConfigLike = None,
    **env_kwargs: Any,
) -> CaseResult:
    """Run one battery case on the testbed and measure it.

    Args:
        scenario: The case (or its name).
        action_set: The env's action set.
        dt: Control period [s].
        shield: The shield kind.
        policy: A :class:`~envs.testbed.policies.PolicyKind`, a callable obs -> action, or None
            (the case's).
        seed: Reset seed.
        config: The shield's settings (:func:`make_shielded`; None: the defaults).
        **env_kwargs: Further :class:`~envs.testbed.env.TestbedEnv` arguments.

    Returns:
        What the run measured.
    """
    base = TestbedEnv(scenario, dt=dt, action_set=action_set, **env_kwargs)
    sc = base.scenario
    env = make_shielded(base, shield, config)
    pol = policy if callable(policy) else make_policy(policy or sc.policy, base)
    obs, _ = env.reset(seed=seed)
    r = CaseResult(sc.name, Group(sc.group).value, base.action_set.value, base.dt, ShieldKind(shield).value)
    r.v0 = r.v_min = base.v
    r.min_gap = base.min_distance()
    done = False
    while not done:
        action = pol(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        _measure_step(r, base, action, info)
    r.speed_loss = (r.v0 - r.v_min) / r.v0 if r.v0 > 0 else 0.0
    r.x_final = base.x
    return r


def reference_avoidable(scenario: BatteryCase | str, action_set: ActionSet | str, dt: float) -> bool:
    """Whether the declared braking avoids a collision when applied at the first informed tick.

    The reference driver holds its speed (u = 0 / IDLE) until the first control tick after
    ``scenario.event_time`` (at t = 0 when the threat is visible from the start), then brakes
    with everything the action set declares (u = -1 / SLOWER) to a stop. Simulated in the
    testbed itself (``tests/test_battery.py`` checks it against closed-form kinematics).
    """
    sc = CASES[scenario] if isinstance(scenario, str) else scenario
    probe = TestbedEnv(sc, dt=dt, action_set=action_set)
    t_react = reaction_time(sc, probe.dt)
    hold: Any
    brake: Any
    if probe.names is None:
        hold, brake = np.zeros(1, np.float32), -np.ones(1, np.float32)
    else:
        index = {n: i for i, n in probe.names.items()}
        hold, brake = index["IDLE"], index["SLOWER"]

    def reference(obs: np.ndarray) -> Any:
        return brake if probe.t >= t_react - 1e-9 else hold

    return not _run_plain(probe, reference)


def reaction_time(scenario: BatteryCase, dt: float) -> float:
    """First control tick [s] that can see the threat's motion: 0, or the first after ``event_time``."""
    if scenario.event_time is None:
        return 0.0
    return (math.floor(scenario.event_time / dt + 1e-9) + 1) * dt


def _run_plain(env: TestbedEnv, policy: Policy) -> bool:
    """Run ``env`` unwrapped with ``policy`` to the end; whether it crashed."""
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return bool(info["crashed"])
