"""The falsification search: Optuna minimises the robustness over a target's space, resumably.

A search folder ``DIR`` holds:

* ``falsify.json``: the settings (target, shield, sampler, search seed, the space's hash, the
  episode's control period and action set); a folder made with other settings is refused with
  one line (``new`` moves it aside, as ``cri-shield tune`` does);
* ``study.journal``: Optuna's journal storage, the record of every evaluation: a killed search
  resumes from it (``budget`` is the number of finished evaluations the study should have); an
  evaluation left running by a dead process is marked failed and its point run again
  (:func:`agents.tune.study.recover_stale`), and an evaluation that raises is retried once;
* ``evaluations.csv``: one row per finished evaluation (rewritten atomically from the journal);
* ``counterexamples/NNNN.yaml``: every collision, feasible or not (:mod:`agents.falsify.counterexample`);
* ``run.json``: the commands that made the folder, with the git commit.

The sampler is Optuna's: ``tpe`` (multivariate TPE, 10 random start-up trials), ``cmaes``
(CMA-ES, 10 random start-up trials; the ``cmaes`` package), ``gp`` (Gaussian-process Bayesian
optimisation, ``GPSampler``, 10 random start-up trials; torch) or ``random``; each seeded with the
search seed plus the number of trials already in the study, so that a resumed search draws new
points. The episode seed of trial ``n`` is ``1000 * seed + n`` (the noise's seed).
"""

from __future__ import annotations

import csv
import io
import json
import os
import socket
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

from agents.falsify.episode import ACTION_SET, DT, Evaluation, evaluate
from agents.falsify.space import SPACES, Param, Target
from agents.fsutil import atomic_write_text
from agents.study.runs import check_settings_folder, config_hash, move_aside, write_run_info
from shield.cri.checks import integer_at_least
from shield.cri.enums import StrEnum
from shield.filter.contracts import ShieldKind

if TYPE_CHECKING:
    import optuna

SETTINGS_FILE = "falsify.json"
EVALUATIONS_FILE = "evaluations.csv"
STUDY_NAME = "falsify"
ROBUSTNESS_VERSION = 2  # bump when the robustness or the oracle changes (2: the oracle reacts at the threat)
MAX_FAILED_IN_A_ROW = 3
ROW_FIELDS = ("number", "robustness", "crashed", "feasible", "oracle_plan", "crash_time", "min_gap", "seed")


class Sampler(StrEnum):
    """Optuna's samplers the search may use."""

    TPE = "tpe"
    CMAES = "cmaes"
    GP = "gp"
    RANDOM = "random"


@dataclass(frozen=True)
class FalsifySettings:
    """What a search folder's evaluations depend on (``falsify.json``)."""

    target: str
    shield: str
    sampler: str
    seed: int
    space: str  # hash of the parameter space
    dt: float = DT
    action_set: str = ACTION_SET.value
    robustness: int = ROBUSTNESS_VERSION


def settings_for(target: Target, shield: ShieldKind, sampler: Sampler, seed: int) -> FalsifySettings:
    """The settings of a search.

    ``space`` is the hash of the target's parameter space (:data:`~agents.falsify.space.SPACES`)
    and, for a highway-env family, of what its episodes depend on besides the code
    (:func:`agents.falsify.family.context`: the policy's weights, the shield config); ``dt``
    and ``action_set`` are the battery episode's.
    """
    params = [asdict(p) for p in SPACES[target]]
    if target.is_family:
        from agents.falsify.family import context

        space = config_hash({"params": params, **context(target)})
    else:
        space = config_hash(params)
    return FalsifySettings(target.value, shield.value, sampler.value, seed, space)


def _settings_json(run: Path) -> dict:
    """``run/falsify.json`` as written (no check of its fields)."""
    return json.loads((run / SETTINGS_FILE).read_text(encoding="utf-8"))


def read_settings(run: Path) -> FalsifySettings:
    """A search folder's settings (``falsify.json``); a file that is not one: one-line ValueError."""
    raw = _settings_json(run)
    names = {f.name for f in fields(FalsifySettings)}
    if not isinstance(raw, dict) or not names <= set(raw):
        missing = sorted(names - set(raw)) if isinstance(raw, dict) else sorted(names)
        raise ValueError(f"{run / SETTINGS_FILE}: not a search's settings (missing {missing[0]!r})")
    return FalsifySettings(**{k: raw[k] for k in names})


def search_folders(campaign: Path) -> list[Path]:
    """Every search folder of a campaign (``runs/<target>/<shield>/<sampler>-s<seed>/``), sorted."""
    return sorted(p.parent for p in campaign.glob(f"runs/*/*/*/{SETTINGS_FILE}"))


def searches_in(folder: Path) -> list[Path]:
    """``folder`` itself if it is a search, else every search under its ``runs/``."""
    if (folder / SETTINGS_FILE).is_file():
        return [folder]
    found = search_folders(folder)
    if not found:
        raise ValueError(f"{folder}: neither a search folder nor a campaign with runs/")
    return found


def check_folder(run: Path, settings: FalsifySettings, new: bool) -> str:
    """``"fresh"``, ``"resume"`` or ``"replace"``; a folder of other settings: one-line ValueError."""
    return check_settings_folder(run, SETTINGS_FILE, asdict(settings), new=new, what="falsification")


def make_sampler(sampler: Sampler, seed: int) -> optuna.samplers.BaseSampler:
    """Optuna's sampler ``sampler`` seeded with ``seed``."""
    import optuna

    if sampler is Sampler.RANDOM:
        return optuna.samplers.RandomSampler(seed=seed)
    if sampler is Sampler.CMAES:
        import importlib.util

        if importlib.util.find_spec("cmaes") is None:
            raise ValueError("--sampler cmaes needs the cmaes package (pip install cmaes)")
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=10, warn_independent_sampling=False)
    if sampler is Sampler.GP:
        # a noisy objective: the episode's noise seed changes with every trial
        return optuna.samplers.GPSampler(seed=seed, n_startup_trials=10, deterministic_objective=False)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=10)


def open_study(run: Path, settings: FalsifySettings) -> optuna.Study:
    """Create or load the study of ``run`` (its journal), its sampler seeded as the module says."""
    import warnings

    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    store = JournalStorage(JournalFileBackend(str(run / "study.journal")))
    study = optuna.create_study(
        storage=store, study_name=STUDY_NAME, direction="minimize", load_if_exists=True
    )
    study.sampler = make_sampler(Sampler(settings.sampler), settings.seed + len(study.trials))
    return study


def suggest(trial: optuna.Trial, space: tuple[Param, ...]) -> dict[str, float]:
    """Ask ``trial`` for every parameter of ``space``."""
    return {
        p.name: float(trial.suggest_int(p.name, int(p.low), int(p.high)))
        if p.integer
        else trial.suggest_float(p.name, p.low, p.high)
        for p in space
    }


def _finished(study: optuna.Study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


#: Called with (trial number, params, episode seed, evaluation) after each finished evaluation.
OnEvaluation = Callable[[int, dict[str, float], int, Evaluation], None]


def _one(study: optuna.Study, settings: FalsifySettings, on_eval: OnEvaluation) -> bool:
    """Ask, evaluate and tell one trial; whether it finished (False: it raised, and is queued again)."""
    from optuna.trial import TrialState

    trial = study.ask()
    trial.set_user_attr("host", socket.gethostname())
    trial.set_user_attr("pid", os.getpid())
    params = suggest(trial, SPACES[Target(settings.target)])
    seed = 1000 * settings.seed + trial.number
    try:
        ev = evaluate(Target(settings.target), ShieldKind(settings.shield), params, seed)
    except Exception as exc:  # noqa: BLE001 - an evaluation's error is recorded and retried once
        trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
        study.tell(trial, state=TrialState.FAIL)
        if "rerun_of" not in trial.user_attrs:
            study.enqueue_trial(params, user_attrs={"rerun_of": trial.number})
        return False
    for k, v in asdict(ev).items():
        trial.set_user_attr(k, v)
    trial.set_user_attr("seed", seed)
    study.tell(trial, ev.robustness)
    on_eval(trial.number, params, seed, ev)
    return True


def run_search(
    run_dir: str | Path,
    target: Target | str,
    shield: ShieldKind | str,
    sampler: Sampler | str,
    budget: int,
    seed: int = 0,
    new: bool = False,
    on_eval: OnEvaluation | None = None,
    argv: list[str] | None = None,
) -> optuna.Study:
    """Run (or resume) the search of ``run_dir`` until it has ``budget`` finished evaluations.

    Args:
        run_dir: The search folder (module docstring).
        target: The battery target.
        shield: The shield under test.
        sampler: Optuna's sampler.
        budget: Finished evaluations the study should have, >= 1.
        seed: The search seed.
        new: Move a folder of other settings aside instead of refusing it.
        on_eval: Called after each finished evaluation (default: writes collisions' YAML).
        argv: The command line recorded in ``run.json``.

    Returns:
        The study.
    """
    from agents.falsify.counterexample import save_collision
    from agents.tune.study import recover_stale

    settings = _settings(target, shield, sampler, seed)
    integer_at_least("--budget", budget, 1)
    run = Path(run_dir)
    if check_folder(run, settings, new) == "replace":
        move_aside(run)
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run / SETTINGS_FILE, json.dumps(asdict(settings), indent=2) + "\n")
    write_run_info(run, argv if argv is not None else ["falsify", "--run-dir", str(run)])
    study = open_study(run, settings)
    recover_stale(study)

    def default_on_eval(number: int, params: dict[str, float], ep_seed: int, ev: Evaluation) -> None:
        if ev.crashed:
            save_collision(run, settings, number, params, ep_seed, ev)

    hook = on_eval or default_on_eval
    failed = 0
    while _finished(study) < budget:
        failed = 0 if _one(study, settings, hook) else failed + 1
        if failed >= MAX_FAILED_IN_A_ROW:
            write_rows(run, study)
            raise RuntimeError(f"{run}: {failed} evaluations in a row failed; see the trials' 'error'")
    write_rows(run, study)
    return study


def _settings(
    target: Target | str, shield: ShieldKind | str, sampler: Sampler | str, seed: int
) -> FalsifySettings:
    """The settings from the user's values, or a one-line ValueError naming the bad one."""
    checked = []
    for flag, enum, value in (
        ("--target", Target, target),
        ("--shield", ShieldKind, shield),
        ("--sampler", Sampler, sampler),
    ):
        try:
            checked.append(enum(value))
        except ValueError:
            raise ValueError(f"{flag} must be one of {[e.value for e in enum]}, got {value!r}") from None
    if checked[1] is ShieldKind.NONE:
        raise ValueError("--shield none: the falsifier tests a shield (cri, floor or rule)")
    integer_at_least("--seed", seed, 0)
    return settings_for(Target(checked[0]), ShieldKind(checked[1]), Sampler(checked[2]), seed)


def rows(study: optuna.Study) -> list[dict[str, object]]:
    """One row per finished evaluation: its number, outcome and parameters, in trial order."""
    from optuna.trial import TrialState

    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        row: dict[str, object] = {"number": t.number, **{k: t.user_attrs.get(k) for k in ROW_FIELDS[1:]}}
        row.update(t.params)
        out.append(row)
    return out


def write_rows(run: Path, study: optuna.Study) -> Path:
    """Write ``run/evaluations.csv`` (atomically) from the study."""
    table = rows(study)
    buf = io.StringIO()
    names = list(table[0]) if table else list(ROW_FIELDS)
    w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
    w.writeheader()
    w.writerows(table)
    return atomic_write_text(run / EVALUATIONS_FILE, buf.getvalue())


@dataclass(frozen=True)
class EvaluationRow:
    """One finished evaluation as ``evaluations.csv`` records it.

    Attributes:
        number: The trial number (the evaluation's order in the search).
        seed: The episode seed.
        crashed: Whether the shielded episode collided.
        feasible: Whether that collision was one the oracle avoids (False without one).
        robustness: Its robustness [m] (None where the file has no such column).
        params: The point: each parameter of the target's space by name.
        oracle_plan: The oracle plan that avoided the collision ("" without one).
    """

    number: int
    seed: int
    crashed: bool
    feasible: bool
    robustness: float | None
    params: dict[str, float]
    oracle_plan: str = ""

    @property
    def failure(self) -> bool:
        """A feasible collision: the shield's failure."""
        return self.crashed and self.feasible


def read_rows(run: Path) -> list[EvaluationRow]:
    """``run/evaluations.csv`` in trial order (every column not in ``ROW_FIELDS`` a parameter)."""
    with open(run / EVALUATIONS_FILE, encoding="utf-8", newline="") as f:
        table = sorted(csv.DictReader(f), key=lambda r: int(r["number"]))
    return [
        EvaluationRow(
            number=int(r["number"]),
            seed=int(r["seed"]),
            crashed=r["crashed"] == "True",
            feasible=r["feasible"] == "True",
            robustness=float(r["robustness"]) if r.get("robustness") else None,
            params={k: float(v) for k, v in r.items() if k not in ROW_FIELDS},
            oracle_plan=r.get("oracle_plan") or "",
        )
        for r in table
    ]
