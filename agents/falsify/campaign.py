"""The falsification campaign: every target x shield x sampler x search seed, then the report.

``python -m agents.falsify.campaign --out results/falsify`` runs, for every target
(``--targets``, default the battery's three; the highway-env families too), shield
(``--shields``, default cri, floor and rule), sampler (``--samplers``, default tpe and
random) and search seed (``--seeds``, default 0..4), one search of ``--budget`` evaluations (default 100) in
``OUT/runs/<target>/<shield>/<sampler>-s<seed>/``; then it extends each target's CRI search of
the first sampler and seed 0 to ``--long`` evaluations (default 500; 0: none) and writes the
report (:mod:`agents.falsify.report`). Every search resumes from its folder, so a killed
campaign resumes where it stopped when run again with the same arguments.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from agents.falsify.search import Sampler, run_search
from agents.falsify.space import BATTERY_TARGETS, Target
from shield.filter.contracts import ShieldKind

SHIELDS = (ShieldKind.CRI, ShieldKind.FLOOR, ShieldKind.RULE)


@dataclass(frozen=True)
class Cell:
    """One search of the campaign."""

    target: Target
    shield: ShieldKind
    sampler: Sampler
    seed: int

    def folder(self, out: Path) -> Path:
        """``out/runs/<target>/<shield>/<sampler>-s<seed>``."""
        return out / "runs" / self.target.value / self.shield.value / f"{self.sampler.value}-s{self.seed}"


def cells(
    targets: Sequence[Target],
    samplers: Sequence[Sampler],
    seeds: Sequence[int],
    shields: Sequence[ShieldKind] = SHIELDS,
) -> list[Cell]:
    """The campaign's searches, in the order they run."""
    return [Cell(t, k, s, n) for t in targets for k in shields for s in samplers for n in seeds]


def run_campaign(
    out: Path,
    targets: Sequence[Target],
    samplers: Sequence[Sampler],
    seeds: Sequence[int],
    budget: int,
    long: int,
    shields: Sequence[ShieldKind] = SHIELDS,
) -> Path:
    """Run (or resume) every search, then the long CRI ones, then write the report; its path."""
    t0 = time.time()
    todo = cells(targets, samplers, seeds, shields)
    for i, c in enumerate(todo, 1):
        argv = ["campaign", "--out", str(out), "--budget", str(budget)]
        run_search(c.folder(out), c.target, c.shield, c.sampler, budget, seed=c.seed, argv=argv)
        print(f"# {i}/{len(todo)} {c.folder(out)} ({time.time() - t0:.0f} s)", flush=True)
    if long > budget and ShieldKind.CRI in shields:
        for t in targets:
            c = Cell(t, ShieldKind.CRI, samplers[0], seeds[0])
            run_search(
                c.folder(out),
                t,
                c.shield,
                c.sampler,
                long,
                seed=c.seed,
                argv=["campaign", "--long", str(long)],
            )
            print(f"# long {c.folder(out)} ({time.time() - t0:.0f} s)", flush=True)
    from agents.falsify.report import write_report  # imported last: the searches do not need it

    return write_report(out, budget=budget, long=long if long > budget else None)


def _ints(text: str, what: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--{what} must be comma-separated integers, got {text!r}") from None


def _enums(text: str, choices: Iterable[Target | Sampler | ShieldKind], what: str) -> list:
    """The comma-separated values of ``text``, each one of ``choices`` (an enum or some members)."""
    known = {e.value: e for e in choices}
    out = []
    for x in (x.strip() for x in text.split(",") if x.strip()):
        if x not in known:
            raise ValueError(f"--{what}: unknown {x!r}; known: {','.join(known)}")
        out.append(known[x])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring); bad input: one line on stderr, exit status 2."""
    p = argparse.ArgumentParser(prog="python -m agents.falsify.campaign", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/falsify", help="campaign folder (default results/falsify)")
    p.add_argument(
        "--targets",
        default=",".join(t.value for t in BATTERY_TARGETS),
        help="comma-separated targets (default the battery's: rear,cut_in,crossing; the highway-env "
        "families too)",
    )
    p.add_argument(
        "--shields",
        default=",".join(k.value for k in SHIELDS),
        help="comma-separated shields (default cri,floor,rule)",
    )
    p.add_argument("--samplers", default="tpe,random", help="comma-separated samplers (default tpe,random)")
    p.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated search seeds (default 0..4)")
    p.add_argument("--budget", type=int, default=100, help="evaluations per search (default 100)")
    p.add_argument("--long", type=int, default=500, help="evaluations of the long CRI searches (default 500)")
    args = p.parse_args(argv)
    try:
        report = run_campaign(
            Path(args.out),
            _enums(args.targets, Target, "targets"),
            _enums(args.samplers, Sampler, "samplers"),
            _ints(args.seeds, "seeds"),
            args.budget,
            args.long,
            _enums(args.shields, SHIELDS, "shields"),
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"# report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
