"""Training sweeps: several configs and seeds trained in parallel, ``cri-shield train CONFIG ...``.

A sweep is every (config, seed) pair of the configs given, each a *run* with its own folder
and ``manifest.json`` (written by :func:`agents.train.ppo.train`), trained as one work unit on a
backend (:mod:`agents.backends`: a local process pool or Ray). The driver (this process) is the
only one that writes the sweep's bookkeeping:

=============================  =============================================================
``--seeds`` given              run folders ``OUT_ROOT/<name>/seed_<seed>``; the manifest keeps
                               the config's ``name`` (its ``seed`` is the run's)
no ``--seeds``                 the config's own seed, run folder ``OUT_ROOT/<name>`` (or the
                               folder given as ``run_dir`` for a single config)
``sweep.json``                 one per config, beside the run folders (``OUT_ROOT/<name>/``,
                               inside the run folder without ``--seeds``): every seed with its
                               folder, ``status`` (``pending`` / ``ok`` / ``error``), the error
                               line, ``steps`` and ``train_wall_s`` of its manifest; rewritten
                               atomically as each run finishes
``models_dir``                 ``policy.pth`` + ``manifest.json`` of each run that ended ok,
                               copied to ``models_dir/<name>`` (one seed of the config in the
                               sweep) or ``models_dir/<name>_s<seed>`` (several)
=============================  =============================================================

Everything is checked before any run starts: the seeds, every config, folders that two runs
would share, and run folders that already hold a manifest of other settings (a run is never
resumed with another seed, variant or PPO setting). A run that fails does not stop the others;
the result names it. Rerunning the same command skips the runs that are finished (policy,
manifest and the same total steps) and resumes the others from their newest checkpoint.

With a Ray cluster (``--address``), paths are the driver's, resolved to absolute ones: the
nodes must share that filesystem (the weights and manifest of each run also come back with
its result, so ``models_dir`` is written by the driver either way).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, TypedDict, cast

from agents.backends import Backend
from agents.fsutil import atomic_write_bytes, atomic_write_text
from agents.train.ppo import TrainConfig, load_train_config, train
from shield.cri.enums import StrEnum

MAX_SEED = 2**32 - 1  # numpy's and SB3's seed range
RUN_FILES = ("policy.pth", "manifest.json")
# settings a run folder may change between two invocations without mixing two trainings
_RESUMABLE_KEYS = frozenset({"name", "total_timesteps", "checkpoint_every", "subproc"})


class RunStatus(StrEnum):
    """Where one run of a sweep stands (the ``status`` of its ``sweep.json`` entry)."""

    PENDING = "pending"
    OK = "ok"
    ERROR = "error"


#: A run's ``manifest.json`` as read (a JSON document: config, steps, wall time, ...).
Manifest = dict[str, Any]


class SweepEntry(TypedDict):
    """One run's entry in its config's ``sweep.json`` (as written)."""

    seed: int
    out_dir: str
    status: str
    error: str | None
    steps: int | None
    train_wall_s: float | None
    skipped: bool
    model_name: str


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train_unit` sends back: the run's manifest and its files' bytes by name."""

    manifest: Manifest
    files: dict[str, bytes]


@dataclass(frozen=True)
class SweepRun:
    """One (config, seed) run of a sweep.

    Attributes:
        config_path: The YAML file it was planned from.
        cfg: Its training config, ``seed`` (and ``total_timesteps`` where overridden) replaced.
        out_dir: Its run folder (checkpoints, TensorBoard, policy, manifest).
        sweep_file: The ``sweep.json`` of its config.
        model_name: Its folder name under a sweep's ``models_dir``.
    """

    config_path: Path
    cfg: TrainConfig
    out_dir: Path
    sweep_file: Path
    model_name: str

    @property
    def label(self) -> str:
        """``<name> seed <seed>``: how a printed line names the run."""
        return f"{self.cfg.name} seed {self.cfg.seed}"


@dataclass(frozen=True)
class RunOutcome:
    """What became of one run: its status, the error line, and its manifest's figures."""

    run: SweepRun
    status: RunStatus
    error: str | None = None
    steps: int | None = None
    train_wall_s: float | None = None
    skipped: bool = False

    def line(self) -> str:
        """One line for the terminal."""
        if self.status is not RunStatus.OK:
            return f"failed {self.run.label}: {self.error} ({self.run.out_dir})"
        how = "skipped (already trained)" if self.skipped else "ok"
        return f"{how} {self.run.label}: {self.steps} steps, {self.train_wall_s} s -> {self.run.out_dir}"


@dataclass(frozen=True)
class SweepResult:
    """Every run's outcome (in plan order) and the sweep manifests written."""

    outcomes: tuple[RunOutcome, ...]
    sweep_files: tuple[Path, ...]

    @property
    def failed(self) -> tuple[RunOutcome, ...]:
        """The runs that ended with an error."""
        return tuple(o for o in self.outcomes if o.status is RunStatus.ERROR)

    @property
    def ok(self) -> bool:
        """Whether every run ended ok."""
        return not self.failed


# ---- planning ----------------------------------------------------------------------------------


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0,1,2"`` -> ``(0, 1, 2)``: distinct integers in [0, 2**32 - 1].

    Raises:
        ValueError: One line naming ``--seeds`` and the value.
    """
    items = [x.strip() for x in str(text).split(",")]
    try:
        seeds = tuple(int(x) for x in items)
    except ValueError:
        seeds = ()
    if not seeds or any(not 0 <= s <= MAX_SEED for s in seeds):
        raise ValueError(
            f"--seeds must be a comma-separated list of integers in [0, {MAX_SEED}], got {text!r}"
        )
    dup = sorted({s for s in seeds if seeds.count(s) > 1})
    if dup:
        raise ValueError(f"--seeds: seed {dup[0]} given more than once in {text!r}")
    return seeds


def _check_seeds(seeds: Sequence[int] | str) -> tuple[int, ...]:
    if isinstance(seeds, str):
        return parse_seeds(seeds)
    seeds = tuple(seeds)
    bad = [s for s in seeds if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= MAX_SEED]
    if not seeds or bad or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must be distinct integers in [0, {MAX_SEED}], got {list(seeds)!r}")
    return seeds


def plan_sweep(
    config_paths: Iterable[str | Path],
    seeds: Sequence[int] | str | None = None,
    out_root: str | Path = "runs/train",
    *,
    total_timesteps: int | None = None,
    run_dir: str | Path | None = None,
) -> list[SweepRun]:
    """Every (config, seed) run of a sweep, all checked before anything runs.

    Args:
        config_paths: Training YAML files (``configs/train_*.yaml``), at least one.
        seeds: Seeds for every config (a list, or the text ``"0,1,2"``); None: each config's own.
        out_root: Root of the run folders (see the module docstring).
        total_timesteps: Override of every config's ``total_timesteps`` (``--steps``).
        run_dir: The run folder of a single config without ``seeds`` (``--out`` there).

    Raises:
        ConfigError: A config that does not load (names the file and the key).
        ValueError: Bad seeds or steps, no config, two runs sharing a folder, ``run_dir`` with
            several runs, a run folder holding a run of other settings.
    """
    paths = [Path(p) for p in config_paths]
    if not paths:
        raise ValueError("train: no config given")
    seed_list = None if seeds is None else _check_seeds(seeds)
    if run_dir is not None and (len(paths) > 1 or seed_list is not None):
        raise ValueError("--out is the run folder of one config without --seeds only (else the root)")
    runs = []
    for path in paths:
        cfg = load_train_config(path)
        if total_timesteps is not None:
            try:
                cfg = replace(cfg, total_timesteps=total_timesteps)
            except ValueError as exc:
                raise ValueError(f"--steps: {exc}") from None
        runs.extend(_runs_of(path, cfg, seed_list, Path(out_root), run_dir))
    _check_distinct(runs)
    for run in runs:
        _check_resumable(run)
    return runs


def _runs_of(
    path: Path, cfg: TrainConfig, seeds: tuple[int, ...] | None, root: Path, run_dir: str | Path | None
) -> list[SweepRun]:
    if seeds is None:
        out = Path(run_dir) if run_dir is not None else root / cfg.name
        return [SweepRun(path, cfg, out, out / "sweep.json", cfg.name)]
    group = root / cfg.name
    return [
        SweepRun(
            path,
            replace(cfg, seed=s),
            group / f"seed_{s}",
            group / "sweep.json",
            f"{cfg.name}_s{s}",  # with --seeds never the config's own name: no shipped model replaced
        )
        for s in seeds
    ]


def _check_distinct(runs: list[SweepRun]) -> None:
    seen: dict[Path, SweepRun] = {}
    for run in runs:
        key = run.out_dir.absolute()
        if key in seen:
            other = seen[key]
            raise ValueError(
                f"{run.config_path} and {other.config_path} would both train into {run.out_dir} "
                f"(same name {run.cfg.name!r} and seed {run.cfg.seed}): give one a new name"
            )
        seen[key] = run


def _normalised(cfg: TrainConfig) -> Manifest:
    return json.loads(json.dumps(asdict(cfg), default=str))  # as the manifest holds it


def _first_difference(old: object, new: object, where: str = "") -> str | None:
    """The first setting (``a.b``) that differs; keys only one side knows are not compared."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) & set(new)):
            if not where and k in _RESUMABLE_KEYS:
                continue
            diff = _first_difference(old[k], new[k], f"{where}.{k}" if where else k)
            if diff:
                return diff
        return None
    return None if old == new else f"{where} {old!r} there, {new!r} here"


def _read_manifest(run: SweepRun) -> Manifest | None:
    path = run.out_dir / "manifest.json"
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: unreadable manifest ({exc}); delete it to retrain") from None


def _check_resumable(run: SweepRun) -> None:
    manifest = _read_manifest(run)
    if manifest is None or not isinstance(manifest.get("config"), dict):
        return
    diff = _first_difference(manifest["config"], _normalised(run.cfg))
    if diff:
        raise ValueError(
            f"{run.out_dir} holds a run of other settings ({diff}): use another --out or delete that folder"
        )


def finished_manifest(run: SweepRun) -> Manifest | None:
    """The manifest of a run that is done (policy, manifest, same total steps), else None."""
    manifest = _read_manifest(run)
    if manifest is None or not (run.out_dir / "policy.pth").exists():
        return None
    total = (manifest.get("config") or {}).get("total_timesteps")
    steps = manifest.get("steps")
    if total != run.cfg.total_timesteps or not isinstance(steps, int) or steps < total:
        return None
    return manifest


# ---- running -----------------------------------------------------------------------------------


def train_unit(unit: tuple[TrainConfig, str], shared: bool | None) -> TrainResult:
    """A backend's work unit: train (or resume) one run; returns its manifest and files.

    Args:
        unit: ``(config, absolute run folder)``.
        shared: Whether to show a progress bar.

    Returns:
        Its manifest and files (``policy.pth`` and ``manifest.json``).
    """
    import torch

    from envs.highway.patches import restore_vehicle_classes

    torch.set_num_threads(1)
    restore_vehicle_classes()  # an earlier unit in this worker may have built intersection-v0
    cfg, out = unit
    path = train(cfg, out, progress=bool(shared))
    files = {name: (path / name).read_bytes() for name in RUN_FILES}
    return TrainResult(manifest=json.loads(files["manifest.json"]), files=files)


def _outcome(run: SweepRun, manifest: Manifest, skipped: bool = False) -> RunOutcome:
    return RunOutcome(
        run,
        RunStatus.OK,
        steps=manifest.get("steps"),
        train_wall_s=manifest.get("train_wall_s"),
        skipped=skipped,
    )


def _copy_to_models(run: SweepRun, files: dict[str, bytes], models_dir: Path) -> None:
    for name in RUN_FILES:
        atomic_write_bytes(models_dir / run.model_name / name, files[name])


def run_sweep(
    runs: Sequence[SweepRun],
    backend: Backend,
    progress: bool = False,
    models_dir: str | Path | None = None,
    on_done: Callable[[RunOutcome], None] | None = None,
) -> SweepResult:
    """Train every run of a plan on ``backend``; finished runs are skipped (see the module doc).

    Args:
        runs: From :func:`plan_sweep`.
        backend: Where the units run (the caller closes it).
        progress: A progress bar per run (in the workers).
        models_dir: Where the weights and manifest of each ok run are copied, or None.
        on_done: Called with each outcome as its run finishes (skipped ones first).

    Returns:
        Every outcome in plan order; a failed run is an outcome, not an exception.
    """
    models = Path(models_dir) if models_dir is not None else None
    book = _SweepBook(runs)
    todo = []
    for i, run in enumerate(runs):
        manifest = finished_manifest(run)
        if manifest is None:
            todo.append(i)
            continue
        if models is not None:
            _copy_to_models(run, {n: (run.out_dir / n).read_bytes() for n in RUN_FILES}, models)
        book.record(i, _outcome(run, manifest, skipped=True), on_done)
    book.write_all()
    units = [(runs[i].cfg, str(runs[i].out_dir.absolute())) for i in todo]
    for res in backend.run(train_unit, units, shared=progress):
        i = todo[res.index]
        if res.error is not None:
            book.record(i, RunOutcome(runs[i], RunStatus.ERROR, error=res.error), on_done)
        else:
            result = res.value()
            if models is not None:
                _copy_to_models(runs[i], result.files, models)
            book.record(i, _outcome(runs[i], result.manifest), on_done)
        book.write(runs[i].sweep_file)
    return SweepResult(tuple(book.outcomes[i] for i in range(len(runs))), tuple(book.files()))


class _SweepBook:
    """The driver's record of a sweep: outcomes so far, and the ``sweep.json`` of each config."""

    def __init__(self, runs: Sequence[SweepRun]) -> None:
        self.runs = list(runs)
        self.outcomes: dict[int, RunOutcome] = {}

    def record(self, i: int, outcome: RunOutcome, on_done: Callable[[RunOutcome], None] | None) -> None:
        self.outcomes[i] = outcome
        if on_done is not None:
            on_done(outcome)

    def files(self) -> list[Path]:
        return list(dict.fromkeys(r.sweep_file for r in self.runs))

    def write_all(self) -> None:
        for f in self.files():
            self.write(f)

    def write(self, sweep_file: Path) -> None:
        """Rewrite one config's ``sweep.json``; entries of seeds not in this sweep are kept."""
        mine = [(i, r) for i, r in enumerate(self.runs) if r.sweep_file == sweep_file]
        first = mine[0][1]
        entries = {e["seed"]: e for e in _old_entries(sweep_file)}
        for i, run in mine:
            entries[run.cfg.seed] = self._entry(i, run)
        doc = {
            "name": first.cfg.name,
            "config_path": str(first.config_path),
            "total_timesteps": first.cfg.total_timesteps,
            "runs": [entries[s] for s in sorted(entries)],
        }
        atomic_write_text(sweep_file, json.dumps(doc, indent=2) + "\n")

    def _entry(self, i: int, run: SweepRun) -> SweepEntry:
        o = self.outcomes.get(i)
        return SweepEntry(
            seed=run.cfg.seed,
            out_dir=str(run.out_dir),
            status=str(o.status if o else RunStatus.PENDING),
            error=o.error if o else None,
            steps=o.steps if o else None,
            train_wall_s=o.train_wall_s if o else None,
            skipped=bool(o and o.skipped),
            model_name=run.model_name,
        )


def _old_entries(sweep_file: Path) -> list[SweepEntry]:
    """The entries of an existing ``sweep.json`` (each with an integer seed; an entry is kept as is)."""
    try:
        runs = json.loads(sweep_file.read_text(encoding="utf-8")).get("runs", [])
    except (OSError, json.JSONDecodeError, AttributeError):
        return []
    return [cast(SweepEntry, e) for e in runs if isinstance(e, dict) and isinstance(e.get("seed"), int)]
