"""Replay recorded searches under the shield as it is now: which failures a change removed, which it made.

``python -m agents.falsify.replay FOLDER [FOLDER ...] [--jobs N]`` reruns every evaluation of each
search folder (one with ``falsify.json`` and ``evaluations.csv``; a campaign folder stands for
every search under its ``runs/``) with the same target, shield, point and episode seed, and
prints one Markdown row per search and a total: the evaluations, the feasible failures recorded
then, the feasible failures now, how many of the recorded ones are gone (*fixed*) and how many
are new. A search's sampler never reruns, so the points are the ones it chose for the shield it
searched, not what it would choose now; a count here says how a change fares on a fixed set of
hard points, the fresh search says how hard failures are to find.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from agents.falsify.episode import evaluate
from agents.falsify.search import read_rows, read_settings, searches_in
from agents.falsify.space import SPACES, Target
from shield.filter.contracts import ShieldKind


@dataclass(frozen=True)
class Point:
    """One recorded evaluation: what to rerun and whether it was a failure then."""

    target: Target
    shield: ShieldKind
    params: tuple[tuple[str, float], ...]
    seed: int
    failed: bool


@dataclass(frozen=True)
class Tally:
    """One search's replay: evaluations, failures then and now, fixed and new ones."""

    search: str
    evaluations: int
    then: int
    now: int
    fixed: int
    new: int

    def row(self) -> str:
        """The Markdown row."""
        cells = (self.evaluations, self.then, self.now, self.fixed, self.new)
        return f"| {self.search} | " + " | ".join(str(c) for c in cells) + " |"


def read_points(folder: Path) -> list[Point]:
    """A search folder's recorded evaluations, in order."""
    settings = read_settings(folder)
    target, shield = Target(settings.target), ShieldKind(settings.shield)
    names = [p.name for p in SPACES[target]]
    return [
        Point(target, shield, tuple((n, r.params[n]) for n in names), r.seed, r.failure)
        for r in read_rows(folder)
    ]


def fails_now(point: Point) -> bool:
    """Whether the point is a feasible failure of the shield as it is now."""
    return evaluate(point.target, point.shield, dict(point.params), point.seed).failure


def replay(folders: Sequence[Path], jobs: int = 1) -> list[Tally]:
    """Every search's :class:`Tally` (``jobs`` worker processes)."""
    searches = [(str(f), read_points(f)) for f in folders]
    flat = [p for _, pts in searches for p in pts]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as ex:
            now = list(ex.map(fails_now, flat, chunksize=16))
    else:
        now = [fails_now(p) for p in flat]
    out, k = [], 0
    for name, pts in searches:
        mine, k = now[k : k + len(pts)], k + len(pts)
        then = [p.failed for p in pts]
        out.append(
            Tally(
                name,
                len(pts),
                sum(then),
                sum(mine),
                sum(a and not b for a, b in zip(then, mine, strict=True)),
                sum(b and not a for a, b in zip(then, mine, strict=True)),
            )
        )
    return out


def table(tallies: Sequence[Tally]) -> str:
    """The Markdown table with a total row."""
    total = Tally(
        "all",
        *(sum(getattr(t, f) for t in tallies) for f in ("evaluations", "then", "now", "fixed", "new")),
    )
    head = "| search | evaluations | failures then | now | fixed | new |\n|---|---:|---:|---:|---:|---:|"
    return "\n".join([head, *(t.row() for t in tallies), total.row()])


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    p = argparse.ArgumentParser(prog="python -m agents.falsify.replay", description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", help="search folders or campaign folders")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    args = p.parse_args(argv)
    if args.jobs < 1:
        print(f"error: --jobs {args.jobs}: must be >= 1", file=sys.stderr)
        return 2
    try:
        folders = [s for f in args.folders for s in searches_in(Path(f))]
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(table(replay(folders, args.jobs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
