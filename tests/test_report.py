"""The report's figures on the committed study rows (results/full, read only): like with like,
n and bootstrap CIs on every bar, a 0-valued bar told apart from n/a."""

import csv
import json
import shutil

import pytest
from helpers import ROOT

from agents.report.build import ConditionSummary, PairedTest, Summary, build, load, write_report
from agents.report.figures import Bar, _draw_metric, panels
from agents.study.conditions import CONDITIONS
from envs.suite import FAMILIES, SEEDS_PER_CELL

RESULTS = ROOT / "results" / "full"


@pytest.fixture(scope="module")
def full():
    return load(RESULTS)


def _rate(condition, family, visibility):
    """CpR of one group straight from the CSV (collision is 0/1)."""
    rows = [
        r
        for r in csv.DictReader(open(RESULTS / "episodes.csv"))
        if (r["condition"], r["family"], r["visibility"]) == (condition, family, visibility)
    ]
    return sum(float(r["collision"]) for r in rows) / len(rows), len(rows)


def _family_rate(condition, family):
    rows = [
        r
        for r in csv.DictReader(open(RESULTS / "episodes.csv"))
        if (r["condition"], r["family"]) == (condition, family)
    ]
    return sum(float(r["collision"]) for r in rows) / len(rows), len(rows)


def test_per_visibility_keeps_like_with_like(full):
    all_fams, highway = panels(full, "visibility", CONDITIONS)
    assert all_fams.title == "all families" and highway.title.startswith("highway only")
    assert not [c for c in all_fams.conditions if c.startswith("trained_")]
    highway_only = tuple(c for c, d in CONDITIONS.items() if d.families == ("highway",))
    assert highway_only == (
        "trained_obs",
        "trained_reward",
        "trained_shield",
        "trained_reward_s1",
        "trained_reward_s2",
    )
    assert highway.conditions == ("baseline", *highway_only)
    assert highway.families == ("highway",)
    for p in (all_fams, highway):
        for m, by_cond in p.bars.items():
            for g in p.groups:  # every bar of a group counts the same episodes
                assert len({by_cond[c][g].n for c in p.conditions}) == 1, (p.title, m, g)
    # the committed full run: every family x its seeds at each visibility level (6 x 9 = 54)
    assert all_fams.bars["cpr"]["baseline"]["good"].n == len(FAMILIES) * SEEDS_PER_CELL == 54
    b = highway.bars["cpr"]["baseline"]["good"]
    assert (b.value, b.n) == pytest.approx(_rate("baseline", "highway", "good"))
    assert b.n == SEEDS_PER_CELL


def test_bars_have_bootstrap_cis_and_zero_is_not_na(full):
    (by_family,) = panels(full, "family", CONDITIONS)
    for by_cond in by_family.bars.values():
        for bars in by_cond.values():
            for b in bars.values():
                if b.n:
                    assert b.lo <= b.value <= b.hi
    varied = by_family.bars["cpr"]["baseline"]["highway"]  # 22 of 36 collided
    assert varied.lo < varied.value < varied.hi and varied.hi - varied.lo < 0.4
    assert (varied.value, varied.n) == pytest.approx(_family_rate("baseline", "highway"))
    zero = by_family.bars["cpr"]["cri_paper"]["highway"]  # no collision in 36 episodes
    assert _family_rate("cri_paper", "highway") == (0.0, 36)
    assert (zero.value, zero.lo, zero.hi, zero.n) == (0.0, 0.0, 0.0, 36) and zero.label == "0, n=36"
    na = by_family.bars["cpr"]["trained_obs"]["exit"]  # trained on highway only
    assert na.n == 0 and na.label == "n/a"
    assert Bar.of([]).label == "n/a" and Bar.of([1.0, 1.0]).label == "n=2"


def test_drawn_bars_carry_n_and_mark_zero(full):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (by_family,) = panels(full, "family", CONDITIONS)
    fig, ax = plt.subplots()
    _draw_metric(ax, by_family, "cpr")
    texts = [t.get_text() for t in ax.texts]
    n_bars = len(by_family.conditions) * len(by_family.groups)
    assert len(texts) == n_bars  # one label per bar
    others = len(by_family.groups) - 1
    trained = sum(d.families == ("highway",) for d in CONDITIONS.values())  # highway only: 5
    assert trained == 5 and texts.count("n/a") == trained * others  # the trained_* outside highway
    assert "0, n=36" in texts and "n=36" in texts
    zero_marks = [ln for ln in ax.lines if list(ln.get_ydata()) == [0, 0]]
    assert len(zero_marks) == sum(t.startswith("0,") for t in texts) > 0
    plt.close(fig)


def test_report_on_a_copy_of_the_committed_rows(tmp_path):
    run = tmp_path / "full"
    run.mkdir()
    for name in ("episodes.csv", "run.json"):
        shutil.copy(RESULTS / name, run / name)
    shutil.copytree(RESULTS / "traces", run / "traces")
    before = (RESULTS / "report.md").read_bytes()
    report = write_report(run).read_text()
    assert (RESULTS / "report.md").read_bytes() == before  # results/full is not written
    rate, n = _rate("baseline", "highway", "good")
    assert "By visibility, highway only" in report and f"{rate:.3f} ({n})" in report
    for name in ("per_family", "per_visibility", "case_study"):
        assert (run / "figures" / f"{name}.png").stat().st_size > 10_000
    # the typed summary writes the committed summary.json's values (the order of conditions in
    # the breakdowns follows the rows' files: this copy has episodes.csv without parts/)
    written, committed = (json.loads((f / "summary.json").read_text()) for f in (run, RESULTS))
    assert json.dumps(written, sort_keys=True) == json.dumps(committed, sort_keys=True)


def test_summary_types_and_their_json(full, tmp_path):
    summary = build(RESULTS)
    assert isinstance(summary, Summary) and summary.n_all == len(full["baseline"])
    base = summary.conditions["baseline"]
    assert isinstance(base, ConditionSummary) and base.paired_all is None and base.table("ALL") == base.all
    cri = summary.conditions["cri_paper"].paired("FP")
    assert isinstance(cri, PairedTest) and cri.n == summary.n_fp and cri.collision is not None
    assert list(cri.metrics) == ["cpr", "cpk", "cs", "sp", "maj", "saj", "mj", "distance_m"]
    j = summary.to_json()
    assert list(j) == [
        "n_all",
        "n_fp",
        "conditions",
        "per_family",
        "per_visibility",
        "per_visibility_scopes",
        "comparisons",
        "seeds",
    ]
    assert PairedTest(0).to_json() == {"n": 0}  # no common scenario: the count only
    assert [g.group for g in summary.seeds] == ["trained_reward"]
    assert [m.seed for m in summary.seeds[0].members] == [0, 1, 2]
    assert "cri_paper_vs_rule" in summary.comparisons.pairs
