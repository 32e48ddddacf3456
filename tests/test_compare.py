"""Shield-against-shield comparisons derived from episode rows (agents.report.compare)."""

import pytest

from agents.report.build import compare


def _rows(cond, collided, family="highway", cs=80.0):
    return {
        f"{family}/good/{i}": {
            "family": family,
            "collision": float(c),
            "cs": cs,
            "maj": 1.0,
            "distance_m": 100.0,
        }
        for i, c in enumerate(collided)
    }


def test_pair_counts_and_exact_mcnemar():
    # a collides in 1 of 10 scenarios, b in 6, every a-collision also a b-collision: b-only = 5
    data = {
        "cri_paper": _rows("cri", [1, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
        "rule": _rows("rule", [1, 1, 1, 1, 1, 1, 0, 0, 0, 0]),
    }
    r = compare.pair(data, "cri_paper", "rule")
    assert r is not None
    assert (r.n, r.collided_a, r.collided_b, r.only_a, r.only_b) == (10, 1, 6, 0, 5)
    # exact two-sided binomial test of 0 successes in 5 discordant pairs: 2 * 0.5^5
    assert r.mcnemar_p == pytest.approx(2 * 0.5**5)
    assert list(r.means) == ["cs", "maj", "distance_m"] and r.means["cs"].a == r.means["cs"].b == 80.0
    # summary.json's form of the pair: the counts, then each metric's means and p
    j = r.to_json()
    assert list(j) == [
        "n",
        "collided_a",
        "collided_b",
        "only_a",
        "only_b",
        "mcnemar_p",
        "cs",
        "maj",
        "distance_m",
    ]
    assert list(j["cs"]) == ["a", "b", "wilcoxon_p"]
    assert compare.pair(data, "cri_paper", "floor") is None
    assert list(compare.build(data).pairs) == ["cri_paper_vs_rule"]


def test_families_fixed_and_new_against_the_baseline():
    data = {
        "baseline": {**_rows("b", [1, 1, 0]), **_rows("b", [0, 0], family="exit")},
        "cri_paper": {**_rows("c", [0, 1, 1]), **_rows("c", [0, 0], family="exit")},
    }
    fam = compare.families(data)
    assert fam["highway"]["baseline"] == compare.FamilyCount(n=3, collided=2)
    assert fam["highway"]["baseline"].to_json() == {"n": 3, "collided": 2}
    h = fam["highway"]["cri_paper"].against
    assert h is not None
    assert (fam["highway"]["cri_paper"].collided, h.fixed, h.new, h.baseline_collided) == (2, 1, 1, 2)
    assert h.p == pytest.approx(1.0)
    j = fam["highway"]["cri_paper"].to_json()
    assert list(j) == ["n", "collided", "baseline_collided", "p", "new", "fixed"]
    assert fam["exit"]["cri_paper"].collided == 0
    text = "\n".join(compare.markdown(compare.build(data)))
    assert "| highway | 2 / 3 | 2 / 3 (fixed 1, new 1, p 1.000) |" in text
