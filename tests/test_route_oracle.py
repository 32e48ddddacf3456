"""The route oracle: its beam, its replay, its run folder and its report."""

import json
from dataclasses import dataclass

import pytest
from helpers import run_python

from agents.study.oracle_runs import against_table, check_folder, folder_settings, read_results, run
from agents.study.route_oracle import OracleResult, OracleSettings, _spread, search
from agents.study.rows import EpisodeRow
from agents.study.runs import SettingsMismatch
from envs.suite import Scenario, build_suite

#: the evaluation suite's first intersection scenario: always FASTER (9 m/s) arrives at 9 s
#: without a collision (its second, 3001, collides so)
SCN = Scenario("intersection", "good", 3000)


@pytest.mark.parametrize("beam", [0, -1, True, 2.5])
def test_settings_refuse_a_bad_beam(beam):
    with pytest.raises(ValueError, match="beam"):
        OracleSettings(beam)


@dataclass
class _Stub:
    distance: float
    speed: float = 0.0

    def key(self):
        return (round(self.distance), round(self.speed / 0.5), "lane")


def test_spread_keeps_both_ends_evenly_spaced_and_merges_equal_nodes():
    nodes = [_Stub(float(d)) for d in range(10)] + [_Stub(3.2)]  # 3.2 merges with 3.0
    kept = _spread(nodes, 4)
    assert [n.distance for n in kept] == [0.0, 3.0, 6.0, 9.0]
    assert [n.distance for n in _spread(nodes, 1)] == [9.0]  # one node: the furthest
    assert len(_spread(nodes, 50)) == 10  # fewer distinct nodes than the beam: all of them


def test_search_finds_the_arrival_and_its_actions_replay():
    r = search(SCN, OracleSettings(2))
    assert r.found and r.completed and r.completion == 1.0 and r.replayed
    # the intersection's policy frequency is 1 Hz and its duration 13 s
    assert 1 <= len(r.actions) <= 13 and r.end_time_s == float(len(r.actions))
    assert all(a in (0, 1, 2) for a in r.actions)  # SLOWER, IDLE, FASTER
    assert r.distance_m > 60 and r.expanded >= 3 * len(r.actions)
    assert search(SCN, OracleSettings(2)) == r  # same seed, same search


def test_search_ends_at_the_familys_step_limit():
    # two-way-v0 never truncates by itself; the study's TimeLimit ends it after 15 decisions
    r = search(Scenario("two_way", "good", 3000), OracleSettings(3))
    assert r.found and r.completed and r.replayed
    assert len(r.actions) == 15 and r.end_time_s == 15.0
    assert r.expanded <= 3 * 5 * 15  # at most the five meta-actions of 3 nodes at each decision


def _result(scn: Scenario, completed: bool) -> OracleResult:
    return OracleResult(
        scn.id, scn.family, True, 1.0 if completed else 0.5, completed, 50.0, 13.0, (1,), 3, True
    )


def test_folder_resumes_retries_and_refuses_other_settings(tmp_path, monkeypatch):
    import agents.study.oracle_runs as runs

    scns = build_suite(seeds_per_cell=2, families=("intersection",), levels=("good",))
    calls = []

    def fake(scn, settings):
        calls.append(scn.id)
        if scn.seed == 3001 and calls.count(scn.id) <= 2:
            raise RuntimeError("simulator died")
        return _result(scn, completed=True)

    monkeypatch.setattr(runs, "search", fake)
    errors = run(tmp_path, scns, OracleSettings(3))
    assert errors == ["intersection/good/3001: RuntimeError: simulator died"]
    assert calls == [
        "intersection/good/3000",
        "intersection/good/3001",
        "intersection/good/3001",
    ]  # one retry
    assert [r.scenario_id for r in read_results(tmp_path)] == ["intersection/good/3000"]
    # the next command searches only what is missing, and this time it succeeds
    assert run(tmp_path, scns, OracleSettings(3)) == [] and calls[3:] == ["intersection/good/3001"]
    assert len(read_results(tmp_path)) == 2 and (tmp_path / "oracle.csv").read_text().count("\n") == 3
    with pytest.raises(SettingsMismatch, match="beam: the folder's results have 3, this command 4"):
        run(tmp_path, scns, OracleSettings(4))
    with pytest.raises(SettingsMismatch, match="scenarios"):
        check_folder(tmp_path, folder_settings(scns[:1], OracleSettings(3)))
    assert json.loads((tmp_path / "settings.json").read_text())["beam"] == 3


def _row(scn: Scenario, cond: str, collided: bool, rt: bool, completion: float) -> EpisodeRow:
    return EpisodeRow(
        scenario_id=scn.id,
        family=scn.family,
        visibility=scn.visibility,
        seed=scn.seed,
        condition=cond,
        collision=float(collided),
        rt=float(rt),
        completion=completion,
        distance_m=40.0,
    )


def test_against_table_splits_the_timeouts_by_the_oracle():
    a, b, c, d = (Scenario("intersection", "good", 3000 + i) for i in range(4))
    results = [_result(a, True), _result(b, False), _result(c, True), _result(d, False)]
    rows = [
        _row(a, "cri_paper", False, True, 0.5),  # a timeout the oracle avoids
        _row(b, "cri_paper", False, True, 0.5),  # a timeout where it found no way through
        _row(c, "cri_paper", True, False, 0.3),  # a collision
        _row(d, "cri_paper", False, False, 1.0),  # completed where the oracle did not: a miss
    ]
    line = against_table(results, rows, ["cri_paper"]).splitlines()[2]
    cells = [x.strip() for x in line.strip("|").split("|")]
    assert cells == [
        "cri_paper",
        "intersection",
        "4",
        "0.25",
        "0.50",
        "0.25",
        "0.25",
        "0.50",
        "0.25",
        "40",
        "50",
    ]


def test_script_smoke_and_bad_input(tmp_path):
    out = tmp_path / "oracle"
    r = run_python(
        "scripts/route_oracle.py",
        *("--families", "intersection", "--levels", "good", "--seeds-per-cell", "1", "--beam", "1"),
        *("--run-dir", str(out), "--against", "results/prediction", "--no-progress"),
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "| intersection | 1 | 1.00 | 1.00 |" in r.stdout  # always the furthest node: FASTER arrives
    assert "| cri_paper | intersection | 1 |" in r.stdout and (out / "report.md").read_text() == r.stdout
    for bad, word in ((("--beam", "0"), "--beam"), (("--families", "moon"), "'moon'")):
        r = run_python("scripts/route_oracle.py", "--run-dir", str(tmp_path / "x"), *bad)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr
    r = run_python(
        "scripts/route_oracle.py",
        "--families",
        "intersection",
        "--levels",
        "good",
        "--seeds-per-cell",
        "1",
        "--beam",
        "2",
        "--run-dir",
        str(out),
    )
    assert r.returncode == 2 and "beam: the folder's results have 1, this command 2" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
