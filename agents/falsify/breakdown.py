"""Where recorded searches failed: feasible failures per value of one searched parameter.

``python -m agents.falsify.breakdown FOLDER [FOLDER ...] --by NAME[:WIDTH] [--by ...]`` reads
every evaluation of the searches (a campaign folder stands for every search under its
``runs/``) and prints, per parameter, a Markdown table of its values (an integer parameter's
own values, or bins of ``WIDTH`` from 0: ``threat_arrival:2`` gives 0-2, 2-4, ...) with the
feasible failures (collisions an oracle plan avoids) and the evaluations there; then which
oracle avoided the failures (``idm``: highway-env's IDM/MOBIL ego, ``policy``: the policy
unshielded, ``u=...``: a battery oracle's constant control, its switch time left out). Nothing
is rerun: the counts are the ones the searches recorded. A parameter that the searches do not
have, or a width that is not a positive number, is refused in one line (exit 2).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from agents.falsify.search import EvaluationRow, read_rows, searches_in


@dataclass(frozen=True)
class Split:
    """One ``--by``: a parameter and the width of its bins (None: its own values)."""

    name: str
    width: float | None = None

    @classmethod
    def parse(cls, text: str) -> Split:
        """``NAME`` or ``NAME:WIDTH`` (ValueError naming the bad part)."""
        name, _, width = text.partition(":")
        if not name:
            raise ValueError(f"--by {text!r}: no parameter name")
        if not width:
            return cls(name)
        try:
            w = float(width)
        except ValueError:
            raise ValueError(f"--by {text!r}: width {width!r} is not a number") from None
        if not math.isfinite(w) or w <= 0:
            raise ValueError(f"--by {text!r}: width must be a positive number, got {width}")
        return cls(name, w)

    def label(self, value: float) -> tuple[float, str]:
        """The sort key and the label of ``value``'s row."""
        if self.width is None:
            return value, f"{value:g}"
        lo = math.floor(value / self.width) * self.width
        return lo, f"{lo:g}-{lo + self.width:g}"


def read_evaluations(folders: Sequence[Path]) -> list[EvaluationRow]:
    """Every recorded evaluation of the searches in ``folders``."""
    return [r for folder in folders for search in searches_in(folder) for r in read_rows(search)]


def table(rows: Sequence[EvaluationRow], split: Split) -> str:
    """The Markdown table of feasible failures / evaluations per value of ``split``."""
    if rows and split.name not in rows[0].params:
        known = ", ".join(rows[0].params)
        raise ValueError(f"--by {split.name}: the searches have no such parameter; they have {known}")
    count: Counter[tuple[float, str]] = Counter()
    failed: Counter[tuple[float, str]] = Counter()
    for r in rows:
        key = split.label(r.params[split.name])
        count[key] += 1
        failed[key] += r.failure
    lines = [f"| {split.name} | feasible failures | evaluations |", "| --- | ---: | ---: |"]
    lines += [f"| {label} | {failed[(k, label)]} | {n} |" for (k, label), n in sorted(count.items())]
    return "\n".join(lines)


def oracles(rows: Sequence[EvaluationRow]) -> str:
    """The Markdown table of the oracle plans that avoided the feasible failures."""
    plans = Counter(r.oracle_plan.split("@")[0] for r in rows if r.failure)
    lines = ["| avoided by | feasible failures |", "| --- | ---: |"]
    lines += [f"| {plan} | {n} |" for plan, n in sorted(plans.items())]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    p = argparse.ArgumentParser(
        prog="python -m agents.falsify.breakdown", description=__doc__.splitlines()[0]
    )
    p.add_argument("folders", nargs="+", help="search folders or campaign folders")
    p.add_argument("--by", action="append", default=[], help="NAME or NAME:WIDTH (repeatable)")
    args = p.parse_args(argv)
    try:
        splits = [Split.parse(b) for b in args.by]
        rows = read_evaluations([Path(f) for f in args.folders])
        tables = [table(rows, s) for s in splits]
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    failures = sum(r.failure for r in rows)
    print(f"{len(rows)} evaluations, {failures} feasible failures\n")
    for t in tables:
        print(t + "\n")
    print(oracles(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
