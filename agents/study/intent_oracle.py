"""What knowing the other drivers' routes would buy: the shield with each car's true route only.

Privileged analysis, never a shield: the prediction (:func:`shield.filter.prediction.predict`)
hedges over every lane an object can take next (each turn at a junction, a roundabout's ring
and each exit) and over straight-line motion, because a perception stack cannot see where a car
will go. Here, inside :func:`true_routes`, the deciders' prediction keeps per vehicle only what
its true route says (read from highway-env's ``vehicle.route``, which the shield may never
read):

* a vehicle with a lane hypothesis that follows its route (the hypothesis' middle and last
  samples within ``tolerance`` of the route's centrelines): those lane hypotheses only (its
  constant-velocity and constant-turn ones dropped);
* a vehicle none of whose lane hypotheses follows its route (its route is the straight line,
  which the prediction does not repeat as a lane hypothesis, or it is off the map): its
  constant-velocity and constant-turn hypotheses only;
* an object that is no vehicle of the road now (a remembered one, coasted): every hypothesis.

Everything else is the study's: the scenario, its perception, the policy, the condition's
shield (:func:`agents.study.episode.run_episode`). Run both ways on the same scenarios, the
difference in collisions and route timeouts is what the hedge over routes costs and what it
protects against. :func:`evaluate` runs the pairs; ``scripts/intent_oracle.py`` reports them.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

from envs.suite import Scenario
from shield.cri.scene import Scene
from shield.filter.prediction import HYPOTHESIS_KINDS, Hypotheses, HypothesisKind

#: How far a lane hypothesis' samples may lie from the vehicle's route to follow it [m].
TOLERANCE = 2.5
_LANE = HYPOTHESIS_KINDS.index(HypothesisKind.LANE)
_SAMPLES_PER_LANE = 30


def route_points(vehicle: Any, road: Any) -> np.ndarray | None:
    """Points along the centrelines of ``vehicle``'s lane and planned route (N, 2) [m], or None."""
    pts = []
    for a, b, k in [vehicle.lane_index, *(getattr(vehicle, "route", None) or [])]:
        try:
            lane = road.network.get_lane((a, b, 0 if k is None else k))
        except (KeyError, IndexError, ValueError):
            continue
        pts += [lane.position(s, 0.0) for s in np.linspace(0.0, lane.length, _SAMPLES_PER_LANE)]
    return np.asarray(pts, dtype=float) if pts else None


def on_true_route(hyp: Hypotheses, scene: Scene, road: Any, tolerance: float = TOLERANCE) -> np.ndarray:
    """Which hypotheses to keep: each vehicle's true route only (module docstring); (K,) bool."""
    keep = np.ones(len(hyp), dtype=bool)
    by_id = {v.__dict__.get("_cri_track_id"): v for v in road.vehicles}
    ids = scene.objects.ids
    cols = [hyp.x.shape[1] // 2, -1]
    for j in range(len(scene.objects)):
        veh = by_id.get(ids[j]) if j < len(ids) else None
        pts = None if veh is None else route_points(veh, road)
        if pts is None:
            continue
        rows = hyp.obj == j
        lanes = np.flatnonzero(rows & (hyp.kind == _LANE))
        follows = np.zeros(len(hyp), dtype=bool)
        for r in lanes:
            d = np.hypot(pts[:, 0][:, None] - hyp.x[r, cols], pts[:, 1][:, None] - hyp.y[r, cols]).min(axis=0)
            follows[r] = bool((d < tolerance).all())
        if follows.any():
            keep &= ~rows | follows
        else:
            keep &= ~(rows & (hyp.kind == _LANE))
    return keep


@contextmanager
def true_routes() -> Iterator[None]:
    """Within the block, the study's episodes predict each vehicle along its true route only.

    Every episode :func:`agents.study.episode.run_episode` runs in the block keeps
    :func:`on_true_route`'s hypotheses. It replaces the deciders' ``predict`` and the episode's
    ``scenario_env`` (to know the episode's road) for the block's duration, in this process.
    """
    import agents.study.episode as episode
    import shield.filter.deciders as deciders

    make_env, predict = episode.scenario_env, deciders.predict
    current: dict[str, Any] = {}

    def scenario_env(*args: Any, **kwargs: Any) -> Any:
        current["env"] = env = make_env(*args, **kwargs)
        return env

    def predict_true(scene: Scene, yaw_rate: Any, params: Any, accel: Any = None) -> Hypotheses:
        hyp = predict(scene, yaw_rate, params, accel)
        env = current.get("env")
        if env is None or not len(hyp):
            return hyp
        return hyp.select(on_true_route(hyp, scene, env.unwrapped.road))

    with (
        mock.patch.object(episode, "scenario_env", scenario_env),
        mock.patch.object(deciders, "predict", predict_true),
    ):
        yield


@dataclass(frozen=True)
class Pair:
    """One scenario run with the shield's own prediction and with the true routes.

    Attributes:
        scenario_id: ``family/visibility/seed``.
        family: The family.
        collided: (own, true routes): whether the episode had a collision.
        timeout: (own, true routes): whether the route timed out.
        distance_m: (own, true routes): distance driven [m].
    """

    scenario_id: str
    family: str
    collided: tuple[bool, bool]
    timeout: tuple[bool, bool]
    distance_m: tuple[float, float]


def _episode(job: tuple[Scenario, str, str, bool]) -> tuple[bool, bool, float]:
    """(collided, timed out, distance) of one episode (in a worker)."""
    from agents.study.conditions import CONDITIONS
    from agents.study.episode import run_episode
    from agents.study.local_runs import plain_policy_of, shield_config_of

    scn, condition, config, privileged = job
    with true_routes() if privileged else nullcontext():
        row, _ = run_episode(
            scn, CONDITIONS[condition], plain_policy_of(scn.family), shield_config_of(config)
        )
    crashed = bool(row.vehicle_collisions or row.static_collisions)
    return crashed, bool(row.rt), float(row.distance_m or 0.0)


def evaluate(
    scenarios: Sequence[Scenario],
    condition: str = "cri_paper",
    config: str | Path = "configs/shield.yaml",
    jobs: int = 1,
) -> list[Pair]:
    """Each scenario under ``condition`` with the shield's prediction and with the true routes."""
    jobs_ = [(s, condition, str(config), p) for s in scenarios for p in (False, True)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            out = list(pool.map(_episode, jobs_, chunksize=2))
    else:
        out = [_episode(j) for j in jobs_]
    pairs = []
    for i, s in enumerate(scenarios):
        own, true = out[2 * i], out[2 * i + 1]
        pairs.append(Pair(s.id, s.family, (own[0], true[0]), (own[1], true[1]), (own[2], true[2])))
    return pairs


def table(pairs: Sequence[Pair]) -> str:
    """Markdown: per family and in all, collided scenarios, timeouts and distance, own / true routes."""
    head = [
        "| family | scenarios | collided own / true | timeouts own / true | distance [m] own / true "
        "| collided only with true routes | timeout only with own |",
        "| --- | ---: | --- | --- | --- | ---: | ---: |",
    ]
    fams = sorted({p.family for p in pairs})
    lines = []
    for fam in [*fams, "all"]:
        ps = [p for p in pairs if fam in ("all", p.family)]
        c = [sum(p.collided[k] for p in ps) for k in (0, 1)]
        t = [sum(p.timeout[k] for p in ps) for k in (0, 1)]
        d = [float(np.mean([p.distance_m[k] for p in ps])) for k in (0, 1)]
        new_c = sum(p.collided[1] and not p.collided[0] for p in ps)
        own_t = sum(p.timeout[0] and not p.timeout[1] for p in ps)
        cells = [
            fam,
            len(ps),
            f"{c[0]} / {c[1]}",
            f"{t[0]} / {t[1]}",
            f"{d[0]:.1f} / {d[1]:.1f}",
            new_c,
            own_t,
        ]
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    return "\n".join(head + lines)
