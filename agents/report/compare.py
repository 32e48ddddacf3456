"""Shield against shield: paired comparisons of conditions with each other, and per family.

The report's main tables compare each condition with the baseline. The questions of the
control-rate shield need more: does the CRI shield avoid more collisions than the rule shield
and than the kinematic floor alone (the same scenarios, exact McNemar on collided or not), and
how does each family fare. Everything here is derived from the episode rows.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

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


def _collided(rows: dict[str, dict], ids: list[str]) -> list[bool]:
    return [rows[i]["collision"] > 0 for i in ids]


def pair(data: dict[str, dict[str, dict]], a: str, b: str) -> dict[str, Any] | None:
    """Paired comparison of condition ``a`` with ``b`` over their common scenarios."""
    if a not in data or b not in data:
        return None
    ids = sorted(set(data[a]) & set(data[b]))
    if not ids:
        return None
    ca, cb = _collided(data[a], ids), _collided(data[b], ids)
    p, only_b, only_a = mcnemar_exact_p(ca, cb)  # (p, only second collided, only first collided)
    out: dict[str, Any] = {
        "n": len(ids),
        "collided_a": int(sum(ca)),
        "collided_b": int(sum(cb)),
        "only_a": only_a,
        "only_b": only_b,
        "mcnemar_p": p,
    }
    for k in ("cs", "maj", "distance_m"):
        x = np.array([data[a][i][k] for i in ids], dtype=float)
        y = np.array([data[b][i][k] for i in ids], dtype=float)
        out[k] = {"a": float(np.nanmean(x)), "b": float(np.nanmean(y)), "wilcoxon_p": wilcoxon_p(x, y)}
    return out


def families(data: dict[str, dict[str, dict]]) -> dict[str, dict[str, Any]]:
    """Per family and condition: collided scenarios, and exact McNemar against the baseline."""
    base = data.get("baseline", {})
    fams = sorted({r["family"] for rows in data.values() for r in rows.values()})
    out: dict[str, dict[str, Any]] = {}
    for f in fams:
        out[f] = {}
        for c, rows in data.items():
            ids = sorted(i for i, r in rows.items() if r["family"] == f)
            if not ids:
                continue
            entry: dict[str, Any] = {"n": len(ids), "collided": int(sum(_collided(rows, ids)))}
            common = [i for i in ids if i in base]
            if c != "baseline" and common:
                p, n01, n10 = mcnemar_exact_p(_collided(base, common), _collided(rows, common))
                entry.update(baseline_collided=int(sum(_collided(base, common))), p=p, new=n01, fixed=n10)
            out[f][c] = entry
    return out


def build(data: dict[str, dict[str, dict]]) -> dict[str, Any]:
    """The comparisons: ``pairs`` (a against b) and ``families``."""
    pairs = {f"{a}_vs_{b}": pair(data, a, b) for a, b in PAIRS}
    return {"pairs": {k: v for k, v in pairs.items() if v}, "families": families(data)}


def markdown(comp: dict[str, Any]) -> list[str]:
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
    for name, r in comp["pairs"].items():
        cells = [
            f"{r[k]['a']:.2f} / {r[k]['b']:.2f} ({format_p(r[k]['wilcoxon_p'])})"
            for k in ("cs", "maj", "distance_m")
        ]
        head = f"| {name.replace('_vs_', ' vs ')} | {r['n']} | {r['collided_a']} / {r['collided_b']} | "
        head += f"{r['only_a']} / {r['only_b']} | {format_p(r['mcnemar_p'])} | "
        lines.append(head + " | ".join(cells) + " |")
    lines += [
        "",
        "## Collided scenarios by family",
        "",
        "Each cell: collided / scenarios; against the baseline on the same scenarios: fixed "
        "(only the baseline collided), new (only the condition), exact McNemar p.",
        "",
    ]
    conds = sorted({c for f in comp["families"].values() for c in f}, key=lambda c: (c != "baseline", c))
    lines += ["| family | " + " | ".join(conds) + " |", "|---|" + "---|" * len(conds)]
    for fam, by in comp["families"].items():
        cells = []
        for c in conds:
            e = by.get(c)
            if e is None:
                cells.append("n/a")
            elif c == "baseline":
                cells.append(f"{e['collided']} / {e['n']}")
            else:
                cells.append(
                    f"{e['collided']} / {e['n']} (fixed {e.get('fixed', 0)}, new {e.get('new', 0)}, "
                    f"p {format_p(e.get('p', math.nan))})"
                )
        lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines
