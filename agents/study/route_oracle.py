"""What any driver could do in a scenario: a search over the ego's meta-actions with the true future.

The study's route-timeout rate (RT) puts a shield that waits beside one that crashes. Whether a
shielded timeout was avoidable is a property of the scenario, not of the shield: in some, every
way through meets another car within the episode's time. This module answers it for one
scenario of the suite, by search, with the simulator as the model of the future (highway-env's
other vehicles react to the ego, so there is no fixed future to plan against; each candidate is
simulated):

* the scenario is the study's (:func:`agents.study.episode.scenario_env`, the unshielded
  ``baseline`` condition, same seed, same family settings); its perception is irrelevant (the
  oracle reads the simulator, not the observation);
* at every decision of the family's policy frequency, each node of the beam is copied
  (``copy.deepcopy`` of highway-env's env, whose random generator travels with it) and stepped
  with every meta-action of the family's action space; a child that collides is dropped;
* the beam keeps at most ``beam`` nodes, spread over the distance driven (the nodes are sorted by
  distance and the kept ones are evenly spaced in that order, both ends included, after nodes
  with the same rounded distance, speed and lane are merged), so that waiting nodes survive
  beside the fastest;
* a node whose episode ends (arrival, the env's time limit, or the family's ``max_episode_steps``,
  which the study's ``TimeLimit`` wrapper applies and the unwrapped env does not) without a
  collision is a result; the
  best is the one with the highest route completion (the study's own definition,
  :func:`agents.study.episode.completion`), then the longest distance, then the earliest end.

The result's action sequence is replayed from a fresh reset of the scenario and must give the
same distance and outcome (``replayed``): the search's copies are the simulator's own future.

What it bounds: a driver restricted to the family's meta-actions at its policy frequency. The
shield commands accelerations at the control rate, which is more; so a scenario the oracle
completes is one where a timeout (or a collision) was avoidable, and one it does not complete is
one where no way through was *found* (beam search is not exhaustive), not a proof that none
exists.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field
from typing import Any

from envs.suite import FAMILIES, Scenario

#: Distances [m] and speeds [m/s] are rounded to these when nodes are merged.
MERGE_DISTANCE_M = 1.0
MERGE_SPEED = 0.5


@dataclass(frozen=True)
class OracleSettings:
    """What an oracle result depends on besides the scenario and the code.

    Attributes:
        beam: Nodes kept per decision (>= 1).
    """

    beam: int = 10

    def __post_init__(self) -> None:
        if isinstance(self.beam, bool) or not isinstance(self.beam, int) or self.beam < 1:
            raise ValueError(f"OracleSettings: beam must be an integer >= 1, got {self.beam!r}")


@dataclass(frozen=True)
class OracleResult:
    """The best collision-free way through one scenario that the search found.

    Attributes:
        scenario_id: ``family/visibility/seed``.
        family: The family.
        found: Whether any node ended its episode without a collision.
        completion: Its route completion in [0, 1] (0 when none was found).
        completed: ``completion == 1``: the route done within the time, no collision.
        distance_m: Its distance driven [m].
        end_time_s: When its episode ended [s].
        actions: Its meta-action indices, one per decision.
        expanded: Simulator steps the search took.
        replayed: Whether replaying ``actions`` from a fresh reset gave the same distance and outcome.
    """

    scenario_id: str
    family: str
    found: bool
    completion: float
    completed: bool
    distance_m: float
    end_time_s: float
    actions: tuple[int, ...] = field(default_factory=tuple)
    expanded: int = 0
    replayed: bool = False

    def to_row(self) -> dict[str, Any]:
        """A CSV row (``actions`` as space-separated indices)."""
        row = asdict(self)
        row["actions"] = " ".join(str(a) for a in self.actions)
        return row


def _distance(env: Any) -> float:
    """The ego's distance driven so far [m] (the study's recorder of positions)."""
    from agents.study.metrics import path_length

    return path_length(env.road.step.positions)


@dataclass
class _Node:
    """One candidate: the simulator after ``actions``, and the distance driven then [m]."""

    env: Any  # highway-env's env (unwrapped), owned by this node
    actions: tuple[int, ...]
    distance: float

    def key(self) -> tuple[float, float, str]:
        """What merges two nodes: rounded distance and speed, and the lane."""
        ego = self.env.vehicle
        return (
            round(self.distance / MERGE_DISTANCE_M),
            round(float(ego.speed) / MERGE_SPEED),
            str(ego.lane_index),
        )


def scenario_sim(scn: Scenario) -> tuple[Any, float]:
    """The scenario's simulator after the study's reset, and the ego's start x [m].

    Returns:
        The wrapped env (its ``unwrapped`` is stepped by the search) and the ego's x after reset.
    """
    from agents.falsify.family import shield_config
    from agents.study.conditions import CONDITIONS
    from agents.study.episode import condition_config, scenario_env
    from envs.highway.patches import restore_vehicle_classes

    restore_vehicle_classes()
    cond = CONDITIONS["baseline"]
    env = scenario_env(scn, cond, condition_config(shield_config(), cond))
    env.reset(seed=scn.seed)
    return env, float(env.unwrapped.vehicle.position[0])


def _completion(node: _Node, scn: Scenario, start_x: float, terminated: bool) -> float:
    from agents.study.episode import completion

    return completion(node.env, FAMILIES[scn.family], start_x, node.distance, terminated, False)


def _out_of_steps(scn: Scenario, steps: int) -> bool:
    """Whether ``steps`` decisions reach the family's time limit (the study's ``TimeLimit``)."""
    limit = FAMILIES[scn.family].max_episode_steps
    return limit is not None and steps >= limit


def _spread(nodes: list[_Node], beam: int) -> list[_Node]:
    """At most ``beam`` nodes, merged by :meth:`_Node.key`, evenly spaced in distance order."""
    merged: dict[tuple, _Node] = {}
    for n in nodes:
        merged.setdefault(n.key(), n)
    ranked = sorted(merged.values(), key=lambda n: n.distance)
    if len(ranked) <= beam:
        return ranked
    if beam == 1:
        return [ranked[-1]]
    step = (len(ranked) - 1) / (beam - 1)
    return [ranked[round(i * step)] for i in range(beam)]


def _best(ends: list[tuple[float, float, float, tuple[int, ...]]]) -> tuple[float, float, float, tuple]:
    """Highest completion, then longest distance, then earliest end."""
    return max(ends, key=lambda e: (e[0], e[1], -e[2]))


def search(scn: Scenario, settings: OracleSettings = OracleSettings()) -> OracleResult:
    """The best collision-free way through ``scn`` that a beam search over meta-actions finds.

    Args:
        scn: A highway-env scenario of the suite.
        settings: The beam width.
    """
    if scn.family not in FAMILIES:
        raise ValueError(f"route oracle: family must be one of {sorted(FAMILIES)}, got {scn.family!r}")
    env, start_x = scenario_sim(scn)
    u = env.unwrapped
    n_actions = int(u.action_space.n)
    beam = [_Node(copy.deepcopy(u), (), _distance(u))]
    ends: list[tuple[float, float, float, tuple[int, ...]]] = []
    expanded = 0
    while beam:
        children: list[_Node] = []
        for node in beam:
            for a in range(n_actions):
                sim = copy.deepcopy(node.env)
                _, _, terminated, truncated, _ = sim.step(a)
                expanded += 1
                if sim.vehicle.crashed:
                    continue
                child = _Node(sim, (*node.actions, a), _distance(sim))
                truncated = truncated or _out_of_steps(scn, len(child.actions))
                if terminated or truncated:
                    c = _completion(child, scn, start_x, bool(terminated))
                    ends.append((c, child.distance, float(child.env.time), child.actions))
                else:
                    children.append(child)
        beam = _spread(children, settings.beam)
    env.close()
    if not ends:
        return OracleResult(scn.id, scn.family, False, 0.0, False, 0.0, 0.0, (), expanded, True)
    c, dist, t_end, actions = _best(ends)
    return OracleResult(
        scn.id, scn.family, True, c, c >= 1.0, dist, t_end, actions, expanded, _replays(scn, actions, dist)
    )


def _replays(scn: Scenario, actions: tuple[int, ...], distance: float) -> bool:
    """Whether ``actions`` from a fresh reset end without a collision at the same distance."""
    env, _ = scenario_sim(scn)
    u = env.unwrapped
    done = False
    for i, a in enumerate(actions, start=1):
        _, _, terminated, truncated, _ = u.step(a)
        done = bool(terminated or truncated or _out_of_steps(scn, i))
    same = done and not u.vehicle.crashed and abs(_distance(u) - distance) < 1e-9
    env.close()
    return same
