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
    assert (r["n"], r["collided_a"], r["collided_b"], r["only_a"], r["only_b"]) == (10, 1, 6, 0, 5)
    # exact two-sided binomial test of 0 successes in 5 discordant pairs: 2 * 0.5^5
    assert r["mcnemar_p"] == pytest.approx(2 * 0.5**5)
    assert compare.pair(data, "cri_paper", "floor") is None


def test_families_fixed_and_new_against_the_baseline():
    data = {
        "baseline": {**_rows("b", [1, 1, 0]), **_rows("b", [0, 0], family="exit")},
        "cri_paper": {**_rows("c", [0, 1, 1]), **_rows("c", [0, 0], family="exit")},
    }
    fam = compare.families(data)
    assert fam["highway"]["baseline"] == {"n": 3, "collided": 2}
    h = fam["highway"]["cri_paper"]
    assert (h["collided"], h["fixed"], h["new"], h["baseline_collided"]) == (2, 1, 1, 2)
    assert h["p"] == pytest.approx(1.0)
    assert fam["exit"]["cri_paper"]["collided"] == 0
    text = "\n".join(compare.markdown(compare.build(data)))
    assert "| highway | 2 / 3 | 2 / 3 (fixed 1, new 1, p 1.000) |" in text
