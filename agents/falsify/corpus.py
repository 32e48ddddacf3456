"""Build the regression corpus from a campaign: one counterexample per target x shield.

``python -m agents.falsify.corpus --campaign results/falsify --out tests/falsified/known`` takes,
for every target x shield of the campaign, the first feasible failure of its lowest-seed search
of the first sampler found (``tpe`` before ``random``), replays it with the code as it is now
(its recorded robustness is the replay's) and writes it as ``<target>-<shield>.yaml``. Replays
that no longer collide are not written (they belong in ``fixed/``, by hand, with the fix named
in their ``note``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.falsify.counterexample import Counterexample, replay
from agents.falsify.search import SETTINGS_FILE, EvaluationRow, Sampler, read_rows
from agents.falsify.space import SPACES, Target
from agents.fsutil import atomic_write_text
from agents.train.ppo import git_commit
from shield.filter.contracts import ShieldKind


def first_failure(folder: Path) -> EvaluationRow | None:
    """The first feasible failure's row of a search folder's ``evaluations.csv`` (None: none)."""
    return next((r for r in read_rows(folder) if r.failure), None)


def pick(campaign: Path, target: Target, shield: ShieldKind) -> tuple[Path, EvaluationRow] | None:
    """The search folder and row of ``target`` x ``shield``'s corpus entry (module docstring)."""
    base = campaign / "runs" / target.value / shield.value
    for sampler in Sampler:
        folders = sorted(base.glob(f"{sampler.value}-s*"), key=lambda p: int(p.name.rsplit("-s", 1)[1]))
        for folder in folders:
            if (folder / SETTINGS_FILE).exists() and (row := first_failure(folder)) is not None:
                return folder, row
    return None


def entry(folder: Path, row: EvaluationRow, target: Target, shield: ShieldKind) -> Counterexample | None:
    """The row as a counterexample, re-recorded by a replay now (None: it no longer collides)."""
    if row.robustness is None:
        raise ValueError(f"{folder}: evaluations.csv has no robustness column")
    params = {p.name: row.params[p.name] for p in SPACES[target]}
    found = {"search": str(folder), "trial": row.number}
    cx = Counterexample(target, shield, params, row.seed, row.robustness, found_by=found)
    ev = replay(cx)
    if not (ev.crashed and ev.feasible):
        return None
    note = f"feasible failure of the {shield} shield on {target}; avoided by the oracle's {ev.oracle_plan}"
    return Counterexample(
        target, shield, params, cx.seed, ev.robustness, True, ev.oracle_plan, git_commit(), found, note
    )


def build_corpus(campaign: Path, out: Path) -> list[Path]:
    """Write the corpus files into ``out``; their paths."""
    written = []
    for target in Target:
        for shield in (ShieldKind.CRI, ShieldKind.FLOOR, ShieldKind.RULE):
            got = pick(campaign, target, shield)
            cx = entry(*got, target, shield) if got else None
            if cx is not None:
                written.append(atomic_write_text(out / f"{target.value}-{shield.value}.yaml", cx.to_yaml()))
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    p = argparse.ArgumentParser(prog="python -m agents.falsify.corpus", description=__doc__.splitlines()[0])
    p.add_argument("--campaign", default="results/falsify", help="campaign folder (default results/falsify)")
    p.add_argument(
        "--out", default="tests/falsified/known", help="corpus folder (default tests/falsified/known)"
    )
    args = p.parse_args(argv)
    if not (Path(args.campaign) / "runs").is_dir():
        print(f"error: --campaign {args.campaign}: no runs/ folder", file=sys.stderr)
        return 2
    for path in build_corpus(Path(args.campaign), Path(args.out)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
