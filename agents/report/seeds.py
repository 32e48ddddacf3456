"""A trained variant over its training seeds: each seed's values, their mean and spread.

One trained policy is one draw: PPO's outcome depends on its seed. A condition that is a
*replicate* of another (``Condition.replicate_of``: the same config trained with another seed,
``cri-shield train CONFIG --seeds ...``) is reported with it as one group: each seed's CpR, CS
and MAJ on the group's scenarios, the mean over seeds and the sample standard deviation
(``ddof=1``) as the spread, beside the unshielded baseline on the same scenarios.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.study.metrics import LABELS, OBJECTIVE_KEYS

KEYS = OBJECTIVE_KEYS  # CpR, CS, MAJ


def groups(conditions: dict[str, Any], present: set[str]) -> dict[str, list[str]]:
    """``{original: [original, replicate, ...]}`` for the originals with a replicate in the run."""
    out: dict[str, list[str]] = {}
    for name, cond in conditions.items():
        root = getattr(cond, "replicate_of", None)
        if root and name in present and root in present:
            out.setdefault(root, [root]).append(name)
    return out


def build(data: dict[str, dict[str, dict]], conditions: dict[str, Any]) -> list[dict[str, Any]]:
    """One entry per group: members (seed, n, values), mean, sd, and the baseline's values."""
    from agents.report.build import aggregate

    out = []
    for root, members in groups(conditions, set(data)).items():
        ids = sorted(set.intersection(*(set(data[m]) for m in members)))
        rows = []
        for m in members:
            agg = aggregate([data[m][i] for i in ids])
            rows.append(
                {"condition": m, "seed": getattr(conditions[m], "train_seed", 0), **{k: agg[k] for k in KEYS}}
            )
        vals = {k: np.array([r[k] for r in rows], dtype=float) for k in KEYS}
        base = aggregate([data["baseline"][i] for i in ids if i in data.get("baseline", {})])
        out.append(
            {
                "group": root,
                "n": len(ids),
                "members": rows,
                "mean": {k: float(v.mean()) for k, v in vals.items()},
                "sd": {k: float(v.std(ddof=1)) if len(v) > 1 else math.nan for k, v in vals.items()},
                "baseline": {k: base[k] for k in KEYS},
            }
        )
    return out


def _cells(values) -> str:
    return " | ".join(values) + " |"


def markdown(entries: list[dict[str, Any]]) -> list[str]:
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
            f"{e['group']} ({len(e['members'])} seeds, {e['n']} scenarios each):",
            "",
            "| condition | seed | " + " | ".join(LABELS[k] for k in KEYS) + " |",
            "|---|---:|" + "---:|" * len(KEYS),
        ]
        for r in e["members"]:
            lines.append(f"| {r['condition']} | {r['seed']} | " + _cells(f"{r[k]:.3f}" for k in KEYS))
        lines.append("| mean ± sd | | " + _cells(f"{e['mean'][k]:.3f} ± {e['sd'][k]:.3f}" for k in KEYS))
        lines.append("| baseline | | " + _cells(f"{e['baseline'][k]:.3f}" for k in KEYS))
        lines.append("")
    return lines
