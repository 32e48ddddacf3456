"""One falsification episode: a battery point run under a shield, its robustness and its oracle.

(A highway-env family target's episode: :mod:`agents.falsify.family`.)

**Robustness** (what the search minimises), in metres, from the episode's measured boxes:

* no collision: ``rho = min_t d(t)``, the smallest distance between the ego's box and any road
  user's over every integration sub-step (> 0, since the boxes never overlapped);
* a collision: ``rho = -(v_rel^2 / (2 * A_REF) + EPS)``, minus the extra stopping distance the
  ego would have needed at the impact's relative speed ``v_rel`` [m/s] with braking ``A_REF``
  = 9 m/s^2 (the testbed's full braking), less ``EPS`` = 0.01 m, so ``rho < 0`` exactly on a
  collision and tends to 0 on both sides at a touching contact.

**Feasibility** (:func:`oracle`): a collision counts as a failure of the shield only if an oracle
that knows the true future avoids it. The oracle tries open-loop plans on the unwrapped testbed
(true positions, no perception fault): hold the speed (u = 0) until ``t0``, the first control
tick after the threat appears (:func:`envs.testbed.runner.reaction_time`: after the lead's
braking onset or the cut-in's start, ``event_time``; 0 when the threat's motion is visible
from the start, as a crossing car's), then a constant command u in {-1 (full braking), -0.5, 0,
+1 (accelerating through)}; the collision is *feasible* (avoidable) if any plan avoids it, else
*infeasible* (reported apart: no such driver reacting when the threat appears avoids it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.falsify.space import Faults, Target, build
from envs.testbed.actions import ActionSet
from envs.testbed.cases import BatteryCase
from envs.testbed.env import TestbedEnv
from envs.testbed.policies import make_policy
from envs.testbed.provider import testbed_actions, testbed_scene
from envs.testbed.runner import reaction_time
from shield import Objects, Scene
from shield.filter.contracts import SceneProvider, ShieldKind

A_REF = 9.0  # [m/s^2] the testbed's full braking (TestbedEnv's accel_limits[0])
EPS = 0.01  # [m] a collision's robustness is at most -EPS
DT = 0.1  # [s] control period of every falsification episode (10 Hz)
ACTION_SET = ActionSet.CONTINUOUS
ORACLE_COMMANDS = (-1.0, -0.5, 0.0, 1.0)


def noisy_provider(faults: Faults, seed: int) -> SceneProvider:
    """A scene provider: ``testbed_scene`` with Gaussian noise on the objects (seeded per tick).

    The noise of tick ``k`` is drawn from ``numpy.random.default_rng([seed, k])``, so asking
    for the scene twice in a tick gives the same scene.
    """

    def provider(env: Any) -> Scene:
        scene = testbed_scene(env)
        o = scene.objects
        if len(o.x) == 0 or (faults.noise_pos == 0 and faults.noise_vel == 0):
            return scene
        rng = np.random.default_rng([seed, int(env.unwrapped.tick)])
        n = len(o.x)
        dx, dy = rng.normal(0.0, faults.noise_pos, (2, n))
        dvx, dvy = rng.normal(0.0, faults.noise_vel, (2, n))
        noisy = Objects(o.x + dx, o.y + dy, o.heading, o.vx + dvx, o.vy + dvy, o.length, o.width, ids=o.ids)
        return scene.replace_objects(noisy)

    return provider


def shielded(base: TestbedEnv, kind: ShieldKind, faults: Faults, seed: int) -> Any:
    """``base`` under the shield ``kind`` whose scene has the faults' noise (drop-outs: ``base``'s)."""
    if kind is ShieldKind.NONE:
        return base
    from shield.filter.deciders import make_decider
    from shield.wrappers import CRIShield

    decider = None if kind is ShieldKind.CRI else make_decider(kind)
    provider = noisy_provider(faults, seed)
    return CRIShield(base, scene_provider=provider, action_adapter=testbed_actions(base), decider=decider)


@dataclass
class Trace:
    """What one episode recorded, after every control tick.

    Attributes:
        times: Time [s].
        ego: Ego (x, y, v) [m, m, m/s].
        actors: Each road user's (x, y) [m], per tick.
        crashed: Whether it ended in a collision.
        crash_time: When [s] (None without one).
        impact_relative_speed: Relative speed at the collision [m/s] (None without one).
        min_gap: Smallest box distance [m] over every sub-step (0 at a collision).
        interventions: Ticks where the shield changed the driver's action.
    """

    times: list[float] = field(default_factory=list)
    ego: list[tuple[float, float, float]] = field(default_factory=list)
    actors: list[list[tuple[float, float]]] = field(default_factory=list)
    crashed: bool = False
    crash_time: float | None = None
    impact_relative_speed: float | None = None
    min_gap: float = math.inf
    interventions: int = 0


def _record(tr: Trace, base: TestbedEnv) -> None:
    tr.times.append(base.t)
    tr.ego.append((base.x, base.y, base.v))
    tr.actors.append([(x, y) for x, y, _, _ in base.actor_poses()])


def rollout(case: BatteryCase, kind: ShieldKind, faults: Faults, seed: int) -> Trace:
    """Run ``case`` with its scripted driver under shield ``kind`` and the faults; its trace."""
    base = TestbedEnv(case, dt=DT, action_set=ACTION_SET, missed_ticks=faults.missed_ticks(DT))
    env = shielded(base, kind, faults, seed)
    policy = make_policy(case.policy, base)
    obs, _ = env.reset(seed=seed)
    tr = Trace(min_gap=base.min_distance())
    _record(tr, base)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        tr.min_gap = min(tr.min_gap, info["min_gap"])
        tr.interventions += int(bool(info.get("shield_intervened", False)))
        _record(tr, base)
        if base.crashed:
            tr.crashed, tr.crash_time = True, base.t
            tr.impact_relative_speed = float(info["impact_relative_speed"])
    if hasattr(env, "close") and env is not base:
        env.close()
    return tr


def margin(crashed: bool, min_gap: float, impact_speed: float | None, a_ref: float) -> float:
    """Robustness [m]: ``min_gap`` without a collision, ``-(v_rel^2 / (2 a_ref) + EPS)`` with one.

    ``impact_speed`` is ``v_rel`` [m/s] (None: 0), ``a_ref`` [m/s^2] the braking it is judged with.
    """
    if crashed:
        v = impact_speed or 0.0
        return -(v * v / (2 * a_ref) + EPS)
    return float(min_gap)


def robustness(tr: Trace) -> float:
    """The episode's robustness [m] (module docstring): > 0 without a collision, < 0 with one."""
    return margin(tr.crashed, tr.min_gap, tr.impact_relative_speed, A_REF)


def _plan_crashes(case: BatteryCase, t0: float, u: float) -> bool:
    """Whether holding the speed until ``t0`` [s], then command ``u``, ends in a collision."""
    env = TestbedEnv(case, dt=DT, action_set=ACTION_SET)
    env.reset(seed=0)
    hold, act = np.zeros(1, np.float32), np.full(1, u, np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(act if env.t >= t0 - 1e-9 else hold)
        if terminated or truncated:
            return bool(info["crashed"])


def oracle(case: BatteryCase) -> str | None:
    """The first oracle plan that avoids a collision (``"u=-1@2.1s"``), or None: infeasible."""
    t0 = reaction_time(case, DT)
    for u in ORACLE_COMMANDS:
        if not _plan_crashes(case, t0, u):
            return f"u={u:g}@{t0:.1f}s"
    return None


@dataclass(frozen=True)
class Evaluation:
    """One evaluated point.

    Attributes:
        robustness: The robustness [m] (negative exactly on a collision).
        crashed: Whether the shielded episode collided.
        feasible: A collision an oracle avoids (None without a collision).
        oracle_plan: The oracle's plan that avoids it (None: none does, or no collision).
        crash_time: When [s] (None without one).
        min_gap: Smallest box distance [m].
        interventions: Ticks where the shield changed the action.
    """

    robustness: float
    crashed: bool
    feasible: bool | None
    oracle_plan: str | None
    crash_time: float | None
    min_gap: float
    interventions: int

    @property
    def failure(self) -> bool:
        """A feasible collision: the shield's failure."""
        return bool(self.crashed and self.feasible)

    @classmethod
    def judged(
        cls,
        robustness: float,
        crashed: bool,
        plan: str | None,
        crash_time: float | None,
        min_gap: float,
        interventions: int,
    ) -> Evaluation:
        """An episode's evaluation with the oracle's ``plan`` (None: none avoids it, or no collision)."""
        return cls(
            robustness=robustness,
            crashed=crashed,
            feasible=(plan is not None) if crashed else None,
            oracle_plan=plan,
            crash_time=crash_time,
            min_gap=float(min_gap),
            interventions=interventions,
        )


def evaluate(target: Target, kind: ShieldKind, params: dict[str, float], seed: int) -> Evaluation:
    """Run one point of ``target``'s space under shield ``kind``; the oracle only on a collision.

    A highway-env family target runs as :func:`agents.falsify.family.evaluate` says.
    """
    if target.is_family:
        from agents.falsify import family

        return family.evaluate(target, kind, params, seed)
    case, faults = build(target, params)
    tr = rollout(case, kind, faults, seed)
    plan = oracle(case) if tr.crashed else None
    return Evaluation.judged(robustness(tr), tr.crashed, plan, tr.crash_time, tr.min_gap, tr.interventions)
