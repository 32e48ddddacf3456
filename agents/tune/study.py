"""``cri-shield tune``: Optuna over the CRI's open parameters and the shield's thresholds and rates.

The paper leaves the CRI's parameters to be learned (future work); this tunes them, and the
control-rate shield's, on the **calibration split only** (seeds disjoint from the evaluation
suite's), with three objectives: collisions per route (CpR, down), the composed score (CS, up)
and the mean absolute jerk (MAJ, down) of the CRI shield on the shipped, unchanged policies.

* **Search space** (:data:`SPACE`): the CRI's fusion weights (alpha, beta), its speed factor's
  reference, the RSS parameters, the envelope reach (minimum reach, lateral lanes); the mode
  thresholds, the memory decay, the side-risk lane block, the kinematic floor's trigger and
  caution fractions, the braking assumed of a leader, the crossing margin, and the per-mode
  headways and jerk bounds (each as one scale factor on the hand-set values, so that their
  order across modes is kept). Conservative thresholds are sampled as ratios to the neutral ones
  (always valid). Every value is on a grid (``step``), so the chosen YAML holds exactly what was
  evaluated.
* **Trial**: one evaluation run folder, ``DIR/trials/<config hash>/`` (the ordinary study
  machinery: rows appended and synced by the driver, resumable), of the ``cri_paper``
  condition with the trial's config on the calibration scenarios. Trial 0 is the hand-set
  ``configs/shield.yaml`` itself (enqueued), so the front is read against it.
* **Storage**: Optuna's journal file ``DIR/study.journal`` (or ``--storage sqlite:///...``), so a
  killed study resumes: ``--trials N`` is the number of finished trials the study should
  have; a trial left running by a process of this machine that has died is marked failed and
  its parameters are run again (its finished episodes are kept, by its folder).
* **Parallel trials**: ``--parallel K`` asks K trials at once and sends all their episodes to the
  backend together (the local pool or Ray, ``--backend ray [--address]``). One process a DIR (it
  is locked); several ``cri-shield tune`` processes, each with its own DIR and the same
  settings, may share one ``--storage`` (an Optuna URL such as ``sqlite:///study.db``; the study
  records the settings it was made with and refuses others).
* **Settings**: ``DIR/tune.json`` records the split, seeds, families, levels, base config and
  search space; a DIR made with other settings is refused with one line (``--new`` moves it
  aside).

Outputs (:mod:`agents.tune.output`): ``pareto.csv`` / ``pareto.md`` (every trial, the front
marked), ``pareto.png`` and ``chosen.yaml``, the chosen point as a commented shield config with
its provenance. The study's ``cri_tuned`` condition reads ``results/tune/chosen.yaml`` (the
committed study was made with ``--run-dir results/tune``); for a study of your own, give
``cri-shield evaluate --tuned-config DIR/chosen.yaml``.
"""

from __future__ import annotations

import functools
import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, TypedDict

from agents.fsutil import atomic_write_text
from agents.study.metrics import Objective, objectives_text
from agents.study.runs import check_settings_folder, config_hash, move_aside
from shield.cri.checks import integer_at_least, is_finite_number

if TYPE_CHECKING:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.trial import FrozenTrial

    from agents.backends import Backend
    from agents.study.plan import RunPlan
    from agents.study.runs import SuiteSpec
    from envs.suite import Scenario
    from shield.wrappers.config import ShieldConfig


ROOT = Path(__file__).resolve().parents[2]
DEFAULT_BASE = ROOT / "configs" / "shield.yaml"
STUDY_NAME = "cri_shield"
OBJECTIVES: tuple[Objective, ...] = tuple(Objective)  # CpR down, CS up, MAJ down: a trial's values
MAPPING_VERSION = 2  # 2: values put on their grid before the config is built
MAX_FAILED_IN_A_ROW = 3  # a study whose trials keep failing stops instead of asking forever
TUNE_CONDITION = "cri_paper"  # the CRI shield, paper-exact index; the trial's config replaces the run's


@dataclass(frozen=True)
class Param:
    """One tuned parameter: ``section.name`` in ``[low, high]`` on a grid of ``step``.

    ``name`` is a field of the section's dataclass, or one of the derived knobs of
    :func:`to_overrides` (``conservative_front_ratio``, ``conservative_cri_ratio``,
    ``headway_scale``, ``jerk_scale``).
    """

    section: str
    name: str
    low: float
    high: float
    step: float

    def __post_init__(self) -> None:
        if self.section not in ("cri", "shield"):
            raise ValueError(f"Param.section must be cri or shield, got {self.section!r}")
        if not (self.low < self.high and self.step > 0):
            raise ValueError(f"Param {self.name}: need low < high and step > 0")

    @property
    def key(self) -> str:
        """The name Optuna knows it by."""
        return f"{self.section}.{self.name}"


SPACE = (
    Param("cri", "alpha", 0.5, 0.95, 0.05),
    Param("cri", "beta", 0.5, 0.95, 0.05),
    Param("cri", "speed_ref", 0.3, 0.9, 0.05),
    Param("cri", "t_reaction", 0.3, 1.0, 0.05),
    Param("cri", "a_max", 2.0, 4.0, 0.25),
    Param("cri", "a_min", 3.0, 6.0, 0.25),
    Param("cri", "min_reach", 3.0, 8.0, 0.5),
    Param("cri", "lateral_lanes", 1.0, 2.0, 0.1),
    Param("shield", "neutral_front", 0.02, 0.10, 0.01),
    Param("shield", "conservative_front_ratio", 1.5, 3.0, 0.1),
    Param("shield", "neutral_cri", 0.2, 0.45, 0.025),
    Param("shield", "conservative_cri_ratio", 1.3, 2.2, 0.1),
    Param("shield", "decay", 0.5, 0.9, 0.05),
    Param("shield", "side_block", 0.04, 0.16, 0.01),
    Param("shield", "floor_trigger", 0.35, 0.65, 0.05),
    Param("shield", "floor_caution", 0.5, 0.9, 0.05),
    Param("shield", "lead_brake", 4.0, 8.0, 0.5),
    Param("shield", "conflict_margin", 0.5, 1.5, 0.1),
    Param("shield", "headway_scale", 0.7, 1.4, 0.05),
    Param("shield", "jerk_scale", 0.7, 1.5, 0.05),
)
_BY_KEY = {p.key: p for p in SPACE}


class Overrides(TypedDict):
    """A trial's values as overrides of the base config's ``cri`` and ``shield`` sections.

    A shield value is a float, or a value per mode (``headway``, ``jerk_limit``).
    """

    cri: dict[str, float]
    shield: dict[str, float | dict[str, float]]


_DERIVED = ("conservative_front_ratio", "conservative_cri_ratio", "headway_scale", "jerk_scale")


def _round(v: float, step: float) -> float:
    return float(round(round(v / step) * step, 6))


def default_params(base: ShieldConfig, space: tuple[Param, ...] = SPACE) -> dict[str, float]:
    """The point of the search space that is the base config itself (Optuna's names).

    Raises:
        ValueError: The base config lies outside the space (a value off its range).
    """
    sh = base.shield
    derived = {
        "conservative_front_ratio": sh.conservative_front / sh.neutral_front,
        "conservative_cri_ratio": sh.conservative_cri / sh.neutral_cri,
        "headway_scale": 1.0,
        "jerk_scale": 1.0,
    }
    out = {}
    for p in space:
        v = derived[p.name] if p.name in _DERIVED else getattr(getattr(base, p.section), p.name)
        if not p.low - 1e-9 <= v <= p.high + 1e-9:
            raise ValueError(f"base config {p.key} = {v} lies outside the search space [{p.low}, {p.high}]")
        out[p.key] = _round(v, p.step)
    return out


def to_overrides(params: dict[str, float], base: ShieldConfig) -> Overrides:
    """A trial's values as ``{"cri": {...}, "shield": {...}}`` overrides of the base config.

    Values are put on their parameter's grid first (Optuna's steps carry float noise such as
    0.8500000000000001), so a trial's config is exactly what its YAML says.
    """
    flat: dict[str, dict[str, float]] = {"cri": {}, "shield": {}}
    params = {k: _round(v, _BY_KEY[k].step) if k in _BY_KEY else float(v) for k, v in params.items()}
    for key, v in params.items():
        section, name = key.split(".", 1)
        if name not in _DERIVED:
            flat[section][name] = v
    sh, o = base.shield, flat["shield"]
    nf, nc = o.get("neutral_front", sh.neutral_front), o.get("neutral_cri", sh.neutral_cri)
    if "shield.conservative_front_ratio" in params:
        o["conservative_front"] = _round(nf * params["shield.conservative_front_ratio"], 0.001)
    if "shield.conservative_cri_ratio" in params:
        o["conservative_cri"] = min(_round(nc * params["shield.conservative_cri_ratio"], 0.001), 0.95)
    per_mode: dict[str, dict[str, float]] = {}
    for knob, field_ in (("headway_scale", "headway"), ("jerk_scale", "jerk_limit")):
        if f"shield.{knob}" in params:
            scale = params[f"shield.{knob}"]
            per_mode[field_] = {str(m): _round(v * scale, 0.01) for m, v in getattr(sh, field_).items()}
    return Overrides(cri=flat["cri"], shield={**o, **per_mode})


def trial_config(params: dict[str, float], base: ShieldConfig) -> ShieldConfig:
    """The :class:`~shield.wrappers.config.ShieldConfig` of a trial (validated)."""
    from dataclasses import replace

    ov = to_overrides(params, base)
    # the shield's fields are of several types (floats, per-mode maps): checked by ShieldParams itself
    shield = replace(base.shield, **ov["shield"])  # type: ignore[arg-type]
    return replace(base, cri=base.cri.replace(**ov["cri"]), shield=shield)


def suggest(trial: optuna.Trial, space: tuple[Param, ...] = SPACE) -> dict[str, float]:
    """Ask an Optuna trial for every parameter of the space; returns Optuna's names and values."""
    return {p.key: trial.suggest_float(p.key, p.low, p.high, step=p.step) for p in space}


@dataclass(frozen=True)
class TuneSettings:
    """What a tuning folder's trials depend on (``DIR/tune.json``)."""

    split: str
    base_seed: int
    seeds_per_cell: int
    families: tuple[str, ...]
    levels: tuple[str, ...]
    base_config: str  # hash of the parsed base config
    space: str  # hash of the search space
    models: str  # hash of the policies used
    condition: str = TUNE_CONDITION
    objectives: tuple[str, ...] = tuple(f"{o.value} ({o.direction})" for o in OBJECTIVES)
    mapping: int = MAPPING_VERSION  # how a point becomes a config (to_overrides): bump on a change

    def as_dict(self) -> dict[str, object]:
        """JSON-ready."""
        from dataclasses import asdict

        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def check_tune_folder(run: Path, settings: TuneSettings, new: bool) -> str:
    """``"fresh"``, ``"resume"`` or ``"replace"``; another folder's settings: one-line ValueError."""

    def read(path: Path) -> dict:
        return json.loads(path.read_text(encoding="utf-8")).get("settings", {})

    return check_settings_folder(run, "tune.json", settings.as_dict(), new=new, what="tuning", read=read)


def _alive_here(trial: FrozenTrial) -> bool:
    """Whether a running trial's process is alive (trials of other machines: assumed so)."""
    host, pid = trial.user_attrs.get("host"), trial.user_attrs.get("pid")
    if host != socket.gethostname() or not isinstance(pid, int):
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return pid != os.getpid()  # our own pid at the start: reused from a dead process


def recover_stale(study: optuna.Study) -> int:
    """Mark trials left running by dead processes of this machine failed; run their params again."""
    from optuna.trial import TrialState

    n = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if not _alive_here(t):
            study.tell(t.number, state=TrialState.FAIL)
            keep = {k: v for k, v in t.user_attrs.items() if k not in ("host", "pid", "commit")}
            study.enqueue_trial(t.params, user_attrs={**keep, "rerun_of": t.number})
            n += 1
    return n


def _lock_folder(run: Path) -> IO[str]:
    """An exclusive lock on ``run`` (one ``cri-shield tune`` a folder); returns the open lock file."""
    f = open(run / ".tune.lock", "w")  # noqa: SIM115 - kept open: the lock lives as long as it
    try:
        import fcntl
    except ImportError:  # no fcntl (Windows): no lock
        return f
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ValueError(
            f"{run}: another cri-shield tune is running on this folder (share a --storage "
            "from another --run-dir instead)"
        ) from None
    return f


def _claim_study(study: optuna.Study, settings: TuneSettings) -> None:
    """Tie the study to the folder's settings; a study made with others is one-line ValueError."""
    digest = config_hash(settings.as_dict())
    found = study.user_attrs.get("settings_hash")
    if found is None and study.trials:
        raise ValueError(
            f"study {study.study_name}: has trials but no settings of cri-shield tune; use another --storage"
        )
    if found is None:
        study.set_user_attr("settings_hash", digest)
        study.set_user_attr("settings", settings.as_dict())
    elif found != digest:
        theirs = study.user_attrs.get("settings", {})
        diff = next((k for k, v in settings.as_dict().items() if theirs.get(k) != v), "settings")
        raise ValueError(
            f"study {study.study_name} in the storage was made with other settings ({diff}: "
            f"{theirs.get(diff)!r} there, {settings.as_dict().get(diff)!r} here); use another "
            "--storage"
        )


def open_study(run: Path, storage: str | None, seed: int, parallel: int) -> optuna.Study:
    """Create or load the study (journal file in ``run`` unless ``storage`` is an Optuna URL).

    The TPE sampler (multivariate, 10 random start-up trials, the constant liar when trials run
    in parallel) is seeded with ``seed`` plus the number of trials already in the study (plus
    the process id with a ``storage`` URL, which several processes may share).
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage:
        store: str | JournalStorage = storage
    else:
        store = JournalStorage(JournalFileBackend(str(run / "study.journal")))
    directions = [o.direction for o in OBJECTIVES]
    where = storage or run / "study.journal"
    try:
        study = optuna.create_study(
            storage=store, study_name=STUDY_NAME, directions=directions, load_if_exists=True
        )
    except Exception as exc:  # noqa: BLE001 - a bad URL, a missing driver (sqlalchemy's own errors)
        raise ValueError(f"--storage {where}: {str(exc).splitlines()[0]}") from None
    found = [d.name.lower() for d in study.directions]
    if found != directions:
        raise ValueError(
            f"--storage {where}: study {STUDY_NAME} there has other objectives' directions ({found})"
        )
    # seeded by the trials already there: a resumed study draws new points, not its first ones again
    # (with a shared --storage, several processes open it at once: their pids keep them apart)
    start = seed + len(study.trials) + (os.getpid() if storage else 0)
    study.sampler = optuna.samplers.TPESampler(
        seed=start, multivariate=True, n_startup_trials=10, constant_liar=parallel > 1
    )
    return study


def objective_values(run_dir: Path) -> tuple[float, ...] | None:
    """(CpR, CS, MAJ) of a finished trial folder; None when an episode failed."""
    from agents.report.build import aggregate, load
    from agents.study.rows import latest_rows, read_rows

    rows = list(latest_rows(read_rows(run_dir)).values())
    if not rows or not all(r.ok for r in rows):
        return None
    agg = aggregate(list(load(run_dir)[TUNE_CONDITION].values()))
    values = tuple(float(agg[o.value]) for o in OBJECTIVES)
    return values if all(is_finite_number(v) for v in values) else None


def _plan_trial(
    run: Path, params: dict[str, float], base: ShieldConfig, scenarios: list[Scenario], suite: SuiteSpec
) -> RunPlan:
    """The trial's run folder (by its config's hash) with its YAML, and its evaluation plan."""
    from agents.study.plan import plan_run
    from agents.tune.output import config_yaml

    cfg = trial_config(params, base)
    folder = run / "trials" / config_hash(cfg)[:12]
    folder.mkdir(parents=True, exist_ok=True)
    yaml_path = folder / "shield.yaml"
    header = [f"trial config, params {json.dumps(params)}"]
    atomic_write_text(yaml_path, config_yaml(cfg, base, header=header))
    return plan_run(folder, scenarios, [TUNE_CONDITION], shield_config=yaml_path, suite=suite)


@functools.cache
def _commit() -> str:
    """This process's git commit (asked once)."""
    from agents.train.ppo import git_commit

    return git_commit()


def _ask(study: optuna.Study, k: int) -> list[tuple[optuna.Trial, dict[str, float]]]:
    out = []
    for _ in range(k):
        trial = study.ask()
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        trial.set_user_attr("commit", _commit())
        out.append((trial, suggest(trial)))
    return out


def _finished(study: optuna.Study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def run_trials(
    study: optuna.Study,
    run: Path,
    base: ShieldConfig,
    scenarios: list[Scenario],
    suite: SuiteSpec,
    *,
    trials: int,
    backend: Backend,
    parallel: int = 1,
    progress: bool = False,
) -> int:
    """Ask, evaluate and tell until the study has ``trials`` complete trials; returns how many ran."""
    from optuna.trial import TrialState

    from agents.study.evaluate import run_plans

    ran = failed_in_a_row = 0
    while _finished(study) < trials:
        if failed_in_a_row >= MAX_FAILED_IN_A_ROW:
            raise ValueError(
                f"{run}: {failed_in_a_row} trials in a row failed (their episodes' errors are "
                "in DIR/trials/*/episodes.csv); stopped"
            )
        batch = _ask(study, min(parallel, trials - _finished(study)))
        plans = [_plan_trial(run, params, base, scenarios, suite) for _, params in batch]
        unique = {p.run: p for p in plans}  # two trials of a batch on one grid point: run it once
        run_plans(list(unique.values()), backend, progress=progress)
        for (trial, _), plan in zip(batch, plans):
            values = objective_values(plan.run)
            trial.set_user_attr("folder", str(plan.run.relative_to(run)))
            trial.set_user_attr("folder_abs", str(plan.run.resolve()))
            if values is None:
                study.tell(trial, state=TrialState.FAIL)
                failed_in_a_row += 1
                print(f"trial {trial.number}: an episode failed (see {plan.run}); marked failed")
            else:
                study.tell(trial, list(values))
                failed_in_a_row = 0
                print(f"trial {trial.number}: {objectives_text(values)}")
            ran += 1
    return ran


def tune_settings(
    base: ShieldConfig, scenarios: list[Scenario], suite: SuiteSpec, models: dict[str, str]
) -> TuneSettings:
    """The settings fingerprint of a tuning folder."""
    return TuneSettings(
        split=suite["split"],
        base_seed=suite["base_seed"],
        seeds_per_cell=suite["seeds_per_cell"],
        families=tuple(suite["families"]),
        levels=tuple(suite["levels"]),
        base_config=config_hash(base),
        space=config_hash({"space": [p.__dict__ for p in SPACE]}),
        models=config_hash(models),
    )


def tune(
    run_dir: str | Path,
    *,
    trials: int,
    backend: Backend,
    scenarios: list[Scenario],
    suite: SuiteSpec,
    base_config: str | Path | None = None,
    storage: str | None = None,
    seed: int = 0,
    parallel: int = 1,
    new: bool = False,
    progress: bool = False,
    choose: str = "safety_first",
) -> Path:
    """Run (or resume) a tuning study to ``trials`` complete trials, then write its outputs.

    Raises:
        ValueError: Bad sizes, a base config that does not load or lies outside the space, a
            folder made with other settings, an unusable storage: one line each.
    """
    from agents.study.conditions import DEFAULT_MODELS
    from agents.study.plan import used_models
    from agents.tune.output import write_outputs
    from shield.wrappers.config import load_shield_config

    _check_args(trials, parallel, suite, choose)
    base_path = Path(base_config) if base_config else DEFAULT_BASE
    base = load_shield_config(base_path)
    start = default_params(base)
    models = used_models(DEFAULT_MODELS, scenarios, [TUNE_CONDITION])
    settings = tune_settings(base, scenarios, suite, models)
    run = Path(run_dir)
    action = check_tune_folder(run, settings, new)
    if action == "replace":
        print(f"# --new: moved the old tuning folder to {move_aside(run)}")
    run.mkdir(parents=True, exist_ok=True)
    lock = _lock_folder(run)  # held until this function returns
    try:
        study = open_study(run, storage, seed, parallel)
        _claim_study(study, settings)
        _write_tune_json(run, settings, base_path)
        _prepare(study, start)
        print(f"# study {STUDY_NAME} in {run}: {_finished(study)} complete trial(s); running to {trials}")
        run_trials(
            study,
            run,
            base,
            scenarios,
            suite,
            trials=trials,
            backend=backend,
            parallel=parallel,
            progress=progress,
        )
        return write_outputs(study, run, base, base_path, settings, rule=choose)
    finally:
        lock.close()


def _check_args(trials: int, parallel: int, suite: SuiteSpec, choose: str) -> None:
    """One-line ValueErrors for bad sizes, a rule that does not exist, another split than calibration."""
    from agents.tune.output import RULES

    if choose not in RULES:
        raise ValueError(f"--choose must be one of {', '.join(RULES)}, got {choose!r}")
    integer_at_least("--trials", trials, 1)
    integer_at_least("--parallel", parallel, 1)
    if suite.get("split") != "calibration":
        raise ValueError(f"tuning runs on the calibration split only, got split {suite.get('split')!r}")


def _write_tune_json(run: Path, settings: TuneSettings, base_path: Path) -> None:
    """``DIR/tune.json``: the folder's settings and base config, and when it was last opened."""
    info = {
        "settings": settings.as_dict(),
        "base_config_path": str(base_path),
        "updated": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    atomic_write_text(run / "tune.json", json.dumps(info, indent=2) + "\n")


def _prepare(study: optuna.Study, start: dict[str, float]) -> None:
    """Enqueue the hand-set defaults once; rerun the parameters of trials left by dead processes."""
    if not any(t.user_attrs.get("defaults") for t in study.trials):
        study.enqueue_trial(start, user_attrs={"defaults": True})
    stale = recover_stale(study)
    if stale:
        print(f"# {stale} trial(s) left running by a dead process: marked failed, their parameters rerun")
