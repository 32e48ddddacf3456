"""The competence study (issue 19): export the sweep's levels, evaluate each, tabulate and plot.

A thin caller of :mod:`agents.study.competence`. After the sweep (``docs/competence.md``):

    python scripts/study_competence.py --no-progress

exports the competence levels of ``runs/train/competent`` to ``models/competent`` (skipped where
they are already exported from the same checkpoints), runs the study once per level, replicate
and the IDM reference (resumable folders ``RUN_ROOT/<name>``, each with its own report), then
writes ``RUN_ROOT/competence.md`` (the effect table, the per-family table, the baseline on the
calibration split and the training collision rate at each level), ``RUN_ROOT/competence.png``
and, where the training runs are there, ``RUN_ROOT/learning.png``. Before the study runs, each
run's baseline alone on the calibration split (``RUN_ROOT/calibration/<name>``,
``--calibration-seeds`` per cell; 0 leaves them out): the competence aims are stated there.
``--skip-export`` evaluates the shipped ``models/competent`` as
they are (no training runs needed); ``--runs`` picks some of the runs, ``--families`` some
of the families.

Bad input (an unknown run name, a missing level, a folder made with other settings): one line
on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.study import competence as cp  # noqa: E402
from agents.train.curves import curves_figure  # noqa: E402
from envs.suite import SEEDS_PER_CELL  # noqa: E402


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run-root", default=str(cp.DEFAULT_RUN_ROOT), help="where the runs go")
    ap.add_argument("--models-root", default=str(cp.DEFAULT_MODELS_ROOT), help="the levels' models")
    ap.add_argument("--train-root", default=str(cp.DEFAULT_TRAIN_ROOT), help="the sweep's run folders")
    ap.add_argument(
        "--seeds-per-cell", type=int, default=SEEDS_PER_CELL, help="seeds per (family, visibility)"
    )
    ap.add_argument(
        "--calibration-seeds",
        type=int,
        default=3,
        help="seeds per cell of the baseline-only runs on the calibration split (0: none)",
    )
    ap.add_argument("--runs", default=None, help="comma-separated subset of the runs (default all)")
    ap.add_argument("--families", default=None, help="comma-separated subset of the five families")
    ap.add_argument("--skip-export", action="store_true", help="use the models folder as it is")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _selected_runs(args: argparse.Namespace) -> list[cp.LevelRun]:
    """The runs ``--runs`` and ``--families`` leave (ValueError naming a bad value)."""
    if args.seeds_per_cell < 1:
        raise ValueError(f"--seeds-per-cell must be >= 1, got {args.seeds_per_cell}")
    if args.calibration_seeds < 0:
        raise ValueError(f"--calibration-seeds must be >= 0, got {args.calibration_seeds}")
    runs = cp.level_runs(Path(args.models_root))
    if args.runs:
        wanted = [x.strip() for x in args.runs.split(",") if x.strip()]
        unknown = sorted(set(wanted) - {r.name for r in runs})
        if unknown:
            known = ",".join(r.name for r in runs)
            raise ValueError(f"--runs: unknown {','.join(unknown)}; known: {known}")
        runs = [r for r in runs if r.name in wanted]
    if args.families:
        runs = cp.restrict(runs, [x.strip() for x in args.families.split(",") if x.strip()])
    return runs


def _run(args: argparse.Namespace, runs: list[cp.LevelRun], t0: float) -> tuple[list[Path], list[Path]]:
    """Run (or resume) the calibration baselines and the runs: their folders."""
    root = Path(args.run_root)
    done = lambda lr, f: print(f"# {lr.name}: {f} ({time.time() - t0:.0f} s)", flush=True)  # noqa: E731
    calibration: list[Path] = []
    if args.calibration_seeds:
        calibration = cp.run_levels(
            runs,
            root / "calibration",
            args.calibration_seeds,
            split="calibration",
            conditions=("baseline",),
            jobs=args.jobs,
            progress=not args.no_progress,
            on_run=done,
        )
    folders = cp.run_levels(
        runs, root, args.seeds_per_cell, jobs=args.jobs, progress=not args.no_progress, on_run=done
    )
    return calibration, folders


def _report(
    args: argparse.Namespace, runs: list[cp.LevelRun], calibration: list[Path], folders: list[Path]
) -> str:
    """Write ``competence.md`` and ``competence.png`` (and ``learning.png``): the effects' table."""
    root = Path(args.run_root)
    rows = [(r.name, cp.run_rows(f)) for r, f in zip(runs, folders)]  # each run's rows read once
    summaries = [cp.summarize(name, got, cp.level_steps(r)) for (name, got), r in zip(rows, runs)]
    table = cp.competence_table(summaries)
    parts = [
        "# The shield against policies of rising competence\n",
        f"Produced by `python scripts/study_competence.py` ({args.seeds_per_cell} seeds per cell of "
        "the evaluation split); each run's own report is in its folder.\n",
        table,
        "\n## Per family (cri_paper)\n",
        cp.family_table(rows),
    ]
    if calibration:
        cal = cp.baseline_table([(r.name, cp.run_rows(f)) for r, f in zip(runs, calibration)])
        parts += [
            f"\n## The baseline on the calibration split ({args.calibration_seeds} seeds per cell)\n",
            "Collided share per family (scenarios in brackets): the competence aims.\n",
            cal,
        ]
    runs_of = cp.training_runs(Path(args.train_root))  # the configs read once, for the figure and the table
    trained = {f: r for f, (r, _) in runs_of.items() if (r / "tb").is_dir()}
    if trained:
        marks = {f: m for f, (_, m) in runs_of.items()}
        curves_figure(trained, root / "learning.png", marks)
        parts += [
            "\n## Training collision rate at each level\n",
            "Share of training episodes that ended in a collision (running mean of 10 rollouts of "
            "256 steps), seed 0; the curves: `learning.png`.\n",
            cp.training_table(runs_of),
        ]
    root.mkdir(parents=True, exist_ok=True)
    (root / "competence.md").write_text("\n".join(parts) + "\n")
    cp.competence_figure(summaries, root / "competence.png")
    return table


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        runs = _selected_runs(args)
        if not args.skip_export:
            written = cp.export_levels(Path(args.train_root), Path(args.models_root))
            print(f"# exported {len(written)} level policies to {args.models_root}")
        t0 = time.time()
        calibration, folders = _run(args, runs, t0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"study_competence: {exc}", file=sys.stderr)
        return 2
    table = _report(args, runs, calibration, folders)
    root = Path(args.run_root)
    print(table)
    print(f"# {time.time() - t0:.0f} s; {root / 'competence.md'}, {root / 'competence.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
