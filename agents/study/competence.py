"""The competence study (issue 19): the shield's effect as a function of how well the policy drives.

The plain PPO policy of each of five families is trained longer
(``configs/competence/train_*.yaml``, one sweep: ``cri-shield train``); the checkpoints at
10, 25, 50 and 100 % of each budget are the competence levels (:mod:`agents.train.levels`),
exported to ``models/competent/l<pct>/``. Each level is one ordinary study run
(``cri-shield evaluate --models models/competent/l<pct>``, conditions :data:`CONDITIONS`, run
folder ``ROOT/l<pct>``), and so are:

* ``l100_s<seed>``: the strongest level of the families trained with other seeds too
  (:data:`REPLICATES`), so that the spread between two trainings shows;
* ``idm``: highway-env's IDM/MOBIL driver in place of the policies (``--ego-driver idm``), a
  non-learned reference on the same scenarios.

:func:`competence_table` then puts the runs side by side: the baseline's collided share (the
competence), and for each shielded condition the paired change of the collided share (exact
McNemar), of the route-timeout rate, of the distance and of CS against the same run's
unshielded baseline, with percentile-bootstrap 95 % intervals; :func:`competence_figure`
plots them against the baseline's collided share.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from agents.report.stats import bootstrap_ci, mcnemar_exact_p
from agents.study.ego_driver import EgoDriver
from agents.study.rows import EpisodeRow, read_rows

ROOT = Path(__file__).resolve().parents[2]
#: Study family -> the suffix of its training config ``configs/competence/train_<suffix>.yaml``.
CONFIGS = {
    "highway": "highway",
    "merge": "merge",
    "intersection": "intersection",
    "roundabout": "roundabout",
    "two_way": "twoway",
}
FRACTIONS = (0.1, 0.25, 0.5, 1.0)
#: Families whose strongest level was also trained with these seeds (the sweep's second part).
REPLICATES: dict[str, tuple[int, ...]] = {"two_way": (1,)}
CONDITIONS = ("baseline", "cri_paper", "floor", "rule")
SHIELDED = CONDITIONS[1:]
DEFAULT_TRAIN_ROOT = ROOT / "runs" / "train" / "competent"
DEFAULT_MODELS_ROOT = ROOT / "models" / "competent"
DEFAULT_RUN_ROOT = ROOT / "results" / "competence"


@dataclass(frozen=True)
class LevelRun:
    """One study run of the competence study.

    Attributes:
        name: The run's name (``l10`` ... ``l100``, ``l100_s1``, ``idm``) and folder.
        families: The families it covers.
        ego_driver: PPO (the level's policies) or IDM.
        models: The level's models folder (None for the IDM driver).
    """

    name: str
    families: tuple[str, ...]
    ego_driver: EgoDriver = EgoDriver.PPO
    models: Path | None = None


def _level_name(fraction: float, seed: int) -> str:
    base = f"l{round(fraction * 100)}"
    return base if seed == 0 else f"{base}_s{seed}"


def level_runs(models_root: Path = DEFAULT_MODELS_ROOT) -> list[LevelRun]:
    """The study's runs, weakest level first, then the replicates and the IDM reference."""
    fams = tuple(CONFIGS)
    runs = [LevelRun(_level_name(f, 0), fams, models=models_root / _level_name(f, 0)) for f in FRACTIONS]
    for seed in sorted({s for seeds in REPLICATES.values() for s in seeds}):
        with_seed = tuple(f for f in fams if seed in REPLICATES.get(f, ()))
        runs.append(LevelRun(_level_name(1.0, seed), with_seed, models=models_root / _level_name(1.0, seed)))
    runs.append(LevelRun("idm", fams, EgoDriver.IDM))
    return runs


def restrict(runs: Sequence[LevelRun], families: Sequence[str]) -> list[LevelRun]:
    """The runs on ``families`` only (a run left with none is dropped).

    Raises:
        ValueError: A family that is not one of the study's (:data:`CONFIGS`).
    """
    unknown = sorted(set(families) - set(CONFIGS))
    if unknown:
        raise ValueError(f"--families: unknown {','.join(unknown)}; known: {','.join(CONFIGS)}")
    out = [replace(r, families=tuple(f for f in r.families if f in families)) for r in runs]
    return [r for r in out if r.families]


def export_levels(
    train_root: Path = DEFAULT_TRAIN_ROOT, models_root: Path = DEFAULT_MODELS_ROOT
) -> list[Path]:
    """Export every level of the sweep's runs to ``models_root``; returns the folders written.

    A folder already exported from the same checkpoint is kept as it is.

    Raises:
        ValueError: A run is not finished (no ``manifest.json``) or lacks a level's checkpoint.
    """
    from agents.train.levels import export_level, find_level
    from agents.train.ppo import load_train_config
    from envs.suite import FAMILIES

    written = []
    for fam, suffix in CONFIGS.items():
        cfg = load_train_config(ROOT / "configs" / "competence" / f"train_{suffix}.yaml")
        for seed in (0, *REPLICATES.get(fam, ())):
            run = train_root / cfg.name / f"seed_{seed}"
            if not (run / "manifest.json").is_file():
                raise ValueError(
                    f"{run}: not trained (no manifest.json); run the sweep first (docs/competence.md)"
                )
            manifest = json.loads((run / "manifest.json").read_text())
            for fraction in FRACTIONS if seed == 0 else (1.0,):
                level = find_level(run, cfg.total_timesteps, fraction)
                out = models_root / _level_name(fraction, seed) / FAMILIES[fam].policy
                if _exported_from(out, level.checkpoint):
                    continue
                written.append(export_level(level, out, manifest))
    return written


def _exported_from(out: Path, checkpoint: Path) -> bool:
    import hashlib

    path = out / "manifest.json"
    if not (path.is_file() and (out / "policy.pth").is_file()):
        return False
    digest = hashlib.sha256(checkpoint.read_bytes()).hexdigest()
    return json.loads(path.read_text()).get("checkpoint_sha256") == digest


def run_levels(
    runs: Sequence[LevelRun],
    run_root: Path,
    seeds_per_cell: int,
    *,
    split: str = "evaluation",
    conditions: Sequence[str] = CONDITIONS,
    jobs: int = 2,
    progress: bool = True,
    on_run: Callable[[LevelRun, Path], None] | None = None,
) -> list[Path]:
    """Evaluate each run of the study and write its report; returns the folders.

    Each run is a resumable study folder ``run_root/<name>`` (:func:`agents.study.evaluate.evaluate`)
    on ``split``'s scenarios (the calibration split: the competence aims of issue 19, baseline only).
    """
    from agents.report.build import write_report
    from agents.study.evaluate import evaluate
    from agents.study.runs import SuiteSpec
    from envs.suite import LEVELS, build_suite

    out = []
    for lr in runs:
        suite = SuiteSpec(
            split=split,
            base_seed=0,
            seeds_per_cell=seeds_per_cell,
            families=list(lr.families),
            levels=list(LEVELS),
        )
        scenarios = build_suite(0, seeds_per_cell, lr.families, LEVELS, split=split)
        folder = evaluate(
            run_root / lr.name,
            scenarios,
            list(conditions),
            models=lr.models,
            jobs=jobs,
            progress=progress,
            suite=suite,
            ego_driver=lr.ego_driver,
        )
        write_report(folder)
        if on_run is not None:
            on_run(lr, folder)
        out.append(folder)
    return out


@dataclass(frozen=True)
class Effect:
    """A shielded condition against its run's baseline, paired over the run's scenarios.

    Attributes:
        n: Common scenarios.
        collided: The condition's collided share.
        p: Exact McNemar p of collided or not.
        d_collided: Mean paired difference of collided (condition - baseline) and its 95 % CI.
        d_rt: Same for the route-timeout indicator.
        d_dist_pct: Mean paired distance difference in % of the baseline's mean distance, CI.
        d_cs: Mean paired difference of CS, CI.
    """

    n: int
    collided: float
    p: float
    d_collided: tuple[float, float, float]
    d_rt: tuple[float, float, float]
    d_dist_pct: tuple[float, float, float]
    d_cs: tuple[float, float, float]


@dataclass(frozen=True)
class LevelSummary:
    """One run of the competence study: the baseline's values and each shielded condition's effect."""

    name: str
    steps: str
    n: int
    base_collided: float
    base_collided_ci: tuple[float, float]
    base_rt: float
    base_dist: float
    base_cs: float
    effects: dict[str, Effect]


def _num(r: EpisodeRow, name: str) -> float:
    """A metric of an ok row (every ok row has it)."""
    v = getattr(r, name)
    if v is None:
        raise ValueError(f"row {r.scenario_id}/{r.condition}: no {name}")
    return float(v)


def _mean_ci(x: np.ndarray, scale: float = 1.0) -> tuple[float, float, float]:
    lo, hi = bootstrap_ci(x)
    return float(np.mean(x)) * scale, lo * scale, hi * scale


def _effect(base: dict[str, EpisodeRow], rows: dict[str, EpisodeRow]) -> Effect:
    ids = sorted(set(base) & set(rows))
    b = [base[i] for i in ids]
    c = [rows[i] for i in ids]
    p, _, _ = mcnemar_exact_p([_num(r, "collision") for r in b], [_num(r, "collision") for r in c])

    def diff(name: str) -> np.ndarray:
        return np.array([_num(y, name) - _num(x, name) for x, y in zip(b, c)], dtype=float)

    base_dist = float(np.mean([_num(r, "distance_m") for r in b]))
    return Effect(
        n=len(ids),
        collided=float(np.mean([_num(r, "collision") for r in c])),
        p=p,
        d_collided=_mean_ci(diff("collision")),
        d_rt=_mean_ci(diff("rt")),
        d_dist_pct=_mean_ci(diff("distance_m"), 100.0 / base_dist if base_dist else np.nan),
        d_cs=_mean_ci(diff("cs")),
    )


def run_rows(folder: Path) -> list[EpisodeRow]:
    """A run folder's ok rows, in file order (read once; the tables below take them)."""
    return [r for r in read_rows(folder) if r.ok]


def summarize(name: str, rows: Sequence[EpisodeRow], steps: str = "") -> LevelSummary:
    """The run's :class:`LevelSummary` from its ok rows (the latest row per episode)."""
    by: dict[str, dict[str, EpisodeRow]] = {}
    for r in rows:
        by.setdefault(r.condition, {})[r.scenario_id] = r
    base = by.get("baseline", {})
    if not base:
        raise ValueError(f"run {name}: no baseline rows")
    # in scenario order: a percentile bootstrap depends on the order of its sample, and a run
    # folder's part files hold their rows in the order the episodes finished
    col = np.array([_num(base[i], "collision") for i in sorted(base)])
    return LevelSummary(
        name=name,
        steps=steps,
        n=len(base),
        base_collided=float(col.mean()),
        base_collided_ci=bootstrap_ci(col),
        base_rt=float(np.mean([_num(r, "rt") for r in base.values()])),
        base_dist=float(np.mean([_num(r, "distance_m") for r in base.values()])),
        base_cs=float(np.mean([_num(r, "cs") for r in base.values()])),
        effects={c: _effect(base, by[c]) for c in SHIELDED if c in by},
    )


def level_steps(lr: LevelRun) -> str:
    """The training steps of the run's policies per family (``-`` for the IDM driver)."""
    if lr.models is None:
        return "-"
    from envs.suite import FAMILIES

    steps = []
    for fam in lr.families:
        m = lr.models / FAMILIES[fam].policy / "manifest.json"
        steps.append(f"{json.loads(m.read_text())['steps'] // 1000}k" if m.is_file() else "?")
    return "/".join(steps)


def _ci(t: tuple[float, float, float], nd: int = 3) -> str:
    return f"{t[0]:+.{nd}f} [{t[1]:+.{nd}f}, {t[2]:+.{nd}f}]"


def competence_table(levels: Sequence[LevelSummary]) -> str:
    """The Markdown table of the competence study (one row per run and shielded condition)."""
    lines = [
        "| run | steps | n | baseline collided [95 % CI] | baseline RT | baseline dist [m] | condition "
        "| collided | p (McNemar) | Δ collided [95 % CI] | Δ RT [95 % CI] | Δ dist [%] [95 % CI] "
        "| Δ CS [95 % CI] |",
        "|---|---|---:|---|---:|---:|---|---:|---:|---|---|---|---|",
    ]
    for lv in levels:
        lo, hi = lv.base_collided_ci
        for c, e in lv.effects.items():
            lines.append(
                f"| {lv.name} | {lv.steps} | {lv.n} | {lv.base_collided:.3f} [{lo:.3f}, {hi:.3f}] "
                f"| {lv.base_rt:.3f} | {lv.base_dist:.1f} | {c} | {e.collided:.3f} | {e.p:.3g} "
                f"| {_ci(e.d_collided)} | {_ci(e.d_rt)} | {_ci(e.d_dist_pct, 1)} | {_ci(e.d_cs, 1)} |"
            )
    return "\n".join(lines)


def family_table(runs: Sequence[tuple[str, Sequence[EpisodeRow]]], condition: str = "cri_paper") -> str:
    """Per run and family: collided share, RT, distance and speed of the baseline and ``condition``."""
    lines = [
        f"| run | family | n | collided baseline / {condition} | RT baseline / {condition} "
        f"| dist [m] baseline / {condition} | speed [m/s] baseline / {condition} |",
        "|---|---|---:|---|---|---|---|",
    ]
    for name, rows in runs:
        for fam in dict.fromkeys(r.family for r in rows):
            b = [r for r in rows if r.family == fam and r.condition == "baseline"]
            c = [r for r in rows if r.family == fam and r.condition == condition]
            if not b or not c:
                continue
            cells = [
                "{:.3f} / {:.3f}".format(*(np.mean([_num(r, "collision") for r in x]) for x in (b, c))),
                "{:.3f} / {:.3f}".format(*(np.mean([_num(r, "rt") for r in x]) for x in (b, c))),
                "{:.0f} / {:.0f}".format(*(np.mean([_num(r, "distance_m") for r in x]) for x in (b, c))),
                "{:.1f} / {:.1f}".format(*(np.mean([_num(r, "mean_speed") for r in x]) for x in (b, c))),
            ]
            lines.append(f"| {name} | {fam} | {len(b)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def baseline_table(runs: Sequence[tuple[str, Sequence[EpisodeRow]]]) -> str:
    """Per run: the baseline's collided share per family (the competence aims of issue 19)."""
    per = {name: [r for r in rows if r.condition == "baseline"] for name, rows in runs}
    fams = list(dict.fromkeys(r.family for rows in per.values() for r in rows))
    lines = ["| run | " + " | ".join(fams) + " | all |", "|---|" + "---:|" * (len(fams) + 1)]
    for name, rows in per.items():
        cells = []
        for fam in (*fams, None):
            got = [_num(r, "collision") for r in rows if fam is None or r.family == fam]
            cells.append(f"{np.mean(got):.3f} ({len(got)})" if got else "-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def training_table(runs: Mapping[str, tuple[Path, list[int]]], window: int = 10) -> str:
    """Per family: the training collision rate (running mean of ``window`` rollouts) at each level.

    Args:
        runs: :func:`training_runs`' result (families without a TensorBoard log are left out).
        window: Rollouts in the running mean.
    """
    from agents.train.curves import read_curve, smoothed

    head = " | ".join(f"{round(f * 100)} %" for f in FRACTIONS)
    lines = [f"| family | budget | {head} |", "|---|---:|" + "---:|" * len(FRACTIONS)]
    for fam, (run, marks) in runs.items():
        if not (run / "tb").is_dir():
            continue
        steps, values = read_curve(run)
        if not len(steps):
            continue
        smooth = smoothed(values, window)
        idx = [int(np.searchsorted(steps, m, side="right")) - 1 for m in marks]
        cells = " | ".join(f"{smooth[i]:.3f}" if i >= 0 else "-" for i in idx)
        lines.append(f"| {fam} | {marks[-1] // 1000}k | {cells} |")
    return "\n".join(lines)


def training_runs(train_root: Path = DEFAULT_TRAIN_ROOT) -> dict[str, tuple[Path, list[int]]]:
    """Family -> (its seed-0 training run, the steps of its levels), for the learning curves."""
    from agents.train.ppo import load_train_config

    out = {}
    for fam, suffix in CONFIGS.items():
        cfg = load_train_config(ROOT / "configs" / "competence" / f"train_{suffix}.yaml")
        out[fam] = (train_root / cfg.name / "seed_0", [round(f * cfg.total_timesteps) for f in FRACTIONS])
    return out


def competence_figure(levels: Sequence[LevelSummary], path: Path) -> Path:
    """Each shielded condition's paired effects against the baseline's collided share (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("d_collided", "Δ collided share"),
        ("d_rt", "Δ route-timeout rate"),
        ("d_dist_pct", "Δ distance [%]"),
        ("d_cs", "Δ CS"),
    )
    fig, grid = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    axes = grid.ravel()
    for k, c in enumerate(SHIELDED):
        for ax, (f, label) in zip(axes, panels):
            pts = [(lv.base_collided, getattr(lv.effects[c], f), lv.name) for lv in levels if c in lv.effects]
            x = np.array([p[0] for p in pts]) + (k - 1) * 0.004  # side by side, not on top
            y = np.array([p[1][0] for p in pts])
            err = np.array([[p[1][0] - p[1][1] for p in pts], [p[1][2] - p[1][0] for p in pts]])
            ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label=c)
            ax.set_xlabel("baseline collided share (competence: lower is better)")
            ax.set_title(label)
            ax.axhline(0.0, color="0.6", lw=0.8)
    for lv in levels:
        axes[0].annotate(
            lv.name, (lv.base_collided, 0.0), textcoords="offset points", xytext=(0, 6), fontsize=7
        )
    axes[0].legend(fontsize=8)
    fig.suptitle("The shield against the unshielded baseline, per competence level (95 % bootstrap CI)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
