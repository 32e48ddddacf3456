"""The study on SUMO (issue 16): ``cri-shield evaluate --suite sumo``, then a per-family table.

A thin caller of the study: every option is ``cri-shield evaluate``'s (``--full``,
``--seeds-per-cell``, ``--families``, ``--conditions``, ``--new``, ``--jobs``, ...; see
``docs/cli.md``), run with ``--suite sumo`` and, unless given, ``--run-dir results/sumo``: the
same plan, run-folder rules, rows, report and paired statistics as the highway-env study
(:mod:`agents.study.sumo`). Then it writes the one thing the study's report has not got, the
per-family table ``RUN_DIR/families.md``: for each family and condition the collided share, the
exact McNemar p against the baseline, route timeouts, completion, distance, speed and CS; and,
when the run has more than one visibility level (``--levels``), ``RUN_DIR/levels.md``: per level
over the families, each condition's collided share (with the exact McNemar p against the
baseline for ``cri_paper``), and route timeouts, distance and speed of the baseline and
``cri_paper``.

    python scripts/study_sumo.py --full --run-dir results/sumo --no-progress
    python scripts/study_sumo.py --levels good,moderate,poor,very_poor --seeds-per-cell 9 \
        --conditions baseline,cri_paper,floor,rule --run-dir results/sumo-visibility --no-progress

Bad input (an unknown family or condition, a folder made with other settings): one line on
stderr, exit 2, as ``cri-shield evaluate``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.report.stats import mcnemar_exact_p  # noqa: E402
from agents.study.rows import EpisodeRow, read_rows  # noqa: E402
from envs.suite import LEVELS  # noqa: E402

DEFAULT_RUN_DIR = "results/sumo"


def _mean(rows: Sequence[EpisodeRow], key: str) -> float:
    return float(np.mean([getattr(r, key) for r in rows]))


def family_table(rows: Sequence[EpisodeRow], conditions: Sequence[str]) -> str:
    """Per family and condition: collided share, exact McNemar p against baseline, RT, distance, speed.

    ``rows``: the run's rows that did not fail.
    """
    by: dict[tuple[str, str], dict[str, EpisodeRow]] = {}
    for r in rows:
        by.setdefault((r.family, r.condition), {})[r.scenario_id] = r
    lines = [
        "| family | condition | n | collided | exact McNemar p (collided only here vs only in baseline) "
        "| RT | completion | dist [m] "
        "| speed [m/s] | CS |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for fam in sorted({r.family for r in rows}):
        base = by.get((fam, "baseline"), {})
        for c in conditions:
            got = by.get((fam, c), {})
            if not got:
                continue
            ids = sorted(set(got) & set(base))
            p = "-"
            if c != "baseline" and ids:
                pv, b01, b10 = mcnemar_exact_p(
                    [base[i].collision for i in ids], [got[i].collision for i in ids]
                )
                p = f"{pv:.3g} ({b01} vs {b10})"
            vals = list(got.values())
            lines.append(
                f"| {fam} | {c} | {len(vals)} | {_mean(vals, 'collision'):.3f} | {p} "
                f"| {_mean(vals, 'rt'):.3f} | {_mean(vals, 'completion'):.3f} "
                f"| {_mean(vals, 'distance_m'):.0f} | {_mean(vals, 'mean_speed'):.1f} "
                f"| {_mean(vals, 'cs'):.1f} |"
            )
    return "\n".join(lines) + "\n"


def _by_scenario(rows: Sequence[EpisodeRow], condition: str) -> dict[str, EpisodeRow]:
    return {r.scenario_id: r for r in rows if r.condition == condition}


def level_table(rows: Sequence[EpisodeRow], conditions: Sequence[str], shield: str = "cri_paper") -> str:
    """Per visibility level over all families: collided shares; RT, distance, speed of two conditions.

    Columns: the baseline's collided share, ``shield``'s with the exact McNemar p against the
    baseline on the same scenarios, the other conditions' collided shares, then route-timeout
    rate, distance [m] and speed [m/s] as ``baseline / shield``. A last row ``all`` pools the levels.
    """
    present = {r.visibility for r in rows}
    levels = [lv for lv in LEVELS if lv in present] + sorted(present - set(LEVELS))
    others = [c for c in conditions if c not in ("baseline", shield)]
    head = ["level", "baseline collided", f"{shield} collided (p)", *others]
    head += [f"RT baseline / {shield}", f"dist [m] baseline / {shield}", f"speed [m/s] baseline / {shield}"]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (2 + len(others)) + "---|---|---|"]
    for level in [*levels, "all"]:
        cell = [r for r in rows if level == "all" or r.visibility == level]
        base, got = _by_scenario(cell, "baseline"), _by_scenario(cell, shield)
        ids = sorted(set(base) & set(got))
        if not ids:
            continue
        b, g = [base[i] for i in ids], [got[i] for i in ids]
        pv, _, _ = mcnemar_exact_p([x.collision for x in b], [x.collision for x in g])
        p = "< 0.001" if pv < 0.001 else f"{pv:.2g}"
        vals = [f"{_mean(b, 'collision'):.3f}", f"{_mean(g, 'collision'):.3f} ({p})"]
        for c in others:
            rc = list(_by_scenario(cell, c).values())
            vals.append(f"{_mean(rc, 'collision'):.3f}" if rc else "-")
        vals.append(f"{_mean(b, 'rt'):.3f} / {_mean(g, 'rt'):.3f}")
        vals.append(f"{_mean(b, 'distance_m'):.0f} / {_mean(g, 'distance_m'):.0f}")
        vals.append(f"{_mean(b, 'mean_speed'):.1f} / {_mean(g, 'mean_speed'):.1f}")
        lines.append(f"| {level} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cri-shield evaluate --suite sumo ARGV``, then write ``RUN_DIR/families.md``."""
    from agents.cli import build_parser
    from agents.study.sumo import DEFAULT_CONDITIONS

    given = list(sys.argv[1:] if argv is None else argv)
    if not any(a == "--run-dir" or a.startswith("--run-dir=") for a in given):
        given += ["--run-dir", DEFAULT_RUN_DIR]
    command = ["evaluate", *given, "--suite", "sumo"]
    args = build_parser().parse_args(command)
    args.argv = command  # run.json records the evaluate command this is
    try:
        status = int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:  # bad input: one line, as cri-shield's
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if status != 0:
        return status
    out = Path(args.run_dir)
    conditions = args.conditions.split(",") if args.conditions else list(DEFAULT_CONDITIONS)
    rows = [r for r in read_rows(out) if r.ok]
    table = family_table(rows, conditions)
    cmd = "python scripts/study_sumo.py " + " ".join(given)
    (out / "families.md").write_text(f"Per family ({cmd}):\n\n" + table)
    print(table)
    if len({r.visibility for r in rows}) > 1 and "baseline" in conditions and len(conditions) > 1:
        shielded = [c for c in conditions if c != "baseline"]
        shield = "cri_paper" if "cri_paper" in shielded else shielded[0]
        by_level = level_table(rows, conditions, shield)
        (out / "levels.md").write_text(f"Per visibility level ({cmd}):\n\n" + by_level)
        print(by_level)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
