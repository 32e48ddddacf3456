"""Bar figures of the report: like with like, n and a bootstrap CI on every bar, 0 told from n/a.

A bar is the mean of a metric over the episodes of one condition in one group (a family or a
visibility level), with the percentile bootstrap 95 % confidence interval of that mean
(:func:`agents.report.stats.bootstrap_ci`) as its error bar and its number of episodes ``n`` written
on it. A bar whose mean is exactly 0 is drawn as a marker on the axis with ``0``; a condition
with no episode in a group gets ``n/a`` (no bar), so the two never look alike.

Like with like: conditions are grouped by the families their rows cover (their *scope*).
Conditions run on every family share one panel; conditions run on some families only (the
trained variants: highway) get a panel of their own over those families, next to the baseline
*on the same families*. In the per-family figure every group is one family, so all conditions
in a group already cover the same scenarios and share one panel.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from agents.report.data import Runs
from agents.report.stats import bootstrap_ci

if TYPE_CHECKING:
    from matplotlib.axes import Axes

METRIC_LABELS = {"cpr": "collisions per route", "cs": "composed score"}


@dataclass(frozen=True)
class Bar:
    """One bar: mean, bootstrap 95 % CI of the mean, and the number of episodes."""

    value: float
    lo: float
    hi: float
    n: int

    @classmethod
    def of(cls, values: Iterable[float]) -> Bar:
        """The bar of a set of per-episode values (no values: an n/a bar)."""
        v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
        if v.size == 0:
            return cls(math.nan, math.nan, math.nan, 0)
        lo, hi = bootstrap_ci(v)
        return cls(float(v.mean()), lo, hi, int(v.size))

    @property
    def label(self) -> str:
        """``n/a`` (no episode), ``0`` and n (mean exactly 0), or n."""
        if self.n == 0:
            return "n/a"
        return f"0, n={self.n}" if self.value == 0 else f"n={self.n}"


@dataclass(frozen=True)
class Panel:
    """One row of a figure: conditions of one scope, by group, for each metric.

    Attributes:
        title: What the panel covers (its scope).
        families: The families its rows are restricted to.
        conditions: Its conditions, in bar order.
        groups: Its groups (families or visibility levels), in x order.
        bars: metric -> condition -> group -> :class:`Bar`.
    """

    title: str
    families: tuple[str, ...]
    conditions: tuple[str, ...]
    groups: tuple[str, ...]
    bars: dict[str, dict[str, dict[str, Bar]]]


def scopes(data: Runs, order: Iterable[str]) -> list[tuple[str, tuple[str, ...], list[str]]]:
    """Conditions grouped by the families their rows cover: (title, families, conditions).

    The first scope is the baseline's (all families of the run); every other scope also gets
    the baseline, restricted to its families.
    """
    conds = [c for c in order if c in data] + [c for c in data if c not in order]
    fams = {c: tuple(sorted({r["family"] for r in data[c].values()})) for c in conds}
    full = fams.get("baseline") or max(fams.values(), key=len)
    by_scope: dict[tuple[str, ...], list[str]] = {}
    for c in conds:
        by_scope.setdefault(fams[c], []).append(c)
    out = [("all families", full, by_scope.pop(full, []))]
    for fs, cs in by_scope.items():
        base = ["baseline"] if "baseline" in data and "baseline" not in cs else []
        out.append((f"{', '.join(fs)} only (conditions run on {', '.join(fs)})", fs, base + cs))
    return out


def panels(
    data: Runs, key: str, order: Iterable[str], metrics: tuple[str, ...] = ("cpr", "cs")
) -> list[Panel]:
    """The panels of the per-``key`` figure (``key``: ``"family"`` or ``"visibility"``)."""
    order = list(order)
    if key == "family":  # each group is one family: every condition in it covers the same scenarios
        conds = [c for c in order if c in data] + [c for c in data if c not in order]
        fams = tuple(sorted({r["family"] for rows in data.values() for r in rows.values()}))
        parts = [("by family", fams, conds)]
    else:
        parts = scopes(data, order)
    out = []
    for title, fams, conds in parts:
        rows = {c: [r for r in data[c].values() if r["family"] in fams] for c in conds}
        groups = tuple(sorted({r[key] for rs in rows.values() for r in rs}))
        bars = {
            m: {c: {g: Bar.of(r[m] for r in rows[c] if r[key] == g) for g in groups} for c in conds}
            for m in metrics
        }
        out.append(Panel(title, fams, tuple(conds), groups, bars))
    return out


def _colour(j: int, n: int) -> tuple[float, float, float, float]:
    """A colour of its own for each of ``n`` conditions (tab10 up to 10, tab20 beyond)."""
    import matplotlib

    return matplotlib.colormaps["tab10" if n <= 10 else "tab20"](j % 20)


def _draw_metric(ax: Axes, p: Panel, metric: str) -> None:
    w = 0.8 / max(len(p.conditions), 1)
    x = np.arange(len(p.groups))
    top = max([b.hi for bs in p.bars[metric].values() for b in bs.values() if b.n] + [1e-9])
    for j, c in enumerate(p.conditions):
        bs = [p.bars[metric][c][g] for g in p.groups]
        xs = x + j * w
        vals = np.array([b.value for b in bs])
        err = np.array([[b.value - b.lo for b in bs], [b.hi - b.value for b in bs]])
        drawn = ax.bar(
            xs,
            np.nan_to_num(vals),
            w,
            label=c,
            yerr=np.nan_to_num(err),
            capsize=2,
            error_kw={"lw": 0.8},
            color=_colour(j, len(p.conditions)),
        )
        colour = drawn.patches[0].get_facecolor() if drawn.patches else None
        for xi, b in zip(xs, bs):
            if b.n and b.value == 0:  # a zero-height bar: a marker on the axis
                ax.plot([xi - w / 2, xi + w / 2], [0, 0], color=colour, lw=3, solid_capstyle="butt")
            y = (b.hi if b.n else 0.0) + 0.02 * top
            ax.text(
                xi,
                y,
                b.label,
                ha="center",
                va="bottom",
                rotation=90,
                fontsize=5.5,
                color="0.45" if b.n == 0 else "black",
            )
    ax.set_xticks(x + 0.4 - w / 2, p.groups, rotation=20)
    ax.set_ylim(0, top * 1.35)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.set_title(p.title, fontsize=9)


def draw(ps: list[Panel], path: Path, metrics: tuple[str, ...] = ("cpr", "cs")) -> Path:
    """Draw the panels (one row each, one column per metric) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(ps), len(metrics), figsize=(13, 3.8 * len(ps)), squeeze=False)
    for row, p in zip(axes, ps):
        for ax, m in zip(row, metrics):
            _draw_metric(ax, p, m)
        row[0].legend(fontsize=7, ncol=2)
    fig.text(
        0.01,
        0.002,
        "bars: mean over episodes; error bars: bootstrap 95 % CI of the mean; "
        "n: episodes; '0': the mean is 0; 'n/a': no episode",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
