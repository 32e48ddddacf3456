"""``cri-shield evaluate``: policies x conditions x the scenario suite -> one CSV row per episode.

The study in modules: the conditions (:mod:`agents.study.conditions`), one episode
(:mod:`agents.study.episode`), its row (:mod:`agents.study.rows`), the plan and its work units
(:mod:`agents.study.plan`), the worker side (:mod:`agents.study.workers`), the run folder's
settings (:mod:`agents.study.runs`); this module drives a run.

Conditions (the same seeded scenarios for all; paired comparisons are by scenario):

==================  ============================================================================
baseline            the plain PPO policy of the family, unshielded (the Transfuser++ stand-in)
cri_paper           the same policy with the CRI shield at test time, paper-exact CRI
cri_extent          the same, with the project's extent-aware TTC variant of the CRI
cri_conflict        the same, with the project's conflict-aware (time to first contact) variant
rule                the same policy with the rule-based shield (RSS / TTC brake, safe-gap lane
                    changes; ``shield.filter.rule_shield``), through the same adapters at the same rate
floor               the same policy with the kinematic floor alone (``shield.filter.deciders.FloorDecider``:
                    in-path braking, crossing yield/clear, fixed comfort; no CRI modes)
authority           the same policy with the shield's extra braking authority and no CRI
                    decision: the ego's speed grid extended down to 0 m/s (ablation)
trained_obs         PPO trained with CRIObservation (highway family only)
trained_reward      PPO trained with CRIReward (highway family only)
trained_reward_s1   the same config trained with seed 1 (and ``_s2``: seed 2); reported with
                    ``trained_reward`` over the training seeds (:mod:`agents.report.seeds`)
trained_shield      PPO trained with the CRI shield in the loop, evaluated shielded (highway)
cri_tuned           the CRI shield with the tuned config (``cri-shield tune``'s chosen point,
                    ``results/tune/chosen.yaml``; ``--tuned-config`` for another)
==================  ============================================================================

The episodes go out as *work units* of a few episodes (``--unit-size``, default 4) to a backend
(:mod:`agents.backends`: a local pool of reused worker processes, or Ray with ``--backend ray``);
this process, the driver, is the only writer of rows: each finished unit's rows are appended to
``RUN_DIR/parts/<family>_<visibility>.csv`` (flushed and synced), so an interrupted run resumes
where it stopped and loses no finished episode; a failing episode is recorded with
``status = error``, the run goes on, and a resumed run retries it. A run folder resumes only
with the same settings (``RUN_DIR/settings.json``, see :mod:`agents.study.runs`); every input is
validated before anything is written. Workers restore highway-env's vehicle class constants
before every episode (:mod:`envs.highway.patches`: intersection-v0 changes them for the whole
process), so a row is the same whatever ran before it in that worker, on either backend. At the
end the parts are merged into ``RUN_DIR/episodes.csv``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from agents.backends import Backend
from agents.study.ego_driver import EgoDriver
from agents.study.plan import DEFAULT_UNIT_SIZE, RunPlan, WorkUnit, plan_run
from agents.study.rows import EpisodeRow, EpisodeTrace, append_rows, append_traces, merge_rows
from agents.study.runs import SuiteSpec, move_aside, write_run_info, write_settings
from agents.study.workers import run_unit, shared_weights

if TYPE_CHECKING:
    from envs.suite import Scenario


def _start(plan: RunPlan, argv: list[str] | None) -> None:
    """Claim the run folder (move an old one aside with --new) and record its settings."""
    run = plan.run
    if plan.action == "replace":
        print(f"# moved the old run folder to {move_aside(run)}")
    (run / "parts").mkdir(parents=True, exist_ok=True)
    (run / "traces").mkdir(parents=True, exist_ok=True)
    write_settings(run, plan.settings)
    if argv is not None:
        s = plan.settings
        write_run_info(run, argv, scenarios=s.n_scenarios, conditions=list(s.conditions), suite=s.suite)


def _write_unit(unit: WorkUnit, rows: tuple[EpisodeRow, ...], traces: tuple[EpisodeTrace, ...]) -> None:
    """The driver's write of one finished unit: its traces, then its rows (each synced)."""
    if traces:
        append_traces(unit.run_dir / "traces" / f"{unit.cell}.jsonl", traces)
    append_rows(unit.run_dir / "parts" / f"{unit.cell}.csv", rows)


def run_plans(
    plans: list[RunPlan],
    backend: Backend,
    *,
    progress: bool = True,
    unit_size: int = DEFAULT_UNIT_SIZE,
    argv: list[str] | None = None,
) -> list[Path]:
    """Start planned runs on a backend (:mod:`agents.backends`): every pending episode, then merge.

    The episodes of all the plans go out together as work units of ``unit_size`` episodes; this
    process (the driver) is the only writer of rows, appending each finished unit's rows to its
    run folder's part file (flushed and synced). A unit the backend could not run is recorded as
    ``status = error`` rows (a resumed run retries them).

    Returns:
        The run folders, each with its merged ``episodes.csv``.
    """
    units = [u for p in plans for u in p.units(unit_size)]
    for p in plans:
        _start(p, argv)
    bar = None
    if progress and units:
        from tqdm import tqdm  # type: ignore[import-untyped]

        bar = tqdm(total=sum(len(u.jobs) for u in units), desc="episodes", unit="ep")
    for out in backend.run(run_unit, units, shared_weights(plans)):
        unit = units[out.index]
        if out.error is not None:
            print(f"work unit {unit.family}/{unit.visibility} failed: {out.error}", file=sys.stderr)
            rows = tuple(EpisodeRow.failed(j.scenario, j.condition, out.error) for j in unit.jobs)
            traces: tuple[EpisodeTrace, ...] = ()
        else:
            result = out.value()
            rows, traces = result.rows, result.traces
        _write_unit(unit, rows, traces)
        if bar is not None:
            bar.update(len(unit.jobs))
    if bar is not None:
        bar.close()
    return [merge_rows(p.run).parent for p in plans]


def run_plan(
    plan: RunPlan,
    *,
    jobs: int = 2,
    backend: Backend | None = None,
    progress: bool = True,
    unit_size: int = DEFAULT_UNIT_SIZE,
    argv: list[str] | None = None,
) -> Path:
    """Start one planned run (:func:`run_plans`); without ``backend``, a local pool of ``jobs``."""
    from agents.backends import LocalBackend

    if backend is None:
        with LocalBackend(jobs) as own:
            return run_plans([plan], own, progress=progress, unit_size=unit_size, argv=argv)[0]
    return run_plans([plan], backend, progress=progress, unit_size=unit_size, argv=argv)[0]


def evaluate(
    run_dir: str | Path,
    scenarios: list[Scenario],
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    tuned_config: str | Path | None = None,
    jobs: int = 2,
    backend: Backend | None = None,
    progress: bool = True,
    suite: SuiteSpec | None = None,
    new: bool = False,
    argv: list[str] | None = None,
    ego_driver: EgoDriver = EgoDriver.PPO,
) -> Path:
    """Run every pending (scenario, condition) and merge the rows into ``episodes.csv``.

    :func:`~agents.study.plan.plan_run` (validation, settings check) then :func:`run_plan`;
    see them.
    """
    plan = plan_run(
        run_dir,
        scenarios,
        conditions,
        models=models,
        shield_config=shield_config,
        tuned_config=tuned_config,
        suite=suite,
        new=new,
        ego_driver=ego_driver,
    )
    return run_plan(plan, jobs=jobs, backend=backend, progress=progress, argv=argv)
