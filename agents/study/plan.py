"""Planning a study run: validate every input, check the run folder, list the work to do.

:func:`plan_run` writes nothing: it loads the shield configs, hashes the policies the run
needs, compares the settings with the folder's (:mod:`agents.study.runs`) and, on a resume,
leaves out the episodes that finished (a failed one runs again). The pending episodes are
grouped by (family, visibility) cell into :class:`WorkUnit` s, which a backend runs
(:func:`agents.study.workers.run_unit`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from agents.study.conditions import (
    CONDITIONS,
    DEFAULT_MODELS,
    DEFAULT_SHIELD_CONFIG,
    check_conditions,
    condition_configs,
    condition_hash,
)
from agents.study.ego_driver import IDM_MODEL, EgoDriver, idm_fingerprint
from agents.study.rows import EpisodeRow, latest_rows, read_rows
from agents.study.runs import RunSettings, SuiteSpec, check_folder, config_hash, model_hash, scenarios_hash
from agents.study.sumo import check_sumo, is_sumo
from shield.cri.checks import integer_at_least

if TYPE_CHECKING:
    from envs.suite import Scenario
    from shield.wrappers.config import ShieldConfig

DEFAULT_UNIT_SIZE = 4  # episodes per work unit: small enough to balance, large enough to be cheap


@dataclass(frozen=True)
class Job:
    """One episode to run: a scenario under a condition (by name)."""

    scenario: Scenario
    condition: str


@dataclass(frozen=True)
class WorkUnit:
    """Episodes of one (family, visibility) cell, sent to a worker as one piece of work.

    Attributes:
        family: The cell's family.
        visibility: The cell's visibility level.
        jobs: The episodes, in order.
        run_dir: The run folder the driver writes the rows to (a worker writes nothing).
        models: The models folder (where a worker without shared weights reads the policies).
        shield_config: The run's parsed shield config.
        condition_configs: The parsed configs of the conditions that bring their own.
        ego_driver: Who drives the ego: each condition's policy, or the IDM/MOBIL driver.
    """

    family: str
    visibility: str
    jobs: tuple[Job, ...]
    run_dir: Path
    models: Path
    shield_config: ShieldConfig
    condition_configs: Mapping[str, ShieldConfig] = field(default_factory=dict)
    ego_driver: EgoDriver = EgoDriver.PPO

    @property
    def cell(self) -> str:
        """``<family>_<visibility>``: the name of the cell's part and trace files."""
        return f"{self.family}_{self.visibility}"


@dataclass(frozen=True)
class RunPlan:
    """A validated evaluation run, ready to start (see :func:`plan_run`).

    Attributes:
        run: The run folder.
        settings: Its settings fingerprint (``settings.json``).
        action: ``"fresh"``, ``"resume"`` or ``"replace"`` (``--new``: move the old folder aside).
        tasks: One work unit per (family, visibility) cell with episodes to run (all of them).
        done: Episodes already finished (status ok).
        retry: Episodes that errored before and run again.
        pending: Episodes to run in all (``retry`` included).
    """

    run: Path
    settings: RunSettings
    action: str
    tasks: tuple[WorkUnit, ...]
    done: int
    retry: int
    pending: int

    def units(self, size: int = DEFAULT_UNIT_SIZE) -> list[WorkUnit]:
        """The pending episodes as work units of at most ``size`` episodes, cell by cell."""
        integer_at_least("--unit-size", size, 1)
        return [
            replace(t, jobs=t.jobs[i : i + size]) for t in self.tasks for i in range(0, len(t.jobs), size)
        ]

    def describe(self) -> str:
        """One line on what the run will do."""
        if self.action == "resume":
            return (
                f"# resuming {self.run}: {self.done} episodes done, retrying {self.retry} that "
                f"failed, {self.pending} to run"
            )
        if self.action == "replace":
            return f"# --new: the old {self.run} is moved aside; {self.pending} episodes to run"
        return f"# {self.pending} episodes to run"


def used_models(
    models: Path, scenarios: list[Scenario], conditions: list[str], ego_driver: EgoDriver = EgoDriver.PPO
) -> dict[str, str]:
    """Hash of every policy the run needs, by model name; a missing one is a ValueError naming it.

    With the IDM driver, the one entry :data:`~agents.study.ego_driver.IDM_MODEL` (highway-env's
    version and IDM/MOBIL constants): every condition must then be one that drives its
    family's plain policy, with the plain observation.
    """
    if ego_driver is EgoDriver.IDM:
        return _idm_models(scenarios, conditions)
    out: dict[str, str] = {}
    for fam in dict.fromkeys(s.family for s in scenarios):  # in the suite's order
        for c in conditions:
            cond = CONDITIONS[c]
            if not cond.applies_to(fam):
                continue
            pdir = cond.policy_dir(models, fam)
            if pdir.name in out:
                continue
            if not (pdir / "policy.pth").is_file():
                raise ValueError(
                    f"models folder {models}: no policy weights {pdir.name}/policy.pth "
                    f"(condition {c}, family {fam})"
                )
            out[pdir.name] = model_hash(pdir)
    return out


def _idm_models(scenarios: list[Scenario], conditions: list[str]) -> dict[str, str]:
    """The IDM driver's entry of the run's models (:func:`used_models`), after checking the run."""
    for c in conditions:
        cond = CONDITIONS[c]
        if cond.policy != "plain" or cond.observation:
            raise ValueError(f"--ego-driver idm: condition {c} drives its own policy {cond.policy!r}")
    sumo = sorted({s.family for s in scenarios if is_sumo(s.family)})
    if sumo:
        raise ValueError(f"--ego-driver idm: highway-env families only, not SUMO's {','.join(sumo)}")
    return {IDM_MODEL: idm_fingerprint()}


def _pending(
    scenarios: list[Scenario], conditions: list[str], latest: Mapping[tuple[str, str], EpisodeRow]
) -> tuple[dict[tuple[str, str], list[Job]], int, int]:
    """The episodes to run by cell, and how many are done and how many are retried."""
    cells: dict[tuple[str, str], list[Job]] = {}
    done = retry = 0
    for scn in scenarios:
        for c in conditions:
            if not CONDITIONS[c].applies_to(scn.family):
                continue
            prev = latest.get((c, scn.id))
            if prev is not None and prev.ok:
                done += 1
                continue
            retry += prev is not None
            cells.setdefault((scn.family, scn.visibility), []).append(Job(scn, c))
    return cells, done, retry


def plan_run(
    run_dir: str | Path,
    scenarios: list[Scenario],
    conditions: list[str],
    *,
    models: str | Path | None = None,
    shield_config: str | Path | None = None,
    tuned_config: str | Path | None = None,
    suite: SuiteSpec | None = None,
    new: bool = False,
    ego_driver: EgoDriver = EgoDriver.PPO,
) -> RunPlan:
    """Validate every input and the run folder, and list what is to run; writes nothing.

    Args:
        run_dir: The run folder.
        scenarios: The scenarios (:func:`envs.suite.build_suite`, or SUMO's:
            :func:`agents.study.sumo.build_sumo_suite`).
        conditions: Condition names (:data:`~agents.study.conditions.CONDITIONS`).
        models: The models folder (default: the shipped ``models/``).
        shield_config: The run's shield YAML (default ``configs/shield.yaml``).
        tuned_config: Replaces the shield config of the conditions that bring their own
            (``cri_tuned``: by default ``results/tune/chosen.yaml``).
        suite: How the scenarios were asked for (part of the settings; None: not given).
        new: Move a folder with other settings aside instead of refusing it.
        ego_driver: Who drives the ego (:mod:`agents.study.ego_driver`): each condition's policy, or
            highway-env's IDM/MOBIL for every condition (recorded in the settings' models).

    Raises:
        ValueError: An unknown condition, a shield config that does not load (ConfigError), a
            missing policy, no scenario, SUMO scenarios without libsumo or with a condition
            that does not run on SUMO, or a folder holding rows made with other settings
            (:class:`~agents.study.runs.SettingsMismatch`), each with one line naming it.
    """
    from shield.wrappers.config import load_shield_config

    check_conditions(conditions)
    if not scenarios:
        raise ValueError("no scenario to run")
    check_sumo(scenarios, conditions)
    models = Path(models) if models else DEFAULT_MODELS
    shield_config = Path(shield_config) if shield_config else DEFAULT_SHIELD_CONFIG
    cfg = load_shield_config(shield_config)
    if not models.is_dir():
        raise ValueError(f"models folder {models}: no such directory")
    own = condition_configs(conditions, tuned_config)
    settings = _settings(scenarios, conditions, cfg, shield_config, models, own, suite, ego_driver)
    run = Path(run_dir)
    action = check_folder(run, settings, new=new)
    latest = latest_rows(read_rows(run)) if action == "resume" else {}
    cells, done, retry = _pending(scenarios, conditions, latest)
    own_cfgs = {c: c_cfg for c, (_, c_cfg) in own.items()}
    tasks = tuple(
        WorkUnit(f, v, tuple(jobs), run, models, cfg, own_cfgs, ego_driver)
        for (f, v), jobs in sorted(cells.items())
    )
    pending = sum(len(t.jobs) for t in tasks)
    return RunPlan(run, settings, action, tasks, done, retry, pending)


def _settings(
    scenarios: list[Scenario],
    conditions: list[str],
    cfg: ShieldConfig,
    shield_config: Path,
    models: Path,
    own: dict[str, tuple[Path, ShieldConfig]],
    suite: SuiteSpec | None,
    ego_driver: EgoDriver,
) -> RunSettings:
    """The run's settings fingerprint (hashes the policies it uses: a missing one is a ValueError)."""
    names = sorted(set(conditions))
    return RunSettings(
        scenarios=scenarios_hash(scenarios),
        n_scenarios=len(scenarios),
        conditions=tuple(names),
        shield_config=config_hash(cfg),
        models=used_models(models, scenarios, conditions, ego_driver),
        suite=suite,
        condition_defs={c: condition_hash(c, own) for c in names},
        info={
            "shield_config_path": str(shield_config),
            "models_dir": str(models),
            **{f"{c}_shield_config_path": str(p) for c, (p, _) in own.items()},
        },
    )
