"""The falsification report: failures per 100 evaluations, falsifier against random sampling.

Read from a campaign folder (:mod:`agents.falsify.campaign`): every search's
``evaluations.csv``, its first ``budget`` rows (a search extended to the long budget counts
only those in the comparison). Per target x shield x sampler:

* ``failures_per_100``: feasible collisions (an oracle avoids them) per 100 evaluations, the
  mean over the search seeds; ``infeasible_per_100`` likewise for collisions no oracle plan
  avoids;
* ``first_failure``: the 1-based evaluation of a search's first feasible collision, its median
  over the seeds; a search without one counts as ``budget + 1`` (censored: "> budget");
* ``speedup``: random's median first failure over the sampler's (the target: >= 3); empty where
  both medians are censored (> budget): no speedup can be measured.

Writes ``summary.csv``, ``report.md`` and ``falsify.png`` (cumulative feasible failures over the
evaluations, mean over the seeds) into the campaign folder.
"""

from __future__ import annotations

import csv
import io
import statistics
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from agents.fsutil import atomic_path, atomic_write_text


@dataclass(frozen=True)
class SearchRows:
    """One search's outcome per evaluation, in order: (collision, feasible) pairs."""

    target: str
    shield: str
    sampler: str
    seed: int
    outcomes: tuple[tuple[bool, bool], ...]

    def first_failure(self, budget: int) -> int:
        """1-based index of the first feasible collision within ``budget`` (``budget + 1``: none)."""
        return next((i for i, (c, f) in enumerate(self.outcomes[:budget], 1) if c and f), budget + 1)

    def counts(self, budget: int) -> tuple[int, int]:
        """(feasible, infeasible) collisions within ``budget`` evaluations."""
        head = self.outcomes[:budget]
        return sum(c and f for c, f in head), sum(c and not f for c, f in head)


def read_search(folder: Path) -> SearchRows:
    """A search folder's ``evaluations.csv`` and ``falsify.json``."""
    from agents.falsify.search import read_rows, read_settings

    s = read_settings(folder)
    outcomes = tuple((r.crashed, r.feasible) for r in read_rows(folder))
    return SearchRows(s.target, s.shield, s.sampler, int(s.seed), outcomes)


@dataclass(frozen=True)
class SummaryRow:
    """One row of ``summary.csv`` (module docstring)."""

    target: str
    shield: str
    sampler: str
    searches: int
    budget: int
    failures_per_100: float
    infeasible_per_100: float
    first_failure_median: float
    first_failures: str
    speedup: float | None


def summarise(searches: list[SearchRows], budget: int) -> list[SummaryRow]:
    """The summary rows, one per (target, shield, sampler), with the speedup against random."""
    groups: dict[tuple[str, str, str], list[SearchRows]] = {}
    for s in searches:
        if len(s.outcomes) >= budget:
            groups.setdefault((s.target, s.shield, s.sampler), []).append(s)
    medians = {k: statistics.median(s.first_failure(budget) for s in v) for k, v in groups.items()}
    out = []
    for (t, k, sm), v in sorted(groups.items()):
        feas = [s.counts(budget) for s in v]
        rnd = medians.get((t, k, "random"))
        out.append(
            SummaryRow(
                t,
                k,
                sm,
                len(v),
                budget,
                round(100 * statistics.mean(a for a, _ in feas) / budget, 2),
                round(100 * statistics.mean(b for _, b in feas) / budget, 2),
                medians[(t, k, sm)],
                " ".join(_first(s.first_failure(budget), budget) for s in sorted(v, key=lambda s: s.seed)),
                _speedup(rnd, medians[(t, k, sm)], budget) if sm != "random" else None,
            )
        )
    return out


def _speedup(random_median: float | None, median: float, budget: int) -> float | None:
    """Random's median first failure over the sampler's; None where both are censored (or no random)."""
    if random_median is None or random_median == median == budget + 1:
        return None
    return round(random_median / median, 2)


def _first(i: int, budget: int) -> str:
    return f">{budget}" if i > budget else str(i)


def _markdown(rows: list[SummaryRow], long: list[SearchRows], long_budget: int | None) -> str:
    lines = [
        "# Falsification campaign",
        "",
        "Made by `python -m agents.falsify.campaign` (see docs/falsify.md); failures are feasible "
        "collisions (an oracle plan avoids them), infeasible collisions are counted apart. "
        "First failure: the 1-based evaluation of a search's first failure, per search seed "
        "(`>N`: none within the budget, counted as N + 1 in the median). Speedup: random "
        "sampling's median first failure over the sampler's (blank where both medians are > N: not "
        "measurable).",
        "",
        "| target | shield | sampler | searches | failures / 100 | infeasible / 100 | first failure "
        "(median) | first failure per seed | speedup vs random |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | --- | ---: |",
    ]
    for r in rows:
        speed = "" if r.speedup is None else f"{r.speedup:g}x"
        lines.append(
            f"| {r.target} | {r.shield} | {r.sampler} | {r.searches} | {r.failures_per_100:g} | "
            f"{r.infeasible_per_100:g} | {r.first_failure_median:g} | {r.first_failures} | {speed} |"
        )
    if long and long_budget:
        lines += ["", f"## Long searches ({long_budget} evaluations)", ""]
        lines += ["| target | shield | sampler | seed | feasible failures | infeasible collisions |"]
        lines += ["| --- | --- | --- | ---: | ---: | ---: |"]
        for s in long:
            a, b = s.counts(long_budget)
            lines.append(f"| {s.target} | {s.shield} | {s.sampler} | {s.seed} | {a} | {b} |")
    lines += ["", "![cumulative failures](falsify.png)", ""]
    return "\n".join(lines)


def _figure(searches: list[SearchRows], budget: int, path: Path) -> None:
    """Cumulative feasible failures over the evaluations (mean over seeds), one panel a target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    targets = sorted({s.target for s in searches})
    fig, axes = plt.subplots(1, len(targets), figsize=(4.2 * len(targets), 3.4), squeeze=False)
    for ax, t in zip(axes[0], targets):
        keys = sorted({(s.shield, s.sampler) for s in searches if s.target == t})
        for k, sm in keys:
            runs = [s for s in searches if (s.target, s.shield, s.sampler) == (t, k, sm)]
            runs = [s for s in runs if len(s.outcomes) >= budget]
            if not runs:
                continue
            cum = np.mean([np.cumsum([c and f for c, f in s.outcomes[:budget]]) for s in runs], axis=0)
            ax.plot(np.arange(1, budget + 1), cum, "-" if sm != "random" else ":", label=f"{k} {sm}")
        ax.set(title=t, xlabel="evaluations", ylabel="feasible failures (mean)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def write_report(out: str | Path, budget: int = 100, long: int | None = None) -> Path:
    """Write ``summary.csv``, ``report.md`` and ``falsify.png`` of campaign folder ``out``; the report."""
    out = Path(out)
    from agents.falsify.search import EVALUATIONS_FILE, search_folders

    searches = [read_search(f) for f in search_folders(out) if (f / EVALUATIONS_FILE).is_file()]
    if not searches:
        raise ValueError(f"{out}: no search folder with evaluations.csv under runs/")
    rows = summarise(searches, budget)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[f.name for f in fields(SummaryRow)], lineterminator="\n")
    w.writeheader()
    w.writerows(asdict(r) for r in rows)
    atomic_write_text(out / "summary.csv", buf.getvalue())
    long_runs = [s for s in searches if long and len(s.outcomes) >= long]
    _figure(searches, budget, out / "falsify.png")
    return atomic_write_text(out / "report.md", _markdown(rows, long_runs, long))
