"""The worker side of a study: run a work unit, with the policies cached per process.

A backend (:mod:`agents.backends`) calls :func:`run_unit` in a reused worker process, with
:class:`SharedWeights` (every policy's ``policy.pth`` bytes, sent to each worker once), so no
worker needs the models folder. A worker writes nothing: it returns the unit's rows and traces
to the driver (:func:`agents.study.evaluate.run_plans`).
"""

from __future__ import annotations

import io
import sys
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from agents.study.conditions import CONDITIONS, TRACE_CONDITIONS, Condition
from agents.study.ego_driver import EgoDriver, IDMDriver
from agents.study.episode import run_episode
from agents.study.rows import EpisodeRow, EpisodeTrace
from agents.study.sumo import is_sumo, run_sumo_episode

if TYPE_CHECKING:
    from agents.study.plan import RunPlan, WorkUnit


@dataclass(frozen=True)
class SharedWeights:
    """The policies a set of runs uses: model name -> (its hash, its ``policy.pth`` bytes)."""

    models: Mapping[str, tuple[str, bytes]] = field(default_factory=dict)


@dataclass(frozen=True)
class UnitResult:
    """What a worker returns for one unit: its rows (one per job, in order) and traces."""

    rows: tuple[EpisodeRow, ...]
    traces: tuple[EpisodeTrace, ...]


_POLICIES: dict[tuple[str, str], Any] = {}  # in a worker: (model name, hash or path) -> loaded policy
_SHARED_CACHE: dict[tuple, SharedWeights] = {}  # in the driver: the last set of weights sent


def _policy(unit: WorkUnit, family: str, cond: Condition, shared: SharedWeights | None) -> Any:
    """The condition's policy for the family: from the shared weights, or read from ``models``.

    With the IDM driver (``unit.ego_driver``), a fresh :class:`~agents.study.ego_driver.IDMDriver`.
    """
    from agents.train.ppo import load_policy

    if unit.ego_driver is EgoDriver.IDM:
        return IDMDriver()
    models = unit.models

    pdir = cond.policy_dir(models, family)
    weights = shared.models.get(pdir.name) if shared else None
    key = (pdir.name, weights[0] if weights else str(pdir))
    if key not in _POLICIES:
        _POLICIES[key] = load_policy(io.BytesIO(weights[1]) if weights else pdir)
    return _POLICIES[key]


def run_unit(unit: WorkUnit, shared: SharedWeights | None = None) -> UnitResult:
    """Run one work unit (a few episodes of one cell) in a worker; returns its rows and traces.

    Writes nothing: the driver is the only writer of rows. Before each episode highway-env's
    vehicle class constants are restored (:mod:`envs.highway.patches`), so a row does not
    depend on what the worker process ran before. A SUMO scenario's episode is
    :func:`agents.study.sumo.run_sumo_episode`, any other's
    :func:`agents.study.episode.run_episode`. Without ``shared``, the policies are read
    from ``unit.models``. A failing episode is a row with ``status = error``.
    """
    import warnings

    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)
    from envs.highway.patches import restore_vehicle_classes

    rows, traces = [], []
    for job in unit.jobs:
        scn, cond = job.scenario, CONDITIONS[job.condition]
        try:
            restore_vehicle_classes()
            policy = _policy(unit, scn.family, cond, shared)
            cfg = unit.condition_configs.get(cond.name, unit.shield_config)
            runner = run_sumo_episode if is_sumo(scn.family) else run_episode
            row, tr = runner(scn, cond, policy, cfg, trace=cond.name in TRACE_CONDITIONS)
            if tr is not None:
                traces.append(tr)
        except Exception as exc:  # noqa: BLE001 - recorded, the run goes on
            row = EpisodeRow.failed(scn, cond.name, f"{type(exc).__name__}: {exc}")
            traceback.print_exc(file=sys.stderr)
        rows.append(row)
    return UnitResult(tuple(rows), tuple(traces))


def shared_weights(plans: list[RunPlan]) -> SharedWeights:
    """The weights of every policy the plans use (those with something to run).

    One object per set of policies (kept), so that a warm local pool is reused by the next run.
    """
    wanted = {}
    for p in plans:
        models = p.tasks[0].models if p.tasks and p.tasks[0].ego_driver is EgoDriver.PPO else None
        for name, digest in p.settings.models.items():
            if models is not None:
                wanted[name] = (digest, models / name / "policy.pth")
    key = tuple(sorted((n, d) for n, (d, _) in wanted.items()))
    if key not in _SHARED_CACHE:
        _SHARED_CACHE.clear()
        _SHARED_CACHE[key] = SharedWeights({n: (d, f.read_bytes()) for n, (d, f) in wanted.items()})
    return _SHARED_CACHE[key]
