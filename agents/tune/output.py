"""What a tuning study leaves behind: the Pareto front (table, figure) and the chosen config.

The chosen point is picked from the front by a rule (``--choose``):

================  =================================================================================
``safety_first``  (default) the lowest collisions per route, then the highest composed score, then
                  the lowest mean absolute jerk: a safety layer is judged on collisions first
``balanced``      the point nearest the ideal corner after scaling each objective to [0, 1] over
                  the front (CpR, CS and MAJ weighted alike)
================  =================================================================================

``chosen.yaml`` is a complete shield config (every CRI, shield and reward field), commented with
its provenance: the study, the trials, the split and seeds, the commit, the chosen trial's and
the hand-set defaults' objective values; a value that differs from the base config says what it
was.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from agents.fsutil import atomic_path, atomic_write_text
from agents.study.metrics import LABELS, OBJECTIVE_KEYS, Objective

if TYPE_CHECKING:
    import optuna
    from optuna.trial import FrozenTrial

    from agents.tune.study import TuneSettings
    from shield.wrappers.config import ShieldConfig

RULES = ("safety_first", "balanced")
_KEYS = OBJECTIVE_KEYS  # the order of the objectives (a trial's values)


def _value_text(v: object) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_value_text(x)}" for k, x in v.items()) + "}"
    if isinstance(v, bool) or v is None:
        return yaml.safe_dump(v).splitlines()[0]
    if isinstance(v, float):
        return repr(round(v, 6))
    return str(v)


def config_yaml(cfg: ShieldConfig, base: ShieldConfig, header: list[str]) -> str:
    """A complete, commented shield config YAML of ``cfg`` (values off ``base`` marked)."""
    lines = [f"# {h}" for h in header]
    for section in ("cri", "shield", "reward"):
        ours, theirs = getattr(cfg, section), getattr(base, section)
        lines.append(f"{section}:")
        for f in fields(ours):
            v, b = getattr(ours, f.name), getattr(theirs, f.name)
            v = dict(v) if isinstance(v, dict) else v
            b = dict(b) if isinstance(b, dict) else b
            note = "" if v == b else f"  # was {_value_text(b)}"
            lines.append(f"  {f.name}: {_value_text(v)}{note}")
    return "\n".join(lines) + "\n"


def complete_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The study's complete trials, by number."""
    from optuna.trial import TrialState

    return sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)


def choose(front: list[FrozenTrial], rule: str = "safety_first") -> FrozenTrial:
    """The chosen trial of the Pareto front (see the module docstring)."""
    if not front:
        raise ValueError("no complete trial: nothing to choose from")
    if rule == "safety_first":
        return min(front, key=lambda t: (t.values[0], -t.values[1], t.values[2], t.number))
    if rule != "balanced":
        raise ValueError(f"--choose must be one of {', '.join(RULES)}, got {rule!r}")
    cols = list(zip(*(t.values for t in front)))
    lo, hi = [min(c) for c in cols], [max(c) for c in cols]
    ideal = (0, 1, 0)  # CpR and MAJ at their lowest, CS at its highest (scaled)

    def dist(t: FrozenTrial) -> float:
        scaled = [(v - a) / (b - a) if b > a else 0.0 for v, a, b in zip(t.values, lo, hi)]
        return math.dist(scaled, ideal)

    return min(front, key=lambda t: (dist(t), t.number))


def _defaults_trial(trials: list[FrozenTrial]) -> FrozenTrial | None:
    return next((t for t in trials if t.user_attrs.get("defaults")), None)


@dataclass(frozen=True)
class FrontRow:
    """One complete trial of the front table (a row of ``pareto.csv``).

    Attributes:
        trial: The trial's number.
        pareto: Whether it is on the Pareto front.
        chosen: Whether it is the chosen point.
        defaults: Whether it is the hand-set defaults' trial.
        values: Its objective values (:data:`~agents.study.metrics.OBJECTIVE_KEYS`), 4 decimals.
        params: Its parameters, by Optuna's names.
        folder: Its run folder, relative to the study's.
    """

    trial: int
    pareto: bool
    chosen: bool
    defaults: bool
    values: dict[str, float]
    params: dict[str, float]
    folder: str

    def cells(self) -> dict[str, object]:
        """The CSV row: trial, pareto, chosen, defaults, the objectives, the params, folder."""
        return {
            "trial": self.trial,
            "pareto": self.pareto,
            "chosen": self.chosen,
            "defaults": self.defaults,
            **self.values,
            **self.params,
            "folder": self.folder,
        }


def front_table(study: optuna.Study, rule: str) -> tuple[list[FrontRow], FrozenTrial, FrozenTrial | None]:
    """One row per complete trial (front and chosen marked), the chosen trial, the defaults'."""
    trials = complete_trials(study)
    front = {t.number for t in study.best_trials}
    chosen = choose([t for t in trials if t.number in front], rule)
    rows = [
        FrontRow(
            trial=t.number,
            pareto=t.number in front,
            chosen=t.number == chosen.number,
            defaults=bool(t.user_attrs.get("defaults")),
            values={k: round(v, 4) for k, v in zip(_KEYS, t.values)},
            params=dict(t.params),
            folder=t.user_attrs.get("folder", ""),
        )
        for t in trials
    ]
    return rows, chosen, _defaults_trial(trials)


def _markdown(rows: list[FrontRow], chosen: FrozenTrial, defaults: FrozenTrial | None, rule: str) -> str:
    head = " | ".join(o.label for o in Objective)
    out = [
        f"# Tuning: the Pareto front ({len(rows)} complete trials; chosen by `{rule}`)",
        "",
        f"| trial | front | {head} | note |",
        "|---:|:---:|" + "---:|" * len(Objective) + "---|",
    ]
    for r in sorted(rows, key=lambda r: (not r.pareto, r.values["cpr"], -r.values["cs"])):
        note = ", ".join(n for n, on in (("chosen", r.chosen), ("hand-set defaults", r.defaults)) if on)
        values = " | ".join(f"{r.values[o.value]:.{o.decimals}f}" for o in Objective)
        out.append(f"| {r.trial} | {'x' if r.pareto else ''} | {values} | {note} |")
    if defaults is not None:
        against = ", ".join(
            f"{LABELS[k]} {a:.3f} against {b:.3f}" for k, a, b in zip(_KEYS, chosen.values, defaults.values)
        )
        out += [
            "",
            f"Chosen trial {chosen.number} against the defaults (trial {defaults.number}): " + against,
        ]
    return "\n".join(out) + "\n"


def _figure(rows: list[FrontRow], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    panels = (("cs", "composed score CS (up)"), ("maj", "mean abs. jerk MAJ [m/s^3] (down)"))
    for ax, (y, label) in zip(axes, panels):
        for group, style in (("all", {"c": "0.7", "s": 18}), ("pareto", {"c": "tab:red", "s": 30})):
            sel = [r for r in rows if group == "all" or r.pareto]
            ax.scatter(
                [r.values["cpr"] for r in sel],
                [r.values[y] for r in sel],
                label={"all": "trial", "pareto": "Pareto front"}[group],
                **style,
            )
        for key, marker, name in (("defaults", "s", "hand-set defaults"), ("chosen", "*", "chosen")):
            sel = [r for r in rows if getattr(r, key)]
            ax.scatter(
                [r.values["cpr"] for r in sel],
                [r.values[y] for r in sel],
                marker=marker,
                s=160,
                facecolors="none",
                edgecolors="k",
                label=name,
            )
        ax.set_xlabel("collisions per route CpR (down)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("cri-shield tune: CRI shield on the calibration split")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _csv(rows: list[FrontRow]) -> str:
    buf = io.StringIO(newline="")
    cells = [r.cells() for r in rows]
    keys = list(dict.fromkeys(k for c in cells for k in c))
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(cells)
    return buf.getvalue()


def _provenance(
    study: optuna.Study,
    run: Path,
    settings: TuneSettings,
    chosen: FrozenTrial,
    defaults: FrozenTrial | None,
    rule: str,
    base_path: Path,
    n: int,
) -> list[str]:
    from optuna.trial import TrialState

    from agents.train.ppo import git_commit

    failed = len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))
    vals = ", ".join(f"{LABELS[k]} {v:.4g}" for k, v in zip(_KEYS, chosen.values))
    lines = [
        "cri-shield tuned shield config: the chosen point of an Optuna study (cri-shield tune)",
        f"study: {study.study_name} in {run} ({n} complete trials, {failed} failed; TPE, multi-objective)",
        f"split: {settings.split} (never the evaluation suite), base seed {settings.base_seed}, "
        f"{settings.seeds_per_cell} seeds per cell, families {','.join(settings.families)}, "
        f"levels {','.join(settings.levels)}; condition {settings.condition} with each trial's config",
        f"objectives: CpR down, CS up, MAJ down; chosen from the Pareto front by '{rule}': "
        f"trial {chosen.number}",
        f"chosen trial: {vals}",
    ]
    if defaults is not None:
        dv = ", ".join(f"{LABELS[k]} {v:.4g}" for k, v in zip(_KEYS, defaults.values))
        lines.append(f"hand-set defaults ({base_path.name}, trial {defaults.number}): {dv}")
    commits = sorted({str(t.user_attrs.get("commit", "not recorded")) for t in complete_trials(study)})
    lines += [
        f"trials run at commit(s): {', '.join(commits)}",
        f"written at commit {git_commit()}, {time.strftime('%Y-%m-%d %H:%M:%S')}; the values below are "
        f"those trial {chosen.number} was evaluated with (its folder's shield.yaml)",
        f"'# was X': the value in {base_path.name}",
    ]
    return lines


def write_outputs(
    study: optuna.Study,
    run: Path,
    base: ShieldConfig,
    base_path: Path,
    settings: TuneSettings,
    rule: str = "safety_first",
) -> Path:
    """Write pareto.csv, pareto.md, pareto.png and chosen.yaml into ``run``; returns chosen.yaml."""
    rows, chosen, defaults = front_table(study, rule)
    atomic_write_text(run / "pareto.csv", _csv(rows))
    atomic_write_text(run / "pareto.md", _markdown(rows, chosen, defaults, rule))
    _figure(rows, run / "pareto.png")
    header = _provenance(study, run, settings, chosen, defaults, rule, base_path, len(rows))
    return atomic_write_text(
        run / "chosen.yaml", config_yaml(evaluated_config(chosen, run, base), base, header)
    )


def evaluated_config(trial: FrozenTrial, run: Path, base: ShieldConfig) -> ShieldConfig:
    """The config a trial was evaluated with: its folder's ``shield.yaml`` (else rebuilt from its params)."""
    from agents.tune.study import trial_config
    from shield.wrappers.config import load_shield_config

    for folder in (trial.user_attrs.get("folder_abs"), run / trial.user_attrs.get("folder", "-")):
        if folder and (Path(folder) / "shield.yaml").is_file():
            return load_shield_config(Path(folder) / "shield.yaml")
    return trial_config(trial.params, base)
