"""Safety beside progress, per family: one Markdown table from a study run's rows.

For every condition and family (and all families together, and the poor and very poor
visibility levels together): scenarios, collided share, route-timeout rate (RT), mean distance
per route [m], mean speed [m/s], and the shares of steps with a safety intervention and with any
intervention. With ``--against OLD_RUN`` the same cells of another run follow in brackets (the
issue-15 comparison: ``results/prediction`` against ``results/full``, made before the change).

    python scripts/family_table.py results/prediction --against results/full
        --conditions baseline,cri_paper,floor,rule,paper_modes   (one line)

With ``--timeouts`` a second table follows: each shielded condition's route timeouts per family,
split by what the unshielded baseline did in the same scenario (collided, timed out itself, or
completed), so a timeout that replaced a crash is told apart from one the shield alone caused.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.study.rows import EpisodeRow, read_rows  # noqa: E402

FAMILIES = ("highway", "merge", "exit", "intersection", "roundabout", "two_way")
GROUPS = (*FAMILIES, "poor visibility", "all")
COLUMNS = ("n", "collided", "RT", "dist [m]", "speed [m/s]", "safety interv.", "interv.")


def _groups(row: EpisodeRow) -> list[str]:
    out = [row.family, "all"]
    if row.visibility in ("poor", "very_poor"):
        out.append("poor visibility")
    return out


def ok_rows(run: Path) -> list[EpisodeRow]:
    """A run folder's rows, failed ones left out."""
    return [r for r in read_rows(run) if r.ok]


def cells(rows: Sequence[EpisodeRow]) -> dict[tuple[str, str], dict[str, float]]:
    """``{(condition, group): {column: value}}`` of a run's rows (:func:`ok_rows`)."""
    by: dict[tuple[str, str], list[EpisodeRow]] = defaultdict(list)
    for r in rows:
        for g in _groups(r):
            by[(r.condition, g)].append(r)
    return {key: _cell(group) for key, group in by.items()}


def _mean(rows: list[EpisodeRow], name: str) -> float:
    values = [r.value(name) for r in rows]
    values = [v for v in values if not math.isnan(v)]
    return sum(values) / len(values) if values else math.nan


def _cell(rows: list[EpisodeRow]) -> dict[str, float]:
    return {
        "n": float(len(rows)),
        "collided": sum(r.value("collision") > 0 for r in rows) / len(rows),
        "RT": _mean(rows, "rt"),
        "dist [m]": _mean(rows, "distance_m"),
        "speed [m/s]": _mean(rows, "mean_speed"),
        "safety interv.": _mean(rows, "safety_intervention_rate"),
        "interv.": _mean(rows, "intervention_rate"),
    }


def _fmt(col: str, v: float) -> str:
    if math.isnan(v):
        return "n/a"
    if col == "n":
        return str(int(v))
    return f"{v:.0f}" if col == "dist [m]" else f"{v:.1f}" if col == "speed [m/s]" else f"{v:.2f}"


def table(new: dict, old: dict | None, conditions: Sequence[str]) -> str:
    """The Markdown table (``old`` values in brackets where given)."""
    lines = [
        "| condition | family | " + " | ".join(COLUMNS) + " |",
        "|---|---|" + "---:|" * len(COLUMNS),
    ]
    for c in conditions:
        for g in GROUPS:
            cell = new.get((c, g))
            if cell is None:
                continue
            was = (old or {}).get((c, g))
            vals = []
            for col in COLUMNS:
                text = _fmt(col, cell[col])
                if was is not None and col != "n":
                    text += f" ({_fmt(col, was[col])})"
                vals.append(text)
            lines.append(f"| {c} | {g} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


#: The baseline's outcome in a scenario, in the order of the timeout table's columns.
OUTCOMES = ("collided", "timed out", "completed")


def _outcome(row: EpisodeRow) -> str:
    if row.value("collision") > 0:
        return "collided"
    return "timed out" if row.value("rt") > 0 else "completed"


def timeout_table(rows: Sequence[EpisodeRow], conditions: Sequence[str]) -> str:
    """Route timeouts of each shielded condition per group, by the baseline's outcome there."""
    base = {r.scenario_id: r for r in rows if r.condition == "baseline"}
    count: dict[tuple[str, str], dict[str, int]] = defaultdict(lambda: dict.fromkeys(("n", *OUTCOMES), 0))
    for r in rows:
        if r.condition == "baseline" or r.scenario_id not in base:
            continue
        for g in _groups(r):
            cell = count[(r.condition, g)]
            cell["n"] += 1
            if r.value("rt") > 0:
                cell[_outcome(base[r.scenario_id])] += 1
    head = "| condition | family | n | timed out | of them, the baseline: " + " / ".join(OUTCOMES) + " |"
    lines = [head, "|---|---|---:|---:|---|"]
    for c in conditions:
        for g in GROUPS:
            cell = count.get((c, g))
            if cell is None:
                continue
            total = sum(cell[o] for o in OUTCOMES)
            split = " / ".join(str(cell[o]) for o in OUTCOMES)
            lines.append(f"| {c} | {g} | {cell['n']} | {total} | {split} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; exit 2 on a missing run folder or an unknown condition."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a study run folder (its episodes.csv or parts/)")
    ap.add_argument("--against", help="another run folder, shown in brackets")
    ap.add_argument("--conditions", help="comma-separated conditions (default: every one in RUN)")
    ap.add_argument(
        "--timeouts", action="store_true", help="also the timeouts by the baseline's outcome in the scenario"
    )
    args = ap.parse_args(argv)
    for name in (args.run, args.against):
        if name is not None and not Path(name).is_dir():
            print(f"family_table: run folder {name!r} does not exist", file=sys.stderr)
            return 2
    rows = ok_rows(Path(args.run))
    new = cells(rows)
    old = cells(ok_rows(Path(args.against))) if args.against else None
    known = sorted({c for c, _ in new})
    conditions = args.conditions.split(",") if args.conditions else known
    unknown = [c for c in conditions if c not in known]
    if unknown:
        print(
            f"family_table: condition {unknown[0]!r} is not in {args.run}; known: {', '.join(known)}",
            file=sys.stderr,
        )
        return 2
    print(table(new, old, conditions))
    if args.timeouts:
        if "baseline" not in known:
            print(f"family_table: --timeouts needs the baseline's rows, not in {args.run}", file=sys.stderr)
            return 2
        print()
        print(timeout_table(rows, [c for c in conditions if c != "baseline"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
