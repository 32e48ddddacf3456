"""Run folders that cannot mix settings: the settings fingerprint of an evaluation run.

Every evaluation run folder holds ``settings.json``: what its rows depend on. A command resumes a
folder only when its own settings are the same; otherwise it stops with one line naming the
first difference (or, with ``--new``, moves the old folder aside and starts afresh). Compared,
in this order:

=================  ==============================================================================
``suite``          how the scenarios were asked for (split, base seed, seeds per cell, families,
                   visibility levels), when the caller says (the CLI does)
``scenarios``      SHA-256 of the scenario list itself (id and seed of each, in order)
``conditions``     the condition names (as a set: their order does not change a row) and each
                   one's definition (SHA-256 of its ``Condition`` fields: policy, shield, TTC
                   mode, ...), so redefining a condition in the code is a difference too
``shield_config``  SHA-256 of the *parsed* shield config (every CRIParams, ShieldParams and
                   RewardParams field, defaults included), so editing a comment changes nothing
                   and changing a value, in the file or in the code's defaults, does
``models``         SHA-256 of each policy the run uses (``policy.pth`` and ``manifest.json``), by
                   model name: a copy of the same models in another folder is the same
=================  ==============================================================================

Not compared (recorded in ``settings.json`` and ``run.json`` for information only): the path of
the shield config and of the models folder, the git commit and the package version. A commit
that changes only docs or tests must not forbid resuming a long run; a change of the code
that does change rows is the developer's to mark by starting a new folder (``--new``).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

from agents.fsutil import atomic_write_text

if TYPE_CHECKING:
    from envs.suite import Scenario

SETTINGS_FILE = "settings.json"
SETTINGS_FORMAT = 1
COMPARED = ("suite", "scenarios", "conditions", "shield_config", "models")


class SuiteSpec(TypedDict):
    """How the scenarios of a run were asked for (``suite`` of ``settings.json``, as written)."""

    split: str
    base_seed: int
    seeds_per_cell: int
    families: list[str]
    levels: list[str]


class SettingsMismatch(ValueError):
    """A run folder holds rows made with other settings; the message names the difference."""


def sha256_bytes(*chunks: bytes) -> str:
    """SHA-256 hex digest of the concatenated chunks."""
    h = hashlib.sha256()
    for c in chunks:
        h.update(c)
    return h.hexdigest()


def config_hash(config: object) -> str:
    """SHA-256 of a (dataclass) config's canonical JSON: sorted keys, every field."""
    data = asdict(config) if is_dataclass(config) and not isinstance(config, type) else config
    return sha256_bytes(json.dumps(data, sort_keys=True, default=str).encode())


def scenarios_hash(scenarios: Iterable[Scenario]) -> str:
    """SHA-256 of the scenario list: ``id seed`` a line, in order."""
    return sha256_bytes("".join(f"{s.id} {s.seed}\n" for s in scenarios).encode())


def model_hash(model_dir: Path) -> str:
    """SHA-256 of a model folder's ``policy.pth`` and (if present) ``manifest.json``."""
    chunks = [(model_dir / "policy.pth").read_bytes()]
    manifest = model_dir / "manifest.json"
    if manifest.exists():
        chunks.append(manifest.read_bytes())
    return sha256_bytes(*chunks)


@dataclass(frozen=True)
class RunSettings:
    """What the rows of one run folder depend on (see the module docstring).

    Attributes:
        scenarios: SHA-256 of the scenario list.
        n_scenarios: Number of scenarios.
        conditions: Condition names, sorted.
        condition_defs: Condition name -> SHA-256 of its definition.
        shield_config: SHA-256 of the parsed shield config.
        models: Model name -> SHA-256 of its files, for every policy the run uses.
        suite: How the scenarios were asked for (None: not given).
        info: Not compared: paths of the shield config and the models folder.
    """

    scenarios: str
    n_scenarios: int
    conditions: tuple[str, ...]
    shield_config: str
    models: Mapping[str, str]
    suite: SuiteSpec | None = None
    condition_defs: Mapping[str, str] = field(default_factory=dict)
    info: Mapping[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """The JSON form of ``settings.json``."""
        d = asdict(self)
        d["conditions"] = list(self.conditions)
        d["models"] = dict(self.models)
        d["condition_defs"] = dict(self.condition_defs)
        return {"format": SETTINGS_FORMAT, **d}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunSettings:  # Any: a JSON document
        """Read ``settings.json`` content."""
        return cls(
            scenarios=d["scenarios"],
            n_scenarios=int(d["n_scenarios"]),
            conditions=tuple(d["conditions"]),
            shield_config=d["shield_config"],
            models=dict(d["models"]),
            suite=d.get("suite"),
            condition_defs=dict(d.get("condition_defs") or {}),
            info=dict(d.get("info") or {}),
        )

    def difference(self, new: RunSettings) -> str | None:
        """The first compared setting in which ``new`` differs from these, in words (None: same)."""
        if self.suite is not None and new.suite is not None and self.suite != new.suite:
            old_suite, new_suite = dict(self.suite), dict(new.suite)  # a folder's may have other keys
            for k in sorted(set(old_suite) | set(new_suite)):
                if old_suite.get(k) != new_suite.get(k):
                    return _differ(k, old_suite.get(k), new_suite.get(k))
        if self.scenarios != new.scenarios:
            return _differ("scenarios", f"{self.n_scenarios} others", new.n_scenarios)
        if set(self.conditions) != set(new.conditions):
            return _differ("conditions", self.conditions, new.conditions)
        for c in self.conditions:
            if self.condition_defs.get(c) != new.condition_defs.get(c):
                return f"conditions: {c} is defined differently from when the folder's rows were made"
        if self.shield_config != new.shield_config:
            return _differ(
                "shield config",
                f"another ({self.info.get('shield_config_path', '?')})",
                new.info.get("shield_config_path", "?"),
            )
        for k in sorted(set(self.models) | set(new.models)):
            if k not in new.models or k not in self.models:
                return _differ("models", sorted(self.models), sorted(new.models))
            if self.models[k] != new.models[k]:
                return f"models: {k} is not the policy the folder's rows were made with"
        return None


def _differ(what: str, old: object, new: object) -> str:
    return f"{what}: the folder's rows have {_show(old)}, this command {_show(new)}"


def _show(v: object) -> str:
    if isinstance(v, list | tuple):
        return ",".join(str(x) for x in v) or "(none)"
    return str(v)


def _has_rows(run: Path) -> bool:
    return (run / "episodes.csv").exists() or any((run / "parts").glob("*.csv"))


def check_folder(run: Path, settings: RunSettings, *, new: bool = False) -> str:
    """How a command with ``settings`` may use folder ``run``; writes nothing.

    Returns:
        ``"fresh"`` (no rows and no settings there), ``"resume"`` (the same settings), or
        ``"replace"`` (``new``: the old folder is to be moved aside).

    Raises:
        SettingsMismatch: The folder holds rows or settings of another run, and not ``new``.
    """
    path = run / SETTINGS_FILE
    if not path.exists() and not _has_rows(run):
        return "fresh"
    if new:
        return "replace"
    hint = "; use --new to move it aside and start afresh, or another --run-dir"
    if not path.exists():
        raise SettingsMismatch(f"{run}: holds rows without a {SETTINGS_FILE} (settings unknown){hint}")
    try:
        old = RunSettings.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SettingsMismatch(f"{run}/{SETTINGS_FILE}: unreadable ({exc}){hint}") from None
    diff = old.difference(settings)
    if diff is not None:
        raise SettingsMismatch(f"{run}: other settings: {diff}{hint}")
    return "resume"


def check_settings_folder(
    run: Path,
    settings_file: str,
    wanted: Mapping[str, Any],
    *,
    new: bool,
    what: str,
    read: Callable[[Path], Mapping[str, Any]] | None = None,
) -> str:
    """How a command with settings ``wanted`` may use the folder ``run`` of another kind of run.

    The check the falsifier's and the tuner's folders share (the study's own is
    :func:`check_folder`): a missing or empty folder is ``"fresh"``; with ``new`` any other is
    ``"replace"`` (to be moved aside); without ``new`` a folder without ``settings_file`` is not
    one of ``what``, one whose settings (``read`` of the file; default: its JSON) differ from
    ``wanted`` at some key is another run's (one line, naming the first such key), and one whose
    settings agree is ``"resume"``.

    Raises:
        ValueError: Not such a folder, or made with other settings (one line each).
    """
    if not run.exists() or not any(run.iterdir()):
        return "fresh"
    if new:
        return "replace"
    path = run / settings_file
    if not path.exists():
        raise ValueError(f"{run}: not a {what} folder (no {settings_file}); use another --run-dir or --new")
    old = read(path) if read is not None else json.loads(path.read_text(encoding="utf-8"))
    for k, v in wanted.items():
        if old.get(k) != v:
            raise ValueError(
                f"{run}: made with other settings ({k}: the folder has {old.get(k)!r}, this command "
                f"{v!r}); use another --run-dir or --new"
            )
    return "resume"


def move_aside(run: Path) -> Path:
    """Rename folder ``run`` to ``<run>.old-<YYYYmmdd-HHMMSS>[-k]``; returns the new path."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    dest = run.with_name(f"{run.name}.old-{stamp}")
    k = 1
    while dest.exists():
        dest = run.with_name(f"{run.name}.old-{stamp}-{k}")
        k += 1
    run.rename(dest)
    return dest


def write_settings(run: Path, settings: RunSettings) -> Path:
    """Write ``run/settings.json`` (atomically)."""
    return atomic_write_text(run / SETTINGS_FILE, json.dumps(settings.to_dict(), indent=2) + "\n")


def write_run_info(run_dir: str | Path, argv: list[str], **extra: object) -> None:
    """Record how the run was made (``run.json``); a resumed run's commands are added to it.

    The first command stays ``command`` (it made the rows, and a resumed run has the same
    settings); each later one is appended to ``resumed``.
    """
    from agents.train.ppo import git_commit

    path = Path(run_dir) / "run.json"
    now = {
        "command": "cri-shield " + " ".join(argv),
        "git_commit": git_commit(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    info = {**now, **extra, "resumed": []}
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            old = None
        if isinstance(old, dict) and "command" in old:
            info = {**old, "resumed": [*old.get("resumed", []), now]}
    atomic_write_text(path, json.dumps(info, indent=2) + "\n")
