"""A trained variant over its training seeds: each seed's values, their mean and spread.

One trained policy is one draw: PPO's outcome depends on its seed. A condition that is a
*replicate* of another (``Condition.replicate_of``: the same config trained with another seed,
``cri-shield train CONFIG --seeds ...``) is reported with it as one group: each seed's CpR, CS
and MAJ on the group's scenarios, the mean over seeds and the sample standard deviation
(``ddof=1``) as the spread, beside the unshielded baseline on the same scenarios.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from agents.report.data import JSONObject, Runs
from agents.study.conditions import Condition
from agents.study.metrics import LABELS, OBJECTIVE_KEYS

KEYS = OBJECTIVE_KEYS  # CpR, CS, MAJ


@dataclass(frozen=True)
class SeedMember:
    """One seed of a group: its condition, training seed and values (by :data:`KEYS`)."""

    condition: str
    seed: int
    values: dict[str, float]

    def to_json(self) -> JSONObject:
        """``{"condition", "seed", "cpr", "cs", "maj"}``."""
        return {"condition": self.condition, "seed": self.seed, **self.values}


@dataclass(frozen=True)
class SeedGroup:
    """A trained variant over its seeds on the group's common scenarios.

    ``mean``, ``sd`` (sample, ``ddof=1``; NaN for one seed) and ``baseline`` (the unshielded
    baseline on the same scenarios) by :data:`KEYS`.
    """

    group: str
    n: int
    members: tuple[SeedMember, ...]
    mean: dict[str, float]
    sd: dict[str, float]
    baseline: dict[str, float]

    def to_json(self) -> JSONObject:
        """The group's entry in ``summary.json``."""
        return {
            "group": self.group,
            "n": self.n,
            "members": [m.to_json() for m in self.members],
            "mean": dict(self.mean),
            "sd": dict(self.sd),
            "baseline": dict(self.baseline),
        }


def groups(conditions: Mapping[str, Condition], present: set[str]) -> dict[str, list[str]]:
    """``{original: [original, replicate, ...]}`` for the originals with a replicate in the run."""
    out: dict[str, list[str]] = {}
    for name, cond in conditions.items():
        root = cond.replicate_of
        if root and name in present and root in present:
            out.setdefault(root, [root]).append(name)
    return out


def build(data: Runs, conditions: Mapping[str, Condition]) -> list[SeedGroup]:
    """One entry per group: members (seed, values), mean, sd, and the baseline's values."""
    from agents.report.build import aggregate

    out = []
    for root, names in groups(conditions, set(data)).items():
        ids = sorted(set.intersection(*(set(data[m]) for m in names)))
        members = []
        for m in names:
            agg = aggregate([data[m][i] for i in ids])
            members.append(SeedMember(m, conditions[m].train_seed, {k: agg[k] for k in KEYS}))
        vals = {k: np.array([r.values[k] for r in members], dtype=float) for k in KEYS}
        base = aggregate([data["baseline"][i] for i in ids if i in data.get("baseline", {})])
        out.append(
            SeedGroup(
                group=root,
                n=len(ids),
                members=tuple(members),
                mean={k: float(v.mean()) for k, v in vals.items()},
                sd={k: float(v.std(ddof=1)) if len(v) > 1 else math.nan for k, v in vals.items()},
                baseline={k: base[k] for k in KEYS},
            )
        )
    return out


def _cells(values: Iterable[str]) -> str:
    return " | ".join(values) + " |"


def markdown(entries: list[SeedGroup]) -> list[str]:
    """The report's section (empty without replicates)."""
    if not entries:
        return []
    lines = [
        "## Trained variants over training seeds",
        "",
        "Each seed's values on the same scenarios; mean and sample standard deviation over "
        "the seeds (the spread of the variant, not of the scenarios).",
        "",
    ]
    for e in entries:
        lines += [
            f"{e.group} ({len(e.members)} seeds, {e.n} scenarios each):",
            "",
            "| condition | seed | " + " | ".join(LABELS[k] for k in KEYS) + " |",
            "|---|---:|" + "---:|" * len(KEYS),
        ]
        for r in e.members:
            lines.append(f"| {r.condition} | {r.seed} | " + _cells(f"{r.values[k]:.3f}" for k in KEYS))
        lines.append("| mean ± sd | | " + _cells(f"{e.mean[k]:.3f} ± {e.sd[k]:.3f}" for k in KEYS))
        lines.append("| baseline | | " + _cells(f"{e.baseline[k]:.3f}" for k in KEYS))
        lines.append("")
    return lines
