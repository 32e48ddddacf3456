"""``cri-shield report RUN_DIR``: the paper's table, paired tests and plots from the episode rows.

Everything here is derived from ``RUN_DIR/episodes.csv`` (and the traces for the case study):
the table per condition on the full suite (ALL) and on the failure-prone subset (FP: the
scenarios where the unshielded baseline collided), relative changes against the baseline,
paired tests over scenarios (exact McNemar for collision or not, Wilcoxon signed-rank for the
continuous metrics) with bootstrap 95 % confidence intervals of the mean paired difference,
and figures (per family, per visibility, and the case study: speed and CRI over time).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from agents.fsutil import atomic_write_text
from agents.report import compare, seeds
from agents.report.data import Aggregate, Breakdown, JSONObject, Row, Runs
from agents.report.figures import draw, panels, scopes
from agents.report.stats import bootstrap_ci, format_p, mcnemar_exact_p, relative_change, wilcoxon_p
from agents.study.conditions import CONDITIONS
from agents.study.metrics import LABELS
from agents.study.rows import read_rows

METRICS = ("cpr", "cpk", "cs", "sp", "rt", "maj", "saj", "mj")
EXTRA = ("distance_m", "mean_speed", "intervention_rate", "safety_intervention_rate")
CONTINUOUS = ("cpk", "cs", "sp", "maj", "saj", "mj", "distance_m")
_NUMBERS = (
    *METRICS,
    *EXTRA,
    "collision",
    "completion",
    "cri_mean",
    "cri_max",
    "mode_share_conservative",
    "steps",
)
#: The two scenario sets of the tables: the full suite, and the failure-prone subset.
Subset = Literal["ALL", "FP"]


def load(run_dir: str | Path) -> Runs:
    """Rows with status ok, as ``{condition: {scenario_id: row}}``.

    A row here is the report's own form of an :class:`~agents.study.rows.EpisodeRow`: its cells
    by column name, the numbers the report reads as floats (NaN where missing), so that tables,
    tests and figures loop over metric names.
    """
    out: Runs = defaultdict(dict)
    for r in read_rows(run_dir):
        if not r.ok:
            continue
        row: Row = r.cells()
        row.update((k, r.value(k)) for k in _NUMBERS)
        out[r.condition][r.scenario_id] = row
    return out


def aggregate(rows: list[Row]) -> Aggregate:
    """Table values of a set of rows: means, and CpK pooled (collisions / km over all rows)."""
    if not rows:
        return {k: math.nan for k in (*METRICS, *EXTRA, "n")}
    agg = {k: float(np.nanmean([r[k] for r in rows])) for k in METRICS}
    for k in EXTRA:  # rows made before a column existed have none: the key is left out
        values = [r[k] for r in rows if not math.isnan(r[k])]
        if values:
            agg[k] = float(np.mean(values))
    km = sum(r["distance_m"] for r in rows) / 1000.0
    agg["cpk"] = sum(r["cpr"] for r in rows) / km if km > 0 else math.nan
    agg["n"] = len(rows)
    return agg


@dataclass(frozen=True)
class McNemar:
    """Exact McNemar test of collided or not, and the discordant scenarios."""

    p: float
    #: Only the condition collided.
    only_condition: int
    #: Only the baseline collided.
    only_baseline: int

    def to_json(self) -> JSONObject:
        """``{"p", "only_condition", "only_baseline"}``."""
        return {"p": self.p, "only_condition": self.only_condition, "only_baseline": self.only_baseline}


@dataclass(frozen=True)
class MetricTest:
    """One metric, condition against baseline: p, mean paired difference and its bootstrap CI."""

    p: float
    diff: float
    ci: tuple[float, float]

    def to_json(self) -> JSONObject:
        """``{"p", "diff", "ci": [lo, hi]}``."""
        return {"p": self.p, "diff": self.diff, "ci": list(self.ci)}


@dataclass(frozen=True)
class PairedTest:
    """A condition against the baseline over ``n`` common scenarios (none but ``n`` if 0)."""

    n: int
    collision: McNemar | None = None
    #: Per metric: CpR (p of McNemar), then :data:`CONTINUOUS` (Wilcoxon signed-rank p).
    metrics: dict[str, MetricTest] = field(default_factory=dict)
    #: Relative change [%] of the condition's table value against the baseline's, per metric.
    rel: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> JSONObject:
        """``{"n"}``, then ``collision``, each metric's test and ``rel``."""
        out: JSONObject = {"n": self.n}
        if self.collision is not None:
            out["collision"] = self.collision.to_json()
            out.update((k, t.to_json()) for k, t in self.metrics.items())
            out["rel"] = dict(self.rel)
        return out


def paired(base: dict[str, Row], cond: dict[str, Row], ids: list[str]) -> PairedTest:
    """Paired comparison of a condition with the baseline over common scenario ids."""
    ids = [i for i in ids if i in base and i in cond]
    if not ids:
        return PairedTest(0)
    b = [base[i] for i in ids]
    c = [cond[i] for i in ids]
    p, n01, n10 = mcnemar_exact_p([r["collision"] > 0 for r in b], [r["collision"] > 0 for r in c])
    tests = {}
    for k in ("cpr", *CONTINUOUS):
        x = np.array([r[k] for r in c])
        y = np.array([r[k] for r in b])
        ci = bootstrap_ci(x - y)
        tests[k] = MetricTest(wilcoxon_p(x, y) if k != "cpr" else p, float(np.mean(x - y)), ci)
    ab, ac = aggregate(b), aggregate(c)
    rel = {k: relative_change(ac[k], ab[k]) for k in (*METRICS, "distance_m")}
    return PairedTest(len(ids), McNemar(p, n01, n10), tests, rel)


@dataclass(frozen=True)
class ConditionSummary:
    """One condition's table values on ALL and FP, the baseline's on the same scenarios, tests."""

    all: Aggregate
    fp: Aggregate
    baseline_all: Aggregate
    baseline_fp: Aggregate
    #: None for the baseline itself.
    paired_all: PairedTest | None
    paired_fp: PairedTest | None
    #: The families its rows cover.
    families: list[str]

    def table(self, subset: Subset) -> Aggregate:
        """The condition's table values on ``subset``."""
        return self.all if subset == "ALL" else self.fp

    def paired(self, subset: Subset) -> PairedTest | None:
        """The paired test against the baseline on ``subset`` (None for the baseline)."""
        return self.paired_all if subset == "ALL" else self.paired_fp

    def to_json(self) -> JSONObject:
        """The condition's entry in ``summary.json``."""
        return {
            "ALL": dict(self.all),
            "FP": dict(self.fp),
            "baseline_ALL": dict(self.baseline_all),
            "baseline_FP": dict(self.baseline_fp),
            "paired_ALL": None if self.paired_all is None else self.paired_all.to_json(),
            "paired_FP": None if self.paired_fp is None else self.paired_fp.to_json(),
            "families": list(self.families),
        }


@dataclass(frozen=True)
class VisibilityScope:
    """Per-visibility values of the conditions run on ``families`` (like with like)."""

    title: str
    families: tuple[str, ...]
    conditions: Breakdown

    def to_json(self) -> JSONObject:
        """``{"title", "families", "conditions"}``."""
        return {"title": self.title, "families": list(self.families), "conditions": self.conditions}


@dataclass(frozen=True)
class Summary:
    """All numbers of the report; :meth:`to_json` is ``summary.json``."""

    #: Scenarios of the baseline (ALL) and those where it collided (FP).
    n_all: int
    n_fp: int
    conditions: dict[str, ConditionSummary]
    per_family: Breakdown
    per_visibility: Breakdown
    per_visibility_scopes: list[VisibilityScope]
    comparisons: compare.Comparisons
    seeds: list[seeds.SeedGroup]

    def to_json(self) -> JSONObject:
        """``summary.json``'s document, its keys in their order."""
        return {
            "n_all": self.n_all,
            "n_fp": self.n_fp,
            "conditions": {c: s.to_json() for c, s in self.conditions.items()},
            "per_family": self.per_family,
            "per_visibility": self.per_visibility,
            "per_visibility_scopes": [s.to_json() for s in self.per_visibility_scopes],
            "comparisons": self.comparisons.to_json(),
            "seeds": [g.to_json() for g in self.seeds],
        }


def _fmt(v: float | None, nd: int = 2) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def _run_folder(run_dir: str | Path) -> Path:
    run = Path(run_dir)
    if not run.is_dir():
        raise FileNotFoundError(f"{run_dir}: no such directory")
    return run


def _condition(data: Runs, c: str, all_ids: list[str], fp_ids: list[str]) -> ConditionSummary:
    base, rows = data["baseline"], data[c]
    ids_all = [i for i in all_ids if i in rows]
    ids_fp = [i for i in fp_ids if i in rows]
    return ConditionSummary(
        all=aggregate([rows[i] for i in ids_all]),
        fp=aggregate([rows[i] for i in ids_fp]),
        baseline_all=aggregate([base[i] for i in ids_all]),
        baseline_fp=aggregate([base[i] for i in ids_fp]),
        paired_all=paired(base, rows, ids_all) if c != "baseline" else None,
        paired_fp=paired(base, rows, ids_fp) if c != "baseline" else None,
        families=sorted({rows[i]["family"] for i in ids_all}),
    )


def build(run_dir: str | Path) -> Summary:
    """All numbers of the report (also written as summary.json).

    Raises:
        FileNotFoundError: ``run_dir`` is not a directory.
        ValueError: It holds no baseline rows.
    """
    data = load(_run_folder(run_dir))
    if "baseline" not in data:
        raise ValueError(f"{run_dir}: no baseline rows; run `cri-shield evaluate` first")
    base = data["baseline"]
    all_ids = sorted(base)
    fp_ids = sorted(i for i, r in base.items() if r["collision"] > 0)
    return Summary(
        n_all=len(all_ids),
        n_fp=len(fp_ids),
        conditions={c: _condition(data, c, all_ids, fp_ids) for c in CONDITIONS if c in data},
        per_family=_breakdown(data, "family"),
        per_visibility=_breakdown(data, "visibility"),
        per_visibility_scopes=_visibility_scopes(data),
        comparisons=compare.build(data),
        seeds=seeds.build(data, CONDITIONS),
    )


def _visibility_scopes(data: Runs) -> list[VisibilityScope]:
    """Like with like: conditions run on some families only, beside the baseline on those families."""
    return [
        VisibilityScope(
            title, tuple(fams), _breakdown({c: _restrict(data[c], fams) for c in cs}, "visibility")
        )
        for title, fams, cs in scopes(data, CONDITIONS)
    ]


def _restrict(rows: dict[str, Row], families: Iterable[str]) -> dict[str, Row]:
    return {i: r for i, r in rows.items() if r["family"] in families}


def _breakdown(data: Runs, key: str) -> Breakdown:
    out: Breakdown = {}
    for c, rows in data.items():
        groups: dict[str, list[Row]] = defaultdict(list)
        for r in rows.values():
            groups[r[key]].append(r)
        out[c] = {g: aggregate(v) for g, v in sorted(groups.items())}
    return out


def _paper_table(summary: Summary) -> list[str]:
    """The paper's table: every condition on FP, then on ALL."""
    lines = [
        "## The paper's table",
        "",
        "| condition | n | " + " | ".join(LABELS[k] for k in (*METRICS, *EXTRA)) + " |",
        "|---|---:|" + "---:|" * (len(METRICS) + len(EXTRA)),
    ]
    subsets: tuple[Subset, ...] = ("FP", "ALL")
    for subset in subsets:
        for c, s in summary.conditions.items():
            a = s.table(subset)
            if not a["n"]:
                continue
            vals = [
                _fmt(
                    a.get(k, math.nan),
                    3 if k in ("cpr", "sp", "rt", "intervention_rate", "safety_intervention_rate") else 2,
                )
                for k in (*METRICS, *EXTRA)
            ]
            lines.append(f"| {c}_{subset} | {a['n']} | " + " | ".join(vals) + " |")
    return lines


def _paired_table(summary: Summary) -> list[str]:
    """Each condition against the baseline: relative change, p and CI per metric."""
    lines = [
        "## Against the baseline (paired over scenarios)",
        "",
        "Relative change of the condition's value against the baseline's on the same "
        "scenarios; p: exact McNemar (collision or not) for CpR, Wilcoxon signed-rank "
        "otherwise; [CI]: bootstrap 95 % interval of the mean paired difference.",
        "",
    ]
    keys = ("cpr", "cpk", "cs", "sp", "maj", "saj", "mj", "distance_m")
    lines += [
        "| condition | subset | n | " + " | ".join(LABELS[k] for k in keys) + " |",
        "|---|---|---:|" + "---|" * len(keys),
    ]
    subsets: tuple[Subset, ...] = ("ALL", "FP")
    for c, s in summary.conditions.items():
        for subset in subsets:
            pr = s.paired(subset)
            if pr is None or not pr.n:
                continue
            cells = []
            for k in keys:
                rel = pr.rel.get(k, math.nan)
                d = pr.metrics[k]
                cells.append(f"{_fmt(rel, 1)}% (p {format_p(d.p)}) [{_fmt(d.ci[0])}, {_fmt(d.ci[1])}]")
            lines.append(f"| {c} | {subset} | {pr.n} | " + " | ".join(cells) + " |")
    return lines


def _cpr_tables(summary: Summary) -> list[str]:
    """CpR by family, and by visibility per scope (like with like)."""
    lines = [
        "## Collisions per route by family and by visibility",
        "",
        "Each cell: CpR (episodes). By visibility, conditions run on some families only are "
        "listed over those families, beside the baseline on the same scenarios.",
        "",
    ]
    tables = [("By family", summary.per_family)]
    tables += [(f"By visibility, {s.title}", s.conditions) for s in summary.per_visibility_scopes]
    for title, by_cond in tables:
        groups = sorted({g for c in by_cond.values() for g in c})
        lines += [
            f"{title}:",
            "",
            "| condition | " + " | ".join(groups) + " |",
            "|---|" + "---:|" * len(groups),
        ]
        for c, by in by_cond.items():
            cells = [f"{_fmt(by[g]['cpr'], 3)} ({by[g]['n']})" if g in by else "n/a" for g in groups]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def markdown(summary: Summary, command: str | None = None) -> str:
    """The report as Markdown."""
    lines = ["# CRI shield study", ""]
    if command:
        lines += [f"Produced by `{command}`.", ""]
    lines += [
        f"Scenarios: {summary.n_all} (ALL); failure-prone (FP, the baseline collided): "
        f"{summary.n_fp}. Conditions restricted to some families are compared with the "
        "baseline on those families only (column `n`).",
        "",
    ]
    lines += _paper_table(summary) + [""] + _paired_table(summary) + [""] + _cpr_tables(summary)
    lines += compare.markdown(summary.comparisons)
    lines += seeds.markdown(summary.seeds)
    lines += [
        "## Figures",
        "",
        "![per family](figures/per_family.png)",
        "![per visibility](figures/per_visibility.png)",
        "![case study](figures/case_study.png)",
        "",
    ]
    return "\n".join(lines)


def plots(data: Runs, run_dir: Path) -> list[Path]:
    """Per-family and per-visibility bars of CpR and CS (see :mod:`agents.report.figures`)."""
    figs = run_dir / "figures"
    return [draw(panels(data, key, CONDITIONS), figs / f"per_{key}.png") for key in ("family", "visibility")]


def case_study(run_dir: Path, shielded: str = "cri_paper") -> Path | None:
    """Speed and CRI over time for one FP scenario where the shielded run avoided the collision.

    Prefers an intersection scenario (the paper's case study), then any family. The moment of
    the hazard is the baseline's collision (the end of its trace).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traces: dict[tuple[str, str], dict] = {}
    for f in sorted((run_dir / "traces").glob("*.jsonl")):
        for line in f.read_text().splitlines():
            if line.strip():
                t = json.loads(line)
                traces[(t["condition"], t["scenario_id"])] = t
    cands = [
        sid
        for (c, sid), t in traces.items()
        if c == "baseline"
        and t["collision"]
        and (shielded, sid) in traces
        and not traces[(shielded, sid)]["collision"]
    ]
    if not cands:
        return None
    cands.sort(key=lambda s: (not s.startswith("intersection"), s))
    sid = cands[0]
    b, s = traces[("baseline", sid)], traces[(shielded, sid)]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for t, label, style in ((b, "baseline (unshielded)", "-"), (s, f"{shielded} (shielded)", "-")):
        ts = np.arange(len(t["speeds"])) * t["dt"]
        ax1.plot(ts, t["speeds"], style, label=label)
        tc = np.arange(len(t["cri"])) * t["policy_dt"]
        ax2.step(tc, t["cri"], where="post", label=label)
    hazard = (len(b["speeds"]) - 1) * b["dt"]
    for ax in (ax1, ax2):
        ax.axvline(hazard, color="red", ls="--", lw=1)
    ax1.text(hazard, ax1.get_ylim()[1] * 0.95, " baseline collision", color="red", fontsize=8, va="top")
    ax1.set_ylabel("ego speed [m/s]")
    ax2.set_ylabel("CRI_final")
    ax2.set_xlabel("time [s]")
    ax1.legend(fontsize=8)
    ax1.set_title(f"case study: {sid}")
    fig.tight_layout()
    path = run_dir / "figures" / "case_study.png"
    path.parent.mkdir(exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(run_dir: str | Path) -> Path:
    """Write RUN_DIR/report.md, RUN_DIR/summary.json and the figures; returns the report path."""
    run = _run_folder(run_dir)
    summary = build(run)
    command = None
    if (run / "run.json").exists():
        command = json.loads((run / "run.json").read_text()).get("command")
    plots(load(run), run)
    cs = case_study(run)
    text = markdown(summary, command)
    if cs is None:
        text = text.replace(
            "![case study](figures/case_study.png)",
            "(no case study: no FP scenario with a trace where the shield avoided the collision)",
        )
    atomic_write_text(run / "summary.json", json.dumps(summary.to_json(), indent=1, default=float) + "\n")
    return atomic_write_text(run / "report.md", text)


def short_table(summary: Summary) -> str:
    """The paper's table for the terminal."""
    head = f"{'condition':<20}{'n':>5}" + "".join(f"{LABELS[k]:>9}" for k in METRICS)
    lines = [head]
    subsets: tuple[Subset, ...] = ("FP", "ALL")
    for subset in subsets:
        for c, s in summary.conditions.items():
            a = s.table(subset)
            if a["n"]:
                lines.append(f"{c + '_' + subset:<20}{a['n']:>5}" + "".join(f"{a[k]:>9.3f}" for k in METRICS))
    return "\n".join(lines)
