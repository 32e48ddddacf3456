"""Shield against shield: paired comparisons of conditions with each other, and per family.

The report's main tables compare each condition with the baseline. The questions of the
control-rate shield need more: does the CRI shield avoid more collisions than the rule shield
and than the kinematic floor alone (the same scenarios, exact McNemar on collided or not), and
how does each family fare. Everything here is derived from the episode rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.report.data import JSONObject, Row, Runs
from agents.report.stats import format_p, mcnemar_exact_p, wilcoxon_p

#: Pairs (a, b) compared when both were run: is a better than b?
PAIRS = (
    ("cri_paper", "rule"),
    ("cri_paper", "floor"),
    ("floor", "rule"),
    ("cri_extent", "rule"),
    ("cri_tuned", "cri_paper"),  # the tuned config against the hand-set one (the same index)
    ("cri_tuned", "floor"),
)
#: The continuous metrics a pair compares by their means.
MEAN_KEYS = ("cs", "maj", "distance_m")


@dataclass(frozen=True)
class MeanTest:
    """Means of one metric of ``a`` and ``b`` on the same scenarios, Wilcoxon signed-rank p."""

    a: float
    b: float
    wilcoxon_p: float

    def to_json(self) -> JSONObject:
        """``{"a", "b", "wilcoxon_p"}``."""
        return {"a": self.a, "b": self.b, "wilcoxon_p": self.wilcoxon_p}


@dataclass(frozen=True)
class PairResult:
    """Condition ``a`` against ``b`` over their common scenarios."""

    n: int
    collided_a: int
    collided_b: int
    #: Scenarios where only ``a`` (only ``b``) collided.
    only_a: int
    only_b: int
    #: Exact McNemar p on collided or not.
    mcnemar_p: float
    #: Per metric of :data:`MEAN_KEYS`.
    means: dict[str, MeanTest]

    def to_json(self) -> JSONObject:
        """The pair's entry in ``summary.json``: the counts, ``mcnemar_p``, then each metric."""
        out: JSONObject = {
            "n": self.n,
            "collided_a": self.collided_a,
            "collided_b": self.collided_b,
            "only_a": self.only_a,
            "only_b": self.only_b,
            "mcnemar_p": self.mcnemar_p,
        }
        out.update((k, m.to_json()) for k, m in self.means.items())
        return out


@dataclass(frozen=True)
class AgainstBaseline:
    """A condition against the baseline on the same scenarios of one family."""

    baseline_collided: int
    #: Exact McNemar p.
    p: float
    #: Scenarios where only the condition collided (``new``), only the baseline (``fixed``).
    new: int
    fixed: int


@dataclass(frozen=True)
class FamilyCount:
    """One condition in one family: scenarios, collided ones, and against the baseline."""

    n: int
    collided: int
    #: None for the baseline itself, or without common scenarios.
    against: AgainstBaseline | None = None

    def to_json(self) -> JSONObject:
        """``{"n", "collided"}``, then ``baseline_collided``, ``p``, ``new``, ``fixed`` if any."""
        out: JSONObject = {"n": self.n, "collided": self.collided}
        if self.against is not None:
            a = self.against
            out.update(baseline_collided=a.baseline_collided, p=a.p, new=a.new, fixed=a.fixed)
        return out


@dataclass(frozen=True)
class Comparisons:
    """The comparisons: ``pairs`` (``"a_vs_b"``: a against b) and ``families``."""

    pairs: dict[str, PairResult]
    #: ``{family: {condition: count}}``.
    families: dict[str, dict[str, FamilyCount]]

    def to_json(self) -> JSONObject:
        """``{"pairs": ..., "families": ...}`` as in ``summary.json``."""
        return {
            "pairs": {k: v.to_json() for k, v in self.pairs.items()},
            "families": {f: {c: e.to_json() for c, e in by.items()} for f, by in self.families.items()},
        }


def _collided(rows: dict[str, Row], ids: list[str]) -> list[bool]:
    return [rows[i]["collision"] > 0 for i in ids]


def pair(data: Runs, a: str, b: str) -> PairResult | None:
    """Paired comparison of condition ``a`` with ``b`` over their common scenarios."""
    if a not in data or b not in data:
        return None
    ids = sorted(set(data[a]) & set(data[b]))
    if not ids:
        return None
    ca, cb = _collided(data[a], ids), _collided(data[b], ids)
    p, only_b, only_a = mcnemar_exact_p(ca, cb)  # (p, only second collided, only first collided)
    means = {}
    for k in MEAN_KEYS:
        x = np.array([data[a][i][k] for i in ids], dtype=float)
        y = np.array([data[b][i][k] for i in ids], dtype=float)
        means[k] = MeanTest(float(np.nanmean(x)), float(np.nanmean(y)), wilcoxon_p(x, y))
    return PairResult(len(ids), int(sum(ca)), int(sum(cb)), only_a, only_b, p, means)


def families(data: Runs) -> dict[str, dict[str, FamilyCount]]:
    """Per family and condition: collided scenarios, and exact McNemar against the baseline."""
    base = data.get("baseline", {})
    fams = sorted({r["family"] for rows in data.values() for r in rows.values()})
    out: dict[str, dict[str, FamilyCount]] = {}
    for f in fams:
        out[f] = {}
        for c, rows in data.items():
            ids = sorted(i for i, r in rows.items() if r["family"] == f)
            if not ids:
                continue
            against = None
            common = [i for i in ids if i in base]
            if c != "baseline" and common:
                p, n01, n10 = mcnemar_exact_p(_collided(base, common), _collided(rows, common))
                against = AgainstBaseline(int(sum(_collided(base, common))), p, new=n01, fixed=n10)
            out[f][c] = FamilyCount(len(ids), int(sum(_collided(rows, ids))), against)
    return out


def build(data: Runs) -> Comparisons:
    """The comparisons: ``pairs`` (a against b, those run both) and ``families``."""
    pairs = {f"{a}_vs_{b}": pair(data, a, b) for a, b in PAIRS}
    return Comparisons({k: v for k, v in pairs.items() if v is not None}, families(data))


def markdown(comp: Comparisons) -> list[str]:
    """Report lines for the comparisons."""
    lines = [
        "## Shield against shield (paired over scenarios)",
        "",
        "Collided scenarios of each, those where only one of the two collided, exact McNemar p; "
        "mean CS, MAJ and distance of each with the Wilcoxon signed-rank p.",
        "",
        "| a vs b | n | collided a / b | only a / only b | p | CS a / b (p) | MAJ a / b (p) | "
        "distance [m] a / b (p) |",
        "|---|---:|---|---|---|---|---|---|",
    ]
    for name, r in comp.pairs.items():
        cells = [f"{m.a:.2f} / {m.b:.2f} ({format_p(m.wilcoxon_p)})" for m in r.means.values()]
        head = f"| {name.replace('_vs_', ' vs ')} | {r.n} | {r.collided_a} / {r.collided_b} | "
        head += f"{r.only_a} / {r.only_b} | {format_p(r.mcnemar_p)} | "
        lines.append(head + " | ".join(cells) + " |")
    lines += [
        "",
        "## Collided scenarios by family",
        "",
        "Each cell: collided / scenarios; against the baseline on the same scenarios: fixed "
        "(only the baseline collided), new (only the condition), exact McNemar p.",
        "",
    ]
    conds = sorted({c for f in comp.families.values() for c in f}, key=lambda c: (c != "baseline", c))
    lines += ["| family | " + " | ".join(conds) + " |", "|---|" + "---|" * len(conds)]
    for fam, by in comp.families.items():
        cells = []
        for c in conds:
            e = by.get(c)
            if e is None:
                cells.append("n/a")
            elif c == "baseline":
                cells.append(f"{e.collided} / {e.n}")
            else:
                a = e.against or AgainstBaseline(0, math.nan, new=0, fixed=0)
                cells.append(f"{e.collided} / {e.n} (fixed {a.fixed}, new {a.new}, p {format_p(a.p)})")
        lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines
